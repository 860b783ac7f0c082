"""Frame-rate evidence before the default: the file, a same-stem sibling (same folder or a
sibling folder of the parent), a dataset card in the folder or up to three parents stating
exactly one rate, the name, then the format's default — each printed with its source."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from motionref.cli import app
from motionref.formats.evidence import frame_rate_from_card, frame_rate_from_sibling, rates_stated
from motionref.io import load_dataset
from tests.conftest import shared_path

runner = CliRunner()
REAL = ("fixtures", "real", "lafan-csv", "walk1_subject1_shortened.csv")


def convert(src: Path, out: Path, code: int = 0) -> str:
    res = runner.invoke(app, ["convert", str(src), str(out)])
    assert res.exit_code == code, res.output
    return " ".join(res.output.split())


def _clip(dst: Path) -> tuple[Path, int]:
    src = shared_path(*REAL)
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(src, dst)
    return dst, np.loadtxt(dst, delimiter=",").shape[0]


def _frames(out: Path) -> int:
    (motion,) = load_dataset(out)
    return motion.frames


def _at(rows: int, fps: float) -> int:
    return int(np.floor((rows - 1) / fps * 50 + 1e-9)) + 1


def test_a_dataset_card_two_folders_up_states_60_fps(tmp_path):
    csv, rows = _clip(tmp_path / "ds" / "retarget" / "g1" / "walk.csv")
    (tmp_path / "ds" / "DATASET_CARD.md").write_text("# G1 walks\n\n- Robot: Unitree G1\n- Frame rate: 60 FPS\n")
    text = convert(csv, tmp_path / "out")
    assert "fps 60 (stated by the dataset card ../../DATASET_CARD.md" in text
    assert _frames(tmp_path / "out") == _at(rows, 60.0)


def test_a_card_stating_two_rates_is_no_evidence(tmp_path):
    csv, rows = _clip(tmp_path / "ds" / "g1" / "walk.csv")
    (tmp_path / "ds" / "README.md").write_text("Recorded at 120 fps, retargeted at 30 fps.\n")
    text = convert(csv, tmp_path / "out")
    assert "fps 30 (assumed: the format's default" in text
    assert _frames(tmp_path / "out") == _at(rows, 30.0)


def test_a_same_stem_npz_in_a_sibling_folder_states_the_rate(tmp_path):
    csv, rows = _clip(tmp_path / "ds" / "retarget" / "walk.csv")
    (tmp_path / "ds" / "training").mkdir()
    # two views of one dataset: the folders share their clips' names
    (tmp_path / "ds" / "retarget" / "run.csv").write_text("0\n")
    np.savez(tmp_path / "ds" / "training" / "run.npz", fps=np.array([50]))
    lone = tmp_path / "other" / "walk.csv"
    _clip(lone)
    (tmp_path / "elsewhere").mkdir()
    np.savez(tmp_path / "elsewhere" / "walk.npz", fps=np.array([50]), joint_pos=np.zeros((_at(rows, 60.0), 29)))
    assert frame_rate_from_sibling(lone, rows) is None  # one same-named file in an unrelated folder
    # the training copy: the same clip resampled to 50 Hz, so its duration tells the CSV's 60 fps
    count = _at(rows, 60.0)
    np.savez(tmp_path / "ds" / "training" / "walk.npz", fps=np.array([50]), joint_pos=np.zeros((count, 29)))
    text = convert(csv, tmp_path / "out")
    assert f"fps 60 (stated by the same-stem sibling training/walk.npz (its {count} frames at 50 fps span" in text
    assert _frames(tmp_path / "out") == _at(rows, 60.0)
    # an npz of another clip (its duration fits no rate) is no evidence
    np.savez(tmp_path / "ds" / "training" / "walk.npz", fps=np.array([50]), joint_pos=np.zeros((count + 7, 29)))
    assert "assumed: the format's default" in convert(csv, tmp_path / "out2")


def test_a_sibling_beats_a_card_and_a_card_beats_the_name(tmp_path):
    csv, _ = _clip(tmp_path / "ds" / "walk_30fps.csv")
    (tmp_path / "ds" / "README.md").write_text("Frame rate: 60 FPS\n")
    assert frame_rate_from_card(csv) == (60.0, "dataset card README.md")
    text = convert(csv, tmp_path / "out")
    assert "fps 60 (stated by the dataset card README.md" in text and "--input-fps 30" in text
    (tmp_path / "ds" / "walk_30fps.txt").write_text("fps: 120\n")
    assert frame_rate_from_sibling(csv) == (120.0, "same-stem sibling walk_30fps.txt")


def test_rate_statements():
    assert rates_stated("Frame rate: 60 FPS") == {60.0}
    assert rates_stated("**Frame rate**: 50") == {50.0}
    assert rates_stated("fps=30.0; 29 joints, version 2.0") == {30.0}
    assert rates_stated("30 fps and 60 fps") == {30.0, 60.0}
