"""Format commands: ``validate``, ``info``, ``convert`` (in `motionref.cli.convert`), ``export``,
``layouts``, ``formats``."""

from __future__ import annotations

import atexit
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from motionref import formats
from motionref.cli import convert as convert_module
from motionref.cli.console import (
    err,
    fail,
    finish,
    name_width,
    out,
    print_json,
    progress_bar,
    report_outcomes,
    run_user,
    text,
)
from motionref.cli.options import Executor, Force, Jobs, Json, RayAddress, Resume
from motionref.datasets import BatchOptions, motion_folders
from motionref.io import save_dataset
from motionref.jobs import export_dataset, export_path, export_rate
from motionref.motion import FPS
from motionref.robot.layouts import LAYOUTS
from motionref.validate import validate as run_validate
from motionref.validate.info import dataset_info

PANEL = convert_module.PANEL
"""The help panel of the format commands (`convert`, in its own module, among them)."""
TO_HELP = f"Output format: {', '.join(formats.writable())}."


def validate(
    path: Annotated[Path, typer.Argument(help="A dataset folder (one motion per subfolder) or one motion folder.")],
    as_json: Json = False, jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None,
) -> None:
    """Predict the C++ reader's verdict for every motion, then list what it lets through.

    `compatible` = the deployment stack loads the motion (with the shapes shown); `errors` =
    damage a careful reader refuses (NaN, shifted rows, missing header, non-unit quaternions...).
    A motion that aborts the C++ program (a 0-byte CSV, an index past int) makes the whole dataset
    load nothing, and every motion says so. Exit 0 when every motion is compatible and error-free,
    1 otherwise, 2 for a bad path or a folder without motions.
    """
    folders = motion_folders_or_fail(path)
    with progress_bar(len(folders), "validate") as advance:
        batch = run_user(lambda: BatchOptions(jobs, executor, ray_address))
        reports = run_user(lambda: run_validate(path, batch, advance))
    if as_json:
        print_json({"motions": [r.to_json() for r in reports]})
    else:
        _print_validate_table(path, reports)
    finish(all(r.ok for r in reports))


def as_dataset(path: Path) -> Path:
    """``path`` itself unless it is a file; an input file `convert` reads (npz, pickle, CSV, ...)
    is read with `motionref.formats.read_file` and its motions put in a temporary dataset folder
    (removed at exit), said on stderr, so every verify command takes any such file."""
    if not path.is_file():
        return path
    result = run_user(lambda: formats.read_file(path))
    if not result.motions:
        reasons = "; ".join(f"{k}: {v}" for k, v in result.skipped.items())
        fail(f"{path}: no motion could be read ({reasons or 'the file holds none'})")
    root = Path(tempfile.mkdtemp(prefix="motionref-"))
    atexit.register(shutil.rmtree, root, True)
    dataset = root / (path.stem or "motions")
    run_user(lambda: save_dataset(result.motions, dataset, precision=17))
    err.print(f"read {text(path)} as {text(result.format)} ({len(result.motions)} motion(s), converted in "
              f"memory; `motionref convert` writes them)")
    for name, why in result.skipped.items():
        err.print(f"  not read: {text(name)}: {text(why)}")
    return dataset


def motion_folders_or_fail(path: Path) -> list[Path]:
    """The motion folders of ``path`` (itself when it is one); exit 2 when there are none."""
    return run_user(lambda: motion_folders(path))


def _print_validate_table(path: Path, reports: list[Any]) -> None:
    table = Table(title=f"{text(path)} — {len(reports)} motion(s)", title_justify="left")
    table.add_column("motion", overflow="fold", ratio=1, min_width=name_width(r.name for r in reports))
    table.add_column("C++ reader", no_wrap=True)
    table.add_column("frames", justify="right", no_wrap=True)
    table.add_column("duration", justify="right", no_wrap=True)
    table.add_column("errors", justify="right", no_wrap=True)
    table.add_column("warnings", justify="right", no_wrap=True)
    for r in reports:
        v = r.verdict
        if v.compatible:
            verdict = "[green]loads[/]"
        elif v.aborts:
            verdict = "[red]aborts[/]"
        elif v.standalone is not None:
            verdict = "[red]not loaded[/]"
        else:
            verdict = "[red]skips[/]"
        frames = str(v.frames) if v.compatible else "-"
        duration = f"{v.frames / FPS:.2f} s" if v.compatible and v.frames and v.frames > 0 else "-"
        table.add_row(text(r.name), verdict, frames, duration,
                      f"[red]{len(r.errors)}[/]" if r.errors else "0",
                      f"[yellow]{len(r.warnings)}[/]" if r.warnings else "0")
    out.print(table)
    # Reasons below the table, one line each, so that an 80-column terminal shows them whole.
    for r in reports:
        first = (r.errors or r.warnings)[:2]
        if not first and r.compatible:
            continue
        if not first and r.verdict.reason is not None:
            first = [r.verdict.reason]
        reasons = "; ".join(f"{f.code} ({f.where()}): {f.message}" if f.where() else f"{f.code}: {f.message}"
                            for f in first)
        more = len(r.errors) + len(r.warnings) - len(first)
        out.print(f"[bold]{text(r.name)}[/]: {text(reasons)}" + (f" [dim](+{more} more)[/]" if more > 0 else ""),
                  highlight=False)
    bad = sum(not r.ok for r in reports)
    if bad:
        out.print(f"[red]{bad} motion(s) with errors or skipped by the C++ reader[/]")
    else:
        out.print("[green]all motions load and have no errors[/]")


def info(
    path: Annotated[Path, typer.Argument(help="A dataset folder, one motion folder, or any file `convert` reads.")],
    as_json: Json = False,
) -> None:
    """Per motion: frames, duration at 50 Hz, joints, bodies, files."""
    shown, path = path, as_dataset(path)
    rows = [r.to_json() for r in run_user(lambda: dataset_info(path))]
    if as_json:
        print_json({"motions": rows})
        return
    table = Table(title=f"{text(shown)} — {len(rows)} motion(s)", title_justify="left")
    table.add_column("motion", overflow="fold", min_width=name_width(r["name"] for r in rows))
    for col in ("frames", "duration", "joints", "bodies", "quats"):
        table.add_column(col, justify="right", no_wrap=True)
    table.add_column("files", justify="right", no_wrap=True)  # the list is in --json
    for r in rows:
        table.add_row(text(r["name"]), "-" if r["frames"] is None else str(r["frames"]),
                      "-" if r["duration_s"] is None else f"{r['duration_s']:.2f} s",
                      str(r["joints"]), str(r["bodies"]), str(r["body_quaternions"]), str(len(r["files"])))
    out.print(table)


def layouts(
    as_json: Json = False,
) -> None:
    """List the known G1 joint layouts (`convert --layout NAME`): columns, what they hold, sources.

    Files that do not state their layout are read by the one their format documents, or the one
    the data supports (joint axes, limits, self-collision), and refused when the evidence is close.
    """
    rows = [{"name": lay.name, "columns": lay.width, "summary": lay.summary, "source": lay.source,
             "joints": [c if c is not None else None for c in lay.columns],
             "column_names": list(lay.column_names), "missing": list(lay.missing)}
            for lay in LAYOUTS.values()]
    if as_json:
        print_json({"layouts": rows})
        return
    for row in rows:
        out.print(f"[bold]{text(row['name'])}[/]  ({row['columns']} columns) {text(row['summary'])}")
        out.print(f"  columns: {text(', '.join(row['column_names']))}")
        if row["missing"]:
            out.print(f"  absent (set to 0): {text(', '.join(row['missing']))}")
        out.print(f"  source: {text(row['source'])}")


def export(
    source: Annotated[Path, typer.Argument(help="A dataset folder or one motion folder.")],
    output: Annotated[Path, typer.Argument(help="Output folder (one file per motion), or file for sonic-pkl / phc-pkl.")],
    to: Annotated[str, typer.Option("--to", help=TO_HELP)] = formats.DEFAULT_EXPORT,
    fps: Annotated[float | None, typer.Option(
        "--fps", help=f"For {', '.join(f.name for f in formats.FORMATS if f.loader_fps)} (files that hold no rate): "
        "resample the rows to this rate, e.g. 30 for Unitree's LAFAN1 loaders (default: the motion's own "
        f"{FPS:g} fps, stated in a same-stem .txt).")] = None,
    force: Force = False, resume: Resume = False, jobs: Jobs = 1, executor: Executor = "process",
    ray_address: RayAddress = None,
) -> None:
    """Export motions to another format (`convert` reads every one of them back).

    One file per motion (written atomically; `--resume` keeps finished files), or one file for
    the formats that hold every motion (see `motionref formats`). Exit 1 when some motions
    could not be exported (the others are written).
    """
    rate = run_user(lambda: export_rate(to, fps))
    folders = motion_folders_or_fail(source)
    batch = run_user(lambda: BatchOptions(jobs, executor, ray_address, resume, force))
    if rate is not None:
        err.print(text(rate))
    with progress_bar(len(folders), "export") as advance:
        outcomes = run_user(lambda: export_dataset(source, output, to, batch, progress=advance, fps=fps))
    report_outcomes(outcomes, f"exported to {text(export_path(output, to))} as {text(to)}")


def formats_command(
    as_json: Json = False,
    markdown: Annotated[bool, typer.Option("--markdown", help="Print the README's markdown table.")] = False,
) -> None:
    """Every file format: its name (for `--from` / `--to`), extensions, what it holds, and
    whether motionref reads and writes it (detection tries them in this order)."""
    if markdown:
        sys.stdout.write(formats.markdown_table())
        return
    rows = [{"name": f.name, "extensions": list(f.extensions), "read": True, "write": f.writes,
             "description": f.description} for f in formats.FORMATS]
    if as_json:
        print_json({"formats": rows})
        return
    table = Table(title="formats (detection tries them in this order)", title_justify="left")
    for column in ("format", "extensions", "read", "write", "holds"):
        table.add_column(column, overflow="fold")
    for r in rows:
        table.add_row(r["name"], " ".join(r["extensions"]), "yes", "yes" if r["write"] else "-", r["description"])
    out.print(table)


EXAMPLES = {
    "formats": "Examples:  motionref formats  ·  motionref formats --json",
    "validate": "Examples:  motionref validate motionref_demo  ·  motionref validate my_dataset --json > verdict.json",
    "info": "Examples:  motionref info motionref_demo  ·  motionref info motionref_demo/demo_squat --json",
    "layouts": "Examples:  motionref layouts  ·  motionref convert squat.pkl my_dataset --layout humanoidverse-23",
    "export": "Examples:  motionref export motionref_demo npz_out --to beyondmimic-npz  ·  motionref export motionref_demo all.pkl --to sonic-pkl",
}


def register(app: typer.Typer) -> None:
    for name, command in (("validate", validate), ("info", info)):
        app.command(name, rich_help_panel=PANEL, epilog=EXAMPLES[name])(command)
    convert_module.register(app)  # in its place in the help; `motionref convert` registers it alone
    for name, command in (("layouts", layouts), ("export", export), ("formats", formats_command)):
        app.command(name, rich_help_panel=PANEL, epilog=EXAMPLES[name])(command)
