"""Edit robot reference motions: trim, concatenate, mirror, ground, recenter, re-time, pad.

Every function is pure (returns a new `Motion`, never changes its input) and works on the
motion's joint angles (29, IsaacLab order) and root pose (body column group 0: pelvis position,
world frame, m; orientation (w, x, y, z)). Afterwards the body poses are recomputed with the
deployment stack's FK for the motion's body set (its ``body_indexes``; without them 30 column
groups mean all bodies, else the 14 tracking bodies), and every velocity (``joint_vel``,
``body_lin_vel``, ``body_ang_vel``) with the stack's filtered differences at the motion's fps.
Root quaternions are made sign-continuous in time (same rotations) so angular velocities are
right. ``info["edits"]`` gets one entry per edit: ``{"op", "params", "source"}`` (the source
motion's name and frame count); ``info.txt`` shows it.

SMPL arrays (``smpl_joint``, ``smpl_pose``) are kept by the time-only edits (`trim`, `speed`)
and dropped by the others (their frame is not the robot's); the edit entry says so.

World frame: Z up, X forward, Y left; the floor is z = 0. Heading = atan2 of the root's rotated +X
axis (CONVENTIONS.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from motionref import quat
from motionref.errors import MotionIOError, UsageError
from motionref.generate import minimum_jerk
from motionref.io.folder import is_motion_folder, load_motion, save_motion
from motionref.io.limits import check_frames
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.contact import lowest_foot_height
from motionref.robot.kinematics import recompute_bodies, resample

EDIT_OPS: tuple[str, ...] = ("trim", "concat", "mirror", "ground", "recenter", "speed", "pad")
"""The edit operations (names used in ``info["edits"]`` and by ``motionref edit``)."""


class EditError(UsageError):
    """An edit that cannot be done (bad range or factor, a motion without joints or root pose)."""


# ---- common --------------------------------------------------------------------------------------
def _check_robot_motion(motion: Motion, op: str) -> None:
    """Raise `EditError` unless ``motion`` has (T, 29) joint angles and a root pose, T >= 1."""
    label = f"{op}: motion {motion.name!r}"
    if motion.joint_pos is None:
        raise EditError(f"{label} has no joint_pos (joint_pos.csv): nothing to edit")
    if motion.joint_pos.ndim != 2 or motion.joint_pos.shape[1] != g1.NUM_JOINTS:
        raise EditError(f"{label} has {motion.num_joints} joints; edits need the G1's {g1.NUM_JOINTS}")
    if motion.root_pos is None or motion.root_quat is None:
        missing = " and ".join(n for n, a in (("body_pos.csv", motion.root_pos),
                                              ("body_quat.csv", motion.root_quat)) if a is None)  # fmt: skip
        raise EditError(f"{label} has no root pose ({missing} missing): edits need the pelvis trajectory")
    if motion.body_indexes and motion.body_indexes[0] != 0:
        raise EditError(
            f"{label}: body_indexes start with {motion.body_indexes[0]}, so column group 0 is not the root"
        )
    if motion.frames < 1:
        raise EditError(f"{label} has no frames")
    if not np.isfinite(motion.joint_pos).all() or not np.isfinite(motion.root_pos).all() or not np.isfinite(
        motion.root_quat
    ).all():
        raise EditError(f"{label} has non-finite joint angles or root pose values (run motionref validate)")


def body_set(motion: Motion) -> list[int]:
    """The IsaacLab bodies an edited motion stores: ``body_indexes``, else all 30 bodies when the
    motion has 30 column groups, the root alone for 1, else the 14 tracking bodies."""
    if motion.body_indexes:
        return list(motion.body_indexes)
    return {g1.NUM_BODIES: list(g1.BODY_SETS["all"]), 1: [0]}.get(motion.num_bodies, list(g1.TRACKING_BODIES))


def _source(motion: Motion) -> str:
    return f"{motion.name} ({motion.frames} frames)"


def _record(op: str, params: dict[str, Any], source: str | list[str]) -> dict[str, Any]:
    """How an edit is recorded in ``info["edits"]``: the op, its parameters, its source(s)."""
    return {"op": op, "params": params, "source": source}


def _finish(
    template: Motion,
    joint_pos: np.ndarray,
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    *,
    edit: dict[str, Any],
    smpl: tuple[np.ndarray | None, np.ndarray | None] | None = None,
    fps: float | None = None,
) -> Motion:
    """The edited motion: FK bodies and velocities recomputed, the edit recorded in ``info``."""
    dropped = [n for n in ("smpl_joint", "smpl_pose") if getattr(template, n) is not None and smpl is None]
    smpl_joint, smpl_pose = smpl if smpl is not None else (None, None)
    entry = dict(edit)
    if dropped:
        entry["dropped"] = dropped
    info = dict(template.info)
    info["edits"] = [*template.info.get("edits", []), entry]
    staged = Motion(
        name=template.name,
        fps=template.fps if fps is None else fps,
        joint_pos=np.asarray(joint_pos, dtype=np.float64),
        body_pos=np.asarray(root_pos, dtype=np.float64)[:, None, :],
        body_quat=quat.make_continuous(np.asarray(root_quat, dtype=np.float64))[:, None, :],
        smpl_joint=smpl_joint,
        smpl_pose=smpl_pose,
        body_indexes=[0],
        info=info,
    )
    return recompute_bodies(staged, bodies=body_set(template), velocities="filtered")


def _z_rotation(angle: np.ndarray | float) -> np.ndarray:
    return quat.from_z_angle(np.asarray(angle, dtype=np.float64))


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


# ---- trim ----------------------------------------------------------------------------------------
def trim(motion: Motion, start_frame: int, end_frame: int) -> Motion:
    """Frames ``start_frame`` .. ``end_frame`` (both included, 0-based) of ``motion``.

    Joint angles and the root pose of those rows are kept exactly; body poses and velocities are
    recomputed (the velocities near the new ends differ from the source's: the filter window is
    clamped there). Raises `EditError` for a range outside 0 .. frames - 1 or start > end.
    """
    _check_robot_motion(motion, "trim")
    frames = motion.frames
    for label, value in (("start_frame", start_frame), ("end_frame", end_frame)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise EditError(f"trim: {label} must be an integer frame index, got {value!r}")
    if not 0 <= start_frame <= end_frame <= frames - 1:
        raise EditError(
            f"trim: frames {start_frame}..{end_frame} are out of range for {motion.name!r}, which has "
            f"frames 0..{frames - 1} (start <= end, both included)"
        )
    rows = slice(int(start_frame), int(end_frame) + 1)
    smpl = (
        None if motion.smpl_joint is None else motion.smpl_joint[rows].copy(),
        None if motion.smpl_pose is None else motion.smpl_pose[rows].copy(),
    )
    return _finish(motion, motion.joint_pos[rows], motion.root_pos[rows], motion.root_quat[rows], edit=_record("trim", {"start_frame": int(start_frame), "end_frame": int(end_frame)}, _source(motion)), smpl=smpl)


def trim_seconds(motion: Motion, start_seconds: float, end_seconds: float) -> Motion:
    """The frames whose time f / fps lies in [start_seconds, end_seconds] (s), as `trim`.

    ``end_seconds`` may be up to the motion's duration (frames / fps); it then ends at the last
    frame. Raises `EditError` for a range outside the motion or holding no frame.
    """
    _check_robot_motion(motion, "trim")
    fps = motion.fps
    if not (math.isfinite(start_seconds) and math.isfinite(end_seconds)):
        raise EditError(f"trim: seconds must be finite, got {start_seconds!r}..{end_seconds!r}")
    if start_seconds < 0 or end_seconds > motion.duration + 1e-9 or start_seconds > end_seconds:
        raise EditError(
            f"trim: {start_seconds:g} s .. {end_seconds:g} s is out of range for {motion.name!r} "
            f"(0 .. {motion.duration:g} s, start <= end)"
        )
    start = math.ceil(start_seconds * fps - 1e-9)
    end = min(math.floor(end_seconds * fps + 1e-9), motion.frames - 1)
    if start > end:
        raise EditError(f"trim: no frame lies in {start_seconds:g} s .. {end_seconds:g} s at {fps:g} Hz")
    return trim(motion, start, end)


# ---- concat --------------------------------------------------------------------------------------
def blend_frames(blend_seconds: float, fps: float) -> int:
    """Overlap frames of a cross-fade of ``blend_seconds`` (s) at ``fps`` (Hz): round(s * fps)."""
    return int(round(blend_seconds * fps))


def concat_length(frame_counts: Sequence[int], blend_seconds: float, fps: float = 50.0) -> int:
    """Frames of `concat` of clips with these frame counts: sum - (clips - 1) * overlap frames."""
    return int(sum(frame_counts)) - (len(frame_counts) - 1) * blend_frames(blend_seconds, fps)


def _ramp_in(tau: np.ndarray, start: int, overlap: int) -> np.ndarray:
    """Weight of a clip starting at output frame ``start``: (tau - start + 1) / (overlap + 1), clipped."""
    return np.clip((tau - start + 1.0) / (overlap + 1.0), 0.0, 1.0)


def concat(motions: Sequence[Motion], blend_seconds: float = 0.0) -> Motion:
    """Play ``motions`` one after the other, cross-fading each seam over ``blend_seconds`` (s).

    Seams: the last n = round(blend_seconds * fps) frames of a clip and the first n of the next
    are played together (the next clip's weight ramps (k + 1) / (n + 1), k = 0 .. n - 1), so the
    result has ``sum(frames) - (clips - 1) * n`` frames (`concat_length`). Joint angles and root
    height cross-fade linearly, the root's tilt (orientation without heading) by slerp.

    Re-basing: each next clip is rotated about Z and translated so that its root x, y and heading
    continue from where the previous clip ends. The root path is integrated from per-frame
    displacements expressed in the root's heading frame (and per-frame heading changes), which
    cross-fade like the joints; a clip's own path is reproduced exactly (up to that rigid
    re-basing) outside the seams, and with n = 0 the step across a seam is the mean of the two
    clips' end steps. The first clip keeps its world placement.

    The result has the first motion's name, fps, body set and info. All motions need the same
    fps, 29 joint angles and a root pose; the first and last clip at least n frames, the others
    at least 2 n. Raises `EditError` otherwise.
    """
    motions = list(motions)
    if not motions:
        raise EditError("concat: no motions given")
    for m in motions:
        _check_robot_motion(m, "concat")
    if not math.isfinite(blend_seconds) or blend_seconds < 0:
        raise EditError(f"concat: blend_seconds must be >= 0, got {blend_seconds!r}")
    fps = motions[0].fps
    for m in motions[1:]:
        if abs(m.fps - fps) > 1e-9:
            raise EditError(
                f"concat: {m.name!r} is at {m.fps:g} Hz, {motions[0].name!r} at {fps:g} Hz; resample first"
            )
    n = blend_frames(blend_seconds, fps)
    last = len(motions) - 1
    for i, m in enumerate(motions):
        need = n * (2 if 0 < i < last else 1) if last > 0 else 0
        if m.frames < need:
            raise EditError(
                f"concat: {m.name!r} has {m.frames} frames; a {blend_seconds:g} s blend ({n} frames) "
                f"needs at least {need} for this clip"
            )
    counts = [m.frames for m in motions]
    starts = np.concatenate([[0], np.cumsum(np.array(counts[:-1]) - n)]).astype(int)
    total = check_frames(concat_length(counts, blend_seconds, fps), f"concat of {len(counts)} clips")

    def weights(i: int, tau: np.ndarray) -> np.ndarray:
        w = np.ones_like(tau) if i == 0 else _ramp_in(tau, int(starts[i]), n)
        if i < last:
            w = w * (1.0 - _ramp_in(tau, int(starts[i + 1]), n))
        return w

    joint_pos = np.zeros((total, g1.NUM_JOINTS))
    height = np.zeros(total)
    tilt = np.zeros((total, 4))
    local_step = np.zeros((max(total - 1, 0), 2))
    heading_step = np.zeros(max(total - 1, 0))
    first_heading = 0.0
    for i, m in enumerate(motions):
        frames = m.frames
        q = quat.make_continuous(quat.normalize(m.root_quat))
        psi = quat.heading(q)
        if i == 0:
            first_heading = float(psi[0])
        clip_tilt = quat.make_continuous(quat.mul(_z_rotation(-psi), q))
        own = np.arange(starts[i], starts[i] + frames)
        w = weights(i, own.astype(np.float64))
        joint_pos[own] += w[:, None] * m.joint_pos
        height[own] += w * m.root_pos[:, 2]
        # tilt: the first n frames of clip i > 0 slerp from the previous clip's (already written)
        if i > 0 and n > 0:
            ramp = (np.arange(n) + 1.0) / (n + 1.0)
            tilt[own[:n]] = quat.slerp(tilt[own[:n]], clip_tilt[:n], ramp)
            tilt[own[n:]] = clip_tilt[n:]
        else:
            tilt[own] = clip_tilt
        # per-step displacement in the heading frame of the step's first frame, and heading change
        if frames >= 2:
            step_xy = quat.rotate(_z_rotation(-psi[:-1]), np.diff(m.root_pos, axis=0))[:, :2]
            step_psi = _wrap(np.diff(psi))
        else:
            step_xy, step_psi = np.zeros((1, 2)), np.zeros(1)
        lo = max(int(starts[i]) - 1, 0)
        hi = min(int(starts[i]) + frames, total - 1)  # steps lo .. hi - 1 (o -> o + 1)
        if hi > lo:
            steps = np.arange(lo, hi)
            ws = weights(i, steps + 0.5)
            k = np.clip(steps - starts[i], 0, len(step_psi) - 1)
            local_step[steps] += ws[:, None] * step_xy[k]
            heading_step[steps] += ws * step_psi[k]
    psi_out = first_heading + np.concatenate([[0.0], np.cumsum(heading_step)])
    world_step = quat.rotate(_z_rotation(psi_out[:-1]), np.c_[local_step, np.zeros(len(local_step))])
    root_pos = np.zeros((total, 3))
    root_pos[:, :2] = motions[0].root_pos[0, :2] + np.concatenate([[[0.0, 0.0]], np.cumsum(world_step[:, :2], axis=0)])
    root_pos[:, 2] = height
    root_quat = quat.mul(_z_rotation(psi_out), quat.normalize(tilt))
    return _finish(motions[0], joint_pos, root_pos, root_quat, edit=_record("concat", {"blend_seconds": float(blend_seconds), "blend_frames": n}, [_source(m) for m in motions]))


# ---- mirror --------------------------------------------------------------------------------------
def _mirror_map() -> tuple[np.ndarray, np.ndarray]:
    """IsaacLab column of each joint's mirror partner, and the sign (-1 for roll and yaw joints)."""
    names = g1.JOINT_NAMES_ISAACLAB
    index = {n: i for i, n in enumerate(names)}
    partner = np.empty(len(names), dtype=np.intp)
    sign = np.ones(len(names))
    for i, name in enumerate(names):
        if name.startswith("left_"):
            other = "right_" + name[len("left_"):]
        elif name.startswith("right_"):
            other = "left_" + name[len("right_"):]
        else:
            other = name
        partner[i] = index[other]
        if name.endswith("roll") or name.endswith("yaw"):
            sign[i] = -1.0
    return partner, sign


MIRROR_PARTNER, MIRROR_SIGN = _mirror_map()
"""``mirrored[:, i] = MIRROR_SIGN[i] * joint_pos[:, MIRROR_PARTNER[i]]`` (IsaacLab order)."""


def mirror_joint_pos(joint_pos: np.ndarray) -> np.ndarray:
    """(T, 29) joint angles of the left-right mirror image: partners swapped, roll and yaw negated."""
    return np.asarray(joint_pos)[..., MIRROR_PARTNER] * MIRROR_SIGN


def mirror(motion: Motion) -> Motion:
    """The motion reflected in the world XZ plane (left and right swapped).

    Every ``left_*`` joint takes its ``right_*`` partner's angle and vice versa; joints whose
    name ends in roll or yaw (the waist's included) change sign, pitch joints, knees and elbows
    keep it. Root position (x, y, z) -> (x, -y, z), root orientation (w, x, y, z) ->
    (w, -x, y, -z). Mirroring twice gives the input back.
    """
    _check_robot_motion(motion, "mirror")
    root_pos = motion.root_pos * np.array([1.0, -1.0, 1.0])
    root_quat = motion.root_quat * np.array([1.0, -1.0, 1.0, -1.0])
    return _finish(motion, mirror_joint_pos(motion.joint_pos), root_pos, root_quat, edit=_record("mirror", {}, _source(motion)))


# ---- ground / recenter ---------------------------------------------------------------------------
def ground(motion: Motion, per_frame: bool = False) -> Motion:
    """Shift the root height so the feet touch the floor z = 0.

    The lowest foot contact point (bottom of the foot contact spheres, `motionref.robot.contact`,
    from FK) over the whole clip is moved to z = 0 by one vertical shift; with ``per_frame`` the
    shift is per frame, so in every frame the lowest point of either foot is at z = 0 (jumps and
    flight phases are lost).
    """
    _check_robot_motion(motion, "ground")
    lowest = lowest_foot_height(motion.root_pos, motion.root_quat, motion.joint_pos)
    shift = -lowest if per_frame else np.full(motion.frames, -float(lowest.min()))
    root_pos = motion.root_pos.copy()
    root_pos[:, 2] += shift
    params: dict[str, Any] = {"per_frame": bool(per_frame)}
    if not per_frame:
        params["shift_m"] = round(float(shift[0]), 6)
    return _finish(motion, motion.joint_pos, root_pos, motion.root_quat, edit=_record("ground", params, _source(motion)))


def recenter(motion: Motion) -> Motion:
    """Move the motion rigidly so its first root is at x = y = 0 with heading 0.

    One rotation about Z by minus the first frame's heading and one horizontal translation apply
    to every frame; heights and the motion's shape are unchanged.
    """
    _check_robot_motion(motion, "recenter")
    first_heading = float(quat.heading(motion.root_quat[0]))
    turn = _z_rotation(-first_heading)
    origin = np.array([motion.root_pos[0, 0], motion.root_pos[0, 1], 0.0])
    root_pos = quat.rotate(turn, motion.root_pos - origin)
    root_quat = quat.mul(turn, motion.root_quat)
    return _finish(motion, motion.joint_pos, root_pos, root_quat, edit=_record("recenter", {"moved_xy_m": [round(float(v), 6) for v in -origin[:2]],
                           "turned_rad": round(-first_heading, 6)}, _source(motion)))


# ---- speed ---------------------------------------------------------------------------------------
def speed(motion: Motion, factor: float) -> Motion:
    """Play the motion ``factor`` times as fast (0.5: twice as long), at the same fps.

    The clip is read as if recorded at ``fps * factor`` and resampled to ``fps``
    (`motionref.robot.kinematics.resample`: joints and positions linearly, orientations by slerp),
    so the span (frames - 1) / fps becomes span / factor: frames = floor((T - 1) / factor) + 1.
    Raises `EditError` for a factor that is not a positive finite number.
    """
    _check_robot_motion(motion, "speed")
    if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not math.isfinite(factor) or factor <= 0:
        raise EditError(f"speed: factor must be a positive number (2 = twice as fast), got {factor!r}")
    check_frames(np.floor(max(motion.frames - 1, 0) / factor) + 1, f"speed --factor {factor:g} of {motion.frames} frames")
    staged = Motion(
        name=motion.name,
        fps=motion.fps * factor,
        joint_pos=motion.joint_pos,
        body_pos=motion.root_pos[:, None, :],
        body_quat=quat.make_continuous(motion.root_quat)[:, None, :],
        smpl_joint=motion.smpl_joint,
        smpl_pose=motion.smpl_pose,
        body_indexes=[0],
    )
    timed = resample(staged, target_fps=motion.fps)
    smpl = None
    if motion.smpl_joint is not None or motion.smpl_pose is not None:
        smpl = (timed.smpl_joint, timed.smpl_pose)
    return _finish(motion, timed.joint_pos, timed.root_pos, timed.root_quat, edit=_record("speed", {"factor": float(factor)}, _source(motion)), smpl=smpl)


# ---- pad -----------------------------------------------------------------------------------------
def default_standing_root(root_pos: np.ndarray, root_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root pose of the default standing pose over the floor point below ``root_pos``.

    Same x, y and heading as the given root pose (3,), (4,), upright, pelvis at
    `g1.STANDING_PELVIS_HEIGHT` (the default pose's feet then touch z = 0).
    """
    pos = np.array([root_pos[0], root_pos[1], g1.STANDING_PELVIS_HEIGHT])
    return pos, quat.heading_quat(quat.normalize(root_quat))


def pad(motion: Motion, from_default_seconds: float = 1.0, to_default_seconds: float = 1.0) -> Motion:
    """Blend in from the default standing pose before the clip and out to it after the clip.

    ``round(from_default_seconds * fps)`` frames are prepended: the first is exactly the default
    pose (CONVENTIONS.md) standing upright over the clip's first root x, y with its heading, pelvis
    at `g1.STANDING_PELVIS_HEIGHT` (floor z = 0); they blend towards the clip's first frame with a
    minimum-jerk weight (joints and root height linearly, orientation by slerp), the clip follows.
    Likewise ``round(to_default_seconds * fps)`` frames are appended, the last exactly the default
    pose over the clip's last root x, y and heading. The root x, y stay fixed during a pad.
    """
    _check_robot_motion(motion, "pad")
    for label, value in (("from_default_seconds", from_default_seconds), ("to_default_seconds", to_default_seconds)):
        if not math.isfinite(value) or value < 0:
            raise EditError(f"pad: {label} must be >= 0 seconds, got {value!r}")
    check_frames(motion.frames + round(from_default_seconds * motion.fps) + round(to_default_seconds * motion.fps),
                 f"pad of {from_default_seconds:g} s + {to_default_seconds:g} s on {motion.frames} frames")
    before = int(round(from_default_seconds * motion.fps))
    after = int(round(to_default_seconds * motion.fps))
    default = np.asarray(g1.DEFAULT_JOINT_POS_ISAACLAB, dtype=np.float64)
    parts_joint, parts_pos, parts_quat = [], [], []
    if before:
        w = minimum_jerk(np.arange(before) / before)  # weight of the clip's first frame: 0 .. < 1
        pos0, quat0 = default_standing_root(motion.root_pos[0], motion.root_quat[0])
        parts_joint.append(default + w[:, None] * (motion.joint_pos[0] - default))
        parts_pos.append(pos0 + w[:, None] * (motion.root_pos[0] - pos0))
        parts_quat.append(quat.slerp(np.broadcast_to(quat0, (before, 4)),
                                     np.broadcast_to(motion.root_quat[0], (before, 4)), w))  # fmt: skip
    parts_joint.append(motion.joint_pos)
    parts_pos.append(motion.root_pos)
    parts_quat.append(motion.root_quat)
    if after:
        w = minimum_jerk(np.arange(1, after + 1) / after)  # weight of the default pose: > 0 .. 1
        pos1, quat1 = default_standing_root(motion.root_pos[-1], motion.root_quat[-1])
        parts_joint.append(motion.joint_pos[-1] + w[:, None] * (default - motion.joint_pos[-1]))
        parts_pos.append(motion.root_pos[-1] + w[:, None] * (pos1 - motion.root_pos[-1]))
        parts_quat.append(quat.slerp(np.broadcast_to(motion.root_quat[-1], (after, 4)),
                                     np.broadcast_to(quat1, (after, 4)), w))  # fmt: skip
    joint_pos = np.concatenate(parts_joint)
    # the interpolated ends are exact: the first / last frames are the default pose itself
    if before:
        joint_pos[0] = default
    if after:
        joint_pos[-1] = default
    return _finish(motion, joint_pos, np.concatenate(parts_pos), np.concatenate(parts_quat), edit=_record("pad", {"from_default_seconds": float(from_default_seconds), "from_default_frames": before,
                           "to_default_seconds": float(to_default_seconds), "to_default_frames": after}, _source(motion)))


# ---- an edit as data -----------------------------------------------------------------------------
EDIT_OPS = ("trim", "trim_seconds", "concat", "mirror", "ground", "recenter", "speed", "pad")


class EditOp:
    """One edit as data — picklable, so a dataset can be edited on `motionref.executor`.

    ``EditOp("trim", start_frame=0, end_frame=None)`` then ``op([motion])``: the motions in play
    order (one for every op but ``concat``). Omitted ends mean "to the end": ``end_frame`` None =
    the last frame, ``end_seconds`` None = the duration.
    """

    def __init__(self, name: str, **params: Any) -> None:
        if name not in EDIT_OPS:
            raise ValueError(f"unknown edit {name!r}; known: {', '.join(EDIT_OPS)}")
        self.name = name
        self.params = params

    def __call__(self, motions: Sequence[Motion]) -> Motion:
        p = self.params
        if self.name == "concat":
            return concat(motions, p.get("blend_seconds", 0.0))
        (m,) = motions
        if self.name == "trim":
            end = p.get("end_frame")
            return trim(m, p.get("start_frame") or 0, m.frames - 1 if end is None else end)
        if self.name == "trim_seconds":
            end = p.get("end_seconds")
            return trim_seconds(m, p.get("start_seconds") or 0.0, m.duration if end is None else end)
        if self.name == "mirror":
            return mirror(m)
        if self.name == "ground":
            return ground(m, per_frame=p.get("per_frame", False))
        if self.name == "recenter":
            return recenter(m)
        if self.name == "speed":
            return speed(m, p["factor"])
        return pad(m, p.get("from_default_seconds", 1.0), p.get("to_default_seconds", 1.0))

    def __repr__(self) -> str:
        return f"EditOp({self.name!r}, {', '.join(f'{k}={v!r}' for k, v in self.params.items())})"


def edit_motion_folders(op: EditOp, sources: Sequence[Path], out_dir: Path, precision: int = 6,
                        force: bool = False) -> Motion:
    """Edit the motion folders ``sources`` (in play order) into the motion folder ``out_dir``
    (named after it), written atomically; `MotionIOError` for a source that is not a motion
    folder or an existing ``out_dir`` without ``force``."""
    for src in sources:
        if not src.exists():
            raise MotionIOError(f"{src}: no such directory")
        if not src.is_dir():
            raise MotionIOError(f"{src}: not a directory")
    for src in sources:
        if not is_motion_folder(src):
            raise MotionIOError(f"{src}: not a motion folder (no motion CSV files); for a dataset folder use --dataset")
    if out_dir.exists() and not force:
        raise MotionIOError(f"{out_dir}: already exists (use --force to overwrite)")
    result = op([load_motion(src) for src in sources])
    result.name = out_dir.name
    save_motion(result, out_dir, precision, force=force)
    return result
