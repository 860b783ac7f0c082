"""Input formats by name, auto-detection, and one call to read any input file.

`detect_file` names the format of a file from its extension and content (CSV header, npz keys;
pickles by the layout of their content, see `detect_pickle`); `read_file` reads it with the
format's importer into 50 Hz `Motion` s. Formats (``--from``):

===================  ========================================================================
sonic-pkl            upstream joblib pickle ``{name: {joint_pos, body_pos_w, ...}}`` (as stored)
beyondmimic-npz      BeyondMimic / mjlab / unitree_rl_lab npz (joint + body arrays; joint order
                     by FK relative to the runner-up; bodies by ``body_names`` or FK)
holosoma-npz         holosoma npz: ``joint_pos`` = MuJoCo qpos, ``joint_names``, ``body_names``
lafan-csv            headerless CSV: root xyz, quat x y z w, 29 joints MuJoCo order, 30 fps
kimodo-csv           headerless CSV: root xyz, quat w x y z, 29 joints MuJoCo order, 30 fps
gmr-pkl              GMR pickle: fps, root_pos, root_rot xyzw, dof_pos (layout by evidence)
phc-pkl              PHC motion library ``{name: {root_trans_offset, root_rot, dof, fps}}``
motion-lib           the same PHC layout as SONIC's motion_lib (zero smpl_joints = placeholders)
mimickit-pkl         MimicKit ``{fps, frames}``: root xyz, exp-map rotation, 29 joints MuJoCo
protomotions-motion  ProtoMotions ``.motion`` (torch.save zip, read without torch)
qpos                 MuJoCo qpos rows (npz ``qpos`` + ``fps``, or CSV with header)
bones-csv            BONES mocap CSV (cm, degrees, Euler xyz root), 120 fps
===================  ========================================================================

A headerless CSV does not say its quaternion order: auto-detection reads it and decides between
lafan-csv and kimodo-csv from the data (`motionref.sources.lafan_csv.decide_format`).
"""

from __future__ import annotations

import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from motionref.io.safe_pickle import load_pickle
from motionref.io.torch_zip import is_torch_zip, load_torch_zip
from motionref.motion import FPS
from motionref.sources import (
    beyondmimic_npz,
    bones_csv,
    gmr_pkl,
    holosoma_npz,
    kimodo_csv,
    lafan_csv,
    mimickit_pkl,
    motion_lib,
    phc_pkl,
    protomotions_motion,
    qpos,
)
from motionref.sources.common import ImportOptions, ImportResult, SourceError
from motionref.sources.sonic_pkl import REQUIRED_KEYS as SONIC_KEYS
from motionref.sources.sonic_pkl import check_motion_entry, motion_from_entry

SONIC_DESCRIPTION = "upstream joblib pickle {name: {joint_pos, joint_vel, body_pos_w, body_quat_w w x y z, ...}}, 50 fps, IsaacLab order"

IMPORTERS: dict[str, ModuleType] = {
    beyondmimic_npz.FORMAT: beyondmimic_npz,
    holosoma_npz.FORMAT: holosoma_npz,
    lafan_csv.FORMAT: lafan_csv,
    kimodo_csv.FORMAT: kimodo_csv,
    gmr_pkl.FORMAT: gmr_pkl,
    phc_pkl.FORMAT: phc_pkl,
    motion_lib.FORMAT: motion_lib,
    mimickit_pkl.FORMAT: mimickit_pkl,
    protomotions_motion.FORMAT: protomotions_motion,
    qpos.FORMAT: qpos,
    bones_csv.FORMAT: bones_csv,
}
"""Importer module by format name (sonic-pkl has its own converter, `motionref.sources.sonic_pkl`)."""

FORMATS: tuple[str, ...] = ("sonic-pkl", *IMPORTERS)
"""Every ``--from`` name (besides ``auto``)."""

PICKLE_EXTENSIONS = (".pkl", ".pickle", ".joblib")
TORCH_EXTENSIONS = (".motion", ".pt")
INPUT_EXTENSIONS = (".csv", ".npz", *PICKLE_EXTENSIONS, *TORCH_EXTENSIONS)

PICKLE = "pickle"
"""`Detection.format` of a pickle before its content is read (`detect_pickle` decides)."""

HEADERLESS_CSV = "headerless-csv"
"""`Detection.format` of a CSV without header before its data is weighed (lafan-csv or
kimodo-csv: `motionref.sources.lafan_csv.decide_format`)."""

PENDING = (PICKLE, HEADERLESS_CSV)
"""Detections whose format the file's content decides when it is read."""


def description(fmt: str) -> str:
    """One line on a format: layout, joint order, quaternion convention, units, fps."""
    if fmt == HEADERLESS_CSV:
        return ("headerless CSV: root xyz, root quaternion, 29 joints MuJoCo order; the quaternion order "
                "(x y z w: lafan-csv, w x y z: kimodo-csv) is decided from the data")
    return SONIC_DESCRIPTION if fmt == "sonic-pkl" else IMPORTERS[fmt].DESCRIPTION


def extensions(fmt: str) -> tuple[str, ...]:
    return PICKLE_EXTENSIONS if fmt == "sonic-pkl" else IMPORTERS[fmt].EXTENSIONS


@dataclass(frozen=True)
class Detection:
    """The format `detect_file` picked and why (``format`` is `PICKLE` until the content is read)."""

    format: str
    reason: str


def detect_file(path: str | os.PathLike[str]) -> Detection:
    """The format of ``path`` from its extension and a cheap look at its content.

    ``.csv``: the BONES header -> bones-csv; a first line of numbers -> lafan-csv; another header
    -> qpos. ``.npz``: a ``qpos`` array -> qpos; ``joint_pos`` + ``body_pos_w`` + ``body_quat_w``
    -> beyondmimic-npz. Pickles need their content: `PICKLE` (then `detect_pickle`).
    Raises `SourceError` for an unknown extension or layout.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".csv":
        try:
            with open(path, encoding="utf-8-sig", newline="") as fh:
                first = fh.readline().rstrip("\r\n")
        except (OSError, UnicodeDecodeError) as exc:
            raise SourceError(f"{path.name}: cannot read ({exc})") from exc
        cells = [c.strip() for c in first.split(",")]
        if bones_csv.header_matches(cells):
            return Detection(bones_csv.FORMAT, "CSV header Frame, root_translateX, ...")
        if not first.strip():
            raise SourceError(f"{path.name}: empty CSV file")
        try:
            [float(c) for c in cells]
            numeric = True
        except ValueError:
            numeric = False
        if numeric:
            return Detection(HEADERLESS_CSV, f"CSV without header, {len(cells)} columns")
        if len(cells) == qpos.WIDTH:
            return Detection(qpos.FORMAT, f"CSV with a header of {len(cells)} columns (qpos rows)")
        raise SourceError(
            f"{path.name}: unknown CSV layout (a header of {len(cells)} columns starting {first[:60]!r}); "
            "pass --from"
        )
    if ext == ".npz":
        try:
            with zipfile.ZipFile(path) as archive:
                keys = {n[:-4] if n.endswith(".npy") else n for n in archive.namelist()}
        except (OSError, zipfile.BadZipFile) as exc:
            raise SourceError(f"{path.name}: not a readable .npz file ({exc})") from exc
        if "qpos" in keys:
            return Detection(qpos.FORMAT, "npz with a 'qpos' array")
        if all(k in keys for k in holosoma_npz.REQUIRED) and _holosoma_shapes(path):
            return Detection(holosoma_npz.FORMAT, "npz with joint_pos, joint_names, body_names, body_pos_w "
                                                  "(holosoma: joint_pos is the MuJoCo qpos)")
        if all(k in keys for k in beyondmimic_npz.REQUIRED):
            return Detection(beyondmimic_npz.FORMAT, "npz with joint_pos, body_pos_w, body_quat_w")
        raise SourceError(f"{path.name}: unknown npz layout (keys: {', '.join(sorted(keys))}); pass --from")
    if ext in PICKLE_EXTENSIONS:
        return Detection(PICKLE, "pickle: its content decides")
    if ext in TORCH_EXTENSIONS:
        if is_torch_zip(path):
            return Detection(protomotions_motion.FORMAT, "torch.save zip archive (ProtoMotions motion)")
        raise SourceError(f"{path.name}: not a torch.save zip archive (no data.pkl inside); pass --from")
    raise SourceError(f"{path.name}: unknown input type {ext or '(no extension)'!r}; pass --from")


def _holosoma_shapes(path: Path) -> bool:
    """True when the npz's joint_pos is a qpos for its joint_names (holosoma), reading only those two."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            return holosoma_npz.qpos_wide(archive["joint_pos"], archive["joint_names"])
    except Exception:  # noqa: BLE001 - unreadable: the importer reports it
        return False


def detect_pickle(data: Any, what: str = "pickle") -> Detection:
    """The format of unpickled ``data``: gmr-pkl, mimickit-pkl, motion-lib (PHC layout) or
    sonic-pkl; `SourceError` saying "unknown layout" and listing the keys otherwise."""
    if gmr_pkl.matches(data):
        return Detection(gmr_pkl.FORMAT, "pickle dict with fps, root_pos, root_rot, dof_pos")
    if mimickit_pkl.matches(data):
        return Detection(mimickit_pkl.FORMAT, "pickle dict with fps and frames rows (MimicKit)")
    if phc_pkl.matches(data):
        return Detection(motion_lib.FORMAT, "pickle of motions with root_trans_offset, root_rot, dof (PHC / motion_lib layout)")
    if isinstance(data, dict) and data and all(isinstance(v, dict) for v in data.values()):
        first = next(iter(data.values()))
        if all(k in first for k in SONIC_KEYS):
            return Detection("sonic-pkl", "pickle of motions with joint_pos, body_pos_w, ... (upstream layout)")
    raise SourceError(f"{what}: unknown layout: {describe_content(data)}; none of the known pickle "
                      "formats (gmr-pkl, mimickit-pkl, phc-pkl / motion-lib, sonic-pkl) has these keys; "
                      "pass --from to force one")


def describe_content(data: Any, limit: int = 12) -> str:
    """A short description of unpickled ``data``: its type and keys (and the first entry's keys)."""
    if not isinstance(data, dict):
        return f"a {type(data).__name__}, not a dict"
    keys = [str(k) for k in list(data)[:limit]]
    more = f" (+{len(data) - limit} more)" if len(data) > limit else ""
    text = f"a dict with keys {', '.join(keys) or '(none)'}{more}"
    first = next(iter(data.values()), None)
    if isinstance(first, dict):
        inner = ", ".join(str(k) for k in list(first)[:limit])
        text += f"; its first entry has keys {inner}"
    return text


def read_sonic(path: Path, options: ImportOptions, data: Any = None) -> ImportResult:
    """The motions of an upstream pickle, as stored (50 Hz, IsaacLab order; no FK)."""
    from motionref.sources.sonic_pkl import read_sonic_pickle

    data = read_sonic_pickle(path, allow_unsafe=options.allow_unsafe_pickle) if data is None else data
    result = ImportResult("sonic-pkl")
    result.notes.append(f"fps {FPS:g} (the upstream format); joints IsaacLab order; body quaternions w x y z")
    for key, entry in data.items():
        problem = check_motion_entry(str(key), entry)
        if problem is not None:
            result.skipped[str(key)] = problem
            continue
        motion = motion_from_entry(str(key), entry)
        motion.info = {"source": f"{path.name} [{key}]", "source_format": "sonic-pkl"}
        result.motions.append(motion)
    return result


def load_input_pickle(path: Path, options: ImportOptions) -> Any:
    return load_pickle(path, allow_unsafe=options.allow_unsafe_pickle)


def peek_pickle(path: str | os.PathLike[str], size: int = 1 << 16) -> str | None:
    """A guess at a pickle's format from the key names in its first bytes, without loading it.

    Pickles store dict keys as plain strings, so the first motion's keys show early in the
    (decompressed) stream. Returns a format name or None when the bytes do not tell.
    """
    from joblib.numpy_pickle_utils import _validate_fileobject_and_memmap

    try:
        with open(path, "rb") as fh, _validate_fileobject_and_memmap(fh, str(path), None) as (fobj, _):
            if isinstance(fobj, str):
                return None
            head = fobj.read(size)
    except Exception:  # any damage: let the full load report it
        return None
    if b"frames" in head and b"loop_mode" in head:
        return mimickit_pkl.FORMAT
    if b"root_trans_offset" in head:
        return motion_lib.FORMAT
    if b"dof_pos" in head and b"root_rot" in head:
        return gmr_pkl.FORMAT
    if b"joint_pos" in head or b"body_pos_w" in head:
        return "sonic-pkl"
    return None


def resolve(path: Path, fmt: str, options: ImportOptions) -> tuple[str, str, Any]:
    """(format, why, loaded content or None) of ``path`` for ``--from fmt`` (``auto`` detects).

    The content is what the importer would read first: unpickled data, a ProtoMotions dict, or
    the numbers of a headerless CSV (whose quaternion order is decided here, by evidence).
    """
    data: Any = None
    reason = "--from"
    if fmt == "auto":
        detection = detect_file(path)
        fmt, reason = detection.format, f"detected: {detection.reason}"
    if fmt == HEADERLESS_CSV:
        fmt, note, data = lafan_csv.decide_format(path, options=options)
        reason = f"detected: CSV without header, {data.shape[1]} columns; {note}"
    if fmt == PICKLE or (fmt in ("gmr-pkl", "phc-pkl", "motion-lib", "sonic-pkl", "mimickit-pkl")
                         and path.suffix.lower() in PICKLE_EXTENSIONS):
        data = load_input_pickle(path, options)
        if fmt == PICKLE:
            detection = detect_pickle(data, path.name)
            fmt, reason = detection.format, f"detected: {detection.reason}"
    if fmt == protomotions_motion.FORMAT and data is None:
        data = load_torch_zip(path)
    if fmt not in FORMATS:
        raise SourceError(f"unknown format {fmt!r}; known: auto, {', '.join(FORMATS)}")
    return fmt, reason, data


def read_resolved(path: Path, fmt: str, reason: str, data: Any, options: ImportOptions,
                  name: str | None = None, *, rename_unsafe: bool = False,
                  want: Callable[[str], bool] | None = None) -> ImportResult:
    """Read ``path`` with the importer of a resolved format (see `resolve`).

    ``want``: for many-motion files, a motion whose folder name it rejects is not built.
    """
    if fmt == "sonic-pkl":
        if not isinstance(data, dict):
            raise SourceError(f"{path.name}: expected a dict of motions, got {type(data).__name__}")
        result = read_sonic(path, options, data)
    else:
        module = IMPORTERS[fmt]
        if path.suffix.lower() not in module.EXTENSIONS:
            raise SourceError(f"{path.name}: --from {fmt} reads {', '.join(module.EXTENSIONS)} files")
        if fmt in ("phc-pkl", "motion-lib"):
            result = module.read(path, options, name, data, rename_unsafe=rename_unsafe, want=want)
        elif fmt in ("gmr-pkl", "mimickit-pkl", "protomotions-motion"):
            result = module.read(path, options, name, data)
        elif fmt in ("lafan-csv", "kimodo-csv"):
            decided = reason if reason.startswith("detected") else None
            result = module.read(path, options, name, data, decided=decided)
        else:
            result = module.read(path, options, name)
    result.notes.insert(0, f"format {fmt} ({reason})")
    return result


def read_file(
    path: str | os.PathLike[str],
    fmt: str = "auto",
    options: ImportOptions | None = None,
    name: str | None = None,
    *,
    rename_unsafe: bool = False,
) -> ImportResult:
    """Read one input file with the importer of ``fmt`` (``auto``: `detect_file`).

    ``name``: the motion name of single-motion formats (default: the file stem). The result's
    ``notes`` start with what was detected. Raises `SourceError` (and the pickle loader's errors)
    for a file that cannot be read; motions inside a file that cannot be converted are listed in
    ``result.skipped``.
    """
    path = Path(path)
    options = options or ImportOptions()
    if not path.is_file():
        raise SourceError(f"{path}: {'not a file' if path.exists() else 'no such file'}")
    fmt, reason, data = resolve(path, fmt, options)
    return read_resolved(path, fmt, reason, data, options, name, rename_unsafe=rename_unsafe)


SINGLE_MOTION_FORMATS = frozenset({"beyondmimic-npz", "holosoma-npz", "lafan-csv", "kimodo-csv", HEADERLESS_CSV,
                                   "gmr-pkl", "mimickit-pkl", "protomotions-motion", "qpos", "bones-csv"})
"""Formats holding one motion per file (named after the file)."""


__all__ = ["FORMATS", "HEADERLESS_CSV", "IMPORTERS", "PENDING", "PICKLE", "SINGLE_MOTION_FORMATS", "Detection",
           "describe_content", "description", "detect_file", "detect_pickle", "peek_pickle", "read_file",
           "read_resolved", "resolve"]
