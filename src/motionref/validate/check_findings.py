"""Frame segments and capped lists of the physical-check findings (``motionref check``).

The findings themselves are `motionref.findings.Finding` s located by ``frames = (start, end)``
(0-based, inclusive; None when the problem has no frame, e.g. a motion that cannot be loaded),
with ``value`` and ``limit`` the measured quantity and the threshold it crossed, in the unit the
message states (m, rad, rad/s, Hz, ...). `frame_segments` / `grow_segments` / `long_segments`
turn per-frame masks into those ranges; `cap_findings` keeps the largest few of a check.
"""

from __future__ import annotations

import numpy as np

from motionref.findings import Finding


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


def by_frames(finding: Finding) -> tuple[int, int]:
    """Sort key: the finding's frame range, ``(0, 0)`` when it has none."""
    return finding.frames or (0, 0)


def summary_finding(rest: list[Finding], code: str, message: str) -> Finding:
    """One finding standing for the findings ``rest`` that are left out: the frame span of those
    with frames, the severity of the first, no value or limit."""
    frames = (min(f.frames[0] for f in rest if f.frames), max(f.frames[1] for f in rest if f.frames))
    return Finding(code=code, severity=rest[0].severity, frames=frames, message=message)


def cap_findings(findings: list[Finding], limit: int, code: str, what: str) -> list[Finding]:
    """``findings`` when at most ``limit``, else the ``limit`` largest by ``value`` in frame order
    and a summary finding ``"N more {what}"`` for the rest."""
    if len(findings) <= limit:
        return findings
    findings = sorted(findings, key=lambda f: -(f.value or 0.0))
    rest = findings[limit:]
    return sorted(findings[:limit], key=by_frames) + [summary_finding(rest, code, f"{len(rest)} more {what}")]
