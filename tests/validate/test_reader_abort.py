"""The C++ reader's aborts: one motion makes the whole deployment program terminate while loading.

A 0-byte ``body_pos.csv``, ``body_quat.csv`` or ``smpl_joint.csv`` that sets the frame count makes the
reader count -1 frames and ``resize(size_t(-1))`` throw ``std::length_error``; a metadata body index
past ``int`` makes ``std::stoi`` throw ``std::out_of_range``. Nothing catches either, so the dataset
loads nothing (see ``../shared/reference/READER_BEHAVIOR.md``). Each case: a dataset of 3 motions,
the middle one aborting.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import motionref
from motionref.io.folder import scan_folder
from motionref.validate import dataset_verdicts, reader_verdict, validate, validate_folder
from motionref.validate.compat import ABORT_CODE, DATASET_ABORTED_CODE

runner = CliRunner()

FRAMES = 4
JSON_KEYS = {"name", "compatible", "frames", "joints", "bodies", "body_quaternions", "smpl_joints",
             "smpl_poses", "body_part_indexes", "errors", "warnings"}
FINDING_KEYS = {"code", "file", "line", "column", "message"}
SMPL_POSE = "smpl_pose_0_x,smpl_pose_0_y,smpl_pose_0_z\n" + "0.000000,0.000000,0.000000\n" * FRAMES


def _good_motion(folder: Path) -> None:
    q = np.tile([1.0, 0, 0, 0], (FRAMES, 1, 1))
    motionref.save_motion(
        motionref.Motion(folder.name, joint_pos=np.zeros((FRAMES, 29)), joint_vel=np.zeros((FRAMES, 29)),
                         body_pos=np.zeros((FRAMES, 1, 3)), body_quat=q, body_indexes=[0]),
        folder,
    )


def _with_files(files: dict[str, str]):
    def make(folder: Path) -> None:
        folder.mkdir(parents=True)
        for name, text in files.items():
            (folder / name).write_text(text)
    return make


def _big_metadata_index(folder: Path) -> None:
    _good_motion(folder)
    meta = folder / "metadata.txt"
    lines = meta.read_text().split("\n")
    at = lines.index("Body part indexes:") + 1
    lines[at] = "[0 99999999999]"
    meta.write_text("\n".join(lines))


# case id -> (how to make the aborting motion, the file named, the C++ exception)
ABORT_CASES = {
    "empty_body_pos": (_with_files({"body_pos.csv": ""}), "body_pos.csv", "std::length_error"),
    # a 0-byte joint_pos.csv does not abort by itself: body_quat.csv then sets the frame count
    "empty_body_quat": (_with_files({"joint_pos.csv": "", "body_quat.csv": ""}), "body_quat.csv",
                        "std::length_error"),
    # smpl_pose.csv is not compared with the -1 frames (the check needs frames > 0): still aborts
    "empty_smpl_joint": (_with_files({"smpl_joint.csv": "", "smpl_pose.csv": SMPL_POSE}), "smpl_joint.csv",
                         "std::length_error"),
    "metadata_index_past_int": (_big_metadata_index, "metadata.txt", "std::out_of_range"),
}


def _dataset(tmp_path: Path, make_bad) -> Path:
    root = tmp_path / "dataset"
    _good_motion(root / "a_good")
    make_bad(root / "b_bad")
    _good_motion(root / "c_good")
    return root


@pytest.mark.parametrize("case", sorted(ABORT_CASES))
def test_abort_loads_nothing_python_api(tmp_path, case):
    make_bad, file, exception = ABORT_CASES[case]
    root = _dataset(tmp_path, make_bad)
    reports = validate(root)
    assert [r.name for r in reports] == ["a_good", "b_bad", "c_good"]
    assert not any(r.compatible or r.ok for r in reports)

    bad = reports[1]
    assert bad.verdict.aborts and bad.verdict.abort_exception == exception
    reason = bad.verdict.reason
    assert reason is not None and reason.code == ABORT_CODE and reason.file == file
    assert exception in reason.message and "aborts" in reason.message
    assert bad.errors[0] == reason

    for good in (reports[0], reports[2]):
        reason = good.verdict.reason
        assert reason is not None and reason.code == DATASET_ABORTED_CODE
        assert "'b_bad'" in reason.message and exception in reason.message and file in reason.message
        assert good.errors[0] == reason
        assert good.verdict.frames is None
        # its own verdict is kept: alone it would load
        assert good.verdict.standalone is not None and good.verdict.standalone.compatible
        assert good.verdict.standalone.frames == FRAMES


@pytest.mark.parametrize("case", sorted(ABORT_CASES))
def test_abort_loads_nothing_cli_json(tmp_path, case):
    from motionref.cli import app

    make_bad, file, exception = ABORT_CASES[case]
    root = _dataset(tmp_path, make_bad)
    result = runner.invoke(app, ["validate", str(root), "--json"])
    assert result.exit_code == 1, result.output
    data = json.loads(result.stdout)
    assert set(data) == {"motions"}
    motions = {m["name"]: m for m in data["motions"]}
    assert list(motions) == ["a_good", "b_bad", "c_good"]
    for m in motions.values():
        assert set(m) == JSON_KEYS
        assert m["compatible"] is False and m["frames"] is None and m["body_part_indexes"] == []
        for finding in m["errors"] + m["warnings"]:
            assert set(finding) == FINDING_KEYS
    abort = [e for e in motions["b_bad"]["errors"] if e["code"] == ABORT_CODE]
    assert len(abort) == 1 and abort[0]["file"] == file and exception in abort[0]["message"]
    for name in ("a_good", "c_good"):
        first = motions[name]["errors"][0]
        assert first["code"] == DATASET_ABORTED_CODE and "'b_bad'" in first["message"]


def test_abort_through_the_console_script_has_no_traceback(tmp_path):
    root = _dataset(tmp_path, ABORT_CASES["empty_body_pos"][0])
    result = subprocess.run([sys.executable, "-m", "motionref", "validate", str(root), "--json"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr
    codes = [m["errors"][0]["code"] for m in json.loads(result.stdout)["motions"]]
    assert codes == [DATASET_ABORTED_CODE, ABORT_CODE, DATASET_ABORTED_CODE]


def test_verdict_functions_stay_per_motion_and_pure(tmp_path):
    root = _dataset(tmp_path, ABORT_CASES["empty_body_pos"][0])
    # one folder alone: its own verdict, whatever its neighbours do
    assert validate_folder(root / "a_good").compatible
    assert validate(root / "a_good")[0].compatible
    alone = validate(root / "b_bad")
    assert len(alone) == 1 and alone[0].verdict.aborts
    verdicts = {p.name: reader_verdict(scan_folder(p)) for p in sorted(root.iterdir())}
    assert [v.compatible for v in verdicts.values()] == [True, False, True]
    before = {k: (v.compatible, v.frames, v.reason) for k, v in verdicts.items()}
    after = dataset_verdicts(verdicts)
    assert {k: (v.compatible, v.frames, v.reason) for k, v in verdicts.items()} == before
    assert after["b_bad"] is verdicts["b_bad"]
    assert not after["a_good"].compatible and after["a_good"].standalone is verdicts["a_good"]


def test_two_aborting_motions_are_both_named(tmp_path):
    root = tmp_path / "dataset"
    _with_files({"body_pos.csv": ""})(root / "a_bad")
    _big_metadata_index(root / "b_bad")
    _good_motion(root / "c_good")
    reports = validate(root)
    assert [r.verdict.aborts for r in reports] == [True, True, False]
    message = reports[2].verdict.reason.message
    assert "'a_bad'" in message and "'b_bad'" in message
    assert "std::length_error" in message and "std::out_of_range" in message


@pytest.mark.parametrize("files, code", [
    # an empty body_pos.csv after joint files with frames: a frame-count mismatch, a plain skip
    ({"joint_pos.csv": "joint_0\n0.0\n0.0\n", "body_pos.csv": ""}, "frame_count_mismatch"),
    # an empty body_pos.csv sets -1 frames, then a body_quat.csv with frames mismatches: a skip
    ({"body_pos.csv": "", "body_quat.csv": "body_0_w,body_0_x,body_0_y,body_0_z\n1,0,0,0\n"},
     "frame_count_mismatch"),
])
def test_empty_file_that_is_only_skipped_does_not_abort(tmp_path, files, code):
    root = _dataset(tmp_path, _with_files(files))
    reports = validate(root)
    assert [r.compatible for r in reports] == [True, False, True]
    assert not reports[1].verdict.aborts and reports[1].verdict.reason.code == code


def test_empty_joint_pos_alone_does_not_abort(tmp_path):
    vel = "joint_vel_0\n" + "0.0\n" * FRAMES
    root = _dataset(tmp_path, _with_files({"joint_pos.csv": "", "joint_vel.csv": vel}))
    reports = validate(root)
    assert [r.compatible for r in reports] == [True, True, True]
    assert reports[1].verdict.frames == FRAMES
