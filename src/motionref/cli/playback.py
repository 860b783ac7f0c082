"""Play and deploy commands: ``play``, ``deploy``, ``demo``.

Each command checks its flags, builds the options once and makes one library call
(`motionref.runtime.play.play`, `motionref.sim.play.play_sim`, `motionref.sim.deploy.deploy`);
the library words its messages, `ConsoleReporter` prints them, and `_run_and_exit` turns the
result or the error into the exit code. The library modules are imported when a command runs,
not when the command line starts: ``sim`` and ``demo`` load MuJoCo (~0.4 s).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, NoReturn

import typer
from rich.live import Live
from rich.table import Table
from rich.text import Text

from motionref.cli.console import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    check_new_output,
    fail,
    finish,
    out,
    plain,
    require_dir,
    run_user,
    text,
)
from motionref.cli.options import (
    Feedforward,
    Force,
    Harness,
    Model,
    Realtime,
    Record,
    RecordDir,
    Viewer,
    ZmqOut,
    check_choice,
    harness_or_default,
)
from motionref.errors import MotionrefError

if TYPE_CHECKING:
    from motionref.demo import DemoCheck
    from motionref.runtime.play import PlayResult
    from motionref.sim.deploy import DeployResult
    from motionref.sim.play import SimPlayResult

PANEL = "Play and deploy"

RUN_ERRORS = (MotionrefError, ValueError, OSError)
"""What a play or deploy run raises for bad flags or inputs: ``error: ...`` and exit 2."""


class ConsoleReporter:
    """The `motionref.runtime.play.Reporter` of the commands: each message on stderr as it is
    (`plain`: never read as markup), the status line redrawn in place (rich ``Live``)."""

    def message(self, line: str | Text) -> None:
        plain.print(line)

    @contextmanager
    def status_line(self, first: Text) -> Iterator[Callable[[Text], None]]:
        with Live(first, console=plain, auto_refresh=False, transient=False) as live:
            yield lambda status: live.update(status, refresh=True)


def _run_and_exit(run: Callable[[], PlayResult | SimPlayResult | DeployResult]) -> NoReturn:
    """Make the run: exit 0 when it ended, 130 when Ctrl-C ended it; its errors (`RUN_ERRORS`)
    are ``error: message`` and exit 2."""
    try:
        result = run()
    except RUN_ERRORS as exc:
        plain.print(f"[red]error:[/red] {text(exc)}", markup=True)
        raise typer.Exit(exc.exit_code if isinstance(exc, MotionrefError) else EXIT_USAGE) from None
    raise typer.Exit(EXIT_INTERRUPTED if result.interrupted else EXIT_OK)


def play(
    dataset: Annotated[Path | None, typer.Argument(help="The dataset folder to play (motions sorted by name); none with --input.")] = None,
    base_quat: Annotated[str, typer.Option("--base-quat", help="Robot base orientation w,x,y,z (until a simulator provides it).")] = "1,0,0,0",
    record_input: Annotated[Path | None, typer.Option("--record-input", help="Write the session (keys per tick) as CSV.")] = None,
    playback_input: Annotated[Path | None, typer.Option("--playback-input", help="Replay a session CSV headless, as fast as possible.")] = None,
    observations: Annotated[str | None, typer.Option("--observations", help="Observation names, comma separated.")] = None,
    log_observations: Annotated[Path | None, typer.Option("--log-observations", help="Write per-tick state and observations (.npz).")] = None,
    zmq_out: ZmqOut = None,
    record: Record = False,
    record_dir: RecordDir = Path("reference"),
    realtime: Realtime = True,
    sim: Annotated[bool, typer.Option("--sim", help="Simulate the robot (MuJoCo, the stack's PD) in real time; its pelvis orientation feeds the player.")] = False,
    viewer: Viewer = False,
    harness: Harness = None,
    feedforward: Feedforward = "bias",
    model: Model = None,
    input_address: Annotated[str | None, typer.Option("--input", help="Play the stack's ZMQ pose stream (zmq://HOST:PORT, as motionref stream publishes it) instead of a dataset.")] = None,
    input_timeout: Annotated[float, typer.Option("--input-timeout", min=0.1, max=3600.0, help="With --input: seconds to wait for the first pose message.")] = 10.0,
) -> None:
    """Play a dataset (or the ZMQ pose stream, --input) at 50 Hz with the stack's keys: T play, N/P next/previous, R restart, Q/E heading, I re-init, O quit."""
    from motionref.runtime.play import PlayOptions
    from motionref.runtime.play import play as run_play

    if dataset is not None:
        require_dir(dataset)
    elif input_address is None:
        fail("give a DATASET folder, or --input zmq://HOST:PORT")
    if input_address is not None and sim:
        fail("--input plays the stream without --sim (deploy --input --sim runs a policy on it)")
    options = PlayOptions(
        playback_input=playback_input, record_input=record_input, zmq_out=zmq_out, record=record,
        record_dir=record_dir, realtime=realtime, base_quat=base_quat, observations=observations,
        log_observations=log_observations, harness=harness_or_default(harness, with_policy=False),
        feedforward=feedforward, model_path=model, viewer=viewer, input=input_address,
        input_timeout=input_timeout,
    )
    if not sim:
        _run_and_exit(lambda: run_play(dataset, options, reporter=ConsoleReporter()))

    from motionref.sim.play import NO_SIM_OBSERVATIONS, play_sim
    from motionref.sim.simulator import FEEDFORWARDS, HARNESSES

    if observations or log_observations:
        fail(NO_SIM_OBSERVATIONS)
    check_choice(options.harness, HARNESSES, "--harness")
    check_choice(feedforward, FEEDFORWARDS, "--feedforward")
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    _run_and_exit(lambda: play_sim(dataset, options, reporter=ConsoleReporter()))


# ---------------------------------------------------------------------------------------------
# demo
# ---------------------------------------------------------------------------------------------


def demo(
    out_dir: Annotated[Path, typer.Argument(help="Where to copy the demo dataset.")] = Path("motionref_demo"),
    force: Force = False,
) -> None:
    """Copy the bundled demo dataset, validate it, recompute its kinematics (into OUT_fk) and show it."""
    from motionref.demo import copy_demo, run_demo

    check_new_output(out_dir.parent / f"{out_dir.name}_fk", force)  # both outputs, before writing either
    dataset = run_user(lambda: copy_demo(out_dir, force=force))
    plain.print(f"demo dataset copied to {dataset}")
    result = run_user(lambda: run_demo(dataset, force=force, on_checked=_print_demo_table))
    out.print(f"recomputed FK + filtered velocities for {result.recomputed} motion(s) into {text(result.fk_dir)}")
    out.print("[green]demo OK: every motion loads in the C++ reader, has no errors and passes the physical checks[/]"
              if result.ok else "[red]demo found problems[/]")
    finish(result.ok)


def _print_demo_table(check: DemoCheck) -> None:
    """One row per motion: C++ reader verdict, frames, duration, errors, warnings, check codes."""
    table = Table(title=text(check.dataset), title_justify="left")
    for col in ("motion", "C++ reader", "frames", "duration", "errors", "warnings", "check findings"):
        table.add_column(col, justify="left" if col in ("motion", "C++ reader", "check findings") else "right")
    for r in check.reports:
        frames = r.verdict.frames or 0
        table.add_row(text(r.name), "loads" if r.compatible else "SKIPPED", str(frames), f"{frames / 50:.2f} s",
                      str(len(r.errors)), str(len(r.warnings)), ", ".join(check.check_codes.get(r.name, ())) or "none")
    out.print(table)


# ---- deploy ----------------------------------------------------------------------------------------
def deploy_command(
    dataset: Annotated[Path | None, typer.Argument(help="The dataset folder (motions sorted by name); none with --input.")] = None,
    *,
    policy: Annotated[Path, typer.Option("--policy", help="The decoder ONNX model (input obs_dict, output action).")],
    obs_config: Annotated[Path, typer.Option("--obs-config", help="The observation config YAML of the policy.")],
    encoder: Annotated[Path | None, typer.Option("--encoder", help="The encoder ONNX model (needed when token_state is enabled).")] = None,
    replay_states: Annotated[Path | None, typer.Option("--replay-states", help="Feed recorded robot states (CSV: tick,keys,imu_q*,gyro_*,q_*,dq_*) instead of a simulator.")] = None,
    sim: Annotated[bool, typer.Option("--sim", help="Run the policy on the simulated G1 (MuJoCo, the stack's PD).")] = False,
    harness: Harness = None,
    model: Model = None,
    viewer: Viewer = False,
    zmq_out: ZmqOut = None,
    record: Record = False,
    record_dir: RecordDir = Path("reference"),
    log: Annotated[Path | None, typer.Option("--log", help="Write per-tick encoder_input, policy_input, action, q_target, motion_index, frame, playing (.npz).")] = None,
    seconds: Annotated[float | None, typer.Option("--seconds", min=0.0, max=86_400.0, help="With --sim: stop after this many seconds of control (after the 3 s ramp).")] = None,
    autoplay: Annotated[bool, typer.Option("--autoplay", help="Press T when control starts and N, T whenever a motion completes.")] = False,
    realtime: Realtime = True,
    encoder_mode: Annotated[str, typer.Option("--encoder-mode", help="Mode each motion starts in: stack (0, the stack's choice), auto (2 for motions with SMPL data), g1, teleop, smpl or a mode id; a failing mode falls back to the others in file order.")] = "stack",
    compliance: Annotated[tuple[float, float, float], typer.Option("--compliance", help="vr_3point_compliance: left, right, head (clamped to 0..0.5).")] = (0.5, 0.5, 0.0),
    input_address: Annotated[str | None, typer.Option("--input", help="Play the stack's ZMQ pose stream (zmq://HOST:PORT, as motionref stream publishes it) instead of a dataset.")] = None,
    input_timeout: Annotated[float, typer.Option("--input-timeout", min=0.1, max=3600.0, help="With --input: seconds to wait for the first pose message.")] = 10.0,
) -> None:
    """Run your tracking policy (ONNX) on a dataset, or on the stack's ZMQ pose stream (--input),
    as the deployment stack feeds it: sim2sim with --sim, or on recorded robot states with
    --replay-states. Keys: T play, N/P next/previous, R restart, Q/E heading, I re-init heading,
    Z encoder mode, G/H and B/V left/right compliance +-0.1, O quit (and 9 band with --sim); with
    --input T/N/P/R/I do nothing and Q/E turn by 0.1 rad."""
    from motionref.sim.deploy import DeployOptions, deploy

    if dataset is not None:
        require_dir(dataset)
    elif input_address is None:
        fail("give a DATASET folder, or --input zmq://HOST:PORT")
    for path, option in ((policy, "--policy"), (encoder, "--encoder"), (obs_config, "--obs-config"),
                         (replay_states, "--replay-states"), (model, "--model")):
        if path is not None and not path.is_file():
            fail(f"{option} {path}: no such file")
    options = DeployOptions(
        decoder=policy, obs_config=obs_config, encoder=encoder, replay_states=replay_states, sim=sim,
        harness=harness_or_default(harness, with_policy=True), model_path=model, viewer=viewer,
        zmq_out=zmq_out, record=record, record_dir=record_dir, log=log, seconds=seconds,
        autoplay=autoplay, realtime=realtime, encoder_mode=encoder_mode, compliance=compliance,
        input=input_address, input_timeout=input_timeout,
    )
    _run_and_exit(lambda: deploy(dataset, options, reporter=ConsoleReporter()))


def stream_command(
    source: Annotated[Path, typer.Argument(help="A dataset folder or one motion folder.")],
    address: Annotated[str, typer.Option("--address", help="Bind address of the PUB socket the deploy program's SUB connects to.")] = "tcp://*:5556",
    protocol: Annotated[int, typer.Option("--protocol", help="1: joint_pos/joint_vel, 2: smpl_joints/smpl_pose, 3: both (always frame_index, body_quat).")] = 1,
    chunk: Annotated[int, typer.Option("--chunk", help="Frames per message (the last N up to the current frame).")] = 5,
    realtime: Annotated[bool, typer.Option("--realtime/--no-realtime", help="Pace at 50 Hz by the clock, or send as fast as possible.")] = True,
    wait: Annotated[bool, typer.Option("--wait-for-subscriber", help="Hold the first message until a subscriber has connected.")] = False,
    loop: Annotated[bool, typer.Option("--loop", help="Start again after the last motion (Ctrl-C stops).")] = False,
) -> None:
    """Publish motions in the SONIC stack's ZMQ pose stream (topic pose, 1280-byte JSON header,
    raw little-endian arrays), 50 Hz, as the deploy program's --input-type zmq reads it."""
    from motionref.io import load_dataset, load_motion
    from motionref.io.folder import is_motion_folder
    from motionref.runtime.pose_stream import StreamOptions, stream_motions

    require_dir(source)
    options = StreamOptions(address=address, protocol=protocol, chunk=chunk, realtime=realtime,
                            wait_for_subscriber=wait, loop=loop)
    try:
        motions = [load_motion(source)] if is_motion_folder(source) else load_dataset(source)
        result = stream_motions(motions, options)
    except RUN_ERRORS as exc:
        fail(str(exc))
    plain.print(text(f"{result.messages} messages of {result.motions} motion(s) published on {address}"))
    raise typer.Exit(EXIT_INTERRUPTED if result.interrupted else EXIT_OK)


def observations_command() -> None:
    """Print every observation term the SONIC deploy stack registers, with its dimension
    (token_state: the encoder's dimension, 64 in the release)."""
    from motionref.runtime.policy_config import known_terms, parse_term

    for name in known_terms():
        out.print(text(f"{name}\t{parse_term(name, 64).dimension}"))


EXAMPLES = {
    "play": "Examples:  motionref play motionref_demo  ·  motionref play motionref_demo --sim --viewer",
    "deploy": "Examples:  motionref deploy my_dataset --policy decoder.onnx --encoder encoder.onnx --obs-config obs.yaml --sim",
    "demo": "Examples:  motionref demo  ·  motionref demo /tmp/demo --force",
    "stream": "Examples:  motionref stream my_dataset  ·  motionref stream my_dataset --protocol 3 --address tcp://*:5556",
    "observations": "Examples:  motionref observations  ·  motionref observations | grep smpl",
}


def register(app: typer.Typer) -> None:
    for name, command in (("play", play), ("deploy", deploy_command), ("demo", demo),
                          ("stream", stream_command), ("observations", observations_command)):
        app.command(name, rich_help_panel=PANEL, epilog=EXAMPLES[name])(command)
