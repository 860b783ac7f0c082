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
