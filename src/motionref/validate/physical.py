"""Physical plausibility of motions (``motionref check``): what a format validator cannot see.

`check_motion` returns `motionref.findings.Finding` s for one `Motion`; `iter_check` /
`check_path` / `check_dataset` run it on a dataset folder (or one motion folder), one `MotionCheck`
per motion, a motion that cannot be loaded getting a single ``load_error`` finding.

Codes (``severity``; thresholds are `CheckLimits` fields):

- ``joint_limit`` (error): a joint beyond its MJCF range by more than ``joint_limit_tolerance``.
- ``floor_penetration`` (error): the lowest foot contact point (sphere bottom) or a link origin
  below z = 0 by more than ``floor_penetration``.
- ``floating`` (warning): no foot contact point or link origin within ``floating_height`` of the
  floor for more than ``floating_seconds``.
- ``tilt`` (warning): the pelvis z axis tilted beyond ``tilt`` from vertical.
- ``start_pose`` (error): at frame 0 the pelvis is tilted beyond ``start_tilt`` (or upside
  down): no pose a robot starts a clip from — the typical sign of a misread root quaternion
  (x y z w read as w x y z or back). A clip that falls later (tilt mid-clip) stays a ``tilt``
  warning.
- ``joint_jump`` / ``root_jump`` / ``root_rotation_jump`` (error): one-frame changes beyond the
  limits (rad, m, rad).
- ``fk_mismatch`` (error): body columns disagree with FK of the joints and root
  (`motionref.validate.fk_consistency`).
- ``fps_mismatch``, ``joint_vel_mismatch``, ``body_vel_mismatch``: velocities vs. the derivative
  of the positions and the real frame rate (`motionref.validate.velocity_consistency`).
- ``quat_sign_flip`` (warning): a quaternion column changes sign between frames.
- ``self_collision`` (warning): non-adjacent links interpenetrate
  (`motionref.validate.self_collision`).
- ``non_finite``, ``joint_count``, ``body_indexes``, ``empty_motion`` (error): data the checks
  cannot use; ``load_error`` (error, from `iter_check`): a motion folder that does not load.

Frames are 0-based row indexes; a finding's ``frames = (start, end)`` is inclusive.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from functools import lru_cache, partial
from pathlib import Path
from typing import Any

import numpy as np

from motionref import quat
from motionref.datasets import BatchOptions, run_motions
from motionref.findings import Finding, format_frames
from motionref.io.folder import (
    MotionFormatError,
    MotionIOError,
    discover_motions,
    is_motion_folder,
    motion_from_scan,
    scan_folder,
)
from motionref.motion import FPS, Motion
from motionref.robot import g1
from motionref.robot.contact import foot_heights
from motionref.robot.kinematics import forward_kinematics
from motionref.robot.model import KinematicTree, default_tree, load_model
from motionref.validate.check_findings import (
    cap_findings,
    frame_segments,
    grow_segments,
    long_segments,
)
from motionref.validate.fk_consistency import check_fk
from motionref.validate.self_collision import SELF_COLLISION_DEPTH, SelfCollisionChecker
from motionref.validate.velocity_consistency import VelocityOptions, check_velocities


@dataclass(frozen=True)
class CheckLimits:
    """Thresholds of `check_motion` (m, rad, s)."""

    joint_limit_tolerance: float = 0.01
    """rad beyond the MJCF joint range before ``joint_limit`` (CSV rounding stays below)."""
    floor_penetration: float = 0.01
    """m below z = 0."""
    floating_height: float = 0.05
    """m above the floor."""
    floating_seconds: float = 1.0
    """s without floor contact."""
    tilt: float = math.radians(60.0)
    """rad between the pelvis z axis and vertical."""
    start_tilt: float = math.radians(60.0)
    """rad between the pelvis z axis and vertical at frame 0 (``start_pose``)."""
    joint_jump: float = 0.35
    """rad in one frame."""
    root_jump: float = 0.2
    """m in one frame."""
    root_rotation_jump: float = 0.5
    """rad in one frame."""
    fk_position: float = 0.02
    """m between a body column and FK of the joints and root."""
    fk_orientation: float = 0.1
    """rad between a body quaternion column and FK."""
    fps_tolerance: float = 0.1
    """Relative deviation of the estimated frame rate from 50 Hz."""
    self_collision_depth: float = SELF_COLLISION_DEPTH
    """m of interpenetration of two links."""
    max_findings_per_code: int = 10
    """Further findings of a code (per joint / body where it applies) are summarized."""


EVERY_FINDING = CheckLimits(max_findings_per_code=sys.maxsize)
"""Limits that list every finding with its own frames, no summary (``check --json``, and the
frames ``render`` / ``view --check`` mark: a summary's span would cover frames no finding does)."""


@dataclass
class MotionCheck:
    """The findings of one motion. ``frames`` is the motion's length (0 if it did not load)."""

    name: str
    findings: list[Finding] = field(default_factory=list)
    frames: int = 0
    path: Path | None = None

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == "error"]

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == "warning"]

    @property
    def clean(self) -> bool:
        return not self.findings

    def codes(self) -> list[str]:
        """Distinct finding codes in order of first appearance."""
        return list(dict.fromkeys(f.code for f in self.findings))

    def to_json(self) -> dict[str, Any]:
        """``{"name", "findings": [...]}`` (the ``motionref check --json`` entry)."""
        return {"name": self.name, "findings": [f.check_json() for f in self.findings]}


# ---- series shared with plots -------------------------------------------------------------------
def root_tilt(root_quat: np.ndarray) -> np.ndarray:
    """(T,) angle (rad) between the pelvis z axis and the world z axis."""
    q = quat.normalize(root_quat)
    cos = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def resolve_body_indexes(motion: Motion) -> list[int] | None:
    """The IsaacLab body index of each body column: ``motion.body_indexes``, else the standard
    set for 1 / 14 / 30 columns (root, tracking, all), else None."""
    if motion.body_indexes is not None:
        return list(motion.body_indexes)
    count = motion.num_bodies
    return {1: [0], len(g1.TRACKING_BODIES): list(g1.TRACKING_BODIES),
            g1.NUM_BODIES: list(range(g1.NUM_BODIES))}.get(count)


# ---- the checks --------------------------------------------------------------------------------
class _Usable:
    """The arrays of a motion the checks can use (finite, right shapes), with findings about the rest."""

    def __init__(self, motion: Motion) -> None:
        self.findings: list[Finding] = []
        self.frames = motion.frames
        arrays = {}
        for name, array in motion.arrays().items():
            if array.size == 0 or array.shape[0] != self.frames:
                continue
            finite = np.isfinite(array).reshape(array.shape[0], -1).all(axis=1)
            if not finite.all():
                rows = np.flatnonzero(~finite)
                self.findings.append(Finding(
                    code="non_finite", severity="error", frames=(int(rows[0]), int(rows[-1])),
                    message=f"{name} has NaN or infinite values in {len(rows)} frame(s); checks that need "
                    f"{name} are skipped", value=float(len(rows)), limit=0.0))
                continue
            arrays[name] = array
        self.joint_pos = arrays.get("joint_pos")
        self.joint_vel = arrays.get("joint_vel")
        for name in ("joint_pos", "joint_vel"):
            array = arrays.get(name)
            if array is not None and (array.ndim != 2 or array.shape[1] != g1.NUM_JOINTS):
                self.findings.append(Finding(
                    code="joint_count", severity="error",
                    message=f"{name} has {array.shape[1] if array.ndim == 2 else '?'} columns, not the "
                    f"{g1.NUM_JOINTS} G1 joints; joint checks are skipped"))
                setattr(self, name, None)
        self.body_pos = arrays.get("body_pos")
        self.body_quat = arrays.get("body_quat")
        self.body_lin_vel = arrays.get("body_lin_vel")
        self.body_ang_vel = arrays.get("body_ang_vel")
        self.indexes = resolve_body_indexes(motion)
        if self.body_pos is not None and self.body_pos.shape[1] == 0:
            self.body_pos = None
        if self.body_quat is not None and self.body_quat.shape[1] == 0:
            self.body_quat = None
        if self.body_pos is not None and self.indexes is not None:
            problem = None
            if len(self.indexes) != self.body_pos.shape[1]:
                problem = (f"metadata.txt lists {len(self.indexes)} body indexes for "
                           f"{self.body_pos.shape[1]} body column groups")
            elif any(not 0 <= i < g1.NUM_BODIES for i in self.indexes):
                problem = f"body indexes {self.indexes} are not all IsaacLab bodies 0..{g1.NUM_BODIES - 1}"
            elif self.indexes[0] != 0:
                problem = f"body indexes start with {self.indexes[0]}, so column group 0 is not the root"
            if problem:
                self.findings.append(Finding(code="body_indexes", severity="error",
                                             message=problem + "; the FK check is skipped"))
                self.indexes = None

    @property
    def root(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(T, 3) root position (m) and (T, 4) unit root quaternion, when both are present."""
        if self.body_pos is None or self.body_quat is None:
            return None
        return self.body_pos[:, 0], quat.normalize(self.body_quat[:, 0])


def _joint_limit_findings(joint_pos: np.ndarray, limits: CheckLimits) -> list[Finding]:
    lower, upper = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    below = lower - joint_pos
    above = joint_pos - upper
    findings = []
    for j in range(g1.NUM_JOINTS):
        for side, excess, bound in (("below its lower", below[:, j], lower[j]), ("above its upper", above[:, j], upper[j])):
            detected = frame_segments(excess > limits.joint_limit_tolerance, merge_gap=5)
            for start, end in grow_segments(detected, excess > 0.0):
                seg = excess[start : end + 1]
                peak = int(np.argmax(seg))
                findings.append(Finding(
                    code="joint_limit", severity="error", frames=(start, end),
                    message=f"{g1.JOINT_NAMES_ISAACLAB[j]} (IsaacLab column {j}) is up to {seg[peak]:.3f} rad "
                    f"({math.degrees(seg[peak]):.1f} deg) {side} limit {bound:.4f} rad at "
                    f"{format_frames((start, end))} (worst: {joint_pos[start + peak, j]:.3f} rad at frame "
                    f"{start + peak})",
                    value=float(seg[peak]), limit=float(bound), subject=g1.JOINT_NAMES_ISAACLAB[j]))
    if findings:
        reordered = joint_pos[:, g1.MUJOCO_TO_ISAACLAB]
        outside = (reordered < lower - limits.joint_limit_tolerance) | (reordered > upper + limits.joint_limit_tolerance)
        if not outside.any():
            hint = ("; read in MuJoCo order (q[:, MUJOCO_TO_ISAACLAB]) every joint is within its limits, "
                    "so joint_pos.csv is probably MuJoCo-ordered")
            findings = [replace(f, message=f.message + hint) for f in findings]
    return cap_findings(findings, limits.max_findings_per_code, "joint_limit", "joint-limit violations")


def _step_findings(
    step: np.ndarray, limit: float, code: str, describe: Callable[[float, int], str], subject: str | None = None,
) -> list[Finding]:
    """One ``code`` error per stretch where the one-frame change ``step[t]`` (frame t -> t + 1) is
    above ``limit``; ``describe(change, t)`` words the largest change of a stretch."""
    findings = []
    for start, end in frame_segments(step > limit, merge_gap=2):
        seg = step[start : end + 1]
        peak = int(np.argmax(seg))
        findings.append(Finding(code=code, severity="error", frames=(start, end + 1),
                                message=describe(float(seg[peak]), start + peak),
                                value=float(seg[peak]), limit=limit, subject=subject))
    return findings


def _jump_findings(joint_pos: np.ndarray, limits: CheckLimits) -> list[Finding]:
    step = np.abs(np.diff(joint_pos, axis=0))  # step[t] = |q[t+1] - q[t]|
    findings = []
    for j in np.flatnonzero((step > limits.joint_jump).any(axis=0)):
        name = g1.JOINT_NAMES_ISAACLAB[int(j)]
        findings += _step_findings(
            step[:, j], limits.joint_jump, "joint_jump",
            lambda change, t, name=name: (
                f"{name} jumps by {change:.3f} rad in one frame (frame {t} -> {t + 1}; limit "
                f"{limits.joint_jump:g} rad = {limits.joint_jump * FPS:.1f} rad/s at 50 Hz)"),
            name)
    return cap_findings(findings, limits.max_findings_per_code, "joint_jump", "joint jumps")


def _root_findings(root_pos: np.ndarray, root_quat: np.ndarray, limits: CheckLimits) -> list[Finding]:
    step = np.linalg.norm(np.diff(root_pos, axis=0), axis=1)
    dot = np.abs(np.sum(root_quat[1:] * root_quat[:-1], axis=1))
    angle = 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))
    return _step_findings(
        step, limits.root_jump, "root_jump",
        lambda change, t: (f"the root (pelvis) moves {change:.3f} m in one frame (frame {t} -> {t + 1}; "
                           f"limit {limits.root_jump:g} m = {limits.root_jump * FPS:.0f} m/s)"),
    ) + _step_findings(
        angle, limits.root_rotation_jump, "root_rotation_jump",
        lambda change, t: (f"the root (pelvis) turns {math.degrees(change):.0f} deg in one frame (frame {t} -> "
                           f"{t + 1}; limit {math.degrees(limits.root_rotation_jump):.0f} deg)"),
    )


def start_pose_finding(root_quat: np.ndarray, limits: CheckLimits | None = None) -> Finding | None:
    """The ``start_pose`` error when the pelvis at frame 0 is tilted past ``limits.start_tilt``.

    ``root_quat`` (T, 4) w x y z, world frame. None when the first frame is a pose to start from.
    """
    limits = CheckLimits() if limits is None else limits
    if root_quat.shape[0] == 0:
        return None
    tilt0 = float(root_tilt(root_quat[:1])[0])
    if tilt0 <= limits.start_tilt:
        return None
    how = "upside down" if tilt0 > math.radians(120.0) else "lying or toppling"
    return Finding(
        code="start_pose", severity="error", frames=(0, 0),
        message=f"the first frame is no pose a robot can start from: the pelvis is tilted {math.degrees(tilt0):.0f} deg "
        f"from upright ({how}; limit {math.degrees(limits.start_tilt):.0f} deg at frame 0). A root quaternion "
        "read in the wrong order (x y z w vs w x y z) looks like this: reconvert with the right --from",
        value=tilt0, limit=limits.start_tilt)


def _tilt_findings(root_quat: np.ndarray, limits: CheckLimits) -> list[Finding]:
    tilt = root_tilt(root_quat)
    findings = []
    for start, end in frame_segments(tilt > limits.tilt, merge_gap=10):
        peak = float(tilt[start : end + 1].max())
        findings.append(Finding(
            code="tilt", severity="warning", frames=(start, end),
            message=f"the pelvis is tilted up to {math.degrees(peak):.0f} deg from upright (limit "
            f"{math.degrees(limits.tilt):.0f} deg) at {format_frames((start, end))}. Crawling, lying "
            "down and falls are legitimate; otherwise check the root orientation (e.g. quaternions "
            "stored x, y, z, w instead of w, x, y, z)",
            value=peak, limit=limits.tilt))
    return cap_findings(findings, limits.max_findings_per_code, "tilt", "tilted stretches")


def _floor_findings(
    root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray | None, tree: KinematicTree,
    limits: CheckLimits, fps: float,
) -> list[Finding]:
    """``floor_penetration`` and ``floating`` from foot contact points and link origins."""
    if joint_pos is not None:
        feet = foot_heights(root_pos, root_quat, joint_pos, tree)  # (T, 2) left, right
        foot_low = feet.min(axis=1)
        foot_which = np.argmin(feet, axis=1)
        bodies, _ = forward_kinematics(root_pos, root_quat, joint_pos, None, tree)
        body_z = bodies[..., 2]  # (T, 30)
    else:
        foot_low = None
        foot_which = None
        body_z = root_pos[:, None, 2]
    findings: list[Finding] = []
    if foot_low is not None:
        detected = frame_segments(foot_low < -limits.floor_penetration, merge_gap=5)
        for start, end in grow_segments(detected, foot_low < -0.1 * limits.floor_penetration):
            seg = foot_low[start : end + 1]
            peak = int(np.argmin(seg))
            side = ("left", "right")[int(foot_which[start + peak])]
            findings.append(Finding(
                code="floor_penetration", severity="error", frames=(start, end),
                message=f"the lowest foot contact point is {-seg[peak] * 100:.1f} cm below the floor (z = 0; "
                f"limit {limits.floor_penetration * 100:.0f} cm) at {format_frames((start, end))} "
                f"(worst: {side} foot, frame {start + peak}); the root height or the joints are off",
                value=float(-seg[peak]), limit=limits.floor_penetration))
    body_low = body_z.min(axis=1)
    body_which = np.argmin(body_z, axis=1)
    detected = frame_segments(body_low < -limits.floor_penetration, merge_gap=5)
    for start, end in grow_segments(detected, body_low < -0.1 * limits.floor_penetration):
        seg = body_low[start : end + 1]
        peak = int(np.argmin(seg))
        name = g1.BODY_NAMES[int(body_which[start + peak])] if body_z.shape[1] == g1.NUM_BODIES else "pelvis"
        if foot_low is not None and (foot_low[start : end + 1] < -limits.floor_penetration).all() \
                and name in ("left_ankle_roll_link", "right_ankle_roll_link"):
            continue  # the foot finding says it
        findings.append(Finding(
            code="floor_penetration", severity="error", frames=(start, end),
            message=f"the origin of {name} is {-seg[peak] * 100:.1f} cm below the floor at "
            f"{format_frames((start, end))} (worst: frame {start + peak})",
            value=float(-seg[peak]), limit=limits.floor_penetration))
    if foot_low is None:  # without the joints the feet are unknown: no floating check
        return cap_findings(findings, limits.max_findings_per_code, "floor_penetration", "floor findings")
    lowest = np.minimum(foot_low, body_low)
    min_frames = int(math.floor(limits.floating_seconds * fps)) + 1
    for start, end in long_segments(lowest > limits.floating_height, min_frames):
        low = float(lowest[start : end + 1].min())
        findings.append(Finding(
            code="floating", severity="warning", frames=(start, end),
            message=f"no foot or link is within {limits.floating_height * 100:.0f} cm of the floor for "
            f"{(end - start + 1) / fps:.2f} s ({format_frames((start, end))}; lowest point "
            f"{low * 100:.1f} cm above it): the motion floats, or its root height is offset",
            value=low, limit=limits.floating_height))
    return cap_findings(findings, limits.max_findings_per_code, "floor_penetration", "floor findings")


def _sign_flip_findings(body_quat: np.ndarray, indexes: list[int] | None, limits: CheckLimits) -> list[Finding]:
    dots = np.sum(body_quat[1:] * body_quat[:-1], axis=-1)  # (T-1, Bq)
    norms = np.linalg.norm(body_quat[1:], axis=-1) * np.linalg.norm(body_quat[:-1], axis=-1)
    flips = dots < -0.5 * norms  # the same rotation (nearly) with the opposite sign
    findings = []
    for column in np.flatnonzero(flips.any(axis=0)):
        where = np.flatnonzero(flips[:, column])
        label = (g1.BODY_NAMES[indexes[column]] if indexes is not None and column < len(indexes)
                 else f"column group {column}")
        findings.append(Finding(
            code="quat_sign_flip", severity="warning", frames=(int(where[0]), int(where[-1]) + 1),
            message=f"body_quat column group {column} ({label}) changes sign {len(where)} time(s), first "
            f"between frames {where[0]} and {where[0] + 1}: the same rotation, but the stack's "
            "angular velocity (no sign check) reverses there; make the quaternions sign-continuous",
            value=float(len(where)), limit=0.0))
    return cap_findings(findings, limits.max_findings_per_code, "quat_sign_flip", "columns with sign flips")


def check_motion(
    motion: Motion,
    *,
    tree: KinematicTree | None = None,
    limits: CheckLimits | None = None,
    collisions: SelfCollisionChecker | None | bool = True,
) -> list[Finding]:
    """Physical-plausibility findings of one motion, grouped by check (each by frame).

    Args:
        motion: the motion (arrays as in `Motion`; joints IsaacLab order).
        tree: kinematic tree for FK (default: the bundled SONIC G1).
        limits: thresholds (default `CheckLimits()`).
        collisions: a `SelfCollisionChecker` to reuse, True to build one, False / None to skip
            the self-collision check.
    """
    tree = default_tree() if tree is None else tree
    limits = CheckLimits() if limits is None else limits
    data = _Usable(motion)
    findings = list(data.findings)
    if data.frames == 0:
        return findings + [Finding(code="empty_motion", severity="error",
                                   message="the motion has no frames (no data rows)", value=0.0, limit=1.0)]
    max_n = limits.max_findings_per_code
    findings += smpl_count_findings(motion)
    if data.joint_pos is not None:
        findings += _joint_limit_findings(data.joint_pos, limits)
        findings += _jump_findings(data.joint_pos, limits)
    root = data.root
    if root is not None:
        root_pos, root_quat = root
        findings += _root_findings(root_pos, root_quat, limits)
        start = start_pose_finding(root_quat, limits)
        findings += [start] if start is not None else []
        findings += _tilt_findings(root_quat, limits)
        findings += _floor_findings(root_pos, root_quat, data.joint_pos, tree, limits, FPS)
        if data.joint_pos is not None and data.indexes is not None:
            findings += check_fk(data.body_pos, data.body_quat, data.joint_pos, data.indexes, tree,
                                 limits.fk_position, limits.fk_orientation, max_n)
    if data.body_quat is not None:
        findings += _sign_flip_findings(data.body_quat, data.indexes, limits)
    findings += check_velocities(
        data.joint_pos, data.joint_vel, data.body_pos, data.body_lin_vel, data.body_quat,
        data.body_ang_vel, data.indexes, VelocityOptions(FPS, limits.fps_tolerance, max_n))
    if collisions and data.joint_pos is not None:
        checker = collisions if isinstance(collisions, SelfCollisionChecker) else SelfCollisionChecker(
            limits.self_collision_depth)
        root_pos, root_quat = root if root is not None else (None, None)
        findings += checker.findings(data.joint_pos, root_pos, root_quat, max_n)
    return findings


def smpl_count_findings(motion: Motion) -> list[Finding]:
    """A ``smpl_count`` warning per SMPL file whose rows hold other than 24 joints / 21 poses: the
    stack's SMPL terms read 72 / 63 values a frame with the file's stride and misalign silently."""
    out = []
    for array, file, expected, what in ((motion.smpl_joint, "smpl_joint.csv", 24, "joints"),
                                        (motion.smpl_pose, "smpl_pose.csv", 21, "poses")):
        if array is not None and array.ndim == 3 and array.shape[1] not in (0, expected):
            out.append(Finding(
                code="smpl_count", file=file, severity="warning",
                message=f"{file} has {array.shape[1]} SMPL {what} a row; the stack's SMPL terms read "
                        f"{expected} ({3 * expected} values a frame), so they misalign silently"))
    return out


# ---- folders -----------------------------------------------------------------------------------
def motion_folders(path: str | os.PathLike[str]) -> list[Path]:
    """``path`` itself when it is a motion folder, else the motions of the dataset folder."""
    path = Path(path)
    if not path.exists():
        raise MotionIOError(f"{path}: no such directory")
    if not path.is_dir():
        raise MotionIOError(f"{path}: not a directory")
    return [path] if is_motion_folder(path) else discover_motions(path)


def load_error_check(folder: Path, error: Exception) -> MotionCheck:
    """The `MotionCheck` of a motion that cannot be loaded: one ``load_error`` finding."""
    if isinstance(error, MotionFormatError):
        reasons = "; ".join(str(f) for f in error.findings[:3])
        more = f" (+{len(error.findings) - 3} more)" if len(error.findings) > 3 else ""
        text = f"cannot load the motion: {reasons}{more}"
    else:
        text = f"cannot load the motion: {error}"
    return MotionCheck(folder.name, [Finding(code="load_error", severity="error", message=text)], 0, folder)


def iter_check(
    path: str | os.PathLike[str],
    *,
    tree: KinematicTree | None = None,
    limits: CheckLimits | None = None,
    self_collision: bool = True,
) -> Iterator[tuple[MotionCheck, Motion | None]]:
    """Check every motion of a dataset (or one motion folder), in name order.

    Yields ``(check, motion)``; ``motion`` is None when it could not be loaded. Raises
    `MotionIOError` when ``path`` is missing or not a directory.
    """
    limits = CheckLimits() if limits is None else limits
    collisions = SelfCollisionChecker(limits.self_collision_depth) if self_collision else None
    for folder in motion_folders(path):
        try:
            motion = motion_from_scan(scan_folder(folder))
        except (MotionFormatError, OSError, ValueError) as error:
            yield load_error_check(folder, error), None
            continue
        findings = check_motion(motion, tree=tree, limits=limits, collisions=collisions or False)
        yield MotionCheck(motion.name, findings, motion.frames, folder), motion


@lru_cache(maxsize=4)
def tree_for(model_path: str | None) -> KinematicTree:
    """The kinematic tree of ``model_path`` (None: the bundled model), built once per process."""
    return default_tree() if model_path is None else KinematicTree.from_model(load_model(model_path))


@lru_cache(maxsize=2)
def _collision_checker(depth: float) -> SelfCollisionChecker:
    return SelfCollisionChecker(depth)


@dataclass(frozen=True)
class CheckOptions:
    """What `check_folder` / `check_dataset` check a motion with (picklable: the executor's
    workers get it)."""

    model_path: str | os.PathLike[str] | None = None
    """The MJCF whose kinematic tree FK uses (None: the bundled G1)."""
    limits: CheckLimits = field(default_factory=CheckLimits)
    """The thresholds (m, rad, s; see `CheckLimits`)."""
    self_collision: bool = True
    """Run the ``self_collision`` check (link interpenetration, bundled primitive model)."""


def check_folder(
    folder: Path, options: CheckOptions | None = None, *, keep_motion: bool = False,
) -> tuple[MotionCheck, Motion | None]:
    """Check one motion folder: ``(check, motion)`` (``motion`` only when ``keep_motion`` and it
    loaded). A motion that cannot be loaded gives one ``load_error`` finding. Picklable with
    `functools.partial`, so `motionref.executor.run_batch` can run it anywhere."""
    options = CheckOptions() if options is None else options
    limits = options.limits
    try:
        motion = motion_from_scan(scan_folder(folder))
    except (MotionFormatError, OSError, ValueError) as error:
        return load_error_check(folder, error), None
    collisions = _collision_checker(limits.self_collision_depth) if options.self_collision else False
    tree = tree_for(None if options.model_path is None else os.fspath(options.model_path))
    findings = check_motion(motion, tree=tree, limits=limits, collisions=collisions)
    return MotionCheck(motion.name, findings, motion.frames, folder), (motion if keep_motion else None)


def every_finding(check: MotionCheck, motion: Motion, options: CheckOptions | None = None) -> list[Finding]:
    """Every finding of ``motion`` with its own frames, for marking frames (report plots, contact
    sheets): ``check.findings`` when no code was summarized, else the motion checked again with
    no cap. A summary finding ("N more ...") spans the first to the last frame of the findings it
    stands for, so shading its span would mark frames that no finding covers."""
    options = CheckOptions() if options is None else options
    cap = options.limits.max_findings_per_code
    counts: dict[str, int] = {}
    for finding in check.findings:
        counts[finding.code] = counts.get(finding.code, 0) + 1
    if all(n <= cap for n in counts.values()):  # a summarized code has cap + 1 findings or more
        return list(check.findings)
    limits = replace(options.limits, max_findings_per_code=sys.maxsize)
    collisions = _collision_checker(limits.self_collision_depth) if options.self_collision else False
    tree = tree_for(None if options.model_path is None else os.fspath(options.model_path))
    return check_motion(motion, tree=tree, limits=limits, collisions=collisions)


def check_dataset(
    path: str | os.PathLike[str],
    options: CheckOptions | None = None,
    batch: BatchOptions = BatchOptions(),
    progress: Callable[[str], None] | None = None,
    *,
    keep_motions: bool = False,
) -> list[tuple[MotionCheck, Motion | None]]:
    """Check every motion of a dataset (or one motion folder) on `motionref.executor.run_batch`:
    ``(check, motion)`` in name order, the same whatever runs them (``motion`` only with
    ``keep_motions``). Raises `MotionIOError` when ``path`` is missing or not a directory.

    ``options``: the model, thresholds and self-collision switch (default `CheckOptions()`);
    ``batch``: jobs and executor; ``progress(name)`` per motion."""
    folders = motion_folders(path)
    work = partial(check_folder, options=options, keep_motion=keep_motions)
    outcomes = run_motions(work, folders, [f.name for f in folders], batch, progress)
    return [o.value if o.value is not None else (load_error_check(f, RuntimeError(o.error)), None)
            for f, o in zip(folders, outcomes, strict=True)]


def check_path(path: str | os.PathLike[str], **options: Any) -> list[MotionCheck]:
    """`iter_check` collected into a list (motions are not kept)."""
    return [check for check, _ in iter_check(path, **options)]


__all__ = [
    "EVERY_FINDING",
    "CheckLimits",
    "CheckOptions",
    "MotionCheck",
    "check_motion",
    "check_dataset",
    "check_folder",
    "check_path",
    "every_finding",
    "iter_check",
    "motion_folders",
    "resolve_body_indexes",
    "root_tilt",
    "start_pose_finding",
]
