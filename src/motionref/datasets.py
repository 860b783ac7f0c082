"""One way to run a per-motion job over a dataset: discovery, ``--force`` / ``--resume``,
name claims, the executor, ``manifest.csv`` and ``motion_summary.txt``.

Every batch command (convert, fk, export, edit, render, retarget, check, simulate, validate)
is a per-motion function handed to `run_motions` with one `BatchOptions`; what it returns for
each motion is one `Outcome` (its value, or the one-line error). Outputs never depend on the
executor or the number of workers: each motion's files are a function of its input alone, and
the dataset files are written once at the end, sorted by name.
"""

from __future__ import annotations

import csv
import fcntl
import hashlib
import io
import os
import re
import shutil
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from motionref.errors import MotionIOError, UsageError
from motionref.executor import EXECUTORS, Outcome, PoolOptions, run_batch
from motionref.io.folder import (
    atomic_path,
    current_umask,
    discover_motions,
    is_motion_folder,
    write_file_atomically,
)
from motionref.io.guard import process_alive
from motionref.io.layout import INFO_FILE, METADATA_FILE, SUMMARY_FILE
from motionref.io.metadata import format_summary
from motionref.motion import FPS

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class BatchOptions:
    """How a batch command runs: ``jobs`` worker processes (1 = in this process), on
    ``executor`` ``process`` or ``ray`` (``ray_address``: a running cluster), keeping complete
    outputs (``resume``) or replacing them (``force``); nothing is replaced with neither."""

    jobs: int = 1
    executor: str = "process"
    ray_address: str | None = None
    resume: bool = False
    force: bool = False

    def __post_init__(self) -> None:
        if self.executor not in EXECUTORS:
            raise UsageError(f"unknown --executor {self.executor!r} (known: {', '.join(EXECUTORS)})")
        if self.jobs < 1:
            raise UsageError(f"--jobs must be at least 1 (got {self.jobs})")
        if self.resume and self.force:
            raise UsageError("--resume keeps complete motions and --force overwrites them: pass one of them")
        if self.ray_address and self.executor != "ray":
            raise UsageError("--ray-address needs --executor ray")

    @property
    def replace(self) -> bool:
        """Whether a motion's own output may be replaced (``force``, or an incomplete one on ``resume``)."""
        return self.force or self.resume


def run_motions(
    job: Callable[[T], R],
    items: Sequence[T],
    names: Sequence[str],
    batch: BatchOptions = BatchOptions(),
    progress: Callable[[str], None] | None = None,
    start_method: str | None = None,
) -> list[Outcome[R]]:
    """``job(item)`` for every item on the batch's executor; one outcome per item, in order."""
    return run_batch(job, items, names=names, jobs=batch.jobs, executor=batch.executor,
                     ray_address=batch.ray_address, progress=progress, pool=PoolOptions(start_method=start_method))


# ---- inputs and outputs ----------------------------------------------------------------------------
def motion_folders(path: str | os.PathLike[str], *, require: bool = True) -> list[Path]:
    """``path`` itself when it is a motion folder, else the motions of the dataset ``path``.

    `MotionIOError` for a path that is not a folder, and (``require``) for one without motions.
    """
    path = Path(path)
    if not path.exists():
        raise MotionIOError(f"{path}: no such directory")
    if not path.is_dir():
        raise MotionIOError(f"{path}: not a directory")
    folders = [path] if is_motion_folder(path) else discover_motions(path)
    if require and not folders:
        raise MotionIOError(f"{path}: no motion folders found (a dataset holds one motion folder per subfolder)")
    return folders


def refuse_existing(targets: Iterable[Path], batch: BatchOptions, *, resumable: bool = True,
                    what: str = "") -> None:
    """`MotionIOError` when outputs exist and the batch may not replace them (``--force``, or
    ``--resume`` when the job can resume)."""
    if batch.force or (batch.resume and resumable):
        return
    clash = [t for t in targets if t.exists()]
    if not clash:
        return
    hint = "use --force to overwrite" + (" or --resume to keep finished files" if resumable else "")
    if what:
        listed = ", ".join(c.name for c in clash[:3])
        raise MotionIOError(f"{what}: {len(clash)} motion folder(s) already exist ({listed}); {hint}")
    more = f" (and {len(clash) - 1} more)" if len(clash) > 1 else ""
    raise MotionIOError(f"{clash[0]}{more} already exists; {hint}")


def is_complete(folder: Path) -> bool:
    """True when ``folder`` is a finished motion folder (folders are renamed into place whole)."""
    return (folder / METADATA_FILE).is_file() and (folder / "joint_pos.csv").is_file()


def remove_stale_temporaries(output: Path) -> list[Path]:
    """Delete the temporaries an interrupted run (or a dead worker) left in ``output``: hidden
    ``.x.tmp-*`` / ``.x.old-*`` folders and files of the atomic writers; returns them. Only
    call it while holding the output's lock (`output_lock`): then no other run is writing."""
    removed: list[Path] = []
    if not output.is_dir():
        return removed
    for entry in output.iterdir():
        if entry.name.startswith(".") and (".tmp-" in entry.name or ".old-" in entry.name):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
            removed.append(entry)
    return removed


def replace_into(path: Path, write: Callable[[Path], Any]) -> None:
    """Write the file ``path`` atomically: ``write(temporary)`` in the same folder, then one rename."""
    with atomic_path(path) as tmp:
        write(tmp)


# ---- what a job did to one motion --------------------------------------------------------------------
@dataclass(frozen=True)
class MotionResult:
    """What a per-motion job wrote: the motion's name, shape, and ``written`` or ``existing``
    (kept by ``--resume``)."""

    name: str
    frames: int = 0
    joints: int = 0
    bodies: int = 0
    status: str = "written"

    @property
    def summary_entry(self) -> tuple[str, int, int, int]:
        return self.name, self.frames, self.joints, self.bodies


def write_summary(output: Path, results: Iterable[MotionResult | None]) -> None:
    """``motion_summary.txt`` of the motions written or kept (none: no file)."""
    entries = [r.summary_entry for r in results if r is not None]
    if entries:
        write_file_atomically(output / SUMMARY_FILE, format_summary(entries).encode())


# ---- the manifest ----------------------------------------------------------------------------------
MANIFEST_FILE = "manifest.csv"
MANIFEST_HEADER = ("name", "source", "frames", "duration", "status", "note", "key")
"""``manifest.csv`` columns: motion name, input file (relative to the input root), frames and
duration (s) at 50 Hz, status (``converted``, also for a motion complete from an
interrupted run and kept by ``--resume``, so that a resumed run lists what one uninterrupted run
lists; ``failed``), why for a failure, and the motion's original key in a many-motion file
(a pickle key such as ``/home/.../walk``; empty when the motion is named after its file). The
``key`` column is last so that readers of the older six columns keep working."""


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
    kept: bool = False
    """Complete from an earlier run and kept by ``--resume`` (not in the manifest: a resumed run
    lists it ``converted``, as one uninterrupted run does)."""

    @property
    def duration(self) -> float | None:
        """Length in seconds at 50 Hz."""
        return None if self.frames is None else self.frames / FPS


_SHAPE = re.compile(r"^[ \t]+(\w+): \(([\d, ]+)\)", re.MULTILINE)  # not \s+: quadratic on blank lines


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
    return Row(folder.name, source, frames, "converted", "", joints[1] if len(joints) > 1 else 0,
               bodies[1] if len(bodies) > 1 else 0, key=_source_key(folder), kept=True)


_KEY = re.compile(r"^source_key:\n  Value: (.*)$", re.MULTILINE)


def _source_key(folder: Path) -> str:
    """The many-motion key a motion was converted from (``source_key`` in its info.txt)."""
    try:
        text = (folder / INFO_FILE).read_text(encoding="utf-8", errors="surrogateescape")
    except OSError:
        return ""
    match = _KEY.search(text)
    return match.group(1) if match else ""


def existing_result(folder: Path) -> MotionResult:
    """The `MotionResult` of a complete motion folder kept by ``--resume``."""
    row = existing_row(folder, folder.name)
    return MotionResult(row.name, int(row.frames or 0), row.joints, row.bodies, "existing")  # kept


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
    for name in (MANIFEST_FILE, SUMMARY_FILE):
        if (output / name).is_dir():  # the motions are written; say so rather than IsADirectoryError
            raise MotionIOError(f"{output / name}: is a folder, not a file: cannot write it (the motions are "
                                "written; move the folder away and run again with --resume)")
    write_file_atomically(output / MANIFEST_FILE, format_manifest(rows))
    complete = [r for r in rows if r.status in ("converted", "existing")]
    entries = [(r.name, int(r.frames or 0), r.joints, r.bodies) for r in complete]
    write_file_atomically(output / SUMMARY_FILE, format_summary(entries).encode())


# ---- claims ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Claims:
    """Motion names written in one run, claimed atomically across worker processes: when two
    inputs end up with one name, the second is refused (never overwritten). With several
    workers which one comes second depends on timing; serially it is the later input."""

    output: Path
    run_id: str = ""

    @classmethod
    def new(cls, output: Path) -> Claims:
        return cls(output, uuid.uuid4().hex[:12])

    @property
    def folder(self) -> Path:
        return self.output / f".claims.tmp-{self.run_id}"

    def _marker(self, name: str) -> Path:
        return self.folder / hashlib.sha1(name.encode("utf-8", "surrogateescape")).hexdigest()

    def claim(self, name: str, owner: str) -> str | None:
        """None when ``name`` is now ``owner``'s (or already was: a retry of the same input after
        its worker died); else the first owner."""
        if not self.run_id:
            return None
        marker = self._marker(name)
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                first = marker.read_text(encoding="utf-8", errors="surrogateescape")
            except OSError:
                return "another input"
            return None if first == owner else first
        with os.fdopen(fd, "w", encoding="utf-8", errors="surrogateescape") as fh:
            fh.write(owner)
        return None

    def permit(self, name: str) -> None:
        """Record that this run may write ``name`` (its folder was new, or ``--force`` /
        ``--resume``): a retry after a worker died replaces what the dead attempt wrote."""
        if self.run_id:
            self._marker(name).with_suffix(".ok").touch()

    def permitted(self, name: str) -> bool:
        """Whether an earlier attempt of this run was allowed to write ``name``."""
        return bool(self.run_id) and self._marker(name).with_suffix(".ok").exists()


# ---- one writer per output -------------------------------------------------------------------------
LOCK_FILE = ".motionref.lock"


class OutputLocked(MotionIOError):
    """Another live run writes into the same output folder."""


@contextmanager
def output_lock(output: Path) -> Iterator[None]:
    """Hold ``output/.motionref.lock`` (holding this process's PID) while a run writes into
    ``output``: a second run on the same folder raises `OutputLocked` naming the holder's PID;
    a lock whose holder is gone (its PID dead, or its lock released by the kernel) is taken over.
    Creates ``output``; removes it again when the run leaves it empty."""
    output = Path(output)
    created = not output.exists()
    output.mkdir(parents=True, exist_ok=True)
    path = output / LOCK_FILE
    fd = _take_lock(path)
    try:
        remove_stale_temporaries(output)
        yield
    finally:
        remove_stale_temporaries(output)  # what workers that died left
        path.unlink(missing_ok=True)
        os.close(fd)
        if created:
            try:
                output.rmdir()  # only when empty: a failed run leaves no empty output
            except OSError:
                pass


def _take_lock(path: Path) -> int:
    for _ in range(100):  # another run releasing its lock while we look: look again
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666 & ~current_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
            os.close(fd)
            if holder.isdigit() and not process_alive(int(holder)):
                path.unlink(missing_ok=True)  # its holder is gone (a lock held by an orphan): take it over
                continue
            raise OutputLocked(f"{path.parent}: another motionref run (PID {holder or '?'}) is writing into it "
                               f"(lock file {path}); wait for it or remove the lock if that process is gone") from None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the file we locked was removed by its last holder
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        return fd
    raise OutputLocked(f"{path}: cannot take the lock")


__all__ = ["LOCK_FILE", "MANIFEST_FILE", "MANIFEST_HEADER", "BatchOptions", "Claims", "OutputLocked", "MotionResult", "Outcome", "Row",
           "existing_result", "existing_row", "finish_dataset", "format_manifest", "is_complete", "motion_folders",
           "output_lock", "refuse_existing", "remove_stale_temporaries", "replace_into", "run_motions", "write_summary"]
