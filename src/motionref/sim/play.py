"""``motionref play DATASET --sim``: the playback loop with the robot simulated in real time.

The `Player` ticks at 50 Hz with the *simulated* pelvis orientation; each tick the reference
frame becomes the PD targets of the simulated G1 (`motionref.sim.trace.step_tick`).
The robot starts on the first motion's first frame. Keys: the playback keys (T R N P Q E I O,
from the terminal or the viewer window) and

- ``9``: toggle the elastic band (drop the hanging robot / catch it again, as the stack's
  simulator), ``0``: put the robot back onto the current frame's pose.

``--playback-input SESSION.csv`` replays a session's keys headlessly, as fast as possible (the
base orientation comes from the simulation, not from the file), which makes a simulated session
reproducible tick for tick. ``--record`` writes the simulated takes (`SimRecorder`),
``--record-input`` the keys and simulated base orientation per tick, ``--zmq-out`` the reference
as target and the simulated robot as measured.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from rich.text import Text

from motionref.errors import UsageError
from motionref.motion import Motion
from motionref.runtime.play import (
    HELP_KEYS,
    SILENT,
    Pacer,
    PlayerLoop,
    PlayOptions,
    Reporter,
    load_motions,
    report_recorded,
    run_interactive,
    run_outputs,
    run_paced_ticks,
    status_text,
)
from motionref.runtime.player import TickState
from motionref.runtime.session import SessionWriter, open_session_writer, read_session
from motionref.sim.session_recorder import SimRecorder
from motionref.sim.simulator import FEEDFORWARDS, HARNESSES, Harness, Simulator
from motionref.sim.trace import (
    MotionTargets,
    ReferenceRoot,
    start_at_first_frame,
    step_tick,
)
from motionref.sim.viewer import Viewer

BAND_KEY = "9"
"""Toggles the elastic band (the stack simulator's key)."""

RESET_KEY = "0"
"""Puts the robot back onto the current frame's pose."""

SIM_HELP_KEYS = f"{HELP_KEYS}  9 band on/off  0 reset robot"

NO_SIM_OBSERVATIONS = "--observations / --log-observations are not available with --sim (use motionref deploy --log)"
"""Why ``observations`` / ``log_observations`` are refused with ``--sim``."""


@dataclass(frozen=True)
class SimPlayResult:
    """What a `play_sim` run did.

    Attributes:
        ticks: 50 Hz ticks run (playing or not).
        elapsed_s: wall time of the run (s).
        pelvis_height_m: the simulated pelvis height at the end (m).
        interrupted: Ctrl-C ended it (what was written up to then is complete).
        recorded: the simulated take folders written (``record``).
    """

    ticks: int
    elapsed_s: float
    pelvis_height_m: float
    interrupted: bool = False
    recorded: tuple[Path, ...] = ()


class SimPlayback(PlayerLoop):
    """Player + simulator (+ outputs), advanced one 50 Hz tick by `step`.

    Args:
        motions: the dataset (played sorted as given).
        sim: the simulator; reset onto the first motion's first frame here.
        publisher: ``g1_debug`` publisher (target = reference, measured = simulation).
        recorder: records the simulated takes.
        input_writer: records keys and simulated base orientation per tick.
    """

    recorder: SimRecorder | None

    def __init__(
        self,
        motions: Sequence[Motion],
        sim: Simulator,
        *,
        publisher: object | None = None,
        recorder: SimRecorder | None = None,
        input_writer: SessionWriter | None = None,
    ) -> None:
        super().__init__(motions, publisher=publisher, recorder=recorder, input_writer=input_writer)
        self.targets = [MotionTargets(m) for m in self.motions]
        self.sim = sim
        self.harness: Harness = sim.harness
        self.reference = ReferenceRoot()
        start_at_first_frame(sim, self.targets[0])

    def _sim_keys(self, keys: str) -> str:
        rest = []
        for ch in keys:
            if ch == BAND_KEY:
                self.sim.set_harness("none" if self.sim.harness != "none" else ("band" if self.harness == "none" else self.harness))
                if self.sim.harness == "reference":
                    self.player.reinit_heading = True  # re-anchor the reference where the robot is
            elif ch == RESET_KEY:
                targets = self.targets[self.player.motion_index]
                frame = self.player.frame
                pos, quat = targets.initial_pose()
                if targets.has_root:
                    pos, quat = targets.root_pos[frame], targets.root_quat[frame]  # type: ignore[index]
                self.sim.reset(pos, quat, targets.q[frame])
                self.player.reinit_heading = True
            else:
                rest.append(ch)
        return "".join(rest)

    def step(self, keys: str = "") -> TickState | None:
        """Apply ``keys``, then run one tick; None once O was pressed."""
        player = self.player
        if not self.press(self._sim_keys(keys) if keys else "", self.sim.base_quat):
            return None
        reinit = player.reinit_heading
        state = player.tick(self.sim.base_quat)
        targets = self.targets[state.motion_index]
        result = step_tick(self.sim, targets, state, reinit, self.reference, None, None, self.publisher)
        if self.recorder is not None:
            self.recorder.record(targets.motion, state, self.sim, result)
        return state


def _status(runtime: SimPlayback, state: TickState | None, note: str) -> Text:
    sim = runtime.sim
    extra = f"pelvis {sim.base_pos[2]:.2f} m  harness {sim.harness}"
    return status_text(runtime.player, state, f"{extra}  {note}".strip())


def run_realtime_sim(
    runtime: SimPlayback,
    read_keys: Callable[[], str],
    *,
    pacer: Pacer,
    viewer: Viewer | None = None,
    max_ticks: int | None = None,
    on_status: Callable[[Text], None] | None = None,
    status_every: int = 5,
) -> None:
    """Tick at the pacer's rate until O (or ``max_ticks``, or the viewer window closes)."""

    def read_all_keys() -> str:
        return read_keys() + (viewer.read() if viewer is not None else "")

    def sync_viewer() -> bool:
        if viewer is None:
            return True
        if viewer.error is None and not viewer.active:
            return False  # the window was closed
        viewer.sync()
        return True

    def show_status(state: TickState, note: str) -> None:
        if on_status is not None:
            on_status(_status(runtime, state, note))

    run_paced_ticks(
        runtime.step,
        read_all_keys,
        pacer=pacer,
        max_ticks=max_ticks,
        on_status=show_status if on_status is not None else None,
        status_every=status_every,
        after_tick=sync_viewer,
    )


def play_sim(
    dataset_path: str | os.PathLike[str],
    options: PlayOptions | None = None,
    *,
    motions: Sequence[Motion] | None = None,
    reporter: Reporter | None = None,
) -> SimPlayResult:
    """Play a dataset on the simulated robot: in real time (keyboard / viewer) or replaying a
    session's keys headlessly (``options.playback_input``; None: the `PlayOptions` defaults).

    ``options.base_quat`` is not used (the simulated pelvis orientation feeds the player);
    ``observations`` / ``log_observations`` are refused. Messages go to ``reporter``. Raises
    `UsageError` for options that cannot be used, `InputError` / ``OSError`` for inputs that
    cannot be read.
    """
    say = reporter or SILENT
    options = options or PlayOptions()
    if options.observations or options.log_observations:
        raise UsageError(NO_SIM_OBSERVATIONS)
    harness, feedforward = options.harness, options.feedforward
    if harness not in HARNESSES:
        raise UsageError(f"--harness must be one of {', '.join(HARNESSES)}, got {harness!r}")
    if feedforward not in FEEDFORWARDS:
        raise UsageError(f"--feedforward must be one of {', '.join(FEEDFORWARDS)}, got {feedforward!r}")
    rows = read_session(options.playback_input) if options.playback_input is not None else None
    motions = load_motions(dataset_path, motions)
    sim = Simulator(model_path=options.model_path, harness=harness, feedforward=feedforward)  # type: ignore[arg-type]
    if harness == "reference" and any(m.root_pos is None or m.root_quat is None for m in motions):
        raise UsageError("--harness reference needs every motion's root pose (body_pos, body_quat)")
    window = Viewer(sim.model, sim.data, enabled=options.viewer and rows is None)
    if rows is None and not sys.stdin.isatty() and not window.active:
        window.close()
        raise UsageError("interactive play needs a terminal on stdin or a viewer (or use --playback-input FILE)")
    if window.error:
        say.message(window.error)
    for note in sim.notes:
        say.message(note)

    recorder = SimRecorder(options.record_dir, info={"harness": harness, "feedforward": feedforward}) if options.record else None
    interrupted = False
    t0 = time.perf_counter()
    with run_outputs(options.zmq_out, recorder, say.message) as outputs, contextlib.closing(window), \
            open_session_writer(options.record_input) as writer:
        runtime = SimPlayback(motions, sim, publisher=outputs.publisher, recorder=recorder, input_writer=writer)
        if rows is not None:
            for row in rows:
                if runtime.step(row.keys) is None:
                    break
        else:
            pacer = Pacer(options.rate_hz, realtime=options.realtime)
            interrupted = run_interactive(
                say,
                SIM_HELP_KEYS,
                _status(runtime, None, ""),
                lambda read_keys, show_status: run_realtime_sim(
                    runtime,
                    read_keys,
                    pacer=pacer,
                    viewer=window if window.active else None,
                    max_ticks=options.max_ticks,
                    on_status=show_status,
                ),
            )
    elapsed = time.perf_counter() - t0
    ticks = runtime.player.ticks
    say.message(f"{ticks} ticks ({ticks / 50.0:.2f} s simulated) in {elapsed:.2f} s; pelvis at {sim.base_pos[2]:.3f} m")
    report_recorded(say, outputs.saved, options.record_input)
    return SimPlayResult(
        ticks=ticks,
        elapsed_s=elapsed,
        pelvis_height_m=float(sim.base_pos[2]),
        interrupted=interrupted,
        recorded=tuple(outputs.saved),
    )
