"""Steps every importer shares: joint layouts, frame and unit checks, resampling, FK, velocities.

An importer reads its file into plain arrays (root pose + joint angles at the source frame rate,
or full body arrays) and hands them to `motion_from_root_joints` or `motion_from_bodies`, which
turn them into a format `Motion`:

1. check shapes and finite values;
2. bring the world frame to the format's (Z up, metres): ``--up-axis y`` rotates +Y onto +Z,
   ``--length-unit cm`` scales by 0.01; a root height that looks like centimetres or a Y-up
   source stops with a `SourceError` saying which option fixes it;
3. resample to 50 Hz by interpolation (linear for positions / angles, slerp for rotations) —
   a 30 Hz clip is never relabelled as 50 Hz;
4. forward kinematics of the requested bodies from the root pose and joints (the stack's FK);
5. velocities: recomputed from the 50 Hz positions the stack's way (Gaussian-filtered
   differences), kept only when the source is already 50 Hz and carries them.

Units and frames of the result: world frame Z up, X forward; m, rad, s; quaternions (w, x, y, z);
joints in IsaacLab order; 50 Hz.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motionref import quat
from motionref.errors import SourceError
from motionref.formats.evidence import (
    LayoutHints,
    check_standing_height,
    decide_layout,
    frame_rate_from_card,
    frame_rate_from_name,
    frame_rate_from_sibling,
)
from motionref.io.limits import check_npz
from motionref.motion import FPS, Motion
from motionref.robot import g1
from motionref.robot.kinematics import (
    KinematicsError,
    body_velocities,
    joint_velocities,
    motion_from_root_and_joints,
    resample,
)
from motionref.robot.layouts import LAYOUTS, UNITREE_G1_23DOF, get_layout

__all__ = [
    "G1_23DOF_JOINT_NAMES",
    "ImportOptions",
    "ImportResult",
    "SourceError",
    "canonical_joint_name",
    "check_frame_and_units",
    "joints_to_isaaclab",
    "load_npz",
    "motion_from_bodies",
    "Origin",
    "motion_from_root_joints",
    "read_joint_names_file",
    "resolve_joints",
    "scalar_fps",
]

LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
"""Scale to metres of each ``--length-unit``."""

UP_AXES = ("auto", "z", "y")

JOINT_ORDERS = ("auto", "isaaclab", "mujoco")

CM_HEIGHT_THRESHOLD = 3.0
"""A median root height above this (in metres as read) is taken as centimetres: a G1 pelvis
stands at about 0.76 m and rarely leaves 0..2 m."""

QUAT_NORM_TOLERANCE = 0.05
"""Root quaternions whose norm is off 1 by more than this are refused (not quaternions, or the
wrong columns); smaller deviations (rounding) are normalized."""

G1_23DOF_JOINT_NAMES: tuple[str, ...] = UNITREE_G1_23DOF.column_names
"""Unitree's g1_23dof layout (1-joint waist, wrist roll) in its MuJoCo order — one of the known
23-column layouts, not the only one (`motionref.robot.layouts`)."""

_R_X_90 = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.array(math.pi / 2))
"""Rotation by +90 degrees about +X: maps +Y onto +Z (and +Z onto -Y)."""


@dataclass(frozen=True)
class ImportOptions:
    """What the user told the converter about the inputs (the ``convert`` options).

    ``input_fps``: source frame rate (Hz) overriding the file's or the format's default.
    ``bodies``: IsaacLab bodies to store, starting with 0 (None: the importer's default, the 14
    tracking bodies, or every column of a body-array file that is not 30 bodies wide).
    ``body_indexes``: IsaacLab body of each body column of an npz file that is not 30 wide.
    ``joint_names``: names of the joint columns of a file (``--joint-names``), any G1 names.
    ``joint_order``: ``auto``, ``isaaclab`` or ``mujoco`` (npz files with body arrays).
    ``up_axis``: the source's up axis: ``auto`` (Z, refusing a source that looks Y-up), ``z``
    (Z, unchecked) or ``y`` (rotated onto +Z).
    ``length_unit``: ``m``, ``cm`` or ``mm`` (None: the format's own unit, and a root height
    that does not look like metres is refused; given explicitly, it is trusted).
    ``layout``: a `motionref.robot.layouts` name for the joint columns (``--layout``; None:
    the format's order, else decided by evidence, see `motionref.formats.evidence`).
    """

    input_fps: float | None = None
    bodies: tuple[int, ...] | None = None
    body_indexes: tuple[int, ...] | None = None
    joint_names: tuple[str, ...] | None = None
    joint_order: str = "auto"
    up_axis: str = "auto"
    length_unit: str | None = None
    allow_unsafe_pickle: bool = False
    layout: str | None = None

    def __post_init__(self) -> None:
        if self.layout is not None:
            if self.layout not in LAYOUTS:
                raise SourceError(f"--layout must be one of {', '.join(LAYOUTS)}, got {self.layout!r} "
                                  "(`motionref layouts` lists them)")
            if self.joint_names is not None:
                raise SourceError("--layout and --joint-names both name the joint columns: pass one of them")
        if self.input_fps is not None and not (self.input_fps > 0 and math.isfinite(self.input_fps)):
            raise SourceError(f"--input-fps must be a positive number, got {self.input_fps}")
        if self.up_axis not in UP_AXES:
            raise SourceError(f"--up-axis must be one of {', '.join(UP_AXES)}, got {self.up_axis!r}")
        if self.length_unit is not None and self.length_unit not in LENGTH_UNITS:
            raise SourceError(f"--length-unit must be one of {', '.join(LENGTH_UNITS)}, got {self.length_unit!r}")
        if self.joint_order not in JOINT_ORDERS:
            raise SourceError(f"--joint-order must be one of {', '.join(JOINT_ORDERS)}, got {self.joint_order!r}")

    @classmethod
    def from_flags(cls, **flags: Any) -> ImportOptions:
        """The options from ``convert``'s flag values: ``bodies`` / ``body_indexes`` as body-set
        text (``tracking``, ``all``, ``0,4,10``), ``joint_names`` as the path of a names file."""
        bodies, indexes, names = flags.pop("bodies", None), flags.pop("body_indexes", None), flags.pop("joint_names", None)
        return cls(bodies=None if bodies is None else tuple(g1.parse_body_set(bodies)),
                   body_indexes=None if indexes is None else tuple(g1.parse_body_set(indexes)),
                   joint_names=None if names is None else read_joint_names_file(names), **flags)

    def fps(self, from_file: float | None, default: float | None, what: str,
            path: str | os.PathLike[str] | None = None, warnings: list[str] | None = None,
            frames: int | None = None) -> tuple[float, str]:
        """The source frame rate (Hz) and a note saying where it came from.

        In turn: ``--input-fps``; the rate the file states (``from_file``); a rate a same-stem
        sibling of ``path`` states (same folder or a sibling folder of its parent; an npz sibling
        by its duration against the file's ``frames``); a dataset
        card (``DATASET_CARD.md``, ``README*``) in its folder or up to three parents stating
        exactly one rate; a rate in the file or folder name (``_60hz``, ``120fps``, ``@30``);
        the format's ``default`` (printed as an assumption). A name that disagrees with the
        rate the file states is a warning (appended to ``warnings``) naming ``--input-fps``.
        No rate at all: `SourceError`.
        """
        named = frame_rate_from_name(path) if path is not None else None
        if self.input_fps is not None:
            if from_file is not None and abs(from_file - self.input_fps) > 1e-9:
                return float(self.input_fps), f"fps {self.input_fps:g} (--input-fps; the file says {from_file:g})"
            return float(self.input_fps), f"fps {self.input_fps:g} (--input-fps)"
        if from_file is not None:
            if named is not None and abs(named[0] - from_file) > 0.01 * from_file and warnings is not None:
                warnings.append(f"{what}: the file states {from_file:g} fps but its {named[1]} says "
                                f"{named[0]:g}: converted at {from_file:g} fps (the file's own); pass "
                                f"--input-fps {named[0]:g} if the name is right")
            return float(from_file), f"fps {from_file:g} (from the file)"
        if path is not None:
            for stated in (frame_rate_from_sibling(path, frames), frame_rate_from_card(path)):
                if stated is not None:
                    rate, where = stated
                    if named is not None and abs(named[0] - rate) > 0.01 * rate and warnings is not None:
                        warnings.append(f"{what}: the {where} states {rate:g} fps but the {named[1]} says "
                                        f"{named[0]:g}: converted at {rate:g} fps; pass --input-fps "
                                        f"{named[0]:g} if the name is right")
                    return rate, f"fps {rate:g} (stated by the {where}; --input-fps overrides)"
        if named is not None:
            if default is not None and abs(named[0] - default) > 1e-9:
                return named[0], (f"fps {named[0]:g} (from the {named[1]}; the format's default is "
                                  f"{default:g}; --input-fps overrides)")
            return named[0], f"fps {named[0]:g} (from the {named[1]})"
        if default is None:
            raise SourceError(f"{what}: the file has no frame rate; pass --input-fps")
        return float(default), (f"fps {default:g} (assumed: the format's default; the file, its siblings, "
                                "a dataset card and its name state none; pass --input-fps if it differs)")


@dataclass
class ImportResult:
    """What one input file gave: motions, notes (what was detected / assumed), warnings, and the
    motions inside it that could not be converted (name -> why)."""

    format: str
    motions: list[Motion] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    kept: list[str] = field(default_factory=list)
    """Motions not built because the caller did not want them (``--resume``: already complete)."""

    def __iter__(self) -> Iterator[Motion]:
        return iter(self.motions)


# ---- writing at a format's own rate -----------------------------------------------------------
def _cubic(values: np.ndarray, times: np.ndarray, fps: float) -> np.ndarray:
    """(T, ...) samples at ``fps`` evaluated at ``times`` (s) by cubic Hermite interpolation with
    central-difference tangents (Catmull-Rom): a smooth curve through every sample, so a reader
    that interpolates the written rows linearly comes back closer than from linear rows."""
    frames = values.shape[0]
    if frames < 3:
        return values[np.clip(np.round(times * fps).astype(int), 0, frames - 1)]
    slope = np.gradient(values, axis=0)  # per frame
    u = np.clip(times * fps, 0.0, frames - 1.0)
    i = np.minimum(np.floor(u).astype(int), frames - 2)
    t = (u - i).reshape((-1,) + (1,) * (values.ndim - 1))
    h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * values[i] + h10 * slope[i] + h01 * values[i + 1] + h11 * slope[i + 1]


def resample_for_writing(motion: Motion, fps: float) -> Motion:
    """``motion`` at the rate a format's readers assume (``fps``), for a writer: the frame times
    of `motionref.robot.kinematics.resample` (0 .. the last frame's time), rotations by slerp,
    joint angles and the root position by a smooth cubic through the 50 Hz samples."""
    if abs(motion.fps - fps) <= 1e-9:
        return motion
    out = resample(motion, fps)
    times = np.arange(out.frames) / fps
    if motion.joint_pos is not None:
        out.joint_pos = _cubic(motion.joint_pos, times, motion.fps)
    if motion.body_pos is not None and out.body_pos is not None:
        out.body_pos = _cubic(motion.body_pos, times, motion.fps)
    return out


# ---- reading helpers ---------------------------------------------------------------------------
def load_npz(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` / ``.npy``-zip file, loaded with ``allow_pickle=False``.

    Object arrays (pickled Python objects, which can run code) are refused with a `SourceError`
    naming the key, as is a file that is not a readable npz.
    """
    path = Path(path)
    check_npz(path)  # a regular file whose arrays fit the limit, before anything inflates
    try:
        archive = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged zip surfaces as BadZipFile, struct.error, ...
        raise SourceError(f"{path}: not a readable .npz file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise SourceError(f"{path}: expected an .npz archive of named arrays, got a single array")
    arrays: dict[str, np.ndarray] = {}
    with archive:
        try:
            keys = list(archive.files)
        except Exception as exc:  # noqa: BLE001
            raise SourceError(f"{path}: not a readable .npz file ({type(exc).__name__}: {exc})") from exc
        for key in keys:
            try:
                arrays[key] = archive[key]
            except ValueError as exc:
                if "pickle" in str(exc).lower() or "object" in str(exc).lower():
                    raise SourceError(
                        f"{path}: array {key!r} holds Python objects (an object array); refused: it "
                        "would need unpickling, which can run code. Save plain numeric arrays."
                    ) from exc
                raise SourceError(f"{path}: cannot read array {key!r} ({exc})") from exc
            except Exception as exc:  # zip / format damage surfaces as many exception types
                raise SourceError(f"{path}: cannot read array {key!r} ({type(exc).__name__}: {exc})") from exc
    return arrays


def numeric_array(value: Any, what: str, ndim: int | None = None, width: int | None = None) -> np.ndarray:
    """``value`` as a float64 array, with a `SourceError` naming ``what`` for anything else."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "fiub":
            raise SourceError(f"{what} has dtype {value.dtype}, not numbers")
        array = value.astype(np.float64, copy=False)
    else:
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise SourceError(f"{what} is a {type(value).__name__}, not an array of numbers") from exc
    if ndim is not None and array.ndim != ndim:
        raise SourceError(f"{what} must have {ndim} dimensions, got shape {array.shape}")
    if width is not None and array.shape[-1] != width:
        raise SourceError(f"{what} must have {width} values per row, got shape {array.shape}")
    return array


def scalar_fps(value: Any, what: str) -> float:
    """A frame rate (Hz) stored as a number or a one-element array."""
    try:
        array = np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError) as exc:
        raise SourceError(f"{what}: fps is a {type(value).__name__}, not a number") from exc
    if array.size != 1:
        raise SourceError(f"{what}: fps must be one number, got {array.size} values")
    fps = float(array[0])
    if not (fps > 0 and math.isfinite(fps)):
        raise SourceError(f"{what}: fps must be a positive number, got {fps}")
    return fps


def _finite(array: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(array)
    if np.any(bad):
        frame = int(np.argwhere(bad)[0][0])
        raise SourceError(f"{what} has {int(bad.sum())} NaN/inf value(s), first at frame {frame}")


# ---- joint layouts -----------------------------------------------------------------------------
_SUFFIXES = ("_joint_dof", "_dof", "_joint", "_pos", "_angle")


def canonical_joint_name(name: str) -> str:
    """A joint name without the usual suffixes (``left_knee_joint_dof`` -> ``left_knee``)."""
    text = name.strip().strip("'\"").lower()
    for suffix in _SUFFIXES:
        if text.endswith(suffix):
            return text[: -len(suffix)]
    return text


def read_joint_names_file(path: str | os.PathLike[str]) -> tuple[str, ...]:
    """Joint column names from a text file: one per line, or separated by commas / whitespace.

    Lines starting with ``#`` are comments. Names may carry ``_joint`` / ``_dof`` suffixes.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SourceError(f"--joint-names {path}: cannot read ({exc.strerror or exc})") from exc
    names = []
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        names.extend(t for t in re.split(r"[\s,;]+", line) if t)
    if not names:
        raise SourceError(f"--joint-names {path}: no joint names in the file")
    return tuple(names)


def joints_to_isaaclab(
    values: np.ndarray,
    what: str,
    *,
    names: Sequence[str] | None = None,
    order: str = "mujoco",
    warnings: list[str] | None = None,
) -> np.ndarray:
    """(T, N) joint angles of a source as (T, 29) IsaacLab-ordered angles (rad).

    With ``names`` (one per column, any G1 joint names, suffixes allowed) columns map by name:
    unknown names are dropped and missing G1 joints filled with 0, each with a warning.
    Without: N = 29 is taken as ``order`` (``mujoco`` or ``isaaclab``); another N is decided
    among the known layouts of N columns by the data (`motionref.formats.evidence.decide_layout`:
    the decision is appended to ``warnings``), or a `SourceError` names ``--layout`` and
    ``--joint-names``. Importers use `resolve_joints`, which also takes the user's options.
    """
    values = numeric_array(values, what, ndim=2)
    count = values.shape[1]
    warn = warnings if warnings is not None else []
    if names is None:
        if count == g1.NUM_JOINTS:
            if order == "isaaclab":
                return values.copy()
            return g1.mujoco_to_isaaclab(values)
        layout, note = decide_layout(values, what, LayoutHints())
        warn.append(f"{what}: {note}")
        return layout.to_isaaclab(values)
    if len(names) != count:
        raise SourceError(f"{what}: --joint-names lists {len(names)} names for {count} joint columns")
    return _by_name(values, names, what, warn)


def resolve_joints(values: Any, what: str, options: ImportOptions, result: ImportResult,
                   hints: LayoutHints | None = None) -> np.ndarray:
    """(T, N) joint columns of a source as (T, 29) IsaacLab-ordered angles (rad), with the layout
    decision appended to ``result.notes``.

    ``--joint-names`` maps columns by name; ``--layout`` takes that layout; otherwise
    `motionref.formats.evidence.decide_layout` decides from ``hints`` (the format's stated order,
    axes, signature) and the data, or raises a `SourceError` naming the options. Joints the
    layout lacks are 0 (said in the note); columns that are not 29-DoF joints are dropped.
    """
    values = numeric_array(values, what, ndim=2)
    if options.joint_names is not None:
        joints = joints_to_isaaclab(values, what, names=options.joint_names, warnings=result.warnings)
        _add_note(result, "joints: by --joint-names")
        return joints
    if options.layout is not None:
        layout = get_layout(options.layout)
        if layout.width != values.shape[1]:
            raise SourceError(f"{what}: --layout {layout.name} has {layout.width} columns, the file "
                              f"{values.shape[1]}")
        note = f"joints: {layout.name} (--layout)"
    else:
        layout, note = decide_layout(values, what, hints or LayoutHints())
    if layout.missing:
        note += f"; absent there, set to 0: {', '.join(layout.missing)}"
    if layout.dropped:
        note += f"; dropped (not G1 29-DoF joints): {', '.join(layout.dropped)}"
    _add_note(result, note)
    return layout.to_isaaclab(values)


def _add_note(result: ImportResult, note: str) -> None:
    if note not in result.notes:
        result.notes.append(note)


def _by_name(values: np.ndarray, names: Sequence[str], what: str, warn: list[str],
             quiet_missing: bool = False) -> np.ndarray:
    index = {n: i for i, n in enumerate(g1.JOINT_NAMES_ISAACLAB)}
    out = np.zeros((values.shape[0], g1.NUM_JOINTS))
    seen: set[int] = set()
    unknown = []
    for column, raw in enumerate(names):
        name = canonical_joint_name(raw)
        target = index.get(name)
        if target is None:
            unknown.append(raw)
            continue
        if target in seen:
            raise SourceError(f"{what}: joint {name!r} is named twice")
        seen.add(target)
        out[:, target] = values[:, column]
    if unknown:
        warn.append(f"{what}: dropped {len(unknown)} column(s) that are not G1 joints: {', '.join(unknown[:8])}"
                    + (" ..." if len(unknown) > 8 else ""))
    missing = [g1.JOINT_NAMES_ISAACLAB[i] for i in range(g1.NUM_JOINTS) if i not in seen]
    if missing and not quiet_missing:
        warn.append(f"{what}: {len(missing)} G1 joint(s) not in the file, set to 0: {', '.join(missing)}")
    return out


# ---- frames and units --------------------------------------------------------------------------
def convert_up_axis(positions: np.ndarray | None, quats: np.ndarray | None, up_axis: str
                    ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Positions (..., 3) and world quaternions (..., 4) of a ``up_axis``-up source in Z-up.

    ``y``: the world is rotated by +90 degrees about +X, which takes +Y (up) onto +Z.
    """
    if up_axis != "y":
        return positions, quats
    pos = None if positions is None else quat.rotate(_R_X_90, positions)
    rot = None if quats is None else quat.mul(_R_X_90, quats)
    return pos, rot


def check_frame_and_units(root_pos: np.ndarray, root_quat: np.ndarray, what: str, unit_hint: str = "m",
                          *, check_up: bool = True, check_unit: bool = True) -> None:
    """Refuse a root trajectory that looks Y-up or not in metres (after the user's conversion).

    ``root_pos`` (T, 3) in metres as converted, ``root_quat`` (T, 4) (w, x, y, z), world frame.
    Y-up (``check_up``): the pelvis' up axis (its local +Z) points along world +Y on average, or
    the root stays at z ~ 0 while y holds a standing height. Wrong unit (``check_unit``): median
    root height above 3 m (centimetres read as metres).
    """
    if root_pos.shape[0] == 0:
        return
    up = quat.rotate(quat.normalize(root_quat), np.array([0.0, 0.0, 1.0])).mean(axis=0)
    z = root_pos[:, 2]
    y = root_pos[:, 1]
    med_z, med_y = float(np.median(z)), float(np.median(y))
    scale = max(abs(med_y), 1e-9)
    flat_z = float(np.max(np.abs(z))) < 0.05 * scale and 0.3 < abs(med_y)
    steady_y = float(np.std(y)) < 0.2 * scale
    if check_up and (up[1] > 0.7 or (up[2] < 0.3 and flat_z and steady_y)):
        raise SourceError(
            f"{what}: the source looks Y-up (the pelvis up axis points along world "
            f"({up[0]:.2f}, {up[1]:.2f}, {up[2]:.2f}) on average; median root y {med_y:.3f}, z {med_z:.3f}); "
            "the format is Z-up: pass --up-axis y to rotate +Y onto +Z (--up-axis z if it is Z-up)"
        )
    if check_unit and med_z > CM_HEIGHT_THRESHOLD:
        read_as = "metres" if unit_hint == "m" else f"{unit_hint}, i.e. {med_z:.1f} m"
        raise SourceError(
            f"{what}: median root height {med_z:.1f} m (reading the file as {read_as}) is no standing "
            "height: it looks like centimetres; the format uses metres: pass --length-unit cm "
            "(or mm) to scale positions"
        )


def _root_quat(root_quat: np.ndarray, what: str) -> np.ndarray:
    norms = np.linalg.norm(root_quat, axis=-1)
    worst = int(np.argmax(np.abs(norms - 1.0))) if norms.size else 0
    if norms.size and abs(norms[worst] - 1.0) > QUAT_NORM_TOLERANCE:
        raise SourceError(
            f"{what}: root quaternion at frame {worst} has norm {norms[worst]:.4f}, not 1: the "
            "columns are not a quaternion (check the column layout and quaternion order)"
        )
    return quat.make_continuous(quat.normalize(root_quat))


def _bodies(bodies: Sequence[int] | None) -> list[int]:
    chosen = list(g1.TRACKING_BODIES if bodies is None else bodies)
    if not chosen or chosen[0] != 0:
        raise SourceError(f"--bodies {chosen}: the body set must start with 0 (the root)")
    return chosen


# ---- building motions --------------------------------------------------------------------------
@dataclass(frozen=True)
class Origin:
    """Where a motion's arrays come from: ``what`` names the input in messages (file and
    motion), ``info`` is its provenance for ``info.txt``, ``unit`` the format's length unit
    (used when ``--length-unit`` is not given)."""

    what: str
    info: dict[str, Any] | None = None
    unit: str = "m"


def motion_from_root_joints(
    name: str,
    fps: float,
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos_isaaclab: np.ndarray,
    options: ImportOptions,
    origin: Origin,
    smpl_joint: np.ndarray | None = None,
) -> Motion:
    """A complete 50 Hz `Motion` from a root trajectory and joint angles at ``fps``.

    Args:
        name: motion name (the folder name).
        fps: source frame rate (Hz).
        root_pos: (T, 3) pelvis position, source world frame, in ``options.length_unit`` (or
            ``default_unit``).
        root_quat: (T, 4) pelvis orientation (w, x, y, z), source world frame.
        joint_pos_isaaclab: (T, 29) joint angles (rad), IsaacLab order.
        options: the user's options (bodies, up axis, length unit).
        origin: the input's name in messages, its provenance for ``info.txt``, its length unit.
        smpl_joint: optional (T, S, 3) SMPL joint positions, same frame and unit as ``root_pos``.

    Raises `SourceError` for bad shapes, NaN, a Y-up or centimetre source without the option.
    """
    what, info, default_unit = origin.what, origin.info, origin.unit
    root_pos = numeric_array(root_pos, f"{what}: root position", ndim=2, width=3)
    root_quat = numeric_array(root_quat, f"{what}: root quaternion", ndim=2, width=4)
    joints = numeric_array(joint_pos_isaaclab, f"{what}: joint angles", ndim=2, width=g1.NUM_JOINTS)
    frames = root_pos.shape[0]
    if frames == 0:
        raise SourceError(f"{what}: no frames")
    for array, label in ((root_quat, "root quaternion"), (joints, "joint angles")):
        if array.shape[0] != frames:
            raise SourceError(f"{what}: {label} has {array.shape[0]} frames, the root position {frames}")
    extra = {"smpl_joint": smpl_joint, "smpl_pose": None}
    for key, array in extra.items():
        if array is not None:
            array = numeric_array(array, f"{what}: {key}", ndim=3, width=3)
            if array.shape[0] != frames:
                raise SourceError(f"{what}: {key} has {array.shape[0]} frames, the root position {frames}")
            _finite(array, f"{what}: {key}")
            extra[key] = array
    for array, label in ((root_pos, "root position"), (root_quat, "root quaternion"), (joints, "joint angles")):
        _finite(array, f"{what}: {label}")

    unit = options.length_unit or default_unit
    scale = LENGTH_UNITS[unit]
    root_quat = _root_quat(root_quat, what)
    root_pos, root_quat = convert_up_axis(root_pos * scale, root_quat, options.up_axis)
    if extra["smpl_joint"] is not None:
        extra["smpl_joint"], _ = convert_up_axis(extra["smpl_joint"] * scale, None, options.up_axis)
    check_frame_and_units(root_pos, root_quat, what, unit, check_up=options.up_axis == "auto",
                          check_unit=options.length_unit is None)
    check_standing_height(root_pos, root_quat, joints, what)
    bodies = _bodies(options.bodies)

    base = Motion(
        name=name,
        fps=float(fps),
        joint_pos=np.ascontiguousarray(joints),
        body_pos=np.ascontiguousarray(root_pos[:, None, :]),
        body_quat=np.ascontiguousarray(root_quat[:, None, :]),
        smpl_joint=extra["smpl_joint"],
        smpl_pose=extra["smpl_pose"],
        body_indexes=[0],
    )
    resampled_note = None
    if abs(fps - FPS) > 1e-9:
        base = resample(base, FPS)
        resampled_note = base.info.get("resampled")
    try:
        motion = motion_from_root_and_joints(
            name, base.body_pos[:, 0], base.body_quat[:, 0], base.joint_pos, FPS, bodies,
        )
    except KinematicsError as exc:
        raise SourceError(f"{what}: {exc}") from exc
    motion.smpl_joint = base.smpl_joint
    motion.smpl_pose = base.smpl_pose
    motion.info = dict(info or {})
    motion.info["source_fps"] = f"{fps:g}"
    if unit != "m":
        motion.info["length_unit"] = f"{unit} (scaled by {scale:g} to m)"
    if options.up_axis == "y":
        motion.info["up_axis"] = f"{options.up_axis} (rotated onto +Z)"
    if resampled_note:
        motion.info["resampled"] = resampled_note
    return motion


def motion_from_bodies(
    name: str,
    fps: float,
    arrays: dict[str, np.ndarray | None],
    columns: Sequence[int],
    options: ImportOptions,
    *,
    what: str,
    default_bodies: Sequence[int] | None,
    info: dict[str, Any] | None = None,
) -> Motion:
    """A 50 Hz `Motion` from full body arrays (BeyondMimic-style files).

    Args:
        arrays: ``joint_pos`` (T, 29) IsaacLab order (rad), ``body_pos`` (T, B, 3) world (m),
            ``body_quat`` (T, B, 4) world (w, x, y, z); optional ``joint_vel`` (rad/s),
            ``body_lin_vel`` (m/s), ``body_ang_vel`` (rad/s), (T, B, 3) world.
        columns: the IsaacLab body index of each of the B columns.
        options: ``bodies`` picks the stored subset (each must be among ``columns``).
        default_bodies: the subset when ``options.bodies`` is None (None: every column).

    At 50 Hz the file's velocities are kept and missing ones computed; at another rate
    everything is resampled and every velocity recomputed from the 50 Hz poses.
    """
    joint_pos = numeric_array(arrays["joint_pos"], f"{what}: joint_pos", ndim=2, width=g1.NUM_JOINTS)
    body_pos = numeric_array(arrays["body_pos"], f"{what}: body_pos_w", ndim=3, width=3)
    body_quat = numeric_array(arrays["body_quat"], f"{what}: body_quat_w", ndim=3, width=4)
    frames, count = body_pos.shape[0], body_pos.shape[1]
    if frames == 0:
        raise SourceError(f"{what}: no frames")
    if len(columns) != count:
        raise SourceError(f"{what}: {len(columns)} body indexes for {count} body columns")
    optional = {}
    for key in ("joint_vel", "body_lin_vel", "body_ang_vel"):
        value = arrays.get(key)
        if value is not None:
            width = g1.NUM_JOINTS if key == "joint_vel" else 3
            optional[key] = numeric_array(value, f"{what}: {key}", ndim=2 if key == "joint_vel" else 3, width=width)
    checked = {"joint_pos": joint_pos, "body_pos": body_pos, "body_quat": body_quat, **optional}
    for key, array in checked.items():
        if array.shape[0] != frames:
            raise SourceError(f"{what}: {key} has {array.shape[0]} frames, body_pos_w {frames}")
        if key != "joint_pos" and key != "joint_vel" and array.shape[1] != count:
            raise SourceError(f"{what}: {key} has {array.shape[1]} bodies, body_pos_w {count}")
        _finite(array, f"{what}: {key}")
    if columns[0] != 0:
        raise SourceError(f"{what}: body column 0 is IsaacLab body {columns[0]}, not the root (0)")

    if options.bodies is not None:
        wanted = _bodies(options.bodies)
    elif default_bodies is not None:
        wanted = _bodies(default_bodies)
    else:
        wanted = list(columns)
    where = {b: i for i, b in enumerate(columns)}
    missing = [b for b in wanted if b not in where]
    if missing:
        raise SourceError(
            f"{what}: --bodies asks for IsaacLab bodies {missing} the file does not hold "
            f"(it has {list(columns)})"
        )
    pick = [where[b] for b in wanted]

    scale = LENGTH_UNITS[options.length_unit or "m"]
    body_pos = body_pos[:, pick] * scale
    body_quat = body_quat[:, pick]
    lin = optional.get("body_lin_vel")
    ang = optional.get("body_ang_vel")
    lin = None if lin is None else lin[:, pick] * scale
    ang = None if ang is None else ang[:, pick]
    if options.up_axis == "y":
        body_pos, body_quat = convert_up_axis(body_pos, body_quat, options.up_axis)
        lin, _ = convert_up_axis(lin, None, options.up_axis)
        ang, _ = convert_up_axis(ang, None, options.up_axis)
    check_frame_and_units(body_pos[:, 0], body_quat[:, 0], what, options.length_unit or "m",
                          check_up=options.up_axis == "auto", check_unit=options.length_unit is None)
    # C-contiguous copies: the velocity kernels expect them
    body_pos, body_quat = np.ascontiguousarray(body_pos), np.ascontiguousarray(body_quat)
    lin = None if lin is None else np.ascontiguousarray(lin)
    ang = None if ang is None else np.ascontiguousarray(ang)
    joint_pos = np.ascontiguousarray(joint_pos)

    motion = Motion(name=name, fps=float(fps), joint_pos=joint_pos, joint_vel=optional.get("joint_vel"),
                    body_pos=body_pos, body_quat=body_quat, body_lin_vel=lin, body_ang_vel=ang,
                    body_indexes=list(wanted))
    if abs(fps - FPS) > 1e-9:
        motion.body_lin_vel = None
        motion.body_ang_vel = None
        motion = resample(motion, FPS)
    else:
        if motion.joint_vel is None:
            motion.joint_vel = joint_velocities(joint_pos, "filtered", FPS)
        if motion.body_lin_vel is None or motion.body_ang_vel is None:
            new_lin, new_ang = body_velocities(body_pos, quat.make_continuous(body_quat), "filtered", FPS)
            motion.body_lin_vel = new_lin if motion.body_lin_vel is None else motion.body_lin_vel
            motion.body_ang_vel = new_ang if motion.body_ang_vel is None else motion.body_ang_vel
    resampled = motion.info.get("resampled")
    motion.info = dict(info or {})
    motion.info["source_fps"] = f"{fps:g}"
    if resampled:
        motion.info["resampled"] = resampled
    return motion


# ---- CSV files ---------------------------------------------------------------------------------
def read_csv_numbers(path: str | os.PathLike[str], *, header: bool, what: str) -> tuple[list[str] | None, np.ndarray]:
    """A comma-separated table of numbers: (header cells or None, (rows, columns) float64).

    ``header``: the first line is a header (required) or data (a header is refused). Blank lines
    are ignored. Raises `SourceError` naming the file and line for a cell that is not a number.
    """
    path = Path(path)
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            first = fh.readline()
    except (OSError, UnicodeDecodeError) as exc:
        raise SourceError(f"{what}: cannot read ({exc})") from exc
    if not first.strip():
        raise SourceError(f"{what}: the file is empty")
    cells = [c.strip() for c in first.rstrip("\r\n").split(",")]
    first_is_data = _all_numbers(cells)
    if header and first_is_data:
        raise SourceError(f"{what}: the first line holds numbers, expected a header line")
    if not header and not first_is_data:
        raise SourceError(f"{what}: the first line is not numbers ({first.strip()[:60]!r}...); this format has no header")
    try:
        values = np.loadtxt(path, delimiter=",", skiprows=1 if header else 0, ndmin=2, dtype=np.float64,
                            encoding="utf-8-sig")
    except ValueError as exc:
        raise SourceError(f"{what}: not a table of numbers ({exc})") from exc
    if header and values.size == 0:
        raise SourceError(f"{what}: a header but no frames")
    return (cells if header else None), values


def _all_numbers(cells: list[str]) -> bool:
    try:
        for c in cells:
            float(c)
    except ValueError:
        return False
    return bool(cells)


def format_csv(header: list[str] | None, values: np.ndarray) -> bytes:
    """CSV bytes with ``repr``-exact float values (17 significant digits), for exporters."""
    lines = [] if header is None else [",".join(header)]
    lines.extend(",".join(repr(float(v)) for v in row) for row in np.asarray(values, dtype=np.float64))
    return ("\n".join(lines) + "\n").encode()
