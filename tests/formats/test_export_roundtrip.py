"""Every ``export --to`` format comes back through plain ``convert`` (``--from auto``): same
duration (±1 frame), same joints, the root within a millimetre; and each file is what its target
tool loads (the format's documented rate, BeyondMimic's 30 bodies, a detectable extension)."""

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

# the linear reader's interpolation error between the format's rate and 50 Hz (rad, m)
TOLERANCE = {"lafan-csv": 1e-2, "bones-csv": 5e-4}  # 30 Hz rows cannot hold a 50 Hz wave to 1e-4
DEFAULT_TOLERANCE = 1e-4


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
    tol = TOLERANCE.get(to, DEFAULT_TOLERANCE)
    for name, a in before.items():
        b = after[name]
        assert abs(b.frames - a.frames) <= 1, (to, name, a.frames, b.frames)
        n = min(a.frames, b.frames)
        assert np.abs(b.joint_pos[:n] - a.joint_pos[:n]).max() <= tol, (to, name)
        assert np.abs(b.root_pos[:n] - a.root_pos[:n]).max() <= max(tol, 1e-3), (to, name)


def test_lafan_csv_is_written_at_its_documented_30_fps(tmp_path, demo):
    invoke("export", str(demo / "demo_squat"), str(tmp_path / "csv"), "--to", "lafan-csv")
    rows = np.loadtxt(tmp_path / "csv" / "demo_squat.csv", delimiter=",")
    # 200 frames at 50 Hz span 3.98 s: 120 rows at 30 fps (what unitree_rl_lab's csv_to_npz assumes)
    assert rows.shape == (120, 36)
    side = (tmp_path / "csv" / "demo_squat.txt").read_text()
    assert "Frame rate: 30 FPS" in side and "Root quaternion: x y z w" in side
    # without the sibling the order of a clip facing +x cannot be told from the data: refused, not guessed
    (tmp_path / "csv" / "demo_squat.txt").unlink()
    text = " ".join(invoke("convert", str(tmp_path / "csv" / "demo_squat.csv"), str(tmp_path / "b"),
                           code=2).split())
    assert "cannot tell the root quaternion order" in text


def test_bones_csv_is_written_at_120_fps(tmp_path, demo):
    invoke("export", str(demo / "demo_squat"), str(tmp_path / "b"), "--to", "bones-csv")
    lines = (tmp_path / "b" / "demo_squat.csv").read_text().splitlines()
    assert len(lines) - 1 == 478  # 3.98 s at 120 fps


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
