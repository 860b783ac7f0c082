"""Workers die with their parent: a parent-death signal and a check before every final rename.

A worker process of a batch (`motionref.executor`) calls `watch_parent` when it starts: on
Linux the kernel then sends it SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``), and
everywhere `check_parent` (called by the atomic writers just before their one rename) refuses
to put an output in place once the process that ran the batch is gone, so nothing is written
after the parent is killed.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

from motionref.errors import MotionIOError

_PR_SET_PDEATHSIG = 1
_watched: tuple[int, int] | None = None  # (the batch's process, this process's parent at start)


class ParentGone(MotionIOError):
    """The process that ran the batch is gone: this worker writes nothing more."""


def watch_parent(pid: int) -> None:
    """In a worker process: die with the process ``pid`` that runs the batch (SIGKILL on Linux
    when the parent process exits), and remember it for `check_parent`. Exits at once when
    ``pid`` is already gone."""
    global _watched
    _watched = (pid, os.getppid())
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no libc prctl: the rename check still holds
            pass
    if not parent_alive():
        os._exit(1)


def process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a killed process stays a zombie until its own parent reaps it
        with open(f"/proc/{pid}/stat", "rb") as fh:
            state = fh.read().rpartition(b")")[2].split()[0]
        return state not in (b"Z", b"X")
    except (OSError, IndexError):
        return True


def parent_alive() -> bool:
    """False in a worker whose batch process is gone (always True outside workers)."""
    if _watched is None:
        return True
    pid, ppid = _watched
    return os.getppid() == ppid and process_alive(pid)


def check_parent(path: object) -> None:
    """Raise `ParentGone` (naming ``path``) when this worker's batch process is gone."""
    if not parent_alive():
        raise ParentGone(f"{path}: not written, the process that ran the batch is gone")


__all__ = ["ParentGone", "check_parent", "parent_alive", "process_alive", "watch_parent"]
