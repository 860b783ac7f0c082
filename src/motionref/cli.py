"""The ``motionref`` command line: a thin typer layer over the library.

Exit codes everywhere: 0 ok, 1 findings (or skipped motions), 2 usage or I/O error.
Machine-readable output (``--json``) goes to stdout alone; messages and progress go to stderr.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, NoReturn, TypeVar

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from motionref.io.folder import MotionFormatError, MotionIOError
from motionref.io.safe_pickle import PickleLoadError, UnsafePickleError
from motionref.motion import FPS

app = typer.Typer(
    name="motionref",
    help="Reference motions for the SONIC G1 deployment stack (29 joints, 50 Hz): "
    "validate, inspect, convert, compute kinematics.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
err = Console(stderr=True, soft_wrap=True)
out = Console()

T = TypeVar("T")

USER_ERRORS: tuple[type[BaseException], ...] = (
    MotionIOError,
    MotionFormatError,
    UnsafePickleError,
    PickleLoadError,
    FileNotFoundError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
    ValueError,
)


def fail(message: str, code: int = 2) -> NoReturn:
    err.print(f"[bold red]error:[/] {message}", highlight=False)
    raise typer.Exit(code)


def run_user(fn: Callable[[], T]) -> T:
    """Run ``fn``; a user mistake (bad path, bad file) becomes a message and exit 2, not a traceback."""
    try:
        return fn()
    except USER_ERRORS as exc:
        fail(str(exc))


@contextmanager
def progress_bar(total: int, label: str) -> Iterator[Callable[[str], None]]:
    """A rich progress bar on stderr; yields ``advance(name)``. Hidden for tiny jobs."""
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[item]}"),
        console=err,
        transient=True,
        disable=total < 2,
    ) as progress:
        task = progress.add_task(label, total=total, item="")

        def advance(name: str) -> None:
            progress.update(task, advance=1, item=name)

        yield advance


def print_json(data: Any) -> None:
    sys.stdout.write(json.dumps(data, indent=1, allow_nan=False, default=_json_default) + "\n")
    sys.stdout.flush()


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


def require_dir(path: Path) -> Path:
    if not path.exists():
        fail(f"{path}: no such directory")
    if not path.is_dir():
        fail(f"{path}: not a directory")
    return path


# ---------------------------------------------------------------------------------------------
# validate / info
# ---------------------------------------------------------------------------------------------


@app.command()
def validate(
    path: Annotated[Path, typer.Argument(help="A dataset folder (one motion per subfolder) or one motion folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")] = False,
) -> None:
    """Predict the C++ reader's verdict for every motion, then list what it lets through.

    `compatible` = the deployment stack loads the motion (with the shapes shown); `errors` =
    damage a careful reader refuses (NaN, shifted rows, missing header, non-unit quaternions...).
    Exit 0 when every motion is compatible and error-free, 1 otherwise, 2 for a bad path.
    """
    from motionref.validate import validate as run_validate

    require_dir(path)
    reports = run_user(lambda: run_validate(path))
    if as_json:
        print_json({"motions": [r.to_json() for r in reports]})
    else:
        _print_validate_table(path, reports)
    raise typer.Exit(0 if all(r.ok for r in reports) else 1)


def _print_validate_table(path: Path, reports: list[Any]) -> None:
    table = Table(title=f"{path} — {len(reports)} motion(s)", title_justify="left")
    table.add_column("motion", overflow="fold", min_width=12)
    table.add_column("C++ reader")
    table.add_column("frames", justify="right")
    table.add_column("duration", justify="right")
    table.add_column("errors", justify="right")
    table.add_column("warnings", justify="right")
    table.add_column("first reasons", overflow="fold")
    for r in reports:
        v = r.verdict
        verdict = "[green]loads[/]" if v.compatible else "[red]skips[/]"
        frames = str(v.frames) if v.compatible else "-"
        duration = f"{v.frames / FPS:.2f} s" if v.compatible and v.frames and v.frames > 0 else "-"
        reasons = "; ".join(f"{f.code} ({f.where()})" if f.where() else f.code for f in (r.errors or r.warnings)[:2])
        table.add_row(r.name, verdict, frames, duration,
                      f"[red]{len(r.errors)}[/]" if r.errors else "0",
                      f"[yellow]{len(r.warnings)}[/]" if r.warnings else "0",
                      reasons)
    out.print(table)
    bad = sum(not r.ok for r in reports)
    if bad:
        out.print(f"[red]{bad} motion(s) with errors or skipped by the C++ reader[/]")
    else:
        out.print("[green]all motions load and have no errors[/]")


@app.command()
def info(
    path: Annotated[Path, typer.Argument(help="A dataset folder or one motion folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")] = False,
) -> None:
    """Per motion: frames, duration at 50 Hz, joints, bodies, files."""
    from motionref.io.folder import discover_motions, is_motion_folder, scan_folder
    from motionref.validate.compat import reader_verdict

    require_dir(path)
    folders = [path] if is_motion_folder(path) else run_user(lambda: discover_motions(path))
    rows = []
    for folder in folders:
        scan = run_user(lambda folder=folder: scan_folder(folder))
        v = reader_verdict(scan)
        files = sorted(p.name for p in folder.iterdir() if p.is_file())
        rows.append({
            "name": folder.name,
            "compatible": v.compatible,
            "frames": v.frames if v.compatible else None,
            "duration_s": (v.frames / FPS) if v.compatible and v.frames and v.frames > 0 else None,
            "joints": v.joints,
            "bodies": v.bodies,
            "body_quaternions": v.body_quaternions,
            "body_part_indexes": v.body_part_indexes if v.compatible else [],
            "files": files,
        })
    if as_json:
        print_json({"motions": rows})
        return
    table = Table(title=f"{path} — {len(rows)} motion(s)", title_justify="left")
    for col, just in (("motion", "left"), ("frames", "right"), ("duration", "right"), ("joints", "right"),
                      ("bodies", "right"), ("quats", "right"), ("files", "left")):
        table.add_column(col, justify=just, overflow="fold")  # type: ignore[arg-type]
    for r in rows:
        table.add_row(r["name"], "-" if r["frames"] is None else str(r["frames"]),
                      "-" if r["duration_s"] is None else f"{r['duration_s']:.2f} s",
                      str(r["joints"]), str(r["bodies"]), str(r["body_quaternions"]), " ".join(r["files"]))
    out.print(table)


# ---------------------------------------------------------------------------------------------
# convert
# ---------------------------------------------------------------------------------------------


@app.command()
def convert(
    input: Annotated[Path, typer.Argument(help="An input file, or a folder (tree) of them: one dataset.")],
    output: Annotated[Path | None, typer.Argument(help="Output dataset folder (default: next to the input, named after it).")] = None,
    source_format: Annotated[str, typer.Option("--from", help="Input format: auto, sonic-pkl, beyondmimic-npz, lafan-csv, gmr-pkl, phc-pkl, motion-lib, qpos, bones-csv.")] = "auto",
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing motion folders.")] = False,
    precision: Annotated[int, typer.Option("--precision", min=0, max=17, help="Decimals per value (6 = upstream; 17 = exact).")] = 6,
    allow_unsafe_pickle: Annotated[bool, typer.Option("--allow-unsafe-pickle", help="Load pickles with joblib (runs any code in the file). Only for files you trust.")] = False,
    rename_unsafe: Annotated[bool, typer.Option("--rename-unsafe", help="Map unsafe motion names to safe folder names instead of skipping them.")] = False,
    input_fps: Annotated[float | None, typer.Option("--input-fps", help="Source frame rate (Hz), overriding the file's or the format's default; resampled to 50 Hz.")] = None,
    bodies: Annotated[str | None, typer.Option("--bodies", help="IsaacLab bodies to store: tracking (default), all, root, or indexes like 0,4,10.")] = None,
    body_indexes: Annotated[str | None, typer.Option("--body-indexes", help="npz files with B != 30 bodies: the IsaacLab body of each column, e.g. 0,4,10.")] = None,
    joint_names: Annotated[Path | None, typer.Option("--joint-names", help="File naming the joint columns (one G1 joint name per line, in column order).")] = None,
    joint_order: Annotated[str, typer.Option("--joint-order", help="npz joint (and body) order: auto (FK check), isaaclab, mujoco.")] = "auto",
    up_axis: Annotated[str, typer.Option("--up-axis", help="The source's up axis: auto (Z; a Y-up looking source is refused), z, or y (rotated onto +Z).")] = "auto",
    length_unit: Annotated[str | None, typer.Option("--length-unit", help="Source length unit: m, cm or mm (default: the format's).")] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Worker processes for a folder of inputs.")] = 1,
    executor: Annotated[str, typer.Option("--executor", help="process (default) or ray.")] = "process",
    ray_address: Annotated[str | None, typer.Option("--ray-address", help="Ray cluster address for --executor ray (default: a local Ray).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Keep motions already complete in OUTPUT; convert the rest.")] = False,
) -> None:
    """Convert motions into the format: resampled to 50 Hz, IsaacLab order, FK bodies, velocities.

    `--from auto` detects each input's format and prints what it picked. A folder of inputs
    becomes one dataset (`--jobs N` processes or `--executor ray`); a bad input does not stop the
    rest; `OUTPUT/manifest.csv` lists every motion. A single upstream pickle is converted
    byte-identically to the upstream converter.
    """
    from motionref.cli_convert import run_convert

    run_convert(input, output, source_format=source_format, force=force, precision=precision,
                allow_unsafe_pickle=allow_unsafe_pickle, rename_unsafe=rename_unsafe, input_fps=input_fps,
                bodies=bodies, body_indexes=body_indexes, joint_names=joint_names, joint_order=joint_order,
                up_axis=up_axis, length_unit=length_unit, jobs=jobs, executor=executor,
                ray_address=ray_address, resume=resume)


@app.command()
def export(
    source: Annotated[Path, typer.Argument(help="A dataset folder or one motion folder.")],
    output: Annotated[Path, typer.Argument(help="Output folder (one file per motion), or file for sonic-pkl / phc-pkl.")],
    to: Annotated[str, typer.Option("--to", help="beyondmimic-npz, sonic-pkl, qpos, lafan-csv, gmr-pkl, bones-csv, phc-pkl, motion-lib.")] = "beyondmimic-npz",
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing output files.")] = False,
) -> None:
    """Export motions to another format (`convert` reads every one of them back)."""
    from motionref.cli_convert import run_export

    run_export(source, output, to, force)


# ---------------------------------------------------------------------------------------------
# kinematics
# ---------------------------------------------------------------------------------------------


def load_tree(model: Path | None) -> Any:
    """The kinematic tree of the bundled G1 model, or of a user MJCF (29 joint names checked)."""
    from motionref.robot.model import KinematicTree, default_tree, load_model

    if model is None:
        return default_tree()
    if not model.exists():
        fail(f"{model}: no such model file")
    return run_user(lambda: KinematicTree.from_model(load_model(model)))


@app.command()
def record(
    log: Annotated[Path, typer.Argument(help="A MuJoCo qpos log: .npz with qpos (T, 36) and fps, or a CSV with a header.")],
    out: Annotated[Path, typer.Argument(help="The motion folder to write.")],
    input_fps: Annotated[float | None, typer.Option("--input-fps", help="The log's frame rate (CSV logs carry none; default 50).")] = None,
    bodies: Annotated[str | None, typer.Option("--bodies", help="tracking (default), all, root or IsaacLab indexes.")] = None,
    precision: Annotated[int, typer.Option("--precision", min=0, max=17, help="Decimals per value.")] = 6,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing folder.")] = False,
) -> None:
    """Turn a recorded MuJoCo simulation (qpos log) into one 50 Hz motion folder, atomically.

    From Python, `motionref.runtime.SimulationRecorder(model).sample(data)` records a running
    simulation directly.
    """
    from motionref.io.folder import save_motion
    from motionref.robot.g1 import parse_body_set
    from motionref.sources import qpos
    from motionref.sources.common import ImportOptions, SourceError

    if not log.is_file():
        fail(f"{log}: no such file")
    body_set = run_user(lambda: parse_body_set(bodies)) if bodies is not None else None
    try:
        options = ImportOptions(input_fps=input_fps, bodies=None if body_set is None else tuple(body_set))
        result = qpos.read(log, options, name=out.name)
    except SourceError as exc:
        fail(str(exc))
    for note in result.notes:
        err.print(note, highlight=False)
    (motion,) = result.motions
    run_user(lambda: save_motion(motion, out, precision, force=force))
    err.print(f"wrote {out} ({motion.frames} frames at 50 Hz)")


@app.command()
def fk(
    in_dir: Annotated[Path, typer.Argument(help="Input dataset folder (or one motion folder).")],
    out_dir: Annotated[Path, typer.Argument(help="Output dataset folder.")],
    bodies: Annotated[str | None, typer.Option("--bodies", help="tracking, all, root or IsaacLab indexes like 0,4,10 (default: each motion's metadata indexes, else tracking).")] = None,
    velocities: Annotated[str, typer.Option("--velocities", help="filtered (the stack's), central, or keep.")] = "filtered",
    model: Annotated[Path | None, typer.Option("--model", help="A G1 MJCF (e.g. your SONIC checkout's g1/g1_29dof.xml).")] = None,
    precision: Annotated[int, typer.Option("--precision", min=0, max=17, help="Decimals per value.")] = 6,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing motion folders.")] = False,
) -> None:
    """Recompute body poses and velocities from joints and root with the deployment stack's FK."""
    from motionref.io.folder import discover_motions, is_motion_folder, load_motion, save_motion
    from motionref.io.layout import SUMMARY_FILE
    from motionref.io.metadata import format_summary
    from motionref.robot.g1 import parse_body_set
    from motionref.robot.kinematics import KinematicsError, recompute_bodies

    if velocities not in ("filtered", "central", "keep"):
        fail(f"--velocities must be filtered, central or keep (got {velocities!r})")
    body_set = run_user(lambda: parse_body_set(bodies)) if bodies is not None else None
    require_dir(in_dir)
    tree = load_tree(model)
    folders = [in_dir] if is_motion_folder(in_dir) else run_user(lambda: discover_motions(in_dir))
    if not force:
        existing = [f.name for f in folders if (out_dir / f.name).exists()]
        if existing:
            fail(f"{out_dir}: {len(existing)} motion folder(s) already exist ({', '.join(existing[:3])}); use --force")
    failures: dict[str, str] = {}
    summary: list[tuple[str, int, int, int]] = []
    with progress_bar(len(folders), "fk") as advance:
        for folder in folders:
            try:
                motion = load_motion(folder)
                result = recompute_bodies(motion, body_set, velocities=velocities, tree=tree)  # type: ignore[arg-type]
                save_motion(result, out_dir / folder.name, precision, force=force)
                summary.append((result.name, result.frames, result.num_joints, result.num_bodies))
            except (MotionFormatError, KinematicsError, ValueError) as exc:
                failures[folder.name] = str(exc)
            advance(folder.name)
    if summary:
        from motionref.io.folder import write_file_atomically

        write_file_atomically(out_dir / SUMMARY_FILE, format_summary(summary).encode())
    for name, why in failures.items():
        err.print(f"[red]failed[/] {name}: {why}", highlight=False)
    err.print(f"wrote {len(summary)} motion(s) to {out_dir}" + (f", {len(failures)} failed" if failures else ""))
    raise typer.Exit(1 if failures else 0)


# ---------------------------------------------------------------------------------------------
# playback runtime
# ---------------------------------------------------------------------------------------------


@app.command()
def play(
    dataset: Annotated[Path, typer.Argument(help="The dataset folder to play (motions sorted by name).")],
    base_quat: Annotated[str, typer.Option("--base-quat", help="Robot base orientation w,x,y,z (until a simulator provides it).")] = "1,0,0,0",
    record_input: Annotated[Path | None, typer.Option("--record-input", help="Write the session (keys per tick) as CSV.")] = None,
    playback_input: Annotated[Path | None, typer.Option("--playback-input", help="Replay a session CSV headless, as fast as possible.")] = None,
    observations: Annotated[str | None, typer.Option("--observations", help="Observation names, comma separated.")] = None,
    log_observations: Annotated[Path | None, typer.Option("--log-observations", help="Write per-tick state and observations (.npz).")] = None,
    zmq_out: Annotated[str | None, typer.Option("--zmq-out", help="Publish each tick on topic g1_debug, e.g. tcp://127.0.0.1:5557.")] = None,
    record: Annotated[bool, typer.Option("--record", help="Record what was played into the stack's recorder layout.")] = False,
    record_dir: Annotated[Path, typer.Option("--record-dir", help="Base folder of --record (recorded_motion/YYYYMMDD/... inside).")] = Path("reference"),
    realtime: Annotated[bool, typer.Option("--realtime/--no-realtime", help="Ask the OS for SCHED_FIFO scheduling while playing in real time, for a steady 50 Hz (skipped silently when not permitted; restored on exit).")] = True,
    sim: Annotated[bool, typer.Option("--sim", help="Simulate the robot (MuJoCo, the stack's PD) in real time; its pelvis orientation feeds the player.")] = False,
    viewer: Annotated[bool, typer.Option("--viewer", help="With --sim: show the MuJoCo viewer when a display exists (else headless).")] = False,
    harness: Annotated[str, typer.Option("--harness", help="With --sim: reference, band (key 9 drops it) or none.")] = "reference",
    feedforward: Annotated[str, typer.Option("--feedforward", help="With --sim: bias (gravity/Coriolis feedforward) or none.")] = "bias",
    model: Annotated[Path | None, typer.Option("--model", help="With --sim: a G1 MJCF instead of the bundled model.")] = None,
) -> None:
    """Play a dataset at 50 Hz with the stack's keys: T play, N/P next/previous, R restart, Q/E heading, I re-init, O quit."""
    from motionref.runtime.play import play as run_play

    require_dir(dataset)
    if sim:
        from motionref.cli_sim import play_sim_command

        raise typer.Exit(play_sim_command(
            dataset, harness=harness, feedforward=feedforward, model=model, viewer=viewer,
            playback_input=playback_input, record_input=record_input, zmq_out=zmq_out, record=record,
            record_dir=record_dir, realtime=realtime, observations=observations, log_observations=log_observations,
        ))
    code = run_user(lambda: run_play(
        dataset, base_quat=base_quat, record_input=record_input, playback_input=playback_input,
        observations=observations, log_observations=log_observations, zmq_out=zmq_out, record=record,
        record_dir=record_dir, realtime=realtime, console=err,
    ))
    raise typer.Exit(code)


# ---------------------------------------------------------------------------------------------
# demo
# ---------------------------------------------------------------------------------------------


@app.command()
def demo(
    out_dir: Annotated[Path, typer.Argument(help="Where to copy the demo dataset.")] = Path("motionref_demo"),
    force: Annotated[bool, typer.Option("--force", help="Replace an existing copy.")] = False,
) -> None:
    """Copy the bundled demo dataset, validate it, recompute its kinematics and show it."""
    from motionref.demo import copy_demo, run_demo

    dataset = run_user(lambda: copy_demo(out_dir, force=force))
    raise typer.Exit(run_demo(dataset, out, err))


# ---------------------------------------------------------------------------------------------
# generate / edit (the commands live in motionref.cli_edit)
# ---------------------------------------------------------------------------------------------

from motionref.cli_edit import edit_app, generate_command  # noqa: E402

app.command("generate")(generate_command)
app.add_typer(edit_app, name="edit")

# simulate / deploy (the commands live in motionref.cli_sim)
from motionref.cli_sim import deploy_command, simulate_command  # noqa: E402

app.command("simulate")(simulate_command)
app.command("deploy")(deploy_command)

# check / render / view (the commands live in motionref.cli_viz)
from motionref.cli_viz import check_command, render_command, view_command  # noqa: E402

app.command("check")(check_command)
app.command("render")(render_command)
app.command("view")(view_command)

# serve: the browser viewer (the command lives in motionref.cli_web)
from motionref.cli_web import serve_command  # noqa: E402

app.command("serve")(serve_command)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
