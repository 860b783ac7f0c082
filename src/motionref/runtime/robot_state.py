"""Robot-state observation terms of the policy contract, and their histories.

Per control tick one state entry is recorded (``POLICY_BEHAVIOR.md``): the pelvis IMU quaternion
``q_imu`` (w, x, y, z, world), the pelvis gyro (rad/s, pelvis frame), joint angles and velocities
(the robot reports them in MuJoCo order), and the previous tick's raw action (IsaacLab order,
zeros at the start). The terms of one entry:

=========================  ===  =================================================================
``base_angular_velocity``    3  the gyro
``body_joint_positions``    29  joint angle minus its default angle, IsaacLab order (rad)
``body_joint_velocities``   29  joint velocity, IsaacLab order (rad/s)
``last_actions``            29  the raw action of the previous tick, IsaacLab order
``gravity_dir``              3  ``rotate(conj(q_imu), (0, 0, -1))`` with the quaternion *not*
                                normalised: ``[2(qw qy - qx qz), -2(qy qz + qw qx),
                                1 - 2(qw² + qz²)]``
=========================  ===  =================================================================

``his_<term>_{N}frame_step1`` is the last N entries, oldest first, newest = this tick's. Before N
entries exist the missing oldest slots are *zero entries*: zeros for angles (the default pose),
velocities, gyro and actions, and — their quaternion being (0, 0, 0, 0) — gravity (0, 0, +1).
The history is never cleared (not on motion change or restart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionref.robot import g1
from motionref.runtime.policy_config import ROBOT_TERMS

_DEFAULT_IL = np.array(g1.DEFAULT_JOINT_POS_ISAACLAB)
_M2I = np.array(g1.MUJOCO_TO_ISAACLAB)


@dataclass(frozen=True)
class RobotState:
    """What the robot (or simulator) reports at one control tick.

    Attributes:
        imu_quat: (4,) pelvis orientation (w, x, y, z), world frame (as read, not normalised).
        gyro: (3,) pelvis angular velocity (rad/s), pelvis frame.
        q: (29,) joint angles (rad), MuJoCo order.
        dq: (29,) joint velocities (rad/s), MuJoCo order.
    """

    imu_quat: np.ndarray
    gyro: np.ndarray
    q: np.ndarray
    dq: np.ndarray

    @classmethod
    def of(cls, imu_quat: object, gyro: object, q: object, dq: object) -> RobotState:
        """Build from any array-likes (float64 copies, shapes checked)."""
        arrays = [np.array(v, dtype=np.float64).reshape(-1) for v in (imu_quat, gyro, q, dq)]
        for name, arr, size in zip(("imu_quat", "gyro", "q", "dq"), arrays, (4, 3, 29, 29), strict=True):
            if arr.size != size:
                raise ValueError(f"RobotState.{name} needs {size} values, got {arr.size}")
        return cls(*arrays)


def gravity_dir(imu_quat: np.ndarray) -> np.ndarray:
    """Gravity direction in the pelvis frame from the (unnormalised) IMU quaternion (w, x, y, z).

    ``(0, 0, -1)`` for the identity, ``(0, 0, +1)`` for the zero quaternion of a padded slot.
    """
    w, x, y, z = (float(v) for v in imu_quat)
    return np.array([2.0 * (w * y - x * z), -2.0 * (y * z + w * x), 1.0 - 2.0 * (w * w + z * z)])


def entry_values(state: RobotState, last_action: np.ndarray) -> dict[str, np.ndarray]:
    """The robot-state terms of one entry (``last_action``: previous raw action, IsaacLab order)."""
    return {
        "base_angular_velocity": np.array(state.gyro, dtype=np.float64),
        "body_joint_positions": state.q[_M2I] - _DEFAULT_IL,
        "body_joint_velocities": state.dq[_M2I],
        "last_actions": np.array(last_action, dtype=np.float64).reshape(-1),
        "gravity_dir": gravity_dir(state.imu_quat),
    }


def zero_entry() -> dict[str, np.ndarray]:
    """The values of a padded (never recorded) history slot."""
    values = {name: np.zeros(dim) for name, dim in ROBOT_TERMS.items()}
    values["gravity_dir"] = gravity_dir(np.zeros(4))
    return values


class StateHistory:
    """The last ``capacity`` robot-state entries, padded with zero entries.

    Args:
        capacity: the longest history read (N of the config's ``his_*`` terms; at least 1).
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"history capacity must be at least 1, got {capacity}")
        self.capacity = int(capacity)
        zero = zero_entry()
        # rows oldest first; the last row is the newest entry
        self._rows = {name: np.tile(zero[name], (self.capacity, 1)) for name in ROBOT_TERMS}
        self.entries = 0

    def push(self, state: RobotState, last_action: np.ndarray) -> None:
        """Record this tick's entry (the state just read and the previous raw action)."""
        values = entry_values(state, last_action)
        for name, rows in self._rows.items():
            rows[:-1] = rows[1:]
            rows[-1] = values[name]
        self.entries += 1

    def current(self, term: str) -> np.ndarray:
        """The newest entry's value of a robot-state term (a copy)."""
        return self._rows[term][-1].copy()

    def history(self, term: str, frames: int) -> np.ndarray:
        """``his_<term>_{frames}frame_step1``: the last ``frames`` entries, oldest first, flat."""
        if not 1 <= frames <= self.capacity:
            raise ValueError(f"history of {frames} frames requested, capacity is {self.capacity}")
        return self._rows[term][-frames:].reshape(-1).copy()
