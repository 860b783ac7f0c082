"""Create commands: ``record``, ``fk`` (and ``generate`` / ``edit`` in `motionref.cli.edit`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from motionref.cli.console import (
    err,
    fail,
    load_tree,
    progress_bar,
    report_outcomes,
    run_user,
    text,
)
from motionref.cli.format import motion_folders_or_fail
from motionref.cli.options import Executor, Force, Jobs, Model, Precision, RayAddress, Resume
from motionref.datasets import BatchOptions
from motionref.formats.common import ImportOptions
from motionref.formats.qpos import record_log
from motionref.jobs import FkOptions, fk_dataset
from motionref.robot.g1 import parse_body_set

PANEL = "Create"


def record(
    log: Annotated[Path, typer.Argument(help="A MuJoCo qpos log: .npz with qpos (T, 36) and fps, or a CSV with a header.")],
    out: Annotated[Path, typer.Argument(help="The motion folder to write.")],
    input_fps: Annotated[float | None, typer.Option("--input-fps", help="The log's frame rate (CSV logs carry none; default 50).")] = None,
    bodies: Annotated[str | None, typer.Option("--bodies", help="tracking (default), all, root or IsaacLab indexes.")] = None,
    precision: Precision = 6,
    force: Force = False,
) -> None:
    """Turn a recorded MuJoCo simulation (qpos log) into one 50 Hz motion folder, atomically.

    From Python, `motionref.sim.SimulationRecorder(model).sample(data)` records a running
    simulation directly.
    """
    if not log.is_file():
        fail(f"{log}: no such file")
    body_set = run_user(lambda: parse_body_set(bodies)) if bodies is not None else None
    result = run_user(lambda: record_log(log, out, ImportOptions(
        input_fps=input_fps, bodies=None if body_set is None else tuple(body_set)), precision, force))
    for note in result.notes:
        err.print(text(note), highlight=False)
    (motion,) = result.motions
    err.print(f"wrote {text(out)} ({motion.frames} frames at 50 Hz)")


def fk(
    in_dir: Annotated[Path, typer.Argument(help="Input dataset folder (or one motion folder).")],
    out_dir: Annotated[Path, typer.Argument(help="Output dataset folder.")],
    bodies: Annotated[str | None, typer.Option("--bodies", help="tracking, all, root or IsaacLab indexes like 0,4,10 (default: each motion's metadata indexes, else tracking).")] = None,
    velocities: Annotated[str, typer.Option("--velocities", help="filtered (the stack's), central, or keep.")] = "filtered",
    model: Model = None, precision: Precision = 6, force: Force = False, resume: Resume = False,
    jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None,
) -> None:
    """Recompute body poses and velocities from joints and root with the deployment stack's FK.

    Every motion folder is written atomically; `--resume` keeps the ones an interrupted run
    finished. Exit 1 when some motions failed (the others are written).
    """
    if velocities not in ("filtered", "central", "keep"):
        fail(f"--velocities must be filtered, central or keep (got {velocities!r})")
    body_set = run_user(lambda: parse_body_set(bodies)) if bodies is not None else None
    folders = motion_folders_or_fail(in_dir)
    load_tree(model)  # a bad model is a usage error before any work
    options = FkOptions(None if body_set is None else tuple(body_set), velocities,  # type: ignore[arg-type]
                        None if model is None else str(model), precision)
    batch = run_user(lambda: BatchOptions(jobs, executor, ray_address, resume, force))
    with progress_bar(len(folders), "fk") as advance:
        outcomes = run_user(lambda: fk_dataset(in_dir, out_dir, options, batch, advance))
    report_outcomes(outcomes, f"written to {text(out_dir)}")


EXAMPLES = {
    "record": "Examples:  motionref record sim_log.npz my_take  ·  motionref record qpos.csv my_take --input-fps 200",
    "fk": "Examples:  motionref fk my_dataset my_dataset_fk  ·  motionref fk my_dataset out --bodies all -j 2 --resume",
}


def register(app: typer.Typer) -> None:
    for name, command in (("record", record), ("fk", fk)):
        app.command(name, rich_help_panel=PANEL, epilog=EXAMPLES[name])(command)
