"""`Finding`: one problem found in a motion, and `format_frames`, the wording of a frame range.

One type serves the three kinds of findings the commands report:

- format findings (``motionref validate``, reading a motion folder): located by ``file``,
  ``line`` and ``column``; JSON `Finding.format_json`.
- physical findings (``motionref check``, `motionref.validate.physical`): located by
  ``frames``, with the measured ``value`` and the ``limit`` it crossed; JSON `Finding.check_json`.
- simulation findings (``motionref simulate``, `motionref.sim.report`): located by ``frames``,
  about one joint (``subject``) or none; JSON `Finding.sim_json`.

Frames are 0-based indexes into the motion's arrays, ``frames = (start, end)`` inclusive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

Severity = Literal["error", "warning"]


def format_frames(frames: tuple[int, int] | None) -> str:
    """``"frames 3-17"``, ``"frame 3"`` (a one-frame range) or ``""`` (None)."""
    if frames is None:
        return ""
    start, end = frames
    return f"frame {start}" if start == end else f"frames {start}-{end}"


@dataclass(frozen=True, kw_only=True)
class Finding:
    """A problem in a motion. Every field but ``code`` and ``message`` is optional (keywords only).

    Attributes:
        code: what kind of problem (``bad_header``, ``joint_limit``, ``tracking_error``...).
        message: the problem in words.
        severity: ``error`` or ``warning``.
        file: the file name inside the motion folder (None for the folder itself).
        line: 1-based line of ``file``, line 1 the header (None where it does not apply).
        column: 1-based cell number (None where it does not apply).
        frames: inclusive ``(start, end)`` 0-based frame range (None: no frame).
        value, limit: the measured quantity and the threshold it crossed, in the unit the
            message states (m, rad, rad/s, Hz, ...).
        subject: the joint or link the finding is about (IsaacLab joint name like
            ``left_knee``, a MuJoCo joint name, or a link name); None when about no one joint.
    """

    code: str
    message: str
    severity: Severity = "error"
    file: str | None = None
    line: int | None = None
    column: int | None = None
    frames: tuple[int, int] | None = None
    value: float | None = None
    limit: float | None = None
    subject: str | None = None

    # ---- JSON, one shape per command ----------------------------------------------------------
    def format_json(self) -> dict[str, Any]:
        """``{code, file, line, column, message}`` (``motionref validate --json``)."""
        return {"code": self.code, "file": self.file, "line": self.line, "column": self.column,
                "message": self.message}

    def check_json(self) -> dict[str, Any]:
        """``{code, severity, frames: [start, end] | null, message, value, limit}`` (``motionref
        check --json``; a non-finite value or limit is null)."""
        return {
            "code": self.code,
            "severity": self.severity,
            "frames": None if self.frames is None else [int(self.frames[0]), int(self.frames[1])],
            "message": self.message,
            "value": _json_float(self.value),
            "limit": _json_float(self.limit),
        }

    def sim_json(self) -> dict[str, Any]:
        """``{code, joint, frames: [start, end], message}`` (``motionref simulate --json``;
        ``joint`` is the ``subject``)."""
        return {"code": self.code, "joint": self.subject, "frames": None if self.frames is None else list(self.frames),
                "message": self.message}

    # ---- text ---------------------------------------------------------------------------------
    def where(self) -> str:
        """``"file, line N, column M"`` with the parts that are set (``""`` for none)."""
        parts = [p for p in (self.file, None if self.line is None else f"line {self.line}",
                             None if self.column is None else f"column {self.column}") if p]
        return ", ".join(parts)

    def __str__(self) -> str:
        """By the location that is set: ``"file, line N, column M: message"`` (a file position),
        ``"code (frames a-b): message"`` (a frame range), else ``"message"``."""
        where = self.where()
        if where:
            return f"{where}: {self.message}"
        if self.frames is not None:
            return f"{self.code} ({format_frames(self.frames)}): {self.message}"
        return self.message


def _json_float(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


__all__ = ["Finding", "Severity", "format_frames"]
