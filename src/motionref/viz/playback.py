"""`PlaybackState`: frame, play/pause, speed and loop of a viewer, as a pure class (no clock, no UI).

The viewer calls `PlaybackState.advance` with the wall-clock time elapsed since its last tick; the
state turns it into whole frames at ``fps * speed`` and keeps the remainder, so playback runs at
real time (50 Hz at speed 1) however irregular the ticks are. Every key and button of the viewer is
one method here, which is what the tests drive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from motionref.motion import FPS

SPEEDS: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
"""The speed steps of `PlaybackState.slower` / `PlaybackState.faster` (x real time)."""

MIN_SPEED = SPEEDS[0]
MAX_SPEED = SPEEDS[-1]


@dataclass
class PlaybackState:
    """Playback of one motion of ``frames`` frames at ``fps``.

    Attributes:
        frames: number of frames of the current motion (0 = nothing loaded).
        fps: frame rate (Hz) at speed 1.
        frame: current frame, 0-based, always in ``[0, frames - 1]`` (0 when empty).
        playing: whether `advance` moves the frame.
        speed: multiple of real time, in ``[MIN_SPEED, MAX_SPEED]``.
        loop: wrap to frame 0 after the last frame (else stop there).
    """

    frames: int = 0
    fps: float = FPS
    frame: int = 0
    playing: bool = False
    speed: float = 1.0
    loop: bool = True
    _carry: float = 0.0
    """Fraction of a frame accumulated by `advance` and not shown yet."""

    # ---- motion ---------------------------------------------------------------------------------
    def load(self, frames: int, fps: float = FPS) -> None:
        """Switch to a motion of ``frames`` frames: frame 0; speed, loop and playing are kept."""
        self.frames = max(int(frames), 0)
        self.fps = float(fps)
        self.frame = 0
        self._carry = 0.0
        if self.frames == 0:
            self.playing = False

    def unload(self) -> None:
        """No motion: nothing to play."""
        self.load(0)

    @property
    def last_frame(self) -> int:
        return max(self.frames - 1, 0)

    @property
    def time(self) -> float:
        """Seconds from the start of the motion to the current frame."""
        return self.frame / self.fps if self.fps else 0.0

    @property
    def duration(self) -> float:
        """Length of the motion in seconds (frames / fps)."""
        return self.frames / self.fps if self.fps else 0.0

    # ---- clock ----------------------------------------------------------------------------------
    def advance(self, dt: float) -> bool:
        """Move on by ``dt`` seconds of wall-clock time; True when the frame changed.

        At the last frame a looping state wraps to frame 0, a non-looping one stops there (and
        pauses).
        """
        if not self.playing or self.frames == 0 or dt <= 0.0:
            return False
        self._carry += dt * self.fps * self.speed
        steps = math.floor(self._carry)
        if steps <= 0:
            return False
        self._carry -= steps
        before = self.frame
        target = self.frame + steps
        if target <= self.last_frame:
            self.frame = target
        elif self.loop:
            self.frame = target % self.frames
        else:
            self.frame = self.last_frame
            self.playing = False
            self._carry = 0.0
        return self.frame != before

    # ---- controls -------------------------------------------------------------------------------
    def play(self) -> None:
        """Start playing; from frame 0 when a non-looping motion sits at its end."""
        if self.frames == 0:
            return
        if not self.loop and self.frame >= self.last_frame:
            self.frame = 0
        self.playing = True
        self._carry = 0.0

    def pause(self) -> None:
        self.playing = False
        self._carry = 0.0

    def toggle(self) -> None:
        """Play / pause (Space)."""
        if self.playing:
            self.pause()
        else:
            self.play()

    def restart(self) -> None:
        """Back to frame 0, playing state unchanged (R)."""
        self.frame = 0
        self._carry = 0.0

    def seek(self, frame: int) -> None:
        """Jump to ``frame`` (clamped to the motion)."""
        self.frame = min(max(int(frame), 0), self.last_frame)
        self._carry = 0.0

    def step(self, frames: int) -> None:
        """Pause and move by ``frames`` (negative = back); wraps when looping, else clamps (``,`` ``.``)."""
        self.pause()
        if self.frames == 0:
            return
        target = self.frame + int(frames)
        if self.loop:
            self.frame = target % self.frames
        else:
            self.frame = min(max(target, 0), self.last_frame)

    def set_speed(self, speed: float) -> None:
        """Set the speed, clamped to ``[MIN_SPEED, MAX_SPEED]``."""
        self.speed = min(max(float(speed), MIN_SPEED), MAX_SPEED)

    def faster(self) -> None:
        """The next speed step up (``]``)."""
        self.set_speed(next((s for s in SPEEDS if s > self.speed + 1e-9), MAX_SPEED))

    def slower(self) -> None:
        """The next speed step down (``[``)."""
        self.set_speed(next((s for s in reversed(SPEEDS) if s < self.speed - 1e-9), MIN_SPEED))

    def set_loop(self, loop: bool) -> None:
        self.loop = bool(loop)
