"""MuJoCo ``qpos`` trajectories (``qpos``): one motion per file.

Layout of a row (36 values): root position x, y, z (m, world, Z up), root quaternion **w, x, y,
z** (MuJoCo's free joint), then the 29 joint angles (rad) in **MuJoCo order** — exactly
``MjData.qpos`` of the G1 model.

- ``.npz``: arrays ``qpos`` (T, 36) and ``fps`` (Hz, a number or a one-element array).
- ``.csv``: a header line, then one row per frame; no frame rate in the file (50 fps unless
  ``--input-fps``). When the 29 joint headers are G1 joint names, columns map by name.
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
    Origin,
    canonical_joint_name,
    format_csv,
    joints_to_isaaclab,
    load_npz,
    motion_from_root_joints,
    numeric_array,
    read_csv_numbers,
    resolve_joints,
    scalar_fps,
)
from motionref.formats.evidence import LayoutHints
from motionref.io.folder import atomic_path, save_motion, write_file_atomically
from motionref.motion import (
    FPS,
    Motion,
)
from motionref.robot import g1
from motionref.robot.layouts import MUJOCO_29

NAME = "qpos"
EXTENSIONS = (".npz", ".csv")
WIDTH = 7 + g1.NUM_JOINTS
DESCRIPTION = "MuJoCo qpos rows: root xyz (m), root quat w x y z, 29 joints MuJoCo order (rad)"
CSV_HEADER = ["root_x", "root_y", "root_z", "root_qw", "root_qx", "root_qy", "root_qz",
              *g1.MJCF_JOINT_NAMES_MUJOCO]


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         arrays: dict[str, np.ndarray] | None = None) -> ImportResult:
    """Read one qpos file (``.npz`` or ``.csv``) into a 50 Hz `Motion`."""
    path = Path(path)
    name = name or path.stem
    what = path.name
    result = ImportResult(NAME)
    names = options.joint_names
    if path.suffix.lower() == ".csv":
        header, qpos = read_csv_numbers(path, header=True, what=what)
        fps, note = options.fps(None, FPS, what, path, result.warnings)
        assert header is not None
        if names is None and len(header) == WIDTH:
            canonical = [canonical_joint_name(h) for h in header[7:]]
            if sorted(canonical) == sorted(g1.JOINT_NAMES_MUJOCO):
                names = tuple(canonical)
                if canonical != list(g1.JOINT_NAMES_MUJOCO):
                    result.notes.append("joint columns mapped by their header names")
    else:
        arrays = load_npz(path) if arrays is None else arrays
        if "qpos" not in arrays:
            raise SourceError(f"{what}: no 'qpos' array (keys: {', '.join(sorted(arrays))})")
        qpos = numeric_array(arrays["qpos"], f"{what}: qpos", ndim=2)
        fps, note = options.fps(scalar_fps(arrays["fps"], what) if "fps" in arrays else None, None, what, path,
                                result.warnings)
    result.notes.append(note)
    result.notes.append("joints: MuJoCo order; root quaternion w x y z; units m, rad")
    if qpos.shape[1] < 8:
        raise SourceError(f"{what}: qpos rows have {qpos.shape[1]} values; expected 36 (7 root + 29 joints)")
    if names is not None:
        joints = joints_to_isaaclab(qpos[:, 7:], f"{what}: qpos joints", names=names, warnings=result.warnings)
    else:
        joints = resolve_joints(qpos[:, 7:], f"{what}: qpos joints", options, result, LayoutHints(
            stated=MUJOCO_29, stated_by="qpos[7:] of the G1 MJCF", root_pos=qpos[:, 0:3],
            root_quat=quat.normalize(qpos[:, 3:7])))
    motion = motion_from_root_joints(name, fps, qpos[:, 0:3], qpos[:, 3:7], joints, options, Origin(what, {"source": path.name, "source_format": NAME}))
    result.motions.append(motion)
    return result


def qpos_of(motion: Motion) -> np.ndarray:
    """(T, 36) qpos rows of ``motion`` (root pose from body column group 0)."""
    if motion.root_pos is None or motion.root_quat is None or motion.joint_pos is None:
        raise SourceError(f"motion {motion.name!r}: qpos needs the root pose and joint_pos")
    return np.concatenate([motion.root_pos, motion.root_quat, g1.isaaclab_to_mujoco(motion.joint_pos)], axis=1)


def write(motion: Motion, path: str | os.PathLike[str]) -> Path:
    """Write ``motion`` as qpos: ``.npz`` (qpos, fps) or, for a ``.csv`` path, a CSV with header."""
    path = Path(path)
    rows = qpos_of(motion)
    if path.suffix.lower() == ".csv":
        write_file_atomically(path, format_csv(CSV_HEADER, rows))
    else:
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, qpos=rows, fps=np.array([float(motion.fps)]))
    return path


def record_log(log: Path, out: Path, options: ImportOptions, precision: int = 6, force: bool = False) -> ImportResult:
    """``motionref record``: a MuJoCo qpos log -> the 50 Hz motion folder ``out`` (named after it),
    written atomically; the result holds the motion and the notes on how it was read."""
    result = read(log, options, name=out.name)
    save_motion(result.motions[0], out, precision, force=force)
    return result


class Qpos(Format):
    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'MuJoCo recordings (`motionref record`)'
    write_extension, write_one = ".npz", staticmethod(write)

    def sniff(self, probe: Probe) -> Evidence | None:
        if probe.suffix == ".npz":
            return Evidence(NAME, "npz with a 'qpos' array") if "qpos" in probe.npz_keys() else None
        cells = probe.first_cells()
        if probe.first_line().strip() and not probe.first_line_numeric() and len(cells) == WIDTH:
            return Evidence(NAME, f"CSV with a header of {len(cells)} columns (qpos rows)")
        return None

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name)


FORMAT = Qpos()
