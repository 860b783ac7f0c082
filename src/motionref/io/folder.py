"""Motion folders and datasets on disk: discovery, reading, atomic writing."""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
from collections import deque
from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path

import numpy as np

from motionref.errors import MotionFormatError, MotionIOError
from motionref.findings import Finding
from motionref.io.guard import check_parent
from motionref.io.layout import CSV_SPECS, INFO_FILE, METADATA_FILE, SUMMARY_FILE, CsvSpec
from motionref.io.metadata import (
    Metadata,
    format_info,
    format_metadata,
    format_summary,
    read_metadata,
)
from motionref.io.table import ReaderView, Table, format_table, read_table
from motionref.motion import Motion

# ---------------------------------------------------------------------------------------------
# discovery
# ---------------------------------------------------------------------------------------------


def discover_motions(dataset: str | os.PathLike[str]) -> list[Path]:
    """Motion folders of a dataset as the C++ reader finds them, sorted by name.

    Every directory directly under ``dataset`` is a motion, except names starting with ``.`` and a
    directory named ``motion_summary.txt``; files are ignored.
    """
    root = Path(dataset)
    if not root.exists():
        raise MotionIOError(f"{root}: no such file or directory")
    if not root.is_dir():
        raise MotionIOError(f"{root}: not a directory")
    names = []
    with os.scandir(root) as entries:
        for entry in entries:
            if entry.name.startswith(".") or entry.name == SUMMARY_FILE:
                continue
            if entry.is_dir():  # follows symlinks, like std::filesystem::directory_entry::is_directory
                names.append(entry.name)
    return [root / n for n in sorted(names)]


def is_motion_folder(path: Path) -> bool:
    """True when ``path`` is one motion, not a dataset: it holds at least one CSV file of the
    format, or a ``metadata.txt`` and no subfolder (a motion whose data files are all missing)."""
    if not path.is_dir():
        return False
    if any((path / s.filename).is_file() for s in CSV_SPECS):
        return True
    return (path / METADATA_FILE).is_file() and not any(p.is_dir() for p in path.iterdir())


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------


@dataclass
class FolderScan:
    """Every file of one motion folder, parsed: the raw material for loading and validation.

    ``tables`` maps a CSV file name to its `Table`, or to None when the file exists but cannot be
    read (the finding says why). Absent files are absent from the dict.
    """

    folder: Path
    tables: dict[str, Table | None] = field(default_factory=dict)
    metadata: Metadata | None = None
    findings: list[Finding] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.folder.name


def scan_folder(folder: str | os.PathLike[str]) -> FolderScan:
    """Read and parse every file of a motion folder (no validation beyond parsing)."""
    folder = Path(folder)
    scan = FolderScan(folder)
    for spec in CSV_SPECS:
        path = folder / spec.filename
        if not path.exists():
            continue
        try:
            scan.tables[spec.filename] = read_table(path)
        except IsADirectoryError:
            # the C++ ifstream opens a directory but reads no line: ReadCSV returns -1
            scan.tables[spec.filename] = Table(path, [], None, ReaderView(-1, 0), [])
            scan.findings.append(Finding(code="unreadable_file", file=spec.filename, message="is a directory, not a file"))
        except OSError as exc:
            scan.tables[spec.filename] = None  # the C++ ifstream fails to open: ReadCSV returns 0
            scan.findings.append(Finding(code="unreadable_file", file=spec.filename, message=f"cannot read: {exc.strerror or exc}"))
    meta_path = folder / METADATA_FILE
    if meta_path.exists():
        try:
            scan.metadata = read_metadata(meta_path)
        except OSError as exc:
            scan.findings.append(Finding(code="unreadable_file", file=METADATA_FILE, message=f"cannot read: {exc.strerror or exc}"))
    return scan


def motion_from_scan(scan: FolderScan, fps: float = 50.0) -> Motion:
    """Build a `Motion` from a scan; raises `MotionFormatError` when arrays cannot be formed."""
    problems: list[Finding] = [f for f in scan.findings if f.severity == "error"]
    arrays: dict[str, np.ndarray] = {}
    for spec in CSV_SPECS:
        if spec.filename not in scan.tables:
            continue
        table = scan.tables[spec.filename]
        if table is None:
            continue
        blocking = [f for f in table.findings if f.severity == "error" and f.code not in ("non_finite",)]
        if blocking or table.values is None:
            problems.extend(blocking or [Finding(code="ragged_row", file=spec.filename, message="rows differ in length")])
            continue
        values = table.values
        if spec.width is not None:
            if values.shape[1] % spec.width:
                problems.append(Finding(code="bad_column_count", file=spec.filename, line=1,
                                        message=f"{values.shape[1]} columns is not a multiple of {spec.width}"))
                continue
            values = values.reshape(values.shape[0], values.shape[1] // spec.width, spec.width)
        arrays[spec.field] = values
    frames = {name: a.shape[0] for name, a in arrays.items()}
    if len(set(frames.values())) > 1:
        detail = ", ".join(f"{n}: {t}" for n, t in frames.items())
        problems.append(Finding(code="frame_count_mismatch", message=f"files disagree on the frame count ({detail})"))
    if problems:
        raise MotionFormatError(scan.folder, problems)
    indexes = None
    if scan.metadata is not None and scan.metadata.indexes is not None:
        indexes = scan.metadata.indexes
    return Motion(name=scan.name, fps=fps, body_indexes=indexes, **arrays)


def load_motion(folder: str | os.PathLike[str]) -> Motion:
    """Load one motion folder into a `Motion` (arrays float64; IsaacLab joint order as stored).

    Raises `MotionIOError` for a missing folder and `MotionFormatError` (with findings naming
    file, line and column) when a file cannot be parsed strictly. NaN cells load as NaN; use
    `motionref.validate` to find them.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise MotionIOError(f"{folder}: {'not a directory' if folder.exists() else 'no such directory'}")
    return motion_from_scan(scan_folder(folder))


def iter_dataset(dataset: str | os.PathLike[str], workers: int | None = None, *,
                 skip_invalid: bool = False) -> Iterator[Motion | MotionFormatError]:
    """Yield each motion of a dataset in name order (or the `MotionFormatError` it raised, so
    that a loop can go on past a bad motion; ``skip_invalid``: leave those out), holding a few
    motions at a time: the lazy form of `load_dataset` for libraries that do not fit in memory.

    ``workers`` threads (default: one per CPU) parse motions concurrently (pyarrow kernels
    release the GIL), at most ``2 * workers`` motions ahead of the caller; with one worker, one
    motion is in memory at a time (the one yielded, once the caller drops it).
    """
    folders = discover_motions(dataset)
    workers = workers or os.cpu_count() or 2

    def _one(folder: Path) -> Motion | MotionFormatError:
        try:
            return motion_from_scan(scan_folder(folder))
        except MotionFormatError as exc:
            return exc

    def _keep(item: Motion | MotionFormatError) -> bool:
        return not (skip_invalid and isinstance(item, MotionFormatError))

    if workers <= 1 or len(folders) < 2:
        for folder in folders:
            item = _one(folder)
            if _keep(item):
                yield item
            del item  # not held while the next one loads
        return
    rest = iter(folders)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        # a bounded read-ahead (pool.map would read the whole dataset ahead of a slow caller)
        window = deque(pool.submit(_one, f) for f in islice(rest, 2 * workers))
        try:
            while window:
                item = window.popleft().result()
                following = next(rest, None)
                if following is not None:
                    window.append(pool.submit(_one, following))
                if _keep(item):
                    yield item
                del item
        finally:  # the caller stopped early: do not read what is still queued
            for future in window:
                future.cancel()


def load_dataset(dataset: str | os.PathLike[str], *, skip_invalid: bool = False, workers: int | None = None) -> list[Motion]:
    """All motions of a dataset folder, sorted by name.

    A folder that cannot be parsed raises `MotionFormatError`, or is left out with
    ``skip_invalid=True`` (as the C++ reader skips it).
    """
    motions: list[Motion] = []
    for item in iter_dataset(dataset, workers=workers):
        if isinstance(item, MotionFormatError):
            if skip_invalid:
                continue
            raise item
        motions.append(item)
    return motions


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------


def motion_files(motion: Motion, precision: int = 6) -> dict[str, bytes]:
    """The files of a motion folder as bytes, by file name (CSVs, metadata.txt, info.txt)."""
    files: dict[str, bytes] = {}
    arrays = motion.arrays()
    for spec in CSV_SPECS:
        if spec.field not in arrays:
            continue
        files[spec.filename] = _csv_bytes(spec, arrays[spec.field], precision)
    files[METADATA_FILE] = format_metadata(motion.name, motion.body_indexes, motion.frames, arrays).encode()
    extra = {"fps": motion.fps, **{k: v for k, v in motion.info.items()}}
    files[INFO_FILE] = format_info(motion.name, arrays, extra).encode()
    return files


def _csv_bytes(spec: CsvSpec, array: np.ndarray, precision: int) -> bytes:
    frames = array.shape[0]
    if spec.width is None:
        entries = array.shape[1]
        flat = array
    else:
        entries = array.shape[1]
        flat = array.reshape(frames, -1)
    return format_table(spec.header(entries), flat, precision)


def current_umask() -> int:
    """This process's umask (read from /proc on Linux, so no other thread sees it change)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def replaceable(target: Path) -> bool:
    """Whether ``--force`` may replace the folder ``target``: a motion folder (motion files, no
    subfolder) or an empty folder; a dataset or a folder of other things is never replaced."""
    if target.is_symlink() or not target.is_dir():
        return False
    entries = list(target.iterdir())
    return not entries or (is_motion_folder(target) and not any(p.is_dir() for p in entries))


@contextmanager
def naming_the_output(tmp: Path, final: Path) -> Iterator[None]:
    """Turn an `OSError` raised while writing the temporary ``tmp`` (disk full, read-only
    filesystem, quota) into `MotionIOError` ``"FINAL: cannot write (reason)"``: the user is told
    the path they asked for, not the temporary that was removed."""
    try:
        yield
    except MotionIOError as exc:
        if str(tmp) not in str(exc):
            raise
        raise MotionIOError(str(exc).replace(str(tmp), str(final))) from exc.__cause__
    except OSError as exc:
        name = Path(exc.filename) if isinstance(exc.filename, str) else None
        try:
            where = final / name.relative_to(tmp) if name is not None and name != tmp else final
        except ValueError:  # a file outside the temporary: name it as it is
            where = name
        raise MotionIOError(f"{where}: cannot write ({exc.strerror or exc})") from exc


@contextmanager
def atomic_folder(target: Path, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary folder next to ``target``; on success it replaces ``target`` in one rename.

    On any exception the temporary folder is removed and ``target`` is untouched. Without
    ``force``, an existing ``target`` raises `MotionIOError`; with it, only a motion folder (or
    an empty one) is replaced (`replaceable`). The folder honours the umask.
    """
    target = Path(target)
    if target.exists() or target.is_symlink():
        if not force:
            raise MotionIOError(f"{target}: already exists (use --force / force=True to overwrite)")
        if not replaceable(target):
            raise MotionIOError(f"{target}: exists and is not a motion folder (it holds other files or folders); "
                                "not replaced, even with --force")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name[:40]}.tmp-", dir=target.parent))
    try:
        os.chmod(tmp, 0o777 & ~current_umask())
        with naming_the_output(tmp, target):
            yield tmp
        check_parent(target)
        if target.exists():
            trash = target.parent / f".{target.name[:40]}.old-{uuid.uuid4().hex[:8]}"
            os.rename(target, trash)
            try:
                os.rename(tmp, target)
            except BaseException:
                os.rename(trash, target)
                raise
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.rename(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_files_atomically(target: Path, files: dict[str, bytes], *, force: bool = False) -> Path:
    """Write a folder of files atomically (temp folder in the same parent, then rename)."""
    with atomic_folder(target, force=force) as tmp:
        for name, data in files.items():
            with open(tmp / name, "wb") as fh:
                fh.write(data)
    return target


def write_file_atomically(path: Path, data: bytes) -> None:
    """Write one file via a temp file in the same folder and ``os.replace`` (honours the umask)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())
        with naming_the_output(Path(tmp), path), os.fdopen(fd, "wb") as fh:
            fh.write(data)
        check_parent(path)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_npz_atomically(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> Path:
    """``np.savez`` into a temporary next to ``path``, then one rename. Like ``np.savez``, a
    name without ``.npz`` gets it; returns the path written."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    return path


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary file name next to ``path`` (same suffix, so writers pick the same
    format); on success it replaces ``path`` in one rename, on any exception it is removed and
    ``path`` is untouched (an interrupted video never sits at the final path)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem[:40]}.tmp-{os.getpid()}-{uuid.uuid4().hex[:6]}{path.suffix}")
    try:
        with naming_the_output(tmp, path):
            yield tmp
        check_parent(path)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def save_motion(motion: Motion, folder: str | os.PathLike[str], precision: int = 6, *, force: bool = False) -> Path:
    """Write ``motion`` as a motion folder, atomically.

    Values are formatted like ``f"{v:.6f}"`` (``precision`` decimals; 17 or more = exact
    round-trip). An existing folder is only replaced with ``force=True``.
    """
    return write_files_atomically(Path(folder), motion_files(motion, precision), force=force)


def save_dataset(
    motions: Iterable[Motion],
    dataset: str | os.PathLike[str],
    precision: int = 6,
    *,
    force: bool = False,
    summary: bool = True,
    workers: int | None = None,
) -> list[Path]:
    """Write motions as folders of ``dataset`` (one atomic folder each) and ``motion_summary.txt``.

    ``workers`` threads (default: one per CPU) format motions concurrently.
    """
    root = Path(dataset)
    root.mkdir(parents=True, exist_ok=True)
    motions = list(motions)
    entries = [(m.name, m.frames, m.num_joints, m.num_bodies) for m in motions]
    workers = workers or os.cpu_count() or 2

    def _save(motion: Motion) -> Path:
        return save_motion(motion, root / motion.name, precision, force=force)

    if workers <= 1 or len(motions) < 2:
        written = [_save(m) for m in motions]
    else:
        with ThreadPoolExecutor(max_workers=workers) as pool:  # numpy formatting releases the GIL
            written = list(pool.map(_save, motions))
    if summary:
        write_file_atomically(root / SUMMARY_FILE, format_summary(entries).encode())
    return written
