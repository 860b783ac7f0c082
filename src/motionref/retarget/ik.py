"""A human performer (key points) onto the G1: targets, foot contacts, mink IK, grounding.

Frames and units: world frame Z up, metres, radians, 50 Hz; quaternions (w, x, y, z); joint
angles of the result in IsaacLab order.

The steps (`retarget_human`):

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
4. **IK** with mink on the G1 model (`IKSolver`): frame tasks on pelvis, torso, knees, ankles,
   elbows and wrists, a joint-space task on the knee and elbow flexion (the human's), a weak
   posture task, joint-position limits (elbows not past straight), joint-velocity limits (the
   smoothness bound of the clip), collision avoidance (arms vs torso / pelvis / legs, hand vs
   hand, leg vs leg, foot contact spheres vs the floor); warm-started from the previous frame,
   at most 3 solver calls per frame. mink's limits are passed by keyword.
5. **Grounding**: the clip is shifted so the stance feet touch z = 0, and lifted where a foot
   would still be below the floor.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mink
import mujoco
import numpy as np
import qpsolvers

from motionref import quat
from motionref.errors import SourceError
from motionref.motion import FPS, Motion
from motionref.retarget.human import (
    HumanMotion,
    arm_length,
    human_limb_angles,
    leg_length,
    resample_human,
)
from motionref.retarget.skeletons import SIDES
from motionref.robot import g1
from motionref.robot.contact import foot_heights
from motionref.robot.kinematics import motion_from_root_and_joints
from motionref.robot.model import KinematicTree, load_model

ProgressFn = Callable[[int, int], None]
"""progress(frames_done, frames_total), called while the IK runs."""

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


# ---- IK ----------------------------------------------------------------------------------------
ARM_LINKS = ("shoulder_yaw_link", "elbow_link", "wrist_roll_link", "wrist_pitch_link", "wrist_yaw_link")
"""Links of each arm kept away from the body (and, from the elbow down, from the other arm)."""
HAND_LINKS = ("elbow_link", "wrist_roll_link", "wrist_pitch_link", "wrist_yaw_link")
BODY_LINKS = ("pelvis", "waist_yaw_link", "torso_link") + tuple(
    f"{s}_{link}" for s in SIDES for link in ("hip_pitch_link", "hip_roll_link", "hip_yaw_link", "knee_link"))
"""Links the arms stay clear of."""
LEG_LINKS = ("hip_yaw_link", "knee_link", "ankle_roll_link")
"""Links of each leg kept away from the other leg."""


def _geoms_of(model: mujoco.MjModel, bodies: list[str]) -> list[int]:
    ids = []
    for name in bodies:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body >= 0:
            ids.extend(int(g) for g in np.flatnonzero(model.geom_bodyid == body))
    return ids


def _floor_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom)
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE and model.geom_bodyid[g] == 0]


def _foot_geoms(model: mujoco.MjModel) -> list[int]:
    out = []
    for side in SIDES:
        for g in _geoms_of(model, [f"{side}_ankle_roll_link"]):
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
                out.append(g)
    return out


ELBOW_HYPEREXTENSION = 0.1
"""rad the IK lets an elbow bend past straight (the G1's range allows 40 deg, a human's a few)."""


def straight_joint_angle(model: mujoco.MjModel, joint_name: str) -> float:
    """The angle (rad) of a knee or elbow joint at which its two bones are aligned (zero pose)."""
    side, kind = joint_name.split("_")[:2]
    parent, middle, child = (("hip", "knee", "ankle") if kind == "knee" else ("shoulder", "elbow", "wrist"))
    data = mujoco.MjData(model)
    joint = model.joint(joint_name)
    address = model.jnt_qposadr[joint.id]
    bodies = key_bodies(model)
    a, b, c = (bodies[f"{side}_{r}"] for r in (parent, middle, child))
    low, high = model.jnt_range[joint.id]
    best, best_angle = float(high), math.inf
    for q in np.linspace(low, high, 400):
        data.qpos[:] = model.qpos0
        data.qpos[address] = q
        mujoco.mj_kinematics(model, data)
        upper = data.xpos[b] - data.xpos[a]
        lower = data.xpos[c] - data.xpos[b]
        angle = math.acos(float(np.clip(upper @ lower / np.linalg.norm(upper) / np.linalg.norm(lower), -1, 1)))
        if angle < best_angle:
            best, best_angle = float(q), angle
    return best


def flexion_direction(model: mujoco.MjModel, joint_name: str, straight: float) -> float:
    """+1 when a knee or elbow joint bends by increasing its angle from ``straight``, else -1:
    the side with the longer range (the G1 knee bends 165 deg one way and 5 deg the other)."""
    low, high = model.jnt_range[model.joint(joint_name).id]
    return 1.0 if high - straight >= straight - low else -1.0


def ik_model(model_path: str | Path | None = None) -> mujoco.MjModel:
    """The G1 model the IK runs on: the bundled (or a user) MJCF, with the geoms of the
    collision pairs (`ARM_LINKS` vs `BODY_LINKS`, the two hands, the two legs, foot spheres vs the
    floor) made collidable (contype / conaffinity 1) and every other geom left out, and
    the elbows' range ending `ELBOW_HYPEREXTENSION` past straight (so an arm never reaches a
    pose by bending its elbow backwards with the upper arm turned round)."""
    model = load_model(model_path)
    for side in SIDES:
        joint = model.joint(f"{side}_elbow_joint").id
        straight = straight_joint_angle(model, f"{side}_elbow_joint")
        model.jnt_range[joint, 1] = min(model.jnt_range[joint, 1], straight + ELBOW_HYPEREXTENSION)
    model.geom_contype[:] = 0
    model.geom_conaffinity[:] = 0
    arms = [f"{s}_{link}" for s in SIDES for link in ARM_LINKS]
    legs = [f"{s}_{link}" for s in SIDES for link in LEG_LINKS]
    for g in _geoms_of(model, arms + list(BODY_LINKS) + legs) + _floor_geoms(model) + _foot_geoms(model):
        model.geom_contype[g] = 1
        model.geom_conaffinity[g] = 1
    return model


@dataclass(frozen=True)
class IKSettings:
    """Costs (mink units: per m and per rad) and iteration counts of the IK.

    Position costs: pelvis, knees, ankles (free / pinned), elbows, wrists; orientation costs:
    pelvis, torso, feet (free / pinned); a posture task towards the zero pose (weak, keeps the
    wrists and the waist from drifting). ``iterations``: solver calls per frame at most
    (warm-started), fewer once a call moves no joint by more than ``converged_step`` (rad);
    ``first_iterations``: for the first frame (from the default pose).
    """

    pelvis_position: float = 30.0
    pelvis_orientation: float = 10.0
    torso_orientation: float = 5.0
    knee_position: float = 10.0
    ankle_position: float = 20.0
    ankle_position_pinned: float = 200.0
    foot_orientation: float = 2.0
    foot_orientation_pinned: float = 20.0
    elbow_position: float = 10.0
    wrist_position: float = 10.0
    posture: float = 0.05
    wrist_posture: float = 0.5
    shoulder_yaw_posture: float = 0.3
    knee_flexion: float = 3.0
    elbow_flexion: float = 3.0
    damping: float = 1e-3
    iterations: int = 3
    first_iterations: int = 40
    converged_step: float = 0.005
    solver: str = "daqp"


class StepCollisionLimit(mink.Limit):
    """A `mink.CollisionAvoidanceLimit` whose bound is a distance per IK step.

    mink 1.3 bounds the normal displacement of a geom pair by ``gain * (d - d_min) / dt`` while
    the QP variable is the displacement itself, so with steps of 10 ms the bound is ~100 times
    the gap and geoms pass through each other within one step (measured: a toe sphere 3 cm into
    the floor). Asking the wrapped limit for ``dt = 1`` makes the bound ``gain * (d - d_min)``:
    each step closes at most that fraction of the gap.
    """

    def __init__(self, limit: mink.CollisionAvoidanceLimit):
        self.limit = limit

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        return self.limit.compute_qp_inequalities(configuration, 1.0)


class IKSolver:
    """mink differential IK on one G1 model, warm-started from frame to frame."""

    def __init__(self, model: mujoco.MjModel, joint_step: float, settings: IKSettings | None = None,
                 collision_avoidance: bool = True):
        """``joint_step``: the largest change (rad) of any joint between two 50 Hz frames."""
        self.model = model
        self.settings = settings or IKSettings()
        s = self.settings
        self.configuration = mink.Configuration(model)
        self.data = self.configuration.data
        self.joint_names = g1.MJCF_JOINT_NAMES_ISAACLAB
        self.qpos_index = np.array([model.jnt_qposadr[model.joint(n).id] for n in self.joint_names])
        self.dof_index = np.array([model.jnt_dofadr[model.joint(n).id] for n in self.joint_names])
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if not free:
            raise SourceError("the model has no free joint on the pelvis: the IK needs a floating base")
        self.root_qpos = int(model.jnt_qposadr[free[0]])
        self.body = key_bodies(model)

        def task(role: str, position: float, orientation: float) -> mink.FrameTask:
            return mink.FrameTask(frame_name=model.body(self.body[role]).name, frame_type="body",
                                  position_cost=position, orientation_cost=orientation, lm_damping=1.0)

        self.pelvis = task("pelvis", s.pelvis_position, s.pelvis_orientation)
        self.torso = task("torso", 0.0, s.torso_orientation)
        self.knees = [task(f"{x}_knee", s.knee_position, 0.0) for x in SIDES]
        self.ankles = [task(f"{x}_ankle", s.ankle_position, s.foot_orientation) for x in SIDES]
        self.elbows = [task(f"{x}_elbow", s.elbow_position, 0.0) for x in SIDES]
        self.wrists = [task(f"{x}_wrist", s.wrist_position, 0.0) for x in SIDES]
        posture_cost = np.zeros(model.nv)
        for name in self.joint_names:
            dof = model.jnt_dofadr[model.joint(name).id]
            posture_cost[dof] = (s.wrist_posture if "wrist" in name else
                                 s.shoulder_yaw_posture if "shoulder_yaw" in name else s.posture)
        self.posture = mink.PostureTask(model=model, cost=posture_cost)
        q_zero = model.qpos0.copy()
        self.posture.set_target(q_zero)
        # knee and elbow flexion straight from the human's (a joint-space target that keeps the
        # IK off solutions that bend a limb the wrong way round)
        flexion_cost = np.zeros(model.nv)
        self.flexion_joints = [f"{x}_{j}_joint" for j in ("knee", "elbow") for x in SIDES]
        self.flexion_qpos = np.array([model.jnt_qposadr[model.joint(n).id] for n in self.flexion_joints])
        self.flexion_zero = np.array([straight_joint_angle(model, n) for n in self.flexion_joints])
        self.flexion_sign = np.array([flexion_direction(model, n, z)
                                      for n, z in zip(self.flexion_joints, self.flexion_zero, strict=True)])
        for n in self.flexion_joints:
            flexion_cost[model.jnt_dofadr[model.joint(n).id]] = s.knee_flexion if "knee" in n else s.elbow_flexion
        self.flexion = mink.PostureTask(model=model, cost=flexion_cost)
        self.flexion.set_target(model.qpos0.copy())
        self.tasks = [self.pelvis, self.torso, *self.knees, *self.ankles, *self.elbows, *self.wrists,
                      self.posture, self.flexion]

        self.solver_calls = 0
        self.joint_step = float(joint_step)
        limits: list[mink.Limit] = [mink.ConfigurationLimit(model=model)]
        self.velocity_limit = mink.VelocityLimit(
            model=model, velocities={n: self.joint_step * FPS for n in self.joint_names})
        if collision_avoidance:
            limits.extend(self._collision_limits(model))
        self.limits_first = list(limits)
        self.limits = [*limits, self.velocity_limit]

    @staticmethod
    def _collision_limits(model: mujoco.MjModel) -> list[mink.Limit]:
        arms = [_geoms_of(model, [f"{s}_{link}" for link in ARM_LINKS]) for s in SIDES]
        body = _geoms_of(model, list(BODY_LINKS))
        legs = [_geoms_of(model, [f"{s}_{link}" for link in LEG_LINKS]) for s in SIDES]
        hands = [_geoms_of(model, [f"{s}_{link}" for link in HAND_LINKS]) for s in SIDES]
        limits: list[mink.Limit] = []
        pairs = [(arm, body) for arm in arms if arm and body]
        for group in (legs, hands):
            if all(group):
                pairs.append((group[0], group[1]))
        if pairs:
            limits.append(StepCollisionLimit(mink.CollisionAvoidanceLimit(
                model=model, geom_pairs=pairs, gain=0.85, minimum_distance_from_collisions=0.02,
                collision_detection_distance=0.05)))
        floor, feet = _floor_geoms(model), _foot_geoms(model)
        if floor and feet:
            limits.append(StepCollisionLimit(mink.CollisionAvoidanceLimit(
                model=model, geom_pairs=[(feet, floor)], gain=0.85, minimum_distance_from_collisions=0.0,
                collision_detection_distance=0.1)))
        return limits

    def start(self, pelvis_pos: np.ndarray, pelvis_rot: np.ndarray) -> None:
        """Put the robot in its default pose at a pelvis pose (the first frame's warm start)."""
        q = self.model.qpos0.copy()
        q[self.qpos_index] = g1.DEFAULT_JOINT_POS_ISAACLAB
        q[self.root_qpos:self.root_qpos + 3] = pelvis_pos
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pelvis_rot).ravel())
        q[self.root_qpos + 3:self.root_qpos + 7] = quat
        self.configuration.update(q)

    def _set_relative_targets(self, directions: dict[str, np.ndarray], t: int, geometry: G1Geometry) -> None:
        """Knee, elbow, wrist targets: the current parent joint plus the human bone direction
        times the G1 bone length."""
        xpos = self.data.xpos
        b = self.body
        for k, side in enumerate(SIDES):
            knee = xpos[b[f"{side}_hip"]] + directions[f"{side}_thigh"][t] * geometry.thigh
            elbow = xpos[b[f"{side}_shoulder"]] + directions[f"{side}_upper_arm"][t] * geometry.upper_arm
            wrist = xpos[b[f"{side}_elbow"]] + directions[f"{side}_forearm"][t] * geometry.forearm
            self.knees[k].set_target(_pose(_IDENTITY, knee))
            self.elbows[k].set_target(_pose(_IDENTITY, elbow))
            self.wrists[k].set_target(_pose(_IDENTITY, wrist))

    def prepare(self, targets: Targets) -> None:
        """Convert a clip's target orientations to quaternions once (before `solve_frame`)."""
        frames = targets.pelvis_rot.shape[0]
        self._pelvis_quat = matrix_to_quat(targets.pelvis_rot)
        self._torso_quat = matrix_to_quat(targets.torso_rot)
        self._foot_quat = matrix_to_quat(targets.foot_rot.reshape(-1, 3, 3)).reshape(frames, 2, 4)
        self._prepared = targets

    def _step(self, limits: list[mink.Limit], dt: float) -> np.ndarray:
        """One IK step: the QP of the tasks under ``limits`` solved by the settings' solver
        (without the collision limits if that QP has no solution); returns the tangent step."""
        s = self.settings
        self.solver_calls += 1
        for chosen in (limits, [self.limits[0], self.velocity_limit]):
            problem = mink.build_ik(configuration=self.configuration, tasks=self.tasks, dt=dt,
                                    damping=s.damping, limits=chosen)
            result = qpsolvers.solve_problem(problem, solver=s.solver)
            if result.found and result.x is not None:
                return result.x
        return np.zeros(self.model.nv)

    def solve_frame(self, targets: Targets, t: int, geometry: G1Geometry, first: bool = False) -> np.ndarray:
        """Run the IK for frame ``t`` from the current configuration; returns qpos (a copy)."""
        s = self.settings
        if getattr(self, "_prepared", None) is not targets:
            self.prepare(targets)
        self.pelvis.set_target(_pose(self._pelvis_quat[t], targets.pelvis_pos[t]))
        self.torso.set_target(_pose(self._torso_quat[t], _ORIGIN))
        for k in range(2):
            w = targets.pin[t, k]
            self.ankles[k].set_position_cost((1 - w) * s.ankle_position + w * s.ankle_position_pinned)
            self.ankles[k].set_orientation_cost((1 - w) * s.foot_orientation + w * s.foot_orientation_pinned)
            self.ankles[k].set_target(_pose(self._foot_quat[t, k], targets.ankle_pos[t, k]))
        if targets.flexion is not None:
            q = self.configuration.q.copy()
            q[self.flexion_qpos] = self.flexion_zero + self.flexion_sign * targets.flexion[t]
            self.flexion.set_target(q)
        iterations = s.first_iterations if first else s.iterations
        dt = 1.0 / FPS / iterations
        limits = self.limits_first if first else self.limits
        for _ in range(iterations):
            self._set_relative_targets(targets.directions, t, geometry)
            step = self._step(limits, dt)
            self.configuration.integrate_inplace(step / dt, dt)
            if not first and np.max(np.abs(step[self.dof_index])) < s.converged_step:
                break
        return self.configuration.q.copy()


_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
_ORIGIN = np.zeros(3)


def _pose(wxyz: np.ndarray, xyz: np.ndarray) -> mink.SE3:
    """A mink pose from a unit quaternion (w, x, y, z) and a position (m)."""
    return mink.SE3(wxyz_xyz=np.concatenate([wxyz, xyz]))


# ---- the whole clip ----------------------------------------------------------------------------
@dataclass
class RetargetResult:
    """A retargeted clip: the motion and what the quality figures need.

    Attributes:
        motion: the 50 Hz G1 motion (IsaacLab order, FK bodies, filtered velocities).
        human: the performer at 50 Hz (key points, metres, Z up, grounded like the G1).
        targets: the IK targets (stance masks, pins).
        joint_step_bound: the smoothness bound (rad per frame); human_fastest_step: the human's
            fastest limb-angle change (rad per frame).
        scale: G1 leg / human leg; arm_scale: G1 arm / human arm.
        solver_calls_per_frame: mean QP solves per frame after the first (warm-started).
    """

    motion: Motion
    human: HumanMotion
    targets: Targets
    joint_step_bound: float
    human_fastest_step: float
    scale: float
    arm_scale: float
    solver_calls_per_frame: float = 0.0


def ground_root_height(root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray,
                       stance: np.ndarray, tree: KinematicTree) -> tuple[np.ndarray, float]:
    """(T,) root height correction (m) and the clip's shift: stance feet to z = 0, nothing below.

    The whole clip moves by one shift so the median height of the stance feet is 0 (the lowest
    foot when the human never stands); frames where a foot is still below the floor are then
    lifted, the lift spread over neighbouring frames so the root does not jump.
    """
    heights = foot_heights(root_pos, root_quat, joint_pos, tree)
    down = heights[stance]
    shift = -float(np.median(down)) if down.size else -float(np.min(heights))
    lowest = heights.min(axis=1) + shift
    lift = np.maximum(0.0, -lowest)
    if lift.any():
        radius = 3
        padded = np.pad(lift, radius, mode="edge")
        windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * radius + 1)
        lift = windows.max(axis=1)
    return shift + lift, shift


def retarget_human(
    human: HumanMotion,
    *,
    model: mujoco.MjModel | None = None,
    bodies: list[int] | None = None,
    settings: IKSettings | None = None,
    collision_avoidance: bool = True,
    progress: ProgressFn | None = None,
) -> RetargetResult:
    """Retarget a human (any frame rate) onto the G1; returns the 50 Hz motion and its context.

    Args:
        human: key points (m, Z up) at their own rate; resampled to 50 Hz here.
        model: the IK model (`ik_model`); default: the bundled G1.
        bodies: IsaacLab bodies stored in the motion (default: the 14 tracking bodies).
        settings: IK costs and iterations.
        collision_avoidance: arms vs body, leg vs leg, feet vs floor in the IK.
        progress: called as ``progress(frames_done, frames_total)`` during the IK.
    """
    model = ik_model() if model is None else model
    geometry = G1Geometry.from_model(model)
    at50 = resample_human(human, FPS)
    if at50.frames < 2:
        raise SourceError(f"{human.name}: the clip is shorter than one 50 Hz frame step; nothing to retarget")
    bound, fastest = smoothness_bound(human)
    targets = build_targets(at50, geometry)
    solver = IKSolver(model, joint_step=0.97 * bound, settings=settings, collision_avoidance=collision_avoidance)
    solver.start(targets.pelvis_pos[0], targets.pelvis_rot[0])
    frames = at50.frames
    qpos = np.empty((frames, model.nq))
    first_calls = 0
    for t in range(frames):
        qpos[t] = solver.solve_frame(targets, t, geometry, first=t == 0)
        if t == 0:
            first_calls = solver.solver_calls
        if progress is not None and (t % 25 == 24 or t == frames - 1):
            progress(t + 1, frames)
    r = solver.root_qpos
    root_pos = qpos[:, r:r + 3].copy()
    root_quat = qpos[:, r + 3:r + 7] / np.linalg.norm(qpos[:, r + 3:r + 7], axis=1, keepdims=True)
    joint_pos = qpos[:, solver.qpos_index]
    joint_pos = np.clip(joint_pos, g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1])
    tree = KinematicTree.from_model(model)
    lift, shift = ground_root_height(root_pos, root_quat, joint_pos, targets.stance, tree)
    root_pos[:, 2] += lift
    motion = motion_from_root_and_joints(human.name, root_pos, root_quat, joint_pos, FPS, bodies, tree=tree)
    arm_scale = geometry.arm / arm_length(at50.points)
    calls = (solver.solver_calls - first_calls) / max(1, frames - 1)
    return RetargetResult(motion, at50, targets, bound, fastest, targets.scale, arm_scale, calls)
