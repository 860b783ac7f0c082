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

from rich.console import Console
from rich.text import Text

from motionref.motion import Motion
from motionref.runtime import _fastquat as fq
from motionref.runtime.play import (
    HELP_KEYS,
    Pacer,
    RawKeyboard,
    load_motions,
    open_debug_publisher,
    run_paced_ticks,
    status_text,
    usage_error,
)
from motionref.runtime.player import KEYS, Player, TickState
from motionref.runtime.session import (
    SessionFormatError,
    SessionRow,
    SessionWriter,
    open_session_writer,
    read_session,
)
from motionref.sim.session_recorder import SimRecorder
from motionref.sim.simulator import FEEDFORWARDS, HARNESSES, Harness, Simulator
from motionref.sim.trace import (
    MotionTargets,
    ReferenceRoot,
    start_at_first_frame,
    step_tick,
)
from motionref.sim.viewer import Viewer

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

BAND_KEY = "9"
"""Toggles the elastic band (the stack simulator's key)."""

RESET_KEY = "0"
"""Puts the robot back onto the current frame's pose."""

SIM_HELP_KEYS = f"{HELP_KEYS}  9 band on/off  0 reset robot"


class SimPlayback:
    """Player + simulator (+ outputs), advanced one 50 Hz tick by `step`.

    Args:
        motions: the dataset (played sorted as given).
        sim: the simulator; reset onto the first motion's first frame here.
        publisher: ``g1_debug`` publisher (target = reference, measured = simulation).
        recorder: records the simulated takes.
        input_writer: records keys and simulated base orientation per tick.
    """

    def __init__(
        self,
        motions: Sequence[Motion],
        sim: Simulator,
        *,
        publisher: object | None = None,
        recorder: SimRecorder | None = None,
        input_writer: SessionWriter | None = None,
        warn_unknown_keys: bool = True,
    ) -> None:
        self.motions = list(motions)
        self.targets = [MotionTargets(m) for m in self.motions]
        self.player = Player(self.motions, warn_unknown_keys=warn_unknown_keys)
        self.sim = sim
        self.harness: Harness = sim.harness
        self.publisher = publisher
        self.recorder = recorder
        self.input_writer = input_writer
        self.reference = ReferenceRoot()
        self.last_state: TickState | None = None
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
        keys = self._sim_keys(keys) if keys else ""
        if keys:
            player.press(keys)
        if self.input_writer is not None:
            known = "".join(c.upper() for c in keys if c.upper() in KEYS)
            self.input_writer.write(SessionRow(player.ticks, known, fq.as_quat(self.sim.base_quat)))
        if player.exit_requested:
            return None
        reinit = player.reinit_heading
        state = player.tick(self.sim.base_quat)
        targets = self.targets[state.motion_index]
        result = step_tick(self.sim, targets, state, reinit, self.reference, None, None, self.publisher)
        if self.recorder is not None:
            self.recorder.record(targets.motion, state, self.sim, result)
        self.last_state = state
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
    *,
    harness: str = "reference",
    feedforward: str = "bias",
    model_path: str | os.PathLike[str] | None = None,
    viewer: bool = False,
    playback_input: str | os.PathLike[str] | None = None,
    record_input: str | os.PathLike[str] | None = None,
    zmq_out: str | None = None,
    record: bool = False,
    record_dir: str | os.PathLike[str] = "reference",
    rate_hz: float = 50.0,
    realtime: bool = False,
    max_ticks: int | None = None,
    motions: Sequence[Motion] | None = None,
    console: Console | None = None,
) -> int:
    """Play a dataset on the simulated robot: in real time (keyboard / viewer) or replaying a
    session's keys headlessly. Returns 0 done, 2 bad inputs, 130 interrupted."""
    out = console or Console(stderr=True)
    try:
        if harness not in HARNESSES:
            raise ValueError(f"--harness must be one of {', '.join(HARNESSES)}, got {harness!r}")
        if feedforward not in FEEDFORWARDS:
            raise ValueError(f"--feedforward must be one of {', '.join(FEEDFORWARDS)}, got {feedforward!r}")
        rows = read_session(playback_input) if playback_input is not None else None
        motions = load_motions(dataset_path, motions)
        sim = Simulator(model_path=model_path, harness=harness, feedforward=feedforward)  # type: ignore[arg-type]
        if harness == "reference" and any(m.root_pos is None or m.root_quat is None for m in motions):
            raise ValueError("--harness reference needs every motion's root pose (body_pos, body_quat)")
        window = Viewer(sim.model, sim.data, enabled=viewer and rows is None)
        if rows is None and not sys.stdin.isatty() and not window.active:
            window.close()
            raise ValueError("interactive play needs a terminal on stdin or a viewer (or use --playback-input FILE)")
    except (SessionFormatError, ValueError, OSError) as exc:
        return usage_error(out, exc)
    if window.error:
        out.print(window.error, highlight=False)
    for note in sim.notes:
        out.print(note, highlight=False)

    publisher = None
    recorder = SimRecorder(record_dir, info={"harness": harness, "feedforward": feedforward}) if record else None
    code = EXIT_OK
    t0 = time.perf_counter()
    try:
        if zmq_out is not None:
            try:
                publisher = open_debug_publisher(zmq_out)
            except ValueError as exc:
                return usage_error(out, exc)
            out.print(f"publishing g1_debug on {publisher.endpoint}", highlight=False)
        with open_session_writer(record_input) as writer:
            runtime = SimPlayback(motions, sim, publisher=publisher, recorder=recorder, input_writer=writer)
            if rows is not None:
                for row in rows:
                    if runtime.step(row.keys) is None:
                        break
            else:
                code = _interactive(runtime, window, Pacer(rate_hz, realtime=realtime), max_ticks, out)
    finally:
        window.close()
        if publisher is not None:
            publisher.close()
        saved = recorder.close() if recorder is not None else []
    elapsed = time.perf_counter() - t0
    ticks = runtime.player.ticks
    out.print(
        f"{ticks} ticks ({ticks / 50.0:.2f} s simulated) in {elapsed:.2f} s; pelvis at {sim.base_pos[2]:.3f} m",
        highlight=False,
    )
    for folder in saved:
        out.print(f"recorded {folder}", highlight=False)
    if record_input is not None:
        out.print(f"input recorded to {record_input}", highlight=False)
    return code


def _interactive(runtime: SimPlayback, window: Viewer, pacer: Pacer, max_ticks: int | None, out: Console) -> int:
    from rich.live import Live

    out.print(f"keys: {SIM_HELP_KEYS}", style="dim", highlight=False)
    try:
        with contextlib.ExitStack() as stack:
            read_keys: Callable[[], str] = lambda: ""  # noqa: E731
            if sys.stdin.isatty():
                read_keys = stack.enter_context(RawKeyboard()).read
            live = stack.enter_context(
                Live(_status(runtime, None, ""), console=out, auto_refresh=False, transient=False)
            )
            run_realtime_sim(
                runtime,
                read_keys,
                pacer=pacer,
                viewer=window if window.active else None,
                max_ticks=max_ticks,
                on_status=lambda text: live.update(text, refresh=True),
            )
    except KeyboardInterrupt:
        out.print("interrupted", highlight=False)
        return EXIT_INTERRUPTED
    return EXIT_OK
