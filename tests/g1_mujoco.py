"""Reference G1 kinematics from MuJoCo itself (``mj_kinematics`` on the bundled model), for tests.

Independent of `motionref.robot.kinematics` and `motionref.robot.contact`: joint angles go into
``qpos`` by MJCF joint name, body poses come from ``xpos`` / ``xquat`` by link name, and foot
heights from the model's own foot contact sphere geoms (centre z minus radius).
"""

from __future__ import annotations

import mujoco
import numpy as np

from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.model import load_model

_MODEL = None


def _model() -> mujoco.MjModel:
    global _MODEL
    if _MODEL is None:
        _MODEL = load_model()
    return _MODEL


def mujoco_poses(motion: Motion, frames: np.ndarray | None = None):
    """World body positions (F, 30, 3), quaternions (F, 30, 4) by IsaacLab body index, and the
    lowest foot contact sphere bottom per foot (F, 2) [left, right], for the chosen frames."""
    model = _model()
    data = mujoco.MjData(model)
    frames = np.arange(motion.frames) if frames is None else np.asarray(frames)
    qpos_index = [int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)])
                  for n in g1.MJCF_JOINT_NAMES_ISAACLAB]
    body_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in g1.BODY_NAMES]
    foot_geoms = [[g for g in range(model.ngeom) if model.geom(g).name.startswith(f"{side}_foot_contact")]
                  for side in ("left", "right")]
    assert all(len(g) == 4 for g in foot_geoms)
    pos = np.zeros((len(frames), g1.NUM_BODIES, 3))
    rot = np.zeros((len(frames), g1.NUM_BODIES, 4))
    feet = np.zeros((len(frames), 2))
    for row, f in enumerate(frames):
        data.qpos[:3] = motion.root_pos[f]
        data.qpos[3:7] = motion.root_quat[f]
        data.qpos[qpos_index] = motion.joint_pos[f]
        mujoco.mj_kinematics(model, data)
        pos[row] = data.xpos[body_ids]
        rot[row] = data.xquat[body_ids]
        for side, geoms in enumerate(foot_geoms):
            feet[row, side] = min(data.geom_xpos[g, 2] - model.geom_size[g, 0] for g in geoms)
    return pos, rot, feet


def same_rotation_error(q1: np.ndarray, q2: np.ndarray) -> float:
    """Largest |1 - |q1 . q2|| (0 for equal rotations, sign ignored)."""
    return float(np.max(1.0 - np.abs(np.sum(q1 * q2, axis=-1))))
