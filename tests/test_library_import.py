"""Library importers (issue 10): BONES CSV, motion_lib pickles, npz joint-order detection,
``--resume`` and ``manifest.csv``. Inputs are generated here from motions with known answers."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import joblib
import numpy as np
import pytest
from typer.testing import CliRunner

import motionref
from motionref import formats as registry
from motionref.cli import app
from motionref.formats.common import ImportOptions, SourceError
from motionref.io import load_motion
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints
from tests.formats.test_importers import (
    IL,
    MJ,
    assert_same,
    il_to_mj_by_name,
    known_motion,
    lafan_file,
    phc_entry,
    root_and_joints,
)

runner = CliRunner()
BONES_ROOT = ["Frame", "root_translateX", "root_translateY", "root_translateZ",
              "root_rotateX", "root_rotateY", "root_rotateZ"]


def bones_file(path: Path, root_pos_m: np.ndarray, root_quat_wxyz: np.ndarray, joints_il: np.ndarray,
               euler: str = "xyz") -> Path:
    """A BONES CSV: cm, degrees, root Euler angles from SciPy (``euler`` sequence)."""
    rotation = pytest.importorskip("scipy.spatial.transform").Rotation
    angles = rotation.from_quat(root_quat_wxyz[:, [1, 2, 3, 0]]).as_euler(euler, degrees=True)
    joints_deg = np.rad2deg(il_to_mj_by_name(joints_il))
    frames = root_pos_m.shape[0]
    rows = np.concatenate([np.arange(frames)[:, None], root_pos_m * 100.0, angles, joints_deg], axis=1)
    header = ", ".join(BONES_ROOT + [f"{n}_joint_dof" for n in MJ])
    np.savetxt(path, rows, delimiter=", ", fmt="%.15g", header=header, comments="")
    return path


def read(path: Path, fmt: str = "auto", **options):
    result = registry.read_file(path, fmt, ImportOptions(**options))
    assert len(result.motions) == 1
    return result, result.motions[0]


# ---- BONES CSV ---------------------------------------------------------------------------------------
def test_bones_units_euler_and_order(tmp_path):
    m = known_motion()
    result, got = read(bones_file(tmp_path / "a.csv", m.root_pos, m.root_quat, m.joint_pos), input_fps=50)
    assert result.format == "bones-csv" and "format bones-csv (detected" in result.notes[0]
    assert_same(m, got, tol=1e-9)


def test_bones_intrinsic_euler_would_not_match(tmp_path):
    m = known_motion()
    _, got = read(bones_file(tmp_path / "a.csv", m.root_pos, m.root_quat, m.joint_pos, euler="XYZ"), input_fps=50)
    assert np.max(np.abs(got.body_pos[:, 1:] - m.body_pos[:, 1:])) > 0.01


def test_bones_own_euler_matches_scipy():
    rotation = pytest.importorskip("scipy.spatial.transform").Rotation
    from motionref.formats.bones_csv import euler_xyz_to_quat, quat_to_euler_xyz

    angles = np.random.default_rng(0).uniform(-np.pi, np.pi, (200, 3)) * [1, 0.45, 1]
    mine = euler_xyz_to_quat(angles)
    ref = rotation.from_euler("xyz", angles).as_quat()[:, [3, 0, 1, 2]]
    assert np.allclose(np.abs(np.sum(mine * ref, axis=1)), 1.0, atol=1e-12)
    assert np.allclose(quat_to_euler_xyz(mine), angles, atol=1e-9)


def test_bones_120fps_is_resampled_with_known_answers(tmp_path):
    frames = 361  # 3 s at 120 fps
    rp, rq, jp = root_and_joints(frames, 120.0)
    result, got = read(bones_file(tmp_path / "a.csv", rp, rq, jp))  # default 120 fps
    assert any("fps 120" in n for n in result.notes)
    assert got.frames == 151
    rp50, rq50, jp50 = root_and_joints(151, 50.0)
    assert np.max(np.abs(got.joint_pos - jp50)) < 2e-4
    assert np.max(np.abs(got.body_pos[:, 0] - rp50)) < 1e-4
    dots = np.abs(np.sum(got.body_quat[:, 0] * rq50, axis=1))
    assert np.min(dots) > 1 - 1e-8
    expected = motion_from_root_and_joints("e", rp50, rq50, jp50, 50.0)
    assert np.max(np.abs(got.body_pos - expected.body_pos)) < 1e-3


def test_bones_folder_tree(tmp_path):
    src = tmp_path / "bones"
    for i, sub in enumerate(("walks/slow", "walks", "runs")):
        (src / sub).mkdir(parents=True, exist_ok=True)
        rp, rq, jp = root_and_joints(241, 120.0, seed=i)
        bones_file(src / sub / f"clip{i}.csv", rp, rq, jp)
    res = runner.invoke(app, ["convert", str(src), str(tmp_path / "out"), "--jobs", "2"])
    assert res.exit_code == 0, res.output
    assert "3 bones-csv" in res.output
    names = [p.name for p in motionref.discover_motions(tmp_path / "out")]
    assert names == ["runs__clip2", "walks__clip1", "walks__slow__clip0"]
    assert all(r.ok for r in motionref.validate(tmp_path / "out"))


# ---- npz joint / body order detection ------------------------------------------------------------
MJ_BODY_COLUMNS = [0] + [IL.index(n) + 1 for n in MJ]  # IsaacLab body of each mjlab column, by name


def mjlab_file(path: Path, m) -> Path:
    def bodies(a):
        return a[:, MJ_BODY_COLUMNS]

    np.savez(path, fps=[50.0], joint_pos=il_to_mj_by_name(m.joint_pos), joint_vel=il_to_mj_by_name(m.joint_vel),
             body_pos_w=bodies(m.body_pos), body_quat_w=bodies(m.body_quat),
             body_lin_vel_w=bodies(m.body_lin_vel), body_ang_vel_w=bodies(m.body_ang_vel))
    return path


def test_mjlab_npz_is_detected_as_mujoco_order(tmp_path):
    full = known_motion(bodies=g1.BODY_SETS["all"])
    result, got = read(mjlab_file(tmp_path / "mj.npz", full))
    assert any(n.startswith("joint order mujoco (") and "vs 1" in n for n in result.notes), result.notes
    assert_same(known_motion(), got)
    res = runner.invoke(app, ["convert", str(tmp_path / "mj.npz"), str(tmp_path / "o")])
    assert res.exit_code == 0 and "joint order mujoco" in " ".join(res.output.split())


def test_isaaclab_npz_is_detected_as_isaaclab(tmp_path):
    full = known_motion(bodies=g1.BODY_SETS["all"])
    from tests.formats.test_importers import beyondmimic_file

    result, got = read(beyondmimic_file(tmp_path / "il.npz", full))
    assert any(n.startswith("joint order isaaclab (") and "vs 1" in n for n in result.notes), result.notes
    assert_same(known_motion(), got)


def test_mismatching_npz_is_refused_with_both_residuals(tmp_path):
    full = known_motion(bodies=g1.BODY_SETS["all"])
    from tests.formats.test_importers import beyondmimic_file

    moved = full.copy(body_pos=full.body_pos + 0.02 * (np.arange(30) > 0)[None, :, None])
    path = beyondmimic_file(tmp_path / "bad.npz", moved)
    with pytest.raises(SourceError) as info:
        read(path)
    text = str(info.value)
    assert "IsaacLab order" in text and "MuJoCo order" in text and "mm" in text and "--joint-order" in text
    res = runner.invoke(app, ["convert", str(path), str(tmp_path / "o")])
    assert res.exit_code == 2 and "IsaacLab order 34.64 mm" in " ".join(res.output.split())
    assert "Traceback" not in res.output
    forced, got = read(path, joint_order="isaaclab")
    assert forced.warnings and np.allclose(got.joint_pos, full.joint_pos)


def test_joint_order_override(tmp_path):
    full = known_motion(bodies=g1.BODY_SETS["all"])
    result, got = read(mjlab_file(tmp_path / "mj.npz", full), joint_order="mujoco")
    assert "joint order: mujoco (--joint-order)" in result.notes
    assert_same(known_motion(), got)


# ---- motion_lib ------------------------------------------------------------------------------------
def test_motion_lib_placeholder_smpl_joints_are_not_written(tmp_path):
    a, b = known_motion(name="a"), known_motion(seed=1, name="b")
    smpl = np.random.default_rng(2).normal(size=(b.frames, 24, 3)) * 0.1 + [0, 0, 0.9]
    lib = {"robot_only": phc_entry(a, smpl=np.zeros((a.frames, 24, 3))), "with_smpl": phc_entry(b, smpl=smpl)}
    joblib.dump(lib, tmp_path / "motion_lib.pkl")
    res = runner.invoke(app, ["convert", str(tmp_path / "motion_lib.pkl"), str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "motion-lib" in text and "placeholders" in text
    assert not (tmp_path / "out" / "robot_only" / "smpl_joint.csv").exists()
    assert (tmp_path / "out" / "with_smpl" / "smpl_joint.csv").exists()
    reports = motionref.validate(tmp_path / "out")
    assert [r.name for r in reports] == ["robot_only", "with_smpl"]
    assert all(r.ok and not r.errors for r in reports)
    assert_same(a, load_motion(tmp_path / "out" / "robot_only"), tol=1e-5,
                fields=("joint_pos", "body_pos", "body_quat"))
    res = runner.invoke(app, ["convert", str(tmp_path / "motion_lib.pkl"), str(tmp_path / "o2"), "--from", "motion-lib"])
    assert res.exit_code == 0, res.output


# ---- resume and manifest ---------------------------------------------------------------------------------
def _clips(root: Path, count: int, frames: int = 300) -> Path:
    root.mkdir()
    rp, rq, jp = root_and_joints(frames, 30.0)
    src = motion_from_root_and_joints("s", rp, rq, jp, 30.0, [0])
    for i in range(count):
        lafan_file(root / f"clip_{i:03d}.csv", src.copy(body_pos=src.body_pos + [i * 0.01, 0, 0]))
    return root


def _manifest(out: Path) -> list[dict[str, str]]:
    with open(out / "manifest.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _tree(root: Path, skip: tuple[str, ...] = ()) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name not in skip}


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_resume_after_kill(tmp_path, jobs):
    count = 60  # the kill lands after 20; the rest resumes (five-kill resumes: tests/cli/test_faults.py)
    src = _clips(tmp_path / "clips", count, frames=90)  # 2.97 s at 30 fps
    frames = (90 - 1) * 50 // 30 + 1  # at 50 Hz: (N - 1) / fps seconds
    out = tmp_path / "out"
    # synthetic clips do not say their quaternion order: --from settles it (auto refuses them)
    cmd = [sys.executable, "-m", "motionref", "convert", str(src), str(out), "--jobs", jobs, "--from", "lafan-csv"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            if out.is_dir() and sum(1 for p in out.iterdir() if not p.name.startswith(".")) >= 20:
                break
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done_before = len(motionref.discover_motions(out))
    assert 0 < done_before < count, f"the kill did not land mid-way ({done_before} of {count})"
    assert not (out / "manifest.csv").exists()

    again = subprocess.run(cmd, capture_output=True, text=True)  # without --resume: refuses
    assert again.returncode == 2 and "--resume" in again.stderr
    res = subprocess.run([*cmd, "--resume"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "kept" in res.stderr
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary folders left
    rows = _manifest(out)
    names = [r["name"] for r in rows]
    assert names == [f"clip_{i:03d}" for i in range(count)]  # all, once, sorted
    assert {r["status"] for r in rows} == {"converted"}  # kept motions too: as one uninterrupted run lists them
    assert all(r["frames"] == str(frames) and r["duration"] == f"{frames / 50:.2f}" for r in rows)
    fresh = tmp_path / "fresh"
    assert runner.invoke(app, ["convert", str(src), str(fresh), "--from", "lafan-csv"]).exit_code == 0
    assert _tree(out) == _tree(fresh)  # manifest included (issue 23)
    summary = (out / "motion_summary.txt").read_text()
    assert f"Total motion sequences: {count}" in summary and f"Timesteps: {frames}" in summary


def test_resume_with_nothing_left(tmp_path):
    src = _clips(tmp_path / "clips", 3)
    out = tmp_path / "out"
    assert runner.invoke(app, ["convert", str(src), str(out), "--from", "lafan-csv"]).exit_code == 0
    res = runner.invoke(app, ["convert", str(src), str(out), "--resume", "--from", "lafan-csv"])
    assert res.exit_code == 0, res.output
    assert "wrote 0 motion(s)" in res.output and "kept 3" in res.output
    assert [r["status"] for r in _manifest(out)] == ["converted"] * 3


def test_resume_of_a_many_motion_pickle_builds_only_the_missing(tmp_path, monkeypatch):
    import shutil

    lib = {f"m{i}": phc_entry(known_motion(seed=i)) for i in range(3)}
    joblib.dump(lib, tmp_path / "lib.pkl")
    out = tmp_path / "out"
    assert runner.invoke(app, ["convert", str(tmp_path / "lib.pkl"), str(out)]).exit_code == 0
    shutil.rmtree(out / "m1")
    built = []
    import motionref.formats.phc_pkl as phc

    real = phc._entry_motion
    monkeypatch.setattr(phc, "_entry_motion", lambda name, *a: built.append(name) or real(name, *a))
    res = runner.invoke(app, ["convert", str(tmp_path / "lib.pkl"), str(out), "--resume"])
    assert res.exit_code == 0, res.output
    assert built == ["m1"]
    assert [(r["name"], r["status"]) for r in _manifest(out)] == [("m0", "converted"), ("m1", "converted"),
                                                                    ("m2", "converted")]
