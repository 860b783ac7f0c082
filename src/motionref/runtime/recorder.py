"""Recording what was played, in the stack's motion-recorder layout.

The stack's ``MotionRecorder`` writes ``<base>/recorded_motion/YYYYMMDD/<name>_HHMMSS/`` with
``joint_pos.csv``, ``joint_vel.csv``, ``body_pos.csv``, ``body_quat.csv``, ``body_lin_vel.csv``,
``body_ang_vel.csv`` (and the SMPL files when the motion has them) with 9 decimals in fixed
notation, and a ``metadata.txt`` whose body indexes are ``[0]``. The date and time are the local
time at which the take started.

A *take* is one uninterrupted run of played frames of one motion: it starts at the first tick
that plays (T) and ends when playback stops (R, N, P, completion) or the recorder is closed. Each
take becomes one folder holding the frames exactly as played (raw motion data, motion world frame,
no heading alignment). Folders are written atomically: into a hidden temporary folder in the same
parent, then renamed into place, so a reader never sees a partial take.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Literal, Self

import numpy as np

from motionref.io import save_motion
from motionref.motion import ARRAY_FIELDS, Motion
from motionref.runtime.player import TickState

RECORDED_DIR = "recorded_motion"
"""The stack's recorder folder under its base directory (the stack uses ``reference/``)."""

PRECISION = 9
"""Decimals of the recorder's CSVs (fixed notation)."""

RECORDED_BODY_INDEXES = [0]
"""Body indexes the stack's recorder writes into ``metadata.txt``."""

_BODY_FIELDS = ("body_pos", "body_quat", "body_lin_vel", "body_ang_vel")


@dataclass
class _Take:
    motion: Motion
    motion_index: int
    started: datetime
    frames: list[int] = field(default_factory=list)


def take_folder(base_dir: str | os.PathLike[str], name: str, started: datetime) -> Path:
    """``<base>/recorded_motion/YYYYMMDD/<name>_HHMMSS`` for a take started at ``started``."""
    return Path(base_dir) / RECORDED_DIR / started.strftime("%Y%m%d") / f"{name}_{started.strftime('%H%M%S')}"


def take_motion(
    motion: Motion, frames: list[int] | np.ndarray, *, bodies: Literal["all", "root"] = "all"
) -> Motion:
    """The played frames of ``motion`` as a new motion with body indexes ``[0]``.

    ``bodies="all"`` keeps every body column group (as the stack's recorder writes them);
    ``"root"`` keeps only group 0, so the data agrees with the ``[0]`` of ``metadata.txt``.
    """
    idx = np.asarray(frames, dtype=np.int64)
    arrays: dict[str, np.ndarray] = {}
    for name in ARRAY_FIELDS:
        value = getattr(motion, name)
        if value is None:
            continue
        value = value[idx]
        if bodies == "root" and name in _BODY_FIELDS:
            value = value[:, :1]
        arrays[name] = value
    first, last = int(idx[0]), int(idx[-1])
    info = {"recorded_from": motion.name, "recorded_frames": f"{first}..{last} ({len(idx)} frames)"}
    return Motion(name=motion.name, fps=motion.fps, body_indexes=list(RECORDED_BODY_INDEXES), info=info, **arrays)


class _TakeWriter:
    """What both recorders share: where takes go, the folders written, `close` and `with`."""

    def __init__(self, base_dir: str | os.PathLike[str], precision: int, clock: Callable[[], datetime]) -> None:
        self.base_dir = Path(base_dir)
        self.precision = precision
        self.clock = clock
        self.saved: list[Path] = []

    def finish(self) -> Path | None:
        """Write the open take (if any) and return its folder."""
        raise NotImplementedError

    def _save(self, motion: Motion, name: str, started: datetime) -> Path:
        folder = unique_folder(take_folder(self.base_dir, name, started))
        save_recorded_motion(motion, folder, precision=self.precision)
        self.saved.append(folder)
        return folder

    def close(self) -> list[Path]:
        """Finish the open take; returns every folder written."""
        self.finish()
        return list(self.saved)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Recorder(_TakeWriter):
    """Records the frames a `Player` plays, one folder per take.

    Call `record` with every tick's state (as `Player.tick` returns it) and `close` at the end.

    Args:
        base_dir: the recorder base (the stack uses ``reference``); takes go to
            ``<base_dir>/recorded_motion/YYYYMMDD/<name>_HHMMSS/``.
        bodies: ``"all"`` (the stack's recorder) or ``"root"`` (see `take_motion`).
        precision: CSV decimals (the stack: 9).
        clock: returns the local time a take starts (for tests).
    """

    def __init__(
        self,
        base_dir: str | os.PathLike[str],
        *,
        bodies: Literal["all", "root"] = "all",
        precision: int = PRECISION,
        clock: Callable[[], datetime] = datetime.now,
    ) -> None:
        if bodies not in ("all", "root"):
            raise ValueError(f"bodies must be 'all' or 'root', got {bodies!r}")
        super().__init__(base_dir, precision, clock)
        self.bodies: Literal["all", "root"] = bodies
        self._take: _Take | None = None

    @property
    def recording(self) -> bool:
        """Whether a take is open."""
        return self._take is not None

    def record(self, motion: Motion, state: TickState) -> None:
        """Note one tick: a playing tick adds ``state.frame`` of ``motion`` to the open take."""
        take = self._take
        if not state.playing:
            self.finish()
            return
        if take is not None and (
            take.motion_index != state.motion_index or state.frame != take.frames[-1] + 1
        ):
            self.finish()
            take = None
        if take is None:
            take = self._take = _Take(motion, state.motion_index, self.clock())
        take.frames.append(state.frame)
        if state.completed:
            self.finish()

    def finish(self) -> Path | None:
        """Write the open take (if any) and return its folder."""
        take, self._take = self._take, None
        if take is None or not take.frames:
            return None
        return self._save(take_motion(take.motion, take.frames, bodies=self.bodies), take.motion.name, take.started)


def unique_folder(folder: Path) -> Path:
    """``folder``, or ``folder_2``, ``folder_3``... if it exists (two takes in one second).

    The first of these names that does not exist yet; nothing is created.
    """
    if not folder.exists():
        return folder
    n = 2
    while (candidate := folder.with_name(f"{folder.name}_{n}")).exists():
        n += 1
    return candidate


def save_recorded_motion(motion: Motion, folder: Path, *, precision: int = PRECISION) -> Path:
    """Write a recorded take atomically with `motionref.io.save_motion` (fixed notation)."""
    return save_motion(motion, folder, precision=precision)


STREAMED_NAME = "streamed"
"""The name of a streamed motion (`motionref.runtime.pose_input`); its takes are ``streamed_HHMMSS``."""

_STREAM_FIELDS = ("joint_pos", "joint_vel", "body_pos", "body_quat", "smpl_joint", "smpl_pose")


class StreamRecorder(_TakeWriter):
    """Records a streamed motion as the stack's ``--enable-motion-recording`` does.

    A take starts at the first tick that sees the streamed motion at frame 0 and grows by one
    row per playing tick (the current frame of the window, so a held frame repeats) until
    `close`. It is written in the `Recorder` layout as ``streamed_HHMMSS`` with ``joint_pos``,
    ``joint_vel``, ``body_pos`` (the root, zeros for a stream), ``body_quat``, zero
    ``body_lin_vel`` / ``body_ang_vel`` and ``smpl_joint.csv`` / ``smpl_pose.csv`` when the
    stream carries SMPL data; metadata body indexes ``[0]``.

    Args:
        base_dir, precision, clock: as `Recorder`.
    """

    def __init__(
        self,
        base_dir: str | os.PathLike[str],
        *,
        precision: int = PRECISION,
        clock: Callable[[], datetime] = datetime.now,
    ) -> None:
        super().__init__(base_dir, precision, clock)
        self._started: datetime | None = None
        self._rows: dict[str, list[np.ndarray]] = {}

    @property
    def recording(self) -> bool:
        return self._started is not None

    def record(self, motion: Motion, state: TickState) -> None:
        """Note one tick of the streamed ``motion`` (the window the tick read)."""
        if motion.name != STREAMED_NAME:
            self.finish()
            return
        if self._started is None and state.frame == 0:
            self._started = self.clock()
            self._rows = {}
        if self._started is None or not state.playing:
            return
        for name in _STREAM_FIELDS:
            value = getattr(motion, name)
            if value is not None and value.size:
                self._rows.setdefault(name, []).append(value[state.frame])

    def finish(self) -> Path | None:
        """Write the open take (if it has rows) and return its folder."""
        started, rows = self._started, self._rows
        self._started, self._rows = None, {}
        if started is None or not rows:
            return None
        arrays = {name: np.stack(values) for name, values in rows.items()}
        frames = next(iter(arrays.values())).shape[0]
        if any(a.shape[0] != frames for a in arrays.values()):  # a field the stream dropped mid-take
            frames = min(a.shape[0] for a in arrays.values())
            arrays = {n: a[:frames] for n, a in arrays.items()}
        zeros = np.zeros((frames, 1, 3))
        motion = Motion(STREAMED_NAME, body_lin_vel=zeros, body_ang_vel=zeros, body_indexes=list(RECORDED_BODY_INDEXES),
                        info={"recorded_from": "pose stream", "recorded_frames": f"{frames} frames"}, **arrays)
        return self._save(motion, STREAMED_NAME, started)
