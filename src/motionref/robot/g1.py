"""Unitree G1 (29 DoF) facts the motion format and the SONIC deployment stack depend on.

Two joint orders are used (see ``CONVENTIONS.md`` of the stack):

- **MuJoCo order**: depth-first order of the kinematic tree of the SONIC MJCF (``qpos[7:]``).
- **IsaacLab order**: breadth-first order; every ``joint_pos.csv`` / ``joint_vel.csv`` uses it.

``q_mj = q_il[ISAACLAB_TO_MUJOCO]`` and ``q_il = q_mj[MUJOCO_TO_ISAACLAB]`` (the upstream names;
entry k of ``ISAACLAB_TO_MUJOCO`` is the IsaacLab column that holds MuJoCo joint k).

IsaacLab **body** indexes (``metadata.txt`` "Body part indexes"): body 0 is the pelvis (root);
body i > 0 is the child link of IsaacLab joint i - 1.

Angles in rad, torques in N·m, stiffness in N·m/rad, damping in N·m·s/rad, armature in kg·m².
Every array here is read-only.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np


def _frozen(values: Sequence[float] | np.ndarray, dtype: type = np.float64) -> np.ndarray:
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


NUM_JOINTS = 29
"""Actuated joints of the G1 29-DoF model."""

NUM_BODIES = 30
"""IsaacLab bodies: the pelvis plus the child link of every joint."""

ROOT_BODY_NAME = "pelvis"

# ---- joint orders ------------------------------------------------------------------------------
JOINT_NAMES_MUJOCO: tuple[str, ...] = (
    "left_hip_pitch",
    "left_hip_roll",
    "left_hip_yaw",
    "left_knee",
    "left_ankle_pitch",
    "left_ankle_roll",
    "right_hip_pitch",
    "right_hip_roll",
    "right_hip_yaw",
    "right_knee",
    "right_ankle_pitch",
    "right_ankle_roll",
    "waist_yaw",
    "waist_roll",
    "waist_pitch",
    "left_shoulder_pitch",
    "left_shoulder_roll",
    "left_shoulder_yaw",
    "left_elbow",
    "left_wrist_roll",
    "left_wrist_pitch",
    "left_wrist_yaw",
    "right_shoulder_pitch",
    "right_shoulder_roll",
    "right_shoulder_yaw",
    "right_elbow",
    "right_wrist_roll",
    "right_wrist_pitch",
    "right_wrist_yaw",
)
"""Joint names (without the ``_joint`` suffix) in MuJoCo order."""

JOINT_NAMES_ISAACLAB: tuple[str, ...] = (
    "left_hip_pitch",
    "right_hip_pitch",
    "waist_yaw",
    "left_hip_roll",
    "right_hip_roll",
    "waist_roll",
    "left_hip_yaw",
    "right_hip_yaw",
    "waist_pitch",
    "left_knee",
    "right_knee",
    "left_shoulder_pitch",
    "right_shoulder_pitch",
    "left_ankle_pitch",
    "right_ankle_pitch",
    "left_shoulder_roll",
    "right_shoulder_roll",
    "left_ankle_roll",
    "right_ankle_roll",
    "left_shoulder_yaw",
    "right_shoulder_yaw",
    "left_elbow",
    "right_elbow",
    "left_wrist_roll",
    "right_wrist_roll",
    "left_wrist_pitch",
    "right_wrist_pitch",
    "left_wrist_yaw",
    "right_wrist_yaw",
)
"""Joint names (without the ``_joint`` suffix) in IsaacLab order (the CSV column order)."""

MJCF_JOINT_SUFFIX = "_joint"

MJCF_JOINT_NAMES_MUJOCO: tuple[str, ...] = tuple(n + MJCF_JOINT_SUFFIX for n in JOINT_NAMES_MUJOCO)
"""MJCF joint names (``left_hip_pitch_joint`` ...) in MuJoCo order."""

MJCF_JOINT_NAMES_ISAACLAB: tuple[str, ...] = tuple(
    n + MJCF_JOINT_SUFFIX for n in JOINT_NAMES_ISAACLAB
)
"""MJCF joint names in IsaacLab order."""

ISAACLAB_TO_MUJOCO = _frozen(
    [0, 3, 6, 9, 13, 17, 1, 4, 7, 10, 14, 18, 2, 5, 8,
     11, 15, 19, 21, 23, 25, 27, 12, 16, 20, 22, 24, 26, 28],
    dtype=np.intp,
)  # fmt: skip
"""``q_mj = q_il[ISAACLAB_TO_MUJOCO]``: entry k is the IsaacLab column of MuJoCo joint k."""

MUJOCO_TO_ISAACLAB = _frozen(
    [0, 6, 12, 1, 7, 13, 2, 8, 14, 3, 9, 15, 22, 4, 10,
     16, 23, 5, 11, 17, 24, 18, 25, 19, 26, 20, 27, 21, 28],
    dtype=np.intp,
)  # fmt: skip
"""``q_il = q_mj[MUJOCO_TO_ISAACLAB]``: entry i is the MuJoCo index of IsaacLab joint i."""


def isaaclab_to_mujoco(values_isaaclab: np.ndarray) -> np.ndarray:
    """Reorder the last axis (29 joints) from IsaacLab to MuJoCo order."""
    return np.asarray(values_isaaclab)[..., ISAACLAB_TO_MUJOCO]


def mujoco_to_isaaclab(values_mujoco: np.ndarray) -> np.ndarray:
    """Reorder the last axis (29 joints) from MuJoCo to IsaacLab order."""
    return np.asarray(values_mujoco)[..., MUJOCO_TO_ISAACLAB]


# ---- joint limits (the SONIC MJCF ``range``, rad) -------------------------------------------------
_RANGE_BY_JOINT: dict[str, tuple[float, float]] = {
    "left_hip_pitch": (-2.5307, 2.8798),
    "left_hip_roll": (-0.5236, 2.9671),
    "left_hip_yaw": (-2.7576, 2.7576),
    "left_knee": (-0.087267, 2.8798),
    "left_ankle_pitch": (-0.87267, 0.5236),
    "left_ankle_roll": (-0.2618, 0.2618),
    "right_hip_pitch": (-2.5307, 2.8798),
    "right_hip_roll": (-2.9671, 0.5236),
    "right_hip_yaw": (-2.7576, 2.7576),
    "right_knee": (-0.087267, 2.8798),
    "right_ankle_pitch": (-0.87267, 0.5236),
    "right_ankle_roll": (-0.2618, 0.2618),
    "waist_yaw": (-2.618, 2.618),
    "waist_roll": (-0.52, 0.52),
    "waist_pitch": (-0.52, 0.52),
    "left_shoulder_pitch": (-3.0892, 2.6704),
    "left_shoulder_roll": (-1.5882, 2.2515),
    "left_shoulder_yaw": (-2.618, 2.618),
    "left_elbow": (-1.0472, 2.0944),
    "left_wrist_roll": (-1.97222, 1.97222),
    "left_wrist_pitch": (-1.61443, 1.61443),
    "left_wrist_yaw": (-1.61443, 1.61443),
    "right_shoulder_pitch": (-3.0892, 2.6704),
    "right_shoulder_roll": (-2.2515, 1.5882),
    "right_shoulder_yaw": (-2.618, 2.618),
    "right_elbow": (-1.0472, 2.0944),
    "right_wrist_roll": (-1.97222, 1.97222),
    "right_wrist_pitch": (-1.61443, 1.61443),
    "right_wrist_yaw": (-1.61443, 1.61443),
}

JOINT_LIMITS_MUJOCO = _frozen([_RANGE_BY_JOINT[n] for n in JOINT_NAMES_MUJOCO])
"""(29, 2) lower / upper joint limits (rad), MuJoCo order."""

JOINT_LIMITS_ISAACLAB = _frozen([_RANGE_BY_JOINT[n] for n in JOINT_NAMES_ISAACLAB])
"""(29, 2) lower / upper joint limits (rad), IsaacLab order."""

# ---- bodies ------------------------------------------------------------------------------------
BODY_NAMES: tuple[str, ...] = (ROOT_BODY_NAME,) + tuple(
    "torso_link" if n == "waist_pitch" else n + "_link" for n in JOINT_NAMES_ISAACLAB
)
"""Link names by IsaacLab body index (0 = pelvis, i > 0 = child link of IsaacLab joint i - 1).

The child link of ``waist_pitch_joint`` is ``torso_link``; every other link is ``<joint>_link``.
"""

BODY_INDEX: dict[str, int] = {name: i for i, name in enumerate(BODY_NAMES)}
"""IsaacLab body index by link name."""

BODY_JOINT_NAMES_MJCF: tuple[str | None, ...] = (None,) + MJCF_JOINT_NAMES_ISAACLAB
"""The MJCF joint that moves each IsaacLab body (None for the root, which has the free joint)."""


def body_name(index: int) -> str:
    """Link name of an IsaacLab body index (0..29)."""
    if not 0 <= int(index) < NUM_BODIES:
        raise ValueError(f"body index {index} is out of range 0..{NUM_BODIES - 1}")
    return BODY_NAMES[int(index)]


def body_index(name: str) -> int:
    """IsaacLab body index of a link name (``torso_link`` -> 9)."""
    try:
        return BODY_INDEX[name]
    except KeyError:
        raise ValueError(f"unknown G1 body {name!r}; known: {', '.join(BODY_NAMES)}") from None


BODY_SETS: dict[str, list[int]] = {
    "tracking": [0, 4, 10, 18, 5, 11, 19, 9, 16, 22, 28, 17, 23, 29],
    "all": list(range(NUM_BODIES)),
    "root": [0],
}
"""Named IsaacLab body sets. ``tracking`` is the 14-body set SONIC's example motions use:
pelvis, L hip roll, L knee, L ankle roll, R hip roll, R knee, R ankle roll, torso,
L shoulder roll, L elbow, L wrist yaw, R shoulder roll, R elbow, R wrist yaw."""

TRACKING_BODIES: list[int] = BODY_SETS["tracking"]

VR_3POINT_BODIES: list[int] = [28, 29, 9]
"""VR 3-point targets: left wrist yaw link, right wrist yaw link, torso link."""


def parse_body_set(text: str) -> list[int]:
    """Parse a body set: a name of `BODY_SETS` (``tracking``, ``all``, ``root``) or indexes.

    Indexes are separated by commas and/or whitespace, optionally in brackets (``"0,4,10"``,
    ``"[0 4 10]"``). Returns a new list of IsaacLab body indexes. Raises ValueError for an
    unknown name, a non-integer, an index outside 0..29, a duplicate or an empty set.
    """
    stripped = text.strip()
    key = stripped.lower()
    if key in BODY_SETS:
        return list(BODY_SETS[key])
    inner = stripped.strip("[]() ")
    tokens = [t for t in re.split(r"[\s,]+", inner) if t]
    if not tokens:
        raise ValueError(
            f"empty body set {text!r}; give a name ({', '.join(BODY_SETS)}) or indexes like 0,4,10"
        )
    indexes: list[int] = []
    for token in tokens:
        if not re.fullmatch(r"[+-]?\d+", token):
            raise ValueError(
                f"unknown body set {text!r}: {token!r} is neither a set name "
                f"({', '.join(BODY_SETS)}) nor a body index"
            )
        value = int(token)
        if not 0 <= value < NUM_BODIES:
            raise ValueError(
                f"body index {value} in {text!r} is out of range 0..{NUM_BODIES - 1}"
            )
        if value in indexes:
            raise ValueError(f"body index {value} appears twice in {text!r}")
        indexes.append(value)
    return indexes


# ---- motors, gains, default pose (the stack's PD setup) ----------------------------------------
MOTOR_ARMATURE: dict[str, float] = {
    "5020": 0.003609725,
    "7520-14": 0.010177520,
    "7520-22": 0.025101925,
    "4010": 0.00425,
}
"""Motor rotor armature (kg·m²) by motor type."""

MOTOR_RATING: dict[str, float] = {"7520-22": 139.0, "7520-14": 88.0, "5020": 25.0, "4010": 5.0}
"""Motor torque rating E (N·m) by motor type, used in the action scale."""

NATURAL_FREQUENCY = 2.0 * math.pi * 10.0
"""w (rad/s) of the PD gains: stiffness = armature·w², damping = 2·ζ·armature·w."""

DAMPING_RATIO = 2.0
"""ζ of the PD gains."""


def motor_stiffness(motor: str) -> float:
    """Stiffness (N·m/rad) of one motor type: armature·w²."""
    return MOTOR_ARMATURE[motor] * NATURAL_FREQUENCY**2


def motor_damping(motor: str) -> float:
    """Damping (N·m·s/rad) of one motor type: 2·ζ·armature·w."""
    return 2.0 * DAMPING_RATIO * MOTOR_ARMATURE[motor] * NATURAL_FREQUENCY


# (motor type, gain multiplier, effort limit of the model N·m, default angle rad)
_MOTOR_BY_JOINT: dict[str, tuple[str, float, float, float]] = {
    "left_hip_pitch": ("7520-22", 1.0, 88.0, -0.312),
    "left_hip_roll": ("7520-22", 1.0, 88.0, 0.0),
    "left_hip_yaw": ("7520-14", 1.0, 88.0, 0.0),
    "left_knee": ("7520-22", 1.0, 139.0, 0.669),
    "left_ankle_pitch": ("5020", 2.0, 50.0, -0.363),
    "left_ankle_roll": ("5020", 2.0, 50.0, 0.0),
    "right_hip_pitch": ("7520-22", 1.0, 88.0, -0.312),
    "right_hip_roll": ("7520-22", 1.0, 88.0, 0.0),
    "right_hip_yaw": ("7520-14", 1.0, 88.0, 0.0),
    "right_knee": ("7520-22", 1.0, 139.0, 0.669),
    "right_ankle_pitch": ("5020", 2.0, 50.0, -0.363),
    "right_ankle_roll": ("5020", 2.0, 50.0, 0.0),
    "waist_yaw": ("7520-14", 1.0, 88.0, 0.0),
    "waist_roll": ("5020", 2.0, 50.0, 0.0),
    "waist_pitch": ("5020", 2.0, 50.0, 0.0),
    "left_shoulder_pitch": ("5020", 1.0, 25.0, 0.2),
    "left_shoulder_roll": ("5020", 1.0, 25.0, 0.2),
    "left_shoulder_yaw": ("5020", 1.0, 25.0, 0.0),
    "left_elbow": ("5020", 1.0, 25.0, 0.6),
    "left_wrist_roll": ("5020", 1.0, 25.0, 0.0),
    "left_wrist_pitch": ("4010", 1.0, 5.0, 0.0),
    "left_wrist_yaw": ("4010", 1.0, 5.0, 0.0),
    "right_shoulder_pitch": ("5020", 1.0, 25.0, 0.2),
    "right_shoulder_roll": ("5020", 1.0, 25.0, -0.2),
    "right_shoulder_yaw": ("5020", 1.0, 25.0, 0.0),
    "right_elbow": ("5020", 1.0, 25.0, 0.6),
    "right_wrist_roll": ("5020", 1.0, 25.0, 0.0),
    "right_wrist_pitch": ("4010", 1.0, 5.0, 0.0),
    "right_wrist_yaw": ("4010", 1.0, 5.0, 0.0),
}

MOTOR_TYPE_MUJOCO: tuple[str, ...] = tuple(_MOTOR_BY_JOINT[n][0] for n in JOINT_NAMES_MUJOCO)
"""Motor type of each joint, MuJoCo order."""

MOTOR_TYPE_ISAACLAB: tuple[str, ...] = tuple(_MOTOR_BY_JOINT[n][0] for n in JOINT_NAMES_ISAACLAB)
"""Motor type of each joint, IsaacLab order."""

GAIN_MULTIPLIER_MUJOCO = _frozen([_MOTOR_BY_JOINT[n][1] for n in JOINT_NAMES_MUJOCO])
"""1, or 2 where a joint is driven with doubled 5020 gains (ankles, waist roll and pitch)."""

DEFAULT_JOINT_POS_MUJOCO = _frozen([_MOTOR_BY_JOINT[n][3] for n in JOINT_NAMES_MUJOCO])
"""(29,) default standing pose (rad), MuJoCo order."""

DEFAULT_JOINT_POS_ISAACLAB = _frozen([_MOTOR_BY_JOINT[n][3] for n in JOINT_NAMES_ISAACLAB])
"""(29,) default standing pose (rad), IsaacLab order."""

EFFORT_LIMIT_MUJOCO = _frozen([_MOTOR_BY_JOINT[n][2] for n in JOINT_NAMES_MUJOCO])
"""(29,) torque limits (N·m) of the model (``actuatorfrcrange``), MuJoCo order."""

EFFORT_LIMIT_ISAACLAB = EFFORT_LIMIT_MUJOCO[MUJOCO_TO_ISAACLAB]
EFFORT_LIMIT_ISAACLAB.setflags(write=False)
"""(29,) torque limits (N·m), IsaacLab order."""

ARMATURE_MUJOCO = _frozen(
    [MOTOR_ARMATURE[m] * k for m, k in zip(MOTOR_TYPE_MUJOCO, GAIN_MULTIPLIER_MUJOCO, strict=True)]
)
"""(29,) joint armature (kg·m²) for simulation: the motor's, doubled where gains are doubled."""

ARMATURE_ISAACLAB = ARMATURE_MUJOCO[MUJOCO_TO_ISAACLAB]
ARMATURE_ISAACLAB.setflags(write=False)

STIFFNESS_MUJOCO = _frozen(
    [motor_stiffness(m) * k for m, k in zip(MOTOR_TYPE_MUJOCO, GAIN_MULTIPLIER_MUJOCO, strict=True)]
)
"""(29,) PD stiffness kp (N·m/rad), MuJoCo order."""

STIFFNESS_ISAACLAB = STIFFNESS_MUJOCO[MUJOCO_TO_ISAACLAB]
STIFFNESS_ISAACLAB.setflags(write=False)

DAMPING_MUJOCO = _frozen(
    [motor_damping(m) * k for m, k in zip(MOTOR_TYPE_MUJOCO, GAIN_MULTIPLIER_MUJOCO, strict=True)]
)
"""(29,) PD damping kd (N·m·s/rad), MuJoCo order."""

DAMPING_ISAACLAB = DAMPING_MUJOCO[MUJOCO_TO_ISAACLAB]
DAMPING_ISAACLAB.setflags(write=False)

ACTION_SCALE_MUJOCO = _frozen(
    [0.25 * MOTOR_RATING[m] / motor_stiffness(m) for m in MOTOR_TYPE_MUJOCO]
)
"""(29,) action scale (rad per unit action), MuJoCo order: 0.25·E / stiffness of the motor type.

Joints with doubled gains use the undoubled stiffness and the 5020 rating (equivalently
0.25·50 / doubled stiffness). Policy targets: ``target = default_angle + action·action_scale``.
"""

ACTION_SCALE_ISAACLAB = ACTION_SCALE_MUJOCO[MUJOCO_TO_ISAACLAB]
ACTION_SCALE_ISAACLAB.setflags(write=False)

# ---- feet ----------------------------------------------------------------------------------------
FOOT_BODIES: tuple[int, int] = (18, 19)
"""IsaacLab bodies carrying the foot contact points: left / right ankle roll link."""

FOOT_CONTACT_POINTS = _frozen(
    [[-0.05, 0.025, -0.03], [-0.05, -0.025, -0.03], [0.12, 0.03, -0.03], [0.12, -0.03, -0.03]]
)
"""(4, 3) centres (m, ankle roll link frame) of the foot contact spheres (heel and toe, inner and
outer), the same on both feet, as the SONIC model defines its foot collision geoms."""

FOOT_CONTACT_RADIUS = 0.005
"""Radius (m) of the foot contact spheres."""

STANDING_PELVIS_HEIGHT = 0.757
"""Pelvis height (m) at which the default pose, upright, puts the lowest foot contact point on the
floor (z = 0), to within 0.01 mm."""

CONTROL_FREQUENCY = 50.0
"""Policy / motion frame rate (Hz)."""

SIMULATION_FREQUENCY = 200.0
"""The stack simulator's physics rate (Hz)."""

# Elastic band of the stack's simulator (holds the pelvis towards a point 1 m above the ground).
ELASTIC_BAND_HEIGHT = 1.0
"""Height (m) of the band's anchor point above the ground."""
ELASTIC_BAND_KP_POS = 10000.0
"""N/m: force = kp·(p* - p) - kd·v."""
ELASTIC_BAND_KD_POS = 1000.0
"""N·s/m."""
ELASTIC_BAND_KP_ROT = 1000.0
"""N·m/rad on the orientation error."""
ELASTIC_BAND_KD_ROT = 10.0
"""N·m·s/rad."""
