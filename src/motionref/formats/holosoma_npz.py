"""holosoma whole-body-tracking npz (``holosoma-npz``): one motion per file.

Written by amazon-far/holosoma ``convert_data_format_mj.py`` from a MuJoCo rollout: ``fps``
(Hz), ``joint_pos`` (T, 36) — the **whole MuJoCo qpos**: root x y z (m, world, Z up), root
quaternion **w x y z**, then the 29 joints (rad) in the order of ``joint_names`` (the MJCF
order) —, ``joint_vel`` (T, 35) the qvel, ``body_pos_w`` / ``body_quat_w`` (w x y z) /
``body_lin_vel_w`` / ``body_ang_vel_w`` (T, B, ·) of every MuJoCo body named in ``body_names``
(``world`` first; 51 for its G1, whose extra links — contour, ankle spheres, hands — are
dropped). Files of a carried object (``has_dynamic_object``) keep the robot's qpos in
``joint_pos`` (the object's 7 values cut off), add ``object_*`` arrays and the object's body
(52 bodies): a robot reference carries no objects, so they are reported and dropped.

The 30 G1 bodies are taken by name from ``body_names`` (IsaacLab body order); the joints by
``joint_names``. Velocities are computed from the 50 Hz poses the stack's way: the file's body
velocities are MuJoCo ``mj_objectVelocity`` COM velocities, not those of the link origins the
format holds. Loaded with ``allow_pickle=False``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motionref import quat
from motionref.errors import SourceError
from motionref.formats.base import Evidence, Format, Probe, ReadOptions
from motionref.formats.common import (
    ImportOptions,
    ImportResult,
    joints_to_isaaclab,
    load_npz,
    motion_from_bodies,
    numeric_array,
    scalar_fps,
)
from motionref.io.limits import check_npz
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import forward_kinematics

NAME = "holosoma-npz"
EXTENSIONS = (".npz",)
REQUIRED = ("joint_pos", "joint_names", "body_names", "body_pos_w", "body_quat_w")
DESCRIPTION = ("holosoma npz: joint_pos = MuJoCo qpos (root xyz, quat w x y z, joints by joint_names), "
               "bodies by body_names (world first), fps")


def qpos_wide(joint_pos: np.ndarray, joint_names: np.ndarray) -> bool:
    """True when ``joint_pos`` rows are a whole qpos (7 root values + one per joint name)."""
    return joint_pos.ndim == 2 and joint_names.ndim == 1 and joint_pos.shape[1] == 7 + joint_names.shape[0]


def matches(arrays: dict[str, np.ndarray]) -> bool:
    """True for an npz with holosoma's keys: qpos-wide ``joint_pos`` plus joint and body names."""
    return all(k in arrays for k in REQUIRED) and qpos_wide(arrays["joint_pos"], arrays["joint_names"])


def _names(array: np.ndarray, what: str) -> list[str]:
    if array.dtype.kind not in "US":
        raise SourceError(f"{what} must be strings, got dtype {array.dtype}")
    return [str(n.decode() if isinstance(n, bytes) else n) for n in array.ravel()]


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         arrays: dict[str, np.ndarray] | None = None) -> ImportResult:
    """Read one holosoma npz into a 50 Hz `Motion` (see the module doc)."""
    path = Path(path)
    name = name or path.stem
    what = path.name
    arrays = load_npz(path) if arrays is None else arrays
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise SourceError(f"{what}: not a holosoma npz: missing {', '.join(missing)} (keys: {', '.join(sorted(arrays))})")
    result = ImportResult(NAME)
    fps, note = options.fps(scalar_fps(arrays["fps"], what) if "fps" in arrays else None, None, what, path,
                            result.warnings)
    result.notes.append(note)
    joint_names = _names(arrays["joint_names"], f"{what}: joint_names")
    body_names = _names(arrays["body_names"], f"{what}: body_names")
    qpos = numeric_array(arrays["joint_pos"], f"{what}: joint_pos", ndim=2)
    if qpos.shape[1] != 7 + len(joint_names):
        raise SourceError(f"{what}: joint_pos has {qpos.shape[1]} columns; a qpos of {len(joint_names)} "
                          f"joints has {7 + len(joint_names)}")
    body_pos = numeric_array(arrays["body_pos_w"], f"{what}: body_pos_w", ndim=3, width=3)
    if body_pos.shape[1] != len(body_names):
        raise SourceError(f"{what}: {body_pos.shape[1]} body columns but {len(body_names)} body_names")
    if options.layout is not None:
        result.warnings.append(f"{what}: --layout {options.layout} ignored: the file names its joints "
                               "(joint_names); --joint-names overrides them")
    names = options.joint_names or tuple(joint_names)
    joints = joints_to_isaaclab(qpos[:, 7:], f"{what}: joint_pos joints", names=names, warnings=result.warnings)
    result.notes.append("joints: by joint_names (qpos[7:]); root quaternion w x y z (MuJoCo qpos); units m, rad")
    result.notes.append("velocities: computed from the 50 Hz poses the stack's way (holosoma's body "
                        "velocities are MuJoCo COM velocities, not those of the link origins)")

    where = {n: i for i, n in enumerate(body_names)}
    absent = [b for b in g1.BODY_NAMES if b not in where]
    if absent:
        raise SourceError(f"{what}: body_names lacks G1 bodies {', '.join(absent[:6])}; the file's bodies "
                          "cannot be matched to the G1's")
    take = [where[b] for b in g1.BODY_NAMES]
    dropped = [n for n in body_names if n not in set(g1.BODY_NAMES)]
    result.notes.append(f"bodies: the 30 G1 bodies by body_names; dropped {len(dropped)}: {', '.join(dropped)}")
    objects = sorted(k for k in arrays if k.startswith("object"))
    if objects:
        result.notes.append(f"object arrays dropped (a robot reference carries no objects): {', '.join(objects)}")

    root_pos = qpos[:, 0:3]
    root_quat = quat.normalize(qpos[:, 3:7])
    pelvis = where[g1.ROOT_BODY_NAME]
    gap = float(np.max(np.linalg.norm(body_pos[:, pelvis] - root_pos, axis=-1)))
    if gap > 1e-3:
        raise SourceError(f"{what}: the qpos root is {gap * 1000:.1f} mm from the pelvis body: joint_pos is "
                          "not the MuJoCo qpos this format holds")
    pick = np.unique(np.linspace(0, qpos.shape[0] - 1, min(qpos.shape[0], 32)).round().astype(int))
    fk, _ = forward_kinematics(root_pos[pick], root_quat[pick], joints[pick])
    residual = float(np.max(np.linalg.norm(fk - body_pos[pick][:, take], axis=-1)))
    result.notes.append(f"FK on the SONIC model reproduces the file's bodies within {residual * 1000:.1f} mm")

    motion: Motion = motion_from_bodies(
        name, fps,
        {"joint_pos": joints, "joint_vel": None, "body_pos": body_pos[:, take],
         "body_quat": np.asarray(arrays["body_quat_w"])[:, take]},
        list(range(g1.NUM_BODIES)), options, what=what, default_bodies=g1.TRACKING_BODIES,
        info={"source": path.name, "source_format": NAME},
    )
    result.motions.append(motion)
    return result


def _qpos_shaped(path: Path) -> bool:
    """True when the npz's joint_pos is a qpos for its joint_names (holosoma), reading only those two."""
    try:
        check_npz(path)
        with np.load(path, allow_pickle=False) as archive:
            return qpos_wide(archive["joint_pos"], archive["joint_names"])
    except Exception:  # noqa: BLE001 - unreadable: the importer reports it
        return False


class HolosomaNpz(Format):
    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'amazon-far/holosoma `convert_data_format_mj.py`'

    def sniff(self, probe: Probe) -> Evidence | None:
        if all(k in probe.npz_keys() for k in REQUIRED) and _qpos_shaped(probe.path):
            return Evidence(NAME, "npz with joint_pos, joint_names, body_names, body_pos_w "
                                  "(holosoma: joint_pos is the MuJoCo qpos)")
        return None

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name, options.content)


FORMAT = HolosomaNpz()
