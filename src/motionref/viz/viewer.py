"""Interactive playback of motions in the MuJoCo viewer (``motionref view``).

Keys: Space pause / resume, R back to frame 0, ``,`` / ``.`` one frame back / forward (pauses),
``-`` / ``=`` previous / next motion of the dataset (wrapping around). Playback runs in real time
at 50 Hz and loops each motion. The overlay shows the motion (index / count), frame, time and
the codes of the check findings whose frame range holds the current frame.

`ViewerState` is the playback state machine, pure (no MuJoCo, no display) so it is unit-tested
on its own; `run_viewer` wires it to ``mujoco.viewer.launch_passive``: keys arrive on the viewer's
thread and are queued, the main loop applies them, advances the state by the elapsed wall time,
writes the pose (joint angles IsaacLab order -> ``qpos`` by joint name) and syncs the viewer.
`FolderMotions` pages through a dataset for it: motions are listed by folder and loaded when shown
(the last few kept), so a library of any size views in bounded memory.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, overload

from motionref.errors import MotionFormatError
from motionref.io.folder import load_motion
from motionref.motion import FPS, Motion
from motionref.viz.catalog import OPEN_MOTIONS

# GLFW key codes, as the MuJoCo viewer passes them to key_callback
KEY_SPACE = 32
KEY_COMMA = 44
KEY_MINUS = 45
KEY_PERIOD = 46
KEY_EQUAL = 61
KEY_R = 82
KEY_HELP = "Space pause/resume   R restart   , . step frame   - = previous/next motion"


@dataclass
class ViewerState:
    """Which motion and frame is shown, and whether playback runs.

    ``frame_counts[i]`` is the number of frames of motion i (empty motions are shown as frame
    0). Time advances through `advance` (seconds of wall time); one frame lasts 1 / ``fps`` s.
    """

    frame_counts: Sequence[int]
    fps: float = FPS
    motion: int = 0
    frame: int = 0
    paused: bool = False
    _carry: float = field(default=0.0, repr=False)

    def __post_init__(self) -> None:
        if not self.frame_counts:
            raise ValueError("ViewerState needs at least one motion")
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}")
        self.frame_counts = [max(int(n), 0) for n in self.frame_counts]
        self.motion = self.motion % len(self.frame_counts)
        self.frame = min(max(self.frame, 0), self.last_frame)

    @property
    def last_frame(self) -> int:
        """Index of the last frame of the current motion (0 for an empty one)."""
        return max(self.frame_counts[self.motion] - 1, 0)

    @property
    def time(self) -> float:
        """Time (s) of the current frame in its motion."""
        return self.frame / self.fps

    # ---- actions -----------------------------------------------------------------------------
    def toggle_pause(self) -> None:
        self.paused = not self.paused
        self._carry = 0.0

    def reset(self) -> None:
        """Back to frame 0 of the current motion (pause state unchanged)."""
        self.frame = 0
        self._carry = 0.0

    def step(self, frames: int) -> None:
        """Move ``frames`` frames (negative: back), clamped to the motion; pauses playback."""
        self.paused = True
        self._carry = 0.0
        self.frame = min(max(self.frame + frames, 0), self.last_frame)

    def select(self, delta: int) -> None:
        """Switch to the motion ``delta`` away (wrapping), at frame 0."""
        self.motion = (self.motion + delta) % len(self.frame_counts)
        self.frame = 0
        self._carry = 0.0

    def key(self, keycode: int) -> bool:
        """Apply a viewer key (GLFW code); False for keys the viewer does not use."""
        actions: dict[int, Callable[[], None]] = {
            KEY_SPACE: self.toggle_pause,
            KEY_R: self.reset,
            KEY_COMMA: lambda: self.step(-1),
            KEY_PERIOD: lambda: self.step(1),
            KEY_MINUS: lambda: self.select(-1),
            KEY_EQUAL: lambda: self.select(1),
        }
        action = actions.get(int(keycode))
        if action is None:
            return False
        action()
        return True

    def advance(self, seconds: float) -> int:
        """Let ``seconds`` of wall time pass; returns the frames moved (looping at the end)."""
        if self.paused or seconds <= 0:
            return 0
        self._carry += seconds * self.fps
        moved = int(self._carry + 1e-9)
        self._carry -= moved
        count = self.frame_counts[self.motion]
        if moved and count > 0:
            self.frame = (self.frame + moved) % count
        return moved


class FolderMotions(Sequence[Motion]):
    """Motion folders as a sequence of motions for `run_viewer`, each loaded when it is shown (the
    last `OPEN_MOTIONS` kept loaded). A folder that does not load is an empty motion whose
    ``info["problem"]`` says why. ``frame_counts``: the frames of each motion kept loaded, 0 for
    the others (nothing is read for them: a library of 142k clips opens at once; the viewer takes
    a motion's count when it shows it)."""

    def __init__(self, folders: Sequence[Path]) -> None:
        self.folders = list(folders)
        self._loaded: OrderedDict[int, Motion] = OrderedDict()
        self.loads = 0
        """Folders read so far (a motion shown again from the kept ones is not read again)."""

    def __len__(self) -> int:
        return len(self.folders)

    @overload
    def __getitem__(self, index: int) -> Motion: ...
    @overload
    def __getitem__(self, index: slice) -> list[Motion]: ...
    def __getitem__(self, index: int | slice) -> Motion | list[Motion]:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        index = range(len(self))[index]
        motion = self._loaded.get(index)
        if motion is None:
            self.loads += 1
            folder = self.folders[index]
            try:
                motion = load_motion(folder)
            except (MotionFormatError, OSError) as error:
                motion = Motion(name=folder.name, info={"problem": str(error)})
            self._loaded[index] = motion
            while len(self._loaded) > OPEN_MOTIONS:
                self._loaded.popitem(last=False)
        self._loaded.move_to_end(index)
        return motion

    def loaded(self) -> list[str]:
        """Names of the motions kept loaded, the most recently shown last."""
        return [self.folders[i].name for i in self._loaded]

    @property
    def frame_counts(self) -> list[int]:
        return [self._loaded[i].frames if i in self._loaded else 0 for i in range(len(self.folders))]


def overlay_lines(state: ViewerState, name: str, flagged: Sequence[str]) -> tuple[str, str]:
    """(left, right) columns of the top-left overlay: motion, frame, time, pause, flagged codes."""
    count = len(state.frame_counts)
    left = "motion\nframe\ntime\nstatus\nflagged"
    right = (f"{name} ({state.motion + 1}/{count})\n{state.frame} / {state.last_frame}\n"
             f"{state.time:.2f} s\n{'paused' if state.paused else 'playing'}\n"
             f"{', '.join(flagged) if flagged else '-'}")
    return left, right


def run_viewer(
    motions: Sequence[Motion],
    findings: dict[str, Sequence[Any]] | None = None,
    model: Any = None,
    max_seconds: float | None = None,
    checker: Callable[[Motion], Sequence[Any]] | None = None,
) -> ViewerState:
    """Open the MuJoCo viewer on ``motions`` until the window closes (or ``max_seconds`` pass).

    Returns the final playback state.

    ``motions``: a list, or a `FolderMotions` (each loaded when shown). ``model``: a compiled
    model, an MJCF path or None (bundled G1). ``findings`` maps motion names to check findings
    (objects with ``code`` and ``frames``); ``checker`` gives those of a motion when it is first
    shown (kept by name).
    """
    # MuJoCo (and the modules that need it) only here: `ViewerState` stays importable and testable
    # without MuJoCo or a display
    import mujoco
    import mujoco.viewer

    from motionref.robot.model import load_model
    from motionref.viz.scene import PoseWriter, flagged_codes

    if not motions:
        raise ValueError("no motions to view")
    if model is None or not isinstance(model, mujoco.MjModel):
        model = load_model(model)
    data = mujoco.MjData(model)
    pose = PoseWriter(model)
    findings = dict(findings or {})
    counts = motions.frame_counts if isinstance(motions, FolderMotions) else [m.frames for m in motions]
    state = ViewerState(counts)
    keys: queue.SimpleQueue[int] = queue.SimpleQueue()
    root_body = next((int(model.jnt_bodyid[j]) for j in range(model.njnt)
                      if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE), 1)

    if motions[0].frames:
        pose.write_frame(data, motions[0], 0)
    mujoco.mj_kinematics(model, data)
    period = 1.0 / state.fps
    with mujoco.viewer.launch_passive(model, data, key_callback=keys.put,
                                      show_left_ui=False, show_right_ui=False) as viewer:
        with viewer.lock():
            viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            viewer.cam.trackbodyid = root_body
            viewer.cam.distance = 2.5
        start = last = time.perf_counter()
        while viewer.is_running():
            now = time.perf_counter()
            if max_seconds is not None and now - start >= max_seconds:
                break
            while True:
                try:
                    state.key(keys.get_nowait())
                except queue.Empty:
                    break
            state.advance(now - last)
            last = now
            motion = motions[state.motion]
            if motion.frames != state.frame_counts[state.motion]:  # loaded: its own count, not the line count
                state.frame_counts[state.motion] = motion.frames
                state.frame = min(state.frame, state.last_frame)
            if checker is not None and motion.frames and motion.name not in findings:
                findings[motion.name] = checker(motion)
            flagged = flagged_codes(list(findings.get(motion.name, ())), state.frame)
            if "problem" in motion.info:
                flagged = [f"skipped: {motion.info['problem']}"]
            with viewer.lock():
                if motion.frames:
                    pose.write_frame(data, motion, state.frame)
                mujoco.mj_kinematics(model, data)
            left, right = overlay_lines(state, motion.name, flagged)
            viewer.set_texts([
                (None, mujoco.mjtGridPos.mjGRID_TOPLEFT, left, right),
                (None, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, "keys", KEY_HELP),
            ])
            viewer.sync()
            time.sleep(max(0.0, period - (time.perf_counter() - now)))
        viewer.close()
    _join_viewer_thread()
    return state


def _join_viewer_thread(timeout: float = 10.0) -> None:
    """Wait for the viewer's render thread to finish after closing it.

    Otherwise the interpreter's exit runs ``glfw.terminate`` while the thread still draws, which
    crashes with an X error (GLXBadDrawable) under X servers such as Xvfb.
    """
    for thread in threading.enumerate():
        if thread is not threading.current_thread() and "_launch_internal" in thread.name:
            thread.join(timeout)


__all__ = ["KEY_COMMA", "KEY_EQUAL", "KEY_MINUS", "KEY_PERIOD", "KEY_R", "KEY_SPACE", "FolderMotions", "ViewerState",
           "overlay_lines", "run_viewer"]
