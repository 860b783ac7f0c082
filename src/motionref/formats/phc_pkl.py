"""PHC motion-library pickle (``phc-pkl``): ``{motion name: {...}}``, many motions per file.

Each entry: ``root_trans_offset`` (T, 3) world root position (m, Z up), ``root_rot`` (T, 4) world
root orientation **x, y, z, w**, ``dof`` (T, N) joint angles (rad) in **MuJoCo order**, ``fps``
(Hz); optional ``smpl_joints`` (T, 24, 3) SMPL joint positions (m, same world frame) written as
``smpl_joint.csv`` — unless they are all zero, the placeholder motion libraries carry —, and
``pose_aa`` (per-body axis-angles, not SMPL poses: not stored, but its joint axes are evidence
of the layout), ``contact_mask``.

``dof`` widths: 29 is the G1 29-DoF MuJoCo order (checked against the joint limits). Other
widths with more than one known layout (`motionref.robot.layouts`) are decided by evidence
(`motionref.formats.evidence.decide_layout`): the joint axes in ``pose_aa`` (HumanoidVerse
files — ASAP, PBHC — hold its 23-joint layout: 3-joint waist, no wrists), joint limits and
self-collision of each reading, the HumanoidVerse keys; else refused naming ``--layout`` /
``--joint-names FILE``. Keys that are paths (``/home/.../SharedMotions/kick``) name the motion
by their last component (`motionref.io.names.name_from_key`); the original is kept in
``info.txt`` and the manifest's ``key`` column.
"""

from __future__ import annotations

import os
from collections.abc import (
    Callable,
    Sequence,
)
from pathlib import Path
from typing import Any

import joblib
import numpy as np

from motionref import quat
from motionref.errors import SourceError
from motionref.formats.base import Format, ReadOptions
from motionref.formats.common import (
    ImportOptions,
    ImportResult,
    Origin,
    motion_from_root_joints,
    resolve_joints,
    scalar_fps,
)
from motionref.formats.evidence import LayoutHints, NotG1Error, axes_from_pose_aa
from motionref.io.names import UnsafeNameError, name_from_key
from motionref.io.safe_pickle import load_pickle
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.layouts import MUJOCO_29

NAME = "phc-pkl"
EXTENSIONS = (".pkl", ".pickle")
KEYS = ("root_trans_offset", "root_rot", "dof")
DESCRIPTION = ("pickle {name: {root_trans_offset (m), root_rot x y z w, dof MuJoCo order (rad), fps, "
               "smpl_joints?}}")


def matches(data: Any) -> bool:
    """True when unpickled ``data`` is a dict of PHC motion entries."""
    if not isinstance(data, dict) or not data:
        return False
    entries = list(data.values())
    return all(isinstance(e, dict) for e in entries) and all(k in entries[0] for k in KEYS)


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         data: Any = None, *, format_name: str = NAME, rename_unsafe: bool = False,
         want: Callable[[str], bool] | None = None) -> ImportResult:
    """Read every motion of a PHC-layout pickle into 50 Hz `Motion` s.

    A motion that cannot be converted is left out (``result.skipped`` says why); a file that is
    not this layout raises `SourceError`. ``name`` is unused (entries carry their names).
    ``want(folder_name)`` False leaves a motion unbuilt (listed in ``result.kept``).
    """
    path = Path(path)
    if data is None:
        data = load_pickle(path, allow_unsafe=options.allow_unsafe_pickle)
    if not isinstance(data, dict):
        raise SourceError(f"{path.name}: expected a dict of motions (name -> dict), got {type(data).__name__}")
    if not matches(data):
        raise SourceError(f"{path.name}: not a PHC motion library: entries need {', '.join(KEYS)} and fps")
    result = ImportResult(format_name)
    result.notes.append("root_rot x y z w; units m, rad")
    layouts: dict[str, int] = {}
    taken: set[str] = set()
    fps_seen: set[str] = set()
    placeholders = 0
    for key, entry in data.items():
        label = str(key)
        what = f"{path.name}: motion {label!r}"
        try:
            folder, renamed = name_from_key(label, taken=taken, rename=rename_unsafe)
        except UnsafeNameError as exc:
            result.skipped[label] = str(exc)
            continue
        taken.add(folder)
        if renamed:
            result.notes.append(renamed)
        if want is not None and not want(folder):
            result.kept.append(folder)
            continue
        try:
            motion, placeholder, fps_note = _entry_motion(folder, entry, options, what, result, path)
        except NotG1Error:
            raise  # the file is another robot's: refused once, not motion by motion
        except SourceError as exc:
            result.skipped[label] = str(exc).removeprefix(what + ": ")
            continue
        motion.info["source"] = f"{path.name} [{label}]"
        motion.info["source_format"] = format_name
        motion.info["source_key"] = label
        placeholders += placeholder
        fps_seen.add(fps_note)
        layouts[motion.info.get("joint_layout", "")] = layouts.get(motion.info.get("joint_layout", ""), 0) + 1
        result.motions.append(motion)
    result.notes.extend(sorted(fps_seen))
    for layout, count in layouts.items():
        if layout:
            result.notes.append(layout if len(data) == 1 else f"{layout} [{count} motion(s)]")
    if placeholders:
        result.notes.append(f"{placeholders} motion(s) carry all-zero smpl_joints (placeholders): "
                            "no smpl_joint.csv written for them")
    return result


HUMANOIDVERSE_KEYS = ("pose_aa", "root_trans_offset", "contact_mask")
"""Keys of a HumanoidVerse (ASAP, PBHC) motion library entry: its robot configs are the 23-joint
HumanoidVerse layout (`motionref.robot.layouts.HUMANOIDVERSE_23`) or the 29-DoF one."""


def _entry_motion(name: str, entry: Any, options: ImportOptions, what: str,
                  result: ImportResult, path: Path | None = None) -> tuple[Motion, bool, str]:
    if not isinstance(entry, dict):
        raise SourceError(f"{what}: entry is a {type(entry).__name__}, not a dict")
    missing = [k for k in KEYS if k not in entry]
    if missing:
        raise SourceError(f"{what}: missing key(s) {', '.join(missing)}")
    fps, note = options.fps(scalar_fps(entry["fps"], what) if "fps" in entry else None, None, what,
                            path, result.warnings)
    dof = np.asarray(entry["dof"])
    if dof.ndim == 3 and dof.shape[2] == 1:
        dof = dof[..., 0]
    root_rot = np.asarray(entry["root_rot"], dtype=np.float64)
    if root_rot.ndim != 2 or root_rot.shape[1] != 4:
        raise SourceError(f"{what}: root_rot must be (T, 4) x y z w, got shape {root_rot.shape}")
    root_quat = quat.from_xyzw(root_rot)
    root_pos = np.asarray(entry["root_trans_offset"], dtype=np.float64)
    axes = axes_from_pose_aa(entry["pose_aa"], dof) if "pose_aa" in entry else None
    held = [k for k in HUMANOIDVERSE_KEYS if k in entry]
    signature = None
    meaningful = (axes is not None and axes.strip("?") != "") or "contact_mask" in entry
    if meaningful and "root_trans_offset" in entry and dof.ndim == 2 and dof.shape[1] == 23:
        signature = ("humanoidverse-23", f"HumanoidVerse motion-library keys ({', '.join(held)})")
    hints = LayoutHints(axes=axes, axes_from="pose_aa", signature=signature,
                        stated=MUJOCO_29, stated_by="PHC's G1 29-DoF order",
                        root_pos=root_pos if root_pos.shape == (root_rot.shape[0], 3) else None,
                        root_quat=quat.normalize(root_quat))
    entry_result = ImportResult(result.format)
    joints = resolve_joints(dof, f"{what}: dof", options, entry_result, hints)
    result.warnings.extend(entry_result.warnings)
    smpl = entry.get("smpl_joints")
    placeholder = False
    if smpl is not None:
        smpl = np.asarray(smpl, dtype=np.float64)
        if smpl.ndim == 2 and smpl.shape[1] % 3 == 0:
            smpl = smpl.reshape(smpl.shape[0], -1, 3)
        if smpl.size == 0 or not np.any(smpl):
            smpl, placeholder = None, True
    info: dict[str, Any] = {}
    if "pose_aa" in entry:
        info["pose_aa"] = "ignored (robot-body axis-angles, not SMPL poses)"
    motion = motion_from_root_joints(
        name, fps, entry["root_trans_offset"], root_quat, joints, options, Origin(what, info), smpl_joint=smpl)
    motion.info["joint_layout"] = entry_result.notes[-1] if entry_result.notes else ""
    return motion, placeholder, note


def entry_for(motion: Motion) -> dict[str, Any]:
    """One PHC entry (float64 arrays, the motion's frame rate) for ``motion``."""
    if motion.root_pos is None or motion.root_quat is None or motion.joint_pos is None:
        raise SourceError(f"motion {motion.name!r}: phc-pkl needs the root pose and joint_pos")
    entry: dict[str, Any] = {
        "root_trans_offset": motion.root_pos.copy(),
        "root_rot": quat.to_xyzw(motion.root_quat).copy(),
        "dof": g1.isaaclab_to_mujoco(motion.joint_pos).copy(),
        "fps": float(motion.fps),
    }
    if motion.smpl_joint is not None:
        entry["smpl_joints"] = motion.smpl_joint.copy()
    return entry


def write(motions: list[Motion], path: str | os.PathLike[str]) -> Path:
    """Write motions as one PHC-layout pickle."""
    path = Path(path)
    joblib.dump({m.name: entry_for(m) for m in motions}, path)
    return path


class PhcPickle(Format):
    """Not detected on its own: files of this layout are detected as motion-lib (the same
    layout under the name SONIC users know); ``--from phc-pkl`` reads them by this name."""

    name, extensions, description, source = NAME, EXTENSIONS, DESCRIPTION, 'PHC, HumanoidVerse (ASAP, PBHC/KungfuBot)'
    many_motions = True
    bundle = True
    write_extension = ".pkl"

    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        return read(path, options.importer, options.name, options.content, format_name=self.name,
                    rename_unsafe=options.rename_unsafe, want=options.want)

    def write(self, motions: Sequence[Motion], path: Path) -> Path:
        return write(list(motions), path)


FORMAT = PhcPickle()
