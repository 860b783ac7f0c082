"""G1 model, FK, velocities and resampling against the stack, MuJoCo and closed forms."""

from __future__ import annotations

import dataclasses
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from motionref import native, quat
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import (
    KinematicsError,
    angular_velocity,
    body_velocities,
    forward_kinematics,
    forward_kinematics_many,
    gaussian_smooth,
    joint_velocities,
    linear_velocity,
    motion_from_root_and_joints,
    recompute_bodies,
    resample,
)
from motionref.robot.model import (
    BUNDLED_MODEL_PATH,
    KinematicTree,
    ModelError,
    default_tree,
    load_model,
)

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
SONIC_XML = SHARED / "reference" / "g1" / "g1_29dof.xml"
REV_1_0_XML = SHARED / "reference" / "g1_rev_1_0_meshes" / "g1_29dof_rev_1_0.xml"
FK_FIXTURE = SHARED / "fixtures" / "fk"

needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason="../shared is not available")


def _load_build_model():
    """The development tool ``tools/build_model.py`` (not part of the installed package)."""
    import importlib.util
    import sys

    path = Path(__file__).resolve().parents[2] / "tools" / "build_model.py"
    spec = importlib.util.spec_from_file_location("build_model", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


_BUILD = _load_build_model()
ASSET_PATH, build_xml = _BUILD.ASSET_PATH, _BUILD.build_xml


# ---- helpers -----------------------------------------------------------------------------------
def random_configurations(count: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random root poses and joint angles uniform within the joint limits (IsaacLab order)."""
    rng = np.random.default_rng(seed)
    root_pos = rng.uniform(-3.0, 3.0, (count, 3))
    root_quat = quat.normalize(rng.normal(size=(count, 4)))
    lower, upper = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    joint_pos = rng.uniform(lower, upper, (count, g1.NUM_JOINTS))
    return root_pos, root_quat, joint_pos


def mujoco_poses(
    model: mujoco.MjModel,
    tree: KinematicTree,
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """xpos / xquat of the tree's 30 bodies from `mj_kinematics`, frame by frame."""
    data = mujoco.MjData(model)
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    free_adr = model.jnt_qposadr[free[0]]
    joint_adr = [
        model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
        for n in g1.MJCF_JOINT_NAMES_ISAACLAB
    ]
    pos = np.empty((len(root_pos), tree.num_bodies, 3))
    rot = np.empty((len(root_pos), tree.num_bodies, 4))
    for t in range(len(root_pos)):
        data.qpos[free_adr : free_adr + 3] = root_pos[t]
        data.qpos[free_adr + 3 : free_adr + 7] = root_quat[t]
        data.qpos[joint_adr] = joint_pos[t]
        mujoco.mj_kinematics(model, data)
        pos[t] = data.xpos[tree.model_body_ids]
        rot[t] = data.xquat[tree.model_body_ids]
    return pos, rot


def assert_quat_close(actual: np.ndarray, expected: np.ndarray, atol: float) -> None:
    """Quaternions equal up to sign, componentwise within atol."""
    sign = np.where(np.sum(actual * expected, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(actual * sign, expected, atol=atol, rtol=0)


def stack_velocities_reference(body_pos: np.ndarray, body_quat: np.ndarray, filtered: bool) -> tuple:
    """A frame-by-frame transcription of the stack's velocity loops (slow, for comparison)."""
    frames = len(body_pos)
    lin = np.zeros(body_pos.shape)
    ang = np.zeros(body_pos.shape[:-1] + (3,))
    for f in range(frames):
        f0, f1 = max(f - 1, 0), min(frames - 1, f + 1)
        lin[f] = (body_pos[f1] - body_pos[f0]) * 50 / max(1, f1 - f0)
        for b in range(body_quat.shape[1]):
            dq = quat.mul(body_quat[f1, b], quat.conj(body_quat[max(0, f1 - 1), b]))
            sin_half = np.linalg.norm(dq[1:])
            ang[f, b] = dq[1:] / max(sin_half, 1e-9) * (2 * np.arcsin(min(sin_half, 1.0))) * 50
    if not filtered:
        return lin, ang
    weights = np.exp(-0.5 / 4.0 * np.arange(-8, 9) ** 2)
    smooth_lin, smooth_ang = np.zeros_like(lin), np.zeros_like(ang)
    for f in range(frames):
        for dx in range(-8, 9):
            k = min(max(f + dx, 0), frames - 1)
            smooth_lin[f] += weights[dx + 8] * lin[k]
            smooth_ang[f] += weights[dx + 8] * ang[k]
    return smooth_lin / weights.sum(), smooth_ang / weights.sum()


def read_fixture_motion() -> tuple[Motion, dict[str, np.ndarray]]:
    """The FK fixture motion (CSV with a header line, metadata body indexes) and its expectation."""
    folder = FK_FIXTURE / "in" / "synthetic_0001"

    def csv(name: str) -> np.ndarray:
        return np.loadtxt(folder / name, delimiter=",", skiprows=1, ndmin=2)

    lines = (folder / "metadata.txt").read_text().splitlines()
    index_line = lines[lines.index("Body part indexes:") + 1]
    body_indexes = [int(x) for x in re.findall(r"\d+", index_line)]
    joint_pos = csv("joint_pos.csv")
    frames = len(joint_pos)
    motion = Motion(
        "synthetic_0001",
        joint_pos=joint_pos,
        joint_vel=csv("joint_vel.csv"),
        body_pos=csv("body_pos.csv").reshape(frames, -1, 3),
        body_quat=csv("body_quat.csv").reshape(frames, -1, 4),
        body_lin_vel=csv("body_lin_vel.csv").reshape(frames, -1, 3),
        body_ang_vel=csv("body_ang_vel.csv").reshape(frames, -1, 3),
        body_indexes=body_indexes,
    )
    expected = dict(np.load(FK_FIXTURE / "expected.npz"))
    return motion, expected


def foot_contact_lowest_z(
    model: mujoco.MjModel, qpos_joints_mujoco: np.ndarray, pelvis_height: float
) -> float:
    """Lowest point (sphere bottom) of the foot contact spheres, upright pelvis at ``pelvis_height``."""
    data = mujoco.MjData(model)
    data.qpos[:7] = [0.0, 0.0, pelvis_height, 1.0, 0.0, 0.0, 0.0]
    data.qpos[7:] = qpos_joints_mujoco
    mujoco.mj_kinematics(model, data)
    body_id = mujoco.mjtObj.mjOBJ_BODY
    feet = {mujoco.mj_name2id(model, body_id, g1.BODY_NAMES[b]) for b in g1.FOOT_BODIES}
    lows = [
        data.geom_xpos[g, 2] - model.geom_size[g, 0]
        for g in range(model.ngeom)
        if model.geom_bodyid[g] in feet and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
        and model.geom_contype[g] != 0
    ]
    assert len(lows) == 8, "4 contact spheres per foot"
    return float(min(lows))


# ---- g1 facts ----------------------------------------------------------------------------------
def test_joint_orders_and_index_arrays():
    il = np.array(g1.JOINT_NAMES_ISAACLAB)
    mj = np.array(g1.JOINT_NAMES_MUJOCO)
    assert sorted(il) == sorted(mj) and len(set(il)) == 29
    np.testing.assert_array_equal(il[g1.ISAACLAB_TO_MUJOCO], mj)  # q_mj = q_il[ISAACLAB_TO_MUJOCO]
    np.testing.assert_array_equal(mj[g1.MUJOCO_TO_ISAACLAB], il)  # q_il = q_mj[MUJOCO_TO_ISAACLAB]
    np.testing.assert_array_equal(g1.ISAACLAB_TO_MUJOCO[g1.MUJOCO_TO_ISAACLAB], np.arange(29))
    values_il = np.arange(29.0) * 0.1
    np.testing.assert_array_equal(g1.mujoco_to_isaaclab(g1.isaaclab_to_mujoco(values_il)), values_il)
    assert g1.MJCF_JOINT_NAMES_MUJOCO[3] == "left_knee_joint"
    to_il = g1.MUJOCO_TO_ISAACLAB
    np.testing.assert_array_equal(g1.JOINT_LIMITS_MUJOCO[to_il], g1.JOINT_LIMITS_ISAACLAB)
    np.testing.assert_array_equal(g1.DEFAULT_JOINT_POS_MUJOCO[to_il], g1.DEFAULT_JOINT_POS_ISAACLAB)
    with pytest.raises(ValueError):
        g1.ISAACLAB_TO_MUJOCO[0] = 5  # read-only tables


def test_body_indexes_and_sets():
    assert len(g1.BODY_NAMES) == 30 and g1.BODY_NAMES[0] == "pelvis"
    assert g1.BODY_NAMES[4] == "left_hip_roll_link"
    assert g1.BODY_NAMES[18] == "left_ankle_roll_link"
    assert g1.BODY_NAMES[9] == "torso_link"
    assert g1.BODY_NAMES[28] == "left_wrist_yaw_link" and g1.BODY_NAMES[29] == "right_wrist_yaw_link"
    assert g1.body_index("torso_link") == 9 and g1.body_name(19) == "right_ankle_roll_link"
    for i in range(1, 30):  # body i is the child link of IsaacLab joint i - 1
        assert g1.BODY_JOINT_NAMES_MJCF[i] == g1.JOINT_NAMES_ISAACLAB[i - 1] + "_joint"
    assert g1.BODY_SETS["tracking"] == [0, 4, 10, 18, 5, 11, 19, 9, 16, 22, 28, 17, 23, 29]
    assert g1.VR_3POINT_BODIES == [28, 29, 9]
    with pytest.raises(ValueError, match="out of range"):
        g1.body_name(30)
    with pytest.raises(ValueError, match="unknown"):
        g1.body_index("head_link")


def test_parse_body_set():
    assert g1.parse_body_set("tracking") == g1.BODY_SETS["tracking"]
    assert g1.parse_body_set(" ALL ") == list(range(30))
    assert g1.parse_body_set("root") == [0]
    assert g1.parse_body_set("0,4,10") == [0, 4, 10]
    assert g1.parse_body_set("[0 4  10]") == [0, 4, 10]
    assert g1.parse_body_set("0, 29") == [0, 29]
    parsed = g1.parse_body_set("tracking")
    parsed.append(1)
    assert g1.BODY_SETS["tracking"][-1] == 29  # a copy
    for text, message in [
        ("hands", "neither a set name"),
        ("0,4,x", "neither a set name"),
        ("0,30", "out of range"),
        ("-1", "out of range"),
        ("0,4,4", "twice"),
        ("", "empty"),
        ("[]", "empty"),
    ]:
        with pytest.raises(ValueError, match=message):
            g1.parse_body_set(text)


def test_gains_and_action_scale():
    # stiffness = armature w^2, damping = 2 * 2 * armature * w, w = 2 pi 10; doubled for 2 x 5020
    w = 2 * np.pi * 10
    knee = g1.JOINT_NAMES_MUJOCO.index("left_knee")
    ankle = g1.JOINT_NAMES_MUJOCO.index("left_ankle_pitch")
    wrist = g1.JOINT_NAMES_MUJOCO.index("right_wrist_yaw")
    assert g1.STIFFNESS_MUJOCO[knee] == pytest.approx(0.025101925 * w**2)
    assert g1.DAMPING_MUJOCO[knee] == pytest.approx(4 * 0.025101925 * w)
    assert g1.STIFFNESS_MUJOCO[ankle] == pytest.approx(2 * 0.003609725 * w**2)
    assert g1.ARMATURE_MUJOCO[ankle] == pytest.approx(2 * 0.003609725)
    assert g1.EFFORT_LIMIT_MUJOCO[knee] == 139 and g1.EFFORT_LIMIT_MUJOCO[wrist] == 5
    assert g1.ACTION_SCALE_MUJOCO[knee] == pytest.approx(0.25 * 139 / (0.025101925 * w**2))
    assert g1.ACTION_SCALE_MUJOCO[ankle] == pytest.approx(0.25 * 50 / (2 * 0.003609725 * w**2))
    np.testing.assert_array_equal(g1.STIFFNESS_MUJOCO[g1.MUJOCO_TO_ISAACLAB], g1.STIFFNESS_ISAACLAB)
    assert g1.DEFAULT_JOINT_POS_ISAACLAB[g1.JOINT_NAMES_ISAACLAB.index("right_shoulder_roll")] == -0.2


# ---- model -------------------------------------------------------------------------------------
def test_bundled_model_compiles_without_external_files():
    model = load_model()
    assert model.nmesh == 0 and model.nhfield == 0
    assert "file=" not in BUNDLED_MODEL_PATH.read_text()
    assert model.nu == 29 and model.nkey == 1
    names = [model.joint(j).name for j in range(model.njnt)]
    assert names[0] == "floating_base_joint" and tuple(names[1:]) == g1.MJCF_JOINT_NAMES_MUJOCO
    np.testing.assert_array_equal(model.jnt_range[1:], g1.JOINT_LIMITS_MUJOCO)
    np.testing.assert_array_equal(model.jnt_actfrcrange[1:, 1], g1.EFFORT_LIMIT_MUJOCO)
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor") >= 0
    assert model.nlight >= 1
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)  # floor-ready: simulates a step without error
    mujoco.mj_step(model, data)


def test_bundled_file_is_generated_by_build_model():
    """The installed model is the repository's file, and that file is what the build tool writes."""
    assert ASSET_PATH.read_text() == BUNDLED_MODEL_PATH.read_text() == build_xml()


@needs_shared
def test_bundled_model_has_the_sonic_numbers():
    bundled = load_model()
    sonic = load_model(SONIC_XML)  # its meshes are missing: stripped
    assert sonic.nmesh == 0
    names = [bundled.body(i).name for i in range(bundled.nbody)]
    assert names == [sonic.body(i).name for i in range(sonic.nbody)]
    fields = ("body_parentid", "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass",
              "body_inertia", "jnt_bodyid", "jnt_axis", "jnt_pos", "jnt_range", "jnt_actfrcrange")  # fmt: skip
    for name in fields:
        np.testing.assert_array_equal(getattr(bundled, name), getattr(sonic, name), err_msg=name)


def test_tree_of_the_bundled_model():
    tree = default_tree()
    assert tree.body_names == g1.BODY_NAMES
    assert tree.parent[0] == -1 and all(0 <= tree.parent[b] < b for b in range(1, 30))
    assert tree.parent[g1.body_index("torso_link")] == g1.body_index("waist_roll_link")
    np.testing.assert_array_equal(tree.joint_index_isaaclab, np.arange(-1, 29))
    # the rest quaternions as the MJCF writes them (6 digits), like the stack: near, not at, unit length
    np.testing.assert_allclose(np.linalg.norm(tree.rest_quat, axis=1), 1.0, atol=5e-6)
    np.testing.assert_allclose(tree.offset_pos[g1.body_index("torso_link")], [0, 0, 0.019])


def test_model_errors(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        load_model(tmp_path / "missing.xml")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body>")
    with pytest.raises(ModelError, match="cannot load"):
        load_model(broken)
    no_g1 = tmp_path / "other.xml"
    no_g1.write_text(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/>"
        "<body><joint name='left_hip_pitch_joint'/><geom size='0.1'/></body></body></worldbody></mujoco>"
    )
    with pytest.raises(ModelError, match="lacks 28 of the 29 G1 joints: left_hip_roll_joint"):
        load_model(no_g1)
    assert issubclass(ModelError, ValueError)


def test_model_with_a_joint_anchor_is_refused():
    root = ET.fromstring(BUNDLED_MODEL_PATH.read_text())
    joint = next(j for j in root.iter("joint") if j.get("name") == "left_knee_joint")
    joint.set("pos", "0 0 0.01")
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    with pytest.raises(ModelError, match="anchor"):
        KinematicTree.from_model(model)


# ---- forward kinematics ------------------------------------------------------------------------
@needs_shared
def test_fk_fixture_matches_the_stack():
    motion, expected = read_fixture_motion()
    assert motion.body_indexes == expected["body_part_indexes"].tolist()
    body_pos, body_quat = forward_kinematics(
        motion.root_pos, motion.root_quat, motion.joint_pos, motion.body_indexes
    )
    np.testing.assert_allclose(body_pos, expected["body_pos"], atol=1e-8, rtol=0)
    assert_quat_close(body_quat, expected["body_quat"], atol=1e-8)
    lin, ang = body_velocities(body_pos, body_quat, "filtered")
    np.testing.assert_allclose(lin, expected["body_lin_vel"], atol=1e-8, rtol=0)
    np.testing.assert_allclose(ang, expected["body_ang_vel"], atol=1e-8, rtol=0)


@needs_shared
def test_recompute_bodies_on_the_fixture():
    motion, expected = read_fixture_motion()
    result = recompute_bodies(motion)  # bodies default to the metadata indexes
    assert result.body_indexes == motion.body_indexes
    np.testing.assert_array_equal(result.joint_pos, motion.joint_pos)
    np.testing.assert_array_equal(result.joint_vel, motion.joint_vel)
    np.testing.assert_array_equal(result.root_pos, motion.root_pos)
    np.testing.assert_array_equal(result.root_quat, motion.root_quat)
    np.testing.assert_allclose(result.body_pos, expected["body_pos"], atol=1e-8, rtol=0)
    np.testing.assert_allclose(result.body_lin_vel, expected["body_lin_vel"], atol=1e-8, rtol=0)
    np.testing.assert_allclose(result.body_ang_vel, expected["body_ang_vel"], atol=1e-8, rtol=0)
    assert motion.body_pos[:, 1:].max() == 0.0  # the input is untouched
    kept = recompute_bodies(motion, velocities="keep")
    np.testing.assert_array_equal(kept.body_lin_vel, motion.body_lin_vel)
    all_bodies = recompute_bodies(motion, list(range(30)), velocities="central")
    assert all_bodies.body_pos.shape == (motion.frames, 30, 3)
    assert all_bodies.body_indexes == list(range(30))
    with pytest.raises(KinematicsError, match="cannot keep body_lin_vel"):
        recompute_bodies(motion, list(range(30)), velocities="keep")


@pytest.mark.parametrize("source", ["bundled", "sonic"])
def test_fk_matches_mujoco_on_1000_random_configurations(source):
    if source == "sonic" and not SONIC_XML.is_file():
        pytest.skip("../shared is not available")
    model = load_model() if source == "bundled" else load_model(SONIC_XML)
    # MuJoCo normalises the rest quaternions: a tree of MuJoCo's compiled numbers (not the stack's
    # written ones, see test_stack_fk.py) is MuJoCo's FK
    tree = KinematicTree.from_model(model)
    mujoco_tree = dataclasses.replace(tree, rest_quat=model.body_quat[tree.model_body_ids], stack_rest=False)
    assert tree.body_names == g1.BODY_NAMES
    root_pos, root_quat, joint_pos = random_configurations(1000, seed=7)
    body_pos, body_quat = forward_kinematics(root_pos, root_quat, joint_pos, list(range(30)), mujoco_tree)
    mj_pos, mj_quat = mujoco_poses(model, tree, root_pos, root_quat, joint_pos)
    np.testing.assert_allclose(body_pos, mj_pos, atol=1e-9, rtol=0)
    assert_quat_close(body_quat, mj_quat, atol=1e-9)
    # the stack's (written) rest quaternions: within 5e-6 of MuJoCo, not within 1e-7
    stack_pos, stack_quat = forward_kinematics(root_pos, root_quat, joint_pos, list(range(30)), tree)
    assert 1e-7 < np.abs(stack_pos - mj_pos).max() < 5e-6


@needs_shared
def test_user_model_with_meshes_loads_them_and_fk_matches():
    model = load_model(REV_1_0_XML)  # its meshes are present: kept
    assert model.nmesh > 0
    tree = KinematicTree.from_model(model)
    assert tree.stack_rest
    mujoco_tree = dataclasses.replace(tree, rest_quat=model.body_quat[tree.model_body_ids], stack_rest=False)
    root_pos, root_quat, joint_pos = random_configurations(50, seed=3)
    body_pos, body_quat = forward_kinematics(root_pos, root_quat, joint_pos, None, mujoco_tree)
    mj_pos, mj_quat = mujoco_poses(model, tree, root_pos, root_quat, joint_pos)
    np.testing.assert_allclose(body_pos, mj_pos, atol=1e-9, rtol=0)
    assert_quat_close(body_quat, mj_quat, atol=1e-9)
    stack_pos, _ = forward_kinematics(root_pos, root_quat, joint_pos, None, tree)
    np.testing.assert_allclose(stack_pos, mj_pos, atol=5e-6, rtol=0)


def test_fk_folds_fixed_bodies_between_joints():
    # a fixed mounting frame between the torso and the left shoulder
    root = ET.fromstring(BUNDLED_MODEL_PATH.read_text())
    torso = next(b for b in root.iter("body") if b.get("name") == "torso_link")
    shoulder = next(b for b in torso.findall("body") if b.get("name") == "left_shoulder_pitch_link")
    torso.remove(shoulder)
    mount = ET.SubElement(torso, "body", name="mount", pos="0.01 -0.02 0.03", quat="0.9 0.1 -0.2 0.3")
    mount.append(shoulder)
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    tree = KinematicTree.from_model(model)
    assert tree.body_names == g1.BODY_NAMES
    root_pos, root_quat, joint_pos = random_configurations(100, seed=11)
    body_pos, body_quat = forward_kinematics(root_pos, root_quat, joint_pos, None, tree)
    mj_pos, mj_quat = mujoco_poses(model, tree, root_pos, root_quat, joint_pos)
    np.testing.assert_allclose(body_pos, mj_pos, atol=1e-9, rtol=0)
    assert_quat_close(body_quat, mj_quat, atol=1e-9)


def test_fk_body_subsets_blocks_and_edge_cases():
    root_pos, root_quat, joint_pos = random_configurations(5003, seed=5)  # more than one block
    all_pos, all_quat = forward_kinematics(root_pos, root_quat, joint_pos)
    assert all_pos.shape == (5003, 30, 3) and all_quat.shape == (5003, 30, 4)
    for bodies in ([0], [28], [29, 0, 5], g1.TRACKING_BODIES, [3, 3]):
        pos, rot = forward_kinematics(root_pos, root_quat, joint_pos, bodies)
        np.testing.assert_array_equal(pos, all_pos[:, bodies])
        np.testing.assert_array_equal(rot, all_quat[:, bodies])
    np.testing.assert_array_equal(all_pos[:, 0], root_pos)
    np.testing.assert_array_equal(all_quat[:, 0], root_quat)
    empty_pos, empty_quat = forward_kinematics(np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 29)))
    assert empty_pos.shape == (0, 30, 3) and empty_quat.shape == (0, 30, 4)
    one_pos, _ = forward_kinematics(root_pos[:1], root_quat[:1], joint_pos[:1])
    np.testing.assert_allclose(one_pos, all_pos[:1], atol=1e-15)


def test_fk_argument_errors():
    root_pos, root_quat, joint_pos = random_configurations(4, seed=1)
    with pytest.raises(KinematicsError, match="unknown body index 30"):
        forward_kinematics(root_pos, root_quat, joint_pos, [0, 30])
    with pytest.raises(KinematicsError, match="unknown body index -1"):
        forward_kinematics(root_pos, root_quat, joint_pos, [-1])
    with pytest.raises(KinematicsError, match="joint_pos_isaaclab must be"):
        forward_kinematics(root_pos, root_quat, joint_pos[:, :23])
    with pytest.raises(KinematicsError, match="root_quat must be"):
        forward_kinematics(root_pos, root_quat[:3], joint_pos)
    assert issubclass(KinematicsError, ValueError)


def test_default_pose_standing_height():
    bundled = load_model()
    lowest = foot_contact_lowest_z(bundled, g1.DEFAULT_JOINT_POS_MUJOCO, g1.STANDING_PELVIS_HEIGHT)
    assert abs(lowest) < 1e-4  # the feet touch the floor
    np.testing.assert_allclose(bundled.key_qpos[0][2], g1.STANDING_PELVIS_HEIGHT)
    if SONIC_XML.is_file():
        sonic = load_model(SONIC_XML)
        reference = foot_contact_lowest_z(sonic, g1.DEFAULT_JOINT_POS_MUJOCO, g1.STANDING_PELVIS_HEIGHT)
        assert abs(lowest - reference) < 0.005


# ---- velocities --------------------------------------------------------------------------------
def test_velocities_equal_the_stack_loops():
    rng = np.random.default_rng(2)
    for frames in (1, 2, 3, 9, 17, 40, 1234):
        body_pos = np.cumsum(rng.normal(0, 0.01, (frames, 3, 3)), axis=0)
        rates = rng.normal(0, 0.05, (frames, 3, 3))
        body_quat = np.empty((frames, 3, 4))
        body_quat[0] = quat.normalize(rng.normal(size=(3, 4)))
        for f in range(1, frames):
            body_quat[f] = quat.mul(quat.from_rotvec(rates[f]), body_quat[f - 1])
        for method, filtered in (("filtered", True), ("central", False)):
            if frames == 1234 and filtered:
                continue  # the Python reference loop is slow; covered by the smaller sizes
            lin, ang = body_velocities(body_pos, body_quat, method)
            ref_lin, ref_ang = stack_velocities_reference(body_pos, body_quat, filtered)
            np.testing.assert_allclose(lin, ref_lin, atol=1e-12, rtol=0)
            np.testing.assert_allclose(ang, ref_ang, atol=1e-10, rtol=0)


def test_gaussian_matches_scipy():
    ndimage = pytest.importorskip("scipy.ndimage")
    rng = np.random.default_rng(4)
    for frames in (1, 5, 16, 17, 2500):
        values = rng.normal(size=(frames, 4, 3))
        expected = ndimage.gaussian_filter1d(values, 2.0, axis=0, mode="nearest", truncate=4.0)
        np.testing.assert_allclose(gaussian_smooth(values), expected, atol=1e-13, rtol=0)


def test_constant_linear_velocity():
    frames = 300
    t = np.arange(frames) / 50.0
    velocity = np.array([[0.3, -1.2, 0.05], [2.0, 0.0, -0.4]])
    body_pos = np.array([0.1, 0.2, 0.7]) + t[:, None, None] * velocity
    for method in ("filtered", "central"):
        expected = np.broadcast_to(velocity, body_pos.shape)
        np.testing.assert_allclose(linear_velocity(body_pos, method), expected, atol=1e-12)
    # a quadratic trajectory: exact central differences inside, Gaussian keeps linear rates
    accel = np.array([0.5, -1.0, 2.0])
    quad = t[:, None, None] ** 2 * accel
    central = linear_velocity(quad, "central")
    np.testing.assert_allclose(central[1:-1, 0], 2 * t[1:-1, None] * accel, atol=1e-12)
    np.testing.assert_allclose(central[0, 0], (quad[1, 0] - quad[0, 0]) * 50, atol=1e-12)
    filtered = linear_velocity(quad, "filtered")
    np.testing.assert_allclose(filtered[10:-10, 0], 2 * t[10:-10, None] * accel, atol=1e-10)


def test_constant_rotation_rate():
    frames = 200
    t = np.arange(frames) / 50.0
    omega = np.array([0.4, -2.5, 1.1])  # rad/s, world frame
    start = quat.normalize(np.array([0.3, -0.5, 0.2, 0.8]))
    body_quat = quat.mul(quat.from_rotvec(t[:, None] * omega), start)[:, None, :]
    for method in ("filtered", "central"):
        expected = np.broadcast_to(omega, (frames, 3))
        np.testing.assert_allclose(angular_velocity(body_quat, method)[:, 0], expected, atol=1e-9)
    # the stack's conversion has no sign check: a flipped quaternion reverses the rate
    flipped = body_quat.copy()
    flipped[1:] *= -1
    ang = angular_velocity(flipped, "central")[:, 0]
    np.testing.assert_allclose(ang[0], -omega, atol=1e-9)
    np.testing.assert_allclose(ang[5], omega, atol=1e-9)


def test_joint_velocities():
    frames = 120
    t = np.arange(frames) / 50.0
    rates = np.linspace(-3, 3, 29)
    joint_pos = 0.2 + t[:, None] * rates
    for method in ("filtered", "central"):
        expected = np.broadcast_to(rates, joint_pos.shape)
        np.testing.assert_allclose(joint_velocities(joint_pos, method), expected, atol=1e-12)
    at_25_hz = joint_velocities(joint_pos[:, :5], fps=25.0)  # the same samples, half the rate
    np.testing.assert_allclose(at_25_hz, np.broadcast_to(rates[:5] / 2, (frames, 5)), atol=1e-12)
    with pytest.raises(KinematicsError, match="unknown velocity method"):
        joint_velocities(joint_pos, "savgol")  # type: ignore[arg-type]


# ---- resampling --------------------------------------------------------------------------------
def analytic_motion(times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Root position, root orientation (tilted, turning at 0.8 rad/s about Z) and joint angles."""
    joint_amplitude = np.linspace(0.1, 0.6, 29)
    joint_omega = np.linspace(0.5, 3.0, 29)  # linear interpolation error A w^2 h^2 / 8 < 1e-3
    joint_phase = np.linspace(0.0, 2.0, 29)
    joint_pos = joint_amplitude * np.sin(joint_omega * times[:, None] + joint_phase)
    root_pos = np.stack(
        [0.5 * times, 0.1 * np.sin(2.0 * times), 0.78 + 0.02 * np.cos(3.0 * times)], axis=1
    )
    tilt = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.1)
    root_quat = quat.mul(quat.from_z_angle(0.8 * times), tilt)
    return root_pos, root_quat, joint_pos


def test_resample_30_to_50_hz():
    source_times = np.arange(91) / 30.0  # 3 s at 30 Hz
    root_pos, root_quat, joint_pos = analytic_motion(source_times)
    motion = motion_from_root_and_joints("walk30", root_pos, root_quat, joint_pos, fps=30.0)
    motion.smpl_pose = np.zeros((91, 2, 3)) + np.array([0.0, 0.0, 0.5]) * source_times[:, None, None]
    out = resample(motion, 50.0)

    expected_times = np.arange(151) / 50.0  # 0, 0.02, ... 3.0
    assert out.fps == 50.0 and out.frames == 151
    assert expected_times[-1] <= source_times[-1] + 1e-12
    np.testing.assert_allclose(out.duration, motion.duration, atol=1 / 30)
    want_pos, want_quat, want_joints = analytic_motion(expected_times)
    np.testing.assert_allclose(out.joint_pos, want_joints, atol=1e-3)
    np.testing.assert_allclose(out.root_pos, want_pos, atol=1e-3)
    assert_quat_close(out.root_quat, want_quat, atol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(out.body_quat, axis=-1), 1.0, atol=1e-9)
    np.testing.assert_allclose(out.smpl_pose[:, 0, 2], 0.5 * expected_times, atol=1e-9)
    # velocities are recomputed from the 50 Hz arrays, not interpolated
    np.testing.assert_allclose(out.joint_vel, joint_velocities(out.joint_pos), atol=1e-12)
    lin, ang = body_velocities(out.body_pos, out.body_quat)
    np.testing.assert_allclose(out.body_lin_vel, lin, atol=1e-12)
    np.testing.assert_allclose(out.body_ang_vel, ang, atol=1e-12)
    np.testing.assert_allclose(out.body_ang_vel[5:-5, 0, 2], 0.8, atol=1e-3)
    assert out.body_indexes == motion.body_indexes and "30 Hz -> 50 Hz" in out.info["resampled"]


def test_resample_samples_and_sign_continuity():
    # 120 Hz, 0.5 s -> samples at 0, 0.02, ..., 0.48 (0.5 is past the last input time 59/120)
    motion = Motion("m", fps=120.0, joint_pos=np.zeros((60, 29)))
    out = resample(motion)
    assert out.frames == 25
    # quaternion signs flipping between frames do not break the slerp
    angles = np.arange(10) * 0.1
    body_quat = quat.from_z_angle(angles)[:, None, :].copy()
    body_quat[1::2] *= -1
    out = resample(Motion("q", fps=25.0, body_quat=body_quat))
    assert out.frames == 19
    heading = np.unwrap(quat.heading(out.body_quat[:, 0]))
    np.testing.assert_allclose(heading, np.arange(19) * 0.05, atol=1e-12)
    single = resample(Motion("one", fps=30.0, joint_pos=np.ones((1, 29))))
    assert single.frames == 1 and single.fps == 50.0
    with pytest.raises(KinematicsError, match="frame count"):
        resample(Motion("bad", fps=30.0, joint_pos=np.zeros((5, 29)), joint_vel=np.zeros((4, 29))))


# ---- whole motions -----------------------------------------------------------------------------
def test_motion_from_root_and_joints():
    root_pos, root_quat, joint_pos = random_configurations(40, seed=9)
    motion = motion_from_root_and_joints("clip", root_pos, root_quat, joint_pos)
    assert motion.body_indexes == g1.TRACKING_BODIES and motion.fps == 50.0
    assert motion.body_pos.shape == (40, 14, 3) and motion.body_quat.shape == (40, 14, 4)
    assert motion.body_lin_vel.shape == (40, 14, 3) and motion.body_ang_vel.shape == (40, 14, 3)
    np.testing.assert_array_equal(motion.root_pos, root_pos)
    np.testing.assert_array_equal(motion.joint_pos, joint_pos)
    np.testing.assert_allclose(motion.joint_vel, joint_velocities(joint_pos), atol=0)
    vr = motion_from_root_and_joints("vr", root_pos, root_quat, joint_pos, bodies=[0, *g1.VR_3POINT_BODIES])
    np.testing.assert_array_equal(vr.body_pos[:, 1:], motion.body_pos[:, [10, 13, 7]])
    with pytest.raises(KinematicsError, match="must start with 0"):
        motion_from_root_and_joints("x", root_pos, root_quat, joint_pos, bodies=[4, 0])


def test_recompute_bodies_errors():
    joints = np.zeros((5, 29))
    root_pos = np.zeros((5, 1, 3))
    root_quat = np.tile(quat.IDENTITY, (5, 1, 1))
    with pytest.raises(KinematicsError, match="no joint_pos"):
        recompute_bodies(Motion("a", body_pos=root_pos, body_quat=root_quat))
    with pytest.raises(KinematicsError, match="no root pose"):
        recompute_bodies(Motion("b", joint_pos=joints, body_pos=root_pos))
    with pytest.raises(KinematicsError, match="no root pose"):
        recompute_bodies(Motion("c", joint_pos=joints))
    with pytest.raises(KinematicsError, match="23 joints"):
        recompute_bodies(Motion("d", joint_pos=np.zeros((5, 23)), body_pos=root_pos, body_quat=root_quat))
    good = Motion("e", joint_pos=joints, body_pos=root_pos, body_quat=root_quat)
    with pytest.raises(KinematicsError, match="unknown body index 31"):
        recompute_bodies(good, [0, 31])
    with pytest.raises(KinematicsError, match="must start with 0"):
        recompute_bodies(good, [4, 10])
    with pytest.raises(KinematicsError, match="duplicate"):
        recompute_bodies(good, [0, 4, 4])
    with pytest.raises(KinematicsError, match="velocities option"):
        recompute_bodies(good, velocities="smooth")  # type: ignore[arg-type]
    with pytest.raises(KinematicsError, match="not the root"):
        recompute_bodies(
            Motion("f", joint_pos=joints, body_pos=root_pos, body_quat=root_quat, body_indexes=[4])
        )
    result = recompute_bodies(good)  # no body_indexes: the tracking set
    assert result.body_indexes == g1.TRACKING_BODIES and result.joint_vel.shape == (5, 29)
    assert result.body_pos.shape == (5, 14, 3)


def test_velocities_do_not_depend_on_memory_layout():
    """Regression: a body subset taken by fancy indexing is not C-contiguous."""
    from motionref import quat as Q
    from motionref.robot.kinematics import angular_velocity, gaussian_smooth, linear_velocity

    rng = np.random.default_rng(0)
    pos = np.cumsum(rng.normal(size=(90, 14, 3)), axis=0)
    view = pos[:, [0, 1, 2]]
    transposed = np.asfortranarray(view)
    for method in ("filtered", "central"):
        ref = linear_velocity(np.ascontiguousarray(view), method)
        np.testing.assert_array_equal(linear_velocity(view, method), ref)
        np.testing.assert_array_equal(linear_velocity(transposed, method), ref)
    q = Q.make_continuous(Q.normalize(rng.normal(size=(90, 5, 4)) * 0.1 + [1, 0, 0, 0]))
    qv = q[:, [0, 2, 4]]
    np.testing.assert_array_equal(angular_velocity(qv), angular_velocity(np.ascontiguousarray(qv)))
    np.testing.assert_array_equal(gaussian_smooth(view), gaussian_smooth(np.ascontiguousarray(view)))


def test_joint_velocities_do_not_depend_on_memory_layout():
    from motionref.robot.kinematics import joint_velocities

    q = np.cumsum(np.random.default_rng(1).normal(size=(60, 40)), axis=0)[:, ::2][:, :29]
    np.testing.assert_array_equal(joint_velocities(q), joint_velocities(np.ascontiguousarray(q)))


@pytest.mark.skipif(native.library("motionref.robot._fk") is None, reason="the compiled FK kernel is not built")
@pytest.mark.parametrize("bodies", [None, [0], [29, 0, 5], list(g1.TRACKING_BODIES), [3, 3]])
def test_compiled_and_numpy_fk_agree(monkeypatch, bodies):
    """The two forms of the FK (robot/_fk.c and the numpy blocks) on motions of more than one block,
    with root quaternions off unit length (both use them as given, like the stack)."""
    root_pos, root_quat, joint_pos = random_configurations(2503, seed=21)
    root_quat = root_quat * np.random.default_rng(2).uniform(0.9, 1.1, (2503, 1))
    motions = [(root_pos[:7], root_quat[:7], joint_pos[:7]), (root_pos[7:], root_quat[7:], joint_pos[7:])]
    compiled = forward_kinematics(root_pos, root_quat, joint_pos, bodies)
    compiled_many = forward_kinematics_many(motions, bodies)
    monkeypatch.setenv("MOTIONREF_NATIVE", "0")
    numpy_form = forward_kinematics(root_pos, root_quat, joint_pos, bodies)
    numpy_many = forward_kinematics_many(motions, bodies)
    for ours, theirs in zip((*compiled, *compiled_many[0], *compiled_many[1]),
                            (*numpy_form, *numpy_many[0], *numpy_many[1]), strict=True):
        assert ours.shape == theirs.shape
        np.testing.assert_allclose(ours, theirs, atol=1e-13, rtol=0)
