"""GMR (General Motion Retargeting) robot-motion pickle (``gmr-pkl``): one motion per file.

Layout: a dict with ``fps`` (Hz), ``root_pos`` (T, 3) world position (m, Z up), ``root_rot``
(T, 4) world orientation **x, y, z, w** (scalar last), ``dof_pos`` (T, N) joint angles (rad):
N = 29 in **MuJoCo order**; other widths (GMT's 23-joint HumanoidVerse layout: 3-joint waist,
no wrists) by evidence (`motionref.formats.evidence.decide_layout`) or ``--layout``. ``local_body_pos`` (T, L, 3) with ``link_body_list`` (root-frame link positions) are evidence of
the joint layout (FK of each reading against them); other keys are ignored. Loaded
with the restricted unpickler (no code from the file runs).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import joblib
import numpy as np

from motionref import quat
from motionref.errors import SourceError
from motionref.formats.base import PICKLE, Evidence, Format, Probe, ReadOptions
from motionref.formats.common import (
    ImportOptions,
    ImportResult,
    Origin,
    motion_from_root_joints,
    resolve_joints,
    scalar_fps,
)
from motionref.formats.evidence import LayoutHints
from motionref.io.safe_pickle import load_pickle
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.layouts import MUJOCO_29

NAME = "gmr-pkl"
EXTENSIONS = (".pkl", ".pickle")
KEYS = ("fps", "root_pos", "root_rot", "dof_pos")
DESCRIPTION = "pickle dict: fps, root_pos (m), root_rot x y z w, dof_pos 29 joints MuJoCo order (rad)"


def matches(data: Any) -> bool:
    """True when unpickled ``data`` has the GMR layout."""
    return isinstance(data, dict) and all(k in data for k in KEYS)


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         data: Any = None) -> ImportResult:
    """Read one GMR pickle into a 50 Hz `Motion` (``data``: the already unpickled content)."""
    path = Path(path)
    name = name or path.stem
    what = path.name
    if data is None:
        data = load_pickle(path, allow_unsafe=options.allow_unsafe_pickle)
    if not isinstance(data, dict):
        raise SourceError(f"{what}: expected a dict (fps, root_pos, root_rot, dof_pos), got {type(data).__name__}")
    missing = [k for k in KEYS if k not in data]
    if missing:
        raise SourceError(f"{what}: not a GMR motion: missing key(s) {', '.join(missing)}")
    result = ImportResult(NAME)
    fps, note = options.fps(scalar_fps(data["fps"], what), None, what, path, result.warnings)
    result.notes.append(note)
    result.notes.append("root_rot x y z w; units m, rad")
    root_rot = np.asarray(data["root_rot"], dtype=np.float64)
    if root_rot.ndim != 2 or root_rot.shape[1] != 4:
        raise SourceError(f"{what}: root_rot must be (T, 4) x y z w, got shape {root_rot.shape}")
    root_quat = quat.from_xyzw(root_rot)
    root_pos = np.asarray(data["root_pos"], dtype=np.float64)
    names = data.get("link_body_list")
    local = data.get("local_body_pos")
    links = tuple(str(n) for n in names) if isinstance(names, (list, tuple)) else None
    joints = resolve_joints(data["dof_pos"], f"{what}: dof_pos", options, result, LayoutHints(
        stated=MUJOCO_29, stated_by="GMR's G1 29-DoF order",
        root_pos=root_pos if root_pos.shape == (root_rot.shape[0], 3) else None,
        root_quat=quat.normalize(root_quat), body_names=links,
        body_pos_local=local if isinstance(local, np.ndarray) and local.dtype.kind == "f" else None,
        body_from="local_body_pos"))
    motion = motion_from_root_joints(
        name, fps, data["root_pos"], root_quat, joints, options, Origin(what, {"source": path.name, "source_format": NAME}))
    result.motions.append(motion)
    return result


def write(motion: Motion, path: str | os.PathLike[str]) -> Path:
    """Write ``motion`` as a GMR pickle (float64 arrays, its own frame rate)."""
    path = Path(path)
    if motion.root_pos is None or motion.root_quat is None or motion.joint_pos is None:
        raise SourceError(f"motion {motion.name!r}: gmr-pkl needs the root pose and joint_pos")
    joblib.dump({
        "fps": float(motion.fps),
        "root_pos": motion.root_pos.copy(),
        "root_rot": quat.to_xyzw(motion.root_quat).copy(),
        "dof_pos": g1.isaaclab_to_mujoco(motion.joint_pos).copy(),
    }, path)
    return path


class GmrPickle(Format):
    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'GMR, GMT (humanoid-general-motion-tracking)'
    write_extension, write_one = ".pkl", staticmethod(write)

    def sniff(self, probe: Probe) -> Evidence | None:
        if not probe.content:
            return probe.pending(PICKLE, "pickle: its content decides")
        if matches(probe.pickle()):
            return Evidence(NAME, "pickle dict with fps, root_pos, root_rot, dof_pos", probe.pickle())
        return None

    def peek(self, head: bytes) -> bool:
        return b"dof_pos" in head and b"root_rot" in head

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name, options.content)


FORMAT = GmrPickle()
