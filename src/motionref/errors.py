"""The error tree: every error motionref raises for a user's input, flags or files.

Each class carries the exit code the command line maps it to (``exit_code``). They also keep
the builtin base they always had (`ValueError` for bad values, `OSError` for files that cannot
be read or written), so ``except ValueError`` in a caller's code still catches them.

    MotionrefError            exit 2: the root; ``except MotionrefError`` catches them all
      UsageError              a flag or option value that cannot be used (ValueError)
      InputError              a file that cannot be read as what it claims (ValueError)
        SourceError           an input file of another format (the importers, BVH, skeletons)
        MotionFormatError     a motion folder that breaks the format
      MotionIOError           a path that cannot be read or written (OSError)

Module-specific errors subclass one of these (`motionref.io.names.UnsafeNameError` is a
`UsageError`, `motionref.retarget.bvh.BvhError` a `SourceError`, ...). A command that finds
problems in motions it could read exits 1; that is a result (findings), not an error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pathlib import Path

    from motionref.findings import Finding

EXIT_OK = 0
EXIT_FINDINGS = 1
"""Findings, or some motions skipped: the others are done."""
EXIT_USAGE = 2
"""Usage or I/O error: a message, never a traceback."""
EXIT_INTERRUPTED = 130
"""Ctrl-C."""


class MotionrefError(Exception):
    """Root of every motionref error; ``exit_code`` is what the command line exits with."""

    exit_code: int = EXIT_USAGE


class UsageError(MotionrefError, ValueError):
    """A flag, option or argument value that cannot be used."""


class InputError(MotionrefError, ValueError):
    """A file that cannot be read as what it is taken for."""


class SourceError(InputError):
    """An input file of another format cannot be converted (or a motion inside it)."""


class MotionFormatError(InputError):
    """A motion folder whose files cannot be turned into arrays; ``findings`` say where."""

    def __init__(self, folder: Path, findings: list[Finding]):
        self.folder = folder
        self.findings = findings
        first = "; ".join(str(f) for f in findings[:3])
        more = f" (+{len(findings) - 3} more)" if len(findings) > 3 else ""
        super().__init__(f"{folder}: {first}{more}")


class MotionIOError(MotionrefError, OSError):
    """A path that cannot be read or written (missing, not a folder, exists without --force...)."""


__all__ = [
    "EXIT_FINDINGS",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "InputError",
    "MotionFormatError",
    "MotionIOError",
    "MotionrefError",
    "SourceError",
    "UsageError",
]
