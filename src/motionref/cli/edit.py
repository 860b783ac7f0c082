"""Create commands: ``generate`` and ``edit ...`` (assembled by `motionref.cli.application`).

``generate KIND OUT``: OUT is the motion folder to write (its name becomes the motion name);
with ``--dataset`` OUT is a dataset folder and the motion goes to ``OUT/<name>`` (name: ``--name``,
else the kind with ``-`` as ``_``).

``edit OP SRC OUT``: SRC is a motion folder and OUT the new motion folder (named after OUT); with
``--dataset`` SRC and OUT are dataset folders and every motion of SRC is edited into
``OUT/<same name>``. ``edit concat SRC SRC2 [SRC3 ...] OUT`` plays SRC, SRC2, SRC3... in that order
(with ``--dataset``: motions of the same name in each dataset); the old order ``SRC OUT SRC2 ...``
still works, with a deprecation note. Exit 0 ok, 1 some motions of a
dataset failed (the others are written), 2 usage or I/O error.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from motionref.cli.console import (
    err,
    fail,
    progress_bar,
    report_outcomes,
    require_dir,
    run_user,
    say,
    text,
)
from motionref.cli.options import Executor, Force, Jobs, Precision, RayAddress, Resume
from motionref.datasets import BatchOptions
from motionref.edit import EditOp, edit_motion_folders
from motionref.io.folder import discover_motions
from motionref.jobs import edit_dataset

PANEL = "Create"

edit_app = typer.Typer(
    name="edit",
    help="Edit motions: trim, concat, mirror, ground, recenter, speed, pad. "
    "SRC is a motion folder and OUT the new one (or, with --dataset, both are datasets). "
    "Body poses and velocities are recomputed with the stack's FK after every edit.",
    epilog=("Examples:  motionref edit trim motionref_demo/demo_squat squat_short --end-s 2.0  ·  "
            "motionref edit mirror motionref_demo/demo_wave wave_left  ·  "
            "motionref edit speed motionref_demo motionref_demo_fast --factor 1.5 --dataset"),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

DatasetOpt = Annotated[bool, typer.Option("--dataset", help="SRC and OUT are datasets: edit every motion of SRC.")]
ForceOpt = Force
PrecisionOpt = Precision
SrcArg = Annotated[Path, typer.Argument(help="Source motion folder (a dataset with --dataset).")]
OutArg = Annotated[Path, typer.Argument(help="Output motion folder (a dataset with --dataset).")]


# ---- generate ------------------------------------------------------------------------------------
def generate_command(
    kind: Annotated[str, typer.Argument(help="stand, squat, wave, joint-sweep or step-in-place.")],
    out_dir: Annotated[Path, typer.Argument(help="The motion folder to write (a dataset folder with --dataset).")],
    seconds: Annotated[float | None, typer.Option("--seconds", help="Duration in seconds (default: per kind).")] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Draws the free parameters (squat, wave, step-in-place).")] = 0,
    bodies: Annotated[str, typer.Option("--bodies", help="tracking, all, root or IsaacLab indexes like 0,4,10.")] = "tracking",
    name: Annotated[str | None, typer.Option("--name", help="Motion name (default: the folder name; with --dataset the kind).")] = None,
    dataset: Annotated[bool, typer.Option("--dataset", help="OUT is a dataset folder: write OUT/<name>.")] = False,
    force: ForceOpt = False,
    precision: PrecisionOpt = 6,
) -> None:
    """Write a procedural G1 motion (50 Hz, FK bodies, feet on the floor) as one motion folder."""
    from motionref.cli.console import err, fail, run_user, text
    from motionref.generate import GENERATOR_KINDS, generate
    from motionref.io.folder import discover_motions, save_dataset, save_motion
    from motionref.io.names import check_motion_name
    from motionref.robot.g1 import parse_body_set

    if kind not in GENERATOR_KINDS:
        fail(f"unknown motion kind {kind!r}; known: {', '.join(GENERATOR_KINDS)}")
    body_set = run_user(lambda: parse_body_set(bodies))
    if dataset:
        motion_name = name or kind.replace("-", "_")
        target = out_dir / motion_name
    else:
        motion_name = name or out_dir.name
        target = out_dir
    run_user(lambda: check_motion_name(motion_name))
    if target.exists() and not force:
        fail(f"{target}: already exists (use --force to overwrite)")
    motion = run_user(lambda: generate(kind, seconds=seconds, seed=seed, name=motion_name, bodies=body_set))
    if dataset:
        others = [p.name for p in run_user(lambda: discover_motions(out_dir))] if out_dir.is_dir() else []
        others = [n for n in others if n != motion_name]
        run_user(lambda: save_dataset([motion], out_dir, precision, force=force, summary=not others))
        if others:
            err.print(f"note: {text(out_dir)}/motion_summary.txt left as it was ({len(others)} other motion(s) in the dataset)")
    else:
        run_user(lambda: save_motion(motion, target, precision, force=force))
    err.print(f"wrote {text(kind)} ({motion.frames} frames, {motion.duration:.2f} s) to {text(target)}")


# ---- edit plumbing -------------------------------------------------------------------------------
def _run_edit(op: EditOp, label: str, sources: list[Path], out_dir: Path, dataset: bool, force: bool,
              precision: int, batch: tuple[int, str, str | None, bool]) -> None:
    """One library call: the motion folders ``sources`` edited into ``out_dir``, or with
    ``dataset`` every motion of the datasets (``batch``: jobs, executor, Ray address, resume)."""
    for src in sources:
        require_dir(src)
    if batch[3] and not dataset:
        fail("--resume keeps the finished motions of a dataset: it needs --dataset")
    if not dataset:
        result = run_user(lambda: edit_motion_folders(op, sources, out_dir, precision, force))
        err.print(f"{text(label)}: wrote {text(out_dir)} ({result.frames} frames, {result.duration:.2f} s)")
        return
    options = run_user(lambda: BatchOptions(*batch, force=force))
    names = [f.name for f in run_user(lambda: discover_motions(sources[0]))]
    with progress_bar(len(names), label) as advance:
        outcomes = run_user(lambda: edit_dataset(sources, out_dir, op, precision, options, advance))
    report_outcomes(outcomes, f"{text(label)}: written to {text(out_dir)}")


# ---- edit commands -------------------------------------------------------------------------------
# Every edit takes the same tail of options: --dataset --force --precision and the batch ones.
@edit_app.command("trim", epilog="Examples:  motionref edit trim motionref_demo/demo_squat squat_short --start 10 --end 150  ·  motionref edit trim motionref_demo/demo_wave wave_1s --end-s 1.0")
def trim_command(
    src: SrcArg,
    out_dir: OutArg,
    start: Annotated[int | None, typer.Option("--start", help="First frame kept (0-based).")] = None,
    end: Annotated[int | None, typer.Option("--end", help="Last frame kept (included).")] = None,
    start_s: Annotated[float | None, typer.Option("--start-s", help="Start time (s) instead of --start.")] = None,
    end_s: Annotated[float | None, typer.Option("--end-s", help="End time (s, included) instead of --end.")] = None,
    dataset: DatasetOpt = False, force: ForceOpt = False, precision: PrecisionOpt = 6,
    jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None, resume: Resume = False,
) -> None:
    """Keep frames START..END (both included), or the frames in START_S..END_S seconds."""
    if (start is not None or end is not None) and (start_s is not None or end_s is not None):
        fail("give frames (--start/--end) or seconds (--start-s/--end-s), not both")
    if start is None and end is None and start_s is None and end_s is None:
        fail("nothing to trim: give --start/--end (frames) or --start-s/--end-s (seconds)")
    if start_s is not None or end_s is not None:
        op = EditOp("trim_seconds", start_seconds=start_s, end_seconds=end_s)
    else:
        op = EditOp("trim", start_frame=start, end_frame=end)
    _run_edit(op, "trim", [src], out_dir, dataset, force, precision, (jobs, executor, ray_address, resume))


@edit_app.command("concat", epilog="Example:  motionref edit concat motionref_demo/demo_squat motionref_demo/demo_wave squat_wave --blend 0.2")
def concat_command(
    paths: Annotated[list[Path], typer.Argument(help="SRC SRC2 [SRC3 ...] OUT: the motions in play order, then the output.")],
    blend: Annotated[float, typer.Option("--blend", min=0.0, max=3600.0, help="Cross-fade at each seam (s).")] = 0.0,
    dataset: DatasetOpt = False, force: ForceOpt = False, precision: PrecisionOpt = 6,
    jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None, resume: Resume = False,
) -> None:
    """Play SRC, SRC2, SRC3... in a row, each re-based to continue where the previous ends; write OUT."""
    if len(paths) < 3:
        fail("concat needs at least two sources and the output: SRC SRC2 [SRC3 ...] OUT")
    sources, out_dir = concat_arguments(paths)
    if out_dir != paths[-1]:
        say(f"[yellow]deprecated:[/] the order SRC OUT SRC2 ...; write {text(' '.join(map(str, [*sources, out_dir])))}")
    _run_edit(EditOp("concat", blend_seconds=blend), "concat", sources, out_dir, dataset, force, precision,
              (jobs, executor, ray_address, resume))


def concat_arguments(paths: list[Path]) -> tuple[list[Path], Path]:
    """(sources, output) of ``concat``: the output is last, unless the paths follow the old order
    ``SRC OUT SRC2 ...`` (the second path is new while the last one exists)."""
    if not paths[1].exists() and paths[-1].exists():
        return [paths[0], *paths[2:]], paths[1]
    return list(paths[:-1]), paths[-1]


@edit_app.command("mirror", epilog="Example:  motionref edit mirror motionref_demo/demo_wave wave_left")
def mirror_command(src: SrcArg, out_dir: OutArg,
                   dataset: DatasetOpt = False, force: ForceOpt = False, precision: PrecisionOpt = 6,
                   jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None, resume: Resume = False) -> None:
    """Swap left and right (reflection in the XZ plane)."""
    _run_edit(EditOp("mirror"), "mirror", [src], out_dir, dataset, force, precision, (jobs, executor, ray_address, resume))


@edit_app.command("ground", epilog="Example:  motionref edit ground motionref_demo/demo_step_in_place step_grounded")
def ground_command(
    src: SrcArg,
    out_dir: OutArg,
    per_frame: Annotated[bool, typer.Option("--per-frame", help="Put the lowest foot point on the floor in every frame.")] = False,
    dataset: DatasetOpt = False, force: ForceOpt = False, precision: PrecisionOpt = 6,
    jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None, resume: Resume = False,
) -> None:
    """Shift the root height so the lowest foot contact point touches z = 0."""
    _run_edit(EditOp("ground", per_frame=per_frame), "ground", [src], out_dir, dataset, force, precision,
              (jobs, executor, ray_address, resume))


@edit_app.command("recenter", epilog="Example:  motionref edit recenter motionref_demo/demo_step_in_place step_origin")
def recenter_command(src: SrcArg, out_dir: OutArg,
                     dataset: DatasetOpt = False, force: ForceOpt = False, precision: PrecisionOpt = 6,
                     jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None, resume: Resume = False) -> None:
    """Move the motion rigidly: first root at x = y = 0, heading 0."""
    _run_edit(EditOp("recenter"), "recenter", [src], out_dir, dataset, force, precision,
              (jobs, executor, ray_address, resume))


@edit_app.command("speed", epilog="Example:  motionref edit speed motionref_demo/demo_wave wave_fast --factor 1.5")
def speed_command(
    src: SrcArg,
    out_dir: OutArg,
    factor: Annotated[float, typer.Option("--factor", help="Playback speed: 2 = twice as fast, 0.5 = twice as long.")] = 1.0,
    dataset: DatasetOpt = False, force: ForceOpt = False, precision: PrecisionOpt = 6,
    jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None, resume: Resume = False,
) -> None:
    """Re-time the motion by resampling (same 50 Hz, more or fewer frames)."""
    _run_edit(EditOp("speed", factor=factor), "speed", [src], out_dir, dataset, force, precision,
              (jobs, executor, ray_address, resume))


@edit_app.command("pad", epilog="Example:  motionref edit pad motionref_demo/demo_squat squat_padded --before 1 --after 0.5")
def pad_command(
    src: SrcArg,
    out_dir: OutArg,
    before: Annotated[float, typer.Option("--before", min=0.0, help="Seconds blending in from the default pose.")] = 1.0,
    after: Annotated[float, typer.Option("--after", min=0.0, help="Seconds blending out to the default pose.")] = 1.0,
    dataset: DatasetOpt = False, force: ForceOpt = False, precision: PrecisionOpt = 6,
    jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None, resume: Resume = False,
) -> None:
    """Start and end in the default standing pose, blended over BEFORE / AFTER seconds."""
    _run_edit(EditOp("pad", from_default_seconds=before, to_default_seconds=after), "pad", [src], out_dir, dataset,
              force, precision, (jobs, executor, ray_address, resume))


def register(app: typer.Typer) -> None:
    app.command("generate", rich_help_panel=PANEL, epilog=(
        "Examples:  motionref generate squat my_squat --seconds 4  ·  "
        "motionref generate wave my_dataset --dataset --seed 3"))(generate_command)
    app.add_typer(edit_app, name="edit", rich_help_panel=PANEL)
