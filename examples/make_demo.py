"""Regenerate the demo dataset bundled in ``src/motionref/data/demo`` (run from the repo root).

Three short, FK-consistent 50 Hz motions on the bundled G1 model: standing, a squat, a wave.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

import motionref
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints

FPS = 50.0
TARGET = Path(__file__).resolve().parents[1] / "src" / "motionref" / "data" / "demo"


def _root(frames: int, height: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    pos = np.zeros((frames, 3))
    pos[:, 2] = height
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    return pos, quat


def stand(seconds: float = 2.0) -> motionref.Motion:
    frames = int(seconds * FPS)
    joints = np.tile(g1.DEFAULT_JOINT_POS_ISAACLAB, (frames, 1))
    pos, quat = _root(frames, g1.STANDING_PELVIS_HEIGHT)
    return motion_from_root_and_joints("demo_stand", pos, quat, joints, info={"source": "examples/make_demo.py"})


def wave(seconds: float = 3.0) -> motionref.Motion:
    frames = int(seconds * FPS)
    t = np.arange(frames) / FPS
    joints = np.tile(g1.DEFAULT_JOINT_POS_ISAACLAB, (frames, 1))
    il = {n: i for i, n in enumerate(g1.JOINT_NAMES_ISAACLAB)}
    ramp = np.clip(t / 0.5, 0, 1) * np.clip((seconds - t) / 0.5, 0, 1)
    joints[:, il["right_shoulder_roll"]] += -1.2 * ramp
    joints[:, il["right_elbow"]] += (-0.4 + 0.4 * np.sin(2 * np.pi * 1.0 * t)) * ramp
    pos, quat = _root(frames, g1.STANDING_PELVIS_HEIGHT)
    return motion_from_root_and_joints("demo_wave", pos, quat, joints, info={"source": "examples/make_demo.py"})


def main() -> None:
    motions = [stand(), wave()]
    if TARGET.exists():
        shutil.rmtree(TARGET)
    motionref.save_dataset(motions, TARGET)
    print(f"wrote {len(motions)} motions to {TARGET}")


if __name__ == "__main__":
    main()
