"""The C++ reader's verdicts on the shared validation corpus, and the strict severities."""

from __future__ import annotations

import json

import pytest

from motionref.validate import validate
from tests.conftest import shared_path

COUNT_KEYS = [
    ("frames", "timesteps"),
    ("joints", "joints"),
    ("bodies", "bodies"),
    ("body_quaternions", "body_quats"),
    ("smpl_joints", "smpl_joints"),
    ("smpl_poses", "smpl_poses"),
    ("body_part_indexes", "body_part_indexes"),
]


@pytest.fixture(scope="module")
def corpus():
    root = shared_path("fixtures", "validation_corpus")
    expected = json.loads((root / "expected.json").read_text())
    reports = {r.name: r.to_json() for r in validate(root / "cases")}
    return expected, reports


def test_discovery_matches_reader(corpus):
    expected, reports = corpus
    # the top-level README.txt and .hidden_motion are not motions
    assert sorted(reports) == sorted(expected)
    assert list(reports) == sorted(reports)


def test_verdicts_and_shapes_match_reader(corpus):
    expected, reports = corpus
    mismatches = []
    for name, exp in expected.items():
        got = reports[name]
        if got["compatible"] != exp["loaded"]:
            mismatches.append((name, "compatible", got["compatible"], exp["loaded"]))
            continue
        if exp["loaded"]:
            for ours, theirs in COUNT_KEYS:
                if got[ours] != exp[theirs]:
                    mismatches.append((name, ours, got[ours], exp[theirs]))
    assert mismatches == []


def test_severity_by_case_prefix(corpus):
    _, reports = corpus
    for name, rep in reports.items():
        prefix = name.split("_", 1)[0]
        if prefix in ("bad", "quirk", "nan", "inf"):
            assert rep["errors"], f"{name}: expected at least one error"
        elif prefix == "ok":
            assert not rep["errors"], f"{name}: unexpected errors {rep['errors']}"
        elif prefix == "warn":
            assert rep["warnings"], f"{name}: expected a warning"


def test_findings_are_located(corpus):
    _, reports = corpus
    cell = [e for e in reports["quirk_text_cell_in_joint_pos"]["errors"] if e["code"] == "unparsable_cell"]
    assert cell and cell[0]["file"] == "joint_pos.csv" and cell[0]["line"] >= 2 and cell[0]["column"] >= 1
    nan = [e for e in reports["nan_value_in_joint_pos"]["errors"] if e["code"] == "non_finite"]
    assert nan and nan[0]["line"] is not None and nan[0]["column"] is not None
    blank = [e for e in reports["quirk_trailing_blank_line"]["errors"] if e["code"] == "blank_line"]
    assert blank and blank[0]["line"] is not None
    header = [e for e in reports["quirk_no_header_row"]["errors"] if e["code"] == "missing_header"]
    assert header and header[0]["line"] == 1
