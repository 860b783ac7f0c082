"""Headerless retargeted G1 CSVs: LAFAN1 (``lafan-csv``) and Kimodo (``kimodo-csv``).

Row layout (36 columns, one row per frame): root position x, y, z (m, world, Z up), root
quaternion, then the 29 joint angles (rad) in **MuJoCo order**. The two differ only in the
quaternion order: LAFAN1 retargeting (Unitree's dataset, unitree_rl_lab) **x, y, z, w**; Kimodo
(NVlabs/ProtoMotions ``data/g1-kimodo-generated``) **w, x, y, z**. Neither file says which, so
auto-detection decides from the data (`decide_format`). Both default to 30 fps (Kimodo's rate;
LAFAN1 retargeting also comes at 60 fps, which a name like ``..._60hz.csv`` states). A folder of
such files is a dataset (one motion per file, named after it).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motionref import quat
from motionref.errors import SourceError
from motionref.formats.base import Evidence, Format, PendingKind, Probe, ReadOptions
from motionref.formats.common import (
    ImportOptions,
    ImportResult,
    Origin,
    format_csv,
    joints_to_isaaclab,
    motion_from_root_joints,
    read_csv_numbers,
    resolve_joints,
)
from motionref.formats.evidence import (
    LayoutHints,
    decide_layout,
    decide_quat_order,
    stated_quat_order,
)
from motionref.io.folder import write_file_atomically
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.layouts import MUJOCO_29, get_layout

NAME = "lafan-csv"
EXTENSIONS = (".csv",)
DEFAULT_FPS = 30.0
COLUMNS = 7 + g1.NUM_JOINTS
QUAT_ORDER = "xyzw"
DESCRIPTION = ("headerless CSV: root xyz (m), root quat x y z w, 29 joints MuJoCo order (rad); "
               f"{DEFAULT_FPS:g} fps unless the name or --input-fps says otherwise (LAFAN1 retargeting, "
               "unitree_rl_lab)")

ORDER_FORMATS = {"xyzw": "lafan-csv", "wxyz": "kimodo-csv"}
"""The headerless-CSV format of each root quaternion order."""

SETTLE_ORDER = "pass --from lafan-csv (x y z w) or --from kimodo-csv (w x y z)"


def read_values(path: Path, what: str) -> np.ndarray:
    """The (frames, columns) numbers of a headerless CSV (at least 8 columns: root + 1 joint)."""
    _, values = read_csv_numbers(path, header=False, what=what)
    if values.shape[1] < 8:
        raise SourceError(
            f"{what}: {values.shape[1]} columns per row; headerless G1 CSVs have 36 (root xyz, "
            "quaternion, 29 joints in MuJoCo order)"
        )
    return values


def _joints_for_evidence(values: np.ndarray, what: str, options: ImportOptions | None) -> np.ndarray | None:
    """(T, 29) IsaacLab joints of the CSV's joint columns for the quaternion evidence: MuJoCo order
    for 29 columns, else the layout asked for or the one the data shows — a column count no known
    layout explains is refused here, before the quaternion question (the message names it)."""
    columns = values[:, 7:]
    if options is not None and options.joint_names is not None:
        return joints_to_isaaclab(columns, what, names=options.joint_names, warnings=[])
    if options is not None and options.layout is not None:
        layout = get_layout(options.layout)
        return layout.to_isaaclab(columns) if layout.width == columns.shape[1] else None
    if columns.shape[1] == g1.NUM_JOINTS:
        return g1.mujoco_to_isaaclab(columns)
    layout, _ = decide_layout(columns, what, LayoutHints())
    return layout.to_isaaclab(columns)


def _evidence(values: np.ndarray, path: Path, options: ImportOptions | None) -> tuple[str, str]:
    """(order, note) of the root quaternion columns by `decide_quat_order` (foot evidence at the
    rate the clip will be read at: ``--input-fps``, a stated rate, the name's, else 30). When the
    data cannot tell, an order a same-stem sibling states (``Root quaternion: x y z w``, what
    ``export --to lafan-csv`` writes beside each file) settles it."""
    up_axis = options.up_axis if options is not None else "auto"
    fps, _ = (options or ImportOptions()).fps(None, DEFAULT_FPS, path.name, path, frames=len(values))
    joints = _joints_for_evidence(values, path.name, options)
    try:
        return decide_quat_order(values[:, 0:3], values[:, 3:7], path.name, options_hint=SETTLE_ORDER,
                                 up_axis=up_axis, joints_il=joints, fps=fps)
    except SourceError:
        stated = stated_quat_order(path)
        if stated is None:
            raise
        order, where = stated
        return order, f"root quaternion {' '.join(order)} (stated by the {where}; the data does not tell)"


def decide_format(path: Path, values: np.ndarray | None = None, options: ImportOptions | None = None,
                  ) -> tuple[str, str, np.ndarray]:
    """(lafan-csv or kimodo-csv, the decision note, the values) of a headerless CSV, by evidence
    (`motionref.formats.evidence.decide_quat_order`); `SourceError` when it cannot tell."""
    what = path.name
    values = read_values(path, what) if values is None else values
    order, note = _evidence(values, path, options)
    return ORDER_FORMATS[order], note, values


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         values: np.ndarray | None = None, *, format_name: str = NAME, decided: str | None = None,
         ) -> ImportResult:
    """Read one headerless CSV into a 50 Hz `Motion` (see the module doc for the layout).

    ``format_name``: ``lafan-csv`` (quaternion x y z w) or ``kimodo-csv`` (w x y z).
    ``decided``: the note of the evidence that chose the format (auto-detection); without it
    (``--from``) the evidence is still weighed and a contradiction is a warning.
    """
    path = Path(path)
    name = name or path.stem
    what = f"{path.name}"
    values = read_values(path, what) if values is None else values
    order = next(o for o, f in ORDER_FORMATS.items() if f == format_name)
    result = ImportResult(format_name)
    if decided is None:
        try:
            evident, note = _evidence(values, path, options)
        except SourceError:
            evident = None
        if evident is not None and evident != order:
            result.warnings.append(
                f"{what}: --from {format_name} reads the root quaternion as {' '.join(order)}, but the data "
                f"says otherwise ({note}); converted as asked: check the clip, or use --from "
                f"{ORDER_FORMATS[evident]}")
    fps, fps_note = options.fps(None, DEFAULT_FPS, what, path, result.warnings, len(values))
    result.notes.append(fps_note)
    result.notes.append(f"root quaternion {' '.join(order)}; units m, rad")
    root_quat = quat.from_xyzw(values[:, 3:7]) if order == "xyzw" else values[:, 3:7]
    joints = resolve_joints(values[:, 7:], what, options, result,
                            LayoutHints(stated=MUJOCO_29, stated_by=f"{format_name} columns are MuJoCo order",
                                        root_pos=values[:, 0:3], root_quat=quat.normalize(root_quat)))
    motion = motion_from_root_joints(
        name, fps, values[:, 0:3], root_quat, joints, options, Origin(what, {"source": path.name, "source_format": format_name,
              "root_quaternion": f"{' '.join(order)} ({decided or '--from'})"}))
    result.motions.append(motion)
    return result


def write(motion: Motion, path: str | os.PathLike[str]) -> Path:
    """Write ``motion``'s root pose and joints as a LAFAN-style CSV, one row per frame at the
    motion's own rate (`sidecar` states it; ``export --fps 30`` resamples first for Unitree's
    LAFAN1 loaders and ``csv_to_npz.py``, which assume 30 fps)."""
    path = Path(path)
    if motion.root_pos is None or motion.root_quat is None or motion.joint_pos is None:
        raise SourceError(f"motion {motion.name!r}: lafan-csv needs the root pose and joint_pos")
    root_pos, root_quat = motion.root_pos, motion.root_quat
    rows = np.concatenate([root_pos, quat.to_xyzw(root_quat), g1.isaaclab_to_mujoco(motion.joint_pos)], axis=1)
    write_file_atomically(path, format_csv(None, rows))
    return path


def sidecar(motion: Motion) -> str:
    """The same-stem text file written beside each exported CSV: what the headerless rows do not
    say (rate, quaternion order), in words `convert` reads back (and people too)."""
    return (f"{motion.name}.csv: written by motionref export --to {NAME}\n"
            f"Frame rate: {motion.fps:g} FPS\n"
            "Root quaternion: x y z w\n"
            "Columns: root x y z (m), root quaternion x y z w, 29 joint angles in MuJoCo order (rad); no header\n")


HEADERLESS = PendingKind(
    "headerless-csv", "headerless CSV (by data)",
    "format: headerless CSV: the root quaternion order decides between lafan-csv (x y z w) and "
    "kimodo-csv (w x y z), from the data",
    "headerless CSV: root xyz, root quaternion, 29 joints MuJoCo order; the quaternion order "
    "(x y z w: lafan-csv, w x y z: kimodo-csv) is decided from the data")
"""A CSV whose first line is numbers: lafan-csv or kimodo-csv, by the data (`decide_format`)."""


class LafanCsv(Format):
    """Also decides kimodo-csv: a headerless CSV's quaternion order is weighed from its data."""

    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, "Unitree's LAFAN1 retargeting, unitree_rl_lab"
    write_extension, write_one, sidecar = ".csv", staticmethod(write), staticmethod(sidecar)
    loader_fps = DEFAULT_FPS

    def sniff(self, probe: Probe) -> Evidence | None:
        if not probe.first_line_numeric():
            return None
        columns = len(probe.first_cells())
        if not probe.content:
            return probe.pending(HEADERLESS, f"CSV without header, {columns} columns")
        fmt, note, values = decide_format(probe.path, options=probe.options)
        return Evidence(fmt, f"CSV without header, {values.shape[1]} columns; {note}", values)

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name, options.content, decided=options.decided)


FORMAT = LafanCsv()
