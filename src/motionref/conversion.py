"""``convert``: one input file or a folder tree of them -> a dataset folder (`motionref.convert`).

    import motionref
    result = motionref.convert("clips/", "dataset/")        # every file, formats detected
    result.rows                                             # one manifest row per motion

`plan` lists the input files (each with its detected format and, for one-motion-per-file
formats, its motion name); `convert_input` converts one file and writes its motion folders
(each atomically: a folder exists only once complete); `convert` runs the inputs on the batch's
executor and writes ``manifest.csv`` and ``motion_summary.txt`` (`motionref.datasets`). A
single input whose format converts itself the way its own tools do (the upstream SONIC pickle,
byte for byte) goes through that format's ``convert_file``.

With Ray on a cluster (``--ray-address``), the inputs and the output folder must be on a file
system every node sees.
"""

from __future__ import annotations

import os
import shutil
import traceback
import warnings
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

from motionref import formats
from motionref.datasets import (
    BatchOptions,
    Claims,
    Row,
    existing_row,
    finish_dataset,
    is_complete,
    output_lock,
    remove_stale_temporaries,
    run_motions,
)
from motionref.errors import MotionIOError, SourceError, UsageError
from motionref.executor import ExecutorError
from motionref.formats import Evidence, FolderSink, ImportOptions, ImportResult, ReadOptions
from motionref.io.folder import write_files_atomically
from motionref.io.names import UnsafeNameError, check_motion_name


@dataclass(frozen=True)
class ConvertOptions:
    """What ``convert`` does with the inputs: ``source_format`` (``auto`` detects each file),
    the importers' options, CSV ``precision`` (decimals), and unsafe motion names mapped to safe
    folder names (``rename_unsafe``) instead of skipped."""

    source_format: str = "auto"
    importer: ImportOptions = field(default_factory=ImportOptions)
    precision: int = 6
    rename_unsafe: bool = False

    def __post_init__(self) -> None:
        if self.source_format != "auto" and self.source_format not in formats.names():
            raise UsageError(f"unknown --from {self.source_format!r} (known: auto, {', '.join(formats.names())})")
        if self.importer.bodies is not None and self.importer.bodies[0] != 0:
            raise UsageError(f"--bodies {','.join(map(str, self.importer.bodies))}: the body set must start "
                             "with 0 (the root)")


@dataclass(frozen=True)
class Task:
    """One input file to convert: its ``evidence`` (the planned format: a name, a pending kind,
    or None with ``error`` saying why it cannot be read) and motion ``name`` for one-motion
    formats."""

    index: int
    path: Path
    source: str
    evidence: Evidence | None
    name: str | None
    error: str = ""
    part: tuple[int, int] | None = None
    """(i, n): this task converts the i-th of n slices of a many-motion file's motions (``--jobs``
    splits such a file: each slice is one task; every motion belongs to one slice by its name)."""

    @property
    def format(self) -> str:
        return "error" if self.evidence is None else self.evidence.format

    def owns(self, name: str) -> bool:
        """Whether the motion ``name`` (a folder name, or the key of a motion that fails) is this
        task's: always, unless the task is one slice of a file."""
        if self.part is None:
            return True
        index, count = self.part
        return zlib.crc32(name.encode("utf-8", "surrogateescape")) % count == index

    @property
    def first_part(self) -> bool:
        """Whether this task reports what concerns the whole file (notes, a file that cannot be read)."""
        return self.part is None or self.part[0] == 0

    @property
    def reason(self) -> str:
        return self.error if self.evidence is None else self.evidence.reason


@dataclass(frozen=True)
class ConvertPlan:
    """What ``convert`` is about to do: the input ``tasks`` (``single``: one input file), or
    ``converts_itself``: the format of a single input that converts it its own way."""

    tasks: list[Task]
    single: bool
    converts_itself: formats.Format | None = None


@dataclass
class InputResult:
    """What converting one input file did."""

    index: int
    source: str
    format: str
    rows: list[Row] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    error: str | None = None


@dataclass
class ConvertResult:
    """What ``convert`` did: the ``output`` folder, the planned ``tasks``, one result per input,
    the manifest ``rows``; or, for a single input its format converted itself, ``upstream``
    (that format's result: ``written``, ``skipped``, ``warnings``)."""

    output: Path
    tasks: list[Task] = field(default_factory=list)
    inputs: list[InputResult] = field(default_factory=list)
    rows: list[Row] = field(default_factory=list)
    upstream: Any = None
    single: bool = False

    @property
    def failed(self) -> list[Row]:
        return [r for r in self.rows if r.status == "failed"]

    @property
    def ok(self) -> bool:
        if self.upstream is not None:
            return not self.upstream.skipped
        return not self.failed


# ---- planning ----------------------------------------------------------------------------------
def motion_name_for(relative: Path) -> str:
    """Motion name of an input file: its path below the input root without the extension, the
    parts joined by ``__`` (``walks/slow.csv`` -> ``walks__slow``)."""
    return "__".join(relative.with_suffix("").parts)


def _walk(root: Path, exclude: Path | None, extensions: tuple[str, ...]) -> list[Path]:
    found = []
    for folder, dirs, files in os.walk(root, followlinks=False):
        here = Path(folder)
        dirs[:] = sorted(d for d in dirs if not d.startswith(".")
                         and (exclude is None or (here / d).resolve() != exclude))
        for f in sorted(files):
            if not f.startswith(".") and Path(f).suffix.lower() in extensions:
                found.append(here / f)
    return found


def plan(input_path: Path, fmt: str = "auto", output: Path | None = None, rename_unsafe: bool = False,
         options: ImportOptions | None = None) -> list[Task]:
    """The tasks for a file or folder tree (sorted by path); ``fmt`` is ``auto`` or a format.

    In a folder every file with an input extension (of ``fmt`` when given) is a task; hidden
    files and folders and the ``output`` folder are left out. Detection is the cheap pass
    (pickles and headerless CSVs stay pending). Detection failures and name collisions become
    tasks with an ``error`` so that they are reported with the rest.
    """
    input_path = Path(input_path)
    if input_path.is_file():
        files = [input_path]
        root = input_path.parent
    elif input_path.is_dir():
        files = _walk(input_path, output.resolve() if output is not None else None, formats.extensions(fmt))
        root = input_path
    else:
        raise SourceError(f"{input_path}: no such file or directory")
    tasks: list[Task] = []
    names: dict[str, str] = {}
    taken: set[str] = set()
    for i, path in enumerate(files):
        relative = path.relative_to(root)
        source = relative.as_posix()
        if fmt == "auto":
            try:
                evidence = formats.detect(path, options, content=False)
            except SourceError as exc:
                tasks.append(Task(i, path, source, None, motion_name_for(relative), str(exc)))
                continue
        else:
            evidence = Evidence(fmt, "--from", detected=False)
        name: str | None = None
        if evidence.pending is not None or not formats.get(evidence.format).many_motions:
            wanted = motion_name_for(relative)
            try:
                name = check_motion_name(wanted, rename=rename_unsafe, taken=taken)
            except UnsafeNameError as exc:
                tasks.append(Task(i, path, source, None, wanted, str(exc)))
                continue
            if name in names and evidence.pending is not formats.PICKLE:
                tasks.append(Task(i, path, source, None, name,
                                  f"motion name {name!r} is taken by {names[name]}; rename one of the files"))
                continue
            names.setdefault(name, source)
            taken.add(name)
        tasks.append(Task(i, path, source, evidence, name))
    return tasks


# ---- one input -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Settings:
    """How inputs write: output dataset folder, convert options, overwrite policy, the run's claims."""

    output: Path
    convert: ConvertOptions = field(default_factory=ConvertOptions)
    force: bool = False
    resume: bool = False
    claims: Claims | None = None


class _Sink(FolderSink):
    """The convert job's `FolderSink`: claims each name, honours --force / --resume, records rows."""

    def __init__(self, settings: Settings, task: Task, result: InputResult):
        self.settings = settings
        self.source = task.source
        self.task = task
        self.result = result
        self.precision = settings.convert.precision

    def save(self, name: str, files: dict[str, bytes], *, frames: int, joints: int, bodies: int,
             key: str = "") -> None:
        if not self.task.owns(name) or not self._claim(name, key):
            return
        claims = self.settings.claims
        retry = claims is not None and claims.permitted(name)  # an attempt whose worker died wrote it
        if not retry and not self._writable(name):
            return
        if claims is not None:
            claims.permit(name)
        write_files_atomically(self.settings.output / name, files,
                               force=self.settings.force or self.settings.resume or retry)
        self.result.rows.append(Row(name, self.source, frames, "converted", "", joints, bodies, key))

    def fail(self, name: str, why: str, key: str = "") -> None:
        if self.task.owns(name):
            self.result.rows.append(Row(name, self.source, None, "failed", why, key=key))

    def note(self, result: ImportResult) -> None:
        if self.task.first_part:
            self.result.notes.extend(result.notes)
        self.result.warnings.extend(result.warnings)

    def keep(self, names: list[str]) -> None:
        for name in names:
            if self.task.owns(name):
                self.result.rows.append(existing_row(self.settings.output / name, self.source))

    def _claim(self, name: str, key: str) -> bool:
        if self.settings.claims is None:
            return True
        first = self.settings.claims.claim(name, f"{self.source} [{key}]" if key else self.source)
        if first is None:
            return True
        self.fail(name, f"motion name {name!r} is already written by {first} in this run; not overwritten "
                        "(rename one of the inputs or keys)", key)
        return False

    def _writable(self, name: str) -> bool:
        """Whether to write motion ``name`` (records an ``existing`` / ``failed`` row when not)."""
        folder = self.settings.output / name
        if folder.exists():
            if self.settings.resume and is_complete(folder):
                self.result.rows.append(existing_row(folder, self.source))
                return False
            if not (self.settings.force or self.settings.resume):
                self.fail(name, f"{folder} already exists (use --force or --resume)")
                return False
        return True


def _one_motion(evidence: Evidence) -> bool:
    """Whether the file holds one motion named after it (a pickle's content decides that)."""
    if evidence.pending is not None:
        return evidence.pending is not formats.PICKLE
    return not formats.get(evidence.format).many_motions


def convert_input(task: Task, settings: Settings) -> InputResult:
    """Convert one input file and write its motion folders into ``settings.output``.

    Never raises for a bad input: the failure is in ``result.error`` (and a ``failed`` row).
    """
    result = InputResult(task.index, task.source, task.format)
    if task.evidence is None:
        result.error = task.error
        result.rows.append(Row(task.name or Path(task.source).stem, task.source, None, "failed", task.error))
        return result
    options = settings.convert
    if settings.resume and task.name and _one_motion(task.evidence):
        folder = settings.output / task.name
        if folder.exists() and is_complete(folder):
            result.rows.append(existing_row(folder, task.source))
            return result
    try:
        evidence = formats.resolve(task.path, task.format, options.importer)
        result.format = evidence.format
        want = None
        if settings.resume or task.part is not None:
            def want(name: str) -> bool:
                return task.owns(name) and not (settings.resume and is_complete(settings.output / name))
        fmt = formats.get(evidence.format)
        if task.path.suffix.lower() not in fmt.extensions:
            raise SourceError(f"{task.path.name}: --from {fmt.name} reads {', '.join(fmt.extensions)} files")
        read = ReadOptions(options.importer, task.name, evidence, options.rename_unsafe, want)
        fmt.write_folders(task.path, read, _Sink(settings, task, result))
    except Exception as exc:  # one bad input must not stop the others
        message = str(exc) or type(exc).__name__
        if not isinstance(exc, (ValueError, OSError)):
            message = f"internal error {type(exc).__name__}: {message}\n{traceback.format_exc(limit=4)}"
        result.error = message
        if task.first_part:
            result.rows.append(Row(task.name or Path(task.source).stem, task.source, None, "failed", message))
    return result


def split_tasks(tasks: list[Task], parts: int) -> list[Task]:
    """Each many-motion file as ``parts`` tasks (one slice of its motions each), so that
    ``--jobs`` runs one file's motions in parallel; other tasks as they are."""
    if parts <= 1:
        return tasks
    split: list[Task] = []
    for task in tasks:
        if task.evidence is None or _one_motion(task.evidence):
            split.append(task)
        else:
            split.extend(replace(task, part=(i, parts)) for i in range(parts))
    return split


def merge_parts(results: list[InputResult]) -> list[InputResult]:
    """One result per input file from the results of its slices (in task order)."""
    merged: dict[int, InputResult] = {}
    for result in results:
        first = merged.get(result.index)
        if first is None:
            merged[result.index] = result
            continue
        first.rows.extend(result.rows)
        first.notes.extend(n for n in result.notes if n not in first.notes)
        first.warnings.extend(w for w in result.warnings if w not in first.warnings)
        if first.format in ("error", *(k.name for k in formats.PENDING_KINDS)) and result.format:
            first.format = result.format
        first.error = first.error or result.error
    return list(merged.values())


def run_inputs(tasks: list[Task], settings: Settings, batch: BatchOptions = BatchOptions(),
               on_done: Callable[[InputResult], None] | None = None) -> list[InputResult]:
    """Convert every task on the batch's executor; the results in task order. ``on_done`` is
    called in this process as each task finishes (progress). Motion names are claimed per run:
    a name a second input ends up with is refused for it (a ``failed`` row), never overwritten."""
    settings.output.mkdir(parents=True, exist_ok=True)
    if settings.resume:
        remove_stale_temporaries(settings.output)
    claims = settings.claims or Claims.new(settings.output)
    settings = replace(settings, claims=claims)
    claims.folder.mkdir(exist_ok=True)
    by_name = {str(t.index): t for t in tasks}
    work = split_tasks(tasks, batch.jobs)  # a many-motion file: one task per slice of its motions
    left = {str(t.index): 0 for t in tasks}
    for t in work:
        left[str(t.index)] += 1

    def progress(name: str) -> None:
        left[name] -= 1
        if on_done is not None and not left[name]:
            task = by_name[name]
            on_done(InputResult(task.index, task.source, task.format))

    try:
        outcomes = run_motions(partial(convert_input, settings=settings), work, [str(t.index) for t in work],
                               batch, progress)
    except ExecutorError as exc:
        raise SourceError(str(exc)) from exc
    finally:
        shutil.rmtree(claims.folder, ignore_errors=True)
    results = []
    for task, outcome in zip(work, outcomes, strict=True):
        if outcome.value is not None:
            results.append(outcome.value)
        else:  # convert_input reports its own failures; this is a crash of the worker itself
            result = InputResult(task.index, task.source, task.format, error=outcome.error)
            result.rows.append(Row(task.name or task.path.stem, task.source, None, "failed", outcome.error or ""))
            results.append(result)
    return merge_parts(results)


def collect_rows(results: list[InputResult]) -> list[Row]:
    """Every manifest row, sorted by name then source."""
    rows = [row for result in results for row in result.rows]
    rows.sort(key=lambda r: (r.name, r.source))
    return rows


# ---- the command ---------------------------------------------------------------------------------
def default_output(input_path: Path) -> Path:
    """Next to the input, named after it: ``clips.pkl`` -> ``clips``, ``clips/`` -> ``clips_motions``."""
    if input_path.is_dir():
        return input_path.with_name(input_path.resolve().name + "_motions")
    return input_path.with_suffix("")


def self_converting_format(path: Path, options: ConvertOptions) -> tuple[formats.Format, Evidence | None] | None:
    """The format of one input file when that format converts a file itself (the upstream
    pickle: byte-identical to its converter), with the detection's evidence (its content: the
    loaded pickle, not loaded again); None for the generic convert job. A pickle is only loaded
    when its first bytes could be such a format."""
    evidence = None
    if options.source_format != "auto":
        fmt = formats.get(options.source_format)
    elif path.suffix.lower() in formats.PICKLE_EXTENSIONS:
        peeked = formats.peek_pickle(path)
        if peeked is not None and not _converts_itself(peeked):
            return None
        try:
            evidence = formats.detect(path, options.importer)
            fmt = formats.get(evidence.format)
        except (SourceError, ValueError, OSError):
            return None  # the generic path reports it
    else:
        return None
    return (fmt, evidence) if _converts_itself(fmt) else None


def _converts_itself(fmt: formats.Format) -> bool:
    return type(fmt).convert_file is not formats.Format.convert_file


def convert(
    input_path: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    options: ConvertOptions = ConvertOptions(),
    batch: BatchOptions = BatchOptions(),
    *,
    on_plan: Callable[[ConvertPlan], None] | None = None,
    on_done: Callable[[InputResult], None] | None = None,
) -> ConvertResult:
    """Convert ``input_path`` (a file, or a folder tree of files) into the dataset ``output``.

    ``on_plan(plan)`` is called once the inputs are planned (before anything is
    written), ``on_done`` as each input finishes. Raises `MotionIOError` / `SourceError` /
    `UsageError` when nothing can be converted (no inputs, existing motions without
    ``--force`` / ``--resume``, a single input that cannot be read); failures of some inputs
    among others are rows of the result.
    """
    input_path = Path(input_path)
    if not input_path.exists():
        raise MotionIOError(f"{input_path}: no such file")
    if input_path.is_file():
        found = self_converting_format(input_path, options)
        if found is not None:
            fmt, evidence = found
            if on_plan is not None:
                on_plan(ConvertPlan([], True, fmt))
            read = ReadOptions(options.importer, evidence=evidence, rename_unsafe=options.rename_unsafe)
            target = Path(output) if output is not None else default_output(input_path)
            if target.exists() and not target.is_dir():
                raise MotionIOError(f"{target}: exists and is not a folder")
            with output_lock(target), warnings.catch_warnings():  # one writer; --resume the upstream way
                warnings.simplefilter("ignore")
                upstream = fmt.convert_file(input_path, target, read, precision=options.precision,
                                            force=batch.force, resume=batch.resume, jobs=batch.jobs)
            return ConvertResult(Path(upstream.output), upstream=upstream, single=True)
    out = Path(output) if output is not None else default_output(input_path)
    if out.exists() and not out.is_dir():
        raise MotionIOError(f"{out}: exists and is not a folder")
    with output_lock(out):  # one writer per output, from planning on; an output left empty is removed
        return _convert_into(input_path, out, options, batch, on_plan, on_done)


def _convert_into(input_path: Path, out: Path, options: ConvertOptions, batch: BatchOptions,
                  on_plan: Callable[[ConvertPlan], None] | None,
                  on_done: Callable[[InputResult], None] | None) -> ConvertResult:
    single = input_path.is_file()
    tasks = plan(input_path, options.source_format, out, options.rename_unsafe, options.importer)
    if not tasks:
        kinds = ", ".join(formats.extensions(options.source_format))
        raise SourceError(f"{input_path}: no input files ({kinds}) found")
    if single and tasks[0].evidence is None:
        raise SourceError(tasks[0].error)
    if single and tasks[0].evidence.pending is not None and tasks[0].evidence.pending is not formats.PICKLE:
        # decide the content-decided format now, so that the plan names it with its evidence
        evidence = formats.resolve(tasks[0].path, tasks[0].format, options.importer)
        tasks = [replace(tasks[0], evidence=Evidence(evidence.format, evidence.reason.removeprefix("detected: "),
                                                     detected=False))]
    if on_plan is not None:
        on_plan(ConvertPlan(tasks, single))
    if not batch.force and not batch.resume:
        existing = [t.name for t in tasks if t.name and t.evidence is not None and (out / t.name).exists()]
        if existing:
            raise MotionIOError(f"{out}: {len(existing)} motion folder(s) already exist ({', '.join(existing[:3])}); "
                                "use --force to overwrite or --resume to keep them")
    settings = Settings(out, options, batch.force, batch.resume)
    results = run_inputs(tasks, settings, batch, on_done)
    if single and results[0].error is not None:
        raise SourceError(results[0].error)
    rows = collect_rows(results)
    if any(r.status == "converted" for r in rows):
        finish_dataset(out, rows)  # a run where every input failed writes no dataset files (nor clobbers them)
    return ConvertResult(out, tasks, results, rows, single=single)


__all__ = ["ConvertOptions", "ConvertPlan", "ConvertResult", "InputResult", "Task", "collect_rows", "convert", "convert_input",
           "default_output", "merge_parts", "motion_name_for", "plan", "run_inputs", "split_tasks"]
