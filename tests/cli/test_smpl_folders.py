"""SMPL data in motion folders (issue 21 point 4): the rows reach the observations as stored,
``validate`` warns about SMPL counts other than 24 / 21, ``info`` names the encoder modes."""

from __future__ import annotations

import json

import numpy as np
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from motionref.cli import app
from motionref.io.folder import load_motion, motion_files
from motionref.motion import Motion
from motionref.runtime.observations import compute_observation
from motionref.runtime.player import Player

runner = CliRunner()


def write(folder, motion):
    folder.mkdir(parents=True)
    for name, data in motion_files(motion).items():
        (folder / name).write_bytes(data)


def smpl_motion(name, joints=24, poses=21, frames=12):
    rng = np.random.default_rng(3)
    q = Rotation.random(frames, random_state=1).as_quat()[:, [3, 0, 1, 2]].reshape(frames, 1, 4)
    return Motion(name, joint_pos=rng.normal(size=(frames, 29)), joint_vel=rng.normal(size=(frames, 29)),
                  body_pos=rng.normal(size=(frames, 1, 3)), body_quat=q, body_lin_vel=np.zeros((frames, 1, 3)),
                  body_ang_vel=np.zeros((frames, 1, 3)), smpl_joint=rng.normal(size=(frames, joints, 3)),
                  smpl_pose=rng.normal(size=(frames, poses, 3)), body_indexes=[0])


def test_smpl_rows_reach_the_observations_as_the_file_holds_them(tmp_path):
    write(tmp_path / "m", smpl_motion("m"))
    motion = load_motion(tmp_path / "m")
    rows = [line.split(",") for line in (tmp_path / "m" / "smpl_joint.csv").read_text().splitlines()[1:]]
    poses = [line.split(",") for line in (tmp_path / "m" / "smpl_pose.csv").read_text().splitlines()[1:]]
    player = Player([motion])
    player.press("T")
    for f in range(3):
        state = player.tick([1, 0, 0, 0])
        got = compute_observation("smpl_joints_2frame_step1", motion, state)
        expected = [float(v) for v in rows[f]] + [float(v) for v in rows[f + 1]]  # joint-major rows, unchanged
        np.testing.assert_allclose(got, expected, atol=0)
        pose = compute_observation("smpl_elbow_wrist_poses_10frame_step1", motion, state).reshape(10, 12)
        np.testing.assert_allclose(pose[0], [float(v) for v in poses[f][51:63]], atol=0)  # entries 17..20


def test_validate_warns_about_smpl_counts_and_info_names_the_modes(tmp_path):
    write(tmp_path / "ds" / "a_ok", smpl_motion("a_ok"))
    write(tmp_path / "ds" / "b_22", smpl_motion("b_22", joints=22, poses=20))
    robot_only = smpl_motion("c_robot").copy(smpl_joint=None, smpl_pose=None)
    write(tmp_path / "ds" / "c_robot", robot_only)
    result = runner.invoke(app, ["validate", str(tmp_path / "ds"), "--json"])
    data = json.loads(result.output)
    text = json.dumps(data)
    assert text.count("smpl_count") == 2, text
    assert "22 SMPL joints" in text and "20 SMPL poses" in text
    info = json.loads(runner.invoke(app, ["info", str(tmp_path / "ds"), "--json"]).output)["motions"]
    modes = {m["name"]: m["encoder_modes"] for m in info}
    assert modes == {"a_ok": ["g1", "teleop", "smpl"], "b_22": ["g1", "teleop"], "c_robot": ["g1", "teleop"]}
    assert [m["smpl_joints"] for m in info] == [24, 22, 0]


def test_check_warns_about_smpl_counts(tmp_path):
    write(tmp_path / "ds" / "b_22", smpl_motion("b_22", joints=22))
    result = runner.invoke(app, ["check", str(tmp_path / "ds"), "--json"])
    text = result.output
    assert text.count('"smpl_count"') == 1 and "22 SMPL joints" in text, text[-2000:]
