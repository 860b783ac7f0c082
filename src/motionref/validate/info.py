"""``motionref info``: per motion, what the C++ reader loads (frames, duration, shapes, files)."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from motionref.datasets import motion_folders
from motionref.io.folder import scan_folder
from motionref.motion import FPS
from motionref.validate.compat import dataset_verdicts, reader_verdict


@dataclass(frozen=True)
class MotionInfo:
    """One motion as the reader loads it: ``frames`` and ``duration_s`` (at 50 Hz; None when the
    reader skips it), joint / body / body-quaternion / SMPL counts, body part indexes, file names,
    and the released encoder modes (`encoder_modes`) the motion can run in."""

    name: str
    compatible: bool
    frames: int | None
    duration_s: float | None
    joints: int
    bodies: int
    body_quaternions: int
    body_part_indexes: list[int]
    files: list[str]
    smpl_joints: int = 0
    smpl_poses: int = 0
    encoder_modes: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def dataset_info(path: str | os.PathLike[str]) -> list[MotionInfo]:
    """The motions of a dataset (or one motion folder), in name order. A motion that aborts the
    C++ program makes the whole dataset load nothing, as the reader does."""
    path = Path(path)
    folders = motion_folders(path)
    own = {f.name: reader_verdict(scan_folder(f)) for f in folders}
    verdicts = own if len(folders) == 1 and folders[0] == path else dataset_verdicts(own)
    rows = []
    for folder in folders:
        v = verdicts[folder.name]
        rows.append(MotionInfo(
            name=folder.name,
            compatible=v.compatible,
            frames=v.frames if v.compatible else None,
            duration_s=(v.frames / FPS) if v.compatible and v.frames and v.frames > 0 else None,
            joints=v.joints,
            bodies=v.bodies,
            body_quaternions=v.body_quaternions,
            body_part_indexes=v.body_part_indexes if v.compatible else [],
            files=sorted(p.name for p in folder.iterdir() if p.is_file()),
            smpl_joints=v.smpl_joints,
            smpl_poses=v.smpl_poses,
            encoder_modes=encoder_modes(v.joints, v.body_quaternions, v.smpl_joints) if v.compatible else (),
        ))
    return rows


def encoder_modes(joints: int, body_quaternions: int, smpl_joints: int) -> tuple[str, ...]:
    """The released configs' encoder modes a motion can run in (OBSERVATIONS_EXTRA.md section 3):
    ``g1`` and ``teleop`` need the 29 joints and ``body_quat.csv`` (VR points fall back to the
    motion's bodies or defaults); ``smpl`` also needs ``smpl_joint.csv`` with 24 joints a row."""
    if joints < 29 or body_quaternions < 1:
        return ()
    return ("g1", "teleop", "smpl") if smpl_joints == 24 else ("g1", "teleop")
