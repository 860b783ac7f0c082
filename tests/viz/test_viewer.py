"""The viewer's playback state machine (no display) and a smoke test of the window under Xvfb."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from typer.testing import CliRunner

import motionref
from motionref.cli import app
from motionref.generate import generate
from motionref.viz.viewer import (
    KEY_COMMA,
    KEY_EQUAL,
    KEY_MINUS,
    KEY_PERIOD,
    KEY_R,
    KEY_SPACE,
    FolderMotions,
    ViewerState,
    overlay_lines,
)


def test_plays_at_50_hz_in_real_time_and_loops():
    state = ViewerState([120, 30])
    assert state.advance(1.0) == 50 and state.frame == 50
    for _ in range(50):  # 50 ticks of 20 ms: one more second
        state.advance(0.02)
    assert state.frame == 100
    state.advance(0.5)  # 25 frames: past the end (119) -> wraps to 5
    assert state.frame == 5 and state.motion == 0


def test_fractional_ticks_accumulate():
    state = ViewerState([500])
    for _ in range(30):
        state.advance(1 / 60)  # a 60 Hz display loop
    assert state.frame == 25  # 0.5 s at 50 Hz


def test_space_pauses_and_resumes():
    state = ViewerState([100])
    assert state.key(KEY_SPACE) and state.paused
    assert state.advance(1.0) == 0 and state.frame == 0
    state.key(KEY_SPACE)
    assert not state.paused and state.advance(0.1) == 5


def test_reset_steps_and_clamps():
    state = ViewerState([10])
    state.advance(0.1)
    assert state.frame == 5
    state.key(KEY_PERIOD)
    assert state.frame == 6 and state.paused  # stepping pauses
    for _ in range(10):
        state.key(KEY_PERIOD)
    assert state.frame == 9  # clamped at the last frame
    state.key(KEY_COMMA)
    assert state.frame == 8
    state.key(KEY_R)
    assert state.frame == 0 and state.paused  # reset keeps the pause state
    state.key(KEY_COMMA)
    assert state.frame == 0


def test_next_and_previous_motion_wrap_around():
    state = ViewerState([10, 20, 30])
    state.advance(0.1)
    state.key(KEY_EQUAL)
    assert (state.motion, state.frame) == (1, 0)
    state.key(KEY_EQUAL)
    state.key(KEY_EQUAL)
    assert state.motion == 0
    state.key(KEY_MINUS)
    assert state.motion == 2 and state.last_frame == 29


def test_unknown_keys_and_empty_motions():
    state = ViewerState([0, 5])
    assert not state.key(ord("Q"))
    assert state.advance(1.0) == 50 and state.frame == 0  # an empty motion stays at frame 0
    with pytest.raises(ValueError):
        ViewerState([])


def test_overlay_names_motion_frame_and_flags():
    state = ViewerState([100, 50], frame=10)
    left, right = overlay_lines(state, "squat", ["joint_limit"])
    assert "squat (1/2)" in right and "10 / 99" in right and "0.20 s" in right and "joint_limit" in right
    assert left.count("\n") == right.count("\n")


def test_folder_motions_load_a_motion_when_shown_and_keep_the_last_few(tmp_path, monkeypatch):
    import builtins

    from motionref.viz import viewer as viewer_module

    open_ = builtins.open

    for i in range(7):
        motionref.save_motion(generate("stand", seconds=0.2 + 0.02 * i, name=f"m{i}"), tmp_path / f"m{i}")
    (tmp_path / "m3" / "joint_pos.csv").write_text("joint_0\n1,2\n3\n")  # ragged: does not load
    folders = sorted(p for p in tmp_path.iterdir())
    reads = []
    monkeypatch.setattr(viewer_module, "load_motion", lambda f: reads.append(f.name) or motionref.load_motion(f))
    motions = FolderMotions(folders)
    assert len(motions) == 7 and reads == [] and motions.loaded() == []
    opened = []
    monkeypatch.setattr("builtins.open", lambda *a, **k: opened.append(a) or open_(*a, **k))
    assert motions.frame_counts == [0] * 7
    assert reads == [] and opened == []  # nothing read for motions not shown
    monkeypatch.undo()
    monkeypatch.setattr(viewer_module, "load_motion", lambda f: reads.append(f.name) or motionref.load_motion(f))
    first = motions[0]
    np.testing.assert_array_equal(first.joint_pos, motionref.load_motion(folders[0]).joint_pos)
    assert motions[0] is first and reads == ["m0"]  # shown again: not read again
    broken = motions[3]
    assert broken.frames == 0 and "joint_pos.csv" in broken.info["problem"]
    for i in (4, 5, 6, -1):
        assert motions[i].name == f"m{i % 7}"
    assert motions.loaded() == ["m3", "m4", "m5", "m6"] and reads == ["m0", "m3", "m4", "m5", "m6"]
    assert motions.frame_counts == [0, 0, 0, 0, 14, 15, 16]  # loaded ones: their own count; m3 does not load
    assert [m.name for m in motions[1:3]] == ["m1", "m2"]


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb not installed")
def test_view_window_opens_under_xvfb(tmp_path):
    dataset = tmp_path / "ds"
    motionref.save_motion(generate("wave", seconds=4.0, seed=0), dataset / "a_wave")
    motionref.save_motion(generate("stand", seconds=1.0), dataset / "b_stand")
    display = f":{90 + os.getpid() % 9}"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.5)
        if xvfb.poll() is not None:
            pytest.skip("Xvfb did not start")
        env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
        env["DISPLAY"] = display
        script = (
            "import sys; from motionref.io import load_dataset; from motionref.viz.viewer import run_viewer; "
            "s = run_viewer(load_dataset(sys.argv[1]), max_seconds=2.0); print('frame', s.frame, 'motion', s.motion)"
        )
        result = subprocess.run([sys.executable, "-c", script, str(dataset)], env=env, capture_output=True,
                                text=True, timeout=120)
        if result.returncode != 0 and "GLFW" in result.stderr:
            pytest.skip(f"no OpenGL window under Xvfb: {result.stderr[-300:]}")
        assert result.returncode == 0, result.stderr[-2000:]
        words = result.stdout.split()
        frame, motion = int(words[1]), int(words[3])
        # it played: frames advanced within the first motion (a_wave has 200; the 50 Hz pacing is
        # PlaybackState's, tested without a clock in test_viz_units)
        assert motion == 0 and 0 < frame < 200
        cli = subprocess.run([sys.executable, "-m", "motionref", "view", str(dataset), "--seconds", "1"],
                             env=env, capture_output=True, text=True, timeout=120)
        assert cli.returncode == 0, cli.stderr[-2000:]
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)


def test_view_without_display_is_a_usage_error(tmp_path, monkeypatch):
    if not sys.platform.startswith("linux"):
        pytest.skip("DISPLAY check is Linux-only")
    motionref.save_motion(generate("stand", seconds=1.0), tmp_path / "m")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = CliRunner().invoke(app, ["view", str(tmp_path / "m")])
    assert result.exit_code == 2 and "no display" in result.output
