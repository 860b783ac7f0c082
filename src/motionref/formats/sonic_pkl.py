"""The upstream joblib pickle (``reference/convert_motions.py`` input) to motion folders.

Input: ``{motion name: {"joint_pos" (T, 29), "joint_vel" (T, 29), "body_pos_w" (T, B, 3),
"body_quat_w" (T, B, 4) w-x-y-z, "body_lin_vel_w", "body_ang_vel_w" (T, B, 3), "_body_indexes"
(B,), "time_step_total"}}``. Output is byte-identical to the upstream converter: the same CSV
headers and ``f"{v:.6f}"`` values, and ``metadata.txt`` / ``info.txt`` / ``motion_summary.txt``
written the way it writes them (Python/numpy ``str`` of whatever the pickle holds), including
every extra key the pickle carries.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import joblib
import numpy as np

from motionref.datasets import BatchOptions, run_motions
from motionref.errors import MotionIOError, SourceError
from motionref.formats.base import (
    PICKLE,
    PICKLE_EXTENSIONS,
    Evidence,
    FolderSink,
    Format,
    Probe,
    ReadOptions,
)
from motionref.formats.common import ImportOptions, ImportResult
from motionref.io.folder import write_file_atomically, write_files_atomically
from motionref.io.layout import SPEC_BY_FIELD
from motionref.io.limits import check_array_shape, check_file_size
from motionref.io.metadata import format_summary
from motionref.io.names import UnsafeNameError, check_motion_name
from motionref.io.safe_pickle import load_pickle
from motionref.io.table import format_table
from motionref.motion import FPS, Motion

NAME = "sonic-pkl"
DESCRIPTION = ("upstream joblib pickle {name: {joint_pos, joint_vel, body_pos_w, body_quat_w w x y z, ...}}, "
               "50 fps, IsaacLab order")
REQUIRED_KEYS = ("joint_pos", "joint_vel", "body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w")
OPTIONAL_KEYS = ("_body_indexes", "time_step_total")

# pickle key -> (Motion field, file spec)
_ARRAY_KEYS = {
    "joint_pos": "joint_pos",
    "joint_vel": "joint_vel",
    "body_pos_w": "body_pos",
    "body_quat_w": "body_quat",
    "body_lin_vel_w": "body_lin_vel",
    "body_ang_vel_w": "body_ang_vel",
}


@dataclass
class ConversionResult:
    """What a conversion did: folders written, motions skipped (with why), warnings."""

    output: Path
    written: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def read_sonic_pickle(path: str | os.PathLike[str], *, allow_unsafe: bool = False) -> dict[Any, Any]:
    """Load the pickle and check it is a dict of dicts (else `SourceError`)."""
    data = load_pickle(path, allow_unsafe=allow_unsafe)
    if not isinstance(data, dict):
        raise SourceError(f"{path}: expected a dict of motions (name -> dict of arrays), got {type(data).__name__}")
    bad = [repr(k) for k, v in data.items() if not isinstance(v, dict)]
    if bad:
        raise SourceError(f"{path}: expected a dict of dicts; the values of {', '.join(bad[:5])} are not dicts")
    return data


def check_motion_entry(name: str, entry: dict[str, Any]) -> str | None:
    """Why a pickle entry cannot be converted (None when it can)."""
    missing = [k for k in REQUIRED_KEYS if k not in entry]
    if missing:
        return f"missing key{'s' if len(missing) > 1 else ''}: {', '.join(missing)}"
    shapes = {}
    for key in REQUIRED_KEYS:
        value = entry[key]
        if not isinstance(value, np.ndarray):
            return f"{key} is a {type(value).__name__}, not a numpy array"
        if value.dtype.kind not in "fiub":
            return f"{key} has dtype {value.dtype}, not numbers"
        try:
            check_array_shape(key, value.shape)
        except ValueError as exc:
            return str(exc)
        shapes[key] = value.shape
    if len(shapes["joint_pos"]) != 2 or len(shapes["joint_vel"]) != 2:
        return f"joint_pos/joint_vel must be (T, joints), got {shapes['joint_pos']} and {shapes['joint_vel']}"
    frames = shapes["joint_pos"][0]
    for key, shape in shapes.items():
        if len(shape) == 0 or shape[0] != frames:
            return f"{key} has shape {shape}; every array must have {frames} frames like joint_pos"
    for key, width in (("body_pos_w", 3), ("body_quat_w", 4), ("body_lin_vel_w", 3), ("body_ang_vel_w", 3)):
        shape = shapes[key]
        if len(shape) != 3 or shape[2] != width:
            return f"{key} must be (T, bodies, {width}), got {shape}"
    return None


def motion_from_entry(name: str, entry: dict[str, Any]) -> Motion:
    """A `Motion` (float64) from one pickle entry (checked with `check_motion_entry`)."""
    arrays = {field_name: np.asarray(entry[key], dtype=np.float64) for key, field_name in _ARRAY_KEYS.items()}
    indexes = entry.get("_body_indexes")
    body_indexes = None if indexes is None else [int(i) for i in np.asarray(indexes).ravel()]
    return Motion(name=name, body_indexes=body_indexes, **arrays)


def upstream_files(name: str, entry: dict[str, Any], precision: int = 6) -> dict[str, bytes]:
    """The files the upstream converter writes for one motion, as bytes."""
    frames = entry["joint_pos"].shape[0]
    files: dict[str, bytes] = {}
    for key, field_name in _ARRAY_KEYS.items():
        spec = SPEC_BY_FIELD[field_name]
        array = np.asarray(entry[key])
        flat = array.reshape(frames, -1)
        entries = flat.shape[1] if spec.width is None else flat.shape[1] // spec.width
        files[spec.filename] = format_table(spec.header(entries), flat, precision)  # float32 as it is
    files["metadata.txt"] = upstream_metadata(name, entry).encode()
    files["info.txt"] = upstream_info(name, entry).encode()
    return files


def upstream_metadata(name: str, entry: dict[str, Any]) -> str:
    out = f"Metadata for: {name}\n" + "=" * 30 + "\n\n"
    if "_body_indexes" in entry:
        out += f"Body part indexes:\n{entry['_body_indexes']}\n\n"
    if "time_step_total" in entry:
        out += f"Total timesteps: {entry['time_step_total']}\n\n"
    out += "Data arrays summary:\n"
    for key, value in entry.items():
        if hasattr(value, "shape"):
            out += f"  {key}: {value.shape} ({value.dtype})\n"
    return out


def upstream_info(name: str, entry: dict[str, Any]) -> str:
    out = f"Motion Information: {name}\n" + "=" * 50 + "\n\n"
    for key, value in entry.items():
        out += f"{key}:\n"
        if hasattr(value, "shape"):
            out += f"  Shape: {value.shape}\n  Dtype: {value.dtype}\n"
            if value.size > 0:
                flat = value.reshape(-1) if type(value) is np.ndarray else value.flatten()  # a view, no copy
                out += f"  Range: [{flat.min():.3f}, {flat.max():.3f}]\n  Sample: {sample_text(flat[:5])}\n"
        else:
            out += f"  Value: {value}\n"
        out += "\n"
    return out


_PRINT_OPTIONS = np.get_printoptions()


def sample_text(sample: Any) -> str:
    """``str(sample)`` of a few numbers, as numpy prints them, without numpy's array printer
    (0.1 ms a call) for the common case: a 1-D int array, or a finite float32 / float64 one
    whose non-zero magnitudes lie within [1e-4, 1e3] and a factor 1000 of each other (printed
    positionally by every numpy since 1.14: shortest digits, at most 8 decimals, padded to a
    common width), on one line. Anything else, or changed print options: ``str``."""
    if type(sample) is not np.ndarray or sample.ndim != 1 or not 0 < sample.size <= 8:
        return str(sample)
    kind = sample.dtype.kind
    if kind in "iu":
        words = [str(v) for v in sample.tolist()]
        width = max(map(len, words))
        words = [w.rjust(width) for w in words]
    elif sample.dtype in (np.float32, np.float64) and np.isfinite(sample).all():
        magnitude = np.abs(sample[sample != 0])
        if magnitude.size and not (magnitude.max() <= 1e3 and magnitude.min() >= 1e-4
                                   and magnitude.max() <= 1e3 * magnitude.min()):
            return str(sample)
        first = [np.format_float_positional(v, precision=8, unique=True, fractional=True, trim=".") for v in sample]
        ints, fractions = zip(*(w.split(".") for w in first), strict=True)
        left, right = max(map(len, ints)), max(map(len, fractions))
        words = [np.format_float_positional(v, precision=8, unique=True, fractional=True, trim=".",
                                            pad_left=left, pad_right=right) for v in sample]
    else:
        return str(sample)
    text = "[" + " ".join(words) + "]"
    if len(text) > 70 or np.get_printoptions() != _PRINT_OPTIONS:  # numpy would wrap the line
        return str(sample)
    return text


def default_output_dir(pkl: Path) -> Path:
    """Upstream default: next to the pickle, named after it without the extension."""
    return Path(os.path.dirname(str(pkl))) / os.path.splitext(os.path.basename(str(pkl)))[0]


@dataclass(frozen=True)
class UpstreamWrite:
    """How `write_upstream_folders` writes: CSV ``precision``, existing motion folders replaced
    (``force``) or complete ones kept (``resume``), unsafe names renamed (``rename_unsafe``)
    instead of skipped, ``jobs`` worker processes formatting and writing motions side by side."""

    precision: int = 6
    force: bool = False
    resume: bool = False
    rename_unsafe: bool = False
    jobs: int = 1


def convert_sonic_pickle(
    pkl: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    *,
    precision: int = 6,
    force: bool = False,
    allow_unsafe: bool = False,
    rename_unsafe: bool = False,
    progress: Callable[[str], None] | None = None,
    resume: bool = False,
) -> ConversionResult:
    """Convert an upstream pickle into a dataset folder; each motion folder is written atomically.

    Motions that lack keys or have inconsistent shapes are skipped (``result.skipped`` says why);
    the rest are written. ``motion_summary.txt`` lists the written motions. ``resume`` keeps
    the complete motion folders of an interrupted run (the result equals one uninterrupted run).
    """
    pkl = _checked_path(pkl)
    data = read_sonic_pickle(pkl, allow_unsafe=allow_unsafe)
    out = Path(output) if output is not None else default_output_dir(pkl)
    return write_upstream_folders(data, out, UpstreamWrite(precision, force, resume, rename_unsafe), progress)


def _checked_path(pkl: str | os.PathLike[str]) -> Path:
    pkl = Path(pkl)
    if not pkl.exists():
        raise MotionIOError(f"{pkl}: no such file")
    if pkl.is_dir():
        raise MotionIOError(f"{pkl}: is a directory, expected a .pkl file")
    check_file_size(pkl)
    return pkl


def _write_upstream_folder(item: tuple[str, str, dict[str, Any]], out: Path, how: UpstreamWrite) -> str | None:
    """One motion folder of `write_upstream_folders` (None), or why it could not be written."""
    name, folder_name, entry = item
    target = out / folder_name
    if how.resume and (target / "metadata.txt").is_file() and (target / "joint_pos.csv").is_file():
        return None
    try:
        write_files_atomically(target, upstream_files(name, entry, how.precision), force=how.force or how.resume)
    except OSError as exc:  # disk full, read-only output: this motion is skipped, the others go on
        if isinstance(exc, MotionIOError):
            return str(exc)
        return f"{exc.filename or target}: cannot write ({exc.strerror or exc})"
    return None


def write_upstream_folders(data: dict[Any, Any], out: Path, how: UpstreamWrite = UpstreamWrite(),
                           progress: Callable[[str], None] | None = None) -> ConversionResult:
    """The motion folders and ``motion_summary.txt`` of loaded pickle ``data`` (a dict of dicts,
    `read_sonic_pickle`), written into ``out`` as the upstream converter writes them."""
    result = ConversionResult(out)
    plan: list[tuple[str, str, dict[str, Any]]] = []  # (name as in pickle, folder name, entry)
    used: set[str] = set()
    for key, entry in data.items():
        name = str(key)
        try:
            folder_name = check_motion_name(name, rename=how.rename_unsafe, taken=used)
        except UnsafeNameError as exc:
            result.skipped[name] = str(exc)
            continue
        if folder_name != name:
            result.warnings.append(f"motion {name!r} is written as {folder_name!r} (unsafe name)")
        used.add(folder_name)
        problem = check_motion_entry(name, entry)
        if problem is not None:
            result.skipped[name] = problem
            continue
        for key_name in OPTIONAL_KEYS:
            if key_name not in entry:
                result.warnings.append(f"motion {name!r} has no {key_name!r}: metadata.txt will lack it")
        plan.append((name, folder_name, entry))
    if not how.force and not how.resume:
        existing = [folder for _, folder, _ in plan if (out / folder).exists()]
        if existing:
            raise MotionIOError(
                f"{out}: {len(existing)} motion folder(s) already exist ({', '.join(existing[:3])}); "
                "use --force to overwrite"
            )
    out.mkdir(parents=True, exist_ok=True)

    summary: list[tuple[str, int, int, int]] = []
    # one motion per item on the one batch runner (--jobs N: forked workers format and write
    # motions side by side; the formatting is Python-bound, so threads would not use the cores)
    job = partial(_write_upstream_folder, out=out, how=how)
    outcomes = run_motions(job, plan, [name for name, _, _ in plan], BatchOptions(jobs=how.jobs), progress)
    for (name, folder_name, entry), outcome in zip(plan, outcomes, strict=True):
        failure = outcome.error if outcome.error is not None else outcome.value
        if failure is not None:
            result.skipped[name] = failure
            continue
        result.written.append(folder_name)
        summary.append((name, entry["joint_pos"].shape[0], entry["joint_pos"].shape[1],
                        entry["body_pos_w"].shape[1]))
    try:
        write_file_atomically(out / "motion_summary.txt", format_summary(summary).encode())
    except OSError as exc:
        if isinstance(exc, MotionIOError):
            raise
        raise MotionIOError(f"{out / 'motion_summary.txt'}: cannot write ({exc.strerror or exc})") from exc
    return result


# ---- export ----------------------------------------------------------------------------------
def sonic_entry(motion: Motion) -> dict[str, Any]:
    """The upstream pickle entry of ``motion`` (float64 arrays, as the motion holds them)."""
    arrays = {"joint_pos": motion.joint_pos, "joint_vel": motion.joint_vel, "body_pos_w": motion.body_pos,
              "body_quat_w": motion.body_quat, "body_lin_vel_w": motion.body_lin_vel,
              "body_ang_vel_w": motion.body_ang_vel}
    absent = [k for k, v in arrays.items() if v is None]
    if absent:
        raise SourceError(f"motion {motion.name!r}: sonic-pkl needs {', '.join(absent)}")
    entry: dict[str, Any] = {k: np.array(v, dtype=np.float64) for k, v in arrays.items()}
    if motion.body_indexes is not None:
        entry["_body_indexes"] = np.asarray(motion.body_indexes, dtype=np.int64)
    entry["time_step_total"] = np.int64(motion.frames)
    return entry


def write_sonic_pickle(motions: Sequence[Motion], path: str | os.PathLike[str]) -> Path:
    """Write motions as one upstream joblib pickle ``{name: entry}`` (see `sonic_entry`)."""
    path = Path(path)
    try:
        joblib.dump({m.name: sonic_entry(m) for m in motions}, path)
    except OSError as exc:  # disk full, read-only output: the path and the reason, no traceback
        if isinstance(exc, MotionIOError):
            raise
        raise MotionIOError(f"{path}: cannot write ({exc.strerror or exc})") from exc
    return path


# ---- the format ------------------------------------------------------------------------------
def matches(data: Any) -> bool:
    """True when unpickled ``data`` is a dict of upstream motion entries."""
    if isinstance(data, dict) and data and all(isinstance(v, dict) for v in data.values()):
        first = next(iter(data.values()))
        return all(k in first for k in REQUIRED_KEYS)
    return False


def read_motions(path: Path, options: ImportOptions, data: Any = None) -> ImportResult:
    """The motions of an upstream pickle, as stored (50 Hz, IsaacLab order; no FK)."""
    data = read_sonic_pickle(path, allow_unsafe=options.allow_unsafe_pickle) if data is None else data
    if not isinstance(data, dict):
        raise SourceError(f"{path.name}: expected a dict of motions, got {type(data).__name__}")
    result = ImportResult(NAME)
    result.notes.append(f"fps {FPS:g} (the upstream format); joints IsaacLab order; body quaternions w x y z")
    for key, entry in data.items():
        problem = check_motion_entry(str(key), entry)
        if problem is not None:
            result.skipped[str(key)] = problem
            continue
        motion = motion_from_entry(str(key), entry)
        motion.info = {"source": f"{path.name} [{key}]", "source_format": NAME}
        result.motions.append(motion)
    return result


class SonicPickle(Format):
    """The upstream pickle. Its motion folders are written as the upstream converter writes
    them (`upstream_files`), byte for byte, not through `Motion`."""

    name, extensions, description, source = NAME, PICKLE_EXTENSIONS, DESCRIPTION, 'SONIC / GR00T `convert_motions.py` input'
    title = "upstream joblib pickle"
    many_motions = True
    bundle = True
    write_extension = ".pkl"

    def sniff(self, probe: Probe) -> Evidence | None:
        if not probe.content:
            return probe.pending(PICKLE, "pickle: its content decides")
        if matches(probe.pickle()):
            return Evidence(NAME, "pickle of motions with joint_pos, body_pos_w, ... (upstream layout)",
                            probe.pickle())
        return None

    def peek(self, head: bytes) -> bool:
        return b"joint_pos" in head or b"body_pos_w" in head

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read_motions(path, options.importer, options.content)

    def write(self, motions: Sequence[Motion], path: Path) -> Path:
        return write_sonic_pickle(motions, path)

    def write_folders(self, path: Path, options: ReadOptions, sink: FolderSink) -> str:
        """Every entry as the upstream converter writes it (a bad name or entry: a failure)."""
        data = options.content
        if data is None:
            data = load_pickle(path, allow_unsafe=options.importer.allow_unsafe_pickle)
        if not isinstance(data, dict):
            raise SourceError(f"{path.name}: expected a dict of motions, got {type(data).__name__}")
        taken: set[str] = set()
        for key, entry in data.items():
            label = str(key)
            try:
                name = check_motion_name(label, rename=options.rename_unsafe, taken=taken)
            except UnsafeNameError as exc:
                sink.fail(label, str(exc))
                continue
            taken.add(name)
            if options.want is not None and not options.want(name):  # another slice's, or complete (--resume)
                sink.keep([name])
                continue
            problem = check_motion_entry(label, entry) if isinstance(entry, dict) else "not a dict"
            if problem is not None:
                sink.fail(label, problem)
                continue
            frames, joints = entry["joint_pos"].shape[:2]
            sink.save(name, upstream_files(label, entry, sink.precision), frames=int(frames), joints=int(joints),
                      bodies=int(entry["body_pos_w"].shape[1]))
        return NAME

    def convert_file(self, path: Path, output: Path | None, options: ReadOptions, *, precision: int,
                     force: bool, resume: bool = False, jobs: int = 1) -> ConversionResult:
        path = _checked_path(path)
        data = options.content  # what detection loaded, else the file
        if not (isinstance(data, dict) and all(isinstance(v, dict) for v in data.values())):
            data = read_sonic_pickle(path, allow_unsafe=options.importer.allow_unsafe_pickle)
        out = output if output is not None else default_output_dir(path)
        return write_upstream_folders(data, out, UpstreamWrite(precision, force, resume, options.rename_unsafe, jobs))


FORMAT = SonicPickle()
