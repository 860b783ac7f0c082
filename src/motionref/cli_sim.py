"""``motionref simulate`` and ``motionref deploy``: thin command wrappers, registered by `motionref.cli`.

``simulate DATASET``: every motion through the PD simulation of the G1 (`motionref.runtime.simulate`);
exit 0 when no motion has a finding, 1 otherwise, 2 usage or I/O error.

``deploy DATASET --policy DECODER.onnx [--encoder ENCODER.onnx] --obs-config CONFIG.yaml``: the
user's tracking policy on the dataset, fed by recorded robot states (``--replay-states``) or by the
simulated robot (``--sim``) (`motionref.runtime.deploy`); exit 0 done, 2 usage / input error,
130 interrupted.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

HarnessOpt = Annotated[str | None, typer.Option("--harness", help="reference (pelvis pulled to the reference root), band (hangs 1 m above the ground) or none.")]
FeedforwardOpt = Annotated[str, typer.Option("--feedforward", help="bias: add gravity/Coriolis (qfrc_bias) to the PD torque; none: PD alone.")]
ModelOpt = Annotated[Path | None, typer.Option("--model", help="A G1 MJCF instead of the bundled model (e.g. your SONIC g1_29dof.xml).")]
ZmqOpt = Annotated[str | None, typer.Option("--zmq-out", help="Publish target and measured state on topic g1_debug, e.g. tcp://127.0.0.1:5557.")]
RecordOpt = Annotated[bool, typer.Option("--record", help="Write the simulated motion (measured joints, FK bodies) into the recorder layout.")]
RecordDirOpt = Annotated[Path, typer.Option("--record-dir", help="Base folder of --record (recorded_motion/YYYYMMDD/... inside).")]


def _check_choice(value: str, choices: tuple[str, ...], option: str) -> None:
    from motionref.cli import fail

    if value not in choices:
        fail(f"{option} must be one of {', '.join(choices)} (got {value!r})")


# ---- simulate ------------------------------------------------------------------------------------
def simulate_command(
    dataset: Annotated[Path, typer.Argument(help="A dataset folder (one motion per subfolder) or one motion folder.")],
    motion: Annotated[list[str] | None, typer.Option("--motion", help="Simulate only this motion (repeatable).")] = None,
    no_harness: Annotated[bool, typer.Option("--no-harness", help="No harness: the robot stands on PD alone (same as --harness none).")] = False,
    harness: HarnessOpt = None,
    feedforward: FeedforwardOpt = "bias",
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")] = False,
    report: Annotated[Path | None, typer.Option("--report", help="Also write an HTML report to this file.")] = None,
    record: RecordOpt = False,
    record_dir: RecordDirOpt = Path("reference"),
    model: ModelOpt = None,
    jobs: Annotated[int, typer.Option("--jobs", min=1, help="Motions simulated in parallel (processes).")] = 1,
    zmq_out: ZmqOpt = None,
) -> None:
    """Simulate each motion from its first frame to its end under the stack's PD (200 Hz physics, 50 Hz
    targets) and report tracking error, torques against limits, contacts, falls and findings."""
    from motionref.cli import err, fail, out, print_json, progress_bar, require_dir, run_user
    from motionref.io.folder import discover_motions, is_motion_folder, load_motion
    from motionref.runtime.sim import FEEDFORWARDS, HARNESSES
    from motionref.runtime.sim_report import format_html, format_text
    from motionref.runtime.simulate import SimOptions, record_trace, simulate_dataset

    if no_harness and harness not in (None, "none"):
        fail("--no-harness contradicts --harness " + str(harness))
    chosen = "none" if no_harness else (harness or "reference")
    _check_choice(chosen, HARNESSES, "--harness")
    _check_choice(feedforward, FEEDFORWARDS, "--feedforward")
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    require_dir(dataset)
    folders = [dataset] if is_motion_folder(dataset) else run_user(lambda: discover_motions(dataset))
    if motion:
        known = {f.name: f for f in folders}
        unknown = [m for m in motion if m not in known]
        if unknown:
            fail(f"no motion named {', '.join(map(repr, unknown))} in {dataset}; known: {', '.join(sorted(known))}")
        folders = [known[m] for m in motion]
    if not folders:
        fail(f"{dataset}: no motions")
    motions = [run_user(lambda f=f: load_motion(f)) for f in folders]
    options = SimOptions(harness=chosen, feedforward=feedforward, model_path=None if model is None else str(model))  # type: ignore[arg-type]
    publisher = None
    if zmq_out is not None:
        import zmq

        from motionref.runtime.stream import DebugPublisher

        try:
            publisher = DebugPublisher(zmq_out)
        except (zmq.ZMQError, ValueError) as exc:
            fail(f"--zmq-out {zmq_out}: {exc}")
    try:
        with progress_bar(len(motions), "simulate") as advance:
            results = run_user(lambda: simulate_dataset(
                motions, options, jobs=jobs, keep_traces=record, publisher=publisher, on_done=advance
            ))
    finally:
        if publisher is not None:
            publisher.close()
    reports = [r for r, _ in results]
    if record:
        info = {"harness": chosen, "feedforward": feedforward}
        for source, (_, trace) in zip(motions, results, strict=True):
            assert trace is not None
            folder = run_user(lambda t=trace, s=source: record_trace(t, s, record_dir, info={"simulated_from": s.name, **info}))
            err.print(f"recorded {folder}", highlight=False)
    if report is not None:
        run_user(lambda: report.write_text(format_html(reports, f"motionref simulate {dataset}"), encoding="utf-8"))
        err.print(f"report written to {report}", highlight=False)
    if as_json:
        print_json({"motions": [r.to_json() for r in reports]})
    else:
        for r in reports:
            out.print(format_text(r), highlight=False, markup=False, soft_wrap=True)
        bad = sum(not r.ok for r in reports)
        err.print(f"{len(reports)} motion(s) simulated, {bad} with findings", highlight=False)
    raise typer.Exit(0 if all(r.ok for r in reports) else 1)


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
    from motionref.cli import err, fail, run_user
    from motionref.runtime.sim import FEEDFORWARDS, HARNESSES
    from motionref.runtime.sim_play import play_sim

    if observations or log_observations:
        fail("--observations / --log-observations are not available with --sim (use motionref deploy --log)")
    _check_choice(harness, HARNESSES, "--harness")
    _check_choice(feedforward, FEEDFORWARDS, "--feedforward")
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    return run_user(lambda: play_sim(
        dataset, harness=harness, feedforward=feedforward, model_path=model, viewer=viewer,
        playback_input=playback_input, record_input=record_input, zmq_out=zmq_out, record=record,
        record_dir=record_dir, realtime=realtime, console=err,
    ))


# ---- deploy ----------------------------------------------------------------------------------------
def deploy_command(
    dataset: Annotated[Path, typer.Argument(help="The dataset folder (motions sorted by name).")],
    policy: Annotated[Path, typer.Option("--policy", help="The decoder ONNX model (input obs_dict, output action).")],
    obs_config: Annotated[Path, typer.Option("--obs-config", help="The observation config YAML of the policy.")],
    encoder: Annotated[Path | None, typer.Option("--encoder", help="The encoder ONNX model (needed when token_state is enabled).")] = None,
    replay_states: Annotated[Path | None, typer.Option("--replay-states", help="Feed recorded robot states (CSV: tick,keys,imu_q*,gyro_*,q_*,dq_*) instead of a simulator.")] = None,
    sim: Annotated[bool, typer.Option("--sim", help="Run the policy on the simulated G1 (MuJoCo, the stack's PD).")] = False,
    harness: Annotated[str, typer.Option("--harness", help="With --sim: none (default), band (start hanging; key 9 drops) or reference.")] = "none",
    model: ModelOpt = None,
    viewer: Annotated[bool, typer.Option("--viewer", help="With --sim: show the MuJoCo viewer when a display exists.")] = False,
    zmq_out: ZmqOpt = None,
    record: RecordOpt = False,
    record_dir: RecordDirOpt = Path("reference"),
    log: Annotated[Path | None, typer.Option("--log", help="Write per-tick encoder_input, policy_input, action, q_target, motion_index, frame, playing (.npz).")] = None,
    seconds: Annotated[float | None, typer.Option("--seconds", help="With --sim: stop after this many seconds of control (after the 3 s ramp).")] = None,
    autoplay: Annotated[bool, typer.Option("--autoplay", help="Press T when control starts and N, T whenever a motion completes.")] = False,
    realtime: Annotated[bool, typer.Option("--realtime", help="Ask for SCHED_FIFO scheduling in real-time runs.")] = False,
) -> None:
    """Run your tracking policy (ONNX) on a dataset as the deployment stack feeds it: sim2sim with
    --sim, or on recorded robot states with --replay-states. Keys: T play, N/P next/previous,
    R restart, Q/E heading, I re-init heading, O quit (and 9 band with --sim)."""
    from motionref.cli import err, fail, require_dir, run_user
    from motionref.runtime.deploy import deploy

    require_dir(dataset)
    for path, option in ((policy, "--policy"), (encoder, "--encoder"), (obs_config, "--obs-config"),
                         (replay_states, "--replay-states"), (model, "--model")):
        if path is not None and not path.is_file():
            fail(f"{option} {path}: no such file")
    code = run_user(lambda: deploy(
        dataset, decoder=policy, obs_config=obs_config, encoder=encoder, replay_states=replay_states, sim=sim,
        harness=harness, model_path=model, viewer=viewer, zmq_out=zmq_out, record=record, record_dir=record_dir,
        log=log, seconds=seconds, autoplay=autoplay, realtime=realtime, console=err,
    ))
    raise typer.Exit(code)
