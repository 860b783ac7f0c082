"""`CheckFinding`: one physical-plausibility problem of a motion, located by a frame range.

Used by `motionref.validate.physical` (``motionref check``). Frames are 0-based indexes into the
motion's arrays, ``frames = (start, end)`` inclusive; None when the problem has no frame (a motion
that cannot be loaded). ``value`` and ``limit`` carry the measured quantity and the threshold it
crossed, in the unit the message states (m, rad, rad/s, Hz, ...).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class CheckFinding:
    """A physical problem found in a motion (see the module docstring for the fields)."""

    code: str
    severity: Severity
    frames: tuple[int, int] | None
    message: str
    value: float | None = None
    limit: float | None = None
    subject: str | None = None
    """What the finding is about when it is one joint or link (IsaacLab joint name like
    ``left_knee``, or a link name); not part of the JSON (the message names it)."""

    def to_json(self) -> dict[str, Any]:
        """``{code, severity, frames: [start, end] | null, message, value, limit}``."""
        return {
            "code": self.code,
            "severity": self.severity,
            "frames": None if self.frames is None else [int(self.frames[0]), int(self.frames[1])],
            "message": self.message,
            "value": _json_float(self.value),
            "limit": _json_float(self.limit),
        }

    def frames_text(self) -> str:
        """``"frames 3-17"``, ``"frame 3"`` or ``""``."""
        if self.frames is None:
            return ""
        start, end = self.frames
        return f"frame {start}" if start == end else f"frames {start}-{end}"

    def __str__(self) -> str:
        where = self.frames_text()
        return f"{self.code} ({where}): {self.message}" if where else f"{self.code}: {self.message}"


def _json_float(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if np.isfinite(value) else None


def frame_segments(mask: np.ndarray, merge_gap: int = 0) -> list[tuple[int, int]]:
    """Runs of True in a (T,) boolean mask as inclusive ``(start, end)`` frame pairs.

    Runs separated by at most ``merge_gap`` False frames are merged into one.
    """
    mask = np.asarray(mask, dtype=bool).ravel()
    if not mask.any():
        return []
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    starts, ends = edges[0::2], edges[1::2] - 1
    segments: list[tuple[int, int]] = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        if segments and s - segments[-1][1] - 1 <= merge_gap:
            segments[-1] = (segments[-1][0], e)
        else:
            segments.append((s, e))
    return segments


def grow_segments(segments: list[tuple[int, int]], mask: np.ndarray) -> list[tuple[int, int]]:
    """Each segment widened to the run of True frames of ``mask`` around it (overlaps merged).

    Detect with a strict threshold, then report the whole stretch over a loose one.
    """
    mask = np.asarray(mask, dtype=bool).ravel()
    grown: list[tuple[int, int]] = []
    for start, end in segments:
        while start > 0 and mask[start - 1]:
            start -= 1
        while end < len(mask) - 1 and mask[end + 1]:
            end += 1
        if grown and start <= grown[-1][1] + 1:
            grown[-1] = (grown[-1][0], max(end, grown[-1][1]))
        else:
            grown.append((start, end))
    return grown


def long_segments(mask: np.ndarray, min_frames: int, merge_gap: int = 0) -> list[tuple[int, int]]:
    """`frame_segments` of at least ``min_frames`` frames."""
    return [(s, e) for s, e in frame_segments(mask, merge_gap) if e - s + 1 >= min_frames]


def frames_phrase(start: int, end: int) -> str:
    """``"frame 3"`` or ``"frames 3-17"``."""
    return f"frame {start}" if start == end else f"frames {start}-{end}"
