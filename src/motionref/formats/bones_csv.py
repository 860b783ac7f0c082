"""BONES-style motion-capture CSV (``bones-csv``): one motion per file, a file or a folder tree.

Header (detected by it): ``Frame, root_translateX, root_translateY, root_translateZ,
root_rotateX, root_rotateY, root_rotateZ``, then 29 ``<joint>_joint_dof`` columns (MuJoCo order;
mapped by name). Units: positions in **centimetres**, angles in **degrees**. The root rotation
is the extrinsic x-y-z Euler rotation ``scipy.spatial.transform.Rotation.from_euler("xyz",
angles, degrees=True)``, i.e. ``R = Rz(rz) Ry(ry) Rx(rx)``. Typically 120 fps (the default);
clips are resampled to 50 Hz by interpolation.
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
    joints_to_isaaclab,
    motion_from_root_joints,
    read_csv_numbers,
)
from motionref.io.folder import write_file_atomically
from motionref.motion import Motion
from motionref.robot import g1

NAME = "bones-csv"
EXTENSIONS = (".csv",)
DEFAULT_FPS = 120.0
ROOT_COLUMNS = ("Frame", "root_translateX", "root_translateY", "root_translateZ",
                "root_rotateX", "root_rotateY", "root_rotateZ")
JOINT_COLUMNS = tuple(f"{n}_joint_dof" for n in g1.JOINT_NAMES_MUJOCO)
DESCRIPTION = ("CSV with header Frame, root_translateX..Z (cm), root_rotateX..Z (deg, extrinsic xyz), "
               f"29 <joint>_joint_dof (deg, MuJoCo order); {DEFAULT_FPS:g} fps unless --input-fps")


def header_matches(cells: list[str]) -> bool:
    """True when a CSV header starts with the BONES root columns."""
    return [c.strip() for c in cells[: len(ROOT_COLUMNS)]] == list(ROOT_COLUMNS)


def euler_xyz_to_quat(angles_rad: np.ndarray) -> np.ndarray:
    """(T, 3) extrinsic x-y-z Euler angles (rad) -> (T, 4) quaternions (w, x, y, z).

    Extrinsic xyz = rotate about the fixed X, then fixed Y, then fixed Z: ``q = qz * qy * qx``
    (SciPy's lower-case ``"xyz"``).
    """
    angles_rad = np.asarray(angles_rad, dtype=np.float64)
    ex, ey, ez = np.eye(3)
    qx = quat.from_axis_angle(ex, angles_rad[..., 0])
    qy = quat.from_axis_angle(ey, angles_rad[..., 1])
    qz = quat.from_axis_angle(ez, angles_rad[..., 2])
    return quat.mul(qz, quat.mul(qy, qx))


def quat_to_euler_xyz(q: np.ndarray) -> np.ndarray:
    """Inverse of `euler_xyz_to_quat`: (T, 4) (w, x, y, z) -> (T, 3) extrinsic xyz angles (rad)."""
    m = quat.to_matrix(quat.normalize(q))
    rx = np.arctan2(m[..., 2, 1], m[..., 2, 2])
    ry = np.arctan2(-m[..., 2, 0], np.hypot(m[..., 2, 1], m[..., 2, 2]))
    rz = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    return np.stack([rx, ry, rz], axis=-1)


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None) -> ImportResult:
    """Read one BONES CSV into a 50 Hz `Motion` (cm -> m, degrees -> rad, Euler -> quaternion)."""
    path = Path(path)
    name = name or path.stem
    what = path.name
    header, values = read_csv_numbers(path, header=True, what=what)
    assert header is not None
    if not header_matches(header):
        raise SourceError(f"{what}: not a BONES CSV: the header must start with {', '.join(ROOT_COLUMNS)}")
    if values.shape[1] != len(header):
        raise SourceError(f"{what}: {len(header)} header cells but {values.shape[1]} values per row")
    result = ImportResult(NAME)
    fps, note = options.fps(None, DEFAULT_FPS, what, path, result.warnings, len(values))
    result.notes.append(note)
    result.notes.append("units: cm and degrees (root Euler extrinsic xyz); joints by header name (MuJoCo order)")
    names = options.joint_names or tuple(header[len(ROOT_COLUMNS):])
    if options.joint_names is None:
        known = {canonical_joint_name(n) for n in names} & set(g1.JOINT_NAMES_MUJOCO)
        if not known:
            raise SourceError(f"{what}: none of the joint columns is a G1 joint name "
                              f"(expected {JOINT_COLUMNS[0]}, ...)")
    joints = joints_to_isaaclab(np.deg2rad(values[:, len(ROOT_COLUMNS):]), what, names=names,
                                warnings=result.warnings)
    root_quat = euler_xyz_to_quat(np.deg2rad(values[:, 4:7]))
    motion = motion_from_root_joints(name, fps, values[:, 1:4], root_quat, joints, options, Origin(what, {"source": path.name, "source_format": NAME}, unit="cm"))
    result.motions.append(motion)
    return result


def write(motion: Motion, path: str | os.PathLike[str]) -> Path:
    """Write ``motion`` as a BONES CSV (cm, degrees), one row per frame at the motion's own rate:
    the Frame column is a frame index, so `sidecar` states the rate (``export --fps 120``
    resamples first for BONES loaders, which assume 120 fps)."""
    path = Path(path)
    if motion.root_pos is None or motion.root_quat is None or motion.joint_pos is None:
        raise SourceError(f"motion {motion.name!r}: bones-csv needs the root pose and joint_pos")
    frames = motion.frames
    rows = np.concatenate([
        np.arange(frames, dtype=np.float64)[:, None],
        motion.root_pos * 100.0,
        np.rad2deg(quat_to_euler_xyz(motion.root_quat)),
        np.rad2deg(g1.isaaclab_to_mujoco(motion.joint_pos)),
    ], axis=1)
    lines = [", ".join(ROOT_COLUMNS + JOINT_COLUMNS)]
    for row in rows:
        lines.append(", ".join([str(int(row[0]))] + [repr(float(v)) for v in row[1:]]))
    write_file_atomically(path, ("\n".join(lines) + "\n").encode())
    return path


def sidecar(motion: Motion) -> str:
    """The same-stem text file written beside each exported CSV: the rate the Frame index does
    not say, in words `convert` reads back (and people too)."""
    return (f"{motion.name}.csv: written by motionref export --to {NAME}\n"
            f"Frame rate: {motion.fps:g} FPS\n"
            "Columns: Frame index, root translate x y z (cm), root rotate x y z (deg, extrinsic xyz), "
            "29 joint angles in MuJoCo order (deg)\n")


class BonesCsv(Format):
    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'BONES-SEED mocap'
    write_extension, write_one, sidecar = ".csv", staticmethod(write), staticmethod(sidecar)
    loader_fps = DEFAULT_FPS

    def sniff(self, probe: Probe) -> Evidence | None:
        if header_matches(probe.first_cells()):
            return Evidence(NAME, "CSV header Frame, root_translateX, ...")
        return None

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name)


FORMAT = BonesCsv()
