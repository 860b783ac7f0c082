"""Exporting `Motion` s to other formats: the upstream pickle here; every other format's writer
lives next to its reader (``write`` of `beyondmimic_npz`, `qpos`, `lafan_csv`, `gmr_pkl`,
`bones_csv`, `phc_pkl`), so that ``read(write(m)) == m`` is checked in one place.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import joblib
import numpy as np

from motionref.motion import Motion
from motionref.sources.common import SourceError


def sonic_entry(motion: Motion) -> dict[str, Any]:
    """The upstream pickle entry of ``motion`` (float64 arrays, as the motion holds them)."""
    arrays = {"joint_pos": motion.joint_pos, "joint_vel": motion.joint_vel, "body_pos_w": motion.body_pos,
              "body_quat_w": motion.body_quat, "body_lin_vel_w": motion.body_lin_vel,
              "body_ang_vel_w": motion.body_ang_vel}
    absent = [k for k, v in arrays.items() if v is None]
    if absent:
        raise SourceError(f"motion {motion.name!r}: sonic-pkl needs {', '.join(absent)}")
    entry: dict[str, Any] = {k: np.array(v, dtype=np.float64) for k, v in arrays.items()}
    if motion.body_indexes is not None:
        entry["_body_indexes"] = np.asarray(motion.body_indexes, dtype=np.int64)
    entry["time_step_total"] = np.int64(motion.frames)
    return entry


def write_sonic_pickle(motions: list[Motion], path: str | os.PathLike[str]) -> Path:
    """Write motions as one upstream joblib pickle ``{name: entry}`` (see `sonic_entry`)."""
    path = Path(path)
    joblib.dump({m.name: sonic_entry(m) for m in motions}, path)
    return path
