"""ProtoMotions ``.motion`` file (``protomotions-motion``): one motion per file.

A ``torch.save`` zip archive (read without torch by `motionref.io.torch_zip`) holding a dict:
``fps``, ``dof_pos`` (T, 29) joint angles (rad) in the G1 MJCF (**MuJoCo**) order, ``dof_vel``,
``rigid_body_pos`` (T, B, 3) world positions (m, Z up) and ``rigid_body_rot`` (T, B, 4) world
orientations, **x, y, z, w** (ProtoMotions' common simulator state), of the MJCF bodies in its
order, pelvis first (B = 33 for its G1: the 30 bodies plus a head and two hand links),
``rigid_body_vel`` / ``rigid_body_ang_vel`` / ``rigid_body_contacts``. Objects of ProtoMotions
itself (e.g. a ``StateConversion`` enum) are kept as labels, never imported.

The root pose is body 0. The quaternion order and the joint order are checked by forward
kinematics: FK of the joints from the root must land on the file's other bodies. The motion is
rebuilt from the root and joints on the SONIC model (ProtoMotions' converter shifts clips 4 cm
above the floor; the heights are kept as stored).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from motionref import quat
from motionref.errors import SourceError
from motionref.formats.base import Evidence, Format, Probe, ReadOptions
from motionref.formats.common import (
    ImportOptions,
    ImportResult,
    Origin,
    motion_from_root_joints,
    numeric_array,
    resolve_joints,
    scalar_fps,
)
from motionref.formats.evidence import LayoutHints
from motionref.io.torch_zip import PickledLabel, is_torch_zip, load_torch_zip
from motionref.robot import g1
from motionref.robot.kinematics import forward_kinematics
from motionref.robot.layouts import ISAACLAB_29, MUJOCO_29, JointLayout

NAME = "protomotions-motion"
EXTENSIONS = (".motion", ".pt")
KEYS = ("dof_pos", "rigid_body_pos", "rigid_body_rot")
DESCRIPTION = ("torch.save zip {fps, dof_pos MuJoCo order, rigid_body_pos, rigid_body_rot x y z w, ...}; "
               "read without torch")

MATCH_DISTANCE = 0.005
"""m: a file body within this of an FK body counts as reproduced."""


def matches(data: Any) -> bool:
    return isinstance(data, dict) and all(k in data for k in KEYS)


def _matched(root_pos: np.ndarray, root_quat: np.ndarray, joints_il: np.ndarray, bodies: np.ndarray) -> int:
    """How many of the file's body columns (besides the root) lie within `MATCH_DISTANCE` of an FK body."""
    fk, _ = forward_kinematics(root_pos, quat.normalize(root_quat), joints_il)
    dist = np.linalg.norm(bodies[:, 1:, None] - fk[:, None], axis=-1).max(axis=0)  # (B-1, 30) worst frame
    return int((dist.min(axis=1) <= MATCH_DISTANCE).sum())


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         data: Any = None) -> ImportResult:
    """Read one ProtoMotions ``.motion`` file into a 50 Hz `Motion` (see the module doc)."""
    path = Path(path)
    name = name or path.stem
    what = path.name
    if data is None:
        data = load_torch_zip(path)
    if not matches(data):
        keys = ", ".join(map(str, list(data)[:12])) if isinstance(data, dict) else type(data).__name__
        raise SourceError(f"{what}: not a ProtoMotions motion (needs {', '.join(KEYS)}; has {keys})")
    result = ImportResult(NAME)
    from_file = scalar_fps(data["fps"], what) if "fps" in data else None
    fps, note = options.fps(from_file, None, what, path, result.warnings)
    result.notes.append(note)
    dof = numeric_array(data["dof_pos"], f"{what}: dof_pos", ndim=2)
    pos = numeric_array(data["rigid_body_pos"], f"{what}: rigid_body_pos", ndim=3, width=3)
    rot = numeric_array(data["rigid_body_rot"], f"{what}: rigid_body_rot", ndim=3, width=4)
    if not (dof.shape[0] == pos.shape[0] == rot.shape[0]) or pos.shape[1] != rot.shape[1]:
        raise SourceError(f"{what}: dof_pos {dof.shape}, rigid_body_pos {pos.shape}, rigid_body_rot "
                          f"{rot.shape} do not agree on frames and bodies")
    if not (np.all(np.isfinite(pos[:, 0])) and np.all(np.isfinite(rot[:, 0])) and np.all(np.isfinite(dof))):
        raise SourceError(f"{what}: NaN or infinite values in the root pose or dof_pos")
    root_pos = pos[:, 0]
    stated = MUJOCO_29
    if dof.shape[1] == g1.NUM_JOINTS and pos.shape[1] > 1 and options.joint_names is None:
        pick = np.unique(np.linspace(0, dof.shape[0] - 1, min(dof.shape[0], 32)).round().astype(int))
        scores: dict[tuple[str, str], int] = {}
        layouts: dict[str, JointLayout] = {"mujoco-29": MUJOCO_29, "isaaclab-29": ISAACLAB_29}
        for order in ("xyzw", "wxyz"):
            q = quat.from_xyzw(rot[pick, 0]) if order == "xyzw" else rot[pick, 0]
            for lname, layout in layouts.items():
                scores[(order, lname)] = _matched(root_pos[pick], q, layout.to_isaaclab(dof[pick]), pos[pick])
        ranked = sorted(scores.items(), key=lambda kv: -kv[1])
        (best, top), (second, runner) = ranked[0], ranked[1]
        others = pos.shape[1] - 1
        if top < min(others, 10) or runner * 2 > top:
            raise SourceError(
                f"{what}: FK of dof_pos does not land on rigid_body_pos under any reading (best: quaternion "
                f"{' '.join(best[0])}, joints {best[1]}: {top} of {others} bodies within "
                f"{MATCH_DISTANCE * 1000:g} mm; next {runner}); the file is not a G1 ProtoMotions motion")
        order, lname = best
        stated = layouts[lname]
        result.notes.append(
            f"rigid_body_rot {' '.join(order)}, dof_pos {lname}: FK from the root puts {top} of {others} "
            f"bodies within {MATCH_DISTANCE * 1000:g} mm of rigid_body_pos vs {runner} with quaternion "
            f"{' '.join(second[0])} / joints {second[1]}")
    else:
        order = "xyzw"
        result.notes.append("rigid_body_rot x y z w (ProtoMotions' common state; no bodies to check FK against)")
    root_quat = quat.from_xyzw(rot[:, 0]) if order == "xyzw" else rot[:, 0]
    joints = resolve_joints(dof, f"{what}: dof_pos", options, result,
                            LayoutHints(stated=stated, stated_by="checked by FK",
                                        root_pos=root_pos, root_quat=quat.normalize(root_quat)))
    labels = {str(k): str(v) for k, v in data.items() if isinstance(v, PickledLabel)}
    info = {"source": path.name, "source_format": NAME}
    for key, label in labels.items():
        result.notes.append(f"{key}: {label} (a ProtoMotions label, not imported)")
        info[key] = label
    motion = motion_from_root_joints(name, fps, root_pos, root_quat, joints, options, Origin(what, info))
    result.motions.append(motion)
    return result


class ProtoMotionsMotion(Format):
    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'NVlabs/ProtoMotions `.motion`'

    def sniff(self, probe: Probe) -> Evidence | None:
        if not is_torch_zip(probe.path):
            raise SourceError(f"{probe.path.name}: not a torch.save zip archive (no data.pkl inside); pass --from")
        return Evidence(NAME, "torch.save zip archive (ProtoMotions motion)",
                        load_torch_zip(probe.path) if probe.content else None)

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name, options.content)


FORMAT = ProtoMotionsMotion()
