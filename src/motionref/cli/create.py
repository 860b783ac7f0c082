"""Create commands: ``record``, ``fk`` (and ``generate`` / ``edit`` in `motionref.cli.edit`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from motionref.cli.console import err, fail, load_tree, progress_bar, require_dir, run_user
from motionref.io.folder import MotionFormatError

PANEL = "Create"


def record(
    log: Annotated[Path, typer.Argument(help="A MuJoCo qpos log: .npz with qpos (T, 36) and fps, or a CSV with a header.")],
    out: Annotated[Path, typer.Argument(help="The motion folder to write.")],
    input_fps: Annotated[float | None, typer.Option("--input-fps", help="The log's frame rate (CSV logs carry none; default 50).")] = None,
    bodies: Annotated[str | None, typer.Option("--bodies", help="tracking (default), all, root or IsaacLab indexes.")] = None,
    precision: Annotated[int, typer.Option("--precision", min=0, max=17, help="Decimals per value.")] = 6,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing folder.")] = False,
) -> None:
    """Turn a recorded MuJoCo simulation (qpos log) into one 50 Hz motion folder, atomically.

    From Python, `motionref.sim.SimulationRecorder(model).sample(data)` records a running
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



EXAMPLES = {
    "record": "Examples:  motionref record sim_log.npz my_take  ·  motionref record qpos.csv my_take --input-fps 200",
    "fk": "Examples:  motionref fk my_dataset my_dataset_fk  ·  motionref fk my_dataset out --bodies all -j 2 --resume",
}


def register(app: typer.Typer) -> None:
    for name, command in (("record", record), ("fk", fk)):
        app.command(name, rich_help_panel=PANEL, epilog=EXAMPLES[name])(command)
