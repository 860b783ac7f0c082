"""BeyondMimic / mjlab motion ``.npz`` (``beyondmimic-npz``): one motion per file.

Arrays: ``fps`` (Hz, a number or a one-element array), ``joint_pos`` / ``joint_vel`` (T, 29)
(rad, rad/s), ``body_pos_w`` (T, B, 3) world positions (m, Z up), ``body_quat_w`` (T, B, 4) world
orientations **w, x, y, z**, ``body_lin_vel_w`` / ``body_ang_vel_w`` (T, B, 3) (m/s, rad/s);
velocities are computed when absent. Loaded with ``allow_pickle=False``.

Orders. BeyondMimic (IsaacLab, unitree_rl_lab ``csv_to_npz.py``) files hold joints in IsaacLab
order and, with B = 30, body column b = IsaacLab body b. mjlab files hold joints **and** bodies
in MuJoCo order (30 bodies, pelvis first, depth-first). ``--joint-order auto`` runs the stack's
FK from the root pose and the joints under both hypotheses and keeps the one whose residual
against ``body_pos_w`` is within 30 mm and under a fifth of the runner-up's (a G1 asset that
differs from the SONIC model by ~1 cm still reads: the note says the model differs); otherwise a
`SourceError` shows both residuals and names ``--joint-order``.

Bodies. B = 30: by the joint-order hypothesis. A ``body_names`` array: the 30 G1 links by name
(others dropped and listed). B > 30 without names (unitree_rl_lab files with two hand links after
the 30): the 30 G1 bodies are found by FK (position, and orientation to part links at one place),
the rest dropped and described (nearest G1 link and distance). Other B: ``--body-indexes`` (or a
``body_indexes`` array). The stored subset is ``--bodies`` (default: the 14
tracking bodies of a 30-body set, else every column).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motionref import quat
from motionref.errors import SourceError
from motionref.formats.base import Evidence, Format, Probe, ReadOptions
from motionref.formats.common import (
    LENGTH_UNITS,
    ImportOptions,
    ImportResult,
    load_npz,
    motion_from_bodies,
    numeric_array,
    scalar_fps,
)
from motionref.io.folder import atomic_path
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import (
    KinematicsError,
    forward_kinematics,
    motion_from_root_and_joints,
)

NAME = "beyondmimic-npz"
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
    arrays_all = arrays
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise SourceError(f"{what}: not a BeyondMimic npz: missing {', '.join(missing)} "
                          f"(keys: {', '.join(sorted(arrays))})")
    joint_width = np.shape(arrays["joint_pos"])[-1] if np.ndim(arrays["joint_pos"]) == 2 else None
    if joint_width == 7 + g1.NUM_JOINTS:
        raise SourceError(
            f"{what}: joint_pos has 36 values per frame: a whole MuJoCo qpos (root xyz, quaternion w x y z, "
            "29 joints), as holosoma writes it, not BeyondMimic's 29 joint angles; without joint_names and "
            "body_names the joint order is not stated: pass --from holosoma-npz after adding them, or "
            "convert the qpos (--from qpos with a 'qpos' array)")
    frames = {k: np.shape(arrays[k])[0] for k in ("body_pos_w", "body_quat_w") if np.ndim(arrays[k]) >= 1}
    if len(set(frames.values())) > 1:  # before any array indexes another with its frame count
        raise SourceError(f"{what}: the arrays disagree on the frame count: "
                          + ", ".join(f"{k} {n}" for k, n in frames.items()))
    result = ImportResult(NAME)
    fps, note = options.fps(scalar_fps(arrays["fps"], what) if "fps" in arrays else None, None, what, path,
                            result.warnings)
    result.notes.append(note)
    body_pos = numeric_array(arrays["body_pos_w"], f"{what}: body_pos_w", ndim=3, width=3)
    count = body_pos.shape[1]

    columns: list[int] | None = None
    keep: list[int] | None = None  # file columns used (None: all)
    if options.body_indexes is not None:
        columns = list(options.body_indexes)
        result.notes.append("body columns: --body-indexes")
    elif "body_indexes" in arrays:
        columns = [int(i) for i in np.asarray(arrays["body_indexes"]).ravel()]
        result.notes.append("body columns: the file's body_indexes")
    elif "body_names" in arrays:
        columns, keep = _columns_by_name(arrays["body_names"], count, what, result)
    elif count > g1.NUM_BODIES and options.joint_order == "auto":
        columns, keep, order_note = _columns_by_fk(arrays, what, LENGTH_UNITS[options.length_unit or "m"])
        result.notes.append(order_note)
    elif count != g1.NUM_BODIES:
        raise SourceError(
            f"{what}: body_pos_w has {count} bodies (not the G1's 30) and no body_names, so its columns "
            "cannot be identified: pass --body-indexes naming the IsaacLab body of each column, e.g. 0,4,10,..."
        )
    if columns is not None and keep is None:
        if len(columns) != count:
            raise SourceError(f"{what}: {len(columns)} body indexes for {count} body columns")
        bad = [b for b in columns if not 0 <= b < g1.NUM_BODIES]
        if bad:
            raise SourceError(f"{what}: body indexes {bad} are outside 0..{g1.NUM_BODIES - 1}")
    if keep is not None:
        arrays = {k: (np.asarray(v)[:, keep] if k in _BODY_KEYS and np.ndim(v) == 3 else v)
                  for k, v in arrays.items()}
        body_pos = body_pos[:, keep]

    scale = LENGTH_UNITS[options.length_unit or "m"]
    residuals = detect_order(arrays, columns, scale) if len(keep or range(count)) > 1 else {}
    requested = options.joint_order
    if options.layout is not None:
        by_layout = {"isaaclab-29": "isaaclab", "mujoco-29": "mujoco"}
        if options.layout not in by_layout:
            raise SourceError(f"{what}: --layout {options.layout} does not fit joint_pos (29 joints): use "
                              "isaaclab-29 or mujoco-29, or --joint-order")
        if requested not in ("auto", by_layout[options.layout]):
            raise SourceError(f"{what}: --layout {options.layout} and --joint-order {requested} disagree")
        requested = by_layout[options.layout]
    order = _choose_order(requested, residuals, len(keep or range(count)), what, result)
    if columns is None:
        columns = list(range(g1.NUM_BODIES)) if order == "isaaclab" else list(MUJOCO_BODY_COLUMNS)
    if keep is not None and "body_names" not in arrays_all:
        extra = _describe_extra(arrays_all, keep, columns, order, what, scale)
        result.notes.append(f"bodies: {extra}")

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
        default_bodies=g1.TRACKING_BODIES if len(columns) == g1.NUM_BODIES else None,
        info={"source": path.name, "source_format": NAME, "joint_order": order},
    )
    result.motions.append(motion)
    return result


ORDER_MARGIN = 0.2
"""The chosen joint order's FK residual must be at most this fraction of the runner-up's."""

MODEL_TOLERANCE = 0.03
"""m: the largest FK residual accepted as "the same robot, a slightly different G1 model" (the
unitree_rl_lab asset differs from the SONIC model by ~1 cm at the torso)."""

_BODY_KEYS = ("body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w")


def _columns_by_name(raw: np.ndarray, count: int, what: str, result: ImportResult) -> tuple[list[int], list[int]]:
    """(IsaacLab body of each kept column, kept column indexes) from a ``body_names`` array."""
    if raw.dtype.kind not in "US":
        raise SourceError(f"{what}: body_names must be strings, got dtype {raw.dtype}")
    names = [str(n) for n in np.asarray(raw).ravel()]
    if len(names) != count:
        raise SourceError(f"{what}: {len(names)} body_names for {count} body columns")
    keep = [i for i, n in enumerate(names) if n in g1.BODY_INDEX]
    columns = [g1.BODY_INDEX[names[i]] for i in keep]
    if len(set(columns)) != len(columns):
        raise SourceError(f"{what}: body_names names a G1 body twice")
    if not columns or columns[0] != 0:
        raise SourceError(f"{what}: the first G1 body in body_names is not the pelvis")
    dropped = [n for n in names if n not in g1.BODY_INDEX]
    result.notes.append(f"bodies: {len(keep)} G1 bodies by body_names"
                        + (f"; dropped {len(dropped)}: {', '.join(dropped)}" if dropped else ""))
    return columns, keep


def _columns_by_fk(arrays: dict[str, np.ndarray], what: str, scale: float) -> tuple[list[int], list[int], str]:
    """(IsaacLab body of each kept column, kept columns, note) of a file with more than 30 body
    columns and no names: FK of the joints from column 0 (the root), under each joint order, is
    matched to the columns (position, and orientation to part bodies at one place); the order
    whose 30 matched columns lie closest wins, relative to the runner-up as for 30 bodies."""
    joint_pos = numeric_array(arrays["joint_pos"], f"{what}: joint_pos", ndim=2, width=g1.NUM_JOINTS)
    body_pos = numeric_array(arrays["body_pos_w"], f"{what}: body_pos_w", ndim=3, width=3) * scale
    body_quat = quat.normalize(numeric_array(arrays["body_quat_w"], f"{what}: body_quat_w", ndim=3, width=4))
    frames = joint_pos.shape[0]
    pick = np.unique(np.linspace(0, frames - 1, min(frames, _CHECK_FRAMES)).round().astype(int))
    best: dict[str, tuple[float, list[int]]] = {}
    for order in ("isaaclab", "mujoco"):
        joints = joint_pos[pick] if order == "isaaclab" else g1.mujoco_to_isaaclab(joint_pos[pick])
        try:
            fk_pos, fk_quat = forward_kinematics(body_pos[pick, 0], body_quat[pick, 0], joints)
        except KinematicsError as exc:
            raise SourceError(f"{what}: {exc}") from exc
        dist = np.linalg.norm(body_pos[pick][:, :, None] - fk_pos[:, None], axis=-1)  # (F, B, 30)
        dot = np.abs(np.einsum("fbk,fck->fbc", body_quat[pick], fk_quat)).clip(0.0, 1.0)
        cost = dist.mean(axis=0) + 0.05 * (2.0 * np.arccos(dot)).mean(axis=0)  # (B, 30)
        owner = [-1] * g1.NUM_BODIES
        used: set[int] = set()
        for flat in np.argsort(cost, axis=None):
            column, body = divmod(int(flat), g1.NUM_BODIES)
            if owner[body] < 0 and column not in used:
                owner[body] = column
                used.add(column)
        residual = float(max(dist[:, owner[b], b].max() for b in range(g1.NUM_BODIES)))
        if owner[0] != 0:
            residual = float("inf")
        best[order] = (residual, owner)
    ranked = sorted(best.items(), key=lambda kv: kv[1][0])
    (order, (residual, owner)), (other, (runner, _)) = ranked[0], ranked[1]
    if not (residual <= MODEL_TOLERANCE and residual <= ORDER_MARGIN * runner):
        raise SourceError(
            f"{what}: body_pos_w has {body_pos.shape[1]} bodies and no body_names, and FK does not find the "
            f"30 G1 bodies among them (best: {order} joint order, worst matched body {residual * 1000:.0f} mm; "
            f"{other} order {runner * 1000:.0f} mm): pass --body-indexes (the IsaacLab body of each column) "
            "and --joint-order")
    keep = sorted(owner)
    columns = [owner.index(c) for c in keep]
    note = (f"body columns by FK ({body_pos.shape[1]} columns, no body_names): the 30 G1 bodies lie within "
            f"{residual * 1000:.1f} mm of FK with the {order} joint order, vs {runner * 1000:.0f} mm with the {other} order")
    return columns, keep, note


def _describe_extra(arrays: dict[str, np.ndarray], keep: list[int], columns: list[int], order: str,
                    what: str, scale: float) -> str:
    """What the columns beyond the G1's 30 are (nearest FK body and distance), for the note."""
    body_pos = numeric_array(arrays["body_pos_w"], f"{what}: body_pos_w", ndim=3, width=3) * scale
    body_quat = numeric_array(arrays["body_quat_w"], f"{what}: body_quat_w", ndim=3, width=4)
    joints = numeric_array(arrays["joint_pos"], f"{what}: joint_pos", ndim=2, width=g1.NUM_JOINTS)
    if order == "mujoco":
        joints = g1.mujoco_to_isaaclab(joints)
    frames = joints.shape[0]
    pick = np.unique(np.linspace(0, frames - 1, min(frames, 32)).round().astype(int))
    fk, _ = forward_kinematics(body_pos[pick, 0], quat.normalize(body_quat[pick, 0]), joints[pick])
    parts = []
    for c in range(body_pos.shape[1]):
        if c in keep:
            continue
        dist = np.linalg.norm(body_pos[pick, c][:, None] - fk, axis=-1).mean(axis=0)
        nearest = int(np.argmin(dist))
        parts.append(f"{c} ({dist[nearest] * 1000:.0f} mm from {g1.BODY_NAMES[nearest]})")
    return f"dropped the extra column(s) {', '.join(parts)}: not G1 29-DoF bodies"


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
    if len(fits) == 2:
        result.notes.append(f"joint order: isaaclab (both orders fit: {shown}; the pose does not tell them apart)")
        return "isaaclab"
    ranked = sorted(residuals.items(), key=lambda kv: kv[1])
    (order, best), (other, runner) = ranked[0], ranked[1]
    names = {"isaaclab": "IsaacLab", "mujoco": "MuJoCo"}
    if best > MODEL_TOLERANCE or best > ORDER_MARGIN * runner:
        raise SourceError(
            f"{what}: cannot tell the joint order: FK on the SONIC G1 misses body_pos_w by {shown} "
            f"(a clear answer needs one order within {MODEL_TOLERANCE * 1000:g} mm and under "
            f"{ORDER_MARGIN:.0%} of the other). The bodies may come from another robot, other units or "
            "other columns: pass --joint-order isaaclab|mujoco (and --body-indexes) to convert anyway"
        )
    layout = "BeyondMimic/IsaacLab layout" if order == "isaaclab" else "mjlab layout: joints and bodies"
    versus = f"vs {runner * 1000:.0f} mm as {names[other]} order"
    if best <= ORDER_TOLERANCE:
        how = f"FK reproduces body_pos_w within {best * 1000:.2f} mm {versus}"
    else:
        how = (f"FK on the SONIC model misses body_pos_w by {best * 1000:.1f} mm {versus}: the file's G1 "
               "model differs slightly from the SONIC one (its bodies are kept as stored)")
    result.notes.append(f"joint order {order} ({layout}): {how}")
    return order


def write(motion: Motion, path: str | os.PathLike[str]) -> Path:
    """Write ``motion`` as the npz BeyondMimic's ``MotionLoader`` (and mjlab's) loads: ``fps``,
    ``joint_pos`` / ``joint_vel`` (T, 29) IsaacLab order, and ``body_pos_w`` / ``body_quat_w`` /
    ``body_lin_vel_w`` / ``body_ang_vel_w`` for **all 30** IsaacLab bodies (the loader indexes
    them by the robot's body order), computed by FK from the root pose and joints (float64)."""
    path = Path(path)
    root_pos, root_quat = motion.root_pos, motion.root_quat
    if motion.joint_pos is None or root_pos is None or root_quat is None:
        raise SourceError(f"motion {motion.name!r}: beyondmimic-npz needs joint_pos and the root pose")
    try:
        full = motion_from_root_and_joints(motion.name, root_pos, root_quat, motion.joint_pos, motion.fps,
                                           list(range(g1.NUM_BODIES)))
    except KinematicsError as exc:
        raise SourceError(f"motion {motion.name!r}: {exc}") from exc
    joint_vel = motion.joint_vel if motion.joint_vel is not None else full.joint_vel
    arrays = {"fps": np.array([float(motion.fps)]), "joint_pos": motion.joint_pos, "joint_vel": joint_vel,
              "body_pos_w": full.body_pos, "body_quat_w": full.body_quat,
              "body_lin_vel_w": full.body_lin_vel, "body_ang_vel_w": full.body_ang_vel}
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **{k: v for k, v in arrays.items() if v is not None})
    return path


class BeyondMimicNpz(Format):
    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'BeyondMimic, mjlab, unitree_rl_lab `csv_to_npz.py`'
    write_extension, write_one = ".npz", staticmethod(write)

    def sniff(self, probe: Probe) -> Evidence | None:
        if all(k in probe.npz_keys() for k in REQUIRED):
            return Evidence(NAME, "npz with joint_pos, body_pos_w, body_quat_w")
        return None

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name, options.content)


FORMAT = BeyondMimicNpz()
