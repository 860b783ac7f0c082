"""Converting many inputs into one dataset: planning, workers (processes or Ray), resume, manifest.

`plan_inputs` lists the input files of a file or folder tree (each with its detected format and,
for one-motion-per-file formats, its motion name); `convert_task` converts one file and writes
its motion folders (each atomically: a folder exists only once complete); `run_tasks` runs the
tasks serially, in ``jobs`` processes, or on Ray, calling back as each finishes; `finish_dataset`
writes ``manifest.csv`` and ``motion_summary.txt``. Outputs do not depend on the executor or the
number of workers: every file a task writes is a function of its input alone, and the dataset
files are written once at the end, sorted by name.

With Ray on a cluster (``--ray-address``), the inputs and the output folder must be on a file
system every node sees.
"""

from __future__ import annotations

import csv
import hashlib
import io
import os
import re
import shutil
import traceback
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

from motionref import formats as registry
from motionref.formats.common import ImportOptions, SourceError
from motionref.formats.sonic_pkl import check_motion_entry, upstream_files
from motionref.io.folder import save_motion, write_file_atomically, write_files_atomically
from motionref.io.layout import METADATA_FILE, SUMMARY_FILE
from motionref.io.metadata import format_summary
from motionref.io.names import UnsafeNameError, check_motion_name
from motionref.motion import FPS

MANIFEST_FILE = "manifest.csv"
MANIFEST_HEADER = ("name", "source", "frames", "duration", "status", "note", "key")
"""``manifest.csv`` columns: motion name, input file (relative to the input root), frames and
duration (s) at 50 Hz, status (``converted``, ``existing`` = already complete, kept by
``--resume``, ``failed``), why for a failure, and the motion's original key in a many-motion file
(a pickle key such as ``/home/.../walk``; empty when the motion is named after its file). The
``key`` column is last so that readers of the older six columns keep working."""

STATUSES = ("converted", "existing", "failed")


@dataclass(frozen=True)
class Task:
    """One input file to convert.

    ``format``: resolved name, or `registry.PICKLE` (the content decides) or ``"error"`` (the
    ``reason`` says why it cannot be read). ``name``: motion name for one-motion formats.
    """

    index: int
    path: Path
    source: str
    format: str
    name: str | None
    reason: str = ""


@dataclass(frozen=True)
class Settings:
    """How tasks write: output dataset folder, importer options, CSV precision, overwrite policy."""

    output: Path
    options: ImportOptions = field(default_factory=ImportOptions)
    format: str = "auto"
    precision: int = 6
    force: bool = False
    resume: bool = False
    rename_unsafe: bool = False
    run_id: str = ""
    """Set by `run_tasks`: motion names written in this run are claimed under it, so that two
    inputs that end up with one name never overwrite each other: the one that claims it second
    is refused (a ``failed`` row naming the first). With several workers which one comes second
    depends on timing; serially it is the later input."""


@dataclass
class Row:
    """One motion's line of the manifest (plus what ``motion_summary.txt`` needs)."""

    name: str
    source: str
    frames: int | None
    status: str
    note: str = ""
    joints: int = 0
    bodies: int = 0
    key: str = ""
    """The motion's key in its many-motion input file (the manifest's ``key`` column)."""

    @property
    def duration(self) -> float | None:
        """Length in seconds at 50 Hz."""
        return None if self.frames is None else self.frames / FPS


@dataclass
class TaskResult:
    """What converting one input file did."""

    index: int
    source: str
    format: str
    rows: list[Row] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    error: str | None = None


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


def plan_inputs(input_path: Path, fmt: str, output: Path | None = None,
                rename_unsafe: bool = False) -> list[Task]:
    """The tasks for a file or folder tree (sorted by path); ``fmt`` is ``auto`` or a format.

    In a folder every file with an input extension (of ``fmt`` when given) is a task; hidden
    files and folders and the ``output`` folder are left out. Detection failures and name
    collisions become tasks of format ``"error"`` so that they are reported with the rest.
    """
    input_path = Path(input_path)
    if input_path.is_file():
        files = [input_path]
        root = input_path.parent
    elif input_path.is_dir():
        exts = registry.INPUT_EXTENSIONS if fmt == "auto" else registry.extensions(fmt)
        exclude = output.resolve() if output is not None else None
        files = _walk(input_path, exclude, exts)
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
                detection = registry.detect_file(path)
                task_format, reason = detection.format, detection.reason
            except SourceError as exc:
                tasks.append(Task(i, path, source, "error", motion_name_for(relative), str(exc)))
                continue
        else:
            task_format, reason = fmt, "--from"
        name: str | None = None
        if task_format in registry.SINGLE_MOTION_FORMATS or task_format == registry.PICKLE:
            wanted = motion_name_for(relative)
            try:
                name = check_motion_name(wanted, rename=rename_unsafe, taken=taken)
            except UnsafeNameError as exc:
                tasks.append(Task(i, path, source, "error", wanted, str(exc)))
                continue
            if name in names and task_format != registry.PICKLE:
                tasks.append(Task(i, path, source, "error", name,
                                  f"motion name {name!r} is taken by {names[name]}; rename one of the files"))
                continue
            names.setdefault(name, source)
            taken.add(name)
        tasks.append(Task(i, path, source, task_format, name, reason))
    return tasks


# ---- one task ----------------------------------------------------------------------------------
def is_complete(folder: Path) -> bool:
    """True when ``folder`` is a finished motion folder (folders are renamed into place whole)."""
    return (folder / METADATA_FILE).is_file() and (folder / "joint_pos.csv").is_file()


_SHAPE = re.compile(r"^\s+(\w+): \(([\d, ]+)\)", re.MULTILINE)


def existing_row(folder: Path, source: str) -> Row:
    """The manifest row of a complete motion folder (frames, joints, bodies from metadata.txt)."""
    text = (folder / METADATA_FILE).read_text(encoding="utf-8", errors="replace")
    shapes = {m.group(1): [int(v) for v in m.group(2).replace(" ", "").split(",") if v]
              for m in _SHAPE.finditer(text)}
    joints = shapes.get("joint_pos", [0, 0])
    bodies = shapes.get("body_pos", shapes.get("body_pos_w", [0, 0]))
    frames = joints[0] if joints else None
    match = re.search(r"Total timesteps: (\d+)", text)
    if match:
        frames = int(match.group(1))
    return Row(folder.name, source, frames, "existing", "", joints[1] if len(joints) > 1 else 0,
               bodies[1] if len(bodies) > 1 else 0)


def _target(settings: Settings, name: str, source: str, rows: list[Row]) -> bool:
    """Whether to write motion ``name`` (appends an ``existing`` / ``failed`` row when not)."""
    folder = settings.output / name
    if folder.exists():
        if settings.resume and is_complete(folder):
            rows.append(existing_row(folder, source))
            return False
        if not (settings.force or settings.resume):
            rows.append(Row(name, source, None, "failed", f"{folder} already exists (use --force or --resume)"))
            return False
    return True


def convert_task(task: Task, settings: Settings) -> TaskResult:
    """Convert one input file and write its motion folders into ``settings.output``.

    Never raises for a bad input: the failure is in ``result.error`` (and a ``failed`` row).
    """
    result = TaskResult(task.index, task.source, task.format)
    rows = result.rows
    if task.format == "error":
        result.error = task.reason
        rows.append(Row(task.name or Path(task.source).stem, task.source, None, "failed", task.reason))
        return result
    if settings.resume and task.name and task.format in registry.SINGLE_MOTION_FORMATS:
        folder = settings.output / task.name
        if folder.exists() and is_complete(folder):
            rows.append(existing_row(folder, task.source))
            return result
    try:
        fmt, reason, data = registry.resolve(task.path, task.format, settings.options)
        result.format = fmt
        if fmt == "sonic-pkl":
            _write_sonic(task, data, settings, result)
            return result
        want = None
        if settings.resume:
            def want(name: str) -> bool:
                return not is_complete(settings.output / name)
        imported = registry.read_resolved(task.path, fmt, reason, data, settings.options, task.name,
                                          rename_unsafe=settings.rename_unsafe, want=want)
        for name in imported.kept:
            rows.append(existing_row(settings.output / name, task.source))
        result.notes.extend(imported.notes)
        result.warnings.extend(imported.warnings)
        for motion in imported.motions:
            key = str(motion.info.get("source_key", ""))
            if not _claim(settings, motion.name, task.source, key, rows) or not _target(settings, motion.name,
                                                                                      task.source, rows):
                continue
            save_motion(motion, settings.output / motion.name, settings.precision,
                        force=settings.force or settings.resume)
            rows.append(Row(motion.name, task.source, motion.frames, "converted", "",
                            motion.num_joints, motion.num_bodies, key))
        for name, why in imported.skipped.items():
            rows.append(Row(name, task.source, None, "failed", why, key=name))
    except Exception as exc:  # one bad input must not stop the others
        message = str(exc) or type(exc).__name__
        if not isinstance(exc, (ValueError, OSError)):
            message = f"internal error {type(exc).__name__}: {message}\n{traceback.format_exc(limit=4)}"
        result.error = message
        rows.append(Row(task.name or Path(task.source).stem, task.source, None, "failed", message))
    return result


def _claims_dir(settings: Settings) -> Path:
    return settings.output / f".claims.tmp-{settings.run_id}"


def _claim(settings: Settings, name: str, source: str, key: str, rows: list[Row]) -> bool:
    """Claim motion ``name`` for ``source`` in this run (atomic across worker processes); False,
    with a ``failed`` row naming the first owner, when another input already wrote that name."""
    if not settings.run_id:
        return True
    marker = _claims_dir(settings) / hashlib.sha1(name.encode("utf-8", "surrogateescape")).hexdigest()
    owner = f"{source} [{key}]" if key else source
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        try:
            first = marker.read_text(encoding="utf-8", errors="replace")
        except OSError:
            first = "another input"
        rows.append(Row(name, source, None, "failed",
                        f"motion name {name!r} is already written by {first} in this run; not overwritten "
                        "(rename one of the inputs or keys)", key=key))
        return False
    with os.fdopen(fd, "w", encoding="utf-8", errors="surrogateescape") as fh:
        fh.write(owner)
    return True


def _write_sonic(task: Task, data: Any, settings: Settings, result: TaskResult) -> None:
    """Upstream pickle motions as the upstream converter writes them (byte for byte)."""
    if not isinstance(data, dict):
        raise SourceError(f"{task.source}: expected a dict of motions, got {type(data).__name__}")
    taken: set[str] = set()
    for key, entry in data.items():
        label = str(key)
        try:
            name = check_motion_name(label, rename=settings.rename_unsafe, taken=taken)
        except UnsafeNameError as exc:
            result.rows.append(Row(label, task.source, None, "failed", str(exc)))
            continue
        taken.add(name)
        problem = check_motion_entry(label, entry) if isinstance(entry, dict) else "not a dict"
        if problem is not None:
            result.rows.append(Row(label, task.source, None, "failed", problem))
            continue
        if not _claim(settings, name, task.source, label, result.rows) or not _target(settings, name, task.source,
                                                                                      result.rows):
            continue
        write_files_atomically(settings.output / name, upstream_files(label, entry, settings.precision),
                               force=settings.force or settings.resume)
        frames, joints = entry["joint_pos"].shape[:2]
        result.rows.append(Row(name, task.source, int(frames), "converted", "", int(joints),
                               int(entry["body_pos_w"].shape[1])))


def run_tasks(
    tasks: list[Task],
    settings: Settings,
    *,
    jobs: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    on_done: Callable[[TaskResult], None] | None = None,
) -> list[TaskResult]:
    """Run every task on `motionref.executor.run_batch`; returns the results in task order.

    ``executor``: ``process`` (``jobs`` worker processes; 1 = in this process) or ``ray``
    (``ray.init(address=ray_address)``, or a local Ray with ``jobs`` CPUs). ``on_done`` is
    called in this process as each task finishes (progress). Motion names are claimed per run:
    a name a second input ends up with is refused for it (a ``failed`` row), never overwritten.
    """
    settings.output.mkdir(parents=True, exist_ok=True)
    if settings.resume:
        remove_stale_temporaries(settings.output)
    if not settings.run_id:
        settings = replace(settings, run_id=uuid.uuid4().hex[:12])
    claims = _claims_dir(settings)
    claims.mkdir(exist_ok=True)
    try:
        return _run_tasks(tasks, settings, jobs, executor, ray_address, on_done)
    finally:
        shutil.rmtree(claims, ignore_errors=True)


def _run_tasks(tasks: list[Task], settings: Settings, jobs: int, executor: str, ray_address: str | None,
               on_done: Callable[[TaskResult], None] | None) -> list[TaskResult]:
    from motionref.executor import ExecutorError, run_batch

    by_name = {str(t.index): t for t in tasks}

    def progress(name: str) -> None:
        if on_done is not None:
            task = by_name[name]
            on_done(TaskResult(task.index, task.source, task.format))

    try:
        outcomes = run_batch(partial(convert_task, settings=settings), tasks, names=[str(t.index) for t in tasks],
                             jobs=jobs, executor=executor, ray_address=ray_address, progress=progress)
    except ExecutorError as exc:
        raise SourceError(str(exc)) from exc
    results = []
    for task, outcome in zip(tasks, outcomes, strict=True):
        if outcome.value is not None:
            results.append(outcome.value)
        else:  # convert_task reports its own failures; this is a crash of the worker itself
            result = TaskResult(task.index, task.source, task.format, error=outcome.error)
            result.rows.append(Row(task.name or task.path.stem, task.source, None, "failed", outcome.error or ""))
            results.append(result)
    return results


def remove_stale_temporaries(output: Path) -> list[Path]:
    """Delete the temporary folders an interrupted run left in ``output`` (hidden ``.x.tmp-*`` /
    ``.x.old-*`` of the atomic writer); returns them."""
    removed = []
    if not output.is_dir():
        return removed
    for entry in output.iterdir():
        if entry.is_dir() and entry.name.startswith(".") and (".tmp-" in entry.name or ".old-" in entry.name):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


# ---- dataset files -----------------------------------------------------------------------------
def collect_rows(results: Iterable[TaskResult]) -> list[Row]:
    """Every manifest row, sorted by name then source."""
    rows = [row for result in results for row in result.rows]
    rows.sort(key=lambda r: (r.name, r.source))
    return rows


def format_manifest(rows: list[Row]) -> bytes:
    """``manifest.csv`` bytes (see `MANIFEST_HEADER`)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(MANIFEST_HEADER)
    for r in rows:
        writer.writerow([r.name, r.source, "" if r.frames is None else r.frames,
                         "" if r.duration is None else f"{r.duration:.2f}", r.status,
                         r.note.splitlines()[0] if r.note else "", r.key])
    return buffer.getvalue().encode()


def finish_dataset(output: Path, rows: list[Row]) -> None:
    """Write ``manifest.csv`` and ``motion_summary.txt`` (the complete motions) into ``output``."""
    write_file_atomically(output / MANIFEST_FILE, format_manifest(rows))
    complete = [r for r in rows if r.status in ("converted", "existing")]
    entries = [(r.name, int(r.frames or 0), r.joints, r.bodies) for r in complete]
    write_file_atomically(output / SUMMARY_FILE, format_summary(entries).encode())
