"""Matplotlib figures of one motion for the check report, as PNG bytes (no pyplot, no display).

- `joint_figure`: the 29 joint angles (rad) over time (s), grouped by limb, with their MJCF limits
  (dashed lines, the region beyond them shaded) and the frame ranges of findings about each joint.
- `timeline_figure`: foot heights (lowest contact point per foot, m), root height (m), heading
  (deg, unwrapped) and pelvis tilt (deg) over time, with every finding's frame range shaded
  (errors red, warnings orange).

Time axis: frame / 50 s.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from motionref import quat
from motionref.findings import Finding
from motionref.motion import FPS, Motion
from motionref.robot import g1
from motionref.robot.contact import foot_heights
from motionref.robot.model import KinematicTree
from motionref.validate.physical import CheckLimits, root_tilt

SEVERITY_COLORS = {"error": "#d62728", "warning": "#ff9f1a"}
LIMB_ROWS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("left leg", g1.JOINT_NAMES_MUJOCO[0:6]),
    ("right leg", g1.JOINT_NAMES_MUJOCO[6:12]),
    ("waist", g1.JOINT_NAMES_MUJOCO[12:15]),
    ("left arm", g1.JOINT_NAMES_MUJOCO[15:22]),
    ("right arm", g1.JOINT_NAMES_MUJOCO[22:29]),
)
"""Rows of the joint figure (MuJoCo order inside each limb)."""

DPI = 80


def _png(figure: Figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    return buffer.getvalue()


def _shade(ax: Axes, findings: Sequence[Finding], fps: float, label: bool = False) -> None:
    for f in findings:
        if f.frames is None:
            continue
        start, end = f.frames
        ax.axvspan(start / fps, (end + 1) / fps, color=SEVERITY_COLORS.get(f.severity, "grey"),
                   alpha=0.18, linewidth=0)
        if label:
            ax.text(start / fps, 0.97, f" {f.code}", transform=ax.get_xaxis_transform(), fontsize=7,
                    va="top", ha="left", color=SEVERITY_COLORS.get(f.severity, "grey"), clip_on=True)


def joint_figure(motion: Motion, findings: Sequence[Finding] = ()) -> bytes:
    """PNG of the joint angles with limit bands (see the module docstring)."""
    frames = motion.frames
    figure = Figure(figsize=(15, 9.5))
    figure.subplots_adjust(left=0.05, right=0.99, top=0.93, bottom=0.06, hspace=0.4, wspace=0.3)
    columns = max(len(names) for _, names in LIMB_ROWS)
    axes = figure.subplots(len(LIMB_ROWS), columns, sharex=True, squeeze=False)
    t = np.arange(frames) / FPS
    joints = motion.joint_pos if motion.joint_pos is not None and motion.num_joints == g1.NUM_JOINTS else None
    for row, (limb, names) in enumerate(LIMB_ROWS):
        for col in range(columns):
            ax = axes[row][col]
            if col >= len(names):
                ax.set_visible(False)
                continue
            name = names[col]
            j = g1.JOINT_NAMES_ISAACLAB.index(name)
            lower, upper = g1.JOINT_LIMITS_ISAACLAB[j]
            ax.set_title(name, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.yaxis.set_major_locator(MaxNLocator(4))
            if joints is None:
                ax.text(0.5, 0.5, "no joint_pos", ha="center", va="center", transform=ax.transAxes, fontsize=8)
                continue
            q = joints[:, j]
            finite = q[np.isfinite(q)]
            lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (lower, upper)
            pad = max(0.15, 0.15 * (hi - lo))
            view_lo, view_hi = lo - pad, hi + pad
            if lower >= view_lo - 0.5:
                view_lo = min(view_lo, lower - 0.1)
            if upper <= view_hi + 0.5:
                view_hi = max(view_hi, upper + 0.1)
            ax.axhspan(view_hi + 10.0, upper, color="#d62728", alpha=0.12, linewidth=0)
            ax.axhspan(lower, view_lo - 10.0, color="#d62728", alpha=0.12, linewidth=0)
            ax.axhline(upper, color="#d62728", linestyle="--", linewidth=0.8)
            ax.axhline(lower, color="#d62728", linestyle="--", linewidth=0.8)
            _shade(ax, [f for f in findings if f.subject == name], FPS)
            ax.plot(t, q, color="#1f77b4", linewidth=1.0)
            ax.set_ylim(view_lo, view_hi)
            if col == 0:
                ax.set_ylabel(f"{limb}\nrad", fontsize=8)
            if row == len(LIMB_ROWS) - 1:
                ax.set_xlabel("time (s)", fontsize=7)
    figure.suptitle(f"{motion.name}: joint angles (IsaacLab joint_pos) and MJCF limits", fontsize=10)
    return _png(figure)


def _unwrapped_heading_deg(root_quat: np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(quat.heading(quat.normalize(root_quat))))


def timeline_figure(
    motion: Motion,
    findings: Sequence[Finding] = (),
    tree: KinematicTree | None = None,
    limits: CheckLimits | None = None,
) -> bytes:
    """PNG of foot heights, root height, heading and tilt over time (see the module docstring)."""
    limits = CheckLimits() if limits is None else limits
    frames = motion.frames
    t = np.arange(frames) / FPS
    figure = Figure(figsize=(11, 8), layout="constrained")
    axes = figure.subplots(4, 1, sharex=True)
    root_pos, root_quat = motion.root_pos, motion.root_quat
    has_root = root_pos is not None and root_quat is not None
    joints = motion.joint_pos if motion.joint_pos is not None and motion.num_joints == g1.NUM_JOINTS else None

    ax = axes[0]
    if has_root and joints is not None:
        feet = foot_heights(np.nan_to_num(root_pos), quat.normalize(np.nan_to_num(root_quat)),
                            np.nan_to_num(joints), tree)
        ax.plot(t, feet[:, 0] * 100, label="left foot", color="#1f77b4", linewidth=1.1)
        ax.plot(t, feet[:, 1] * 100, label="right foot", color="#2ca02c", linewidth=1.1)
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.axhline(-limits.floor_penetration * 100, color="#d62728", linestyle="--", linewidth=0.8,
                   label="penetration limit")
        ax.legend(fontsize=7, loc="upper right")
    else:
        ax.text(0.5, 0.5, "needs joint_pos and the root pose", ha="center", va="center", transform=ax.transAxes)
    ax.set_ylabel("foot height\n(lowest contact, cm)", fontsize=8)

    ax = axes[1]
    if has_root:
        ax.plot(t, root_pos[:, 2], color="#9467bd", linewidth=1.1)
    ax.set_ylabel("root height (m)", fontsize=8)

    ax = axes[2]
    if has_root:
        ax.plot(t, _unwrapped_heading_deg(np.nan_to_num(root_quat)), color="#8c564b", linewidth=1.1)
    ax.set_ylabel("heading (deg)", fontsize=8)

    ax = axes[3]
    if has_root:
        ax.plot(t, np.degrees(root_tilt(np.nan_to_num(root_quat))), color="#e377c2", linewidth=1.1)
        ax.axhline(math.degrees(limits.tilt), color="#ff9f1a", linestyle="--", linewidth=0.8)
    ax.set_ylabel("pelvis tilt (deg)", fontsize=8)
    ax.set_xlabel("time (s) at 50 Hz", fontsize=8)

    for i, ax in enumerate(axes):
        _shade(ax, findings, FPS, label=i == 0)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if frames:
            ax.set_xlim(0, max(frames - 1, 1) / FPS)
    figure.suptitle(f"{motion.name}: feet, root and flagged frames", fontsize=10)
    return _png(figure)


__all__ = ["joint_figure", "timeline_figure"]
