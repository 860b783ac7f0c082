"""Every ``export --to`` format comes back through plain ``convert`` (``--from auto``): same
duration (±1 frame), same joints (1e-4 rad), the root within 1e-4 m; and each file is what its
target tool loads (a rate the reader finds, ``--fps`` for a loader's assumed rate, BeyondMimic's
30 bodies, a detectable extension)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from motionref import formats
from motionref.cli import app
from motionref.demo import demo_dataset
from motionref.io import load_dataset
from motionref.robot import g1

runner = CliRunner()

TOLERANCE = 1e-4  # rad and m, every format (the saved motion folders hold 6 decimals)


def invoke(*args: str, code: int = 0) -> str:
    res = runner.invoke(app, list(args))
    assert res.exit_code == code, res.output
    return res.output


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("demo") / "motionref_demo"
    shutil.copytree(demo_dataset(), path)
    return path


def _sample(motion, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    times = np.arange(motion.frames) / motion.fps
    return np.stack([np.interp(t, times, values[:, j]) for j in range(values.shape[1])], axis=1)


@pytest.mark.parametrize("to", formats.writable())
def test_every_export_reads_back_with_plain_convert(tmp_path, demo, to):
    fmt = formats.get(to)
    out = tmp_path / ("all" if fmt.bundle else "files")  # a bundle named without its extension
    invoke("export", str(demo), str(out), "--to", to)
    written = out.with_name(out.name + fmt.write_extension) if fmt.bundle else out
    assert written.is_file() if fmt.bundle else written.is_dir()
    invoke("convert", str(written), str(tmp_path / "back"))
    before = {m.name: m for m in load_dataset(demo)}
    after = {m.name: m for m in load_dataset(tmp_path / "back")}
    assert set(after) == set(before)
    for name, a in before.items():
        b = after[name]
        assert abs(b.frames - a.frames) <= 1, (to, name, a.frames, b.frames)
        n = min(a.frames, b.frames)
        assert np.abs(b.joint_pos[:n] - a.joint_pos[:n]).max() <= TOLERANCE, (to, name)
        assert np.abs(b.root_pos[:n] - a.root_pos[:n]).max() <= TOLERANCE, (to, name)


def test_lafan_csv_keeps_the_motion_rate_and_states_it(tmp_path, demo):
    res = runner.invoke(app, ["export", str(demo / "demo_squat"), str(tmp_path / "csv"), "--to", "lafan-csv"])
    assert res.exit_code == 0, res.output
    said = " ".join(res.output.split())
    assert "rows at the motion's own 50 fps" in said and "--fps 30" in said  # the decision, printed
    rows = np.loadtxt(tmp_path / "csv" / "demo_squat.csv", delimiter=",")
    assert rows.shape == (200, 36)  # one row per frame: nothing resampled, nothing lost
    side = (tmp_path / "csv" / "demo_squat.txt").read_text()
    assert "Frame rate: 50 FPS" in side and "Root quaternion: x y z w" in side
    # --fps 30: the rate unitree_rl_lab's csv_to_npz assumes; 200 frames at 50 Hz span 3.98 s = 120 rows
    invoke("export", str(demo / "demo_squat"), str(tmp_path / "csv30"), "--to", "lafan-csv", "--fps", "30")
    assert np.loadtxt(tmp_path / "csv30" / "demo_squat.csv", delimiter=",").shape == (120, 36)
    assert "Frame rate: 30 FPS" in (tmp_path / "csv30" / "demo_squat.txt").read_text()
    invoke("convert", str(tmp_path / "csv30"), str(tmp_path / "back30"))
    assert next(m for m in load_dataset(tmp_path / "back30")).frames == 199  # 3.98 s again, at 50 Hz
    # without the sibling the order of a clip facing +x cannot be told from the data: refused, not guessed
    (tmp_path / "csv" / "demo_squat.txt").unlink()
    text = " ".join(invoke("convert", str(tmp_path / "csv" / "demo_squat.csv"), str(tmp_path / "b"),
                           code=2).split())
    assert "cannot tell the root quaternion order" in text


def test_bones_csv_fps_option_writes_the_loaders_120_fps(tmp_path, demo):
    invoke("export", str(demo / "demo_squat"), str(tmp_path / "b"), "--to", "bones-csv", "--fps", "120")
    lines = (tmp_path / "b" / "demo_squat.csv").read_text().splitlines()
    assert len(lines) - 1 == 478  # 3.98 s at 120 fps
    assert "Frame rate: 120 FPS" in (tmp_path / "b" / "demo_squat.txt").read_text()


def test_fps_is_refused_for_formats_that_store_their_rate(tmp_path, demo):
    text = " ".join(invoke("export", str(demo), str(tmp_path / "o"), "--to", "sonic-pkl", "--fps", "30",
                           code=2).split())
    assert "--fps" in text and "stores the motion's rate" in text and not (tmp_path / "o.pkl").exists()
    text = " ".join(invoke("export", str(demo), str(tmp_path / "o"), "--to", "lafan-csv", "--fps", "0",
                           code=2).split())
    assert "between 1 and 1000" in text and not (tmp_path / "o").exists()


def test_beyondmimic_npz_holds_all_30_bodies_by_fk_and_fps(tmp_path, demo):
    invoke("export", str(demo / "demo_wave"), str(tmp_path / "n"), "--to", "beyondmimic-npz")
    data = np.load(tmp_path / "n" / "demo_wave.npz")
    assert "body_indexes" not in data.files
    assert float(np.asarray(data["fps"]).ravel()[0]) == 50.0
    frames = data["joint_pos"].shape[0]
    for key in ("body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w"):
        assert data[key].shape[:2] == (frames, g1.NUM_BODIES), key
    # the 14 tracking bodies the motion stores sit where FK puts them
    motion = next(m for m in load_dataset(demo) if m.name == "demo_wave")
    cols = list(motion.body_indexes)
    assert np.abs(data["body_pos_w"][:, cols] - motion.body_pos).max() < 1e-4


def test_a_bundle_output_without_extension_gets_it(tmp_path, demo):
    text = " ".join(invoke("export", str(demo), str(tmp_path / "OUT"), "--to", "sonic-pkl").split())
    assert (tmp_path / "OUT.pkl").is_file() and not (tmp_path / "OUT").exists()
    assert "OUT.pkl" in text
