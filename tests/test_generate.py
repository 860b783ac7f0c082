"""Procedural motions (`motionref.generate`) and ``motionref generate``.

Body poses and foot heights are checked against MuJoCo's own kinematics (`tests.g1_mujoco`), not
against motionref's FK.
"""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import motionref
from motionref import quat
from motionref.cli import app
from motionref.generate import (
    GENERATOR_KINDS,
    SWEEP_LIMIT_MARGIN,
    GenerateError,
    contact_schedule,
    generate,
)
from motionref.robot import g1
from tests.g1_mujoco import mujoco_poses, same_rotation_error

runner = CliRunner()
ALL_BODIES = list(range(g1.NUM_BODIES))
FLOOR_TOLERANCE = 0.01  # m: the rules of the brief
JOINT = {n: i for i, n in enumerate(g1.JOINT_NAMES_ISAACLAB)}
DEFAULT = np.asarray(g1.DEFAULT_JOINT_POS_ISAACLAB)

_CACHE: dict[tuple[str, int], motionref.Motion] = {}


def motion_of(kind: str, seed: int = 0) -> motionref.Motion:
    """Generated once per (kind, seed) with all 30 bodies (read-only use in the tests)."""
    if (kind, seed) not in _CACHE:
        _CACHE[kind, seed] = generate(kind, seed=seed, bodies=ALL_BODIES)
    return _CACHE[kind, seed]


CASES = [(k, 0) for k in GENERATOR_KINDS] + [("squat", 3), ("wave", 5), ("step-in-place", 11)]


@pytest.mark.parametrize(("kind", "seed"), CASES)
def test_generated_motion_validates_clean(tmp_path, kind, seed):
    motion = motion_of(kind, seed)
    folder = motionref.save_motion(motion, tmp_path / motion.name)
    (report,) = motionref.validate(folder)
    assert report.ok, [str(e) for e in report.errors]
    assert report.errors == []
    assert report.verdict.frames == motion.frames
    assert report.verdict.joints == 29
    assert list(report.verdict.body_part_indexes) == ALL_BODIES


@pytest.mark.parametrize(("kind", "seed"), CASES)
def test_within_joint_limits_smooth_and_50hz(kind, seed):
    motion = motion_of(kind, seed)
    assert motion.fps == 50.0
    lower, upper = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    assert (motion.joint_pos >= lower).all() and (motion.joint_pos <= upper).all()
    steps = np.abs(np.diff(motion.joint_pos, axis=0))
    assert steps.max() < 0.1  # rad per frame: no jumps
    # continuous velocity: second differences stay below 0.02 rad/frame^2 (50 rad/s^2)
    assert np.abs(np.diff(motion.joint_pos, 2, axis=0)).max() < 0.02
    # starts and ends at rest in the default pose
    np.testing.assert_allclose(motion.joint_pos[0], DEFAULT, atol=1e-12)
    np.testing.assert_allclose(motion.joint_pos[-1], DEFAULT, atol=1e-12)
    assert np.abs(motion.joint_vel[[0, -1]]).max() < 1e-3
    assert np.abs(motion.body_lin_vel[[0, -1]]).max() < 1e-3


@pytest.mark.parametrize(("kind", "seed"), CASES)
def test_body_data_is_mujoco_fk_of_root_and_joints(kind, seed):
    motion = motion_of(kind, seed)
    frames = np.linspace(0, motion.frames - 1, 40).astype(int)
    pos, rot, _ = mujoco_poses(motion, frames)
    # the stack's FK (rest quaternions as written; MuJoCo normalises them): within 5e-6 m
    np.testing.assert_allclose(motion.body_pos[frames], pos, atol=5e-6)
    assert same_rotation_error(quat.normalize(motion.body_quat[frames]), rot) < 1e-11
    # root upright, heading 0, starts over the origin
    np.testing.assert_allclose(motion.root_quat, np.tile([1.0, 0, 0, 0], (motion.frames, 1)), atol=1e-12)
    np.testing.assert_allclose(motion.root_pos[0, :2], [0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(("kind", "seed"), CASES)
def test_feet_follow_the_floor_rules(kind, seed):
    motion = motion_of(kind, seed)
    planned = contact_schedule(kind, seed=seed)
    assert planned.shape == (motion.frames, 2)
    assert planned.any(axis=1).all()  # some foot always stands
    _, _, heights = mujoco_poses(motion)
    assert heights.min() > -FLOOR_TOLERANCE  # never below the floor by more than 1 cm
    assert np.abs(heights[planned]).max() < FLOOR_TOLERANCE  # standing feet on the floor
    # the pelvis height is solved per frame: the lowest standing point is exactly on z = 0
    lowest_standing = np.where(planned, heights, np.inf).min(axis=1)
    # (solved with the stack's FK; these heights are MuJoCo's, whose normalised rest quaternions
    # put the feet up to ~1.2e-6 m elsewhere)
    np.testing.assert_allclose(lowest_standing, 0.0, atol=5e-6)
    # a standing foot does not slide: its ankle stays within 1 cm in x, y while it stands
    for foot, body in enumerate(g1.FOOT_BODIES):
        xy = motion.body_pos[:, body, :2]
        start = None
        for t in range(motion.frames):
            if not planned[t, foot]:
                start = None
                continue
            start = t if start is None else start
            assert np.linalg.norm(xy[t] - xy[start]) < FLOOR_TOLERANCE, (foot, start, t)


def test_stand_is_the_default_pose_at_the_standing_height():
    motion = motion_of("stand")
    assert motion.frames == 150
    np.testing.assert_allclose(motion.joint_pos, np.tile(DEFAULT, (150, 1)), atol=0)
    np.testing.assert_allclose(motion.root_pos[:, 2], g1.STANDING_PELVIS_HEIGHT, atol=1e-4)


def test_squat_lowers_the_pelvis_with_feet_flat():
    motion = motion_of("squat")
    drop = motion.root_pos[0, 2] - motion.root_pos[:, 2].min()
    assert 0.08 < drop < 0.35
    assert motion.info["parameters"]["squats"] >= 1
    # both feet stand throughout
    assert contact_schedule("squat").all()


def test_wave_raises_one_arm_and_swings_it():
    motion = motion_of("wave")
    wrist, shoulder = motion.body_pos[:, 29], motion.body_pos[:, 17]  # right wrist yaw, shoulder roll
    raised = wrist[:, 2] > shoulder[:, 2]
    assert raised.sum() > 0.4 * motion.frames
    assert np.ptp(wrist[raised, 1]) > 0.05  # swings side to side
    left_arm = [JOINT[n] for n in g1.JOINT_NAMES_ISAACLAB if n.startswith("left_") and
                ("shoulder" in n or "elbow" in n or "wrist" in n)]  # fmt: skip
    np.testing.assert_allclose(motion.joint_pos[:, left_arm], np.tile(DEFAULT[left_arm], (motion.frames, 1)))


def test_step_in_place_lifts_each_foot_and_lands_on_the_same_spot():
    motion = motion_of("step-in-place")
    planned = contact_schedule("step-in-place")
    _, _, heights = mujoco_poses(motion)
    for foot, body in enumerate(g1.FOOT_BODIES):
        assert (~planned[:, foot]).any()
        assert heights[:, foot].max() > 0.04  # lifted at least 4 cm
        np.testing.assert_allclose(motion.body_pos[-1, body, :2], motion.body_pos[0, body, :2], atol=0.005)


def test_joint_sweep_reaches_both_limits_of_every_joint():
    motion = motion_of("joint-sweep")
    lower = g1.JOINT_LIMITS_ISAACLAB[:, 0] + SWEEP_LIMIT_MARGIN
    upper = g1.JOINT_LIMITS_ISAACLAB[:, 1] - SWEEP_LIMIT_MARGIN
    np.testing.assert_allclose(motion.joint_pos.min(axis=0), lower, atol=1e-9)
    np.testing.assert_allclose(motion.joint_pos.max(axis=0), upper, atol=1e-9)
    assert sorted(motion.info["parameters"]["joint_order"]) == sorted(g1.JOINT_NAMES_ISAACLAB)
    # one joint moves at a time, except while a leg lifts or sets down (hip, knee, ankle pitch)
    moving = (np.abs(np.diff(motion.joint_pos, axis=0)) > 1e-12).sum(axis=1)
    assert moving.max() <= 3
    assert (moving <= 1).mean() > 0.9
    assert motion.info["seed"] == "unused"


def test_seconds_and_seed():
    assert generate("squat", seconds=5.0).frames == 250
    assert generate("joint-sweep", seconds=120.0).frames == 6000
    a, b = generate("squat", seed=1), generate("squat", seed=1)
    np.testing.assert_array_equal(a.joint_pos, b.joint_pos)
    assert np.abs(generate("squat", seed=2).joint_pos - a.joint_pos).max() > 1e-3
    np.testing.assert_array_equal(generate("stand", seed=5).joint_pos, generate("stand", seed=6).joint_pos)
    assert generate("wave", name="hello").name == "hello"
    assert generate("joint-sweep", seconds=60.0 * 3).frames == 9000


@pytest.mark.parametrize(
    ("kind", "seconds", "message"),
    [("hop", None, "unknown motion kind"), ("squat", 1.0, "at least"), ("joint-sweep", 10.0, "at least"),
     ("wave", float("nan"), "finite")],
)  # fmt: skip
def test_bad_requests_raise_generate_error(kind, seconds, message):
    with pytest.raises(GenerateError, match=message):
        generate(kind, seconds=seconds)


# ---- CLI -------------------------------------------------------------------------------------------
def test_cli_generate_writes_one_motion_folder(tmp_path):
    out = tmp_path / "my_squat"
    result = runner.invoke(app, ["generate", "squat", str(out), "--seconds", "4", "--seed", "2", "--bodies", "all"])
    assert result.exit_code == 0, result.output
    motion = motionref.load_motion(out)
    assert motion.frames == 200 and motion.body_indexes == ALL_BODIES
    np.testing.assert_allclose(motion.joint_pos, generate("squat", 4.0, seed=2).joint_pos, atol=1e-6)
    assert all(r.ok for r in motionref.validate(out))
    assert "generator" in (out / "info.txt").read_text()
    # an existing folder needs --force
    again = runner.invoke(app, ["generate", "squat", str(out)])
    assert again.exit_code == 2 and "--force" in again.output and "Traceback" not in again.output
    assert runner.invoke(app, ["generate", "stand", str(out), "--force", "--bodies", "root"]).exit_code == 0
    assert motionref.load_motion(out).body_indexes == [0]


def test_cli_generate_into_a_dataset(tmp_path):
    for kind in ("stand", "wave"):
        result = runner.invoke(app, ["generate", kind, str(tmp_path / "ds"), "--dataset"])
        assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "ds").iterdir() if p.is_dir()) == ["stand", "wave"]
    assert (tmp_path / "ds" / "motion_summary.txt").exists()
    reports = motionref.validate(tmp_path / "ds")
    assert [r.name for r in reports] == ["stand", "wave"] and all(r.ok for r in reports)


@pytest.mark.parametrize(
    "args", [["hop", "x"], ["squat", "x", "--seconds", "0.5"], ["stand", "x", "--bodies", "4,0"],
             ["stand", "x", "--bodies", "99"]],
)  # fmt: skip
def test_cli_generate_bad_input_is_exit_2(tmp_path, args):
    args = [args[0], str(tmp_path / args[1]), *args[2:]]
    result = runner.invoke(app, ["generate", *args])
    assert result.exit_code == 2, result.output
    assert "error" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "x").exists()
