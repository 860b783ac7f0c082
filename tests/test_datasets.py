"""Library scale (issue 18): one executor; every batch command gives identical results with
--jobs 1, --jobs 2 and Ray, on a dataset with a broken motion; --resume finishes interrupted runs."""

from __future__ import annotations

import json
import pickle
import shutil
import sys
from functools import partial
from pathlib import Path

import pytest
from typer.testing import CliRunner

from motionref.cli import app
from motionref.demo import demo_dataset
from motionref.executor import ExecutorError, PoolOptions, chunk_items, run_batch

runner = CliRunner()
DEMO = demo_dataset()


def invoke(*args: object):
    return runner.invoke(app, [str(a) for a in args])


# ---- the executor ------------------------------------------------------------------------------
def _square_or_fail(x: int, bad: int = -1) -> int:
    if x == bad:
        raise ValueError(f"item {x} is bad")
    return x * x


@pytest.mark.parametrize("jobs", [1, 2])
def test_run_batch_keeps_order_and_isolates_failures(jobs):
    items = list(range(23))
    seen: list[str] = []
    outcomes = run_batch(partial(_square_or_fail, bad=7), items, names=[f"m{i}" for i in items], jobs=jobs,
                         progress=seen.append, pool=PoolOptions(chunk_size=3))
    assert [o.name for o in outcomes] == [f"m{i}" for i in items]
    assert [o.value for o in outcomes if o.ok] == [i * i for i in items if i != 7]
    assert outcomes[7].error == "item 7 is bad" and outcomes[7].value is None
    assert sorted(seen) == sorted(f"m{i}" for i in items)


class _Unpicklable:
    """An item that cannot cross a pipe (as a converted pickle's arrays should not)."""

    def __init__(self, value: int) -> None:
        self.value = value

    def __reduce__(self):  # noqa: ANN204
        raise TypeError("the item was pickled")


def _double(item: _Unpicklable) -> int:
    return 2 * item.value


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork is the Linux start method")
def test_forked_workers_get_indexes_not_the_items():
    items = [_Unpicklable(i) for i in range(9)]
    outcomes = run_batch(_double, items, jobs=2, pool=PoolOptions(chunk_size=2, start_method="fork"))
    assert [o.value for o in outcomes] == [2 * i for i in range(9)]
    with pytest.raises(TypeError):  # the same items, sent to forkserver workers, are pickled
        pickle.dumps(items[0])


def test_chunks_cover_every_item_once():
    for count in (0, 1, 5, 48, 1000):
        for workers in (1, 2, 8):
            chunks = chunk_items(count, workers)
            assert [i for c in chunks for i in c] == list(range(count))
            if count:
                assert max(len(c) for c in chunks) <= 64


def test_bad_executor_is_a_usage_error():
    with pytest.raises(ExecutorError):
        run_batch(_square_or_fail, [1], executor="threads")
    with pytest.raises(ExecutorError):
        run_batch(_square_or_fail, [1], jobs=0)


# ---- the commands ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def mixed(tmp_path_factory) -> Path:
    """Three short good motions and a broken one (a cell that does not parse)."""
    from motionref import edit
    from motionref.io import load_motion, save_motion

    dataset = tmp_path_factory.mktemp("scale") / "mixed"
    dataset.mkdir()
    for name in ("demo_squat", "demo_wave", "demo_step_in_place"):
        motion = edit.trim(load_motion(DEMO / name), 0, 39)
        motion.name = name
        save_motion(motion, dataset / name)
    broken = dataset / "b_broken"
    shutil.copytree(dataset / "demo_wave", broken)
    lines = (broken / "joint_pos.csv").read_text().splitlines()
    lines[3] = "abc," + lines[3]
    (broken / "joint_pos.csv").write_text("\n".join(lines) + "\n")
    return dataset


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield
    ray.shutdown()


def _tree_bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


RUNS = [("--jobs", "1"), ("--jobs", "2"), ("--executor", "ray")]

JSON_COMMANDS = {
    "validate": [],
    "check": ["--no-self-collision"],
    "simulate": [],
}
WRITERS = {
    "edit": ["{out}", "--dataset"],  # edit mirror over a dataset (inserted after "edit" below)
    "fk": ["{out}"],
    "export": ["{out}"],
    "render": ["--out", "{out}", "--as", "png", "--width", "48", "--height", "32"],
}


@pytest.mark.parametrize("command", sorted(JSON_COMMANDS))
def test_json_reports_are_identical_whatever_runs_them(mixed, ray_local, command):
    outputs = []
    for run in RUNS:
        result = invoke(command, mixed, "--json", *JSON_COMMANDS[command], *run)
        assert result.exit_code == 1, (run, result.output)  # the broken motion; the others are done
        outputs.append(result.stdout)
    assert outputs[0] == outputs[1] == outputs[2]
    names = [m["name"] for m in json.loads(outputs[0])["motions"]]
    assert {"demo_squat", "demo_wave", "demo_step_in_place"} <= set(names)


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_written_files_are_identical_whatever_runs_them(mixed, ray_local, tmp_path, command):
    trees = []
    for i, run in enumerate(RUNS):
        out = tmp_path / f"out{i}"
        head = ["edit", "mirror"] if command == "edit" else [command]
        result = invoke(*head, mixed, *[a.format(out=out) for a in WRITERS[command]], *run)
        assert result.exit_code == 1, (run, result.output)
        assert "b_broken" in result.output
        trees.append(_tree_bytes(out))
    assert trees[0] == trees[1] == trees[2]
    assert len(trees[0]) >= 3


@pytest.mark.parametrize("command", ["fk", "export"])
def test_resume_after_an_interrupted_run_gives_the_same_result(mixed, tmp_path, command):
    whole = tmp_path / "whole"
    assert invoke(command, mixed, whole).exit_code == 1
    resumed = tmp_path / "resumed"
    assert invoke(command, mixed, resumed).exit_code == 1
    # interrupt: one output never finished (only the atomic writer's temporary is left), another gone
    if command == "fk":
        shutil.rmtree(resumed / "demo_wave")
        (resumed / ".demo_wave.tmp-123").mkdir()
        (resumed / ".demo_wave.tmp-123" / "joint_pos.csv").write_text("partial")
        (resumed / "motion_summary.txt").unlink()
        kept = resumed / "demo_squat" / "joint_pos.csv"
    else:
        (resumed / "demo_wave.npz").unlink()
        kept = resumed / "demo_squat.npz"
    stamp = kept.stat().st_mtime_ns
    assert invoke(command, mixed, resumed).exit_code == 2  # refuses without --resume / --force
    result = invoke(command, mixed, resumed, "--resume")
    assert result.exit_code == 1, result.output
    assert "kept from an earlier run" in result.output
    assert kept.stat().st_mtime_ns == stamp  # finished outputs are not rewritten
    assert _tree_bytes(resumed) == _tree_bytes(whole)


def _die_on(x: int, bad: int = -1) -> int:
    import os

    if x == bad:
        os._exit(3)  # the worker process dies without a word
    return x


def _arrays_in(value: object, depth: int = 6) -> list[str]:
    """Type names of the numpy arrays and motions reachable from ``value`` (its attributes and items)."""
    import numpy as np

    from motionref.motion import Motion

    if isinstance(value, (np.ndarray, Motion)):
        return [type(value).__name__]
    if depth == 0 or isinstance(value, (str, bytes, int, float, bool, type(None), Path)):
        return []
    children: list[object] = []
    if isinstance(value, dict):
        children = [*value.keys(), *value.values()]
    elif isinstance(value, (list, tuple, set, frozenset)):
        children = list(value)
    elif hasattr(value, "__dict__") or hasattr(value, "__dataclass_fields__"):
        children = list(getattr(value, "__dict__", {}).values()) or [
            getattr(value, f) for f in getattr(value, "__dataclass_fields__", {})]
    return [found for child in children for found in _arrays_in(child, depth - 1)]


def test_batch_results_hold_no_motion_data(tmp_path):
    """What a batch keeps per motion (until its manifest and summary are written) is a few numbers
    and strings, never the motion's arrays: a 142k-clip run holds 142k small rows, not the library."""
    import motionref
    from motionref.conversion import convert
    from motionref.jobs import export_dataset, fk_dataset

    fk = fk_dataset(DEMO, tmp_path / "fk")
    exported = export_dataset(DEMO, tmp_path / "npz", "beyondmimic-npz")
    converted = convert(tmp_path / "npz", tmp_path / "back")
    assert len(fk) == len(exported) == len(converted.rows) == len(motionref.discover_motions(DEMO))
    assert all(o.ok for o in fk + exported) and converted.ok
    assert _arrays_in(fk) == _arrays_in(exported) == _arrays_in(converted) == []
    assert _arrays_in([motionref.load_motion(DEMO / "demo_wave")]) == ["Motion"]  # the walk finds one


def test_a_dying_worker_fails_its_items_not_the_run():
    outcomes = run_batch(partial(_die_on, bad=5), list(range(12)), jobs=2, pool=PoolOptions(chunk_size=2))
    assert len(outcomes) == 12
    assert outcomes[5].error and "worker failed" in outcomes[5].error
    # the pool broke, but every other item was retried and done
    assert [o.value for o in outcomes if o.ok] == [i for i in range(12) if i != 5]


def test_a_retry_recognises_its_own_claim(tmp_path):
    from motionref.datasets import Claims

    claims = Claims.new(tmp_path)
    claims.folder.mkdir()
    assert claims.claim("walk", "a.npz") is None
    assert not claims.permitted("walk")
    claims.permit("walk")
    # the same input again (its worker died): still its own, and allowed to replace what it wrote
    assert claims.claim("walk", "a.npz") is None and claims.permitted("walk")
    assert claims.claim("walk", "b.npz") == "a.npz"  # another input with the same name is refused


def test_guard_refuses_a_rename_once_the_parent_is_gone(tmp_path, monkeypatch):
    from motionref.io import guard
    from motionref.io.folder import write_file_atomically

    dead = __import__("subprocess").Popen(["true"])
    dead.wait()
    monkeypatch.setattr(guard, "_watched", (dead.pid, __import__("os").getppid()))
    with pytest.raises(guard.ParentGone):
        write_file_atomically(tmp_path / "x.txt", b"late")
    assert list(tmp_path.iterdir()) == []
