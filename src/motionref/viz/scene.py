"""Put a motion frame into a MuJoCo model: root pose and joint angles into ``qpos``, by joint name.

The joint angles of a `Motion` are in IsaacLab order; ``qpos`` follows the model's own joint
order. `PoseWriter` looks up each G1 joint by its MJCF name (``left_hip_pitch_joint`` ...) in the
model and writes its ``qpos`` address, so any model with the 29 G1 joints works (the bundled one,
a user mesh model), whatever its tree order. The root pose goes into the model's free joint.
Units: m, rad; quaternions (w, x, y, z).
"""

from __future__ import annotations

import mujoco
import numpy as np

from motionref import quat
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.model import check_joints


class PoseWriter:
    """Writes root pose + IsaacLab-ordered joint angles of a motion frame into ``data.qpos``."""

    def __init__(self, model: mujoco.MjModel) -> None:
        check_joints(model)
        self.model = model
        self.joint_qpos = np.array([
            int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)])
            for name in g1.MJCF_JOINT_NAMES_ISAACLAB
        ], dtype=np.intp)
        """(29,) qpos address of each IsaacLab joint column."""
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        self.root_qpos: int | None = int(model.jnt_qposadr[free[0]]) if free else None
        """qpos address of the free joint (3 position + 4 quaternion values), None without one."""

    def write(
        self, data: mujoco.MjData, joint_pos: np.ndarray | None,
        root_pos: np.ndarray | None = None, root_quat: np.ndarray | None = None,
    ) -> None:
        """Set ``data.qpos`` from one frame: (29,) rad IsaacLab order, (3,) m, (4,) w, x, y, z."""
        if self.root_qpos is not None:
            a = self.root_qpos
            data.qpos[a : a + 3] = (0.0, 0.0, g1.STANDING_PELVIS_HEIGHT) if root_pos is None else root_pos
            q = np.array([1.0, 0.0, 0.0, 0.0]) if root_quat is None else quat.normalize(root_quat)
            data.qpos[a + 3 : a + 7] = q if np.any(q) else (1.0, 0.0, 0.0, 0.0)
        if joint_pos is not None:
            data.qpos[self.joint_qpos] = joint_pos

    def write_frame(self, data: mujoco.MjData, motion: Motion, frame: int) -> None:
        """`write` frame ``frame`` of ``motion`` (missing arrays: default pose / standing root)."""
        joint_pos = motion.joint_pos[frame] if motion.joint_pos is not None and motion.num_joints == g1.NUM_JOINTS else None
        if joint_pos is None:
            joint_pos = g1.DEFAULT_JOINT_POS_ISAACLAB
        root_pos = motion.root_pos[frame] if motion.root_pos is not None else None
        root_quat = motion.root_quat[frame] if motion.root_quat is not None else None
        self.write(data, np.nan_to_num(joint_pos),
                   None if root_pos is None else np.nan_to_num(root_pos),
                   None if root_quat is None else np.nan_to_num(root_quat))


def flagged_codes(findings: list, frame: int) -> list[str]:
    """Codes of the findings (objects with ``code`` and ``frames``) whose frame range holds ``frame``."""
    codes = []
    for f in findings:
        if f.frames is not None and f.frames[0] <= frame <= f.frames[1] and f.code not in codes:
            codes.append(f.code)
    return codes
