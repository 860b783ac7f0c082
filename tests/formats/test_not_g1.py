"""Files of another robot are refused as "not a Unitree G1 motion", with the evidence, once per
file and with nothing written — never converted, never with advice to name the columns."""

from __future__ import annotations

from pathlib import Path

import joblib
import numpy as np
from typer.testing import CliRunner

from motionref.cli import app
from tests.conftest import shared_path

runner = CliRunner()


def convert(src: Path, out: Path, code: int) -> str:
    res = runner.invoke(app, ["convert", str(src), str(out)])
    assert res.exit_code == code, res.output
    return " ".join(res.output.split())


def _written(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.is_dir()] if out.exists() else []


def test_an_h2_csv_with_the_g1_column_count_is_refused(tmp_path):
    # a Unitree H2 CSV: the 36 columns of a G1 LAFAN CSV, pelvis at ~0.99 m, joints of another body
    real = np.loadtxt(shared_path("fixtures", "real", "lafan-csv", "walk1_subject1_shortened.csv"), delimiter=",")
    rng = np.random.default_rng(7)
    rows = real.copy()
    rows[:, 2] += 0.99 - np.median(real[:, 2])
    rows[:, 7:] = rng.uniform(-2.8, 2.8, size=(len(rows), 29))
    src = tmp_path / "h2_walk.csv"
    np.savetxt(src, rows, delimiter=",", fmt="%.6f")
    text = convert(src, tmp_path / "out", code=2)
    assert "not a Unitree G1 motion" in text and "fit no G1 layout" in text
    assert "as mujoco-29" in text and "as isaaclab-29" in text
    assert "pelvis stands at 0.99 m" in text and "H2" in text
    assert "--joint-names" not in text
    assert _written(tmp_path / "out") == []


def test_the_same_clip_as_a_g1_still_converts(tmp_path):
    real = shared_path("fixtures", "real", "lafan-csv", "walk1_subject1_shortened.csv")
    text = convert(real, tmp_path / "out", code=0)
    assert "not a Unitree G1" not in text


def test_an_h1_pickle_is_refused_once_naming_the_robot(tmp_path):
    frames = 40
    entry = {"root_trans_offset": np.tile([0.0, 0.0, 1.0], (frames, 1)),
             "root_rot": np.tile([0.0, 0.0, 0.0, 1.0], (frames, 1)),
             "dof": np.zeros((frames, 19)), "pose_aa": np.zeros((frames, 21, 3)), "fps": 30}
    src = tmp_path / "h1_motions.pkl"
    joblib.dump({f"clip_{i}": dict(entry) for i in range(29)}, src)
    res = runner.invoke(app, ["convert", str(src), str(tmp_path / "out")])
    assert res.exit_code != 0, res.output
    text = " ".join(res.output.split())
    assert text.count("not a Unitree G1 motion") == 1
    assert "Unitree H1" in text and "19 joint columns" in text
    assert "--joint-names" not in text
    assert _written(tmp_path / "out") == []


# ---- the standing pelvis height: joints that fit the G1 under a pelvis a G1 cannot reach -----------
def _rows(motion, dz=None, scale=1.0) -> np.ndarray:
    from motionref import quat
    from motionref.robot import g1

    pos = motion.root_pos.copy()
    pos[:, 2] *= scale
    if dz is not None:
        pos[:, 2] += dz
    return np.concatenate([pos, quat.to_xyzw(motion.root_quat), g1.isaaclab_to_mujoco(motion.joint_pos)], axis=1)


def _demo(name: str):
    from motionref.demo import demo_dataset
    from motionref.io import load_motion

    return load_motion(demo_dataset() / name)


def _convert_rows(tmp_path: Path, name: str, rows: np.ndarray, code: int) -> str:
    src = tmp_path / f"{name}_50hz.csv"
    np.savetxt(src, rows, delimiter=",", fmt="%.6f")
    res = runner.invoke(app, ["convert", str(src), str(tmp_path / name), "--from", "lafan-csv"])
    assert res.exit_code == code, res.output
    return " ".join(res.output.split())


def test_g1_joints_under_an_h2_pelvis_are_refused(tmp_path):
    # a G1 walk and a G1 squat with the pelvis raised the way an H2 stands (0.99 m vs ~0.79 m)
    real = np.loadtxt(shared_path("fixtures", "real", "lafan-csv", "walk1_subject1_shortened.csv"), delimiter=",")
    walk = real.copy()
    walk[:, 2] *= 0.99 / np.median(real[:, 2])
    for name, rows in (("h2_walk", walk), ("h2_squat", _rows(_demo("demo_squat"), scale=0.99 / 0.79))):
        text = _convert_rows(tmp_path, name, rows, code=2)
        assert "not a Unitree G1 motion" in text and "joint values fit the G1" in text, text
        assert "FK, pelvis to sole" in text and "Unitree H2" in text and "--joint-names" not in text
        assert _written(tmp_path / name) == []


def test_g1_clips_that_jump_climb_crouch_or_lie_still_convert(tmp_path):
    t = np.arange(200) / 50.0
    stand, squat = _demo("demo_stand"), _demo("demo_squat")
    jump = np.where((t % 1.0) < 0.4, 0.45 * np.sin(np.pi * (t % 1.0) / 0.4), 0.0)  # airborne 40% of the time
    box = np.where(t > 1.0, 0.3, 0.0)  # steps onto a 30 cm box
    cases = {
        "jumping": _rows(stand.copy(joint_pos=np.tile(stand.joint_pos[:1], (200, 1)),
                                    body_pos=np.tile(stand.body_pos[:1], (200, 1, 1)),
                                    body_quat=np.tile(stand.body_quat[:1], (200, 1, 1))), dz=jump),
        "on_a_box": _rows(squat, dz=box),
        "squat_on_a_raised_floor": _rows(squat, dz=0.2),  # the gap stays, whatever the legs do
        "crouching": _rows(squat),
    }
    lying = _rows(stand)
    from motionref import quat as q

    lying[:, 2] = 0.12
    lying[:, 3:7] = q.to_xyzw(np.tile(q.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2), (len(lying), 1)))
    cases["lying_down"] = lying
    for name, rows in cases.items():
        text = _convert_rows(tmp_path, name, rows, code=0)
        assert "not a Unitree G1" not in text, (name, text)


def test_no_real_g1_file_is_refused_for_its_height():
    from motionref.formats.evidence import check_standing_height
    from motionref.io import load_motion
    from motionref.io.folder import discover_motions

    corpus = shared_path("fixtures", "validation_corpus", "cases")
    checked = 0
    for folder in discover_motions(corpus):
        try:
            m = load_motion(folder)
        except Exception:  # the corpus holds broken motions on purpose
            continue
        if m.root_pos is None or m.joint_pos is None or m.joint_pos.shape[1] != 29 \
                or not np.all(np.isfinite(m.root_pos)) or not np.all(np.isfinite(m.joint_pos)) \
                or not np.all(np.isfinite(m.root_quat)) or np.any(np.linalg.norm(m.root_quat, axis=1) < 0.5):
            continue
        check_standing_height(m.root_pos, m.root_quat, m.joint_pos, folder.name)
        checked += 1
    assert checked >= 5
