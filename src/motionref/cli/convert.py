"""The ``convert`` command: its flags and what it prints (the work is `motionref.conversion.convert`).
It has a module of its own, so that ``motionref convert`` imports only what converting needs (see
`motionref.cli.application`); `motionref.cli.format` registers it among the format commands.

Exit codes: 0 ok, 1 some motions failed or were skipped, 2 usage or I/O error.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Annotated

import typer

from motionref import formats
from motionref.cli import console
from motionref.cli.console import text
from motionref.cli.options import Executor, Force, Jobs, Precision, RayAddress, Resume
from motionref.conversion import ConvertOptions, ConvertPlan, ConvertResult, InputResult, convert
from motionref.datasets import BatchOptions, Row
from motionref.formats import ImportOptions

PANEL = "Format"
"""The help panel of the format commands (`motionref.cli.format`), `convert` among them."""
FROM_HELP = f"Input format: auto, {', '.join(formats.names())}."
EXAMPLES = "Examples:  motionref convert clips.pkl my_dataset  ·  motionref convert lafan_csvs/ my_dataset -j 2 --resume"

MAX_LISTED = 30
"""Failures / warnings printed one per line before the rest are only counted."""

_print = console.say
"""A message on stderr: rich markup, with every user-supplied part escaped by `text`."""


def convert_command(
    input: Annotated[Path, typer.Argument(help="An input file, or a folder (tree) of them: one dataset.")],
    output: Annotated[Path | None, typer.Argument(help="Output dataset folder (default: next to the input, named after it).")] = None,
    source_format: Annotated[str, typer.Option("--from", help=FROM_HELP)] = "auto",
    force: Force = False,
    precision: Precision = 6,
    allow_unsafe_pickle: Annotated[bool, typer.Option("--allow-unsafe-pickle", help="Load pickles with joblib (runs any code in the file). Only for files you trust.")] = False,
    rename_unsafe: Annotated[bool, typer.Option("--rename-unsafe", help="Map unsafe motion names to safe folder names instead of skipping them.")] = False,
    input_fps: Annotated[float | None, typer.Option("--input-fps", help="Source frame rate (Hz), overriding the file's or the format's default; resampled to 50 Hz.")] = None,
    bodies: Annotated[str | None, typer.Option("--bodies", help="IsaacLab bodies to store: tracking (default), all, root, or indexes like 0,4,10.")] = None,
    body_indexes: Annotated[str | None, typer.Option("--body-indexes", help="npz files with B != 30 bodies: the IsaacLab body of each column, e.g. 0,4,10.")] = None,
    joint_names: Annotated[Path | None, typer.Option("--joint-names", help="File naming the joint columns (one G1 joint name per line, in column order).")] = None,
    layout: Annotated[str | None, typer.Option("--layout", help="Joint layout of the files' joint columns (see `motionref layouts`); default: the format's, else decided from the data.")] = None,
    joint_order: Annotated[str, typer.Option("--joint-order", help="npz joint (and body) order: auto (FK check), isaaclab, mujoco.")] = "auto",
    up_axis: Annotated[str, typer.Option("--up-axis", help="The source's up axis: auto (Z; a Y-up looking source is refused), z, or y (rotated onto +Z).")] = "auto",
    length_unit: Annotated[str | None, typer.Option("--length-unit", help="Source length unit: m, cm or mm (default: the format's).")] = None,
    jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None, resume: Resume = False,
) -> None:
    """Convert motions into the format: resampled to 50 Hz, IsaacLab order, FK bodies, velocities.

    `--from auto` detects each input's format and prints what it picked. A folder of inputs
    becomes one dataset (`--jobs N` processes or `--executor ray`); a bad input does not stop the
    rest; `OUTPUT/manifest.csv` lists every motion. A single upstream pickle is converted
    byte-identically to the upstream converter.
    """
    options = console.run_user(lambda: ConvertOptions(
        source_format=source_format, precision=precision, rename_unsafe=rename_unsafe,
        importer=ImportOptions.from_flags(input_fps=input_fps, bodies=bodies, body_indexes=body_indexes,
                                          joint_names=joint_names, layout=layout, joint_order=joint_order,
                                          up_axis=up_axis, length_unit=length_unit,
                                          allow_unsafe_pickle=allow_unsafe_pickle)))
    batch = console.run_user(lambda: BatchOptions(jobs, executor, ray_address, resume, force))
    given = {"--input-fps": input_fps, "--bodies": bodies, "--body-indexes": body_indexes,
             "--joint-names": joint_names, "--layout": layout}
    run_convert(input, output, options, batch, [flag for flag, value in given.items() if value is not None])


def register(app: typer.Typer) -> None:
    app.command("convert", rich_help_panel=PANEL, epilog=EXAMPLES)(convert_command)


def run_convert(input_path: Path, output: Path | None, options: ConvertOptions, batch: BatchOptions,
                ignored_flags: list[str]) -> None:
    """The ``convert`` command: one library call, its plan and results printed (raises
    ``typer.Exit`` with the exit code). ``ignored_flags``: importer flags the user gave, named
    when the input's format converts itself (it reads files as stored)."""
    if not input_path.exists():
        console.fail(f"{input_path}: no such file")
    unsafe = options.importer.allow_unsafe_pickle
    bar = ExitStack()
    advance: list[Callable[[str], None]] = []

    def on_plan(plan: ConvertPlan) -> None:
        if plan.converts_itself is not None:
            fmt = plan.converts_itself
            if ignored_flags:
                _print(f"[yellow]warning:[/] {text(', '.join(ignored_flags))} ignored: {text(fmt.title)}s are "
                       "converted as stored")
            detected = " (detected)" if options.source_format == "auto" else ""
            console.err.print(f"format: {fmt.name} ({fmt.title}){detected}")
            if unsafe:
                console.err.print("[yellow]warning:[/] --allow-unsafe-pickle: code inside the pickle can run")
            return
        if unsafe:
            _print("[yellow]warning:[/] --allow-unsafe-pickle: code inside the pickles can run")
        _print_plan(plan, options.source_format)
        advance.append(bar.enter_context(console.progress_bar(len(plan.tasks), "converting")))

    with bar:
        try:
            result = convert(input_path, output, options, batch, on_plan=on_plan,
                             on_done=lambda r: advance[0](r.source))
        except (*console.USER_ERRORS, OSError) as exc:
            bar.close()
            console.fail(console.os_error_message(exc))
    if result.upstream is not None:
        _print_upstream(result)
    else:
        _print_results(result)
    raise typer.Exit(0 if result.ok else 1)


def _print_upstream(result: ConvertResult) -> None:
    upstream = result.upstream
    err = console.err
    for w in upstream.warnings:
        err.print(f"[yellow]warning:[/] {text(w)}", highlight=False)
    for name, why in upstream.skipped.items():
        err.print(f"[red]skipped[/] {text(repr(name))}: {text(why)}", highlight=False)
    err.print(f"wrote {len(upstream.written)} motion(s) to {text(upstream.output)}"
              + (f", skipped {len(upstream.skipped)}" if upstream.skipped else ""))


def _print_plan(plan: ConvertPlan, source_format: str) -> None:
    tasks = plan.tasks
    if plan.single:
        task = tasks[0]
        evidence = task.evidence
        if evidence is not None and evidence.pending is not None:
            _print(text(evidence.pending.single))
        else:
            how = "detected: " + task.reason if source_format == "auto" else "--from"
            _print(f"format: {text(task.format)} ({text(how)})")
            _print(f"  layout: {formats.description(task.format)}")
        return
    counts = Counter(t.format for t in tasks)
    labels = {k.name: k.label for k in formats.PENDING_KINDS}
    parts = ", ".join(f"{n} {labels.get(fmt, fmt)}" for fmt, n in sorted(counts.items()) if fmt != "error")
    bad = counts.get("error", 0)
    _print(f"inputs: {len(tasks)} file(s): {parts or 'none readable'}"
           + (f"; {bad} not recognized" if bad else "")
           + (" (detected)" if source_format == "auto" else ""))
    for fmt in sorted(counts):
        if fmt not in ("error", formats.PICKLE.name):
            _print(f"  {text(labels.get(fmt, fmt))}: {text(formats.description(fmt))}")


def _note_group(note: str) -> str:
    """Notes that differ only in their numbers (margins, counts) are one line for a dataset."""
    return re.sub(r"-?\d+(\.\d+)?%?", "#", re.sub(r"; FK residual[^)]*", "", note))


def _print_notes(results: list[InputResult], single: bool, pending: bool) -> None:
    """Notes (what was detected, decided, assumed): all of them for one input, grouped for many."""
    if single:
        for note in [n for r in results for n in r.notes]:
            if not note.startswith("format ") or pending:
                _print(f"  {text(note)}")
        return
    groups: dict[str, list[str]] = {}
    for r in results:
        for n in r.notes:
            if n.startswith("format ") and "(detected" not in n:
                continue
            groups.setdefault(_note_group(n), []).append(n)
    ranked = sorted(groups.values(), key=lambda v: -len(v))
    for notes in ranked[:16]:
        more = f" (and {len(notes) - 1} like it)" if len(notes) > 1 else ""
        _print(f"  {text(notes[0])}{more}")
    if len(ranked) > 16:
        _print(f"  ... and {len(ranked) - 16} more kinds of notes")


def _print_results(result: ConvertResult) -> None:
    """Notes, warnings, failures and the summary; every user-supplied part (names, keys, paths,
    messages quoting files) printed verbatim."""
    results, rows, out = result.inputs, result.rows, result.output
    pending = result.tasks[0].evidence is not None and result.tasks[0].evidence.pending is not None
    _print_notes(results, result.single, pending)
    warned = [w for r in results for w in r.warnings]
    for w in warned[:MAX_LISTED]:
        _print(f"[yellow]warning:[/] {text(w)}")
    if len(warned) > MAX_LISTED:
        _print(f"[yellow]warning:[/] ... and {len(warned) - MAX_LISTED} more warning(s)")
    failed: list[Row] = result.failed
    for r in failed[:MAX_LISTED]:
        _print(f"[red]failed[/] {text(f'{r.source} [{r.name}]')}: {text(r.note.splitlines()[0] if r.note else '')}")
    if len(failed) > MAX_LISTED:
        _print(f"[red]failed[/] ... and {len(failed) - MAX_LISTED} more (see manifest.csv)")
    existing = sum(r.kept for r in rows)
    converted = sum(r.status == "converted" for r in rows) - existing
    frames = sum(r.frames or 0 for r in rows if r.status != "failed")
    summary = f"wrote {converted} motion(s) to {text(out)}"
    if existing:
        summary += f", kept {existing} complete from an earlier run"
    if failed:
        summary += f", [red]{len(failed)} failed[/]"
    summary += f"; {frames / 50.0 / 60.0:.1f} min of motion; manifest: {text(out / 'manifest.csv')}"
    _print(summary)


__all__ = ["convert_command", "register", "run_convert"]
