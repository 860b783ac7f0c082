"""Recording simulated takes in the stack's recorder layout (``--record`` with ``--sim``).

Like `motionref.runtime.recorder.Recorder`, a take is one uninterrupted run of played frames of
one motion (it starts at the first playing tick and ends when playback stops, the motion changes
or completes, or the recorder closes), but the folder holds what the *simulated robot* did: the
measured joint angles and velocities and the measured root pose after each tick, with body poses
and velocities by FK (`motionref.sim.simulate.trace_motion`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

from motionref.motion import Motion
from motionref.runtime.player import TickState
from motionref.sim.simulate import record_trace
from motionref.sim.simulator import Simulator, TickResult
from motionref.sim.trace import SimTrace


class SimRecorder:
    """Records the simulated robot, one folder per take.

    Args:
        base_dir: recorder base; takes go to ``<base_dir>/recorded_motion/YYYYMMDD/<name>_HHMMSS/``.
        info: extra provenance written to each take's ``info.txt``.
        clock: local time of a take's start (for tests).
    """

    def __init__(
        self,
        base_dir: str | os.PathLike[str],
        *,
        info: dict | None = None,
        clock: Callable[[], datetime] = datetime.now,
    ) -> None:
        self.base_dir = Path(base_dir)
        self.info = dict(info or {})
        self.clock = clock
        self.saved: list[Path] = []
        self._trace: SimTrace | None = None
        self._motion: Motion | None = None
        self._motion_index = -1
        self._started = datetime.now()

    def record(self, motion: Motion, state: TickState, sim: Simulator, result: TickResult) -> None:
        """Note one tick (call after the simulator ran it)."""
        if not state.playing:
            self.finish()
            return
        trace = self._trace
        if trace is not None and (self._motion_index != state.motion_index or state.frame != trace.frame[-1] + 1):
            self.finish()
            trace = None
        if trace is None:
            trace = self._trace = SimTrace(motion.name, sim.gains.effort_limit.copy())
            self._motion, self._motion_index, self._started = motion, state.motion_index, self.clock()
        trace.append(sim, state.frame, sim.q_target, result, None)
        if state.completed:
            self.finish()

    def finish(self) -> Path | None:
        """Write the open take (if any); returns its folder."""
        trace, motion = self._trace, self._motion
        self._trace, self._motion = None, None
        if trace is None or motion is None or len(trace) == 0:
            return None
        info = {"simulated_from": motion.name, **self.info}
        folder = record_trace(trace, motion, self.base_dir, started=self._started, info=info)
        self.saved.append(folder)
        return folder

    def close(self) -> list[Path]:
        """Finish the open take; returns every folder written."""
        self.finish()
        return list(self.saved)
