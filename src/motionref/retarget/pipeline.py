"""Retarget human motion capture (BVH) to the G1: the public API of ``motionref retarget``.

    from motionref.retarget import retarget_bvh
    motion = retarget_bvh("walk.bvh")              # a 50 Hz G1 Motion, quality in motion.info

Everything is decided from the file: the skeleton's naming family (`motionref.retarget.skeletons`),
its length unit (from the legs' size), up axis (head above the feet), frame rate (``Frame Time``),
and the scale (the G1's leg length over the performer's). `retarget_to_folder` writes one
validated motion folder, `retarget_dataset` a folder of BVH files into a dataset (parallel,
resumable). The targets and foot handling are described in `motionref.retarget.targets`, the IK
in `motionref.retarget.ik`, the quality figures in `motionref.retarget.quality`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache, partial
from pathlib import Path
from typing import NamedTuple

from motionref.conversion import motion_name_for
from motionref.datasets import (
    BatchOptions,
    Row,
    existing_row,
    finish_dataset,
    is_complete,
    output_lock,
    refuse_existing,
    run_motions,
)
from motionref.errors import MotionIOError, SourceError
from motionref.executor import Outcome
from motionref.io.folder import atomic_folder, motion_files
from motionref.io.layout import INFO_FILE
from motionref.motion import Motion
from motionref.retarget.bvh import read_bvh
from motionref.retarget.human import HumanMotion, human_from_bvh
from motionref.retarget.ik import ProgressFn, ik_model, retarget_human
from motionref.retarget.quality import RetargetQuality, measure
from motionref.retarget.skeletons import resolve_skeleton
from motionref.robot.model import KinematicTree
from motionref.validate.strict import validate_folder

BVH_EXTENSIONS = (".bvh",)


@dataclass(frozen=True)
class RetargetOptions:
    """The settings of a retarget run, the same for every clip of a folder (picklable: they go
    to the worker processes with each clip).

    Attributes:
        skeleton: naming family or mapping file (see `read_human`).
        height: the performer's height (m), optional.
        model: a G1 MJCF for the IK and FK instead of the bundled model (kept as a ``str``).
        bodies: IsaacLab bodies stored (default: the 14 tracking bodies; kept as a tuple).
        precision: decimals per value in the written CSV files.
        self_collision_check: measure self-collisions for the quality figures.
    """

    skeleton: str = "auto"
    height: float | None = None
    model: str | os.PathLike[str] | None = None
    bodies: Sequence[int] | None = None
    precision: int = 6
    self_collision_check: bool = True

    def __post_init__(self) -> None:
        if self.model is not None:
            object.__setattr__(self, "model", str(self.model))
        if self.bodies is not None:
            object.__setattr__(self, "bodies", tuple(self.bodies))


@dataclass(frozen=True)
class RetargetedClip:
    """One retargeted clip: the 50 Hz G1 ``motion`` (quality figures also in ``motion.info``),
    its ``quality`` and the performer at 50 Hz (``human``, metres, Z up)."""

    motion: Motion
    quality: RetargetQuality
    human: HumanMotion


def read_human(path: str | os.PathLike[str], *, skeleton: str = "auto", height: float | None = None) -> HumanMotion:
    """The performer of a BVH file as key points (m, Z up, the file's own rate).

    ``skeleton``: ``auto``, ``lafan1``, ``bandai``, ``xsens``, ``mixamo``, ``cmu`` or a mapping
    file (YAML / JSON); ``height``: the performer's height (m), to scale by instead of the unit
    decided from the skeleton. Raises `SourceError` with a message for any problem.
    """
    clip = read_bvh(path)
    mapping = resolve_skeleton(clip.joint_names, skeleton, what=str(path))
    return human_from_bvh(clip, mapping, height)


@lru_cache(maxsize=4)
def _cached_ik_model(model_path: str | None):
    return ik_model(model_path)


def retarget_clip(
    path: str | os.PathLike[str],
    options: RetargetOptions | None = None,
    *,
    progress: ProgressFn | None = None,
) -> RetargetedClip:
    """Retarget one BVH file; returns the motion, its quality figures and the 50 Hz performer.

    Args:
        path: the BVH file.
        options: skeleton, height, model, bodies, self-collision check (default: `RetargetOptions`).
        progress: ``progress(frames_done, frames_total)`` during the IK.
    """
    options = RetargetOptions() if options is None else options
    human = read_human(path, skeleton=options.skeleton, height=options.height)
    return retarget_performer(human, options, progress=progress)


def retarget_performer(
    human: HumanMotion,
    options: RetargetOptions | None = None,
    *,
    progress: ProgressFn | None = None,
) -> RetargetedClip:
    """Retarget a performer read by `read_human` (see `retarget_clip` for the arguments; the
    skeleton and height of ``options`` were `read_human`'s)."""
    options = RetargetOptions() if options is None else options
    model, bodies = options.model, options.bodies
    ik = _cached_ik_model(model)
    result = retarget_human(human, model=ik, bodies=None if bodies is None else list(bodies), progress=progress)
    tree = KinematicTree.from_model(ik) if result.tree is None else result.tree
    quality = measure(result.motion, result.human, result.joint_step_bound, tree, options.self_collision_check)
    motion = result.motion
    stance = result.targets.stance.mean(axis=0) * 100.0
    motion.info = {
        **human.info,
        "retargeted": "motionref retarget (mink IK, frame tasks on pelvis, torso, ankles, bone tasks on "
                      "thighs, upper arms, forearms; joint, velocity and collision limits; stance feet pinned)",
        "model": "bundled G1" if model is None else model,
        "scale": f"{result.scale:.4f} (G1 leg / human leg; arms {result.arm_scale:.4f})",
        "ik": f"{result.solver_calls_per_frame:.2f} QP solves per frame (warm-started from the previous frame)",
        "stance": f"left {stance[0]:.0f} %, right {stance[1]:.0f} % of frames",
        **quality.info(),
    }
    return RetargetedClip(motion, quality, result.human)


def retarget_bvh(
    path: str | os.PathLike[str],
    options: RetargetOptions | None = None,
    *,
    progress: ProgressFn | None = None,
) -> Motion:
    """A BVH file as a 50 Hz G1 `Motion` (IsaacLab order, FK bodies, filtered velocities).

    The skeleton, unit, up axis, scale and quality figures are in ``motion.info`` (they go to
    ``info.txt``). See `retarget_clip` for the arguments.
    """
    return retarget_clip(path, options, progress=progress).motion


def save_validated(motion: Motion, folder: Path, precision: int = 6, *, force: bool = False) -> Path:
    """Write ``motion`` as the motion folder ``folder``, validated as the C++ reader would before
    it is put in place (atomically): a motion the reader would refuse raises `SourceError` and
    leaves ``folder`` as it was."""
    with atomic_folder(Path(folder), force=force) as staging:
        for name, data in motion_files(motion, precision).items():
            (staging / name).write_bytes(data)
        report = validate_folder(staging)
        if not report.ok:
            reasons = "; ".join(str(f) for f in report.errors[:3]) or "not readable by the deployment stack"
            raise SourceError(f"{folder}: the retargeted motion does not validate ({reasons})")
    return Path(folder)


def retarget_to_folder(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str],
    options: RetargetOptions | None = None,
    *,
    force: bool = False,
    progress: ProgressFn | None = None,
) -> RetargetedClip:
    """Retarget one BVH file into the motion folder ``output`` (atomic, validated) with the
    settings of ``options`` (default: `RetargetOptions`)."""
    options = RetargetOptions() if options is None else options
    output = Path(output)
    if output.exists() and not force:
        raise MotionIOError(f"{output}: already exists (use --force to overwrite)")
    return save_clip(retarget_clip(path, options, progress=progress), output, options.precision, force=force)


def save_clip(clip: RetargetedClip, output: str | os.PathLike[str], precision: int = 6, *,
              force: bool = False) -> RetargetedClip:
    """Write a retargeted clip as the motion folder ``output`` (named after it; validated)."""
    output = Path(output)
    clip.motion.name = output.name
    save_validated(clip.motion, output, precision, force=force)
    return clip


# ---- folders of BVH files ----------------------------------------------------------------------
def find_bvh_files(folder: Path) -> list[Path]:
    """Every BVH file below ``folder`` (hidden entries skipped), sorted by path."""
    found = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        found.extend(Path(root) / f for f in sorted(files)
                     if not f.startswith(".") and Path(f).suffix.lower() in BVH_EXTENSIONS)
    return sorted(found)


class ClipRow(NamedTuple):
    """What one input file gave: motion name, source (relative path), frames, joints, bodies,
    limb-angle error (deg), stance foot speed (cm/s), and status last (``written`` /
    ``existing``: kept from an earlier run by ``resume``)."""

    name: str
    source: str
    frames: int
    joints: int
    bodies: int
    limb_angle_error_deg: float | None
    stance_foot_speed_cm_s: float | None
    status: str


def retarget_one(
    item: tuple[Path, str, str],
    *,
    output: Path,
    options: RetargetOptions,
    force: bool,
    resume: bool,
) -> ClipRow:
    """Retarget one file of a dataset into ``output/<name>`` (a picklable top-level function)."""
    path, source, name = item
    target = output / name
    if resume and is_complete(target):
        row = existing_row(target, source)
        return ClipRow(name, source, int(row.frames or 0), row.joints, row.bodies, _kept_limb_angle_error(target),
                       None, "existing")
    clip = save_clip(retarget_clip(path, options), target, options.precision, force=force or resume)
    m = clip.motion
    return ClipRow(name, source, m.frames, m.num_joints, m.num_bodies, clip.quality.limb_angle_error_deg,
                   clip.quality.stance_foot_speed_cm_s, "written")


def retarget_dataset(
    input_dir: str | os.PathLike[str],
    output: str | os.PathLike[str],
    options: RetargetOptions = RetargetOptions(),
    batch: BatchOptions = BatchOptions(),
    progress: Callable[[str], None] | None = None,
) -> list[Outcome[ClipRow]]:
    """Retarget every BVH file below ``input_dir`` into the dataset ``output``.

    Motion names are the files' paths below ``input_dir`` without the extension, joined by
    ``__``. ``resume`` keeps motion folders an earlier run finished (and removes the temporary
    folders an interrupted run left); without it or ``force`` existing motion folders are
    refused. ``manifest.csv`` and ``motion_summary.txt`` are written at the end. One outcome per
    file, in path order; ``progress(name)`` after each. ``options``: the settings of every clip
    (default: `RetargetOptions`); ``batch``: jobs, executor, ``--resume`` / ``--force``.
    """
    input_dir, output = Path(input_dir), Path(output)
    if not input_dir.is_dir():
        raise MotionIOError(f"{input_dir}: no such directory")
    files = find_bvh_files(input_dir)
    if not files:
        raise MotionIOError(f"{input_dir}: no .bvh files found")
    sources = [f.relative_to(input_dir).as_posix() for f in files]
    names = [motion_name_for(f.relative_to(input_dir)) for f in files]
    if output.exists() and not output.is_dir():
        raise MotionIOError(f"{output}: exists and is not a folder")
    with output_lock(output):
        refuse_existing([output / n for n in names], batch, what=str(output))
        # checked under the lock: what exists now is this run's own (a retry after a worker died replaces it)
        work = partial(retarget_one, output=output, options=options, force=True, resume=batch.resume)
        items = list(zip(files, sources, names, strict=True))
        outcomes = run_motions(work, items, names, batch, progress)
        _finish_clips(output, outcomes, sources)
    return outcomes


_LIMB_ANGLE_ERROR = re.compile(r"^quality_limb_angle_error:\n  Value: ([0-9.]+) deg", re.MULTILINE)


def _kept_limb_angle_error(folder: Path) -> float | None:
    """The limb-angle error (deg) a finished clip's ``info.txt`` states (for ``--resume``)."""
    try:
        match = _LIMB_ANGLE_ERROR.search((folder / INFO_FILE).read_text(encoding="utf-8", errors="replace"))
    except OSError:
        return None
    return float(match.group(1)) if match else None


def _finish_clips(output: Path, outcomes: list[Outcome[ClipRow]], sources: list[str]) -> None:
    rows = []
    for outcome, source in zip(outcomes, sources, strict=True):
        if outcome.value is not None:
            v = outcome.value
            # rounded as info.txt states it, so that a resumed run's manifest equals an uninterrupted one's
            note = "" if v.limb_angle_error_deg is None else f"limb-angle error {float(f'{v.limb_angle_error_deg:.2f}'):.1f} deg"
            rows.append(Row(v.name, source, v.frames, "converted", note, v.joints, v.bodies))
        else:
            rows.append(Row(outcome.name, source, None, "failed", outcome.error or ""))
    rows.sort(key=lambda r: (r.name, r.source))
    if any(r.status != "failed" for r in rows):  # a run where every file failed leaves no empty dataset
        finish_dataset(output, rows)

