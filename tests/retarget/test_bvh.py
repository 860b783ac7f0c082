"""The BVH reader, unit / up-axis decisions and skeleton naming families.

Hand-made files with known answers (positions worked out by hand, rotations checked against
SciPy's intrinsic Euler angles), the two real clips of ``../shared`` (skipped when absent), and
broken files: each is a `BvhError` naming the file and line, never another exception.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionref.retarget.bvh import (
    BvhError,
    format_bvh,
    length_unit,
    parse_bvh,
    read_bvh,
    up_axis,
    world_poses,
)
from motionref.retarget.human import human_from_bvh, role_positions
from motionref.retarget.skeletons import (
    ROLES,
    SkeletonError,
    SkeletonMap,
    read_mapping_file,
    resolve_skeleton,
)
from tests import bvh_synth
from tests.conftest import shared_path

CHAIN = """HIERARCHY
ROOT Root
{
\tOFFSET 1 2 3
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Arm
\t{
\t\tOFFSET 10 0 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
\tJOINT Leg
\t{
\t\tOFFSET 0 -4 0
\t\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -7 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.0083333
0 0 0 0 0 0 0 0 0 0 -4 0 0 0 0
5 0 0 90 0 0 0 0 90 1 -4 0 0 0 0
"""


def test_chain_positions_by_hand():
    clip = parse_bvh(CHAIN, "chain.bvh")
    assert clip.joint_names == ("Root", "Arm", "Leg")
    assert clip.fps == pytest.approx(120.0, abs=0.01)
    assert [j.rotation_order for j in clip.joints] == ["ZXY", "ZYX", "XYZ"]
    pos, rot = world_poses(clip)
    # frame 0: position channels replace the root OFFSET (0, 0, 0), no rotation
    np.testing.assert_allclose(pos[0], [[0, 0, 0], [10, 0, 0], [0, -4, 0]], atol=1e-12)
    # frame 1: root at x = 5 turned 90 deg about Z: the arm offset (10, 0, 0) -> (0, 10, 0);
    # the leg's position channels (1, -4, 0) -> (4, 1, 0) relative to the root
    np.testing.assert_allclose(pos[1], [[5, 0, 0], [5, 10, 0], [9, 1, 0]], atol=1e-9)
    # the arm turned a further 90 deg about its own X: world rotation Rz(90) Rx(90)
    expected = Rotation.from_euler("ZX", [90, 90], degrees=True)
    np.testing.assert_allclose(rot[1, 1], expected.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(rot[1, 1] @ [0, 5, 0], [0, 0, 5], atol=1e-12)


@pytest.mark.parametrize("order", ["XYZ", "ZXY", "YXZ", "ZYX"])
def test_rotation_channels_compose_in_listed_order(order):
    angles = [30.0, -50.0, 75.0]
    channels = " ".join(f"{a}rotation" for a in order)
    text = (f"HIERARCHY\nROOT R\n{{\nOFFSET 0 0 0\nCHANNELS 3 {channels}\n"
            "JOINT C\n{\nOFFSET 1 2 3\nCHANNELS 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n"
            + " ".join(str(a) for a in angles) + "\n")
    clip = parse_bvh(text)
    pos, _ = world_poses(clip)
    expected = Rotation.from_euler(order, angles, degrees=True).apply([1, 2, 3])
    np.testing.assert_allclose(pos[0, 1], expected, atol=1e-12)


def test_several_roots_and_end_sites():
    text = CHAIN.replace("MOTION", "ROOT Prop\n{\nOFFSET 7 7 7\nCHANNELS 3 Xposition Yposition Zposition\n}\nMOTION")
    lines = text.splitlines()
    lines[-2] += " 1 2 3"
    lines[-1] += " 4 5 6"
    clip = parse_bvh("\n".join(lines))
    pos, _ = world_poses(clip)
    assert clip.joints[3].parent == -1
    np.testing.assert_allclose(pos[:, 3], [[1, 2, 3], [4, 5, 6]])


def test_layout_variants_read_the_same():
    """CRLF line ends, no space after the colons, blank lines, upper-case keywords."""
    variant = (CHAIN.replace("Frames: 2", "Frames:2").replace("Frame Time: 0.0083333", "FRAME TIME:\t0.0083333")
               .replace("MOTION", "\nMOTION\n").replace("\n", "\r\n"))
    clip, original = parse_bvh(variant), parse_bvh(CHAIN)
    assert clip.joint_names == original.joint_names and clip.frame_time == original.frame_time
    np.testing.assert_array_equal(clip.values, original.values)


def test_round_trip_through_format_bvh():
    clip = parse_bvh(CHAIN)
    again = parse_bvh(format_bvh(clip))
    assert again.joint_names == clip.joint_names
    np.testing.assert_allclose(again.values, clip.values, atol=1e-6)
    np.testing.assert_allclose(world_poses(again)[0], world_poses(clip)[0], atol=1e-5)


# ---- units and up axis --------------------------------------------------------------------------
@pytest.mark.parametrize(("legs", "unit"), [(80.0, "cm"), (32.3, "inch"), (0.86, "m"), (850.0, "mm"),
                                            (55.0, "cm"), (100.0, "cm")])
def test_length_unit_from_the_legs(legs, unit):
    assert length_unit(legs)[0] == unit


def test_no_human_legs_in_any_unit():
    with pytest.raises(BvhError, match="no human leg"):
        length_unit(1e6)


def test_up_axis_from_head_over_feet():
    assert up_axis(np.array([[0.0, 150.0, 3.0]])) == "+y"
    assert up_axis(np.array([[0.2, -0.3, 1.6]])) == "+z"
    assert up_axis(np.array([[0.0, -150.0, 3.0]])) == "-y"


# ---- broken files --------------------------------------------------------------------------------
def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(("edit", "expected"), [
    (lambda t: t.rsplit("\n", 2)[0] + "\n", r"truncated: the header says 2 frames, the file has 1"),
    (lambda t: t.replace("0 0 0 0 0 0 0 0 0 0 -4 0 0 0 0", "0 0 0 0 0 0 0 0 0 0 -4 0 0 0"),
     r"line 28: 14 values, expected 15"),
    (lambda t: t.replace("5 0 0 90 0 0 0 0 90 1 -4 0 0 0 0", "5 0 0 90 0 0 0 0 90 1 -4 0 0 0"),
     r"truncated: the last frame \(line 29\) has 14 of its 15 values"),
    (lambda t: t.replace("5 0 0 90 0 0 0 0 90 1 -4", "5 0 0 90 nan 0 0 0 90 1 -4"),
     r"line 29: value 5 \(joint 'Root' Xrotation\) is nan"),
    (lambda t: t.replace("5 0 0 90 0 0 0 0 90 1 -4", "5 0 0 90 x 0 0 0 90 1 -4"),
     r"line 29: value 5 \(joint 'Root' Xrotation\) is 'x', not a number"),
    (lambda t: t.replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 4 Zrotation Yrotation Xrotation"),
     r"line 9: CHANNELS says 4 channels but names 3"),
    (lambda t: t.replace("Zrotation Yrotation Xrotation", "Zrotation Wrotation Xrotation"),
     r"line 9: unknown channel 'Wrotation'"),
    (lambda t: t.replace("OFFSET 10 0 0", "OFFSET 10 0"), r"line 8: OFFSET needs 3 numbers"),
    (lambda t: t.split("MOTION")[0], r"the file ends early .*expected MOTION"),
    (lambda t: t.replace("Frame Time: 0.0083333", "Frame Time: 0"), r"Frame Time must be positive"),
    (lambda t: t.replace("Frames: 2", "Frames: two"), r"expected 'Frames: N'"),
    (lambda t: "hello\n" + t, r"line 1: expected HIERARCHY"),
    (lambda t: "", r"the file is empty"),
    (lambda t: t.replace("\t}\n\tJOINT Leg", "\tJOINT Leg", 1), r"MOTION before the hierarchy is closed"),
])  # fmt: skip
def test_broken_files_are_clear_errors(tmp_path, edit, expected):
    path = _write(tmp_path, "broken.bvh", edit(CHAIN))
    with pytest.raises(BvhError, match=expected) as info:
        read_bvh(path)
    assert str(path) in str(info.value)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(BvhError, match="no such file"):
        read_bvh(tmp_path / "nope.bvh")
    path = tmp_path / "binary.bvh"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(BvhError, match="expected HIERARCHY"):
        read_bvh(path)


# ---- real clips ----------------------------------------------------------------------------------
def test_real_clips_parse():
    bandai = read_bvh(shared_path("fixtures", "real", "bvh", "bandai_dataset-1_walk_normal_001.bvh"))
    lafan = read_bvh(shared_path("fixtures", "real", "bvh", "lafan1_dance1_subject2_10frames.bvh"))
    assert (bandai.frames, bandai.fps, len(bandai.joints)) == (195, 30.0, 22)
    assert (lafan.frames, lafan.fps, len(lafan.joints)) == (10, 30.0, 22)
    assert all(len(j.channels) == 6 for j in bandai.joints)
    assert [len(j.channels) for j in lafan.joints].count(6) == 1
    assert bandai.joints[0].name == "joint_Root"


def test_truncated_copy_of_a_real_clip(tmp_path):
    source = shared_path("fixtures", "real", "bvh", "bandai_dataset-1_walk_normal_001.bvh")
    copy = tmp_path / "walk.bvh"
    shutil.copyfile(source, copy)
    text = copy.read_text()
    copy.write_text(text[: len(text) - 5000])
    with pytest.raises(BvhError, match=r"(truncated|values, expected 132)"):
        read_bvh(copy)


# ---- skeletons ----------------------------------------------------------------------------------
def _names_of(path_parts):
    return read_bvh(shared_path(*path_parts)).joint_names


def test_families_of_the_real_clips():
    bandai = _names_of(("fixtures", "real", "bvh", "bandai_dataset-1_walk_normal_001.bvh"))
    lafan = _names_of(("fixtures", "real", "bvh", "lafan1_dance1_subject2_10frames.bvh"))
    assert resolve_skeleton(bandai).source == "bandai"
    lafan_map = resolve_skeleton(lafan)
    assert lafan_map.source == "lafan1"
    assert lafan_map.joint("left_shoulder") == "LeftArm"  # not the clavicle
    assert lafan_map.joint("left_toe") == "LeftToe"


def test_families_of_renamed_clips():
    bandai = read_bvh(shared_path("fixtures", "real", "bvh", "bandai_dataset-1_walk_normal_001.bvh"))
    xsens = bvh_synth.rename(bandai, bvh_synth.BANDAI_TO_XSENS).joint_names
    mapping = resolve_skeleton(xsens)
    assert mapping.source == "xsens"
    assert mapping.joint("left_shoulder") == "LeftShoulder" and mapping.joint("left_wrist") == "LeftWrist"
    mixamo = bvh_synth.rename(bandai, bvh_synth.BANDAI_TO_LAFAN, prefix="mixamorig:", toe="ToeBase").joint_names
    assert resolve_skeleton(mixamo).source == "mixamo"
    assert resolve_skeleton(mixamo).joint("left_toe") == "mixamorig:LeftToeBase"
    cmu = bvh_synth.rename(bandai, bvh_synth.BANDAI_TO_LAFAN, toe="ToeBase").joint_names
    assert resolve_skeleton(cmu).source == "cmu"
    assert resolve_skeleton(cmu, "mixamo".replace("mixamo", "cmu")).source == "cmu"


def test_feet_without_toe_joints_use_what_follows_the_ankle():
    lafan = read_bvh(shared_path("fixtures", "real", "bvh", "lafan1_dance1_subject2_10frames.bvh"))
    renamed = bvh_synth.rename(lafan, {"LeftToe": "LeftToeTip", "RightToe": "RightToeTip"})
    mapping = resolve_skeleton(renamed.joint_names)
    assert mapping.source == "lafan1" and not mapping.has("left_toe")
    human = human_from_bvh(renamed, mapping)
    reference = human_from_bvh(lafan, resolve_skeleton(lafan.joint_names))
    np.testing.assert_allclose(human.points, reference.points)
    assert "no toe joints" in human.info["skeleton"]
    # an End Site on the ankle stands in the same way
    text = CHAIN.replace("JOINT Leg", "JOINT LeftFoot")
    clip = parse_bvh(text)
    pos, rot = world_poses(clip)
    toe = role_positions(clip, SkeletonMap("test", {"left_ankle": "LeftFoot"}), "left_toe", pos, rot)
    np.testing.assert_allclose(toe[0], [0, -11, 0])


def test_unknown_skeleton_lists_names_and_the_fix():
    names = ("root", "thighL", "shinL", "footL", "thighR", "shinR", "footR", "spine", "skull")
    with pytest.raises(SkeletonError) as info:
        resolve_skeleton(names, what="take.bvh")
    message = str(info.value)
    assert "take.bvh: unknown skeleton" in message
    assert "thighL, shinL, footL" in message
    assert "--skeleton FILE" in message and "left_knee: <joint>" in message


def test_wrong_family_and_missing_file():
    lafan = ("Hips", "LeftUpLeg", "LeftLeg")
    with pytest.raises(SkeletonError, match="--skeleton bandai: the file lacks"):
        resolve_skeleton(lafan, "bandai")
    with pytest.raises(SkeletonError, match="neither auto, a known family"):
        resolve_skeleton(lafan, "no_such_mapping.yaml")


def _mapping(names):
    return dict(zip(ROLES, names, strict=True))


def test_mapping_files_yaml_and_json(tmp_path):
    names = [f"j{i}" for i in range(len(ROLES))]
    yaml_path = tmp_path / "map.yaml"
    yaml_path.write_text("\n".join(f"{role}: {name}" for role, name in _mapping(names).items()))
    json_path = tmp_path / "map.json"
    json_path.write_text(json.dumps({"joints": _mapping(names)}))
    for path in (yaml_path, json_path):
        assert read_mapping_file(path) == _mapping(names)
        assert resolve_skeleton(names, str(path)).joint("left_knee") == names[ROLES.index("left_knee")]
    with pytest.raises(SkeletonError, match="these joints are not in"):
        resolve_skeleton(names[:-1] + ["other"], str(yaml_path))
    bad = tmp_path / "bad.yaml"
    bad.write_text("pelvis: Hips\nleft_kneee: X\n")
    with pytest.raises(SkeletonError, match="unknown role"):
        read_mapping_file(bad)
    short = tmp_path / "short.yaml"
    short.write_text("pelvis: Hips\n")
    with pytest.raises(SkeletonError, match="missing role"):
        read_mapping_file(short)
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(SkeletonError, match="not valid JSON"):
        read_mapping_file(broken)


def test_leg_length_decides_the_unit_of_renamed_and_rescaled_clips():
    bandai = read_bvh(shared_path("fixtures", "real", "bvh", "bandai_dataset-1_walk_normal_001.bvh"))
    for factor, unit in ((1 / 2.54, "inch"), (0.01, "m"), (10.0, "mm")):
        clip = bvh_synth.scale_units(bandai, factor)
        human = human_from_bvh(clip, resolve_skeleton(clip.joint_names))
        assert human.info["length_unit"].startswith(unit)
        reference = human_from_bvh(bandai, resolve_skeleton(bandai.joint_names))
        np.testing.assert_allclose(human.points, reference.points, atol=5e-3 if unit == "inch" else 1e-6)
    turned = bvh_synth.rotate_world(bandai, Rotation.from_euler("x", 90, degrees=True))
    human = human_from_bvh(turned, resolve_skeleton(turned.joint_names))
    assert human.info["up_axis"].startswith("+z")
    reference = human_from_bvh(bandai, resolve_skeleton(bandai.joint_names))
    np.testing.assert_allclose(human.points, reference.points, atol=1e-6)
    assert math.isclose(human.fps, 30.0)


@pytest.mark.parametrize("frame_time", ["1000", "1e6", "1e300"])
def test_a_clip_too_long_at_50_hz_is_refused_before_resampling(tmp_path, frame_time):
    # Frame Time 1000 resampled 2 frames to 100,000 (allowed) but 10 frames to 500,000; 1e6 divided by zero
    from motionref.io.limits import ResourceLimitError

    text = CHAIN.replace("Frame Time: 0.0083333", f"Frame Time: {frame_time}")
    text = text.replace("Frames: 2", "Frames: 10") + "5 0 0 90 0 0 0 0 90 1 -4 0 0 0 0\n" * 8
    with pytest.raises(ResourceLimitError, match="over the limit of .* frames"):
        read_bvh(_write(tmp_path, "slow.bvh", text))


def test_a_slow_clip_keeps_a_positive_rate(tmp_path):
    from motionref.retarget.human import resampled_frames

    clip = read_bvh(_write(tmp_path, "slow.bvh", CHAIN.replace("Frame Time: 0.0083333", "Frame Time: 3000")))
    assert clip.fps > 0  # rounded to 3 decimals it was 0.0, and resampling divided by it
    # resample's rule: t = 0, 1/50, ... up to the last frame's time (frames - 1) * 3000 s
    assert resampled_frames(clip.frames, clip.fps) == (clip.frames - 1) * 3000 * 50 + 1
