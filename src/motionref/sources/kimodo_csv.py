"""Kimodo-generated G1 CSV (``kimodo-csv``): a headerless CSV per motion, quaternion **w x y z**.

Layout (NVlabs/ProtoMotions ``data/g1-kimodo-generated`` docs): root position x, y, z (m),
root quaternion **w, x, y, z**, 29 joint angles (rad) in the G1 MJCF (MuJoCo) order; no header,
no frame column; Kimodo generates 30 fps. The same shape as `motionref.sources.lafan_csv`, whose
reader this is.
"""

from __future__ import annotations

import os

import numpy as np

from motionref.sources import lafan_csv
from motionref.sources.common import ImportOptions, ImportResult

FORMAT = "kimodo-csv"
EXTENSIONS = (".csv",)
DEFAULT_FPS = 30.0
QUAT_ORDER = "wxyz"
DESCRIPTION = ("headerless CSV: root xyz (m), root quat w x y z, 29 joints MuJoCo order (rad); "
               f"{DEFAULT_FPS:g} fps unless the name or --input-fps says otherwise (Kimodo via ProtoMotions)")


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         values: np.ndarray | None = None, *, decided: str | None = None) -> ImportResult:
    """Read one Kimodo CSV into a 50 Hz `Motion` (see `motionref.sources.lafan_csv.read`)."""
    return lafan_csv.read(path, options, name, values, format_name=FORMAT, decided=decided)
