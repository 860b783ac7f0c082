"""Motion edits (`motionref.edit`) and ``motionref edit ...``, on motions from the generators.

Expected values come from independent computations: MuJoCo's kinematics (`tests.g1_mujoco`) for
body poses and foot heights, joint names for the mirror map, plain array slicing and rigid
transforms for trim / concat / recenter / speed.
"""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import motionref
from motionref import edit, quat
from motionref.cli import app
from motionref.edit import EditError
from motionref.generate import generate
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints
from tests.g1_mujoco import mujoco_poses, same_rotation_error

runner = CliRunner()
ALL_BODIES = list(range(g1.NUM_BODIES))
JOINT = {n: i for i, n in enumerate(g1.JOINT_NAMES_ISAACLAB)}
DEFAULT = np.asarray(g1.DEFAULT_JOINT_POS_ISAACLAB)


def walking(kind: str = "step-in-place", seed: int = 0, bodies: list[int] | None = None,
            speed_xy: tuple[float, float] = (0.3, 0.05), turn_rate: float = 0.25) -> motionref.Motion:
    """A generated motion whose root also travels (m/s in x, y) and turns (rad/s) and tilts a bit."""
    base = generate(kind, seed=seed)
    t = np.arange(base.frames) / 50.0
    root_pos = base.root_pos + np.c_[speed_xy[0] * t + 1.0, speed_xy[1] * t - 2.0, np.zeros_like(t)]
    tilt = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.05 * np.sin(2.0 * t))
    root_quat = quat.mul(quat.from_z_angle(0.4 + turn_rate * t), tilt)
    return motion_from_root_and_joints(f"{kind}_walking", root_pos, root_quat, base.joint_pos, bodies=bodies)


@pytest.fixture(scope="module")
def squat() -> motionref.Motion:
    return generate("squat", seed=1, bodies=ALL_BODIES)


@pytest.fixture(scope="module")
def stepping() -> motionref.Motion:
    return walking(bodies=ALL_BODIES)


def validate_clean(motion: motionref.Motion, folder) -> None:
    path = motionref.save_motion(motion, folder)
    (report,) = motionref.validate(path)
    assert report.ok and report.errors == [], [str(e) for e in report.errors]


def assert_fk_consistent(motion: motionref.Motion) -> None:
    """Body poses equal MuJoCo's kinematics of the motion's root pose and joints, to the
    difference the stack's rest quaternions make (as written: MuJoCo normalises them; <= 2.4e-6 m)."""
    frames = np.linspace(0, motion.frames - 1, 25).astype(int)
    pos, rot, _ = mujoco_poses(motion, frames)
    index = motion.body_indexes
    np.testing.assert_allclose(motion.body_pos[frames], pos[:, index], atol=5e-6)
    assert same_rotation_error(quat.normalize(motion.body_quat[frames]), rot[:, index]) < 1e-11


# ---- mirror --------------------------------------------------------------------------------------
def test_mirror_twice_returns_the_input(stepping):
    twice = edit.mirror(edit.mirror(stepping))
    for name in ("joint_pos", "joint_vel", "body_pos", "body_quat", "body_lin_vel", "body_ang_vel"):
        np.testing.assert_allclose(getattr(twice, name), getattr(stepping, name), atol=1e-6, err_msg=name)
    assert twice.body_indexes == stepping.body_indexes


def test_mirrored_left_wrist_follows_the_right_wrist_with_y_negated():
    wave = walking("wave", seed=2, bodies=ALL_BODIES)
    mirrored = edit.mirror(wave)
    flip = np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(mirrored.body_pos[:, 28], wave.body_pos[:, 29] * flip, atol=0.002)
    np.testing.assert_allclose(mirrored.body_pos[:, 29], wave.body_pos[:, 28] * flip, atol=0.002)
    # every body: the mirror image of its left/right partner
    partner = [g1.BODY_NAMES.index(n.replace("left_", "@").replace("right_", "left_").replace("@", "right_"))
               for n in g1.BODY_NAMES]  # fmt: skip
    np.testing.assert_allclose(mirrored.body_pos, wave.body_pos[:, partner] * flip, atol=0.002)
    # the waving arm is now the left one
    assert mirrored.body_pos[:, 28, 2].max() > mirrored.body_pos[:, 16, 2].max()
    assert_fk_consistent(mirrored)


def test_mirror_joint_map_by_name(squat):
    wave = generate("wave", seed=4)
    mirrored = edit.mirror(wave)
    q, m = wave.joint_pos, mirrored.joint_pos
    for side, other in (("left", "right"), ("right", "left")):
        for joint in ("hip_pitch", "knee", "ankle_pitch", "shoulder_pitch", "elbow", "wrist_pitch"):
            np.testing.assert_array_equal(m[:, JOINT[f"{side}_{joint}"]], q[:, JOINT[f"{other}_{joint}"]])
        for joint in ("hip_roll", "hip_yaw", "ankle_roll", "shoulder_roll", "shoulder_yaw", "wrist_roll", "wrist_yaw"):
            np.testing.assert_array_equal(m[:, JOINT[f"{side}_{joint}"]], -q[:, JOINT[f"{other}_{joint}"]])
    np.testing.assert_array_equal(m[:, JOINT["waist_yaw"]], -q[:, JOINT["waist_yaw"]])
    np.testing.assert_array_equal(m[:, JOINT["waist_roll"]], -q[:, JOINT["waist_roll"]])
    np.testing.assert_array_equal(m[:, JOINT["waist_pitch"]], q[:, JOINT["waist_pitch"]])
    # the mirrored default pose is the default pose (it is symmetric)
    np.testing.assert_allclose(edit.mirror_joint_pos(DEFAULT), DEFAULT, atol=0)
    # the root: y and the quaternion's x, z change sign
    moved = walking("wave")
    mm = edit.mirror(moved)
    np.testing.assert_allclose(mm.root_pos, moved.root_pos * [1, -1, 1], atol=1e-12)
    np.testing.assert_allclose(mm.root_quat, moved.root_quat * [1, -1, 1, -1], atol=1e-12)


# ---- trim ----------------------------------------------------------------------------------------
def test_trim_returns_exactly_the_chosen_rows(squat):
    cut = edit.trim(squat, 40, 139)
    assert cut.frames == 100
    np.testing.assert_array_equal(cut.joint_pos, squat.joint_pos[40:140])
    np.testing.assert_allclose(cut.body_pos, squat.body_pos[40:140], atol=1e-12)
    np.testing.assert_allclose(cut.body_quat, squat.body_quat[40:140], atol=1e-12)
    # away from the new ends the filtered velocities are the source's (the filter radius is 8)
    np.testing.assert_allclose(cut.body_lin_vel[10:-10], squat.body_lin_vel[50:130], atol=1e-9)
    single = edit.trim(squat, 7, 7)
    assert single.frames == 1
    np.testing.assert_array_equal(single.joint_pos, squat.joint_pos[7:8])


def test_trim_seconds_maps_to_frames(squat):
    cut = edit.trim_seconds(squat, 0.5, 1.0)  # frames 25..50
    np.testing.assert_array_equal(cut.joint_pos, squat.joint_pos[25:51])
    whole = edit.trim_seconds(squat, 0.0, squat.duration)
    assert whole.frames == squat.frames


@pytest.mark.parametrize(("start", "end"), [(-1, 10), (10, 400), (50, 49), (0, 10_000)])
def test_trim_out_of_range_is_an_error(squat, start, end):
    with pytest.raises(EditError, match="out of range"):
        edit.trim(squat, start, end)


# ---- concat --------------------------------------------------------------------------------------
def test_concat_seams_are_smooth_and_length_is_documented(squat, stepping):
    bottom = int(np.argmin(squat.root_pos[:, 2]))
    first = edit.trim(squat, 0, bottom)  # ends deep in a squat
    second = stepping  # starts standing
    assert np.abs(first.joint_pos[-1] - second.joint_pos[0]).max() > 0.5
    blend = 0.5
    n = 25
    out = edit.concat([first, second], blend)
    assert out.frames == first.frames + second.frames - n == edit.concat_length([first.frames, second.frames], blend)
    steps = np.abs(np.diff(out.joint_pos, axis=0)).max(axis=1)
    seam = slice(first.frames - n - 2, first.frames + 2)
    assert steps[seam].max() < 0.1
    assert steps.max() < 0.1
    # the overlap is the linear cross-fade of the two clips' joints
    w = (np.arange(n) + 1.0) / (n + 1.0)
    expected = (1 - w[:, None]) * first.joint_pos[-n:] + w[:, None] * second.joint_pos[:n]
    np.testing.assert_allclose(out.joint_pos[first.frames - n:first.frames], expected, atol=1e-12)
    three = edit.concat([first, second, first], 0.2)
    assert three.frames == 2 * first.frames + second.frames - 2 * 10
    assert_fk_consistent(out)


def test_concat_rebases_the_next_clip_rigidly(stepping):
    turning = walking(turn_rate=-0.4, speed_xy=(0.1, 0.2), seed=3)
    n = 10
    out = edit.concat([stepping, turning], n / 50.0)
    # the first clip keeps its world placement
    first_only = stepping.frames - n
    np.testing.assert_allclose(out.root_pos[:first_only], stepping.root_pos[:first_only], atol=1e-9)
    assert same_rotation_error(out.root_quat[:first_only], stepping.root_quat[:first_only]) < 1e-12
    # after the seam, the second clip is itself moved by one rotation about z and one translation
    start = stepping.frames - n  # output frame of the second clip's frame 0
    k = np.arange(n, turning.frames)  # its frames past the blend
    got_pos, got_quat = out.root_pos[start + k], out.root_quat[start + k]
    src_pos, src_quat = turning.root_pos[k], turning.root_quat[k]
    turn = quat.mul(got_quat[0], quat.conj(src_quat[0]))
    np.testing.assert_allclose(np.abs(turn[1:3]), 0.0, atol=1e-9)  # a rotation about z only
    offset = got_pos[0] - quat.rotate(turn, src_pos[0])
    np.testing.assert_allclose(got_pos, quat.rotate(turn, src_pos) + offset, atol=1e-9)
    assert same_rotation_error(got_quat, quat.mul(turn, src_quat)) < 1e-12
    np.testing.assert_array_equal(out.joint_pos[start + k], turning.joint_pos[k])


def test_concat_without_blend_continues_from_the_last_frame(stepping):
    other = walking(turn_rate=0.8, seed=5)
    out = edit.concat([stepping, other], 0.0)
    t = stepping.frames
    assert out.frames == t + other.frames
    # the step across the seam: the mean of the two end steps, each seen from its root's heading
    def local_step(m: motionref.Motion, a: int, b: int) -> np.ndarray:
        back = quat.from_z_angle(-quat.heading(m.root_quat[a]))
        return quat.rotate(back, m.root_pos[b] - m.root_pos[a])[:2]

    mean_local = 0.5 * (local_step(stepping, -2, -1) + local_step(other, 0, 1))
    expected = quat.rotate(quat.from_z_angle(quat.heading(stepping.root_quat[-1])), np.r_[mean_local, 0.0])
    np.testing.assert_allclose(out.root_pos[t, :2] - out.root_pos[t - 1, :2], expected[:2], atol=1e-9)
    heading = quat.heading(out.root_quat)
    assert abs(heading[t] - heading[t - 1]) < 0.02
    np.testing.assert_allclose(out.root_pos[t, 2], other.root_pos[0, 2], atol=1e-12)


def test_concat_bad_input(squat):
    no_root = squat.copy(body_pos=None, body_quat=None, body_lin_vel=None, body_ang_vel=None)
    with pytest.raises(EditError, match="no root pose"):
        edit.concat([squat, no_root], 0.2)
    with pytest.raises(EditError, match="needs at least"):
        edit.concat([squat, edit.trim(squat, 0, 9)], 0.5)
    with pytest.raises(EditError, match="Hz"):
        edit.concat([squat, squat.copy(fps=30.0)], 0.1)
    with pytest.raises(EditError, match="no motions"):
        edit.concat([], 0.1)


# ---- ground / recenter ---------------------------------------------------------------------------
@pytest.mark.parametrize("dz", [0.12, -0.05])
def test_ground_puts_the_lowest_foot_point_on_the_floor(squat, dz):
    shifted = motion_from_root_and_joints("s", squat.root_pos + [0, 0, dz], squat.root_quat, squat.joint_pos)
    grounded = edit.ground(shifted)
    _, _, feet = mujoco_poses(grounded)
    assert abs(feet.min()) < 1e-3
    np.testing.assert_allclose(grounded.root_pos[:, 2], squat.root_pos[:, 2], atol=1e-9)


def test_ground_per_frame(stepping):
    bobbing = motion_from_root_and_joints(
        "b", stepping.root_pos + np.c_[np.zeros((stepping.frames, 2)), 0.03 * np.sin(np.arange(stepping.frames) / 7)],
        stepping.root_quat, stepping.joint_pos)  # fmt: skip
    grounded = edit.ground(bobbing, per_frame=True)
    _, _, feet = mujoco_poses(grounded)
    np.testing.assert_allclose(feet.min(axis=1), 0.0, atol=1e-3)
    assert grounded.info["edits"][-1] == {"op": "ground", "params": {"per_frame": True},
                                          "source": f"b ({stepping.frames} frames)"}  # fmt: skip


def test_recenter_moves_rigidly_to_the_origin(stepping):
    centred = edit.recenter(stepping)
    np.testing.assert_allclose(centred.root_pos[0, :2], [0.0, 0.0], atol=1e-12)
    assert abs(quat.heading(centred.root_quat[0])) < 1e-12
    np.testing.assert_allclose(centred.root_pos[:, 2], stepping.root_pos[:, 2], atol=1e-12)
    before = np.linalg.norm(stepping.body_pos[:, None, 0] - stepping.body_pos[None, :, 0], axis=-1)
    after = np.linalg.norm(centred.body_pos[:, None, 0] - centred.body_pos[None, :, 0], axis=-1)
    np.testing.assert_allclose(after, before, atol=1e-9)
    # heading changes are kept
    np.testing.assert_allclose(np.diff(np.unwrap(quat.heading(centred.root_quat))),
                               np.diff(np.unwrap(quat.heading(stepping.root_quat))), atol=1e-9)  # fmt: skip


# ---- speed / pad ---------------------------------------------------------------------------------
def test_speed_half_doubles_the_duration(squat):
    slow = edit.speed(squat, 0.5)
    assert slow.frames - 1 == 2 * (squat.frames - 1)
    np.testing.assert_allclose((slow.frames - 1) / slow.fps, 2 * (squat.frames - 1) / squat.fps)
    assert slow.fps == 50.0
    np.testing.assert_allclose(slow.joint_pos[::2], squat.joint_pos, atol=1e-12)
    np.testing.assert_allclose(slow.joint_pos[1::2], 0.5 * (squat.joint_pos[:-1] + squat.joint_pos[1:]), atol=1e-12)
    fast = edit.speed(squat, 2.0)
    assert fast.frames == (squat.frames - 1) // 2 + 1
    np.testing.assert_allclose(fast.joint_pos, squat.joint_pos[::2][: fast.frames], atol=1e-12)
    # velocities follow: half speed, half the joint velocity at matching times
    np.testing.assert_allclose(slow.joint_vel[::2][20:-20], 0.5 * squat.joint_vel[20:-20], atol=0.05)
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(EditError, match="factor"):
            edit.speed(squat, bad)


def test_pad_starts_and_ends_exactly_at_the_default_pose(stepping):
    clip = edit.trim(stepping, 30, 170)  # starts and ends away from the default pose
    padded = edit.pad(clip, 1.0, 0.5)
    assert padded.frames == clip.frames + 50 + 25
    np.testing.assert_array_equal(padded.joint_pos[0], DEFAULT)
    np.testing.assert_array_equal(padded.joint_pos[-1], DEFAULT)
    np.testing.assert_array_equal(padded.joint_pos[50:50 + clip.frames], clip.joint_pos)
    # upright over the clip's first / last floor point, at the standing height, same heading
    for frame, ref in ((0, 0), (-1, -1)):
        np.testing.assert_allclose(padded.root_pos[frame, :2], clip.root_pos[ref, :2], atol=1e-12)
        np.testing.assert_allclose(padded.root_pos[frame, 2], g1.STANDING_PELVIS_HEIGHT, atol=1e-12)
        np.testing.assert_allclose(quat.heading(padded.root_quat[frame]), quat.heading(clip.root_quat[ref]), atol=1e-9)
        np.testing.assert_allclose(quat.rotate(padded.root_quat[frame], [0.0, 0.0, 1.0]), [0, 0, 1], atol=1e-9)
    _, _, feet = mujoco_poses(padded, [0, padded.frames - 1])
    np.testing.assert_allclose(feet.min(axis=1), 0.0, atol=1e-4)  # default pose on the floor
    assert np.abs(np.diff(padded.joint_pos, axis=0)).max() < 0.1
    assert edit.pad(clip, 0.0, 0.0).frames == clip.frames


# ---- every edit --------------------------------------------------------------------------------------
EDITS = {
    "trim": lambda m, o: edit.trim(m, 10, 120),
    "trim_seconds": lambda m, o: edit.trim_seconds(m, 0.3, 2.0),
    "concat": lambda m, o: edit.concat([m, o, m], 0.3),
    "mirror": lambda m, o: edit.mirror(m),
    "ground": lambda m, o: edit.ground(m),
    "ground_per_frame": lambda m, o: edit.ground(m, per_frame=True),
    "recenter": lambda m, o: edit.recenter(m),
    "speed": lambda m, o: edit.speed(m, 0.7),
    "pad": lambda m, o: edit.pad(m, 0.4, 0.6),
}


@pytest.mark.parametrize("op", sorted(EDITS))
def test_every_edit_validates_keeps_bodies_and_records_itself(tmp_path, op, stepping):
    source = walking("wave", seed=1)  # the 14 tracking bodies
    result = EDITS[op](source, stepping)
    assert result.body_indexes == source.body_indexes == g1.TRACKING_BODIES
    assert result.body_pos.shape[1:] == (14, 3) and result.body_quat.shape[1:] == (14, 4)
    assert result.body_lin_vel.shape == result.body_pos.shape == result.body_ang_vel.shape
    assert result.joint_vel.shape == result.joint_pos.shape
    assert result.info["edits"][-1]["op"] == op.replace("_seconds", "").replace("_per_frame", "")
    assert_fk_consistent(result)
    validate_clean(result, tmp_path / "edited")
    assert "edits:" in (tmp_path / "edited" / "info.txt").read_text()
    # the input is not changed
    np.testing.assert_array_equal(source.joint_pos, walking("wave", seed=1).joint_pos)


def test_edit_history_accumulates(squat):
    result = edit.mirror(edit.trim(squat, 0, 99))
    assert [e["op"] for e in result.info["edits"]] == ["trim", "mirror"]
    assert result.info["edits"][0]["params"] == {"start_frame": 0, "end_frame": 99}
    assert result.info["edits"][1]["source"] == "squat (100 frames)"
    assert result.info["generator"] == "squat"  # the generator's provenance is kept


def test_motion_without_joints_or_root_is_an_error(squat):
    with pytest.raises(EditError, match="no joint_pos"):
        edit.mirror(squat.copy(joint_pos=None))
    with pytest.raises(EditError, match="no root pose"):
        edit.ground(squat.copy(body_quat=None))


# ---- CLI -------------------------------------------------------------------------------------------
@pytest.fixture()
def folders(tmp_path):
    motionref.save_motion(generate("squat", seed=1), tmp_path / "squat")
    motionref.save_motion(generate("wave"), tmp_path / "wave")
    return tmp_path


def invoke(*args: str):
    return runner.invoke(app, ["edit", *args])


def test_cli_edit_single_motion_ops(folders):
    d = folders
    cases = {
        "trim": ["--start", "10", "--end", "59"],
        "mirror": [],
        "ground": ["--per-frame"],
        "recenter": [],
        "speed": ["--factor", "0.5"],
        "pad": ["--before", "0.5", "--after", "0.25"],
    }
    for op, extra in cases.items():
        result = invoke(op, str(d / "squat"), str(d / f"out_{op}"), *extra)
        assert result.exit_code == 0, (op, result.output)
        report = motionref.validate(d / f"out_{op}")[0]
        assert report.ok, (op, [str(e) for e in report.errors])
        assert motionref.load_motion(d / f"out_{op}").name == f"out_{op}"
        assert f"'op': '{op}'" in (d / f"out_{op}" / "info.txt").read_text()
    squat = motionref.load_motion(d / "squat")
    assert motionref.load_motion(d / "out_trim").frames == 50
    assert motionref.load_motion(d / "out_speed").frames == 2 * squat.frames - 1
    assert motionref.load_motion(d / "out_pad").frames == squat.frames + 25 + 12
    result = invoke("concat", str(d / "squat"), str(d / "both"), str(d / "wave"), str(d / "squat"), "--blend", "0.2")
    assert result.exit_code == 0, result.output
    wave = motionref.load_motion(d / "wave")
    assert motionref.load_motion(d / "both").frames == 2 * squat.frames + wave.frames - 20


def test_cli_edit_dataset(folders):
    d = folders
    result = invoke("mirror", str(d), str(d / "mirrored"), "--dataset")
    assert result.exit_code == 0, result.output
    reports = motionref.validate(d / "mirrored")
    assert [r.name for r in reports] == ["squat", "wave"] and all(r.ok for r in reports)
    assert (d / "mirrored" / "motion_summary.txt").exists()
    # concat pairs the motions of the same name
    result = invoke("concat", str(d / "mirrored"), str(d / "twice"), str(d / "mirrored"), "--dataset", "--blend", "0.1")
    assert result.exit_code == 0, result.output
    squat = motionref.load_motion(d / "squat")
    assert motionref.load_motion(d / "twice" / "squat").frames == 2 * squat.frames - 5
    # a motion too short for the edit fails alone: exit 1, the others are written
    result = invoke("trim", str(d / "mirrored"), str(d / "cut"), "--dataset", "--start", "0", "--end", "350")
    assert result.exit_code == 1
    assert "out of range" in result.output
    assert (d / "cut" / "squat").is_dir() and not (d / "cut" / "wave").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["trim", "{d}/squat", "{d}/o", "--start", "0", "--end", "5000"], "out of range"),
        (["mirror", "{d}/nothing_here", "{d}/o"], "no such directory"),
        (["mirror", "{d}", "{d}/o"], "--dataset"),
        (["concat", "{d}/squat", "{d}/o", "{d}/noroot"], "no root pose"),
        (["speed", "{d}/squat", "{d}/o", "--factor", "-2"], "factor"),
        (["trim", "{d}/squat", "{d}/wave", "--start", "1"], "already exists"),
        (["trim", "{d}/squat", "{d}/o"], "nothing to trim"),
        (["trim", "{d}/squat", "{d}/o", "--start", "1", "--end-s", "2"], "not both"),
    ],
)
def test_cli_edit_bad_input_is_exit_2(folders, args, message):
    d = folders
    squat = motionref.load_motion(d / "squat")
    motionref.save_motion(squat.copy(body_pos=None, body_quat=None, body_lin_vel=None, body_ang_vel=None), d / "noroot")
    result = invoke(*[a.format(d=d) for a in args])
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (d / "o").exists()


def test_smpl_arrays_kept_by_time_edits_and_dropped_by_others(squat):
    rng = np.random.default_rng(0)
    with_smpl = squat.copy(smpl_joint=rng.normal(size=(squat.frames, 24, 3)),
                           smpl_pose=0.1 * rng.normal(size=(squat.frames, 24, 3)))  # fmt: skip
    cut = edit.trim(with_smpl, 5, 54)
    np.testing.assert_array_equal(cut.smpl_joint, with_smpl.smpl_joint[5:55])
    np.testing.assert_array_equal(cut.smpl_pose, with_smpl.smpl_pose[5:55])
    slow = edit.speed(with_smpl, 0.5)
    np.testing.assert_allclose(slow.smpl_joint[::2], with_smpl.smpl_joint, atol=1e-12)
    mirrored = edit.mirror(with_smpl)
    assert mirrored.smpl_joint is None and mirrored.smpl_pose is None
    assert mirrored.info["edits"][-1]["dropped"] == ["smpl_joint", "smpl_pose"]
