"""Importers (issue 4): each file is built here from a known motion, independently of the
importer's own writer, so that a swapped joint order, quaternion convention or frame rate fails.

Known motions come from `motion_from_root_and_joints` (FK of a root trajectory and joints).
Joint orders are built by joint *name* (not with the index arrays the importers use).
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import joblib
import numpy as np
import pytest
from typer.testing import CliRunner

import motionref
from motionref import formats as registry
from motionref import quat
from motionref.cli import app
from motionref.formats import beyondmimic_npz, gmr_pkl, lafan_csv, phc_pkl, qpos
from motionref.formats.common import ImportOptions, SourceError
from motionref.formats.sonic_pkl import write_sonic_pickle
from motionref.io import load_dataset, load_motion
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints

runner = CliRunner()
TOL = 1e-6
IL, MJ = g1.JOINT_NAMES_ISAACLAB, g1.JOINT_NAMES_MUJOCO


# ---- known motions and independent encoders ------------------------------------------------------
def root_and_joints(frames: int, fps: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth root trajectory (m, wxyz) and IsaacLab joints (rad), distinct per joint."""
    t = np.arange(frames) / fps
    rp = np.stack([0.4 * t, 0.1 * np.sin(1.3 * t + seed), 0.76 + 0.03 * np.sin(2.1 * t)], axis=1)
    rotvec = np.stack([0.15 * np.sin(1.1 * t), 0.1 * np.cos(0.7 * t + seed), 0.6 * t + 0.3 + seed], axis=1)
    rq = quat.normalize(quat.from_rotvec(rotvec))
    phase = np.arange(g1.NUM_JOINTS) * 0.37 + seed
    jp = 0.25 * np.sin(t[:, None] * (0.8 + 0.05 * np.arange(g1.NUM_JOINTS))[None] + phase[None]) \
        + 0.01 * np.arange(g1.NUM_JOINTS)[None]
    return rp, rq, jp


def known_motion(frames: int = 90, seed: int = 0, bodies: list[int] | None = None, name: str = "known") -> Motion:
    rp, rq, jp = root_and_joints(frames, 50.0, seed)
    return motion_from_root_and_joints(name, rp, rq, jp, 50.0, bodies)


def il_to_mj_by_name(jp_il: np.ndarray) -> np.ndarray:
    return np.stack([jp_il[:, IL.index(n)] for n in MJ], axis=1)


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def assert_same(a: Motion, b: Motion, tol: float = TOL, fields: tuple[str, ...] | None = None) -> None:
    assert b.fps == 50.0
    assert a.body_indexes == b.body_indexes
    for key in fields or tuple(a.arrays()):
        x, y = getattr(a, key), getattr(b, key)
        assert y is not None, key
        assert x.shape == y.shape, (key, x.shape, y.shape)
        assert np.max(np.abs(x - y)) <= tol, (key, float(np.max(np.abs(x - y))))


def read(path: Path, fmt: str = "auto", **options) -> Motion:
    result = registry.read_file(path, fmt, ImportOptions(**options))
    assert len(result.motions) == 1, result
    return result.motions[0]


# ---- encoders: one per format, written from the format description ------------------------------
def lafan_file(path: Path, m: Motion, joints: str = "mujoco", quat_order: str = "xyzw") -> Path:
    q = wxyz_to_xyzw(m.root_quat) if quat_order == "xyzw" else m.root_quat
    j = il_to_mj_by_name(m.joint_pos) if joints == "mujoco" else m.joint_pos
    np.savetxt(path, np.concatenate([m.root_pos, q, j], axis=1), delimiter=",", fmt="%.17g")
    return path


def gmr_file(path: Path, m: Motion, fps: float = 50.0) -> Path:
    with open(path, "wb") as fh:
        pickle.dump({"fps": fps, "root_pos": m.root_pos, "root_rot": wxyz_to_xyzw(m.root_quat),
                     "dof_pos": il_to_mj_by_name(m.joint_pos), "local_body_pos": np.zeros((m.frames, 5, 3)),
                     "link_body_list": ["pelvis", "x"]}, fh)
    return path


def phc_entry(m: Motion, fps: float = 50.0, dof: np.ndarray | None = None, smpl: np.ndarray | None = None) -> dict:
    entry = {"root_trans_offset": m.root_pos, "root_rot": wxyz_to_xyzw(m.root_quat),
             "dof": il_to_mj_by_name(m.joint_pos) if dof is None else dof, "fps": fps,
             "pose_aa": np.zeros((m.frames, 30, 3))}
    if smpl is not None:
        entry["smpl_joints"] = smpl
    return entry


def qpos_rows(m: Motion) -> np.ndarray:
    return np.concatenate([m.root_pos, m.root_quat, il_to_mj_by_name(m.joint_pos)], axis=1)


def beyondmimic_file(path: Path, m: Motion, fps: object = (50.0,), **extra) -> Path:
    np.savez(path, fps=fps, joint_pos=m.joint_pos, joint_vel=m.joint_vel, body_pos_w=m.body_pos,
             body_quat_w=m.body_quat, body_lin_vel_w=m.body_lin_vel, body_ang_vel_w=m.body_ang_vel, **extra)
    return path


# ---- per importer: import(file built from m) == m ------------------------------------------------
def test_lafan_csv(tmp_path):
    m = known_motion()
    assert_same(m, read(lafan_file(tmp_path / "a.csv", m), input_fps=50))


def test_gmr_pkl(tmp_path):
    m = known_motion()
    assert_same(m, read(gmr_file(tmp_path / "a.pkl", m)))


def test_phc_pkl(tmp_path):
    m = known_motion()
    smpl = np.random.default_rng(1).normal(size=(m.frames, 24, 3)) * 0.1 + [0, 0, 0.9]
    joblib.dump({"clip_a": phc_entry(m, smpl=smpl), "clip_b": phc_entry(known_motion(seed=2))}, tmp_path / "lib.pkl")
    result = registry.read_file(tmp_path / "lib.pkl", "phc-pkl")
    a, b = result.motions
    assert (a.name, b.name) == ("clip_a", "clip_b")
    assert_same(m, a, fields=("joint_pos", "joint_vel", "body_pos", "body_quat", "body_lin_vel", "body_ang_vel"))
    assert np.allclose(a.smpl_joint, smpl, atol=TOL)
    assert_same(known_motion(seed=2), b)


def test_qpos_npz_and_csv(tmp_path):
    m = known_motion()
    np.savez(tmp_path / "a.npz", qpos=qpos_rows(m), fps=50)
    assert_same(m, read(tmp_path / "a.npz"))
    header = ",".join(["x", "y", "z", "qw", "qx", "qy", "qz"] + [f"{n}_joint" for n in MJ])
    np.savetxt(tmp_path / "b.csv", qpos_rows(m), delimiter=",", fmt="%.17g", header=header, comments="")
    assert_same(m, read(tmp_path / "b.csv"))


def test_qpos_csv_maps_joint_headers_by_name(tmp_path):
    m = known_motion()
    rows = np.concatenate([m.root_pos, m.root_quat, m.joint_pos], axis=1)  # IsaacLab order, named
    header = ",".join(["x", "y", "z", "qw", "qx", "qy", "qz"] + [f"{n}_joint" for n in IL])
    np.savetxt(tmp_path / "b.csv", rows, delimiter=",", fmt="%.17g", header=header, comments="")
    assert_same(m, read(tmp_path / "b.csv"))


def test_beyondmimic_npz_30_bodies_keeps_requested_subset(tmp_path):
    full = known_motion(bodies=g1.BODY_SETS["all"])
    path = beyondmimic_file(tmp_path / "a.npz", full, fps=np.float64(50.0))  # scalar fps too
    tracking = known_motion(bodies=g1.TRACKING_BODIES)
    assert_same(tracking, read(path))  # default: the 14 tracking bodies
    assert_same(known_motion(bodies=[0, 9, 28]), read(path, bodies=(0, 9, 28)))
    assert_same(full, read(path, bodies=tuple(range(30))))


def test_beyondmimic_npz_other_body_count_needs_indexes(tmp_path):
    m = known_motion(bodies=[0, 9, 28, 29])
    path = beyondmimic_file(tmp_path / "a.npz", m)
    with pytest.raises(SourceError, match="--body-indexes"):
        read(path)
    assert_same(m, read(path, body_indexes=(0, 9, 28, 29)))


def test_beyondmimic_missing_velocities_are_computed(tmp_path):
    m = known_motion(bodies=g1.BODY_SETS["all"])
    np.savez(tmp_path / "a.npz", fps=[50], joint_pos=m.joint_pos, body_pos_w=m.body_pos, body_quat_w=m.body_quat)
    assert_same(known_motion(), read(tmp_path / "a.npz"))


def test_sonic_pkl_round_trip(tmp_path):
    m = known_motion()
    write_sonic_pickle([m], tmp_path / "s.pkl")
    back = registry.read_file(tmp_path / "s.pkl").motions[0]
    assert_same(m, back)


# ---- conventions: a swapped order / quaternion / fps does not pass ----------------------------------
def test_swapped_joint_order_is_caught(tmp_path):
    m = known_motion()
    wrong = read(lafan_file(tmp_path / "a.csv", m, joints="isaaclab"), input_fps=50)
    assert np.max(np.abs(wrong.joint_pos - m.joint_pos)) > 0.1
    assert np.max(np.abs(wrong.body_pos - m.body_pos)) > 0.01


def test_swapped_quaternion_convention_is_caught(tmp_path):
    # a headerless CSV with w x y z quaternions: auto-detection reads it as kimodo-csv (issue 15);
    # forcing lafan-csv (x y z w) misreads it, with a warning saying what the data says
    m = known_motion()
    path = lafan_file(tmp_path / "a.csv", m, quat_order="wxyz")
    result = registry.read_file(path, "auto", ImportOptions(input_fps=50))
    assert result.format == "kimodo-csv"
    assert_same(m, result.motions[0])
    forced = registry.read_file(path, "lafan-csv", ImportOptions(input_fps=50))
    assert any("says otherwise" in w for w in forced.warnings)
    wrong = forced.motions[0]
    assert np.max(np.abs(wrong.body_pos[:, 1:] - m.body_pos[:, 1:])) > 0.05


def test_30fps_source_is_resampled_not_relabelled(tmp_path):
    # analytic joints at 30 Hz; at 50 Hz frame k must hold the value at t = k / 50
    frames30 = 91  # 3 s
    rp, rq, jp = root_and_joints(frames30, 30.0)
    src = motion_from_root_and_joints("s", rp, rq, jp, 30.0, [0])
    got = read(lafan_file(tmp_path / "a.csv", src), "lafan-csv")  # lafan default fps 30
    assert got.frames == 151  # 0 .. 3 s at 50 Hz
    rp50, rq50, jp50 = root_and_joints(151, 50.0)
    assert np.max(np.abs(got.joint_pos - jp50)) < 2e-3  # linear interpolation error only
    assert np.max(np.abs(got.body_pos[:, 0] - rp50)) < 1e-3
    relabelled = read(lafan_file(tmp_path / "b.csv", src), "lafan-csv", input_fps=50)
    assert relabelled.frames == frames30
    assert np.max(np.abs(relabelled.joint_pos - jp50[:frames30])) > 0.05


def test_gmr_fps_from_the_file(tmp_path):
    rp, rq, jp = root_and_joints(61, 30.0)
    src = motion_from_root_and_joints("s", rp, rq, jp, 30.0, [0])
    got = read(gmr_file(tmp_path / "g.pkl", src, fps=30.0))
    assert got.frames == 101
    rp50, rq50, jp50 = root_and_joints(101, 50.0)
    assert np.max(np.abs(got.joint_pos - jp50)) < 2e-3


# ---- export -> import ---------------------------------------------------------------------------------
@pytest.mark.parametrize("module,ext", [(beyondmimic_npz, ".npz"), (qpos, ".npz"), (qpos, ".csv"),
                                        (gmr_pkl, ".pkl")])
def test_writer_round_trip(tmp_path, module, ext):
    m = known_motion()
    path = module.write(m, tmp_path / f"m{ext}")
    fps = {"input_fps": 50.0} if ext == ".csv" else {}
    assert_same(m, read(path, module.NAME, **fps))


def test_lafan_writer_keeps_the_motion_rate_and_reads_back(tmp_path):
    from motionref.formats.common import resample_for_writing

    m = known_motion()  # 90 frames at 50 Hz: 1.78 s
    path = lafan_csv.write(m, tmp_path / "m.csv")
    assert np.loadtxt(path, delimiter=",").shape == (90, 36)  # one row per frame
    assert "Frame rate: 50 FPS" in lafan_csv.sidecar(m)
    got = read(path, "lafan-csv", input_fps=50.0)
    assert got.frames == m.frames
    assert np.max(np.abs(got.joint_pos - m.joint_pos)) < 1e-9
    # resampled to 30 fps first (export --fps 30): 0 .. 1.7667 s, and back within the interpolation
    path = lafan_csv.write(resample_for_writing(m, 30.0), tmp_path / "m30.csv")
    assert np.loadtxt(path, delimiter=",").shape == (54, 36)
    got = read(path, "lafan-csv")
    assert abs(got.frames - m.frames) <= 1
    n = min(got.frames, m.frames)
    assert np.max(np.abs(got.joint_pos[:n] - m.joint_pos[:n])) < 1e-3
    assert np.max(np.abs(got.root_pos[:n] - m.root_pos[:n])) < 1e-3


def test_phc_writer_round_trip(tmp_path):
    ms = [known_motion(seed=s, name=f"m{s}") for s in range(2)]
    phc_pkl.write(ms, tmp_path / "lib.pkl")
    got = registry.read_file(tmp_path / "lib.pkl").motions
    for a, b in zip(ms, got, strict=True):
        assert_same(a, b)


def _dataset(tmp_path: Path, motions: list[Motion]) -> Path:
    root = tmp_path / "dataset"
    motionref.save_dataset(motions, root, precision=17)
    return root


@pytest.mark.parametrize("to", ["beyondmimic-npz", "sonic-pkl", "qpos"])
def test_export_cli_round_trip(tmp_path, to):
    motions = [known_motion(seed=s, name=f"m{s}") for s in range(2)]
    root = _dataset(tmp_path, motions)
    target = tmp_path / ("exp.pkl" if to == "sonic-pkl" else "exp")
    res = runner.invoke(app, ["export", str(root), str(target), "--to", to])
    assert res.exit_code == 0, res.output
    again = runner.invoke(app, ["export", str(root), str(target), "--to", to])
    assert again.exit_code == 2 and "--force" in again.output
    back = tmp_path / "back"
    res = runner.invoke(app, ["convert", str(target), str(back), "--precision", "17"])
    assert res.exit_code == 0, res.output
    for a, b in zip(motions, load_dataset(back), strict=True):
        assert_same(a, b)


# ---- validation, units, frames, safety ---------------------------------------------------------------
def test_every_format_converts_to_valid_motions(tmp_path):
    src = tmp_path / "inputs"
    src.mkdir()
    m = known_motion(bodies=g1.BODY_SETS["all"])
    lafan_file(src / "lafan.csv", m)
    gmr_file(src / "gmr.pkl", m)
    joblib.dump({"phc_a": phc_entry(m)}, src / "phc.pkl")
    np.savez(src / "qpos.npz", qpos=qpos_rows(m), fps=[50.0])
    beyondmimic_file(src / "bm.npz", m)
    write_sonic_pickle([known_motion(name="sonic_a")], src / "sonic.pkl")
    out = tmp_path / "out"
    res = runner.invoke(app, ["convert", str(src), str(out)])
    assert res.exit_code == 0, res.output
    for fmt in ("lafan-csv", "beyondmimic-npz", "qpos", "pickle"):
        assert fmt in res.output
    reports = motionref.validate(out)
    assert sorted(r.name for r in reports) == ["bm", "gmr", "lafan", "phc_a", "qpos", "sonic_a"]
    for r in reports:
        assert r.ok and not r.errors, (r.name, r.errors)


def test_auto_prints_format_fps_order_units(tmp_path):
    m = known_motion()
    res = runner.invoke(app, ["convert", str(lafan_file(tmp_path / "a.csv", m)), str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "format: lafan-csv (detected" in text
    assert "fps 30" in text and "MuJoCo order" in text and "x y z w" in text and "m, rad" in text
    assert "assumed" in text  # the frame rate is the format's default: said as an assumption


def test_centimetres_and_y_up_are_refused_with_the_fix(tmp_path):
    m = known_motion()
    cm = m.copy(body_pos=m.body_pos * 100)
    res = runner.invoke(app, ["convert", str(lafan_file(tmp_path / "cm.csv", cm)), str(tmp_path / "o1"),
                              "--input-fps", "50"])
    assert res.exit_code == 2 and "centimetres" in res.output and "--length-unit cm" in res.output
    assert "Traceback" not in res.output
    assert_same(m, read(tmp_path / "cm.csv", input_fps=50, length_unit="cm"), tol=1e-5)

    # the same motion in a Y-up world: rotate by -90 degrees about X (Z up -> Y up)
    to_y = quat.from_axis_angle(np.array([1.0, 0, 0]), np.array(-np.pi / 2))
    yup = m.copy(body_pos=quat.rotate(to_y, m.body_pos), body_quat=quat.mul(to_y, m.body_quat))
    res = runner.invoke(app, ["convert", str(lafan_file(tmp_path / "y.csv", yup)), str(tmp_path / "o2"),
                              "--input-fps", "50"])
    assert res.exit_code == 2 and "Y-up" in res.output and "--up-axis y" in res.output
    assert_same(m, read(tmp_path / "y.csv", input_fps=50, up_axis="y"), tol=1e-9)


def test_npz_object_arrays_are_refused(tmp_path):
    m = known_motion()
    np.savez(tmp_path / "evil.npz", qpos=qpos_rows(m), fps=[50.0], extra=np.array([{"a": 1}], dtype=object))
    with pytest.raises(SourceError, match="object array"):
        read(tmp_path / "evil.npz")
    res = runner.invoke(app, ["convert", str(tmp_path / "evil.npz"), str(tmp_path / "o")])
    assert res.exit_code == 2 and "object array" in res.output and "Traceback" not in res.output


def test_phc_23_joints_warn_and_37_fail_clearly(tmp_path):
    m = known_motion()
    mj = il_to_mj_by_name(m.joint_pos)
    names23 = [n for n in MJ if n not in ("waist_roll", "waist_pitch", "left_wrist_pitch", "left_wrist_yaw",
                                          "right_wrist_pitch", "right_wrist_yaw")]
    dof23 = np.stack([mj[:, MJ.index(n)] for n in names23], axis=1)
    joblib.dump({"g1_23": phc_entry(m, dof=dof23)}, tmp_path / "p23.pkl")
    # smooth joints within every limit, no HumanoidVerse axes (pose_aa all zero): the data cannot
    # tell Unitree's g1_23dof from the HumanoidVerse 23 layout -> refused, naming the options
    res = runner.invoke(app, ["convert", str(tmp_path / "p23.pkl"), str(tmp_path / "o23")])
    assert res.exit_code == 1, res.output
    text = " ".join(res.output.split())
    assert "23 joint columns" in text and "--layout unitree-g1-23dof" in text and "--layout humanoidverse-23" in text
    res = runner.invoke(app, ["convert", str(tmp_path / "p23.pkl"), str(tmp_path / "o23"), "--force",
                              "--layout", "unitree-g1-23dof"])
    assert res.exit_code == 0, res.output
    assert "unitree-g1-23dof (--layout)" in res.output and "set to 0" in res.output
    got = load_motion(tmp_path / "o23" / "g1_23")
    for n in names23:
        assert np.allclose(got.joint_pos[:, IL.index(n)], m.joint_pos[:, IL.index(n)], atol=1e-6)
    for n in ("waist_roll", "left_wrist_yaw"):
        assert np.all(got.joint_pos[:, IL.index(n)] == 0)
    assert all(r.ok for r in motionref.validate(tmp_path / "o23"))

    dof37 = np.concatenate([mj, np.zeros((m.frames, 8))], axis=1)
    joblib.dump({"hands": phc_entry(m, dof=dof37)}, tmp_path / "p37.pkl")
    res = runner.invoke(app, ["convert", str(tmp_path / "p37.pkl"), str(tmp_path / "o37")])
    assert res.exit_code == 1
    text = " ".join(res.output.split())
    assert "found 37 joint columns" in text and "--joint-names FILE" in text
    assert "Traceback" not in res.output
    names = tmp_path / "names.txt"
    names.write_text("\n".join([f"{n}_joint" for n in MJ] + [f"hand_{i}" for i in range(8)]))
    res = runner.invoke(app, ["convert", str(tmp_path / "p37.pkl"), str(tmp_path / "o37b"), "--joint-names", str(names)])
    assert res.exit_code == 0, res.output
    assert np.allclose(load_motion(tmp_path / "o37b" / "hands").joint_pos, m.joint_pos, atol=1e-6)


# ---- folders, workers ------------------------------------------------------------------------------
def _clip_folder(root: Path, count: int, bad: tuple[int, ...] = ()) -> Path:
    root.mkdir()
    for i in range(count):
        rp, rq, jp = root_and_joints(40, 30.0, seed=i)
        src = motion_from_root_and_joints("s", rp, rq, jp, 30.0, [0])
        path = lafan_file(root / f"clip_{i:03d}.csv", src)
        if i in bad:
            path.write_text("1,2,3\nnot,a,number\n")
    return root


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_folder_with_jobs_matches_serial_and_survives_a_bad_input(tmp_path):
    src = _clip_folder(tmp_path / "clips", 6, bad=(2,))
    serial = runner.invoke(app, ["convert", str(src), str(tmp_path / "serial")])
    assert serial.exit_code == 1
    assert "clip_002.csv" in serial.output and "1 failed" in serial.output
    parallel = runner.invoke(app, ["convert", str(src), str(tmp_path / "par"), "--jobs", "2"])
    assert parallel.exit_code == 1, parallel.output
    assert _tree(tmp_path / "serial") == _tree(tmp_path / "par")
    assert len(motionref.discover_motions(tmp_path / "par")) == 5
    manifest = (tmp_path / "par" / "manifest.csv").read_text().splitlines()
    assert manifest[0] == "name,source,frames,duration,status,note,key"  # key: last, for older readers
    assert sum(",converted," in line for line in manifest) == 5
    assert any(line.startswith("clip_002,clip_002.csv,,,failed,") for line in manifest)


def test_ray_executor_matches_serial(tmp_path):
    pytest.importorskip("ray")
    src = _clip_folder(tmp_path / "clips", 4)
    serial = runner.invoke(app, ["convert", str(src), str(tmp_path / "serial")])
    assert serial.exit_code == 0, serial.output
    res = runner.invoke(app, ["convert", str(src), str(tmp_path / "ray"), "--executor", "ray", "--jobs", "2"])
    assert res.exit_code == 0, res.output
    assert _tree(tmp_path / "serial") == _tree(tmp_path / "ray")


def test_bad_options_are_usage_errors(tmp_path):
    path = lafan_file(tmp_path / "a.csv", known_motion())
    for args, message in ((["--from", "nope"], "unknown --from"), (["--bodies", "4,0"], "start with 0"),
                          (["--bodies", "banana"], "unknown body set"), (["--executor", "spark"], "unknown --executor"),
                          (["--up-axis", "x"], "--up-axis"), (["--resume", "--force"], "--resume")):
        res = runner.invoke(app, ["convert", str(path), str(tmp_path / "o"), *args])
        assert res.exit_code == 2, (args, res.output)
        assert message in res.output and "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


def test_single_sonic_pickle_still_uses_the_upstream_converter(tmp_path):
    write_sonic_pickle([known_motion(name="a")], tmp_path / "s.pkl")
    res = runner.invoke(app, ["convert", str(tmp_path / "s.pkl"), str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert sorted(os.listdir(tmp_path / "o")) == ["a", "motion_summary.txt"]


@pytest.mark.parametrize("fmt", ["gmr-pkl", "phc-pkl", "qpos", "beyondmimic-npz"])
def test_file_fps_is_used_for_resampling(tmp_path, fmt):
    rp, rq, jp = root_and_joints(61, 30.0)  # 2 s at 30 Hz
    src = motion_from_root_and_joints("s", rp, rq, jp, 30.0, g1.BODY_SETS["all"])
    path = tmp_path / "f"
    if fmt == "gmr-pkl":
        path = gmr_file(tmp_path / "f.pkl", src, fps=30.0)
    elif fmt == "phc-pkl":
        path = tmp_path / "f.pkl"
        joblib.dump({"f": phc_entry(src, fps=30)}, path)
    elif fmt == "qpos":
        path = tmp_path / "f.npz"
        np.savez(path, qpos=qpos_rows(src), fps=np.array([30.0]))
    else:
        path = beyondmimic_file(tmp_path / "f.npz", src, fps=30)
    got = registry.read_file(path).motions[0]
    assert got.frames == 101
    rp50, rq50, jp50 = root_and_joints(101, 50.0)
    assert np.max(np.abs(got.joint_pos - jp50)) < 2e-3
    assert np.max(np.abs(got.body_pos[:, 0] - rp50)) < 1e-3
    expected = motion_from_root_and_joints("e", rp50, rq50, jp50, 50.0)
    assert np.max(np.abs(got.body_pos - expected.body_pos)) < 5e-3
