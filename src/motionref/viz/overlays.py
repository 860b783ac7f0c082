"""What a viewer draws for one motion, computed once when the motion is opened (pure numpy).

`prepare_motion` runs the forward kinematics of all 30 IsaacLab bodies for every frame and derives
the overlays: the root path on the floor, foot contacts, and the joints beyond their limits per
frame (drawn on the link each joint moves). A viewer then only indexes arrays per tick.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionref import quat
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.contact import foot_heights
from motionref.robot.kinematics import forward_kinematics
from motionref.robot.model import KinematicTree, default_tree

JOINT_LIMIT_TOLERANCE = 0.01
"""rad beyond a joint range before the link is coloured (the ``motionref check`` default, so the
6-decimal rounding of the CSV files never counts)."""

CONTACT_HEIGHT = 0.02
"""m: a foot whose lowest contact point is below this height touches the floor."""

PATH_HEIGHT = 0.003
"""m above the floor at which the root path is drawn (above the grid)."""

MAX_PATH_POINTS = 2000
"""The root path is thinned to at most this many points."""


@dataclass(frozen=True, eq=False)
class PreparedMotion:
    """Per-frame drawing data of one motion (T frames).

    Attributes:
        name: motion name.
        body_pos: (T, 30, 3) world positions of the IsaacLab bodies (m).
        body_quat: (T, 30, 4) world orientations (w, x, y, z).
        contacts: (T, 2) bool, [left, right] foot on the floor.
        violations: (T, 29) bool, IsaacLab joint beyond its range (+ tolerance).
        path: (N, 3) the root trajectory projected on the floor, N <= `MAX_PATH_POINTS`.
    """

    name: str
    body_pos: np.ndarray
    body_quat: np.ndarray
    contacts: np.ndarray
    violations: np.ndarray
    path: np.ndarray

    @property
    def frames(self) -> int:
        return int(self.body_pos.shape[0])

    def violating_bodies(self, frame: int) -> frozenset[int]:
        """IsaacLab bodies whose joint is beyond its limit at ``frame`` (joint i moves body i + 1)."""
        return frozenset(int(j) + 1 for j in np.flatnonzero(self.violations[frame]))

    def foot_positions(self, frame: int) -> np.ndarray:
        """(2, 3) world positions of the [left, right] sole centres at ``frame`` (the middle of
        the foot contact points, in the ankle roll link frame)."""
        feet = list(g1.FOOT_BODIES)
        centre = np.asarray(g1.FOOT_CONTACT_POINTS).mean(axis=0)
        return self.body_pos[frame, feet] + quat.rotate(self.body_quat[frame, feet], np.broadcast_to(centre, (2, 3)))


def joint_limit_violations(
    joint_pos: np.ndarray,
    limits: np.ndarray = g1.JOINT_LIMITS_ISAACLAB,
    tolerance: float = JOINT_LIMIT_TOLERANCE,
) -> np.ndarray:
    """(T, J) bool: joint angle below ``lower - tolerance`` or above ``upper + tolerance``.

    ``limits`` is (J, 2) lower / upper in the column order of ``joint_pos`` (IsaacLab by default).
    """
    joint_pos = np.asarray(joint_pos, dtype=np.float64)
    lower, upper = limits[:, 0], limits[:, 1]
    return (joint_pos < lower - tolerance) | (joint_pos > upper + tolerance)


def foot_contacts(heights: np.ndarray, threshold: float = CONTACT_HEIGHT) -> np.ndarray:
    """(T, 2) bool from (T, 2) lowest contact point heights (m): below ``threshold`` = contact."""
    return np.asarray(heights) < threshold


def floor_path(root_pos: np.ndarray, max_points: int = MAX_PATH_POINTS, height: float = PATH_HEIGHT) -> np.ndarray:
    """(N, 3) root xy at z = ``height``, every k-th frame (and the last) so that N <= max_points."""
    root_pos = np.asarray(root_pos, dtype=np.float64)
    frames = len(root_pos)
    if frames == 0:
        return np.zeros((0, 3))
    step = max(1, -(-frames // max(max_points - 1, 1)))
    index = np.arange(0, frames, step)
    if index[-1] != frames - 1:
        index = np.append(index, frames - 1)
    path = np.empty((len(index), 3))
    path[:, :2] = root_pos[index, :2]
    path[:, 2] = height
    return path


def path_segments(path: np.ndarray) -> np.ndarray:
    """(N - 1, 2, 3) consecutive point pairs of a polyline, for a line-segments primitive."""
    path = np.asarray(path)
    if len(path) < 2:
        return np.zeros((0, 2, 3))
    return np.stack([path[:-1], path[1:]], axis=1)


def prepare_motion(motion: Motion, tree: KinematicTree | None = None) -> PreparedMotion:
    """FK of every body and the overlays of a playable motion (joints, root pose present)."""
    tree = default_tree() if tree is None else tree
    if motion.joint_pos is None or motion.root_pos is None or motion.root_quat is None:
        raise ValueError(f"{motion.name}: needs joint_pos and the root pose to be drawn")
    root_pos, root_quat, joints = motion.root_pos, motion.root_quat, motion.joint_pos
    body_pos, body_quat = forward_kinematics(root_pos, root_quat, joints, None, tree)
    heights = foot_heights(root_pos, root_quat, joints, tree)
    return PreparedMotion(
        name=motion.name,
        body_pos=body_pos,
        body_quat=body_quat,
        contacts=foot_contacts(heights),
        violations=joint_limit_violations(joints),
        path=floor_path(root_pos),
    )
