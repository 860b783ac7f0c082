"""``motionref retarget``: the acceptance points of the retargeting issue, measured independently.

Each clip is retargeted with no flags; every figure is then recomputed here without the
retargeter's own code: the human's joint positions by a small BVH reader and SciPy's Euler
angles (`_raw_bvh`), the robot's bodies and foot spheres by MuJoCo's ``mj_kinematics`` on the
written motion folder (`tests.g1_mujoco`), joint limits from the MuJoCo model. Clips: the two
real ones of ``../shared/fixtures/real/bvh`` (skipped when absent) and clips made from them that
the retargeter has not seen (other naming families, inches and metres, Z up, 120 fps, other Euler
orders, 3 or 6 channels per joint, a 24-frame crop, a clip played twice as fast).
"""

from __future__ import annotations

import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from motionref.cli import app
from motionref.io.folder import load_motion
from motionref.retarget import read_human, retarget_bvh, retarget_clip, retarget_to_folder
from motionref.retarget.bvh import read_bvh, write_bvh
from motionref.retarget.ik import IKSettings
from motionref.robot import g1
from motionref.robot.model import load_model
from motionref.sim.simulate import SimOptions, run_one
from motionref.validate.strict import validate_folder
from tests import bvh_synth
from tests.conftest import shared_path
from tests.g1_mujoco import mujoco_poses

runner = CliRunner()

BANDAI_ROLES = {
    "pelvis": "Hips", **{f"{side}_{role}": f"{name}_{s}" for s, side in (("L", "left"), ("R", "right"))
                         for role, name in (("hip", "UpperLeg"), ("knee", "LowerLeg"), ("ankle", "Foot"),
                                            ("shoulder", "UpperArm"), ("elbow", "LowerArm"), ("wrist", "Hand"))},
}  # fmt: skip
LAFAN_ROLES = {
    "pelvis": "Hips", **{f"{side}_{role}": f"{s}{name}" for s, side in (("Left", "left"), ("Right", "right"))
                         for role, name in (("hip", "UpLeg"), ("knee", "Leg"), ("ankle", "Foot"),
                                            ("shoulder", "Arm"), ("elbow", "ForeArm"), ("wrist", "Hand"))},
}  # fmt: skip
G1_LINKS = {f"{side}_{role}": f"{side}_{link}" for side in ("left", "right") for role, link in (
    ("hip", "hip_roll_link"), ("knee", "knee_link"), ("ankle", "ankle_roll_link"),
    ("shoulder", "shoulder_roll_link"), ("elbow", "elbow_link"), ("wrist", "wrist_roll_link"))}  # fmt: skip


# ---- an independent BVH reader -------------------------------------------------------------------
def _raw_bvh(path: Path) -> tuple[list[str], np.ndarray, float]:
    """(joint names, (T, J, 3) world positions in file units and axes, fps) of a BVH file."""
    tokens = Path(path).read_text().split()
    names, parents, offsets, channels = [], [], [], []
    stack, i = [], 0
    while tokens[i] != "MOTION":
        word = tokens[i]
        if word in ("ROOT", "JOINT"):
            names.append(tokens[i + 1])
            parents.append(stack[-1] if stack else -1)
            i += 2
        elif word == "End":
            names.append(None)
            parents.append(stack[-1])
            i += 2
        elif word == "{":
            stack.append(len(names) - 1)
            i += 1
        elif word == "}":
            stack.pop()
            i += 1
        elif word == "OFFSET":
            offsets.append([float(v) for v in tokens[i + 1:i + 4]])
            if names[-1] is None:
                channels.append([])
            i += 4
        elif word == "CHANNELS":
            count = int(tokens[i + 1])
            channels.append(tokens[i + 2:i + 2 + count])
            i += 2 + count
        else:
            i += 1
    frames = int(tokens[i + 2])
    fps = 1.0 / float(tokens[i + 5])
    values = np.array(tokens[i + 6:], dtype=float).reshape(frames, -1)
    world_pos = np.zeros((frames, len(names), 3))
    world_rot: list[Rotation] = []
    column = 0
    for j, (parent, offset, chans) in enumerate(zip(parents, offsets, channels, strict=True)):
        local = np.tile(offset, (frames, 1))
        order = "".join(c[0] for c in chans if c.endswith("rotation"))
        angles = []
        for c in chans:
            if c.endswith("position"):
                local[:, "XYZ".index(c[0])] = values[:, column]
            else:
                angles.append(values[:, column])
            column += 1
        rot = Rotation.from_euler(order, np.stack(angles, 1), degrees=True) if order else Rotation.identity(frames)
        if parent < 0:
            world_pos[:, j] = local
            world_rot.append(rot)
        else:
            world_pos[:, j] = world_pos[:, parent] + world_rot[parent].apply(local)
            world_rot.append(world_rot[parent] * rot)
    keep = [k for k, n in enumerate(names) if n is not None]
    return [names[k] for k in keep], world_pos[:, keep], fps


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, -1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def limb_angles_deg(p: dict[str, np.ndarray]) -> np.ndarray:
    """(T, 8) knee and elbow flexion, trunk-thigh and trunk-upper-arm angles (deg)."""
    trunk = (p["left_shoulder"] + p["right_shoulder"] - p["left_hip"] - p["right_hip"]) / 2
    out = []
    for s in ("left", "right"):
        out += [_angle(p[f"{s}_knee"] - p[f"{s}_hip"], p[f"{s}_ankle"] - p[f"{s}_knee"]),
                _angle(p[f"{s}_elbow"] - p[f"{s}_shoulder"], p[f"{s}_wrist"] - p[f"{s}_elbow"]),
                _angle(trunk, p[f"{s}_knee"] - p[f"{s}_hip"]),
                _angle(trunk, p[f"{s}_elbow"] - p[f"{s}_shoulder"])]
    return np.stack(out, 1)


def _heading_change(forward_xy: np.ndarray) -> float:
    heading = np.unwrap(np.arctan2(forward_xy[:, 1], forward_xy[:, 0]))
    return math.degrees(heading[-1] - heading[0])


def _path(xy: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))


# ---- the clips -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    name: str
    path: Path
    roles: dict[str, str]
    metres_per_unit: float
    to_z_up: Rotation


Y_UP = Rotation.from_euler("x", 90, degrees=True)


def _real(name: str, file: str, roles: dict[str, str]) -> Case:
    return Case(name, shared_path("fixtures", "real", "bvh", file), roles, 0.01, Y_UP)


@pytest.fixture(scope="module")
def synthetic_cases(tmp_path_factory) -> dict[str, Case]:
    """Clips made from the real ones, written to a temporary folder (the originals are read-only)."""
    folder = tmp_path_factory.mktemp("synthetic_bvh")
    bandai = read_bvh(shared_path("fixtures", "real", "bvh", "bandai_dataset-1_walk_normal_001.bvh"))
    lafan = read_bvh(shared_path("fixtures", "real", "bvh", "lafan1_dance1_subject2_10frames.bvh"))
    xsens_roles = {k: bvh_synth.BANDAI_TO_XSENS[v] for k, v in BANDAI_ROLES.items()}
    lafan_roles = {k: bvh_synth.BANDAI_TO_LAFAN[v] for k, v in BANDAI_ROLES.items()}
    z_up = Rotation.from_euler("x", 90, degrees=True)
    clips = {
        # Xsens names (LeftShoulder = upper arm), inches, 120 fps, YXZ Euler order
        "xsens_inches_120fps": (bvh_synth.reorder_rotations(bvh_synth.resample(bvh_synth.scale_units(
            bvh_synth.rename(bandai, bvh_synth.BANDAI_TO_XSENS), 1 / 2.54), 120.0), "YXZ"), xsens_roles, 0.0254, Y_UP),
        # Mixamo prefixes, metres, Z up
        "mixamo_metres_z_up": (bvh_synth.rotate_world(bvh_synth.scale_units(bvh_synth.rename(
            bandai, bvh_synth.BANDAI_TO_LAFAN, prefix="mixamorig:", toe="ToeBase"), 0.01), z_up),
            {k: "mixamorig:" + v for k, v in lafan_roles.items()}, 1.0, Rotation.identity()),
        # CMU names, 3 channels below the root, XYZ order (PyMO style)
        "cmu_three_channels_xyz": (bvh_synth.reorder_rotations(bvh_synth.three_channels_below_root(
            bvh_synth.rename(bandai, bvh_synth.BANDAI_TO_LAFAN, toe="ToeBase")), "XYZ"), lafan_roles, 0.01, Y_UP),
        # LAFAN1 with 6 channels on every joint (Bandai style)
        "lafan_six_channels": (bvh_synth.six_channels_everywhere(lafan), LAFAN_ROLES, 0.01, Y_UP),
        # a 24-frame clip, and the walk played twice as fast (a fast gait, short stances)
        "bandai_24_frames": (bvh_synth.crop(bandai, 40, 64), BANDAI_ROLES, 0.01, Y_UP),
        "bandai_twice_as_fast": (bvh_synth.faster(bandai, 2.0), BANDAI_ROLES, 0.01, Y_UP),
    }
    return {name: Case(name, write_bvh(clip, folder / f"{name}.bvh"), roles, unit, up)
            for name, (clip, roles, unit, up) in clips.items()}


# ---- the acceptance measurements -------------------------------------------------------------------
def check_acceptance(case: Case, folder: Path) -> dict[str, float]:
    """Every acceptance figure of one retargeted clip, asserted; returns them for the report."""
    assert validate_folder(folder).ok
    motion = load_motion(folder)
    names, raw, fps = _raw_bvh(case.path)
    duration = raw.shape[0] / fps
    assert abs(motion.frames - duration * 50.0) <= 1.0

    # the human at the robot's frame times, metres, Z up
    times = np.arange(motion.frames) / 50.0
    src_times = np.arange(raw.shape[0]) / fps
    human = {}
    for role, joint in case.roles.items():
        column = raw[:, names.index(joint)]
        sampled = np.stack([np.interp(times, src_times, column[:, k]) for k in range(3)], 1)
        human[role] = case.to_z_up.apply(sampled * case.metres_per_unit)
    pos, rot, feet = mujoco_poses(motion)
    robot = {role: pos[:, g1.body_index(link)] for role, link in G1_LINKS.items()}
    human_angles, robot_angles = limb_angles_deg(human), limb_angles_deg(robot)
    figures = {"limb_angle_error_deg": float(np.mean(np.abs(human_angles - robot_angles)))}
    assert figures["limb_angle_error_deg"] <= 8.0

    # feet: nothing more than 1 cm below the floor, the lower foot on it, stance feet still
    figures["deepest_cm"] = float(-feet.min() * 100)
    figures["median_lower_foot_cm"] = float(np.median(feet.min(axis=1)) * 100)
    assert feet.min() >= -0.01
    assert np.median(feet.min(axis=1)) <= 0.01
    speeds = []
    for side, body in ((0, "left_ankle_roll_link"), (1, "right_ankle_roll_link")):
        xy = pos[:, g1.body_index(body), :2]
        down = np.concatenate([[False], feet[:, side] < 0.02, [False]])
        edges = np.flatnonzero(np.diff(down.astype(int)))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            if stop - start >= 5:
                inner = np.arange(start + 1, stop - 1)
                speeds.append(np.linalg.norm(xy[inner[1:]] - xy[inner[:-1]], axis=1) * 50.0)
    if speeds:
        figures["stance_foot_speed_cm_s"] = float(np.concatenate(speeds).mean() * 100)
        assert figures["stance_foot_speed_cm_s"] <= 3.0

    # smoothness: no joint step above max(0.4 rad, 1.3 x the human's fastest limb-angle change)
    human_fastest = float(np.radians(np.abs(np.diff(human_angles, axis=0)).max()))
    bound = max(0.4, 1.3 * human_fastest)
    figures["max_joint_step_rad"] = float(np.abs(np.diff(motion.joint_pos, axis=0)).max())
    figures["bound_rad"] = bound
    assert figures["max_joint_step_rad"] <= bound + 1e-9

    # joint limits, from the MuJoCo model
    model = load_model()
    ranges = np.array([model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
                       for n in g1.MJCF_JOINT_NAMES_ISAACLAB])
    assert np.all(motion.joint_pos >= ranges[:, 0] - 0.01) and np.all(motion.joint_pos <= ranges[:, 1] + 0.01)

    # root path in leg lengths and heading change, against the human's
    legs_h = np.median(np.linalg.norm(human["left_knee"] - human["left_hip"], axis=1)
                       + np.linalg.norm(human["left_ankle"] - human["left_knee"], axis=1))
    legs_r = float(np.linalg.norm(robot["left_knee"][0] - robot["left_hip"][0])
                   + np.linalg.norm(robot["left_ankle"][0] - robot["left_knee"][0]))
    root = raw[:, names.index(case.roles["pelvis"])]
    root = case.to_z_up.apply(np.stack([np.interp(times, src_times, root[:, k]) for k in range(3)], 1)
                              * case.metres_per_unit)
    human_path = _path(root[:, :2]) / legs_h
    if human_path > 0.5:
        figures["path_ratio"] = (_path(pos[:, 0, :2]) / legs_r) / human_path
        assert 0.7 <= figures["path_ratio"] <= 1.3
    left = human["left_hip"] - human["right_hip"]
    human_turn = _heading_change(np.stack([left[:, 1], -left[:, 0]], 1))
    # the robot's heading from MuJoCo's pelvis orientation (its hip links sit on the pitch joints,
    # so the line between them turns with the legs)
    pelvis_forward = Rotation.from_quat(rot[:, 0][:, [1, 2, 3, 0]]).apply([1.0, 0.0, 0.0])
    robot_turn = _heading_change(pelvis_forward[:, :2])
    figures["heading_difference_deg"] = abs(robot_turn - human_turn)
    assert figures["heading_difference_deg"] <= 15.0

    report, _ = run_one(motion, SimOptions())
    assert not report.fell
    return figures


# ---- the two real clips, through the command line ----------------------------------------------------
REAL = [("lafan1_dance", "lafan1_dance1_subject2_10frames.bvh", LAFAN_ROLES),
        ("bandai_walk", "bandai_dataset-1_walk_normal_001.bvh", BANDAI_ROLES)]


@pytest.mark.parametrize(("name", "file", "roles"), REAL, ids=[r[0] for r in REAL])
def test_real_clip_with_no_flags(tmp_path, name, file, roles):
    case = _real(name, file, roles)
    out = tmp_path / name
    result = runner.invoke(app, ["retarget", str(case.path), str(out)])
    assert result.exit_code == 0, result.output
    figures = check_acceptance(case, out)
    info = (out / "info.txt").read_text()
    for needle in ("skeleton:", "scale:", "quality_limb_angle_error:", "quality_stance_foot_speed:",
                   "quality_deepest_penetration:", "quality_joint_limit_margin:", "quality_self_collision:"):
        assert needle in info
    # the retargeter's own figure agrees with the independent one
    own = float(re.search(r"quality_limb_angle_error:\n  Value: ([\d.]+)", info).group(1))
    assert own == pytest.approx(figures["limb_angle_error_deg"], abs=0.05)


# ---- clips the retargeter has not seen, through the Python API ---------------------------------------
SYNTHETIC = ["xsens_inches_120fps", "mixamo_metres_z_up", "cmu_three_channels_xyz", "lafan_six_channels",
             "bandai_24_frames", "bandai_twice_as_fast"]


@pytest.mark.parametrize("name", SYNTHETIC)
def test_unseen_clip(tmp_path, synthetic_cases, name):
    case = synthetic_cases[name]
    clip = retarget_to_folder(case.path, tmp_path / name)
    check_acceptance(case, tmp_path / name)
    assert clip.motion.info["skeleton"] == {"xsens_inches_120fps": "xsens", "mixamo_metres_z_up": "mixamo",
                                            "cmu_three_channels_xyz": "cmu"}.get(name, clip.motion.info["skeleton"])


def test_same_walk_in_any_unit_and_axis_gives_the_same_motion(synthetic_cases):
    """Units and up axis are decided from the file: the walk in metres and Z up retargets to the
    walk in centimetres and Y up."""
    original = retarget_bvh(shared_path("fixtures", "real", "bvh", "bandai_dataset-1_walk_normal_001.bvh"))
    converted = retarget_bvh(synthetic_cases["mixamo_metres_z_up"].path)
    assert converted.frames == original.frames
    np.testing.assert_allclose(converted.joint_pos, original.joint_pos, atol=1e-3)
    np.testing.assert_allclose(converted.root_pos, original.root_pos, atol=1e-3)


# ---- refusals: unknown skeletons, broken files -------------------------------------------------------
def _lafan_copy(tmp_path: Path) -> Path:
    source = shared_path("fixtures", "real", "bvh", "lafan1_dance1_subject2_10frames.bvh")
    copy = tmp_path / "take.bvh"
    shutil.copyfile(source, copy)
    copy.chmod(0o644)
    return copy


def test_unknown_skeleton_is_refused_with_the_fix(tmp_path):
    path = _lafan_copy(tmp_path)
    path.write_text(re.sub(r"(ROOT|JOINT) (\w+)", lambda m: f"{m.group(1)} bone_{m.group(2).lower()}", path.read_text()))
    result = runner.invoke(app, ["retarget", str(path), str(tmp_path / "out")])
    assert result.exit_code == 2
    text = result.output
    assert "Traceback" not in text
    assert "unknown skeleton" in text and "bone_leftupleg" in text and "--skeleton FILE" in text
    assert not (tmp_path / "out").exists()
    # the mapping file the message asks for makes it work
    mapping = tmp_path / "skeleton.yaml"
    roles = {**{k: "bone_" + v.lower() for k, v in LAFAN_ROLES.items()}, "chest": "bone_spine2",
             "head": "bone_head", "left_toe": "bone_lefttoe", "right_toe": "bone_righttoe"}
    mapping.write_text("\n".join(f"{k}: {v}" for k, v in roles.items()))
    result = runner.invoke(app, ["retarget", str(path), str(tmp_path / "out"), "--skeleton", str(mapping)])
    assert result.exit_code == 0, result.output
    assert "skeleton.yaml" in (tmp_path / "out" / "info.txt").read_text()


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t[: len(t) - 400], "truncated"),
    (lambda t: t.replace("\n193.614899 90.217430", "\n193.614899", 1), "68 values, expected 69"),
    (lambda t: t.replace("90.722131", "nan", 1), "is nan"),
    (lambda t: t.replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 2 Zrotation Yrotation Xrotation", 1),
     "CHANNELS says 2 channels"),
])  # fmt: skip
def test_broken_file_is_a_clear_error(tmp_path, edit, message):
    path = _lafan_copy(tmp_path)
    path.write_text(edit(path.read_text()))
    result = runner.invoke(app, ["retarget", str(path), str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    assert message in result.output and "take.bvh" in result.output


def test_usage_errors(tmp_path):
    path = _lafan_copy(tmp_path)
    for args, message in ((["--height", "-1"], "--height"), (["--skeleton", "nope"], "neither auto"),
                          (["--resume", "--force"], "--resume"), (["--bodies", "4,5"], "start with 0")):
        result = runner.invoke(app, ["retarget", str(path), str(tmp_path / "o"), *args])
        assert result.exit_code == 2, (args, result.output)
        assert message in result.output and "Traceback" not in result.output
    (tmp_path / "o").mkdir()
    result = runner.invoke(app, ["retarget", str(path), str(tmp_path / "o")])
    assert result.exit_code == 2 and "already exists" in result.output


def test_height_sets_the_scale(tmp_path):
    path = _lafan_copy(tmp_path)
    tall = read_human(path, height=2.0)
    natural = read_human(path)
    ratio = np.linalg.norm(np.ptp(tall.points[0], axis=0)) / np.linalg.norm(np.ptp(natural.points[0], axis=0))
    assert "--height 2" in tall.info["length_unit"]
    assert 1.05 < ratio < 1.35  # a LAFAN1 performer is about 1.7 m tall


# ---- folders: datasets, --jobs, --resume -----------------------------------------------------------
def test_folder_of_clips_jobs_and_resume(tmp_path):
    source = tmp_path / "mocap"
    (source / "dances").mkdir(parents=True)
    take = _lafan_copy(tmp_path)
    shutil.copyfile(take, source / "dances" / "one.bvh")
    shutil.copyfile(take, source / "two.bvh")
    (source / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    out = tmp_path / "dataset"
    result = runner.invoke(app, ["retarget", str(source), str(out), "--jobs", "2"])
    assert result.exit_code == 1, result.output  # one clip failed, the others are written
    assert "broken" in result.output and "Traceback" not in result.output
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["dances__one", "two"]
    manifest = (out / "manifest.csv").read_text()
    assert "dances__one,dances/one.bvh" in manifest and ",failed," in manifest
    assert (out / "motion_summary.txt").is_file()
    stamp = (out / "two" / "joint_pos.csv").stat().st_mtime_ns
    first = {name: (out / name).read_bytes() for name in ("manifest.csv", "motion_summary.txt")}
    shutil.rmtree(out / "dances__one")  # as if the first run was killed before this clip
    (out / "manifest.csv").unlink()
    again = runner.invoke(app, ["retarget", str(source), str(out), "--resume"])
    assert again.exit_code == 1
    assert "kept from an earlier run" in again.output
    assert (out / "two" / "joint_pos.csv").stat().st_mtime_ns == stamp
    assert {name: (out / name).read_bytes() for name in first} == first  # as one uninterrupted run
    refused = runner.invoke(app, ["retarget", str(source), str(out)])
    assert refused.exit_code == 2 and "--resume" in refused.output


def test_progress_json_and_a_user_model(tmp_path):
    """Progress reaches every frame; --json prints the figures; --model runs the IK on the user's
    MJCF (the SONIC model of ../shared, whose mesh files are absent)."""
    import json

    path = _lafan_copy(tmp_path)
    calls = []
    clip = retarget_clip(path, progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (clip.motion.frames, clip.motion.frames)
    assert all(a <= b for (a, _), (b, _) in zip(calls, calls[1:], strict=False))
    assert IKSettings().iterations <= 3  # warm-started: a few solver calls per frame
    model = shared_path("reference", "g1", "g1_29dof.xml")
    result = runner.invoke(app, ["retarget", str(path), str(tmp_path / "out"), "--model", str(model), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["quality"]["limb_angle_error_deg"] < 8.0
    assert data["info"]["skeleton"] == "lafan1"
    assert str(model) in (tmp_path / "out" / "info.txt").read_text()
