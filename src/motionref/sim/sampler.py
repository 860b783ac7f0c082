"""Sampling a running MuJoCo simulation of the G1 at 50 Hz into a motion folder.

    recorder = SimulationRecorder(model, name="my_take")
    while running:
        mujoco.mj_step(model, data)
        recorder.sample(data)            # keeps one frame per 1/50 s of simulated time
    recorder.save("reference/my_motions/my_take")

Frames sit exactly on the 50 Hz grid of simulated time (``data.time``): a frame that falls
between two physics steps is interpolated (linear for positions and joint angles, slerp for the
root orientation), so any physics step works. Body data comes from the stack's FK of the sampled
root pose and joints; velocities are the stack's filtered differences.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from motionref import quat as Q
from motionref.io.folder import save_motion
from motionref.motion import FPS, Motion
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints
from motionref.robot.model import KinematicTree, check_joints


class SimulationRecorder:
    """Collects 50 Hz frames (root pose + 29 joints) from ``MjData`` of a G1 model."""

    def __init__(self, model: mujoco.MjModel, name: str = "recording", fps: float = FPS,
                 bodies: list[int] | None = None) -> None:
        check_joints(model)
        self.model = model
        self.name = name
        self.fps = float(fps)
        self.bodies = bodies
        self._tree = KinematicTree.from_model(model)
        joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in g1.MJCF_JOINT_NAMES_ISAACLAB]
        self._joint_qpos_isaaclab = np.array([model.jnt_qposadr[j] for j in joint_ids])
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if not free:
            raise ValueError("the model has no free joint: cannot record a root pose")
        self._root_qpos = int(model.jnt_qposadr[free[0]])
        self._frames: list[np.ndarray] = []  # rows: root xyz, root wxyz, 29 joints IsaacLab
        self._previous: tuple[float, np.ndarray] | None = None
        self._start_time: float | None = None

    def _row(self, data: mujoco.MjData) -> np.ndarray:
        root = data.qpos[self._root_qpos : self._root_qpos + 7]
        return np.concatenate([root, data.qpos[self._joint_qpos_isaaclab]])

    @property
    def frames(self) -> int:
        return len(self._frames)

    def sample(self, data: mujoco.MjData) -> int:
        """Call after every physics step; returns how many 50 Hz frames this step added."""
        now = float(data.time)
        row = self._row(data)
        if self._start_time is None:
            self._start_time = now
            self._frames.append(row)
            self._previous = (now, row)
            return 1
        added = 0
        prev_time, prev_row = self._previous  # type: ignore[misc]
        while True:
            target = self._start_time + len(self._frames) / self.fps
            if target > now + 1e-9:
                break
            span = now - prev_time
            alpha = 1.0 if span <= 0 else (target - prev_time) / span
            frame = prev_row + alpha * (row - prev_row)
            frame[3:7] = Q.slerp(prev_row[3:7], row[3:7], alpha)
            self._frames.append(frame)
            added += 1
        self._previous = (now, row)
        return added

    def motion(self) -> Motion:
        """The recorded frames as a complete 50 Hz `Motion` (FK bodies, filtered velocities)."""
        if not self._frames:
            raise ValueError("nothing recorded yet: call sample(data) after physics steps")
        rows = np.array(self._frames)
        root_quat = Q.make_continuous(Q.normalize(rows[:, 3:7]))
        motion = motion_from_root_and_joints(self.name, rows[:, :3], root_quat, rows[:, 7:], fps=self.fps,
                                             bodies=self.bodies, tree=self._tree)
        motion.info = {"source": "MuJoCo simulation (SimulationRecorder)"}
        return motion

    def save(self, folder: str | os.PathLike[str], *, precision: int = 6, force: bool = False) -> Path:
        """Write the recording as a motion folder, atomically."""
        return save_motion(self.motion(), Path(folder), precision, force=force)
