"""The compiled kernels: plain C files built with the package (see ``setup.py``), loaded with ctypes.

They are optional. A build without a C compiler leaves them out, and every caller then runs its
numpy form of the same computation (tests check that the two agree). ``MOTIONREF_NATIVE=0`` in the
environment makes motionref ignore them, to compare or to rule them out.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
import os
from functools import cache
from pathlib import Path


def enabled() -> bool:
    """False when ``MOTIONREF_NATIVE`` is ``0`` (read at every call: tests switch it)."""
    return os.environ.get("MOTIONREF_NATIVE", "1").strip() != "0"


@cache
def _library(module: str) -> ctypes.CDLL | None:
    folder = Path(__file__).resolve().parent.joinpath(*module.split(".")[1:-1])
    name = module.rsplit(".", 1)[1]
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / f"{name}{suffix}"
        if path.is_file():
            try:
                return ctypes.CDLL(str(path))
            except OSError:  # built for another platform or interpreter: the numpy form runs
                return None
    return None


def built(module: str) -> bool:
    """Whether the kernel ``module`` was built and loads (whatever ``MOTIONREF_NATIVE`` says)."""
    return _library(module) is not None


def library(module: str) -> ctypes.CDLL | None:
    """The built kernel ``module`` (e.g. ``"motionref.robot._fk"``), or None when it was not built
    or ``MOTIONREF_NATIVE=0``."""
    return _library(module) if enabled() else None
