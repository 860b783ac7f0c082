"""The upstream pickle converter: byte identity, skipped motions, bad input, interruption."""

from __future__ import annotations

import filecmp
import os
import pickle
import shutil
from pathlib import Path

import joblib
import numpy as np
import pytest
from typer.testing import CliRunner

from motionref.cli import app
from tests.conftest import shared_path

runner = CliRunner()


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_fixture_is_reproduced_byte_for_byte(tmp_path):
    pkl = shared_path("fixtures", "sonic_pkl", "small.pkl")
    expected = shared_path("fixtures", "sonic_pkl", "expected_output")
    result = runner.invoke(app, ["convert", str(pkl), str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert _tree(tmp_path / "out") == _tree(expected)


def test_default_output_next_to_pickle(tmp_path):
    pkl = shared_path("fixtures", "sonic_pkl", "small.pkl")
    local = tmp_path / "bones test.pkl"
    shutil.copy(pkl, local)
    result = runner.invoke(app, ["convert", str(local)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "bones test" / "synthetic_0000" / "joint_pos.csv").exists()
    again = runner.invoke(app, ["convert", str(local)])
    assert again.exit_code == 2 and "--force" in again.output
    assert runner.invoke(app, ["convert", str(local), "--force"]).exit_code == 0


# --- an independent, naive rendering of the upstream layout, for pickles other than the fixture ---


def _naive_csv(array, header):
    lines = [",".join(header)]
    for row in array:
        lines.append(",".join(f"{float(v):.6f}" for v in row))
    return ("\n".join(lines) + "\n").encode()


def _naive_files(name, entry):
    t = entry["joint_pos"].shape[0]
    files = {
        "joint_pos.csv": _naive_csv(entry["joint_pos"], [f"joint_{i}" for i in range(entry["joint_pos"].shape[1])]),
        "joint_vel.csv": _naive_csv(entry["joint_vel"], [f"joint_vel_{i}" for i in range(entry["joint_vel"].shape[1])]),
    }
    for key, fname, comps in (("body_pos_w", "body_pos.csv", ["x", "y", "z"]),
                              ("body_quat_w", "body_quat.csv", ["w", "x", "y", "z"]),
                              ("body_lin_vel_w", "body_lin_vel.csv", ["vel_x", "vel_y", "vel_z"]),
                              ("body_ang_vel_w", "body_ang_vel.csv", ["angvel_x", "angvel_y", "angvel_z"])):
        flat = entry[key].reshape(t, -1)
        header = [f"body_{i // len(comps)}_{comps[i % len(comps)]}" for i in range(flat.shape[1])]
        files[fname] = _naive_csv(flat, header)
    meta = [f"Metadata for: {name}", "=" * 30, ""]
    if "_body_indexes" in entry:
        meta += ["Body part indexes:", str(entry["_body_indexes"]), ""]
    if "time_step_total" in entry:
        meta += [f"Total timesteps: {entry['time_step_total']}", ""]
    meta += ["Data arrays summary:"] + [f"  {k}: {v.shape} ({v.dtype})" for k, v in entry.items() if hasattr(v, "shape")]
    files["metadata.txt"] = ("\n".join(meta) + "\n").encode()
    info = [f"Motion Information: {name}", "=" * 50, ""]
    for k, v in entry.items():
        info.append(f"{k}:")
        if hasattr(v, "shape"):
            info += [f"  Shape: {v.shape}", f"  Dtype: {v.dtype}"]
            if v.size:
                fl = v.flatten()
                info += [f"  Range: [{fl.min():.3f}, {fl.max():.3f}]", f"  Sample: {fl[:5]}"]
        else:
            info.append(f"  Value: {v}")
        info.append("")
    files["info.txt"] = ("\n".join(info) + "\n").encode()
    return files


def _entry(rng, frames, bodies, dtype=np.float32, extra=None):
    q = rng.normal(size=(frames, bodies, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    entry = {
        "joint_pos": rng.normal(size=(frames, 29)).astype(dtype),
        "joint_vel": rng.normal(size=(frames, 29)).astype(dtype),
        "body_pos_w": rng.normal(size=(frames, bodies, 3)).astype(dtype),
        "body_quat_w": q.astype(dtype),
        "body_lin_vel_w": rng.normal(size=(frames, bodies, 3)).astype(dtype),
        "body_ang_vel_w": rng.normal(size=(frames, bodies, 3)).astype(dtype),
        "_body_indexes": np.array([0, 4, 10, 18, 5, 11, 19, 9, 16, 22, 28, 17, 23, 29][:bodies]),
        "time_step_total": np.int64(frames),
    }
    entry.update(extra or {})
    return entry


def test_other_pickles_match_the_upstream_layout(tmp_path):
    rng = np.random.default_rng(7)
    data = {
        "float64 motion": _entry(rng, 33, 14, np.float64),
        "root_only": _entry(rng, 12, 1),
        "with extras": _entry(rng, 20, 14, extra={"fps": 30, "source": "mocap", "weights": np.arange(3.0)}),
    }
    pkl = tmp_path / "lib.pkl"
    joblib.dump(data, pkl)
    result = runner.invoke(app, ["convert", str(pkl), str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    for name, entry in data.items():
        got = _tree(tmp_path / "out" / name)
        assert got == _naive_files(name, entry), name
    summary = (tmp_path / "out" / "motion_summary.txt").read_text()
    assert "Total motion sequences: 3" in summary and "  root_only:\n    Timesteps: 12\n" in summary
    # plain (non-joblib) and compressed joblib pickles load the same
    with open(tmp_path / "plain.pkl", "wb") as fh:
        pickle.dump(data, fh)
    joblib.dump(data, tmp_path / "z.pkl", compress=3)
    for variant in ("plain.pkl", "z.pkl"):
        res = runner.invoke(app, ["convert", str(tmp_path / variant), str(tmp_path / f"out_{variant}")])
        assert res.exit_code == 0, res.output
        assert not filecmp.dircmp(tmp_path / "out", tmp_path / f"out_{variant}").diff_files


def test_missing_keys_skip_that_motion_only(tmp_path):
    rng = np.random.default_rng(3)
    broken = _entry(rng, 10, 14)
    del broken["joint_vel"], broken["body_quat_w"]
    data = {"good": _entry(rng, 10, 14), "broken": broken}
    joblib.dump(data, tmp_path / "m.pkl")
    result = runner.invoke(app, ["convert", str(tmp_path / "m.pkl"), str(tmp_path / "out")])
    assert result.exit_code == 1
    assert "joint_vel" in result.output and "body_quat_w" in result.output
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["good", "motion_summary.txt"]


@pytest.mark.parametrize(
    ("payload", "message"),
    [(b"not a pickle at all", "not a readable pickle"), (None, "unknown layout: a list"),
     ({"a": 3}, "unknown layout: a dict with keys a")],
)
def test_bad_input_is_a_clear_error(tmp_path, payload, message):
    path = tmp_path / "in.pkl"
    if isinstance(payload, bytes):
        path.write_bytes(payload)
    else:
        joblib.dump([1, 2, 3] if payload is None else payload, path)
    result = runner.invoke(app, ["convert", str(path), str(tmp_path / "out")])
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


def test_missing_input(tmp_path):
    result = runner.invoke(app, ["convert", str(tmp_path / "nope.pkl")])
    assert result.exit_code == 2 and "no such file" in result.output


def test_interrupted_conversion_leaves_no_partial_folder(tmp_path, monkeypatch):
    import motionref.formats.sonic_pkl as sp

    rng = np.random.default_rng(5)
    data = {f"m{i}": _entry(rng, 8, 14) for i in range(4)}
    joblib.dump(data, tmp_path / "m.pkl")
    real = sp.format_table
    calls = {"n": 0}

    def failing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 9:  # inside the second motion (6 CSVs per motion)
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(sp, "format_table", failing)
    with pytest.raises(KeyboardInterrupt):
        sp.convert_sonic_pickle(tmp_path / "m.pkl", tmp_path / "out")
    entries = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert entries == ["m0"]  # the first motion is complete; nothing of the second, no temp folders
    assert len(os.listdir(tmp_path / "out" / "m0")) == 8


def test_malicious_pickle_is_refused_before_running(tmp_path):
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    with open(tmp_path / "evil.pkl", "wb") as fh:
        pickle.dump({"m": {"joint_pos": Evil()}}, fh)
    result = runner.invoke(app, ["convert", str(tmp_path / "evil.pkl"), str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "system" in result.output
    assert not marker.exists()


def test_resume_of_a_single_pickle_equals_one_run(tmp_path):
    """--resume of the upstream pickle converts it the upstream way (no manifest gained)."""
    pkl = shared_path("fixtures", "sonic_pkl", "small.pkl")
    expected = shared_path("fixtures", "sonic_pkl", "expected_output")
    out = tmp_path / "out"
    assert runner.invoke(app, ["convert", str(pkl), str(out)]).exit_code == 0
    victim = sorted(p for p in out.iterdir() if p.is_dir())[0]
    shutil.rmtree(victim)  # interrupted before this motion; a temporary of the next one left
    (out / f".{victim.name}.tmp-1234").mkdir()
    (out / "motion_summary.txt").unlink()
    result = runner.invoke(app, ["convert", str(pkl), str(out), "--resume"])
    assert result.exit_code == 0, result.output
    assert _tree(out) == _tree(expected)
    assert not any(p.name.startswith(".") for p in out.iterdir())


def test_jobs_write_the_upstream_pickle_byte_identically(tmp_path):
    """--jobs 2 on the upstream pickle: worker processes format and write the motions; the
    folders and the summary equal the upstream converter's, byte for byte."""
    pkl = shared_path("fixtures", "sonic_pkl", "small.pkl")
    expected = shared_path("fixtures", "sonic_pkl", "expected_output")
    result = runner.invoke(app, ["convert", str(pkl), str(tmp_path / "out"), "--jobs", "2"])
    assert result.exit_code == 0, result.output
    assert _tree(tmp_path / "out") == _tree(expected)


def test_jobs_split_a_many_motion_pickle(tmp_path):
    """--jobs cuts one many-motion file into slices (one task each); the output equals serial."""
    from motionref import BatchOptions, ConvertOptions, convert, edit
    from motionref.conversion import plan, split_tasks
    from motionref.demo import demo_dataset
    from motionref.formats import get
    from motionref.io import load_motion

    motions = []
    for i in range(6):
        motion = edit.trim(load_motion(demo_dataset() / "demo_wave"), i, i + 14)
        motion.name = f"take_{i}"
        motions.append(motion)
    pkl = tmp_path / "takes.pkl"
    get("phc-pkl").write(motions, pkl)
    tasks = split_tasks(plan(pkl), 2)
    assert [t.part for t in tasks] == [(0, 2), (1, 2)]
    owned = [{m.name for m in motions if t.owns(m.name)} for t in tasks]
    assert owned[0] and owned[1] and not owned[0] & owned[1] and owned[0] | owned[1] == {m.name for m in motions}
    serial = convert(pkl, tmp_path / "serial", ConvertOptions(), BatchOptions(jobs=1))
    split = convert(pkl, tmp_path / "split", ConvertOptions(), BatchOptions(jobs=2))
    assert serial.ok and split.ok and len(split.inputs) == 1
    assert _tree(tmp_path / "serial") == _tree(tmp_path / "split")
    assert len([p for p in (tmp_path / "split").iterdir() if p.is_dir()]) == 6
