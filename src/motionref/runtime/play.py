"""``motionref play DATASET``: the interactive (or scripted) 50 Hz playback loop.

Interactive mode reads the keyboard in a raw-ish terminal mode (no line buffering, no echo; the
terminal is restored on every exit path, Ctrl-C included), ticks the `Player` in real time at
50 Hz with a fixed robot base orientation (``--base-quat``; there is no IMU here), and shows a
live status line. Scripted mode (``--playback-input``) replays a session CSV headlessly, as fast
as possible. Both can log observations (``--log-observations``), publish the ``g1_debug`` stream
(``--zmq-out``), record played takes (``--record``) and record the input (``--record-input``).

`play` takes a `PlayOptions` and returns a `PlayResult` (``interrupted`` when Ctrl-C ended it);
bad arguments or inputs raise (`motionref.errors.UsageError`, `~motionref.errors.InputError`,
``OSError``). It prints nothing: its messages (the status line, what was written) go to a
`Reporter`, which the command line prints. The pieces the simulated loops share
(`motionref.sim.play`, `motionref.sim.deploy`) are here too: `PlayerLoop`, `Pacer`,
`RawKeyboard`, `run_interactive`, `run_outputs`.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TextIO

import numpy as np
from rich.text import Text

from motionref.errors import InputError, UsageError
from motionref.io import load_dataset
from motionref.motion import Motion
from motionref.runtime import _fastquat as fq
from motionref.runtime.observations import ObservationComputer
from motionref.runtime.player import KEYS, Player, TickState
from motionref.runtime.pose_input import PoseSubscriber, StreamedMotion, StreamPlayer
from motionref.runtime.recorder import Recorder, StreamRecorder
from motionref.runtime.session import (
    ObservationLog,
    SessionRow,
    SessionWriter,
    open_session_writer,
    read_session,
)

if TYPE_CHECKING:
    from contextlib import AbstractContextManager

    from motionref.runtime.stream import DebugPublisher

RATE_HZ = 50.0
"""The stack's control rate (Hz)."""

HELP_KEYS = "T play  R rewind  N/P next/prev  Q/E heading ±15°  I re-init heading  O quit"

PathArg = str | os.PathLike[str]


# ---- options, result, messages ----------------------------------------------------------------------
@dataclass(frozen=True)
class PlayOptions:
    """How a dataset is played: the ``motionref play`` flags, for `play` and (``--sim``)
    `motionref.sim.play.play_sim`.

    Attributes:
        playback_input: replay this session CSV headlessly, as fast as possible (None: an
            interactive run, keys from the terminal at ``rate_hz``).
        record_input: write the input (keys and base orientation per tick) to this session CSV.
        zmq_out: publish ``g1_debug`` on this ZMQ address (``tcp://*:5557``, ``5557``...).
        record: record the played takes under ``<record_dir>/recorded_motion/YYYYMMDD/``.
        record_dir: base folder of ``record`` (the stack's is ``reference``).
        rate_hz: tick rate of an interactive run (Hz; default the stack's 50).
        realtime: ask for ``SCHED_FIFO`` scheduling during an interactive run (Linux, needs the
            privilege; skipped without it) for lower tick jitter on a loaded machine.
        max_ticks: stop an interactive run after this many ticks (None: until O or Ctrl-C).
        base_quat: without ``--sim``: the fixed robot base orientation, ``"w,x,y,z"`` or 4
            numbers (normalized; default identity). The simulation provides it with ``--sim``.
        observations: without ``--sim``: observation names (``"A,B"`` or a list) computed each
            tick.
        log_observations: without ``--sim``: ``np.savez`` file with ``motion_index``, ``frame``,
            ``playing`` and one (ticks, dim) array per observation name.
        harness: ``--sim``: ``reference`` (pelvis pulled to the reference root; default),
            ``band`` (hangs 1 m above the ground) or ``none``.
        feedforward: ``--sim``: ``bias`` (gravity/Coriolis added to the PD torque; default) or
            ``none``.
        model_path: ``--sim``: a G1 MJCF instead of the bundled model (None: bundled).
        viewer: ``--sim``: show the MuJoCo viewer in an interactive run when a display exists.
        input: without ``--sim``: play the stack's ZMQ pose stream from this address
            (``zmq://HOST:PORT``, `motionref.runtime.pose_input`) instead of a dataset; a
            replayed session is then paced at 50 Hz and ``record`` records the streamed motion.
        input_timeout: seconds to wait for the first pose message (s).
    """

    playback_input: PathArg | None = None
    record_input: PathArg | None = None
    zmq_out: str | None = None
    record: bool = False
    record_dir: PathArg = "reference"
    rate_hz: float = RATE_HZ
    realtime: bool = False
    max_ticks: int | None = None
    base_quat: str | Sequence[float] = (1.0, 0.0, 0.0, 0.0)
    observations: str | Sequence[str] | None = None
    log_observations: PathArg | None = None
    harness: str = "reference"
    feedforward: str = "bias"
    model_path: PathArg | None = None
    viewer: bool = False
    input: str | None = None
    input_timeout: float = 10.0


@dataclass(frozen=True)
class PlayResult:
    """What a `play` run did.

    Attributes:
        ticks: 50 Hz ticks run (playing or not).
        elapsed_s: wall time of the run (s).
        interrupted: Ctrl-C ended it (what was written up to then is complete).
        jitter: tick wake-up lateness of an interactive run (None when a session was replayed).
        realtime_granted: ``SCHED_FIFO`` scheduling was granted (``realtime``).
        recorded: the take folders written (``record``).
    """

    ticks: int
    elapsed_s: float
    interrupted: bool = False
    jitter: JitterStats | None = None
    realtime_granted: bool = False
    recorded: tuple[Path, ...] = ()


class Reporter(Protocol):
    """Where a run's messages go: the library words them, the caller shows them (the command
    line prints them on stderr as they are, never as markup). Without one, a run says nothing."""

    def message(self, line: str | Text) -> None:
        """One line: a note, progress, a summary line (a `Text` where part of it is styled)."""

    def status_line(self, first: Text) -> AbstractContextManager[Callable[[Text], None]]:
        """A line redrawn in place while a real-time loop runs (``first`` until the first
        update); yields the function that redraws it."""


class SilentReporter:
    """The `Reporter` that shows nothing (the default of `play`, `play_sim`, `deploy`)."""

    def message(self, line: str | Text) -> None:
        pass

    @contextlib.contextmanager
    def status_line(self, first: Text) -> Iterator[Callable[[Text], None]]:
        yield lambda text: None


SILENT = SilentReporter()


# ---- argument helpers ---------------------------------------------------------------------------
def parse_base_quat(value: str | Sequence[float] | np.ndarray) -> fq.Quat:
    """``"w,x,y,z"`` (or 4 numbers) -> a unit quaternion; `UsageError` when not 4 finite numbers."""
    if isinstance(value, str):
        parts = [p for p in value.replace(" ", ",").split(",") if p]
        try:
            numbers = [float(p) for p in parts]
        except ValueError:
            raise UsageError(f"--base-quat must be 4 numbers w,x,y,z, got {value!r}") from None
    else:
        numbers = [float(v) for v in value]
    if len(numbers) != 4:
        raise UsageError(f"--base-quat must be 4 numbers w,x,y,z, got {len(numbers)}")
    q = fq.as_quat(numbers)
    if math.sqrt(sum(v * v for v in q)) < 1e-9:
        raise UsageError("--base-quat must not be the zero quaternion")
    return fq.normalize(q)


def parse_observation_names(value: str | Sequence[str] | None) -> list[str]:
    """``"A,B"`` or a list of names -> a list of names (empty for None / "")."""
    if value is None:
        return []
    items = value.split(",") if isinstance(value, str) else list(value)
    out: list[str] = []
    for item in items:
        out.extend(p.strip() for p in str(item).split(",") if p.strip())
    return out


# ---- real-time pacing ---------------------------------------------------------------------------
@dataclass(frozen=True)
class JitterStats:
    """Tick wake-up lateness against the ideal schedule (ms), over ``ticks`` ticks."""

    ticks: int
    p50_ms: float
    p99_ms: float
    max_ms: float
    overruns: int

    def __str__(self) -> str:
        return (
            f"{self.ticks} ticks, tick jitter p50 {self.p50_ms:.3f} ms, p99 {self.p99_ms:.3f} ms, "
            f"max {self.max_ms:.3f} ms, {self.overruns} overruns"
        )


class Pacer:
    """Fixed-rate scheduler: `wait` returns at ``start + k / rate_hz`` for tick k.

    Sleeps until ``spin_s`` before the deadline, then spins on ``time.perf_counter`` (a
    sub-millisecond wake-up without a real-time kernel). If a tick is more than one period late
    the schedule restarts from now (counted as an overrun) instead of bursting to catch up.

    Args:
        rate_hz: tick rate (Hz).
        spin_s: how long before each deadline to stop sleeping and spin (s).
        realtime: between `start` and `stop`, ask the OS for ``SCHED_FIFO`` scheduling (Linux;
            needs the privilege, silently skipped without it). It removes most scheduler
            latency on a loaded machine; `realtime_granted` tells whether it was granted.
    """

    def __init__(self, rate_hz: float = RATE_HZ, *, spin_s: float = 0.001, realtime: bool = False) -> None:
        if rate_hz <= 0:
            raise UsageError(f"rate must be positive, got {rate_hz}")
        self.period = 1.0 / rate_hz
        self.spin_s = spin_s
        self.realtime = realtime
        self.realtime_active = False
        self.realtime_granted = False
        self.lateness: list[float] = []
        self.overruns = 0
        self._next: float | None = None
        self._saved_policy: tuple[int, int] | None = None

    def start(self) -> None:
        """Make now the deadline of tick 0 (and raise the scheduling class if asked)."""
        if self.realtime and self._saved_policy is None:
            self._enter_realtime()
        self._next = time.perf_counter()

    def stop(self) -> None:
        """Restore the scheduling class `start` changed."""
        if self._saved_policy is not None:
            policy, priority = self._saved_policy
            with contextlib.suppress(OSError, AttributeError):
                os.sched_setscheduler(0, policy, os.sched_param(priority))
            self._saved_policy = None
            self.realtime_active = False

    def _enter_realtime(self) -> None:
        try:
            saved = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        except (OSError, AttributeError):  # not permitted / not Linux
            return
        self._saved_policy = saved
        self.realtime_active = self.realtime_granted = True

    def wait(self) -> float:
        """Block until the next tick's deadline; returns the wake-up lateness (s)."""
        if self._next is None:  # not started: this call is tick 0
            self.start()
            return 0.0
        self._next += self.period
        remaining = self._next - time.perf_counter()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        now = time.perf_counter()
        while now < self._next:
            now = time.perf_counter()
        late = now - self._next
        self.lateness.append(late)
        if late > self.period:
            self.overruns += 1
            self._next = now
        return late

    def stats(self) -> JitterStats:
        """Percentiles of the lateness of every tick that waited for its deadline."""
        late = np.asarray(self.lateness, dtype=np.float64) * 1e3
        if late.size == 0:
            return JitterStats(0, 0.0, 0.0, 0.0, self.overruns)
        return JitterStats(
            int(late.size),
            float(np.percentile(late, 50)),
            float(np.percentile(late, 99)),
            float(late.max()),
            self.overruns,
        )


# ---- terminal keyboard ---------------------------------------------------------------------------
class RawKeyboard:
    """Non-blocking single-key input from a terminal (context manager).

    Turns off line buffering and echo (``tty.setcbreak``: Ctrl-C still raises
    KeyboardInterrupt) and restores the saved terminal attributes on exit, whatever the cause.
    """

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stdin
        self.fd = self.stream.fileno()
        self._saved: list | None = None

    def __enter__(self) -> RawKeyboard:
        import termios  # POSIX only: imported here so that the module imports everywhere
        import tty

        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd, termios.TCSADRAIN)  # keep keys typed while loading
        return self

    def __exit__(self, *exc: object) -> None:
        import termios

        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            self._saved = None

    def read(self) -> str:
        """Every character typed since the last call ("" if none); never blocks."""
        chunks: list[str] = []
        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 64)
            if not data:
                break
            chunks.append(data.decode("utf-8", errors="replace"))
        return "".join(chunks)


# ---- the loop core ---------------------------------------------------------------------------
class PlayerLoop:
    """The player of a run and the outputs its ticks feed: what every playback loop shares
    (`PlaybackRuntime`, `motionref.sim.play.SimPlayback`, `motionref.sim.deploy.DeployRuntime`).

    Args:
        motions: the dataset.
        publisher: a `motionref.runtime.stream.DebugPublisher` (``g1_debug`` each tick).
        recorder: records the played takes.
        input_writer: a `SessionWriter` recording the input (keys, base orientation) per tick.
    """

    def __init__(
        self,
        motions: Sequence[Motion],
        *,
        publisher: object | None = None,
        recorder: object | None = None,
        input_writer: SessionWriter | None = None,
    ) -> None:
        self.motions = list(motions)
        self.player = Player(self.motions)
        self.publisher = publisher
        self.recorder = recorder
        self.input_writer = input_writer

    def press(self, keys: str, base_quat: Sequence[float] | np.ndarray) -> bool:
        """Press ``keys`` and record them with ``base_quat`` (the orientation the tick reads);
        False once O was pressed: the loop ends without ticking again."""
        player = self.player
        if keys:
            player.press(keys)
        if self.input_writer is not None:
            known = "".join(c.upper() for c in keys if c.upper() in KEYS)
            self.input_writer.write(SessionRow(player.ticks, known, fq.as_quat(base_quat)))
        return not player.exit_requested


class PlaybackRuntime(PlayerLoop):
    """One playback run: player, observations, and the optional outputs, ticked by `step`.

    Args:
        motions: the dataset.
        observation_names: terms to compute each tick (needed for ``log``).
        publisher, recorder (a `Recorder`), input_writer: as `PlayerLoop`.
        log: an `ObservationLog` (state and observations per tick).
        stream: the pose stream whose newest message is merged before each tick (its player
            plays the streamed motion, motion 0).
    """

    recorder: Recorder | StreamRecorder | None

    def __init__(
        self,
        motions: Sequence[Motion],
        observation_names: Sequence[str] = (),
        *,
        publisher: object | None = None,
        recorder: Recorder | StreamRecorder | None = None,
        input_writer: SessionWriter | None = None,
        log: ObservationLog | None = None,
        stream: StreamedMotion | None = None,
    ) -> None:
        super().__init__(motions, publisher=publisher, recorder=recorder, input_writer=input_writer)
        self.computer = ObservationComputer(self.motions, observation_names)
        self.computer.check()
        self.log = log
        self.stream = stream
        if stream is not None and stream.player is not None:
            self.player = stream.player
            self.computer.vr_input = stream.vr

    def step(self, keys: str, base_quat: Sequence[float] | np.ndarray) -> TickState | None:
        """Press ``keys``, then tick; returns the tick's state, or None once O was pressed."""
        if self.stream is not None and (result := self.stream.update(0)) is not None:
            self.motions[0] = result.motion
            self.computer.replace_motion(0, result.motion)
            self.computer.vr_input = self.stream.vr
        if not self.press(keys, base_quat):
            return None
        state = self.player.tick(base_quat)
        motion = self.motions[state.motion_index]
        self.computer.span = 0
        values = self.computer.compute(state) if self.log is not None and self.computer.names else {}
        if isinstance(self.player, StreamPlayer):
            if self.log is None and self.computer.names:
                self.computer.compute(state)  # W: the widest window the terms read
            self.player.advance(self.computer.span)
        if self.log is not None:
            self.log.append(state.motion_index, state.frame, state.playing, values)
        if self.publisher is not None:
            self.publisher.publish(motion, state)  # type: ignore[attr-defined]
        if self.recorder is not None:
            self.recorder.record(motion, state)
        return state


def status_text(player: Player, state: TickState | None, note: str = "") -> Text:
    """The live status line: motion, frame/T, playing, delta heading (deg), last warning."""
    motion = player.motion
    frame = state.frame if state is not None else player.frame
    playing = state.playing if state is not None else player.playing
    text = Text()
    text.append(f"{motion.name}", style="bold")
    text.append(f" [{player.motion_index + 1}/{len(player.motions)}]  ")
    text.append(f"frame {frame:>4}/{motion.frames}  ")
    text.append("▶ playing" if playing else "■ stopped", style="green" if playing else "yellow")
    text.append(f"  Δheading {math.degrees(player.delta_heading):+6.1f}°")
    if note:
        text.append(f"  {note}", style="red")
    return text


def run_realtime(
    runtime: PlaybackRuntime,
    read_keys: Callable[[], str],
    base_quat: fq.Quat,
    *,
    pacer: Pacer,
    max_ticks: int | None = None,
    on_status: Callable[[Text], None] | None = None,
    status_every: int = 5,
) -> None:
    """Tick ``runtime`` at the pacer's rate until O is pressed or ``max_ticks`` ticks ran."""

    def step(keys: str) -> TickState | None:
        return runtime.step(keys, base_quat)

    def show_status(state: TickState, note: str) -> None:
        if on_status is not None:
            on_status(status_text(runtime.player, state, note))

    run_paced_ticks(
        step,
        read_keys,
        pacer=pacer,
        max_ticks=max_ticks,
        on_status=show_status if on_status is not None else None,
        status_every=status_every,
    )


def run_paced_ticks(
    step: Callable[[str], TickState | None],
    read_keys: Callable[[], str],
    *,
    pacer: Pacer,
    max_ticks: int | None = None,
    on_status: Callable[[TickState, str], None] | None = None,
    status_every: int = 5,
    after_tick: Callable[[], bool] | None = None,
) -> None:
    """The real-time loop core: each pacer tick, ``step(read_keys())``.

    Stops when ``step`` returns None (O pressed), after ``max_ticks`` ticks, or when
    ``after_tick`` (called after every tick) returns False; a Ctrl-C read as a character raises
    KeyboardInterrupt. Warnings raised meanwhile are caught: the last one is the note passed
    with the tick's state to ``on_status`` every ``status_every`` ticks.
    """
    pacer.start()
    ticks = 0
    note = ""
    with contextlib.ExitStack() as stack:
        stack.callback(pacer.stop)
        caught = stack.enter_context(warnings.catch_warnings(record=True))
        warnings.simplefilter("always")
        while max_ticks is None or ticks < max_ticks:
            pacer.wait()
            keys = read_keys()
            if "\x03" in keys:  # Ctrl-C delivered as a character
                raise KeyboardInterrupt
            state = step(keys)
            if state is None:
                break
            ticks += 1
            if after_tick is not None and not after_tick():
                break
            if caught:
                note = str(caught[-1].message)
                caught.clear()
            if on_status is not None and ticks % status_every == 0:
                on_status(state, note)


def run_interactive(
    reporter: Reporter,
    help_keys: str,
    first_status: Text,
    loop: Callable[[Callable[[], str], Callable[[Text], None]], None],
) -> bool:
    """The frame of an interactive run: the keys help, the terminal's keyboard in raw mode (when
    stdin is a terminal), the live status line, around ``loop(read_keys, show_status)``.

    Returns True when Ctrl-C interrupted the loop (reported as ``interrupted``), else False.
    """
    reporter.message(Text(f"keys: {help_keys}", style="dim"))
    try:
        with contextlib.ExitStack() as stack:
            read_keys: Callable[[], str] = lambda: ""  # noqa: E731
            if sys.stdin.isatty():
                read_keys = stack.enter_context(RawKeyboard()).read
            show_status = stack.enter_context(reporter.status_line(first_status))
            loop(read_keys, show_status)
    except KeyboardInterrupt:
        reporter.message("interrupted")
        return True
    return False


def load_motions(dataset_path: PathArg | None, motions: Sequence[Motion] | None = None) -> list[Motion]:
    """The motions to play: ``motions`` when given, else the dataset at ``dataset_path``.

    Raises `InputError` when there is no motion (and what `motionref.io.load_dataset` raises).
    """
    if motions is None:
        motions = load_dataset(dataset_path)  # type: ignore[arg-type]
    if not motions:
        raise InputError(f"{dataset_path}: no motions to play")
    return list(motions)


def open_debug_publisher(address: str) -> DebugPublisher:
    """A ``g1_debug`` publisher bound on ``address`` (the ``--zmq-out`` option).

    Raises `UsageError` ``"--zmq-out ADDRESS: reason"`` when the address is malformed or cannot
    be bound.
    """
    # pyzmq and msgpack load only when a run publishes
    import zmq

    from motionref.runtime.stream import DebugPublisher

    try:
        return DebugPublisher(address)
    except (zmq.ZMQError, ValueError) as exc:
        raise UsageError(f"--zmq-out {address}: {exc}") from exc


class TakeRecorder(Protocol):
    """What `run_outputs` needs of a take recorder (`Recorder`, `motionref.sim.session_recorder.SimRecorder`)."""

    def close(self) -> list[Path]: ...


@dataclass
class RunOutputs:
    """The outputs around one run (`run_outputs`): the ``--zmq-out`` publisher (None without
    it) and, once the run ended, the take folders the recorder wrote."""

    publisher: DebugPublisher | None = None
    saved: list[Path] = field(default_factory=list)


@contextlib.contextmanager
def run_outputs(
    zmq_out: str | None, recorder: TakeRecorder | None, announce: Callable[[str], None] | None = None
) -> Iterator[RunOutputs]:
    """Open the ``--zmq-out`` publisher (said to ``announce``) for the run, close it after,
    whatever happened, and close the take ``recorder`` (its folders are then ``saved``)."""
    outputs = RunOutputs()
    try:
        if zmq_out is not None:
            outputs.publisher = open_debug_publisher(zmq_out)
            if announce is not None:
                announce(f"publishing g1_debug on {outputs.publisher.endpoint}")
        yield outputs
    finally:
        if outputs.publisher is not None:
            outputs.publisher.close()
        if recorder is not None:
            outputs.saved = recorder.close()


def report_recorded(reporter: Reporter, saved: Sequence[Path], record_input: PathArg | None = None) -> None:
    """The closing lines of a run that recorded: each take folder, then the input file."""
    for folder in saved:
        reporter.message(f"recorded {folder}")
    if record_input is not None:
        reporter.message(f"input recorded to {record_input}")


def play(
    dataset_path: PathArg | None,
    options: PlayOptions | None = None,
    *,
    motions: Sequence[Motion] | None = None,
    reporter: Reporter | None = None,
) -> PlayResult:
    """Play a dataset interactively (keyboard, 50 Hz) or replay a session headlessly.

    Args:
        dataset_path: dataset folder (motion folders), played sorted by name (None with
            ``options.input``: the streamed motion).
        options: how (`PlayOptions`; None: the defaults; its ``--sim`` fields are not used here).
        motions: already loaded motions (skips loading ``dataset_path``).
        reporter: where the messages go (the status line, the summary); default none.

    Returns what the run did; ``interrupted`` when Ctrl-C ended it. Raises `UsageError` for
    options that cannot be used, `InputError` / ``OSError`` for inputs that cannot be read
    (before anything is written).
    """
    say = reporter or SILENT
    options = options or PlayOptions()
    names = parse_observation_names(options.observations)
    quat = parse_base_quat(options.base_quat)
    rows = read_session(options.playback_input) if options.playback_input is not None else None
    tty_error = "interactive play needs a terminal on stdin (or use --playback-input FILE)"
    if options.input is None:
        motions = load_motions(dataset_path, motions)
        if rows is None and not sys.stdin.isatty():
            raise UsageError(tty_error)
        return _play(motions, names, quat, rows, options, say)
    if rows is None and not sys.stdin.isatty():
        raise UsageError(tty_error)
    if dataset_path is not None or motions is not None:
        raise UsageError("--input plays the streamed motion: give no DATASET with it")
    if options.input_timeout <= 0:
        raise UsageError(f"--input-timeout must be positive, got {options.input_timeout}")
    with PoseSubscriber(options.input) as subscriber:
        stream = StreamedMotion(subscriber)
        say.message(f"waiting for the pose stream on {subscriber.endpoint}")
        stream.wait_first(options.input_timeout)
        assert stream.player is not None
        return _play([stream.player.motion], names, quat, rows, options, say, stream)


def _play(
    motions: list[Motion], names: list[str], quat: fq.Quat, rows: list[SessionRow] | None, options: PlayOptions,
    say: Reporter, stream: StreamedMotion | None = None,
) -> PlayResult:
    """The run of `play` once the motions are there."""
    computer = ObservationComputer(motions, names)
    computer.check()  # every motion has the data the terms need
    log = ObservationLog(computer.dimensions) if options.log_observations else None

    pacer: Pacer | None = None
    interrupted = False
    t0 = time.perf_counter()
    recorder: Recorder | StreamRecorder | None = None
    if options.record:
        recorder = Recorder(options.record_dir) if stream is None else StreamRecorder(options.record_dir)
    with run_outputs(options.zmq_out, recorder, say.message) as outputs, \
            open_session_writer(options.record_input) as writer:
        runtime = PlaybackRuntime(
            motions, names, publisher=outputs.publisher, recorder=recorder, input_writer=writer, log=log,
            stream=stream,
        )
        if rows is not None:
            paced = Pacer(options.rate_hz) if stream is not None else None
            for row in rows:
                if paced is not None:
                    paced.wait()
                if runtime.step(row.keys, row.base_quat) is None:
                    break
        else:
            pacer = Pacer(options.rate_hz, realtime=options.realtime)
            interrupted = run_interactive(
                say,
                HELP_KEYS,
                status_text(runtime.player, None),
                lambda read_keys, show_status: run_realtime(
                    runtime, read_keys, quat, pacer=pacer, max_ticks=options.max_ticks, on_status=show_status
                ),
            )
    elapsed = time.perf_counter() - t0
    ticks = runtime.player.ticks
    jitter = None
    if pacer is None:
        per_tick = 1e6 * elapsed / ticks if ticks else 0.0
        say.message(f"replayed {ticks} ticks in {elapsed:.3f} s ({per_tick:.1f} µs/tick)")
    else:
        jitter = pacer.stats()
        sched = " (SCHED_FIFO)" if pacer.realtime_granted else ""
        say.message(f"{jitter}{sched}")
    if log is not None and options.log_observations is not None:
        log.save(options.log_observations)
        say.message(f"observations logged to {options.log_observations}")
    report_recorded(say, outputs.saved, options.record_input)
    return PlayResult(
        ticks=ticks,
        elapsed_s=elapsed,
        interrupted=interrupted,
        jitter=jitter,
        realtime_granted=pacer is not None and pacer.realtime_granted,
        recorded=tuple(outputs.saved),
    )
