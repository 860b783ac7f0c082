"""Every G1 joint layout (the order of joint-angle columns) motion files are known to use.

A `JointLayout` names, for each column of a file's joint array, the G1 29-DoF joint it holds
(`motionref.robot.g1` names without ``_joint``), or None for a joint the 29-DoF robot does not
have (hand fingers: dropped on import). 29-DoF joints a layout lacks are set to 0 on import.
``axes`` gives each column's rotation axis in its parent link frame (``x``, ``y``, ``z``, as
the MJCF ``axis``; every G1 hinge is along one of them): the axis signature motion libraries
that store per-joint axis-angles (HumanoidVerse ``pose_aa``) can be compared with.

`LAYOUTS` is the table (``motionref layouts`` prints it); `layouts_with(n)` the layouts of
``n`` columns. Sources (repository: file) are given per layout.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from motionref.robot import g1


@dataclass(frozen=True)
class JointLayout:
    """One known column order of G1 joint angles (rad)."""

    name: str
    """``--layout`` name."""
    columns: tuple[str | None, ...]
    """G1 29-DoF joint of each column (None: not a 29-DoF joint, dropped)."""
    column_names: tuple[str, ...]
    """The source's own name of each column (MJCF joint names without ``_joint``)."""
    axes: str
    """Rotation axis of each column: a string of ``x`` / ``y`` / ``z`` (one letter per column)."""
    summary: str
    """What the layout is, in a few words."""
    source: str
    """Where it comes from (repository: file) and who uses it."""

    @property
    def width(self) -> int:
        return len(self.columns)

    @property
    def missing(self) -> tuple[str, ...]:
        """29-DoF joints (IsaacLab order) this layout does not hold (set to 0 on import)."""
        held = set(c for c in self.columns if c is not None)
        return tuple(n for n in g1.JOINT_NAMES_ISAACLAB if n not in held)

    @property
    def dropped(self) -> tuple[str, ...]:
        """Source names of the columns that are not 29-DoF joints (dropped on import)."""
        return tuple(n for n, c in zip(self.column_names, self.columns, strict=True) if c is None)

    def to_isaaclab(self, values: np.ndarray) -> np.ndarray:
        """(T, 29) IsaacLab-ordered angles (rad) of (T, width) columns in this layout (absent: 0)."""
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != self.width:
            raise ValueError(f"layout {self.name} has {self.width} columns, got shape {values.shape}")
        out = np.zeros((values.shape[0], g1.NUM_JOINTS))
        index = {n: i for i, n in enumerate(g1.JOINT_NAMES_ISAACLAB)}
        for column, joint in enumerate(self.columns):
            if joint is not None:
                out[:, index[joint]] = values[:, column]
        return out


def _axis_of(joint: str) -> str:
    """The MJCF axis of a G1 joint, from its name (pitch: y, roll: x, yaw: z; knee, elbow: y)."""
    for part, axis in (("pitch", "y"), ("roll", "x"), ("yaw", "z"), ("knee", "y"), ("elbow", "y")):
        if part in joint:
            return axis
    raise KeyError(joint)


def _layout(name: str, joints: Sequence[str], summary: str, source: str,
            renames: dict[str, str | None] | None = None, axes: dict[str, str] | None = None) -> JointLayout:
    renames = renames or {}
    axes = axes or {}
    columns = tuple(renames.get(j, j) for j in joints)
    known = set(g1.JOINT_NAMES_MUJOCO)
    for joint in columns:
        if joint is not None and joint not in known:
            raise ValueError(f"layout {name}: {joint} is not a G1 29-DoF joint")
    return JointLayout(name, columns, tuple(joints),
                       "".join(axes.get(j) or _axis_of(j) for j in joints), summary, source)


_LEGS = g1.JOINT_NAMES_MUJOCO[:12]
_ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")
_HAND_37 = ("zero", "one", "two", "three", "four", "five", "six")

MUJOCO_29 = _layout(
    "mujoco-29", g1.JOINT_NAMES_MUJOCO,
    "G1 29-DoF, MuJoCo (depth-first) order: 12 legs, waist yaw/roll/pitch, 7 per arm",
    "unitreerobotics/unitree_ros: robots/g1_description/g1_29dof*.xml (and the SONIC MJCF); "
    "qpos[7:]; LAFAN1 retargeting, Kimodo, GMR, PHC, MimicKit, holosoma, ProtoMotions, mjlab",
)
ISAACLAB_29 = _layout(
    "isaaclab-29", g1.JOINT_NAMES_ISAACLAB,
    "G1 29-DoF, IsaacLab (breadth-first) order",
    "IsaacLab articulation order of the G1 USD; SONIC motion CSVs, BeyondMimic / unitree_rl_lab npz",
)
UNITREE_G1_23DOF = _layout(
    "unitree-g1-23dof",
    (*_LEGS, "waist_yaw",
     *(f"left_{j}" for j in _ARM), "left_wrist_roll",
     *(f"right_{j}" for j in _ARM), "right_wrist_roll"),
    "Unitree G1 23-DoF: 12 legs, waist yaw only, shoulder pitch/roll/yaw + elbow + wrist roll per arm",
    "unitreerobotics/unitree_ros: robots/g1_description/g1_23dof_rev_1_0.xml (MuJoCo order)",
)
HUMANOIDVERSE_23 = _layout(
    "humanoidverse-23",
    (*_LEGS, "waist_yaw", "waist_roll", "waist_pitch",
     *(f"left_{j}" for j in _ARM), *(f"right_{j}" for j in _ARM)),
    "HumanoidVerse G1 23: 12 legs, waist yaw/roll/pitch, shoulder pitch/roll/yaw + elbow per arm, no wrists",
    "LeCAR-Lab/ASAP: humanoidverse/config/robot/g1/g1_29dof_anneal_23dof.yaml; TeleHuman/PBHC: "
    "g1_23dof_lock_wrist.yaml; zixuan417/humanoid-general-motion-tracking (GMT): assets/robots/g1/g1.xml",
)
G1_37DOF_HANDS = _layout(
    "g1-37dof-hands",
    (*_LEGS, "torso",
     *(f"left_{j}" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow_pitch", "elbow_roll")),
     *(f"left_{h}" for h in _HAND_37),
     *(f"right_{j}" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow_pitch", "elbow_roll")),
     *(f"right_{h}" for h in _HAND_37)),
    "early G1 with Dex3 hands (2024): 12 legs, torso (waist yaw), shoulder pitch/roll/yaw + elbow "
    "pitch/roll per arm, 7 hand joints per hand (dropped)",
    "unitreerobotics/unitree_ros (2024): robots/g1_description/g1.xml, README 'Current G1 have 37 DOFs' "
    "(MuJoCo order); torso -> waist_yaw, elbow_pitch -> elbow, elbow_roll -> wrist_roll",
    renames={"torso": "waist_yaw",
             "left_elbow_pitch": "left_elbow", "left_elbow_roll": "left_wrist_roll",
             "right_elbow_pitch": "right_elbow", "right_elbow_roll": "right_wrist_roll",
             **{f"{s}_{h}": None for s in ("left", "right") for h in _HAND_37}},
    axes={"torso": "z",
          **{f"{s}_{h}": a for s in ("left", "right")
             for h, a in zip(_HAND_37, ("y", "z", "z", "z", "z", "z", "z"), strict=True)}},
)

LAYOUTS: dict[str, JointLayout] = {layout.name: layout for layout in (
    MUJOCO_29, ISAACLAB_29, UNITREE_G1_23DOF, HUMANOIDVERSE_23, G1_37DOF_HANDS)}
"""Every known layout by ``--layout`` name."""


def layouts_with(width: int) -> list[JointLayout]:
    """The known layouts of ``width`` columns (table order)."""
    return [layout for layout in LAYOUTS.values() if layout.width == width]


def get_layout(name: str) -> JointLayout:
    """The layout called ``name``; `KeyError` with the known names otherwise."""
    try:
        return LAYOUTS[name]
    except KeyError:
        raise KeyError(f"unknown joint layout {name!r}; known: {', '.join(LAYOUTS)}") from None


def known_widths() -> list[int]:
    """Column counts some known layout has (sorted)."""
    return sorted({layout.width for layout in LAYOUTS.values()})


__all__ = ["G1_37DOF_HANDS", "HUMANOIDVERSE_23", "ISAACLAB_29", "LAYOUTS", "MUJOCO_29", "UNITREE_G1_23DOF",
           "JointLayout", "get_layout", "known_widths", "layouts_with"]
