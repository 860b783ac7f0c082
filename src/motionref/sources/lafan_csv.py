"""LAFAN1-style retargeted G1 CSV (``lafan-csv``): one headerless CSV per motion.

Row layout (36 columns, one row per frame, default 30 fps): root position x, y, z (m, world,
Z up), root quaternion **x, y, z, w** (scalar last), then the 29 joint angles (rad) in **MuJoCo
order**. A folder of such files is a dataset (one motion per file, named after it).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motionref import quat
from motionref.motion import Motion
from motionref.robot import g1
from motionref.sources.common import (
    ImportOptions,
    ImportResult,
    SourceError,
    format_csv,
    joints_to_isaaclab,
    motion_from_root_joints,
    read_csv_numbers,
)

FORMAT = "lafan-csv"
EXTENSIONS = (".csv",)
DEFAULT_FPS = 30.0
COLUMNS = 7 + g1.NUM_JOINTS
DESCRIPTION = ("headerless CSV: root xyz (m), root quat x y z w, 29 joints MuJoCo order (rad); "
               f"{DEFAULT_FPS:g} fps unless --input-fps")


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None) -> ImportResult:
    """Read one LAFAN-style CSV into a 50 Hz `Motion` (see the module doc for the layout)."""
    path = Path(path)
    name = name or path.stem
    what = f"{path.name}"
    _, values = read_csv_numbers(path, header=False, what=what)
    result = ImportResult(FORMAT)
    if values.shape[1] < 8:
        raise SourceError(
            f"{what}: {values.shape[1]} columns per row; lafan-csv rows are 36 (root xyz, quat x y z w, "
            "29 joints in MuJoCo order)"
        )
    fps, note = options.fps(None, DEFAULT_FPS, what)
    result.notes.append(note)
    result.notes.append("joints: MuJoCo order; root quaternion x y z w; units m, rad")
    joints = joints_to_isaaclab(values[:, 7:], what, names=options.joint_names, warnings=result.warnings)
    motion = motion_from_root_joints(
        name, fps, values[:, 0:3], quat.from_xyzw(values[:, 3:7]), joints, options, what=what,
        info={"source": path.name, "source_format": FORMAT},
    )
    result.motions.append(motion)
    return result


def write(motion: Motion, path: str | os.PathLike[str]) -> Path:
    """Write ``motion``'s root pose and joints as a LAFAN-style CSV at its own frame rate."""
    path = Path(path)
    root_pos, root_quat = motion.root_pos, motion.root_quat
    if root_pos is None or root_quat is None or motion.joint_pos is None:
        raise SourceError(f"motion {motion.name!r}: lafan-csv needs the root pose and joint_pos")
    rows = np.concatenate([root_pos, quat.to_xyzw(root_quat), g1.isaaclab_to_mujoco(motion.joint_pos)], axis=1)
    path.write_bytes(format_csv(None, rows))
    return path
