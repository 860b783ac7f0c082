"""The command-line contract: commands, JSON shape, exit codes, no tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from typer.testing import CliRunner

import motionref
from motionref.cli import app
from tests.conftest import shared_path

runner = CliRunner()


def test_help_lists_the_commands():
    result = subprocess.run([sys.executable, "-m", "motionref", "--help"], capture_output=True, text=True, check=True)
    for command in ("validate", "info", "convert", "fk"):
        assert command in result.stdout


def test_validate_json_contract_on_the_corpus():
    cases = shared_path("fixtures", "validation_corpus", "cases")
    result = runner.invoke(app, ["validate", str(cases), "--json"])
    assert result.exit_code == 1  # the corpus holds broken motions
    data = json.loads(result.stdout)
    assert set(data) == {"motions"}
    keys = {"name", "compatible", "frames", "joints", "bodies", "body_quaternions", "smpl_joints",
            "smpl_poses", "body_part_indexes", "errors", "warnings"}
    for motion in data["motions"]:
        assert set(motion) == keys
        for finding in motion["errors"] + motion["warnings"]:
            assert set(finding) == {"code", "file", "line", "column", "message"}
    names = [m["name"] for m in data["motions"]]
    assert names == sorted(names)


def test_validate_exit_codes(tmp_path):
    good = tmp_path / "good"
    q = np.tile([1.0, 0, 0, 0], (4, 1, 1))
    motionref.save_motion(motionref.Motion("m", joint_pos=np.zeros((4, 29)), joint_vel=np.zeros((4, 29)),
                                           body_pos=np.zeros((4, 1, 3)), body_quat=q, body_indexes=[0]), good / "m")
    assert runner.invoke(app, ["validate", str(good)]).exit_code == 0
    assert runner.invoke(app, ["validate", str(good / "m"), "--json"]).exit_code == 0
    missing = runner.invoke(app, ["validate", str(tmp_path / "nope")])
    assert missing.exit_code == 2 and "no such directory" in missing.output
    a_file = tmp_path / "f.txt"
    a_file.write_text("x")
    assert runner.invoke(app, ["validate", str(a_file)]).exit_code == 2
    assert runner.invoke(app, ["info", str(tmp_path / "nope")]).exit_code == 2


def test_info_json(tmp_path):
    motionref.save_motion(motionref.Motion("m", joint_pos=np.zeros((100, 29))), tmp_path / "ds" / "m")
    result = runner.invoke(app, ["info", str(tmp_path / "ds"), "--json"])
    assert result.exit_code == 0
    (motion,) = json.loads(result.stdout)["motions"]
    assert motion["frames"] == 100 and motion["duration_s"] == 2.0 and motion["joints"] == 29
    assert "joint_pos.csv" in motion["files"]


def test_no_traceback_on_any_corpus_case():
    cases = shared_path("fixtures", "validation_corpus", "cases")
    for case in sorted(p for p in cases.iterdir() if p.is_dir()):
        for command in (["validate", str(case)], ["info", str(case)]):
            result = runner.invoke(app, command)
            assert result.exit_code in (0, 1), (case.name, result.output)
            assert result.exception is None or isinstance(result.exception, SystemExit), case.name
