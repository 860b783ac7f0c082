"""Untrusted input: no code runs from a pickle, no write outside OUT_DIR, fuzzing finds nothing."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import joblib
import numpy as np
import pytest
from typer.testing import CliRunner

from motionref.cli import app
from motionref.io.names import check_motion_name, name_problem
from motionref.io.safe_pickle import UnsafePickleError, load_pickle
from tests.fuzz import run_fuzz

runner = CliRunner()


def _entry(frames=4):
    return {
        "joint_pos": np.zeros((frames, 29), np.float32), "joint_vel": np.zeros((frames, 29), np.float32),
        "body_pos_w": np.zeros((frames, 1, 3), np.float32),
        "body_quat_w": np.tile(np.array([1, 0, 0, 0], np.float32), (frames, 1, 1)),
        "body_lin_vel_w": np.zeros((frames, 1, 3), np.float32), "body_ang_vel_w": np.zeros((frames, 1, 3), np.float32),
        "_body_indexes": np.array([0]), "time_step_total": np.int64(frames),
    }


class _Touch:
    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return (open, (str(self.path), "w"))


@pytest.mark.parametrize("writer", ["pickle", "joblib", "joblib-compressed"])
def test_code_in_a_pickle_never_runs(tmp_path, writer):
    marker = tmp_path / "created_by_pickle"
    payload = {"m": {**_entry(), "extra": _Touch(marker)}}
    path = tmp_path / "evil.pkl"
    if writer == "pickle":
        path.write_bytes(pickle.dumps(payload))
    else:
        joblib.dump(payload, path, compress=3 if writer == "joblib-compressed" else 0)
    with pytest.raises(UnsafePickleError, match="builtins.open|io.open"):
        load_pickle(path)
    assert not marker.exists()
    result = runner.invoke(app, ["convert", str(path), str(tmp_path / "out")])
    assert result.exit_code == 2 and not marker.exists()


def test_object_arrays_are_refused(tmp_path):
    path = tmp_path / "obj.pkl"
    joblib.dump({"m": {"joint_pos": np.array([object()], dtype=object)}}, path)
    with pytest.raises(UnsafePickleError):
        load_pickle(path)


def test_allow_unsafe_loads_with_a_warning(tmp_path):
    path = tmp_path / "ok.pkl"
    joblib.dump({"m": _entry()}, path)
    with pytest.warns(UserWarning, match="unsafe"):
        assert "m" in load_pickle(path, allow_unsafe=True)


BAD_NAMES = ["../escape", "a/b", ".hidden", "x" * 300, "line\nbreak", "..", "back\\slash", "CON", "nul", "aux.txt",
             "COM1", "lpt9.tar.gz", "evil\u202egpj.exe", "rtl\u2067x"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_bad_names_are_detected(name):
    assert name_problem(name) is not None
    safe = check_motion_name(name, rename=True)
    assert name_problem(safe) is None


def test_unsafe_names_never_escape_and_the_rest_convert(tmp_path):
    data = {name: _entry() for name in BAD_NAMES}
    data["good one"] = _entry()
    path = tmp_path / "names.pkl"
    joblib.dump(data, path)
    out = tmp_path / "deep" / "out"
    result = runner.invoke(app, ["convert", str(path), str(out)])
    assert result.exit_code == 1
    assert sorted(os.listdir(out)) == ["good one", "motion_summary.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deep", "names.pkl"]
    assert sorted(p.name for p in (tmp_path / "deep").iterdir()) == ["out"]
    renamed = runner.invoke(app, ["convert", str(path), str(tmp_path / "r"), "--rename-unsafe"])
    assert renamed.exit_code == 0, renamed.output
    folders = [p for p in (tmp_path / "r").iterdir() if p.is_dir()]
    assert len(folders) == len(data)
    assert all(p.parent == tmp_path / "r" and name_problem(p.name) is None for p in folders)


@pytest.mark.parametrize("name", ["console", "CONSOLE.txt", "com10", "auxiliary", "r\u00e9sum\u00e9"])
def test_names_near_the_reserved_ones_are_fine(name):
    assert name_problem(name) is None


def test_printed_names_are_escaped():
    from motionref.cli.console import text

    assert text("a\nb\x1b[31m\u202ec\td") == "a\\nb\\x1b[31m\\u202ec\td"


def test_fuzz_budget_has_no_tracebacks_hangs_or_escapes():
    report = run_fuzz(inputs=10_000, seed=int(os.environ.get("MOTIONREF_FUZZ_SEED", "0")))
    assert report.total() == 10_000
    assert report.bad == 0, report.failures
