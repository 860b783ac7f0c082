"""save_motion -> load_motion round trips (hypothesis over shapes and values), atomic writes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import motionref
from motionref.io.folder import MotionIOError
from motionref.motion import ARRAY_FIELDS

# subnormals excluded: the C++ reader cannot read them (strtod ERANGE), the writer zeroes them
VALUES = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_subnormal=False, width=64)
SHAPES = {
    "joint_pos": lambda t, b, q: (t, 29),
    "joint_vel": lambda t, b, q: (t, 29),
    "body_pos": lambda t, b, q: (t, b, 3),
    "body_quat": lambda t, b, q: (t, q, 4),
    "body_lin_vel": lambda t, b, q: (t, b, 3),
    "body_ang_vel": lambda t, b, q: (t, b, 3),
    "smpl_joint": lambda t, b, q: (t, 24, 3),
    "smpl_pose": lambda t, b, q: (t, 21, 3),
}


@st.composite
def motions(draw):
    frames = draw(st.integers(min_value=1, max_value=12))
    bodies = draw(st.integers(min_value=1, max_value=5))
    quats = draw(st.integers(min_value=1, max_value=5))
    present = draw(st.lists(st.sampled_from(ARRAY_FIELDS), min_size=1, unique=True))
    kwargs = {}
    for name in present:
        kwargs[name] = draw(arrays(np.float64, SHAPES[name](frames, bodies, quats), elements=VALUES))
    indexes = draw(st.lists(st.integers(0, 29), min_size=bodies, max_size=bodies)) if "body_pos" in present else None
    return motionref.Motion(name="m", body_indexes=indexes, **kwargs)


def _check(original, loaded, atol):
    for name in ARRAY_FIELDS:
        a, b = getattr(original, name), getattr(loaded, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert a.shape == b.shape
            if atol == 0:
                np.testing.assert_array_equal(a, b)
            else:
                np.testing.assert_allclose(a, b, rtol=0, atol=atol)
    assert loaded.body_indexes == original.body_indexes


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(motions())
def test_round_trip_precision_6(tmp_path_factory, motion):
    folder = tmp_path_factory.mktemp("rt") / "m"
    motionref.save_motion(motion, folder, precision=6)
    _check(motion, motionref.load_motion(folder), atol=5e-7)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(motions())
def test_round_trip_precision_17_exact(tmp_path_factory, motion):
    folder = tmp_path_factory.mktemp("rt") / "m"
    motionref.save_motion(motion, folder, precision=17)
    _check(motion, motionref.load_motion(folder), atol=0)


def test_saved_motion_validates_clean(tmp_path):
    rng = np.random.default_rng(0)
    q = rng.normal(size=(20, 14, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    motion = motionref.Motion(
        "clean", joint_pos=rng.normal(size=(20, 29)), joint_vel=rng.normal(size=(20, 29)),
        body_pos=rng.normal(size=(20, 14, 3)), body_quat=q, body_lin_vel=rng.normal(size=(20, 14, 3)),
        body_ang_vel=rng.normal(size=(20, 14, 3)), body_indexes=[0, 4, 10, 18, 5, 11, 19, 9, 16, 22, 28, 17, 23, 29],
    )
    motionref.save_dataset([motion], tmp_path / "ds")
    (report,) = motionref.validate(tmp_path / "ds")
    assert report.compatible and not report.errors and not report.warnings, report.to_json()
    assert report.verdict.frames == 20 and report.verdict.bodies == 14
    assert (tmp_path / "ds" / "motion_summary.txt").exists()
    assert [m.name for m in motionref.load_dataset(tmp_path / "ds")] == ["clean"]


def test_never_overwrite_without_force(tmp_path):
    motion = motionref.Motion("m", joint_pos=np.zeros((2, 29)))
    motionref.save_motion(motion, tmp_path / "m")
    with pytest.raises(MotionIOError):
        motionref.save_motion(motion, tmp_path / "m")
    motionref.save_motion(motion.copy(joint_pos=np.ones((3, 29))), tmp_path / "m", force=True)
    assert motionref.load_motion(tmp_path / "m").frames == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]  # no temp or trash folders left


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import motionref.io.folder as folder_mod

    calls = {"n": 0}
    real = folder_mod._csv_bytes

    def flaky(spec, array, precision):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("disk on fire")
        return real(spec, array, precision)

    monkeypatch.setattr(folder_mod, "_csv_bytes", flaky)
    motion = motionref.Motion("m", joint_pos=np.zeros((2, 29)), joint_vel=np.zeros((2, 29)),
                              body_pos=np.zeros((2, 1, 3)), body_quat=np.tile([1.0, 0, 0, 0], (2, 1, 1)))
    with pytest.raises(RuntimeError):
        motionref.save_motion(motion, tmp_path / "m")
    assert list(tmp_path.iterdir()) == []


def test_load_errors_are_clear(tmp_path):
    with pytest.raises(MotionIOError, match="no such"):
        motionref.load_motion(tmp_path / "missing")
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "joint_pos.csv").write_text("joint_0,joint_1\n1,2\n3,abc\n")
    with pytest.raises(motionref.MotionFormatError, match=r"joint_pos.csv, line 3, column 2"):
        motionref.load_motion(folder)
