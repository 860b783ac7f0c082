"""The ``convert`` command's work (its typer signature lives in `motionref.cli.format`).

``convert``: one input file or a folder tree of them -> a dataset folder. A single upstream
pickle (``sonic-pkl``) goes through the upstream-identical converter; everything else through
`motionref.sources.batch` (the one executor, ``--resume``, ``manifest.csv``). ``export`` is
`motionref.jobs.export_dataset`.

Exit codes: 0 ok, 1 some motions failed or were skipped, 2 usage or I/O error.
"""

from __future__ import annotations

import re
import shutil
import warnings
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import typer

from motionref.cli import console
from motionref.cli.console import text
from motionref.executor import EXECUTORS
from motionref.robot import g1
from motionref.sources import registry
from motionref.sources.common import ImportOptions, SourceError, read_joint_names_file

MAX_LISTED = 30
"""Failures / warnings printed one per line before the rest are only counted."""


def _print(message: str) -> None:
    """A message on stderr: rich markup, with every user-supplied part escaped by `text`."""
    console.say(message)


# ---- convert -----------------------------------------------------------------------------------
def run_convert(
    input_path: Path,
    output: Path | None,
    *,
    source_format: str = "auto",
    force: bool = False,
    precision: int = 6,
    allow_unsafe_pickle: bool = False,
    rename_unsafe: bool = False,
    input_fps: float | None = None,
    bodies: str | None = None,
    body_indexes: str | None = None,
    joint_names: Path | None = None,
    layout: str | None = None,
    joint_order: str = "auto",
    up_axis: str = "auto",
    length_unit: str | None = None,
    jobs: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    resume: bool = False,
) -> None:
    """The ``convert`` command (raises ``typer.Exit`` with the exit code)."""
    cli = console
    fail = cli.fail
    if not input_path.exists():
        fail(f"{input_path}: no such file")
    if source_format != "auto" and source_format not in registry.FORMATS:
        fail(f"unknown --from {source_format!r} (known: auto, {', '.join(registry.FORMATS)})")
    if executor not in EXECUTORS:
        fail(f"unknown --executor {executor!r} (known: {', '.join(EXECUTORS)})")
    if resume and force:
        fail("--resume keeps complete motions and --force overwrites them: pass one of them")
    if ray_address and executor != "ray":
        fail("--ray-address needs --executor ray")

    if input_path.is_file() and not resume:
        fmt = source_format
        if fmt == "auto" and input_path.suffix.lower() in registry.PICKLE_EXTENSIONS:
            fmt = _single_pickle_format(input_path, allow_unsafe_pickle)
        if fmt == "sonic-pkl":
            ignored = [flag for flag, value in (("--input-fps", input_fps), ("--bodies", bodies),
                                                ("--body-indexes", body_indexes), ("--joint-names", joint_names),
                                                ("--layout", layout))
                       if value is not None]
            if ignored:
                _print(f"[yellow]warning:[/] {text(', '.join(ignored))} ignored: upstream pickles are converted as stored")
            _convert_sonic_legacy(input_path, output, source_format, force, precision,
                                  allow_unsafe_pickle, rename_unsafe)
            return

    try:
        options = ImportOptions(
            input_fps=input_fps,
            bodies=None if bodies is None else tuple(g1.parse_body_set(bodies)),
            body_indexes=None if body_indexes is None else tuple(g1.parse_body_set(body_indexes)),
            joint_names=None if joint_names is None else read_joint_names_file(joint_names),
            layout=layout,
            joint_order=joint_order,
            up_axis=up_axis,
            length_unit=length_unit,
            allow_unsafe_pickle=allow_unsafe_pickle,
        )
    except (SourceError, ValueError) as exc:
        fail(str(exc))
    if options.bodies is not None and options.bodies[0] != 0:
        fail(f"--bodies {bodies}: the body set must start with 0 (the root)")
    if allow_unsafe_pickle:
        _print("[yellow]warning:[/] --allow-unsafe-pickle: code inside the pickles can run")
    _convert_generic(input_path, output, source_format, options, force=force, precision=precision,
                     rename_unsafe=rename_unsafe, jobs=jobs, executor=executor,
                     ray_address=ray_address, resume=resume)


def _single_pickle_format(path: Path, allow_unsafe: bool) -> str:
    """``sonic-pkl`` when one input pickle is an upstream pickle (then converted byte-identically),
    else ``auto`` (the generic path reads and names its layout, or says "unknown layout")."""
    if registry.peek_pickle(path) not in ("sonic-pkl", None):
        return "auto"
    try:
        data = registry.load_input_pickle(path, ImportOptions(allow_unsafe_pickle=allow_unsafe))
        return registry.detect_pickle(data, path.name).format
    except (SourceError, ValueError, OSError):
        return "auto"  # the generic path reports it


def _convert_sonic_legacy(input_path: Path, output: Path | None, source_format: str, force: bool,
                          precision: int, allow_unsafe_pickle: bool, rename_unsafe: bool) -> None:
    """One upstream pickle, converted byte-identically to the upstream converter."""
    from motionref.sources.sonic_pkl import convert_sonic_pickle

    cli = console
    err = cli.err
    err.print(f"format: sonic-pkl (upstream joblib pickle){' (detected)' if source_format == 'auto' else ''}")
    if allow_unsafe_pickle:
        err.print("[yellow]warning:[/] --allow-unsafe-pickle: code inside the pickle can run")

    def run() -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return convert_sonic_pickle(input_path, output, precision=precision, force=force,
                                        allow_unsafe=allow_unsafe_pickle, rename_unsafe=rename_unsafe)

    try:
        result = run()
    except cli.USER_ERRORS as exc:
        cli.fail(str(exc))
    for w in result.warnings:
        err.print(f"[yellow]warning:[/] {text(w)}", highlight=False)
    for name, why in result.skipped.items():
        err.print(f"[red]skipped[/] {text(repr(name))}: {text(why)}", highlight=False)
    err.print(f"wrote {len(result.written)} motion(s) to {text(result.output)}"
              + (f", skipped {len(result.skipped)}" if result.skipped else ""))
    raise typer.Exit(1 if result.skipped else 0)


def default_output(input_path: Path) -> Path:
    """Next to the input, named after it: ``clips.pkl`` -> ``clips``, ``clips/`` -> ``clips_motions``."""
    if input_path.is_dir():
        return input_path.with_name(input_path.resolve().name + "_motions")
    return input_path.with_suffix("")


def _convert_generic(input_path: Path, output: Path | None, source_format: str, options: ImportOptions, *,
                     force: bool, precision: int, rename_unsafe: bool, jobs: int, executor: str,
                     ray_address: str | None, resume: bool) -> None:
    from motionref.sources import batch

    cli = console
    out = output if output is not None else default_output(input_path)
    if out.exists() and not out.is_dir():
        cli.fail(f"{out}: exists and is not a folder")
    single = input_path.is_file()
    try:
        tasks = batch.plan_inputs(input_path, source_format, out, rename_unsafe)
    except (SourceError, OSError) as exc:
        cli.fail(str(exc))
    if not tasks:
        kinds = ", ".join(registry.INPUT_EXTENSIONS if source_format == "auto" else registry.extensions(source_format))
        cli.fail(f"{input_path}: no input files ({kinds}) found")
    if single and tasks[0].format == "error":
        cli.fail(tasks[0].reason)
    if single and tasks[0].format == registry.HEADERLESS_CSV:
        # decide the quaternion order now, so that the plan names the format with its evidence
        try:
            fmt, reason, _ = registry.resolve(tasks[0].path, registry.HEADERLESS_CSV, options)
        except (SourceError, OSError) as exc:
            cli.fail(str(exc))
        tasks = [replace(tasks[0], format=fmt, reason=reason.removeprefix("detected: "))]
    _print_plan(tasks, source_format, single)
    if not force and not resume:
        existing = [t.name for t in tasks if t.name and t.format != "error" and (out / t.name).exists()]
        if existing:
            cli.fail(f"{out}: {len(existing)} motion folder(s) already exist ({', '.join(existing[:3])}); "
                     "use --force to overwrite or --resume to keep them")

    created = not out.exists()
    settings = batch.Settings(out, options, source_format, precision, force, resume, rename_unsafe)
    with cli.progress_bar(len(tasks), "converting") as advance:
        try:
            results = batch.run_tasks(tasks, settings, jobs=jobs, executor=executor, ray_address=ray_address,
                                      on_done=lambda r: advance(r.source))
        except SourceError as exc:
            cli.fail(str(exc))
    if single and results[0].error is not None:
        if created and out.is_dir() and not any(not p.name.startswith(".") for p in out.iterdir()):
            shutil.rmtree(out, ignore_errors=True)  # nothing was written: leave no empty dataset behind
        cli.fail(results[0].error)
    rows = batch.collect_rows(results)
    batch.finish_dataset(out, rows)
    _print_results(results, rows, out, single, pending=tasks[0].format in registry.PENDING)
    raise typer.Exit(1 if any(r.status == "failed" for r in rows) else 0)


def _print_plan(tasks: list[Any], source_format: str, single: bool) -> None:
    if single:
        task = tasks[0]
        if task.format == registry.PICKLE:
            _print("format: decided by the pickle's content")
        elif task.format == registry.HEADERLESS_CSV:
            _print(f"format: headerless CSV ({text(task.reason)}): the root quaternion order decides "
                   "between lafan-csv (x y z w) and kimodo-csv (w x y z), from the data")
        else:
            how = "detected: " + task.reason if source_format == "auto" else "--from"
            _print(f"format: {text(task.format)} ({text(how)})")
            _print(f"  layout: {registry.description(task.format)}")
        return
    counts = Counter(t.format for t in tasks)
    pending = {registry.PICKLE: "pickle (by content)", registry.HEADERLESS_CSV: "headerless CSV (by data)"}
    parts = ", ".join(f"{n} {pending.get(fmt, fmt)}" for fmt, n in sorted(counts.items()) if fmt != "error")
    bad = counts.get("error", 0)
    _print(f"inputs: {len(tasks)} file(s): {parts or 'none readable'}"
           + (f"; {bad} not recognized" if bad else "")
           + (" (detected)" if source_format == "auto" else ""))
    for fmt in sorted(counts):
        if fmt not in ("error", registry.PICKLE):
            _print(f"  {text(pending.get(fmt, fmt))}: {text(registry.description(fmt))}")


def _note_group(note: str) -> str:
    """Notes that differ only in their numbers (margins, counts) are one line for a dataset."""
    return re.sub(r"-?\d+(\.\d+)?%?", "#", re.sub(r"; FK residual[^)]*", "", note))


def _print_results(results: list[Any], rows: list[Any], out: Path, single: bool, pending: bool = False) -> None:
    """Notes (what was detected, decided, assumed), warnings, failures and the summary; every
    user-supplied part (names, keys, paths, messages quoting files) printed verbatim."""
    if single:
        for note in [n for r in results for n in r.notes]:
            if not note.startswith("format ") or pending:
                _print(f"  {text(note)}")
    else:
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
    warned = [w for r in results for w in r.warnings]
    for w in warned[:MAX_LISTED]:
        _print(f"[yellow]warning:[/] {text(w)}")
    if len(warned) > MAX_LISTED:
        _print(f"[yellow]warning:[/] ... and {len(warned) - MAX_LISTED} more warning(s)")
    failed = [r for r in rows if r.status == "failed"]
    for r in failed[:MAX_LISTED]:
        _print(f"[red]failed[/] {text(f'{r.source} [{r.name}]')}: {text(r.note.splitlines()[0] if r.note else '')}")
    if len(failed) > MAX_LISTED:
        _print(f"[red]failed[/] ... and {len(failed) - MAX_LISTED} more (see manifest.csv)")
    converted = sum(r.status == "converted" for r in rows)
    existing = sum(r.status == "existing" for r in rows)
    frames = sum(r.frames or 0 for r in rows if r.status != "failed")
    summary = f"wrote {converted} motion(s) to {text(out)}"
    if existing:
        summary += f", kept {existing} complete from an earlier run"
    if failed:
        summary += f", [red]{len(failed)} failed[/]"
    summary += f"; {frames / 50.0 / 60.0:.1f} min of motion; manifest: {text(out / 'manifest.csv')}"
    _print(summary)
