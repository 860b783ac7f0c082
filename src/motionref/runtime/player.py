"""The deployment stack's playback state machine (keyboard mode), one tick = 1/50 s.

Implements ``RUNTIME_BEHAVIOR.md`` of the playback contract exactly:

State: ``motion_index`` (into the dataset, sorted by name), ``frame``, ``playing``, the heading
state ``(init_base_quat, delta_heading)``, ``reinit_heading`` (starts true) and
``init_ref_root_quat``.

Keys (applied before the tick that sees them; `Player.press` applies them at once, so pressing
before calling `Player.tick` is the contract's order):

====  ===========================================================================================
T     if not playing: ``playing = True`` (from the current frame)
R     ``playing = False``, ``frame = 0``, ``reinit_heading = True``
N/P   ``motion_index = (motion_index +/- 1) mod count``, ``playing = False``, ``frame = 0``,
      ``reinit_heading = True``
Q/E   ``delta_heading += pi/12`` / ``-= pi/12``
I     ``reinit_heading = True``
O     stop and exit (`Player.exit_requested` becomes true; the loop should not tick again)
====  ===========================================================================================

Keys are case-insensitive: the fixture sessions write them upper-case (the canonical form, also
what `Player.press` normalizes to), a terminal delivers lower-case. Any other character is
ignored; the first time a given character is seen the player emits one `UnknownKeyWarning`
(``warnings`` module) and `Player.press` returns False for it.

One tick (`Player.tick`):

1. take the robot base orientation ``base_quat`` (IMU, world frame, w-x-y-z);
2. heading update: if ``reinit_heading``: ``init_base_quat = base_quat``, ``delta_heading = 0``,
   ``init_ref_root_quat = root_quat[frame]``, clear the flag; then, if ``frame == 0``:
   ``init_ref_root_quat = root_quat[0]`` (``root_quat`` = quaternion column group 0);
3. snapshot the state into a `TickState` (what observations, publishing and recording use);
4. advance: if playing, ``frame += 1``; if ``frame >= T``: ``playing = False``, ``frame = 0``,
   ``reinit_heading = True`` (the motion completes and rewinds).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from motionref.motion import Motion
from motionref.runtime import _fastquat as fq
from motionref.runtime._fastquat import Quat

HEADING_STEP = math.pi / 12
"""Delta-heading change of one Q / E press (rad)."""

KEYS = "TRNPQEIO"
"""The keys the state machine knows (canonical upper-case)."""


class UnknownKeyWarning(UserWarning):
    """A key character the state machine does not know was pressed (it is ignored)."""


@dataclass(frozen=True, eq=False)
class TickState:
    """The player's state as one tick sees it: after the heading update, before the advance.

    Quaternions are (w, x, y, z) float tuples.

    Attributes:
        tick: 0-based count of ticks run by this player.
        motion_index: index of the current motion in the player's motion list.
        motion_name: its name.
        frame: the current frame (0 <= frame < num_frames).
        num_frames: T of the current motion.
        playing: whether the motion is playing.
        base_quat: robot base (pelvis IMU) orientation in the robot's world frame.
        init_base_quat: ``base_quat`` captured at the last heading re-initialisation.
        delta_heading: operator heading offset about world +Z (rad), Q/E keys.
        init_ref_root_quat: motion root orientation (motion world frame) captured at the heading
            re-initialisation (``root_quat[0]`` whenever ``frame == 0``); None when the motion has
            no ``body_quat``.
        apply_quat: the heading alignment from the motion's world frame to the robot's,
            ``Rz(delta) * heading_quat(init_base_quat) * inverse_heading_quat(init_ref_root_quat)``
            (the ``Rz(delta)`` factor only when ``delta_heading != 0``); None without ``body_quat``.
        completed: the advance step after this snapshot ended the motion (it rewound to frame 0).
    """

    tick: int
    motion_index: int
    motion_name: str
    frame: int
    num_frames: int
    playing: bool
    base_quat: Quat
    init_base_quat: Quat
    delta_heading: float
    init_ref_root_quat: Quat | None
    apply_quat: Quat | None
    completed: bool = False


def heading_alignment(init_base_quat: Quat, init_ref_root_quat: Quat, delta_heading: float) -> Quat:
    """``apply`` of the contract: maps motion-world orientations onto the robot's world.

    ``Rz(delta_heading) * heading_quat(init_base_quat) * inverse_heading_quat(init_ref_root_quat)``,
    with the ``Rz`` factor only when ``delta_heading != 0`` (rad).
    """
    apply = fq.mul(fq.heading_quat(init_base_quat), fq.inverse_heading_quat(init_ref_root_quat))
    if delta_heading != 0.0:
        apply = fq.mul(fq.z_quat(delta_heading), apply)
    return apply


class Player:
    """Keyboard-driven playback of a list of motions (the stack's normal mode).

    Args:
        motions: the dataset, in playback order (the stack sorts by name). Every motion needs at
            least one frame; ``body_quat`` is optional (without it the heading state has no
            reference root and anchor observations fail).
        warn_unknown_keys: emit one `UnknownKeyWarning` per distinct unknown key character.
    """

    def __init__(self, motions: Sequence[Motion], *, warn_unknown_keys: bool = True) -> None:
        if len(motions) == 0:
            raise ValueError("Player needs at least one motion")
        for m in motions:
            if m.frames < 1:
                raise ValueError(f"motion {m.name!r} has no frames; it cannot be played")
        self.motions: list[Motion] = list(motions)
        self._root_quats: list[np.ndarray | None] = [m.root_quat for m in self.motions]
        self.warn_unknown_keys = warn_unknown_keys
        self._warned: set[str] = set()
        self.motion_index = 0
        self.frame = 0
        self.playing = False
        self.init_base_quat: Quat = fq.IDENTITY
        self.delta_heading = 0.0
        self.reinit_heading = True
        self.init_ref_root_quat: Quat | None = None
        self.exit_requested = False
        self.ticks = 0

    # ---- views ------------------------------------------------------------------------------
    @property
    def motion(self) -> Motion:
        """The current motion."""
        return self.motions[self.motion_index]

    @property
    def num_frames(self) -> int:
        """T of the current motion."""
        return self.motion.frames

    # ---- keys -------------------------------------------------------------------------------
    def press(self, key: str) -> bool:
        """Apply key presses now (before the next tick), one per character of ``key``.

        Case-insensitive. Unknown characters are ignored (one `UnknownKeyWarning` per distinct
        character). Returns True when every character was a known key.
        """
        ok = True
        for ch in key:
            ok = self._press_one(ch) and ok
        return ok

    def _press_one(self, ch: str) -> bool:
        k = ch.upper()
        count = len(self.motions)
        if k == "T":
            if not self.playing:
                self.playing = True
        elif k == "R":
            self._stop_and_rewind()
        elif k == "N":
            self.motion_index = (self.motion_index + 1) % count
            self._stop_and_rewind()
        elif k == "P":
            self.motion_index = (self.motion_index - 1) % count
            self._stop_and_rewind()
        elif k == "Q":
            self.delta_heading += HEADING_STEP
        elif k == "E":
            self.delta_heading -= HEADING_STEP
        elif k == "I":
            self.reinit_heading = True
        elif k == "O":
            self.exit_requested = True
        else:
            if self.warn_unknown_keys and ch not in self._warned:
                self._warned.add(ch)
                warnings.warn(
                    f"unknown key {ch!r} ignored (known keys: {', '.join(KEYS)})",
                    UnknownKeyWarning,
                    stacklevel=3,
                )
            return False
        return True

    def _stop_and_rewind(self) -> None:
        self.playing = False
        self.frame = 0
        self.reinit_heading = True

    # ---- tick -------------------------------------------------------------------------------
    def tick(self, base_quat: Sequence[float] | np.ndarray) -> TickState:
        """Run one tick with the robot base orientation ``base_quat`` (w, x, y, z, world frame).

        Returns the state the tick's observations see (after the heading update, before the
        advance); the player itself has advanced when this returns.
        """
        bq = fq.as_quat(base_quat)
        root_quats = self._root_quats[self.motion_index]
        # 2. heading update
        if self.reinit_heading:
            self.init_base_quat = bq
            self.delta_heading = 0.0
            self.init_ref_root_quat = None if root_quats is None else _quat_row(root_quats, self.frame)
            self.reinit_heading = False
        if self.frame == 0 and root_quats is not None:
            self.init_ref_root_quat = _quat_row(root_quats, 0)
        if root_quats is None:
            self.init_ref_root_quat = None
        apply = (
            None
            if self.init_ref_root_quat is None
            else heading_alignment(self.init_base_quat, self.init_ref_root_quat, self.delta_heading)
        )
        motion = self.motion
        num_frames = motion.frames
        snapshot = dict(
            tick=self.ticks,
            motion_index=self.motion_index,
            motion_name=motion.name,
            frame=self.frame,
            num_frames=num_frames,
            playing=self.playing,
            base_quat=bq,
            init_base_quat=self.init_base_quat,
            delta_heading=self.delta_heading,
            init_ref_root_quat=self.init_ref_root_quat,
            apply_quat=apply,
        )
        completed = self._advance()
        self.ticks += 1
        return TickState(**snapshot, completed=completed)

    def _advance(self) -> bool:
        """Step 4: if playing, ``frame += 1``; at ``T`` rewind (True: the motion completed)."""
        if self.playing:
            self.frame += 1
            if self.frame >= self.num_frames:
                self._stop_and_rewind()
                return True
        return False


def _quat_row(root_quats: np.ndarray, frame: int) -> Quat:
    row = root_quats[frame]
    return (float(row[0]), float(row[1]), float(row[2]), float(row[3]))
