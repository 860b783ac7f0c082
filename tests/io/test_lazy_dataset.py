"""`iter_dataset`, the lazy `load_dataset` (issue 25: a 142k-clip library in bounded memory): the
same motions, in the same order, and never more than a bounded read-ahead of them loaded."""

from __future__ import annotations

import gc
import weakref
from pathlib import Path

import numpy as np
import pytest

import motionref
from motionref.errors import MotionFormatError
from motionref.io import folder as folder_module
from motionref.io.folder import iter_dataset, load_dataset, motion_files
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints


def _motion(name: str, frames: int, seed: int):
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 50.0
    root = np.column_stack([0.3 * t, 0.1 * np.sin(t), np.full(frames, g1.STANDING_PELVIS_HEIGHT)])
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    joints = 0.2 * np.sin(t[:, None] * rng.uniform(1, 4, 29))
    return motion_from_root_and_joints(name, root, quat, joints)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("lazy")
    for i in range(12):
        name = f"m_{i:02d}"
        (root / name).mkdir()
        for filename, data in motion_files(_motion(name, 20 + 3 * i, i)).items():
            (root / name / filename).write_bytes(data)
    return root


@pytest.fixture
def with_bad(tmp_path, dataset) -> Path:
    import shutil

    root = tmp_path / "with_bad"
    shutil.copytree(dataset, root)
    path = root / "m_05" / "joint_pos.csv"
    lines = path.read_text().splitlines()
    lines[3] = lines[3] + ",1.0"  # a ragged row: the motion cannot be formed
    path.write_text("\n".join(lines) + "\n")
    return root


def _same(a, b) -> None:
    assert a.name == b.name and a.fps == b.fps and a.body_indexes == b.body_indexes
    assert a.arrays().keys() == b.arrays().keys()
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(value, b.arrays()[key], err_msg=f"{a.name}: {key}")


@pytest.mark.parametrize("workers", [1, 2, 5])
def test_iter_dataset_yields_what_load_dataset_loads(dataset, workers):
    loaded = load_dataset(dataset)
    lazy = list(iter_dataset(dataset, workers=workers))
    assert [m.name for m in lazy] == [m.name for m in loaded] == [f"m_{i:02d}" for i in range(12)]
    for a, b in zip(lazy, loaded, strict=True):
        _same(a, b)


def test_the_public_api_has_it(dataset):
    assert motionref.iter_dataset is iter_dataset and "iter_dataset" in motionref.__all__
    assert [m.name for m in motionref.iter_dataset(dataset, skip_invalid=True)][:2] == ["m_00", "m_01"]


def test_a_bad_motion_is_yielded_in_place_or_left_out(with_bad):
    items = list(iter_dataset(with_bad, workers=2))
    assert [type(i).__name__ for i in items].count("MotionFormatError") == 1
    assert isinstance(items[5], MotionFormatError) and "m_05" in str(items[5])
    assert [i.name for i in items if not isinstance(i, MotionFormatError)] == [
        f"m_{i:02d}" for i in range(12) if i != 5]
    assert [m.name for m in iter_dataset(with_bad, workers=1, skip_invalid=True)] == [
        m.name for m in load_dataset(with_bad, skip_invalid=True)]
    with pytest.raises(MotionFormatError):
        load_dataset(with_bad)


@pytest.fixture
def counted(monkeypatch):
    """Counts the motions `iter_dataset` builds and the reads it queues on its threads."""
    calls = {"loads": 0, "queued": 0}
    build = folder_module.motion_from_scan

    def counting(scan, *args, **kwargs):
        calls["loads"] += 1
        return build(scan, *args, **kwargs)

    class CountingPool(folder_module.ThreadPoolExecutor):
        def submit(self, *args, **kwargs):
            calls["queued"] += 1
            return super().submit(*args, **kwargs)

    monkeypatch.setattr(folder_module, "motion_from_scan", counting)
    monkeypatch.setattr(folder_module, "ThreadPoolExecutor", CountingPool)
    return calls


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_only_a_bounded_read_ahead_is_loaded(dataset, counted, workers):
    ahead = 0 if workers == 1 else 2 * workers  # motions queued beyond the one yielded
    consumed = 0
    for _ in iter_dataset(dataset, workers=workers):
        consumed += 1
        queued = counted["queued"] if workers > 1 else counted["loads"]
        assert consumed <= counted["loads"] <= queued <= consumed + ahead
    assert counted["loads"] == consumed == 12


def test_one_worker_holds_one_motion_at_a_time(dataset):
    """Serially, the motion yielded before is gone (no reference kept) when the next one comes."""
    previous: list[weakref.ref] = []
    for motion in iter_dataset(dataset, workers=1):
        gc.collect()
        assert all(ref() is None for ref in previous), "an earlier motion is still held"
        previous.append(weakref.ref(motion.joint_pos))
        del motion
    assert len(previous) == 12


def test_stopping_early_reads_no_further(dataset, counted):
    items = iter_dataset(dataset, workers=2)
    next(items)
    items.close()
    assert counted["loads"] <= counted["queued"] <= 1 + 2 * 2
