"""What ``convert`` prints (its typer signature lives in `motionref.cli.format`; the work is
`motionref.conversion.convert`).

Exit codes: 0 ok, 1 some motions failed or were skipped, 2 usage or I/O error.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path

import typer

from motionref import formats
from motionref.cli import console
from motionref.cli.console import text
from motionref.conversion import ConvertOptions, ConvertPlan, ConvertResult, InputResult, convert
from motionref.datasets import BatchOptions, Row

MAX_LISTED = 30
"""Failures / warnings printed one per line before the rest are only counted."""

_print = console.say
"""A message on stderr: rich markup, with every user-supplied part escaped by `text`."""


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


__all__ = ["run_convert"]
