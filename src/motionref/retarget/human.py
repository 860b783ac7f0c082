"""A human performer as key point trajectories: from a BVH file, resampled, measured.

`HumanMotion` holds the world positions of the 17 key roles of `motionref.retarget.skeletons`
(world frame Z up, metres). `human_from_bvh` builds it from a parsed BVH clip: FK of the BVH
skeleton, the file's unit decided from the legs' size (or the performer's height), its up axis
from where the head is relative to the feet. `limb_angles` measures the 8 scale- and rotation-free
limb angles used to compare a human and the G1 (`LIMB_ANGLE_NAMES`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from motionref.io.limits import ResourceLimitError
from motionref.motion import FPS
from motionref.retarget.bvh import (
    LENGTH_UNITS,
    PLAUSIBLE_LEG_LENGTH,
    UP_AXES,
    BvhClip,
    BvhError,
    drop_first_frame,
    length_unit,
    rest_first_frame,
    up_axis,
    world_poses,
)
from motionref.retarget.skeletons import ROLE_INDEX, ROLES, SIDES, SkeletonMap
from motionref.robot.kinematics import resample_times

LIMB_ANGLE_NAMES: tuple[str, ...] = (
    "left_knee", "right_knee", "left_elbow", "right_elbow",
    "left_trunk_thigh", "right_trunk_thigh", "left_trunk_upper_arm", "right_trunk_upper_arm",
)  # fmt: skip
"""The 8 limb angles: knee and elbow flexion (angle between the two bones' directions; 0 =
straight), trunk-thigh and trunk-upper-arm (angle between the trunk direction, mid-hips to
mid-shoulders, and the bone; 180 deg = a straight standing leg, 0 = an arm raised overhead)."""

HEAD_OVER_ANKLES_FRACTION = 0.89
"""Height of a BVH head joint above the ankle joints as a fraction of the performer's stature
(used with ``--height``)."""


@dataclass(frozen=True)
class HumanMotion:
    """Key point trajectories of a performer.

    Attributes:
        name: clip name.
        fps: frame rate of ``points`` (Hz).
        points: (T, 17, 3) world positions (m) of `ROLES`, world frame Z up.
        info: how the source was read (skeleton, unit, up axis, source rate), for ``info.txt``.
    """

    name: str
    fps: float
    points: np.ndarray
    info: dict[str, str] = field(default_factory=dict)

    @property
    def frames(self) -> int:
        return int(self.points.shape[0])

    @property
    def duration(self) -> float:
        """Seconds the clip lasts: frames / fps (each frame holds for one frame time)."""
        return self.frames / self.fps if self.fps else 0.0

    def point(self, role: str) -> np.ndarray:
        """(T, 3) trajectory of one role."""
        return self.points[:, ROLE_INDEX[role]]


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(norm, 1e-12)


def _limb_length(points: np.ndarray, roles: tuple[str, str, str]) -> float:
    """Median length of a two-bone limb (first to middle role plus middle to last, both sides)."""
    total = []
    for side in SIDES:
        start, middle, end = (points[:, ROLE_INDEX[f"{side}_{r}"]] for r in roles)
        total.append(np.linalg.norm(middle - start, axis=-1) + np.linalg.norm(end - middle, axis=-1))
    return float(np.median(np.concatenate(total)))


def leg_length(points: np.ndarray) -> float:
    """Median hip-to-ankle length (thigh plus shank, both sides) of (T, 17, 3) key points."""
    return _limb_length(points, ("hip", "knee", "ankle"))


def arm_length(points: np.ndarray) -> float:
    """Median shoulder-to-wrist length (upper arm plus forearm, both sides)."""
    return _limb_length(points, ("shoulder", "elbow", "wrist"))


def role_positions(clip: BvhClip, skeleton: SkeletonMap, role: str, positions: np.ndarray,
                   rotations: np.ndarray) -> np.ndarray:
    """(T, 3) world positions (file units) of one role: its joint, or for a toe the skeleton
    lacks, the ankle joint's End Site, else the ankle's first child joint."""
    if skeleton.has(role):
        return positions[:, clip.joint_index(skeleton.joint(role))]
    side = role.split("_", 1)[0]
    ankle = clip.joint_index(skeleton.joint(f"{side}_ankle"))
    site = clip.joints[ankle].end_site
    if site is not None and np.linalg.norm(site) > 0:
        return positions[:, ankle] + np.einsum("tij,j->ti", rotations[:, ankle], site)
    children = [i for i, j in enumerate(clip.joints) if j.parent == ankle]
    if children:
        return positions[:, children[0]]
    raise BvhError(
        f"{clip.path}: the {side} foot has no toe joint, and its ankle {clip.joints[ankle].name!r} has no End "
        f"Site or child to stand in for it; name the toe with a --skeleton mapping file ({role}: <joint>)"
    )


def human_from_bvh(clip: BvhClip, skeleton: SkeletonMap, height: float | None = None) -> HumanMotion:
    """The key points of a BVH clip at its own rate, in metres, Z up.

    Args:
        clip: the parsed file.
        skeleton: which joint plays which role.
        height: the performer's standing height (m). Without it, the unit is decided from the
            legs (`motionref.retarget.bvh.length_unit`); with it, file units are scaled so that the
            skeleton's head-over-ankles height is `HEAD_OVER_ANKLES_FRACTION` of it.
    """
    what = str(clip.path)
    rest = rest_first_frame(clip)
    if rest is not None:
        clip = drop_first_frame(clip)
    positions, rotations = world_poses(clip)
    raw = np.stack([role_positions(clip, skeleton, role, positions, rotations) for role in ROLES], axis=1)
    ankles = 0.5 * (raw[:, ROLE_INDEX["left_ankle"]] + raw[:, ROLE_INDEX["right_ankle"]])
    up = up_axis(raw[:, ROLE_INDEX["head"]] - ankles)
    rotation = UP_AXES[up]
    raw = raw @ rotation.T
    legs = leg_length(raw)
    if height is not None:
        if not 0.5 <= height <= 2.6:
            raise BvhError(f"{what}: --height {height:g} m is no human height (0.5 to 2.6 m)")
        head_over_ankles = float(np.median(raw[:, ROLE_INDEX["head"], 2] - 0.5 * (
            raw[:, ROLE_INDEX["left_ankle"], 2] + raw[:, ROLE_INDEX["right_ankle"], 2])))
        if head_over_ankles <= 0:
            raise BvhError(f"{what}: the head is not above the ankles; cannot scale to --height")
        scale = height * HEAD_OVER_ANKLES_FRACTION / head_over_ankles
        unit = f"scaled to --height {height:g} m ({scale:g} m per file unit)"
        metres = legs * scale
        low, high = PLAUSIBLE_LEG_LENGTH
        if not low <= metres <= high:
            raise BvhError(f"{what}: with --height {height:g} m the legs are {metres:.2f} m long; check the mapping")
    else:
        name, scale = length_unit(legs, what)
        unit = f"{name} (from the legs: {legs:.4g} units hip to ankle = {legs * scale:.3f} m)"
    points = raw * scale
    toes = [r for r in ("left_toe", "right_toe") if not skeleton.has(r)]
    info = {
        "source_file": str(clip.path.name),
        "skeleton": skeleton.source + (" (no toe joints named: each ankle's End Site or child joint stands in)" if toes else ""),
        "length_unit": unit,
        "up_axis": f"{up} (from the skeleton: head above the feet)" + ("" if up == "+z" else ", rotated onto +Z"),
        "source_fps": f"{clip.fps:g} (Frame Time {clip.frame_time:g} s, {clip.frames} frames)",
    }
    if rest is not None:
        info["rest_frame"] = rest
    return HumanMotion(clip.path.stem, clip.fps, points, info)


def resampled_frames(frames: int, source_fps: float, fps: float = FPS) -> int:
    """Frames at ``fps`` of a clip of ``frames`` at ``source_fps``: the rule of
    `motionref.robot.kinematics.resample` (t = 0, 1/fps, ... up to the last frame's time,
    (frames - 1) / source_fps), so a retarget and a ``resample`` of the same clip agree."""
    if not frames:
        return 0
    if not source_fps > 0:
        raise ResourceLimitError(f"a clip of {frames} frames at {source_fps:g} Hz cannot be resampled (no positive frame rate)")
    return len(resample_times(frames, source_fps, fps))


def resample_human(human: HumanMotion, fps: float = FPS) -> HumanMotion:
    """Key points linearly interpolated at ``fps``, at t = 0, 1/fps, ... up to the last frame's
    time (`resampled_frames`)."""
    if human.frames == 0 or abs(human.fps - fps) < 1e-9:
        return replace(human, fps=float(fps))
    count = resampled_frames(human.frames, human.fps, fps)
    position = np.minimum(np.arange(count) / fps * human.fps, human.frames - 1)
    if human.frames == 1:
        return replace(human, fps=float(fps), points=np.repeat(human.points, count, axis=0))
    index0 = np.clip(np.floor(position + 1e-9).astype(np.intp), 0, human.frames - 2)
    alpha = np.clip(position - index0, 0.0, 1.0)[:, None, None]
    points = human.points[index0] * (1.0 - alpha) + human.points[index0 + 1] * alpha
    return replace(human, fps=float(fps), points=points)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T,) angle (rad) between (T, 3) vectors."""
    cos = np.sum(_unit(a) * _unit(b), axis=-1)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def limb_angles(points: dict[str, np.ndarray]) -> np.ndarray:
    """(T, 8) limb angles (rad, `LIMB_ANGLE_NAMES` order) from (T, 3) positions by role.

    Needs the roles ``{side}_hip``, ``_knee``, ``_ankle``, ``_shoulder``, ``_elbow``, ``_wrist``.
    Any frame and unit: the angles depend on bone directions only.
    """
    p = points
    trunk = 0.5 * (p["left_shoulder"] + p["right_shoulder"]) - 0.5 * (p["left_hip"] + p["right_hip"])
    out = []
    for side in SIDES:
        out.append(_angle(p[f"{side}_knee"] - p[f"{side}_hip"], p[f"{side}_ankle"] - p[f"{side}_knee"]))
    for side in SIDES:
        out.append(_angle(p[f"{side}_elbow"] - p[f"{side}_shoulder"], p[f"{side}_wrist"] - p[f"{side}_elbow"]))
    for side in SIDES:
        out.append(_angle(trunk, p[f"{side}_knee"] - p[f"{side}_hip"]))
    for side in SIDES:
        out.append(_angle(trunk, p[f"{side}_elbow"] - p[f"{side}_shoulder"]))
    return np.stack(out, axis=-1)


def human_limb_angles(human: HumanMotion) -> np.ndarray:
    """(T, 8) limb angles (rad) of a human (see `limb_angles`)."""
    return limb_angles({role: human.point(role) for role in ROLES})


__all__ = [
    "HumanMotion",
    "LENGTH_UNITS",
    "LIMB_ANGLE_NAMES",
    "arm_length",
    "human_from_bvh",
    "human_limb_angles",
    "leg_length",
    "limb_angles",
    "resample_human",
    "resampled_frames",
]
