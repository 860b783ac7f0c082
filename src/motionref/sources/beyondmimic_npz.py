"""BeyondMimic / mjlab motion ``.npz`` (``beyondmimic-npz``): one motion per file.

Arrays: ``fps`` (Hz, a number or a one-element array), ``joint_pos`` / ``joint_vel`` (T, 29)
(rad, rad/s), ``body_pos_w`` (T, B, 3) world positions (m, Z up), ``body_quat_w`` (T, B, 4) world
orientations **w, x, y, z**, ``body_lin_vel_w`` / ``body_ang_vel_w`` (T, B, 3) (m/s, rad/s);
velocities are computed when absent. Loaded with ``allow_pickle=False``.

Orders. BeyondMimic (IsaacLab) files hold joints in IsaacLab order and, with B = 30, body column
b = IsaacLab body b. mjlab files hold joints **and** bodies in MuJoCo order (30 bodies, pelvis
first, depth-first). ``--joint-order auto`` runs the stack's FK from the root pose and the joints
under both hypotheses and keeps the one that reproduces ``body_pos_w`` within 1 mm (and says
which); neither is a `SourceError` showing both residuals. With B != 30 the columns' IsaacLab
bodies come from ``--body-indexes`` (or a ``body_indexes`` array, which `write` adds).
The stored subset is ``--bodies`` (default: the 14 tracking bodies of a 30-body file, else every
column).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motionref import quat
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import KinematicsError, forward_kinematics
from motionref.sources.common import (
    LENGTH_UNITS,
    ImportOptions,
    ImportResult,
    SourceError,
    load_npz,
    motion_from_bodies,
    numeric_array,
    scalar_fps,
)

FORMAT = "beyondmimic-npz"
EXTENSIONS = (".npz",)
REQUIRED = ("joint_pos", "body_pos_w", "body_quat_w")
DESCRIPTION = ("npz: fps, joint_pos/joint_vel, body_pos_w (m), body_quat_w w x y z, body velocities; "
               "joint/body order detected by FK (IsaacLab = BeyondMimic, MuJoCo = mjlab)")

ORDER_TOLERANCE = 1e-3
"""Largest FK position residual (m) for a joint-order hypothesis to fit the file's bodies."""

_CHECK_FRAMES = 64
"""Frames (evenly spaced) used for the joint-order check."""

MUJOCO_BODY_COLUMNS: tuple[int, ...] = (0,) + tuple(int(i) + 1 for i in g1.ISAACLAB_TO_MUJOCO)
"""IsaacLab body index of each body column of an mjlab (MuJoCo-order, depth-first) file."""


def matches(arrays: dict[str, np.ndarray]) -> bool:
    """True when an npz's arrays have the BeyondMimic layout."""
    return all(k in arrays for k in REQUIRED)


def _residual(root_pos: np.ndarray, root_quat: np.ndarray, joints_il: np.ndarray, body_pos: np.ndarray,
              columns: list[int]) -> float:
    """Largest distance (m) between FK of ``columns`` and the file's positions (root excluded)."""
    others = [i for i, b in enumerate(columns) if b != 0]
    if not others:
        return 0.0
    bodies = [columns[i] for i in others]
    try:
        fk_pos, _ = forward_kinematics(root_pos, quat.normalize(root_quat), joints_il, bodies)
    except KinematicsError as exc:
        raise SourceError(str(exc)) from exc
    return float(np.max(np.linalg.norm(fk_pos - body_pos[:, others], axis=-1)))


def detect_order(arrays: dict[str, np.ndarray], columns: list[int] | None, scale: float = 1.0,
                 ) -> dict[str, float]:
    """FK residual (m) of each joint-order hypothesis (``isaaclab``, ``mujoco``) on the file.

    ``columns``: the IsaacLab body of each column when known (then only the joint order varies);
    None for a 30-body file, where the ``mujoco`` hypothesis also reorders the bodies.
    """
    joint_pos = numeric_array(arrays["joint_pos"], "joint_pos", ndim=2, width=g1.NUM_JOINTS)
    body_pos = numeric_array(arrays["body_pos_w"], "body_pos_w", ndim=3, width=3) * scale
    body_quat = numeric_array(arrays["body_quat_w"], "body_quat_w", ndim=3, width=4)
    frames = joint_pos.shape[0]
    pick = np.unique(np.linspace(0, frames - 1, min(frames, _CHECK_FRAMES)).round().astype(int))
    root_pos, root_quat = body_pos[pick, 0], body_quat[pick, 0]
    out = {}
    for order in ("isaaclab", "mujoco"):
        joints = joint_pos[pick] if order == "isaaclab" else g1.mujoco_to_isaaclab(joint_pos[pick])
        cols = columns if columns is not None else (
            list(range(g1.NUM_BODIES)) if order == "isaaclab" else list(MUJOCO_BODY_COLUMNS))
        out[order] = _residual(root_pos, root_quat, joints, body_pos[pick], cols)
    return out


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         arrays: dict[str, np.ndarray] | None = None) -> ImportResult:
    """Read one BeyondMimic / mjlab npz into a 50 Hz `Motion` (see the module doc)."""
    path = Path(path)
    name = name or path.stem
    what = path.name
    arrays = load_npz(path) if arrays is None else arrays
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise SourceError(f"{what}: not a BeyondMimic npz: missing {', '.join(missing)} "
                          f"(keys: {', '.join(sorted(arrays))})")
    result = ImportResult(FORMAT)
    fps, note = options.fps(scalar_fps(arrays["fps"], what) if "fps" in arrays else None, None, what)
    result.notes.append(note)
    body_pos = numeric_array(arrays["body_pos_w"], f"{what}: body_pos_w", ndim=3, width=3)
    count = body_pos.shape[1]

    columns: list[int] | None = None
    if options.body_indexes is not None:
        columns = list(options.body_indexes)
        result.notes.append("body columns: --body-indexes")
    elif "body_indexes" in arrays:
        columns = [int(i) for i in np.asarray(arrays["body_indexes"]).ravel()]
        result.notes.append("body columns: the file's body_indexes")
    elif count != g1.NUM_BODIES:
        raise SourceError(
            f"{what}: body_pos_w has {count} bodies (not the G1's 30), so its columns cannot be "
            "identified: pass --body-indexes naming the IsaacLab body of each column, e.g. 0,4,10,..."
        )
    if columns is not None:
        if len(columns) != count:
            raise SourceError(f"{what}: {len(columns)} body indexes for {count} body columns")
        bad = [b for b in columns if not 0 <= b < g1.NUM_BODIES]
        if bad:
            raise SourceError(f"{what}: body indexes {bad} are outside 0..{g1.NUM_BODIES - 1}")

    scale = LENGTH_UNITS[options.length_unit or "m"]
    residuals = detect_order(arrays, columns, scale) if count > 1 else {}
    order = _choose_order(options.joint_order, residuals, count, what, result)
    if columns is None:
        columns = list(range(g1.NUM_BODIES)) if order == "isaaclab" else list(MUJOCO_BODY_COLUMNS)

    joint_pos = numeric_array(arrays["joint_pos"], f"{what}: joint_pos", ndim=2, width=g1.NUM_JOINTS)
    joint_vel = arrays.get("joint_vel")
    if order == "mujoco":
        joint_pos = g1.mujoco_to_isaaclab(joint_pos)
        if joint_vel is not None:
            joint_vel = g1.mujoco_to_isaaclab(numeric_array(joint_vel, f"{what}: joint_vel", ndim=2,
                                                            width=g1.NUM_JOINTS))
    motion = motion_from_bodies(
        name, fps,
        {"joint_pos": joint_pos, "joint_vel": joint_vel, "body_pos": body_pos,
         "body_quat": arrays["body_quat_w"], "body_lin_vel": arrays.get("body_lin_vel_w"),
         "body_ang_vel": arrays.get("body_ang_vel_w")},
        columns, options, what=what,
        default_bodies=g1.TRACKING_BODIES if count == g1.NUM_BODIES else None,
        info={"source": path.name, "source_format": FORMAT, "joint_order": order},
    )
    result.motions.append(motion)
    return result


def _choose_order(requested: str, residuals: dict[str, float], count: int, what: str,
                  result: ImportResult) -> str:
    shown = ", ".join(f"{'IsaacLab' if k == 'isaaclab' else 'MuJoCo'} order {v * 1000:.2f} mm"
                      for k, v in residuals.items())
    if requested != "auto":
        if residuals and residuals[requested] > ORDER_TOLERANCE:
            result.warnings.append(f"{what}: --joint-order {requested}: FK does not reproduce body_pos_w "
                                   f"({shown}); converted as asked")
        result.notes.append(f"joint order: {requested} (--joint-order)")
        return requested
    if count <= 1:
        result.notes.append("joint order: isaaclab (assumed: only the root body, nothing to check FK against)")
        return "isaaclab"
    fits = [k for k, v in residuals.items() if v <= ORDER_TOLERANCE]
    if not fits:
        raise SourceError(
            f"{what}: the joint order is neither IsaacLab nor MuJoCo: FK from the root and joints "
            f"misses body_pos_w by {shown} (tolerance {ORDER_TOLERANCE * 1000:g} mm). The bodies may "
            "come from another robot model or units; pass --joint-order isaaclab|mujoco to convert anyway"
        )
    if len(fits) == 2:
        result.notes.append(f"joint order: isaaclab (both orders fit: {shown}; the pose does not tell them apart)")
        return "isaaclab"
    order = fits[0]
    layout = "BeyondMimic/IsaacLab layout" if order == "isaaclab" else "mjlab layout: joints and bodies"
    result.notes.append(f"joint order: {order} (detected, {layout}; FK residual {shown})")
    return order


def write(motion: Motion, path: str | os.PathLike[str]) -> Path:
    """Write ``motion`` as a BeyondMimic npz (IsaacLab order, float64, its body columns plus a
    ``body_indexes`` array naming them)."""
    path = Path(path)
    needed = {"joint_pos": motion.joint_pos, "body_pos": motion.body_pos, "body_quat": motion.body_quat}
    absent = [k for k, v in needed.items() if v is None]
    if absent:
        raise SourceError(f"motion {motion.name!r}: beyondmimic-npz needs {', '.join(absent)}")
    if motion.num_body_quats != motion.num_bodies:
        raise SourceError(f"motion {motion.name!r}: {motion.num_bodies} body positions but "
                          f"{motion.num_body_quats} quaternions; beyondmimic-npz needs one of each per body")
    indexes = motion.body_indexes or (list(range(motion.num_bodies)) if motion.num_bodies == g1.NUM_BODIES else None)
    if indexes is None:
        raise SourceError(f"motion {motion.name!r}: no body indexes (metadata.txt) to name its body columns")
    arrays = {"fps": np.array([float(motion.fps)]), "joint_pos": motion.joint_pos,
              "body_pos_w": motion.body_pos, "body_quat_w": motion.body_quat,
              "body_indexes": np.asarray(indexes, dtype=np.int64)}
    for key, value in (("joint_vel", motion.joint_vel), ("body_lin_vel_w", motion.body_lin_vel),
                       ("body_ang_vel_w", motion.body_ang_vel)):
        if value is not None:
            arrays[key] = value
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path
