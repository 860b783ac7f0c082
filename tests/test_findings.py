"""`motionref.findings.Finding`: one type for format, check and simulation findings.

Its text and its three JSON shapes are what ``validate``, ``check`` and ``simulate`` print, so
they are pinned here field by field.
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from motionref.findings import Finding, format_frames
from motionref.sim.report import MotionSimReport
from motionref.validate.check_findings import cap_findings, summary_finding
from motionref.validate.physical import MotionCheck


def test_format_frames_words_a_range_a_frame_or_nothing():
    assert format_frames((3, 17)) == "frames 3-17"
    assert format_frames((3, 3)) == "frame 3"
    assert format_frames((0, 0)) == "frame 0"
    assert format_frames(None) == ""


def test_fields_are_keywords_only_and_frozen():
    with pytest.raises(TypeError):
        Finding("bad_header", "joint_pos.csv", 1, None, "message")  # type: ignore[misc]
    finding = Finding(code="c", message="m")
    assert (finding.severity, finding.file, finding.line, finding.column) == ("error", None, None, None)
    assert (finding.frames, finding.value, finding.limit, finding.subject) == (None, None, None, None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        finding.code = "other"  # type: ignore[misc]


def test_a_format_finding_reads_as_file_line_column_then_message():
    full = Finding(code="unparsable_cell", file="joint_pos.csv", line=4, column=2, message="'x' is no number")
    assert str(full) == "joint_pos.csv, line 4, column 2: 'x' is no number"
    assert full.where() == "joint_pos.csv, line 4, column 2"
    assert str(Finding(code="bad_column_count", file="body_pos.csv", line=1, message="7 columns")) == \
        "body_pos.csv, line 1: 7 columns"
    assert str(Finding(code="missing_file", file="body_quat.csv", message="missing", severity="warning")) == \
        "body_quat.csv: missing"
    # the folder itself: the message alone
    folder = Finding(code="frame_count_mismatch", message="files disagree on the frame count")
    assert folder.where() == "" and str(folder) == "files disagree on the frame count"


def test_a_check_finding_reads_as_code_frames_then_message():
    assert str(Finding(code="joint_limit", severity="error", frames=(3, 17), message="knee too far")) == \
        "joint_limit (frames 3-17): knee too far"
    assert str(Finding(code="tilt", severity="warning", frames=(5, 5), message="tilted")) == "tilt (frame 5): tilted"


def test_format_json_has_the_validate_keys():
    finding = Finding(code="trailing_comma", file="joint_pos.csv", line=3, column=30, message="ends with a comma",
                      severity="warning")
    data = finding.format_json()
    assert list(data) == ["code", "file", "line", "column", "message"]
    assert data == {"code": "trailing_comma", "file": "joint_pos.csv", "line": 3, "column": 30,
                    "message": "ends with a comma"}
    assert Finding(code="unreadable", message="m").format_json() == \
        {"code": "unreadable", "file": None, "line": None, "column": None, "message": "m"}


def test_check_json_has_the_check_keys_and_no_non_finite_numbers():
    finding = Finding(code="joint_jump", severity="error", frames=(4, 5), message="jumps", value=0.5, limit=0.35,
                      subject="left_knee")
    data = finding.check_json()
    assert list(data) == ["code", "severity", "frames", "message", "value", "limit"]
    assert data == {"code": "joint_jump", "severity": "error", "frames": [4, 5], "message": "jumps",
                    "value": 0.5, "limit": 0.35}
    odd = Finding(code="load_error", severity="error", message="cannot load", value=math.inf, limit=math.nan)
    assert odd.check_json() == {"code": "load_error", "severity": "error", "frames": None,
                                "message": "cannot load", "value": None, "limit": None}
    json.dumps(odd.check_json(), allow_nan=False)
    assert MotionCheck("m", [finding]).to_json() == {"name": "m", "findings": [data]}


def test_sim_json_has_the_simulate_keys_with_the_subject_as_joint():
    about_a_joint = Finding(code="tracking_error", subject="left_knee", frames=(10, 30), message="off")
    data = about_a_joint.sim_json()
    assert list(data) == ["code", "joint", "frames", "message"]
    assert data == {"code": "tracking_error", "joint": "left_knee", "frames": [10, 30], "message": "off"}
    assert Finding(code="fell", frames=(40, 99), message="fell").sim_json()["joint"] is None
    report = MotionSimReport("m", 100, 0.1, [], [about_a_joint], False)
    assert report.to_json()["findings"] == [data]


def test_cap_keeps_the_largest_in_frame_order_and_summarizes_the_rest():
    findings = [Finding(code="tilt", severity="warning", frames=(10 * k, 10 * k + 2), message=str(k), value=float(k))
                for k in range(5)]
    assert cap_findings(findings, 5, "tilt", "tilted stretches") is findings
    capped = cap_findings(findings, 2, "tilt", "tilted stretches")
    assert [f.message for f in capped[:2]] == ["3", "4"]
    assert capped[2] == Finding(code="tilt", severity="warning", frames=(0, 22), message="3 more tilted stretches")
    assert summary_finding(findings[1:3], "x", "2 more").frames == (10, 22)
