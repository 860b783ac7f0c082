"""FK and velocities exact to the deployment stack's `RobotFK` / `ComputeGlobalVelocities`.

The reference here is an independent, frame-by-frame transcription of the stack's C++ (its
``quat_mul``, ``quat_rotate``, ``quat_from_angle_axis`` and recursion, reading the MJCF text with
its rest quaternions as written), run on random motions; plus the stack's own output on the
held-out FK fixture.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

import motionref
from motionref import quat
from motionref.robot import g1
from motionref.robot.kinematics import (
    FILTER_RADIUS,
    KinematicsError,
    angular_velocity,
    body_velocities,
    body_velocities_many,
    forward_kinematics,
    forward_kinematics_many,
    gaussian_kernel,
    linear_velocity,
    motion_from_root_and_joints,
    recompute_bodies,
)
from motionref.robot.model import BUNDLED_MODEL_PATH, KinematicTree, default_tree, load_model
from tests.robot.test_kinematics import (
    FK_FIXTURE,
    SONIC_XML,
    assert_quat_close,
    mujoco_poses,
    random_configurations,
    read_fixture_motion,
    stack_velocities_reference,
)

TOLERANCE = 1e-8
"""The issue's bound on any difference to the stack's output (m, rad/s, m/s, quaternion units)."""

_FLOAT_EPS = float(np.float32(1e-9))  # normalize_vector's default eps, a float 1e-9 in the C++


# ---- a transcription of the stack's math_utils.hpp / fk.cpp -----------------------------------
def stack_quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    ww = (z1 + x1) * (x2 + y2)
    yy = (w1 - y1) * (w2 + z2)
    zz = (w1 + y1) * (w2 - z2)
    xx = ww + yy + zz
    qq = (xx + (z1 - x1) * (x2 - y2)) / 2
    return (
        qq - ww + (z1 - y1) * (y2 - z2),
        qq - xx + (x1 + w1) * (x2 + w2),
        qq - yy + (w1 - x1) * (y2 + z2),
        qq - zz + (z1 + y1) * (w2 - x2),
    )


def stack_quat_rotate(q, v):
    w, x, y, z = q
    scale = 2 * w * w - 1
    cross = (y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0])
    dot = x * v[0] + y * v[1] + z * v[2]
    u = (x, y, z)
    return tuple(v[i] * scale + cross[i] * w * 2 + u[i] * dot * 2 for i in range(3))


def stack_quat_from_angle_axis(angle, axis):
    s, c = math.sin(angle / 2.0), math.cos(angle / 2.0)
    norm = max(math.sqrt(sum(a * a for a in axis)), _FLOAT_EPS)
    q = (c, axis[0] / norm * s, axis[1] / norm * s, axis[2] / norm * s)
    norm = max(math.sqrt(sum(a * a for a in q)), _FLOAT_EPS)
    return tuple(a / norm for a in q)


class StackFK:
    """``RobotFK``: the MJCF's bodies depth first, pos / quat / joint axis parsed as written."""

    def __init__(self, xml_path: Path) -> None:
        root = ET.parse(xml_path).getroot()
        self.pos, self.rest, self.axis, self.children = [], [], [], []

        def add(node) -> int:
            index = len(self.pos)
            self.children.append([])
            joint = node.find(".//joint")
            self.axis.append(tuple(float(x) for x in joint.get("axis", "0 0 0").split()))
            self.pos.append(tuple(float(x) for x in node.get("pos", "0 0 0").split()))
            self.rest.append(tuple(float(x) for x in node.get("quat", "1 0 0 0").split()))
            for child in node.findall("body"):
                self.children[index].append(add(child))
            return index

        add(root.find("worldbody").find("body"))

    def frame(self, root_pos, root_quat, joints_il):
        pos = [None] * len(self.pos)
        rot = [None] * len(self.pos)
        pos[0], rot[0] = tuple(root_pos), tuple(root_quat)

        def children(parent: int) -> None:
            for c in self.children[parent]:
                offset = stack_quat_rotate(rot[parent], self.pos[c])
                pos[c] = tuple(offset[i] + pos[parent][i] for i in range(3))
                angle = joints_il[g1.ISAACLAB_TO_MUJOCO[c - 1]]
                child_rot = stack_quat_from_angle_axis(angle, stack_quat_rotate(self.rest[c], self.axis[c]))
                rot[c] = stack_quat_mul(rot[parent], stack_quat_mul(child_rot, self.rest[c]))
                children(c)

        children(0)
        return pos, rot

    def motion(self, root_pos, root_quat, joints_il, bodies):
        """``ComputeFK``: (T, B, 3), (T, B, 4) for IsaacLab body indexes ``bodies``."""
        mj = [0 if b == 0 else int(g1.MUJOCO_TO_ISAACLAB[b - 1]) + 1 for b in bodies]
        out_pos = np.empty((len(root_pos), len(bodies), 3))
        out_rot = np.empty((len(root_pos), len(bodies), 4))
        for t in range(len(root_pos)):
            pos, rot = self.frame(root_pos[t], root_quat[t], joints_il[t])
            out_pos[t] = [pos[i] for i in mj]
            out_rot[t] = [rot[i] for i in mj]
        return out_pos, out_rot


def random_motion(rng: np.random.Generator, frames: int):
    """A smooth random motion: root walk and turn, joints swinging within their limits."""
    t = np.arange(frames) / 50.0
    root_pos = np.cumsum(rng.normal(0, 0.01, (frames, 3)), axis=0) + [0, 0, 0.8]
    rates = rng.normal(0, 1.0, 3)
    root_quat = quat.mul(quat.from_rotvec(t[:, None] * rates), quat.normalize(rng.normal(size=4)))
    root_quat = np.round(root_quat, 6)  # like CSV values: slightly off unit length
    lower, upper = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    mid, half = (lower + upper) / 2, (upper - lower) / 2
    phase, omega = rng.uniform(0, 6.3, 29), rng.uniform(0.5, 6.0, 29)
    joints = mid + 0.9 * half * np.sin(omega * t[:, None] + phase)
    return root_pos, root_quat, joints


# ---- the tree -----------------------------------------------------------------------------------
def test_tree_keeps_the_written_rest_quaternions():
    tree = default_tree()
    assert tree.stack_rest
    stack = StackFK(BUNDLED_MODEL_PATH)
    mj_of = [0] + [int(g1.MUJOCO_TO_ISAACLAB[b - 1]) + 1 for b in range(1, 30)]
    np.testing.assert_array_equal(tree.rest_quat, np.array(stack.rest)[mj_of])
    norms = np.linalg.norm(tree.rest_quat, axis=1)
    assert np.abs(norms - 1).max() > 1e-7  # as written: 6 digits, not unit length
    # a model compiled without load_model has only MuJoCo's normalised quaternions
    plain = KinematicTree.from_model(mujoco.MjModel.from_xml_path(str(BUNDLED_MODEL_PATH)))
    assert not plain.stack_rest
    np.testing.assert_allclose(np.linalg.norm(plain.rest_quat, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(plain.rest_quat, quat.normalize(tree.rest_quat), atol=1e-15)


# ---- FK and velocities against the stack --------------------------------------------------------
@pytest.mark.parametrize("source", ["bundled", "sonic"])
def test_fk_and_velocities_equal_the_stack_on_100_random_motions(source):
    xml = BUNDLED_MODEL_PATH if source == "bundled" else SONIC_XML
    if not xml.is_file():
        pytest.skip("../shared is not available")
    tree = KinematicTree.from_model(load_model(None if source == "bundled" else xml))
    stack = StackFK(xml)
    rng = np.random.default_rng(25)
    worst = np.zeros(4)
    for _ in range(100):
        frames = int(rng.integers(2, 30))
        root_pos, root_quat, joints = random_motion(rng, frames)
        bodies = g1.TRACKING_BODIES if rng.random() < 0.5 else list(range(30))
        pos, rot = forward_kinematics(root_pos, root_quat, joints, bodies, tree)
        ref_pos, ref_rot = stack.motion(root_pos, root_quat, joints, bodies)
        lin, ang = body_velocities(pos, rot, "filtered")
        ref_lin, ref_ang = stack_velocities_reference(ref_pos, ref_rot, True)
        diffs = [pos - ref_pos, rot - ref_rot, lin - ref_lin, ang - ref_ang]
        worst = np.maximum(worst, [np.abs(d).max() for d in diffs])
    assert worst.max() < 1e-12, worst  # the same arithmetic up to rounding
    assert worst.max() < TOLERANCE


@pytest.mark.skipif(not SONIC_XML.is_file(), reason="../shared is not available")
def test_fk_fixture_exact():
    motion, expected = read_fixture_motion()
    body_pos, body_quat = forward_kinematics(motion.root_pos, motion.root_quat, motion.joint_pos, motion.body_indexes)
    np.testing.assert_allclose(body_pos, expected["body_pos"], atol=TOLERANCE, rtol=0)
    assert_quat_close(body_quat, expected["body_quat"], atol=TOLERANCE)
    lin, ang = body_velocities(body_pos, body_quat, "filtered")
    np.testing.assert_allclose(lin, expected["body_lin_vel"], atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(ang, expected["body_ang_vel"], atol=TOLERANCE, rtol=0)
    result = recompute_bodies(motion)
    np.testing.assert_allclose(result.body_pos, expected["body_pos"], atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(result.body_ang_vel, expected["body_ang_vel"], atol=TOLERANCE, rtol=0)


def test_written_and_normalised_rest_rotations_differ_as_documented():
    """Normalised (MuJoCo's) rest rotations are MuJoCo's FK; written ones move bodies ~1e-6 m."""
    model = mujoco.MjModel.from_xml_path(str(BUNDLED_MODEL_PATH))
    plain = KinematicTree.from_model(model)
    root_pos, root_quat, joints = random_configurations(200, seed=3)
    mj_pos, mj_quat = mujoco_poses(model, plain, root_pos, root_quat, joints)
    pos, rot = forward_kinematics(root_pos, root_quat, joints, None, plain)
    np.testing.assert_allclose(pos, mj_pos, atol=1e-9, rtol=0)
    assert_quat_close(rot, mj_quat, atol=1e-9)
    stack_pos, _ = forward_kinematics(root_pos, root_quat, joints, None, default_tree())
    gap = np.abs(stack_pos - mj_pos).max()
    assert 1e-7 < gap < 5e-6


def test_tree_from_a_user_model_file_keeps_its_written_quaternions(tmp_path):
    root = ET.fromstring(BUNDLED_MODEL_PATH.read_text())
    knee = next(b for b in root.iter("body") if b.get("name") == "left_knee_link")
    knee.set("quat", "0.99 0.01 0.12 -0.02")  # far off unit length
    path = tmp_path / "g1.xml"
    path.write_text(ET.tostring(root, encoding="unicode"))
    tree = KinematicTree.from_model(load_model(path))
    assert tree.stack_rest
    np.testing.assert_array_equal(tree.rest_quat[g1.body_index("left_knee_link")], [0.99, 0.01, 0.12, -0.02])
    rng = np.random.default_rng(8)
    root_pos, root_quat, joints = random_motion(rng, 20)
    pos, rot = forward_kinematics(root_pos, root_quat, joints, None, tree)
    ref_pos, ref_rot = StackFK(path).motion(root_pos, root_quat, joints, list(range(30)))
    np.testing.assert_allclose(pos, ref_pos, atol=1e-12, rtol=0)
    np.testing.assert_allclose(rot, ref_rot, atol=1e-12, rtol=0)


def test_forward_kinematics_many_equals_one_motion_at_a_time():
    rng = np.random.default_rng(4)
    motions = [random_motion(rng, frames) for frames in (1, 7, 5100, 30, 2)]  # one crosses a block
    for bodies in (None, g1.TRACKING_BODIES, [29, 0]):
        results = forward_kinematics_many(motions, bodies)
        assert len(results) == len(motions)
        for motion, (pos, rot) in zip(motions, results, strict=True):
            ref_pos, ref_rot = forward_kinematics(*motion, bodies)
            # BLAS rounds a block of other width differently: equal to the last bits
            np.testing.assert_allclose(pos, ref_pos, atol=1e-14, rtol=0)
            np.testing.assert_allclose(rot, ref_rot, atol=1e-14, rtol=0)
    assert forward_kinematics_many([]) == []
    root_pos, root_quat, joints = motions[1]
    with pytest.raises(KinematicsError, match="motion 1: root_quat"):
        forward_kinematics_many([motions[0], (root_pos, root_quat[:3], joints)])
    with pytest.raises(KinematicsError, match="joint_pos_isaaclab must be"):
        forward_kinematics_many([(root_pos, root_quat, joints[:, :23])])


def plain_fk(tree: KinematicTree, root_pos, root_quat, joints_il):
    """The stack's recursion body by body, vectorized over frames only (no blocks, no plan):
    what the batched FK computed before it was restructured, written plainly."""
    frames = len(root_pos)
    pos = np.empty((frames, tree.num_bodies, 3))
    rot = np.empty((frames, tree.num_bodies, 4))
    pos[:, 0], rot[:, 0] = root_pos, root_quat
    for c in tree.topological_order():
        p = int(tree.parent[c])
        if p < 0:
            continue
        rest = tree.rest_quat[c]
        axis = np.array(stack_quat_rotate(rest, tree.joint_axis[c]))
        axis = axis / max(float(np.linalg.norm(axis)), _FLOAT_EPS)
        half = joints_il[:, tree.joint_index_isaaclab[c]] / 2
        local = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * axis], axis=1)
        rot[:, c] = np.stack(stack_quat_mul(rot[:, p].T, stack_quat_mul(local.T, rest)), axis=1)
        pos[:, c] = pos[:, p] + np.stack(stack_quat_rotate(rot[:, p].T, tree.offset_pos[c]), axis=1)
    return pos, rot


def test_batched_fk_equals_the_plain_recursion_across_blocks():
    tree = default_tree()
    rng = np.random.default_rng(11)
    motions = [random_motion(rng, frames) for frames in (10100, 3, 1)]  # 10100: three FK blocks
    for bodies in (None, list(g1.TRACKING_BODIES), [22, 0, 22]):
        for motion, (pos, rot) in zip(motions, forward_kinematics_many(motions, bodies, tree), strict=True):
            ref_pos, ref_rot = plain_fk(tree, *motion)
            pick = list(range(30)) if bodies is None else bodies
            np.testing.assert_allclose(pos, ref_pos[:, pick], atol=1e-12, rtol=0)
            np.testing.assert_allclose(rot, ref_rot[:, pick], atol=1e-12, rtol=0)


def previous_gaussian(raw: np.ndarray) -> np.ndarray:
    """The Gaussian as motionref computed it before the banded products: clamped ends, one
    multiply-add pass per pair of taps (the stack's order)."""
    weights, r = gaussian_kernel(), FILTER_RADIUS
    padded = np.concatenate([np.repeat(raw[:1], r, axis=0), raw, np.repeat(raw[-1:], r, axis=0)])
    n = len(raw)
    out = padded[r : r + n] * weights[r]
    for k in range(1, r + 1):
        out += (padded[r + k : r + k + n] + padded[r - k : r - k + n]) * weights[r + k]
    return out


def test_body_velocities_many_equals_each_motion_and_the_previous_filter():
    rng = np.random.default_rng(12)
    motions = []
    for frames, bodies, quat_bodies in ((1, 14, 14), (2, 14, 14), (3, 30, 30), (17, 14, 14), (2100, 14, 14),
                                        (40, 14, 9), (0, 14, 14), (600, 30, 30)):
        root_pos, root_quat, joints = random_motion(rng, max(frames, 1))
        pos, rot = forward_kinematics(root_pos, root_quat, joints, None)
        motions.append((pos[:frames, :bodies], rot[:frames, :quat_bodies]))
    for method in ("filtered", "central"):
        results = body_velocities_many(motions, method)
        assert len(results) == len(motions)
        for (pos, rot), (lin, ang) in zip(motions, results, strict=True):
            assert lin.shape == pos.shape and ang.shape == rot.shape[:-1] + (3,)
            assert lin.flags.c_contiguous and ang.flags.c_contiguous
            if not len(pos):
                continue
            raw_lin, raw_ang = linear_velocity(pos, "central"), angular_velocity(rot, "central")
            if method == "central":  # the same arithmetic: equal bit for bit
                np.testing.assert_array_equal(lin, raw_lin)
                np.testing.assert_array_equal(ang, raw_ang)
                continue
            np.testing.assert_allclose(lin, previous_gaussian(raw_lin), atol=1e-12, rtol=0)
            np.testing.assert_allclose(ang, previous_gaussian(raw_ang), atol=1e-12, rtol=0)
            np.testing.assert_allclose(lin, linear_velocity(pos), atol=1e-12, rtol=0)
            np.testing.assert_allclose(ang, angular_velocity(rot), atol=1e-12, rtol=0)
            one_lin, one_ang = body_velocities(pos, rot)
            np.testing.assert_allclose(one_lin, lin, atol=1e-12, rtol=0)
            np.testing.assert_allclose(one_ang, ang, atol=1e-12, rtol=0)
    assert body_velocities_many([]) == []
    pos, rot = motions[3]
    with pytest.raises(KinematicsError, match="motion 1: body_pos has 17 frames"):
        body_velocities_many([motions[0], (pos, rot[:5])])
    with pytest.raises(KinematicsError, match="motion 0: body_pos must be"):
        body_velocities_many([(pos[:, 0], rot)])
    with pytest.raises(KinematicsError, match="unknown velocity method"):
        body_velocities_many(motions, "smooth")

# ---- the stack's own program -------------------------------------------------------------------
STACK_FK = os.environ.get("MOTIONREF_STACK_FK")
"""Path of the stack's ``fkbench`` program (``../shared/tools/oracle/``, built against the stack's
headers); the test below runs only when it is given."""

DUMP_TOLERANCE = 2e-9
"""The stack's dump is written with ``%.9f``: within 5e-10 of its doubles; 2e-9 is the issue's bound."""


@pytest.mark.skipif(not STACK_FK, reason="MOTIONREF_STACK_FK (the stack's built fkbench) is not set")
def test_fk_and_velocities_equal_the_stack_program_output(tmp_path):
    """The held-out FK fixture and 100 random motions through the stack's RobotFK and
    ComputeGlobalVelocities (its ``%.9f`` dump) and through motionref, from the same CSVs."""
    xml = SONIC_XML if SONIC_XML.is_file() else BUNDLED_MODEL_PATH
    dataset = tmp_path / "dataset"
    rng = np.random.default_rng(2025)
    motions = []
    for i in range(100):
        frames = int(rng.integers(2, 120))
        root_pos, root_quat, joints = random_motion(rng, frames)
        bodies = list(g1.TRACKING_BODIES) if i % 3 else list(range(30))
        motions.append(motion_from_root_and_joints(f"random_{i:03d}", root_pos, quat.normalize(root_quat), joints, bodies=bodies))
    motionref.save_dataset(motions, dataset, summary=False)
    if FK_FIXTURE.is_dir():
        shutil.copytree(FK_FIXTURE / "in" / "synthetic_0001", dataset / "synthetic_0001")
    dump = tmp_path / "dump"
    done = subprocess.run([STACK_FK, str(dataset), str(xml), str(dump)], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    tree = KinematicTree.from_model(load_model(xml))
    loaded = motionref.load_dataset(dataset)
    assert len(loaded) == 100 + FK_FIXTURE.is_dir()
    worst = 0.0
    for motion in loaded:
        pos, rot = forward_kinematics(motion.root_pos, motion.root_quat, motion.joint_pos, motion.body_indexes, tree)
        lin, ang = body_velocities(pos, rot, "filtered")
        for name, ours in (("body_pos", pos), ("body_quat", rot), ("body_lin_vel", lin), ("body_ang_vel", ang)):
            theirs = np.loadtxt(dump / motion.name / f"{name}.csv", delimiter=",", ndmin=2).reshape(ours.shape)
            worst = max(worst, float(np.abs(ours - theirs).max()))
    assert worst <= DUMP_TOLERANCE, worst
