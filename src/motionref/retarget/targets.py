"""IK targets for the G1 from a human performer (key points): scale, bone directions, feet.

Frames and units: world frame Z up, metres, radians, 50 Hz; rotation matrices (T, 3, 3).

The first steps of the retargeting (`motionref.retarget.ik.retarget_human` runs them all):

1. **Scale** from the performer's own size: ``scale = G1 leg length / human leg length`` (hip to
   ankle). The root trajectory is scaled by it, so the G1 strides as far, in its own leg lengths,
   as the human does.
2. **Targets from positions only** (no per-skeleton rotation offsets): the pelvis frame from the
   two hips and the spine, the torso frame from the shoulders and the spine, each bone's
   *direction* from the human with the G1's own bone length (`Targets`). Foot yaw comes from the
   ankle-to-toe direction, foot pitch from its change against the human's standing foot.
3. **Feet**: stance is detected on the human feet (low and slow, `detect_stance`); a stance foot's
   target is pinned at one position and yaw on the floor for the whole contact (flat while the
   human's heel is down, on its toe with the human's pitch while the heel is raised; turning
   with the human when it pivots), with a short ramp in and out, set down from the air; a
   swinging foot keeps `SWING_CLEARANCE` above the floor.

The smoothness bound of the clip (`smoothness_bound`, the IK's joint-velocity limit) is measured
on the human here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from motionref import quat
from motionref.motion import FPS
from motionref.retarget.human import HumanMotion, human_limb_angles, leg_length, resample_human
from motionref.retarget.skeletons import SIDES
from motionref.robot import g1

KEY_LINKS: dict[str, str] = {
    "pelvis": "pelvis",
    "torso": "torso_link",
    **{f"{s}_{role}": f"{s}_{link}" for s in SIDES for role, link in (
        ("hip", "hip_roll_link"), ("knee", "knee_link"), ("ankle", "ankle_roll_link"),
        ("shoulder", "shoulder_roll_link"), ("elbow", "elbow_link"), ("wrist", "wrist_roll_link"))},
}  # fmt: skip
"""G1 link standing for each human key role (and the torso link), as the bundled model names them;
`key_bodies` finds them in any G1 model by the joint that moves each one."""


def key_bodies(model: mujoco.MjModel) -> dict[str, int]:
    """Body id of each `KEY_LINKS` role in ``model``: the body its G1 joint moves (the torso:
    ``waist_pitch_joint``'s), the pelvis: the body with the free joint."""
    out = {}
    for role, link in KEY_LINKS.items():
        if role == "pelvis":
            free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
            out[role] = int(model.jnt_bodyid[free[0]]) if free else model.body(link).id
            continue
        joint = "waist_pitch_joint" if role == "torso" else link.replace("_link", "_joint")
        out[role] = int(model.jnt_bodyid[model.joint(joint).id])
    return out

MIN_JOINT_STEP = 0.4
"""rad: the smoothness bound never goes below this per 50 Hz frame."""

HUMAN_STEP_FACTOR = 1.3
"""The smoothness bound is this times the human's fastest limb-angle change per 50 Hz frame."""

STANCE_HEIGHT = 0.05
"""m (human, per 0.85 m of leg) above the foot point's standing height that still counts as down."""

STANCE_SPEED = 1.0
"""m/s (human, per 0.85 m of leg) below which a foot point that is down counts as planted."""

STANCE_MIN_FRAMES = 4
"""Shorter stance runs are ignored, shorter gaps between two runs are filled (50 Hz frames)."""

PIN_RAMP_FRAMES = 6
"""Frames over which a foot target blends, horizontally and in orientation, between its free
target and its stance pin."""

HEEL_HEIGHT = 0.03
"""m (human, per 0.85 m of leg) above its standing height at which a stance foot's heel counts as
raised: the robot's foot then stands on its toe with the human's pitch instead of flat."""

TOUCHDOWN_FRAMES = 1
"""Frames over which a foot target goes down from swing clearance to the floor (and back up):
the foot reaches its pin in the air, then sets down, so it does not slide along the floor."""

PIVOT_YAW = math.radians(20.0)
"""rad: a stance foot whose heading changes more than this pivots; its pin turns with it (about
the foot link origin, which stays in place)."""

SWING_CLEARANCE = 0.04
"""m: a swinging foot's lowest point stays at least this high (where it is not touching down)."""


# ---- G1 geometry -------------------------------------------------------------------------------
@dataclass(frozen=True)
class G1Geometry:
    """Lengths (m) and fixed offsets of the G1 model, from its zero pose.

    Attributes:
        thigh, shank, upper_arm, forearm: bone lengths between the key links (both sides' mean).
        hip_offset: (2, 3) hip link origins [left, right] in the pelvis frame.
        torso_offset: (3,) torso link origin in the pelvis frame.
        shoulder_offset: (2, 3) shoulder links in the torso frame.
        sole_height: ankle link height above the floor when the foot is flat on it.
    """

    thigh: float
    shank: float
    upper_arm: float
    forearm: float
    hip_offset: np.ndarray
    torso_offset: np.ndarray
    shoulder_offset: np.ndarray
    sole_height: float

    @property
    def leg(self) -> float:
        return self.thigh + self.shank

    @property
    def arm(self) -> float:
        return self.upper_arm + self.forearm

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> G1Geometry:
        data = mujoco.MjData(model)
        mujoco.mj_resetData(model, data)
        mujoco.mj_kinematics(model, data)
        bodies = key_bodies(model)

        def pose(name: str) -> tuple[np.ndarray, np.ndarray]:
            body = bodies[name]
            return data.xpos[body].copy(), data.xmat[body].reshape(3, 3).copy()

        def length(a: str, b: str) -> float:
            return float(np.mean([np.linalg.norm(pose(f"{s}_{b}")[0] - pose(f"{s}_{a}")[0]) for s in SIDES]))

        pelvis_pos, pelvis_rot = pose("pelvis")
        torso_pos, torso_rot = pose("torso")
        hips = np.stack([pelvis_rot.T @ (pose(f"{s}_hip")[0] - pelvis_pos) for s in SIDES])
        shoulders = np.stack([torso_rot.T @ (pose(f"{s}_shoulder")[0] - torso_pos) for s in SIDES])
        sole = -(float(np.min(g1.FOOT_CONTACT_POINTS[:, 2])) - g1.FOOT_CONTACT_RADIUS)
        return cls(length("hip", "knee"), length("knee", "ankle"), length("shoulder", "elbow"),
                   length("elbow", "wrist"), hips, pelvis_rot.T @ (torso_pos - pelvis_pos), shoulders, sole)


# ---- small geometry helpers --------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def frame_from_left_up(left: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices whose y axis is ``left`` and whose z axis is ``up`` made
    orthogonal to it (x = y cross z: forward)."""
    y = _unit(left)
    z = _unit(up - np.sum(up * y, axis=-1, keepdims=True) * y)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def rot_z_y(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """(T, 3, 3) ``Rz(yaw) @ Ry(pitch)`` (rad): a foot turned by yaw, toe down by pitch."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    zero = np.zeros_like(yaw)
    return np.stack([
        np.stack([cy * cp, -sy, cy * sp], axis=-1),
        np.stack([sy * cp, cy, sy * sp], axis=-1),
        np.stack([-sp, zero, cp], axis=-1),
    ], axis=-2)  # fmt: skip


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def flat_foot_tilt(ankle: np.ndarray, toe: np.ndarray, ankle_floor: float, toe_floor: float) -> float:
    """The angle (rad) the human's ankle-to-toe line makes below the horizontal when the foot is
    flat on the floor: from the ankle's and the toe's standing heights (the clip's low
    percentiles) and the foot's length, so a clip spent on the toes does not shift it."""
    length = float(np.median(np.linalg.norm(toe - ankle, axis=-1)))
    return math.asin(float(np.clip((ankle_floor - toe_floor) / max(length, 1e-6), -1.0, 1.0)))


def foot_frames(ankle: np.ndarray, toe: np.ndarray, knee: np.ndarray) -> np.ndarray:
    """(T, 3, 3) human foot frames: x from the ankle to the toe, y (left) normal to the plane of
    shank and foot, so the yaw stays defined when the toes point down."""
    left = np.cross(knee - ankle, toe - ankle)
    return frame_from_left_up(left, np.cross(toe - ankle, left))


def blend_to_flat(foot_rot: np.ndarray, yaw: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """(T, 3, 3) foot orientations going from ``foot_rot`` (weight 0) to flat on the floor with
    heading ``yaw`` (weight 1), by the rotation vector of the difference scaled by the weight."""
    flat = rot_z_y(yaw, np.zeros_like(yaw))
    delta = np.einsum("tji,tjk->tik", foot_rot, flat)  # foot^T flat
    rotvec = quat.to_rotvec(matrix_to_quat(delta)) * weight[:, None]
    return foot_rot @ quat.to_matrix(quat.from_rotvec(rotvec))


def matrix_to_quat(matrix: np.ndarray) -> np.ndarray:
    """(T, 4) unit quaternions (w, x, y, z) of (T, 3, 3) rotation matrices."""
    m = matrix
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    candidates = np.stack([
        np.stack([1 + trace, m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]], -1),
        np.stack([m[:, 2, 1] - m[:, 1, 2], 1 + 2 * m[:, 0, 0] - trace, m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0]], -1),
        np.stack([m[:, 0, 2] - m[:, 2, 0], m[:, 0, 1] + m[:, 1, 0], 1 + 2 * m[:, 1, 1] - trace, m[:, 1, 2] + m[:, 2, 1]], -1),
        np.stack([m[:, 1, 0] - m[:, 0, 1], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1], 1 + 2 * m[:, 2, 2] - trace], -1),
    ], axis=1)  # fmt: skip
    pick = np.argmax(np.stack([trace, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], -1), axis=-1)
    q = candidates[np.arange(len(m)), pick]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[:, :1] < 0, -q, q)


def lowest_point_offset(foot_rot: np.ndarray) -> np.ndarray:
    """(T,) height (m) of a foot's lowest contact point (sphere bottom) below its ankle link
    origin, negative, for (T, 3, 3) foot orientations."""
    z = np.einsum("tj,cj->tc", foot_rot[:, 2, :], np.asarray(g1.FOOT_CONTACT_POINTS))
    return z.min(axis=1) - g1.FOOT_CONTACT_RADIUS


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


# ---- stance ------------------------------------------------------------------------------------
def clean_mask(mask: np.ndarray, min_frames: int) -> np.ndarray:
    """Fill gaps shorter than ``min_frames`` between runs, then drop runs shorter than it."""
    out = mask.copy()
    runs = _runs(out)
    for (_, stop), (start, _) in zip(runs[:-1], runs[1:], strict=True):
        if start - stop < min_frames:
            out[stop:start] = True
    for start, stop in _runs(out):
        if stop - start < min_frames:
            out[start:stop] = False
    return out


def detect_stance(human: HumanMotion) -> np.ndarray:
    """(T, 2) [left, right]: the human's foot is planted (ankle or toe low and slow).

    A foot point is *low* within `STANCE_HEIGHT` of its standing height (the clip's 5th
    percentile of that point's height over both feet) and *slow* below `STANCE_SPEED`; both
    thresholds scale with the performer's leg length. Runs are cleaned with `clean_mask`.
    """
    size = leg_length(human.points) / 0.85
    out = np.zeros((human.frames, 2), dtype=bool)
    floors = {}
    for role in ("ankle", "toe"):
        both = np.stack([human.point(f"{s}_{role}")[:, 2] for s in SIDES])
        floors[role] = float(np.percentile(both.min(axis=0), 5))
    for k, side in enumerate(SIDES):
        planted = np.zeros(human.frames, dtype=bool)
        for role in ("ankle", "toe"):
            p = human.point(f"{side}_{role}")
            speed = np.linalg.norm(np.gradient(p, axis=0), axis=-1) * human.fps if human.frames > 1 else np.zeros(1)
            low = p[:, 2] - floors[role] < STANCE_HEIGHT * size
            planted |= low & (speed < STANCE_SPEED * size)
        out[:, k] = clean_mask(planted, STANCE_MIN_FRAMES)
    return out


def stance_yaw(yaw: np.ndarray, runs: list[tuple[int, int]], nearest: np.ndarray) -> np.ndarray:
    """(T,) heading (rad) a pinned foot keeps: per stance run the human foot's mean heading, or,
    when the human pivots on that foot (its heading spans more than `PIVOT_YAW`), the human's
    heading frame by frame; frames outside a run take the nearest run's value at its near end."""
    out = np.zeros_like(yaw)
    for index, (start, stop) in enumerate(runs):
        segment = np.unwrap(yaw[start:stop])
        if np.ptp(segment) > PIVOT_YAW:
            out[start:stop] = segment
        else:
            out[start:stop] = math.atan2(np.sin(segment).mean(), np.cos(segment).mean())
        before = (nearest == index) & (np.arange(len(yaw)) < start)
        after = (nearest == index) & (np.arange(len(yaw)) >= stop)
        out[before] = out[start]
        out[after] = out[stop - 1]
    return out


def pin_weights(stance: np.ndarray, ramp: int = PIN_RAMP_FRAMES) -> tuple[np.ndarray, np.ndarray]:
    """For a (T,) stance mask: the blend weight (T,) in [0, 1] (1 in stance, a smooth ramp over
    ``ramp`` frames either side) and the index (T,) of the nearest stance run (-1 if none)."""
    frames = stance.shape[0]
    runs = _runs(stance)
    weight = np.zeros(frames)
    nearest = np.full(frames, -1, dtype=np.intp)
    distance = np.full(frames, np.inf)
    t = np.arange(frames)
    for index, (start, stop) in enumerate(runs):
        d = np.maximum(np.maximum(start - t, t - (stop - 1)), 0).astype(float)
        closer = d < distance
        distance[closer] = d[closer]
        nearest[closer] = index
    x = np.clip(1.0 - distance / (ramp + 1), 0.0, 1.0)
    weight[:] = x * x * (3.0 - 2.0 * x)
    return weight, nearest


# ---- targets -----------------------------------------------------------------------------------
@dataclass
class Targets:
    """Per-frame IK targets (world, m / rotation matrices) and weights, for T frames at 50 Hz.

    Attributes:
        pelvis_pos: (T, 3); pelvis_rot, torso_rot: (T, 3, 3).
        directions: bone unit vectors (T, 3) by name (``left_thigh``, ``left_shank``,
            ``left_upper_arm``, ``left_forearm`` and the right ones), from the human.
        ankle_pos: (T, 2, 3) ankle link targets [left, right]; foot_rot: (T, 2, 3, 3).
        pin: (T, 2) stance blend weight (1 = pinned on the floor).
        stance: (T, 2) the human's stance mask.
        scale: G1 leg length / human leg length.
    """

    pelvis_pos: np.ndarray
    pelvis_rot: np.ndarray
    torso_rot: np.ndarray
    directions: dict[str, np.ndarray]
    ankle_pos: np.ndarray
    foot_rot: np.ndarray
    pin: np.ndarray
    stance: np.ndarray
    scale: float
    flexion: np.ndarray | None = None
    """(T, 4) the human's knee and elbow flexion [left knee, right knee, left elbow, right
    elbow] (rad, 0 = straight)."""


@dataclass(frozen=True)
class FootFloors:
    """Standing heights (m) of the human's ankle and toe points (the clip's 5th percentiles over
    both feet) and the performer's size (leg length / 0.85 m), which scale the stance tests."""

    ankle: float
    toe: float
    size: float

    @classmethod
    def of(cls, human: HumanMotion) -> FootFloors:
        p = human.point
        ankle = float(np.percentile(np.minimum(p("left_ankle")[:, 2], p("right_ankle")[:, 2]), 5))
        toe = float(np.percentile(np.minimum(p("left_toe")[:, 2], p("right_toe")[:, 2]), 5))
        return cls(ankle, toe, leg_length(human.points) / 0.85)


def foot_targets(
    human: HumanMotion, side: str, free: np.ndarray, down: np.ndarray, floors: FootFloors
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One foot's targets: ankle link positions (T, 3), orientations (T, 3, 3), pin weights (T,).

    ``free`` (T, 3): where the G1's ankle would be from the bone directions alone; ``down`` (T,):
    the human's stance on this foot. Pinned (see the module doc, step 3) in stance, blended over
    `PIN_RAMP_FRAMES` horizontally and in orientation, set down over `TOUCHDOWN_FRAMES`, at
    `SWING_CLEARANCE` or higher in between.
    """
    p = human.point
    free = free.copy()
    free[:, 2] = np.maximum(free[:, 2], -lowest_point_offset(np.eye(3)[None])[0])
    sole = foot_frames(p(f"{side}_ankle"), p(f"{side}_toe"), p(f"{side}_knee"))
    neutral = flat_foot_tilt(p(f"{side}_ankle"), p(f"{side}_toe"), floors.ankle, floors.toe)
    sole = sole @ rot_z_y(np.zeros(1), np.array([-neutral]))[0]
    yaw = np.arctan2(sole[:, 1, 0], sole[:, 0, 0])
    weight, nearest = pin_weights(down)
    touch, _ = pin_weights(down, TOUCHDOWN_FRAMES)
    runs = _runs(down)
    pin_xy = np.array([np.median(free[a:b, :2], axis=0) for a, b in runs]).reshape(-1, 2)
    pin_yaw = stance_yaw(yaw, runs, nearest)
    has = nearest >= 0
    target = free.copy()
    yaw_out = yaw.copy()
    if runs:
        w = weight[has, None]
        target[has, :2] = (1.0 - w) * free[has, :2] + w * pin_xy[nearest[has]]
        yaw_out[has] = yaw[has] + weight[has] * _wrap(pin_yaw[has] - yaw[has])
    # flat only while the human's heel is down too; on the toes (heel raised) the foot keeps the
    # human's pitch, its toe on the floor
    heel_down = down & (p(f"{side}_ankle")[:, 2] - floors.ankle < HEEL_HEIGHT * floors.size)
    flat, _ = pin_weights(clean_mask(heel_down, STANCE_MIN_FRAMES))
    turned = rot_z_y(yaw_out - yaw, np.zeros_like(yaw)) @ sole
    rotation = blend_to_flat(turned, yaw_out, flat)
    on_floor = -lowest_point_offset(rotation)
    target[:, 2] = (1.0 - touch) * np.maximum(free[:, 2], on_floor + SWING_CLEARANCE) + touch * on_floor
    return target, rotation, weight


def build_targets(human: HumanMotion, geometry: G1Geometry) -> Targets:
    """IK targets of a 50 Hz human (see the module doc, steps 1 to 3)."""
    p = human.point
    scale = geometry.leg / leg_length(human.points)
    floors = FootFloors.of(human)
    mid_hip = 0.5 * (p("left_hip") + p("right_hip"))
    mid_shoulder = 0.5 * (p("left_shoulder") + p("right_shoulder"))
    pelvis_rot = frame_from_left_up(p("left_hip") - p("right_hip"), p("chest") - mid_hip)
    torso_rot = frame_from_left_up(p("left_shoulder") - p("right_shoulder"), mid_shoulder - mid_hip)
    hip_target = scale * mid_hip
    hip_target[:, 2] = scale * (mid_hip[:, 2] - floors.ankle) + geometry.sole_height
    pelvis_pos = hip_target - np.einsum("tij,j->ti", pelvis_rot, geometry.hip_offset.mean(axis=0))

    directions = {}
    for side in SIDES:
        for bone, (a, b) in (("thigh", ("hip", "knee")), ("shank", ("knee", "ankle")),
                             ("upper_arm", ("shoulder", "elbow")), ("forearm", ("elbow", "wrist"))):
            directions[f"{side}_{bone}"] = _unit(p(f"{side}_{b}") - p(f"{side}_{a}"))

    stance = detect_stance(human)
    ankle_pos = np.zeros((human.frames, 2, 3))
    foot_rot = np.zeros((human.frames, 2, 3, 3))
    pin = np.zeros((human.frames, 2))
    for k, side in enumerate(SIDES):
        hip = pelvis_pos + np.einsum("tij,j->ti", pelvis_rot, geometry.hip_offset[k])
        free = hip + directions[f"{side}_thigh"] * geometry.thigh + directions[f"{side}_shank"] * geometry.shank
        ankle_pos[:, k], foot_rot[:, k], pin[:, k] = foot_targets(human, side, free, stance[:, k], floors)
    flexion = human_limb_angles(human)[:, :4]
    return Targets(pelvis_pos, pelvis_rot, torso_rot, directions, ankle_pos, foot_rot, pin, stance, scale,
                   flexion=flexion)


def smoothness_bound(human: HumanMotion) -> tuple[float, float]:
    """(bound, human's fastest limb-angle change) in rad per 50 Hz frame.

    ``bound = max(MIN_JOINT_STEP, HUMAN_STEP_FACTOR * fastest)``, with ``fastest`` the largest
    change of any of the 8 limb angles between two 50 Hz frames of the human.
    """
    at50 = resample_human(human, FPS)
    angles = human_limb_angles(at50)
    fastest = float(np.max(np.abs(np.diff(angles, axis=0)))) if at50.frames > 1 else 0.0
    return max(MIN_JOINT_STEP, HUMAN_STEP_FACTOR * fastest), fastest
