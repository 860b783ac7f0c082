"""The other ``motionref check`` codes and diagnoses: floating, tilt, root jumps, sign flips, self
collision, velocity files, unusable data. Each starts from a clean generated motion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motionref import quat
from motionref.generate import generate
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints, recompute_bodies
from motionref.robot.model import KinematicTree, load_model
from motionref.validate.check_findings import frame_segments, grow_segments
from motionref.validate.physical import check_motion
from motionref.validate.self_collision import SelfCollisionChecker
from motionref.validate.velocity_consistency import snap_rate
from tests.conftest import shared_path


@pytest.fixture(scope="module")
def squat() -> Motion:
    return generate("squat", seconds=6.0, seed=4)


def by_code(findings, code):
    return [f for f in findings if f.code == code]


def rebuilt(m: Motion, root_pos=None, root_quat=None, joint_pos=None) -> Motion:
    return motion_from_root_and_joints(
        m.name, m.root_pos if root_pos is None else root_pos, m.root_quat if root_quat is None else root_quat,
        m.joint_pos if joint_pos is None else joint_pos, bodies=m.body_indexes)


def test_raised_motion_floats(squat):
    root = squat.root_pos.copy()
    root[:, 2] += 0.2
    findings = check_motion(rebuilt(squat, root_pos=root))
    floating = by_code(findings, "floating")
    assert floating and floating[0].severity == "warning"
    assert floating[0].frames == (0, squat.frames - 1)
    assert {f.code for f in findings} == {"floating"}


def test_a_short_jump_does_not_float(squat):
    root = squat.root_pos.copy()
    t = np.arange(squat.frames)
    root[:, 2] += 0.3 * np.exp(-0.5 * ((t - 150) / 8.0) ** 2)  # ~0.5 s in the air
    assert not by_code(check_motion(rebuilt(squat, root_pos=root)), "floating")


def test_tilt_is_a_warning_that_says_crawling_is_fine(squat):
    pitch = np.clip((np.arange(squat.frames) - 100) / 50.0, 0, 1) * math.radians(80)
    root_quat = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), pitch)
    findings = check_motion(rebuilt(squat, root_quat=root_quat))
    tilt = by_code(findings, "tilt")
    assert tilt and tilt[0].severity == "warning" and "rawling" in tilt[0].message
    assert tilt[0].frames[0] <= 100 + 0.75 * 50 + 1 and tilt[0].frames[1] == squat.frames - 1


def test_root_teleport_and_turn(squat):
    root = squat.root_pos.copy()
    root[200:, 0] += 0.5
    yaw = np.where(np.arange(squat.frames) >= 100, 1.0, 0.0)
    findings = check_motion(rebuilt(squat, root_pos=root, root_quat=quat.from_z_angle(yaw)))
    jumps = by_code(findings, "root_jump")
    assert len(jumps) == 1 and jumps[0].frames == (199, 200) and jumps[0].value == pytest.approx(0.5, abs=1e-3)
    turns = by_code(findings, "root_rotation_jump")
    assert len(turns) == 1 and turns[0].frames == (99, 100) and turns[0].value == pytest.approx(1.0, abs=1e-3)


def test_quaternion_sign_flip_is_a_warning(squat):
    body_quat = squat.body_quat.copy()
    body_quat[120:180, 3] *= -1  # the same rotations, the other sign
    findings = check_motion(squat.copy(body_quat=body_quat))
    flips = by_code(findings, "quat_sign_flip")
    assert len(flips) == 1 and flips[0].severity == "warning"
    assert flips[0].frames == (119, 180) and "left_ankle_roll_link" in flips[0].message
    assert not by_code(findings, "fk_mismatch")  # orientations are compared sign-agnostically


def test_arm_through_the_torso_is_a_self_collision(squat):
    q = squat.joint_pos.copy()
    window = slice(100, 160)
    q[window, g1.JOINT_NAMES_ISAACLAB.index("left_shoulder_roll")] = -1.2
    q[window, g1.JOINT_NAMES_ISAACLAB.index("left_elbow")] = 1.5
    findings = check_motion(rebuilt(squat, joint_pos=q))
    hits = by_code(findings, "self_collision")
    assert hits and all(f.severity == "warning" for f in hits)
    assert any("torso_link" in f.message and f.frames[0] <= 100 and f.frames[1] >= 159 for f in hits)
    assert not by_code(check_motion(squat, collisions=False), "self_collision")


def test_self_collision_ignores_neighbours_and_the_standing_pose():
    checker = SelfCollisionChecker()
    assert ("left_knee_link", "left_ankle_roll_link") in checker.ignored_pairs
    standing = np.tile(g1.DEFAULT_JOINT_POS_ISAACLAB, (5, 1))
    assert checker.run(standing).depth == {}


def test_joint_vel_in_degrees_is_not_a_frame_rate(squat):
    findings = check_motion(squat.copy(joint_vel=np.degrees(squat.joint_vel)))
    assert not by_code(findings, "fps_mismatch")
    vel = by_code(findings, "joint_vel_mismatch")
    assert len(vel) == 1 and vel[0].severity == "error" and "deg/s" in vel[0].message


def test_joint_vel_in_mujoco_order_is_named(squat):
    findings = check_motion(squat.copy(joint_vel=squat.joint_vel[:, g1.ISAACLAB_TO_MUJOCO]))
    vel = by_code(findings, "joint_vel_mismatch")
    assert vel and "MuJoCo order" in vel[0].message
    assert {f.code for f in findings} == {"joint_vel_mismatch"}


def test_zero_velocities_and_one_stale_array(squat):
    findings = check_motion(squat.copy(body_lin_vel=np.zeros_like(squat.body_lin_vel)))
    vel = by_code(findings, "body_vel_mismatch")
    assert len(vel) == 1 and "all zeros" in vel[0].message
    # joint_vel from a 30 Hz pipeline in an otherwise 50 Hz motion: the majority says 50 Hz
    findings = check_motion(squat.copy(joint_vel=squat.joint_vel * 0.6))
    assert not by_code(findings, "fps_mismatch")
    assert "30.0 Hz" in by_code(findings, "joint_vel_mismatch")[0].message


def test_body_data_recomputed_with_another_model_pass(squat):
    """Rev 1.0 kinematics differ by < 1.4 cm from the SONIC numbers: inside the FK tolerance."""
    tree = KinematicTree.from_model(load_model(shared_path("reference", "g1_rev_1_0_meshes", "g1_29dof_rev_1_0.xml")))
    other = recompute_bodies(squat, tree=tree)
    assert check_motion(other) == []


def test_unusable_data_is_reported_not_crashed(squat):
    q = squat.joint_pos.copy()
    q[10, 3] = np.nan
    findings = check_motion(squat.copy(joint_pos=q))
    assert by_code(findings, "non_finite")[0].frames == (10, 10)
    assert by_code(check_motion(squat.copy(joint_pos=squat.joint_pos[:, :28], joint_vel=None)), "joint_count")
    assert not by_code(check_motion(squat.copy(joint_pos=q)), "floating")  # feet unknown: no guess
    assert by_code(check_motion(squat.copy(body_indexes=[0, 4])), "body_indexes")
    assert by_code(check_motion(squat.copy(body_indexes=[4] + squat.body_indexes[1:])), "body_indexes")
    empty = Motion("e", joint_pos=np.zeros((0, 29)))
    assert [f.code for f in check_motion(empty)] == ["empty_motion"]
    joints_only = Motion("j", joint_pos=squat.joint_pos, joint_vel=squat.joint_vel)
    assert check_motion(joints_only) == []


def test_metadata_free_motion_uses_the_standard_body_set(squat):
    assert check_motion(squat.copy(body_indexes=None)) == []


def test_segments_and_rates():
    mask = np.array([0, 1, 1, 0, 0, 1, 0, 0, 0, 1], dtype=bool)
    assert frame_segments(mask) == [(1, 2), (5, 5), (9, 9)]
    assert frame_segments(mask, merge_gap=2) == [(1, 5), (9, 9)]
    loose = np.array([1, 1, 1, 1, 0, 1, 1, 1, 1, 1], dtype=bool)
    assert grow_segments([(1, 2), (6, 6)], loose) == [(0, 3), (5, 9)]
    assert snap_rate(29.4) == 30.0 and snap_rate(59.0) == 60.0 and snap_rate(37.2) == 37.0
