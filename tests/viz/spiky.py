"""A motion whose findings outnumber what a table keeps per code (tests of marked frames)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import motionref
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints


def save_spiky_motion(dataset: Path, frames: int = 210, spikes: int = 40) -> Path:
    """Save "jumpy" into ``dataset``: a standing G1 whose left shoulder pitch (wide limits: joint
    jumps only) spikes by 0.5 rad for one frame every 5 frames from frame 5. More than the table
    keeps per code, so a summary finding would span frames 4..206. Returns the motion folder."""
    joints = np.tile(g1.DEFAULT_JOINT_POS_ISAACLAB, (frames, 1))
    column = g1.JOINT_NAMES_ISAACLAB.index("left_shoulder_pitch")
    for k in range(spikes):
        joints[5 + 5 * k, column] += 0.5
    root_pos = np.tile([0.0, 0.0, g1.STANDING_PELVIS_HEIGHT], (frames, 1))
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    motion = motion_from_root_and_joints("jumpy", root_pos, root_quat, joints)
    folder = dataset / "jumpy"
    motionref.save_motion(motion, folder, precision=17)
    return folder
