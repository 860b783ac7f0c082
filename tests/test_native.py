"""The compiled kernels: built with the package where a C compiler is, switched off by the environment."""

from __future__ import annotations

import shutil
import sys

import pytest

from motionref import native

KERNELS = ("motionref.robot._fk", "motionref.io._csv")


@pytest.mark.skipif(sys.platform == "win32" or shutil.which("cc") is None, reason="no C compiler")
@pytest.mark.parametrize("module", KERNELS)
def test_kernels_are_built_where_a_compiler_is(module):
    # a silent build failure would leave motionref on its slower numpy forms
    assert native.built(module)


@pytest.mark.parametrize("module", KERNELS)
def test_environment_switches_them_off(monkeypatch, module):
    monkeypatch.setenv("MOTIONREF_NATIVE", "0")
    assert native.library(module) is None
    monkeypatch.delenv("MOTIONREF_NATIVE")
    assert (native.library(module) is not None) == native.built(module)


def test_unknown_kernel_is_none():
    assert native.library("motionref.robot._no_such_kernel") is None
