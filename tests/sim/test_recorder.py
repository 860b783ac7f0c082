"""Recording a running MuJoCo simulation at 50 Hz (SimulationRecorder, `motionref record`)."""

from __future__ import annotations

import mujoco
import numpy as np
from typer.testing import CliRunner

import motionref
from motionref.cli import app
from motionref.robot import g1
from motionref.robot.model import bundled_model
from motionref.sim import SimulationRecorder

runner = CliRunner()


def _kinematic_run(dt: float, seconds: float):
    """Drive the bundled model kinematically along a known trajectory; yield (time, qpos)."""
    model = bundled_model()
    model.opt.timestep = dt
    data = mujoco.MjData(model)
    names = g1.MJCF_JOINT_NAMES_MUJOCO
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names]

    def pose(t: float) -> np.ndarray:
        q = np.zeros(model.nq)
        q[:3] = [0.1 * t, 0.0, 0.75]
        yaw = 0.3 * t
        q[3:7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        for k, a in enumerate(adr):
            q[a] = g1.DEFAULT_JOINT_POS_MUJOCO[k] + 0.2 * np.sin(2 * np.pi * 0.5 * t + k)
        return q

    return model, data, pose, adr


def test_recorder_samples_on_the_50hz_grid_with_any_step():
    for dt in (0.005, 0.003):  # 0.003 does not divide 1/50: frames are interpolated
        model, data, pose, adr = _kinematic_run(dt, 1.0)
        recorder = SimulationRecorder(model, name="take")
        steps = int(round(1.0 / dt))
        for i in range(steps + 1):
            data.time = i * dt
            data.qpos[:] = pose(data.time)
            recorder.sample(data)
        motion = recorder.motion()
        assert motion.fps == 50 and motion.frames == int(np.floor(steps * dt * 50 + 1e-9)) + 1
        t = np.arange(motion.frames) / 50.0
        expected_root = np.stack([0.1 * t, 0 * t, 0.75 + 0 * t], axis=1)
        np.testing.assert_allclose(motion.root_pos, expected_root, atol=1e-9)
        joints_mj = np.array([[pose(tt)[a] for a in adr] for tt in t])
        # linear interpolation between steps: error bounded by the curvature over one step
        np.testing.assert_allclose(motion.joint_pos, joints_mj[:, g1.MUJOCO_TO_ISAACLAB], atol=2e-3 * dt / 0.003)
        np.testing.assert_allclose(motion.joint_pos[0], joints_mj[0, g1.MUJOCO_TO_ISAACLAB], atol=1e-12)


def test_recorder_saves_a_clean_motion(tmp_path):
    model, data, pose, _ = _kinematic_run(0.005, 0.5)
    recorder = SimulationRecorder(model, name="take")
    for i in range(101):
        data.time = i * 0.005
        data.qpos[:] = pose(data.time)
        recorder.sample(data)
    folder = recorder.save(tmp_path / "ds" / "take")
    (report,) = motionref.validate(tmp_path / "ds")
    assert report.ok, report.to_json()
    assert motionref.load_motion(folder).frames == recorder.frames


def test_record_command_from_a_qpos_log(tmp_path):
    model, data, pose, _ = _kinematic_run(0.005, 1.0)
    qpos = np.array([pose(i / 100.0) for i in range(101)])  # a 100 Hz log
    np.savez(tmp_path / "log.npz", qpos=qpos, fps=np.array([100.0]))
    result = runner.invoke(app, ["record", str(tmp_path / "log.npz"), str(tmp_path / "ds" / "run")])
    assert result.exit_code == 0, result.output
    motion = motionref.load_motion(tmp_path / "ds" / "run")
    assert motion.frames == 51  # 1 s at 50 Hz, resampled (not relabelled)
    np.testing.assert_allclose(motion.root_pos[-1], qpos[-1, :3], atol=1e-6)
    again = runner.invoke(app, ["record", str(tmp_path / "log.npz"), str(tmp_path / "ds" / "run")])
    assert again.exit_code == 2
    missing = runner.invoke(app, ["record", str(tmp_path / "nope.npz"), str(tmp_path / "x")])
    assert missing.exit_code == 2 and "no such file" in missing.output
