"""Tracking report of a simulated motion: per-joint errors and torques, contacts, findings.

Computed from a `motionref.sim.trace.SimTrace` (one sample per 50 Hz tick; the error of
a tick is the measured angle after the tick minus the tick's target):

- per joint: RMSE and max |error| (rad), max |total torque| (N·m) against the effort limit, and the
  fraction of ticks in which the torque hit the limit;
- contact events: runs of ticks in which a non-foot body touches the ground, and self-collisions
  (physical or from the probe of `motionref.sim.contacts`);
- ``fell``: the pelvis went below 0.4 m where the reference's pelvis is not that low itself (a
  reference that sits, lies or falls on purpose is followed, not a fall).

Findings (`motionref.findings.Finding`; ``frames`` = [first, last] frame of the run, inclusive;
``subject`` the joint, a `motionref.robot.g1.JOINT_NAMES_MUJOCO` name, or None):

=====================  ======================================================================
``torque_saturation``  a joint at its effort limit for more than 5 consecutive ticks
``tracking_error``     a joint more than 0.2 rad off its target for more than 0.2 s (10 ticks)
``self_collision``     two robot links overlapping more than 1 cm (simulated pose, any tick)
``fell``               the pelvis below 0.4 m and more than 0.15 m below the reference's
=====================  ======================================================================

``infeasible_reference`` (added by `motionref.sim.simulate.run_one`): the reference itself cannot
be played — its first frame is no pose a robot starts from (pelvis tilted past 60 deg or upside
down, the ``check`` code ``start_pose``), typically a misread root quaternion.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionref.findings import Finding
from motionref.robot import g1
from motionref.sim.simulator import FALL_HEIGHT
from motionref.sim.trace import SimTrace
from motionref.validate.self_collision import SELF_COLLISION_DEPTH

SATURATION_TICKS = 5
"""A run of more than this many saturated ticks is a ``torque_saturation`` finding."""

TRACKING_ERROR_RAD = 0.2
"""|error| (rad) above which a tick counts towards ``tracking_error``."""

TRACKING_ERROR_TICKS = 10
"""A run of more than this many ticks (0.2 s at 50 Hz) off by more than 0.2 rad is a finding."""

FINDING_CODES = ("infeasible_reference", "torque_saturation", "tracking_error", "self_collision", "fell")


@dataclass(frozen=True)
class JointStats:
    """Per-joint tracking numbers (rad, N·m)."""

    name: str
    rmse_rad: float
    max_error_rad: float
    max_torque: float
    effort_limit: float
    saturated_fraction: float

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "rmse_rad": self.rmse_rad,
            "max_error_rad": self.max_error_rad,
            "max_torque": self.max_torque,
            "effort_limit": self.effort_limit,
            "saturated_fraction": self.saturated_fraction,
        }


@dataclass(frozen=True)
class ContactEvent:
    """A run of ticks with one kind of contact: ``kind`` ``ground`` (a non-foot body on the
    ground) or ``self`` (two robot bodies), ``bodies`` involved, inclusive frame range."""

    kind: str
    bodies: tuple[str, ...]
    frames: tuple[int, int]


@dataclass
class MotionSimReport:
    """The simulation report of one motion (see the module doc).

    Attributes:
        name, frames: the motion and its frame count.
        tracking_rmse_rad: RMSE over every joint and tick (rad).
        joints: per joint (MuJoCo order).
        findings: see `FINDING_CODES`.
        fell: the pelvis went below 0.4 m.
        contact_events: non-foot ground contacts and self-collisions.
        foot_contact_fraction: (left, right) fraction of ticks with the foot on the ground.
        min_pelvis_height: lowest pelvis height (m).
        max_tilt_deg: largest pelvis tilt from upright (deg).
        notes: simulation notes (e.g. armature set on the model).
        infeasible: why the reference cannot be played (None when it can); the report then says
            so instead of "upright" / "FELL".
    """

    name: str
    frames: int
    tracking_rmse_rad: float
    joints: list[JointStats]
    findings: list[Finding]
    fell: bool
    contact_events: list[ContactEvent] = field(default_factory=list)
    foot_contact_fraction: tuple[float, float] = (0.0, 0.0)
    min_pelvis_height: float = math.nan
    max_tilt_deg: float = math.nan
    notes: list[str] = field(default_factory=list)
    infeasible: str | None = None

    @property
    def ok(self) -> bool:
        """No finding."""
        return not self.findings

    def to_json(self) -> dict[str, Any]:
        """The JSON object of ``motionref simulate --json`` (exactly these keys)."""
        return {
            "name": self.name,
            "frames": self.frames,
            "tracking_rmse_rad": self.tracking_rmse_rad,
            "joints": [j.to_json() for j in self.joints],
            "findings": [f.sim_json() for f in self.findings],
            "fell": self.fell,
        }


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (start, end) index ranges of the True runs of a 1-D bool array."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    if m.size == 0:
        return []
    edges = np.diff(np.concatenate([[0], m, [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def _tilt_deg(quats: np.ndarray) -> np.ndarray:
    q = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    c = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _contact_events(trace: SimTrace, frames: np.ndarray) -> list[ContactEvent]:
    events: list[ContactEvent] = []
    if not trace.contacts:
        return events
    ground_keys = sorted({b for c in trace.contacts for b in c.ground_bodies})
    for body in ground_keys:
        mask = np.array([body in c.ground_bodies for c in trace.contacts])
        for s, e in runs(mask):
            events.append(ContactEvent("ground", (body,), (int(frames[s]), int(frames[e]))))
    pair_keys = sorted({p for c in trace.contacts for p in c.self_pairs})
    for pair in pair_keys:
        mask = np.array([pair in c.self_pairs for c in trace.contacts])
        for s, e in runs(mask):
            events.append(ContactEvent("self", pair, (int(frames[s]), int(frames[e]))))
    events.sort(key=lambda ev: (ev.frames[0], ev.kind, ev.bodies))
    return events


FALL_MARGIN = 0.15
"""m: a low pelvis is a fall only when it is this much below the reference pelvis."""


def analyze(trace: SimTrace, notes: list[str] | None = None,
            reference_pelvis_height: np.ndarray | None = None) -> MotionSimReport:
    """The `MotionSimReport` of a trace. ``reference_pelvis_height``: (T,) the reference root
    height (m) per motion frame; without it any pelvis below 0.4 m is a fall."""
    a = trace.arrays()
    frames = a["frame"]
    n = len(frames)
    names = g1.JOINT_NAMES_MUJOCO
    limit = np.asarray(trace.effort_limit, dtype=np.float64)
    if n == 0:
        joints = [JointStats(nm, 0.0, 0.0, 0.0, float(limit[k]), 0.0) for k, nm in enumerate(names)]
        return MotionSimReport(trace.name, 0, 0.0, joints, [], False, notes=list(notes or []))
    error = a["q"] - a["q_ref"]
    abs_err = np.abs(error)
    rmse = np.sqrt(np.mean(error**2, axis=0))
    joints = [
        JointStats(
            nm,
            float(rmse[k]),
            float(abs_err[:, k].max()),
            float(a["torque_max"][:, k].max()),
            float(limit[k]),
            float(a["saturated"][:, k].mean()),
        )
        for k, nm in enumerate(names)
    ]
    findings: list[Finding] = []
    for k, nm in enumerate(names):
        for s, e in runs(a["saturated"][:, k]):
            if e - s + 1 > SATURATION_TICKS:
                findings.append(Finding(
                    code="torque_saturation", subject=nm, frames=(int(frames[s]), int(frames[e])),
                    message=f"{nm} at its effort limit ({limit[k]:g} N·m) for {e - s + 1} consecutive ticks",
                ))
        for s, e in runs(abs_err[:, k] > TRACKING_ERROR_RAD):
            if e - s + 1 > TRACKING_ERROR_TICKS:
                peak = float(abs_err[s : e + 1, k].max())
                findings.append(Finding(
                    code="tracking_error", subject=nm, frames=(int(frames[s]), int(frames[e])),
                    message=f"{nm} more than {TRACKING_ERROR_RAD} rad off its target for {(e - s + 1) / g1.CONTROL_FREQUENCY:.2f} s "
                    f"(peak {peak:.3f} rad)",
                ))
    events = _contact_events(trace, frames)
    for ev in events:
        if ev.kind == "self":
            findings.append(Finding(
                code="self_collision", frames=ev.frames,
                message=f"{ev.bodies[0]} collides with {ev.bodies[1]} (the simulated robot's links overlap "
                f"more than {SELF_COLLISION_DEPTH * 100:g} cm; check measures the reference's poses)",
            ))
    height = a["base_pos"][:, 2]
    below = height < FALL_HEIGHT
    if reference_pelvis_height is not None and len(reference_pelvis_height):
        reference = np.asarray(reference_pelvis_height, dtype=np.float64)
        below &= height < reference[np.clip(frames, 0, len(reference) - 1)] - FALL_MARGIN
    fell = bool(below.any())
    if fell:
        first = int(np.argmax(below))
        findings.append(Finding(
            code="fell", frames=(int(frames[first]), int(frames[-1])),
            message=f"the pelvis went below {FALL_HEIGHT} m at frame {int(frames[first])} (lowest {height.min():.3f} m)"
            + ("" if reference_pelvis_height is None else f", more than {FALL_MARGIN} m below the reference's"),
        ))
    findings.sort(key=lambda f: (f.frames[0], FINDING_CODES.index(f.code), f.subject or ""))
    feet = (0.0, 0.0)
    if trace.contacts:
        feet = (
            float(np.mean([c.feet[0] for c in trace.contacts])),
            float(np.mean([c.feet[1] for c in trace.contacts])),
        )
    return MotionSimReport(
        name=trace.name,
        frames=n,
        tracking_rmse_rad=float(np.sqrt(np.mean(error**2))),
        joints=joints,
        findings=findings,
        fell=fell,
        contact_events=events,
        foot_contact_fraction=feet,
        min_pelvis_height=float(height.min()),
        max_tilt_deg=float(_tilt_deg(a["base_quat"]).max()),
        notes=list(notes or []),
    )


def mark_infeasible(report: MotionSimReport, why: str) -> MotionSimReport:
    """``report`` with an ``infeasible_reference`` finding first (``why``: the reason)."""
    report.infeasible = why
    report.findings.insert(0, Finding(code="infeasible_reference", frames=(0, 0),
                                      message=f"the reference is infeasible, whatever the simulation did: {why}"))
    return report


def _outcome(report: MotionSimReport) -> str:
    if report.infeasible is not None:
        return "INFEASIBLE reference"
    return "FELL" if report.fell else "upright"


# ---- rendering ---------------------------------------------------------------------------------
def format_text(report: MotionSimReport, *, joints: bool = False) -> str:
    """A few human-readable lines about one motion (optionally the joint table)."""
    status = "ok" if report.ok else f"{len(report.findings)} finding(s)"
    worst = max(report.joints, key=lambda j: j.rmse_rad)
    lines = [
        f"{report.name}: {report.frames} frames, tracking RMSE {report.tracking_rmse_rad:.4f} rad "
        f"(worst {worst.name} {worst.rmse_rad:.4f}), pelvis min {report.min_pelvis_height:.3f} m, "
        f"tilt max {report.max_tilt_deg:.1f}°, feet on ground {100 * report.foot_contact_fraction[0]:.0f}% / "
        f"{100 * report.foot_contact_fraction[1]:.0f}%, {_outcome(report)} — {status}"
    ]
    if joints:
        for j in report.joints:
            lines.append(
                f"  {j.name:<22} rmse {j.rmse_rad:.4f}  max {j.max_error_rad:.4f} rad  "
                f"|tau| {j.max_torque:6.1f}/{j.effort_limit:g} N·m  at limit {100 * j.saturated_fraction:5.1f}%"
            )
    for ev in report.contact_events:
        if ev.kind == "ground":  # self-collisions are listed as findings
            lines.append(f"  contact: {ev.bodies[0]} on the ground, frames {ev.frames[0]}..{ev.frames[1]}")
    for f in report.findings:
        lines.append(f"  {f.code} [{f.frames[0]}..{f.frames[1]}] {f.message}")
    return "\n".join(lines)


_CSS = """
body{font-family:system-ui,sans-serif;margin:2em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.5em}td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}
th{background:#eee}td.l,th.l{text-align:left}.bad{color:#b00;font-weight:bold}.ok{color:#070}
.bar{display:inline-block;height:.7em;background:#c55;vertical-align:middle}
"""


def format_html(reports: list[MotionSimReport], title: str = "motionref simulate") -> str:
    """A self-contained HTML report of several motions."""
    e = html.escape
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{e(title)}</title>",
             f"<style>{_CSS}</style></head><body><h1>{e(title)}</h1>",
             "<table><tr><th class='l'>motion</th><th>frames</th><th>RMSE (rad)</th><th>min pelvis (m)</th>"
             "<th>max tilt (°)</th><th>fell</th><th>findings</th></tr>"]
    for r in reports:
        cls = "ok" if r.ok else "bad"
        parts.append(
            f"<tr><td class='l'><a href='#{e(r.name)}'>{e(r.name)}</a></td><td>{r.frames}</td>"
            f"<td>{r.tracking_rmse_rad:.4f}</td><td>{r.min_pelvis_height:.3f}</td><td>{r.max_tilt_deg:.1f}</td>"
            f"<td>{'yes' if r.fell else 'no'}</td><td class='{cls}'>{len(r.findings)}</td></tr>"
        )
    parts.append("</table>")
    for r in reports:
        parts.append(f"<h2 id='{e(r.name)}'>{e(r.name)}</h2>")
        for note in r.notes:
            parts.append(f"<p>{e(note)}</p>")
        parts.append("<table><tr><th class='l'>joint</th><th>RMSE (rad)</th><th>max error (rad)</th>"
                     "<th>max |τ| (N·m)</th><th>limit (N·m)</th><th class='l'>at limit</th></tr>")
        for j in r.joints:
            pct = 100 * j.saturated_fraction
            parts.append(
                f"<tr><td class='l'>{e(j.name)}</td><td>{j.rmse_rad:.4f}</td><td>{j.max_error_rad:.4f}</td>"
                f"<td>{j.max_torque:.1f}</td><td>{j.effort_limit:g}</td>"
                f"<td class='l'><span class='bar' style='width:{pct:.0f}px'></span> {pct:.1f}%</td></tr>"
            )
        parts.append("</table>")
        if r.findings:
            parts.append("<table><tr><th class='l'>finding</th><th class='l'>joint</th><th>frames</th>"
                         "<th class='l'>message</th></tr>")
            for f in r.findings:
                parts.append(
                    f"<tr><td class='l bad'>{e(f.code)}</td><td class='l'>{e(f.subject or '')}</td>"
                    f"<td>{f.frames[0]}–{f.frames[1]}</td><td class='l'>{e(f.message)}</td></tr>"
                )
            parts.append("</table>")
        else:
            parts.append("<p class='ok'>no finding</p>")
        if r.contact_events:
            parts.append("<p>contacts: " + "; ".join(
                e(f"{'/'.join(ev.bodies)} ({ev.kind}) frames {ev.frames[0]}–{ev.frames[1]}") for ev in r.contact_events
            ) + "</p>")
    parts.append("</body></html>\n")
    return "".join(parts)
