"""Kimodo-generated G1 CSV (``kimodo-csv``): a headerless CSV per motion, quaternion **w x y z**.

Layout (NVlabs/ProtoMotions ``data/g1-kimodo-generated`` docs): root position x, y, z (m),
root quaternion **w, x, y, z**, 29 joint angles (rad) in the G1 MJCF (MuJoCo) order; no header,
no frame column; Kimodo generates 30 fps. The same shape as `motionref.formats.lafan_csv`, whose
reader this is.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motionref.formats import lafan_csv
from motionref.formats.base import Format, ReadOptions
from motionref.formats.common import ImportOptions, ImportResult

NAME = "kimodo-csv"
EXTENSIONS = (".csv",)
DEFAULT_FPS = 30.0
QUAT_ORDER = "wxyz"
DESCRIPTION = ("headerless CSV: root xyz (m), root quat w x y z, 29 joints MuJoCo order (rad); "
               f"{DEFAULT_FPS:g} fps unless the name or --input-fps says otherwise (Kimodo via ProtoMotions)")


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         values: np.ndarray | None = None, *, decided: str | None = None) -> ImportResult:
    """Read one Kimodo CSV into a 50 Hz `Motion` (see `motionref.formats.lafan_csv.read`)."""
    return lafan_csv.read(path, options, name, values, format_name=NAME, decided=decided)


class KimodoCsv(Format):
    """Detected by `motionref.formats.lafan_csv` (the data decides the quaternion order)."""

    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'Kimodo via NVlabs/ProtoMotions `data/g1-kimodo-generated`'

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name, options.content, decided=options.decided)


FORMAT = KimodoCsv()
