"""Format commands: ``validate``, ``info``, ``convert``, ``export``, ``layouts``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from motionref.cli.console import out, print_json, require_dir, run_user
from motionref.motion import FPS

PANEL = "Format"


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
    from motionref.cli.convert import run_convert

    run_convert(input, output, source_format=source_format, force=force, precision=precision,
                allow_unsafe_pickle=allow_unsafe_pickle, rename_unsafe=rename_unsafe, input_fps=input_fps,
                bodies=bodies, body_indexes=body_indexes, joint_names=joint_names, joint_order=joint_order,
                up_axis=up_axis, length_unit=length_unit, jobs=jobs, executor=executor,
                ray_address=ray_address, resume=resume)


def export(
    source: Annotated[Path, typer.Argument(help="A dataset folder or one motion folder.")],
    output: Annotated[Path, typer.Argument(help="Output folder (one file per motion), or file for sonic-pkl / phc-pkl.")],
    to: Annotated[str, typer.Option("--to", help="beyondmimic-npz, sonic-pkl, qpos, lafan-csv, gmr-pkl, bones-csv, phc-pkl, motion-lib.")] = "beyondmimic-npz",
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing output files.")] = False,
) -> None:
    """Export motions to another format (`convert` reads every one of them back)."""
    from motionref.cli.convert import run_export

    run_export(source, output, to, force)



EXAMPLES = {
    "validate": "Examples:  motionref validate motionref_demo  ·  motionref validate my_dataset --json > verdict.json",
    "info": "Examples:  motionref info motionref_demo  ·  motionref info motionref_demo/squat --json",
    "convert": "Examples:  motionref convert clips.pkl my_dataset  ·  motionref convert lafan_csvs/ my_dataset -j 2 --resume",
    "export": "Examples:  motionref export motionref_demo npz_out --to beyondmimic-npz  ·  motionref export motionref_demo all.pkl --to sonic-pkl",
}


def register(app: typer.Typer) -> None:
    for name, command in (("validate", validate), ("info", info), ("convert", convert), ("export", export)):
        app.command(name, rich_help_panel=PANEL, epilog=EXAMPLES[name])(command)
