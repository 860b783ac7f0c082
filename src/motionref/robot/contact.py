"""Foot contact geometry of the G1: where the foot contact spheres are, how high their lowest points are.

Each foot (IsaacLab bodies `g1.FOOT_BODIES`: left / right ankle roll link) carries four contact
spheres of radius `g1.FOOT_CONTACT_RADIUS` centred at `g1.FOOT_CONTACT_POINTS` (ankle roll link
frame): heel and toe, inner and outer. The *height* of a contact point is the height of the bottom
of its sphere, ``centre_z - radius``: the default pose at `g1.STANDING_PELVIS_HEIGHT` puts the
lowest one at z = 0. World frame, Z up, metres; joint angles in IsaacLab order.
"""

from __future__ import annotations

import numpy as np

from motionref import quat
from motionref.robot import g1
from motionref.robot.kinematics import forward_kinematics
from motionref.robot.model import KinematicTree


def foot_contact_centres(
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos_isaaclab: np.ndarray,
    tree: KinematicTree | None = None,
) -> np.ndarray:
    """(T, 2, 4, 3) world positions (m) of the contact sphere centres, [left, right] x 4 points.

    Args:
        root_pos: (T, 3) pelvis position, world frame (m).
        root_quat: (T, 4) pelvis orientation (w, x, y, z), world frame (unit).
        joint_pos_isaaclab: (T, 29) joint angles (rad), IsaacLab order.
        tree: kinematic tree (default: the bundled SONIC G1 model's).
    """
    foot_pos, foot_quat = forward_kinematics(
        root_pos, root_quat, joint_pos_isaaclab, list(g1.FOOT_BODIES), tree
    )
    offsets = np.asarray(g1.FOOT_CONTACT_POINTS)[None, None]  # (1, 1, 4, 3)
    return foot_pos[:, :, None, :] + quat.rotate(foot_quat[:, :, None, :], offsets)


def foot_heights(
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos_isaaclab: np.ndarray,
    tree: KinematicTree | None = None,
) -> np.ndarray:
    """(T, 2) height (m, world z) of the lowest contact point of the [left, right] foot per frame.

    The height of a contact point is the bottom of its sphere (centre z minus
    `g1.FOOT_CONTACT_RADIUS`); 0 means the foot touches a floor at z = 0.
    """
    centres = foot_contact_centres(root_pos, root_quat, joint_pos_isaaclab, tree)
    return centres[..., 2].min(axis=-1) - g1.FOOT_CONTACT_RADIUS


def lowest_foot_height(
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos_isaaclab: np.ndarray,
    tree: KinematicTree | None = None,
) -> np.ndarray:
    """(T,) height (m) of the lowest contact point of either foot per frame (see `foot_heights`)."""
    return foot_heights(root_pos, root_quat, joint_pos_isaaclab, tree).min(axis=-1)
