"""The ``motionref check --report`` HTML page: one self-contained file (PNG images inlined as base64).

Layout: a summary table of every motion (frames, duration, errors, warnings, codes; each name
links to its section), then per motion its findings (code, severity, frames and times,
message), the joint-angle figure, the feet / root / heading timeline (flagged frame ranges
shaded) and a contact sheet of rendered frames (flagged codes printed on the frames).

`CheckReport` is filled motion by motion while the check runs (figures are made at `add` time,
the motion is not kept) and written with `write`. A motion that cannot be rendered (no OpenGL)
keeps its plots; the page says why the contact sheet is missing.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from motionref.findings import Finding
from motionref.io.folder import write_file_atomically
from motionref.motion import FPS, Motion
from motionref.robot.model import KinematicTree
from motionref.validate.physical import CheckLimits, MotionCheck

SHEET_TILE = (320, 240)
"""Pixel size of one rendered frame in the report's contact sheets."""
SHEET_FRAMES = 8

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 24px; color: #222; }
h1 { font-size: 22px; } h2 { font-size: 18px; margin-top: 36px; border-top: 1px solid #ccc; padding-top: 16px; }
table { border-collapse: collapse; margin: 8px 0 16px 0; font-size: 13px; }
th, td { border: 1px solid #ddd; padding: 4px 8px; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.error { color: #b71c1c; font-weight: 600; } .warning { color: #c66900; font-weight: 600; }
.clean { color: #2e7d32; font-weight: 600; }
img { max-width: 100%; height: auto; display: block; margin: 8px 0; border: 1px solid #eee; }
.note { color: #666; font-size: 13px; }
code { background: #f5f5f5; padding: 0 3px; }
"""


@dataclass
class _Entry:
    check: MotionCheck
    section: str


def _img(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _frames_cell(finding: Finding) -> str:
    if finding.frames is None:
        return "-"
    start, end = finding.frames
    return f"{start}-{end} <span class=note>({start / FPS:.2f}-{(end + 1) / FPS:.2f} s)</span>"


def _status(check: MotionCheck) -> str:
    if check.errors:
        return f'<span class="error">{len(check.errors)}</span>'
    return "0"


class CheckReport:
    """Collects per-motion sections and writes the HTML report.

    Args:
        title: page heading (e.g. the dataset path).
        tree: kinematic tree for the foot heights (default: bundled).
        model: MJCF path (or None for the bundled model) for the contact sheets.
        render: False to leave contact sheets out.
        limits: check thresholds, for the plotted limit lines.
    """

    def __init__(
        self,
        title: str,
        tree: KinematicTree | None = None,
        model: str | os.PathLike[str] | None = None,
        render: bool = True,
        limits: CheckLimits | None = None,
    ) -> None:
        self.title = title
        self.tree = tree
        self.model = model
        self.render = render
        self.limits = limits
        self._entries: list[_Entry] = []
        self._renderer = None
        self._render_error: str | None = None

    def add(self, check: MotionCheck, motion: Motion | None, marked: Sequence[Finding] | None = None) -> None:
        """Add one motion's section (figures are made now). The table lists ``check.findings``;
        the plots shade and the contact sheet stamps the frames of ``marked`` (default: the same
        findings; pass `motionref.validate.physical.every_finding` so that a summary row's span
        does not shade frames no finding covers)."""
        marked = check.findings if marked is None else marked
        # matplotlib only when a report is made
        from motionref.viz.plots import joint_figure, timeline_figure

        index = len(self._entries)
        parts = [f'<h2 id="m{index}">{html.escape(check.name)}</h2>']
        if motion is not None:
            parts.append(f"<p class=note>{motion.frames} frame(s), {motion.frames / FPS:.2f} s at 50 Hz; "
                         f"{motion.num_joints} joints, {motion.num_bodies} bodies</p>")
        parts.append(self._findings_table(check.findings))
        if motion is not None and motion.frames > 0:
            joints = motion.joint_pos is not None and motion.num_joints == 29
            if motion.root_pos is not None and motion.root_quat is not None:
                parts.append(_img(timeline_figure(motion, marked, self.tree, self.limits),
                                  f"{check.name}: feet, root height, heading"))
            if joints:
                parts.append(_img(joint_figure(motion, marked), f"{check.name}: joint angles"))
                parts.append(self._sheet(motion, marked))
        self._entries.append(_Entry(check, "\n".join(parts)))

    def _findings_table(self, findings: Sequence[Finding]) -> str:
        if not findings:
            return '<p class="clean">no findings</p>'
        rows = ["<table><tr><th>code</th><th>severity</th><th>frames</th><th>message</th></tr>"]
        for f in findings:
            rows.append(f'<tr><td><code>{html.escape(f.code)}</code></td>'
                        f'<td class="{f.severity}">{f.severity}</td><td>{_frames_cell(f)}</td>'
                        f"<td>{html.escape(f.message)}</td></tr>")
        rows.append("</table>")
        return "\n".join(rows)

    def _sheet(self, motion: Motion, findings: Sequence[Finding]) -> str:
        if not self.render:
            return ""
        if self._render_error is None and self._renderer is None:
            try:
                # MuJoCo rendering (sets MUJOCO_GL, needs OpenGL) only when a contact sheet is drawn
                from motionref.viz.render import MotionRenderer

                self._renderer = MotionRenderer(self.model, *SHEET_TILE)
            except Exception as error:  # no OpenGL backend, bad model: keep the plots
                self._render_error = str(error) or type(error).__name__
        if self._renderer is None:
            return f"<p class=note>no contact sheet: rendering is unavailable ({html.escape(self._render_error or '')})</p>"
        from motionref.viz.render import contact_sheet, png_bytes  # see MotionRenderer above

        sheet = contact_sheet(self._renderer, motion, SHEET_FRAMES, 4, findings)
        return _img(png_bytes(sheet), f"{motion.name}: rendered frames")

    def close(self) -> None:
        """Release the renderer (its OpenGL context)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def html(self) -> str:
        """The whole page."""
        entries = self._entries
        clean = sum(e.check.clean for e in entries)
        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        head = (f"<!DOCTYPE html>\n<html lang=en><head><meta charset=utf-8>"
                f"<meta name=viewport content='width=device-width, initial-scale=1'>"
                f"<title>motionref check: {html.escape(self.title)}</title><style>{_STYLE}</style></head><body>")
        summary = [f"<h1>motionref check: {html.escape(self.title)}</h1>",
                   f"<p>{len(entries)} motion(s), {clean} without findings; generated {stamp}. "
                   "Frames are 0-based at 50 Hz; shaded bands in the plots are flagged frames "
                   "(red: errors, orange: warnings).</p>",
                   "<table><tr><th>motion</th><th>frames</th><th>duration</th><th>errors</th>"
                   "<th>warnings</th><th>codes</th></tr>"]
        for i, e in enumerate(entries):
            c = e.check
            codes = ", ".join(f"<code>{html.escape(code)}</code>" for code in c.codes()) or '<span class="clean">clean</span>'
            summary.append(
                f'<tr><td><a href="#m{i}">{html.escape(c.name)}</a></td><td class=num>{c.frames}</td>'
                f"<td class=num>{c.frames / FPS:.2f} s</td><td class=num>{_status(c)}</td>"
                f'<td class=num>{len(c.warnings)}</td><td>{codes}</td></tr>')
        summary.append("</table>")
        return head + "\n".join(summary) + "\n" + "\n".join(e.section for e in entries) + "\n</body></html>\n"

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the page atomically to ``path``; returns it."""
        path = Path(path)
        write_file_atomically(path, self.html().encode("utf-8"))
        return path

    def __enter__(self) -> CheckReport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["CheckReport"]
