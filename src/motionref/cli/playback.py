"""Play and deploy commands: ``play``, ``deploy``, ``demo``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from motionref.cli.console import fail, out, plain, require_dir, run_user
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

PANEL = "Play and deploy"








def play(
    dataset: Annotated[Path, typer.Argument(help="The dataset folder to play (motions sorted by name).")],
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
) -> None:
    """Play a dataset at 50 Hz with the stack's keys: T play, N/P next/previous, R restart, Q/E heading, I re-init, O quit."""
    from motionref.runtime.play import play as run_play

    require_dir(dataset)
    if sim:
        raise typer.Exit(play_sim_command(
            dataset, harness=harness_or_default(harness, with_policy=False), feedforward=feedforward, model=model, viewer=viewer,
            playback_input=playback_input, record_input=record_input, zmq_out=zmq_out, record=record,
            record_dir=record_dir, realtime=realtime, observations=observations, log_observations=log_observations,
        ))
    code = run_user(lambda: run_play(
        dataset, base_quat=base_quat, record_input=record_input, playback_input=playback_input,
        observations=observations, log_observations=log_observations, zmq_out=zmq_out, record=record,
        record_dir=record_dir, realtime=realtime, console=plain,
    ))
    raise typer.Exit(code)


# ---------------------------------------------------------------------------------------------
# demo
# ---------------------------------------------------------------------------------------------


def demo(
    out_dir: Annotated[Path, typer.Argument(help="Where to copy the demo dataset.")] = Path("motionref_demo"),
    force: Force = False,
) -> None:
    """Copy the bundled demo dataset, validate it, recompute its kinematics (into OUT_fk) and show it."""
    from motionref.cli.console import check_new_output
    from motionref.demo import copy_demo, run_demo

    check_new_output(out_dir.parent / f"{out_dir.name}_fk", force)  # both outputs, before writing either
    dataset = run_user(lambda: copy_demo(out_dir, force=force))
    raise typer.Exit(run_user(lambda: run_demo(dataset, out, plain, force=force)))



# ---- play --sim ----------------------------------------------------------------------------------
def play_sim_command(
    dataset: Path,
    *,
    harness: str,
    feedforward: str,
    model: Path | None,
    viewer: bool,
    playback_input: Path | None,
    record_input: Path | None,
    zmq_out: str | None,
    record: bool,
    record_dir: Path,
    realtime: bool,
    observations: str | None = None,
    log_observations: Path | None = None,
) -> int:
    """``motionref play DATASET --sim``: returns the exit code."""
    from motionref.cli.console import run_user
    from motionref.sim.play import play_sim
    from motionref.sim.simulator import FEEDFORWARDS, HARNESSES

    if observations or log_observations:
        fail("--observations / --log-observations are not available with --sim (use motionref deploy --log)")
    check_choice(harness, HARNESSES, "--harness")
    check_choice(feedforward, FEEDFORWARDS, "--feedforward")
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    return run_user(lambda: play_sim(
        dataset, harness=harness, feedforward=feedforward, model_path=model, viewer=viewer,
        playback_input=playback_input, record_input=record_input, zmq_out=zmq_out, record=record,
        record_dir=record_dir, realtime=realtime, console=plain,
    ))


# ---- deploy ----------------------------------------------------------------------------------------
def deploy_command(
    dataset: Annotated[Path, typer.Argument(help="The dataset folder (motions sorted by name).")],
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
    seconds: Annotated[float | None, typer.Option("--seconds", help="With --sim: stop after this many seconds of control (after the 3 s ramp).")] = None,
    autoplay: Annotated[bool, typer.Option("--autoplay", help="Press T when control starts and N, T whenever a motion completes.")] = False,
    realtime: Realtime = True,
) -> None:
    """Run your tracking policy (ONNX) on a dataset as the deployment stack feeds it: sim2sim with
    --sim, or on recorded robot states with --replay-states. Keys: T play, N/P next/previous,
    R restart, Q/E heading, I re-init heading, O quit (and 9 band with --sim)."""
    from motionref.cli.console import require_dir, run_user
    from motionref.sim.deploy import deploy

    require_dir(dataset)
    for path, option in ((policy, "--policy"), (encoder, "--encoder"), (obs_config, "--obs-config"),
                         (replay_states, "--replay-states"), (model, "--model")):
        if path is not None and not path.is_file():
            fail(f"{option} {path}: no such file")
    code = run_user(lambda: deploy(
        dataset, decoder=policy, obs_config=obs_config, encoder=encoder, replay_states=replay_states, sim=sim,
        harness=harness_or_default(harness, with_policy=True), model_path=model, viewer=viewer, zmq_out=zmq_out, record=record, record_dir=record_dir,
        log=log, seconds=seconds, autoplay=autoplay, realtime=realtime, console=plain,
    ))
    raise typer.Exit(code)


EXAMPLES = {
    "play": "Examples:  motionref play motionref_demo  ·  motionref play motionref_demo --sim --viewer",
    "deploy": "Examples:  motionref deploy my_dataset --policy decoder.onnx --encoder encoder.onnx --obs-config obs.yaml --sim",
    "demo": "Examples:  motionref demo  ·  motionref demo /tmp/demo --force",
}


def register(app: typer.Typer) -> None:
    for name, command in (("play", play), ("deploy", deploy_command), ("demo", demo)):
        app.command(name, rich_help_panel=PANEL, epilog=EXAMPLES[name])(command)
