"""``motionref simulate`` and ``motionref play --sim`` from the command line."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from motionref.cli import app
from motionref.io import save_motion
from motionref.runtime.session import SessionRow, write_session
from motionref.validate import validate
from tests.sim.test_sim import hip_swing_motion, wave_motion

runner = CliRunner()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim_ds")
    save_motion(wave_motion(2.0), root / "wave", precision=9)
    save_motion(hip_swing_motion(1.0), root / "hip_swing", precision=9)
    return root


def test_simulate_json_reports_each_motion_and_exits_1_on_findings(dataset, tmp_path):
    report = tmp_path / "r.html"
    result = runner.invoke(app, ["simulate", str(dataset), "--json", "--report", str(report)])
    assert result.exit_code == 1, result.output
    data = json.loads(result.stdout)
    by_name = {m["name"]: m for m in data["motions"]}
    assert set(by_name) == {"wave", "hip_swing"}
    assert by_name["wave"]["findings"] == [] and by_name["wave"]["tracking_rmse_rad"] < 0.05
    codes = {(f["code"], f["joint"]) for f in by_name["hip_swing"]["findings"]}
    assert ("torque_saturation", "left_hip_pitch") in codes
    html = report.read_text()
    assert "<table" in html and "hip_swing" in html and "torque_saturation" in html


def test_simulate_one_motion_without_finding_exits_0_and_records(dataset, tmp_path):
    result = runner.invoke(app, ["simulate", str(dataset), "--motion", "wave", "--record",
                                 "--record-dir", str(tmp_path / "ref")])
    assert result.exit_code == 0, result.output
    assert "wave: 100 frames" in result.stdout
    folders = list((tmp_path / "ref" / "recorded_motion").glob("*/wave_*"))
    assert len(folders) == 1
    assert validate(folders[0])[0].ok


def test_simulate_jobs_2_matches_jobs_1(dataset):
    one = runner.invoke(app, ["simulate", str(dataset), "--json"])
    two = runner.invoke(app, ["simulate", str(dataset), "--json", "--jobs", "2"])
    assert one.exit_code == two.exit_code == 1
    assert json.loads(one.stdout) == json.loads(two.stdout)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--harness", "rope"], "--harness must be one of"),
        (["--feedforward", "magic"], "--feedforward must be one of"),
        (["--motion", "nope"], "no motion named 'nope'"),
        (["--no-harness", "--harness", "band"], "--no-harness contradicts"),
        (["--model", "/nonexistent.xml"], "no such model file"),
    ],
)
def test_simulate_usage_errors_exit_2(dataset, args, message):
    result = runner.invoke(app, ["simulate", str(dataset), *args])
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output


def test_simulate_no_harness_reports_the_fall(dataset):
    result = runner.invoke(app, ["simulate", str(dataset), "--motion", "wave", "--no-harness", "--json"])
    data = json.loads(result.stdout)["motions"][0]
    codes = {f["code"] for f in data["findings"]}
    assert data["fell"] == ("fell" in codes)
    assert result.exit_code == (1 if data["findings"] else 0)


def test_play_sim_with_a_session(dataset, tmp_path):
    write_session(tmp_path / "k.csv", [SessionRow(i, "T" if i == 0 else "", (1, 0, 0, 0)) for i in range(60)])
    result = runner.invoke(app, ["play", str(dataset), "--sim", "--playback-input", str(tmp_path / "k.csv"),
                                 "--record", "--record-dir", str(tmp_path / "ref")])
    assert result.exit_code == 0, result.output
    assert "60 ticks" in result.output
    # motions sorted by name: hip_swing (50 frames) is played first and completes
    assert list((tmp_path / "ref" / "recorded_motion").glob("*/hip_swing_*"))


def test_play_sim_rejects_bad_harness(dataset):
    result = runner.invoke(app, ["play", str(dataset), "--sim", "--harness", "rope"])
    assert result.exit_code == 2
    assert "--harness must be one of" in result.output


def test_play_sim_without_terminal_or_session_is_exit_2(dataset, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = runner.invoke(app, ["play", str(dataset), "--sim", "--viewer"])
    assert result.exit_code == 2
    assert "needs a terminal" in result.output


def test_viewer_is_headless_without_a_display(monkeypatch):
    from motionref.sim.simulator import Simulator
    from motionref.sim.viewer import Viewer, has_display

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    sim = Simulator()
    viewer = Viewer(sim.model, sim.data, enabled=True)
    if not has_display():
        assert not viewer.active and "headless" in (viewer.error or "")
    assert viewer.read() == ""
    viewer.sync()
    viewer.close()
