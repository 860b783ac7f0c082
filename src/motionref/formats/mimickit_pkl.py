"""MimicKit motion pickle (``mimickit-pkl``): one motion per file.

Layout (MimicKit ``motion_lib`` / uni_robojudo ``mimickit_runtime/motion_lib.py``): a dict
``{"loop_mode": int, "fps": number, "frames": (T, 6 + N) rows}``; each row is the root position
x, y, z (m, world, Z up), the root rotation as an **exponential map** (rotation vector: axis
times angle, rad, world frame), then the N joint angles (rad) — for the G1, 29 in **MuJoCo
order**. Loaded with the restricted unpickler (no code from the file runs).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from motionref import quat
from motionref.errors import SourceError
from motionref.formats.base import PICKLE, Evidence, Format, Probe, ReadOptions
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
from motionref.io.safe_pickle import load_pickle
from motionref.robot.layouts import MUJOCO_29

NAME = "mimickit-pkl"
EXTENSIONS = (".pkl", ".pickle")
KEYS = ("fps", "frames")
DESCRIPTION = ("MimicKit pickle {loop_mode, fps, frames}: rows root xyz (m), root rotation exp map (rad), "
               "29 joints MuJoCo order (rad)")


def matches(data: Any) -> bool:
    """True when unpickled ``data`` has the MimicKit layout (``frames`` rows and ``fps``)."""
    return isinstance(data, dict) and all(k in data for k in KEYS) and "root_pos" not in data


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         data: Any = None) -> ImportResult:
    """Read one MimicKit pickle into a 50 Hz `Motion` (``data``: the already unpickled content)."""
    path = Path(path)
    name = name or path.stem
    what = path.name
    if data is None:
        data = load_pickle(path, allow_unsafe=options.allow_unsafe_pickle)
    if not matches(data):
        keys = ", ".join(map(str, list(data)[:12])) if isinstance(data, dict) else type(data).__name__
        raise SourceError(f"{what}: not a MimicKit motion (needs fps and frames; has {keys})")
    frames = numeric_array(data["frames"], f"{what}: frames", ndim=2)
    if frames.shape[1] < 7:
        raise SourceError(f"{what}: frames rows have {frames.shape[1]} values; MimicKit G1 rows are 35 "
                          "(root xyz, exp-map rotation, 29 joints)")
    result = ImportResult(NAME)
    fps, note = options.fps(scalar_fps(data["fps"], what), None, what, path, result.warnings)
    result.notes.append(note)
    result.notes.append("root rotation: exponential map (axis x angle, rad); units m, rad")
    root_quat = quat.from_rotvec(frames[:, 3:6])
    joints = resolve_joints(frames[:, 6:], f"{what}: frames joints", options, result,
                            LayoutHints(stated=MUJOCO_29, stated_by="MimicKit G1 rows are MuJoCo order",
                                        root_pos=frames[:, 0:3], root_quat=root_quat))
    info = {"source": path.name, "source_format": NAME}
    if "loop_mode" in data:
        info["loop_mode"] = str(data["loop_mode"])
    motion = motion_from_root_joints(name, fps, frames[:, 0:3], root_quat, joints, options, Origin(what, info))
    result.motions.append(motion)
    return result


class MimicKitPickle(Format):
    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'MimicKit (e.g. uni_robojudo)'

    def sniff(self, probe: Probe) -> Evidence | None:
        if not probe.content:
            return probe.pending(PICKLE, "pickle: its content decides")
        if matches(probe.pickle()):
            return Evidence(NAME, "pickle dict with fps and frames rows (MimicKit)", probe.pickle())
        return None

    def peek(self, head: bytes) -> bool:
        return b"frames" in head and b"loop_mode" in head

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name, options.content)


FORMAT = MimicKitPickle()
