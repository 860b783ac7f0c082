"""The per-motion jobs of ``fk``, ``export``, ``render`` and ``edit --dataset``.

Each job is a pure per-motion function (read one motion folder, write one output atomically)
handed to `motionref.datasets.run_motions`, so every job count and executor writes the same
bytes; each returns a `MotionResult`. With ``--resume`` an output that is already complete is
kept (status ``existing``); the dataset files (``motion_summary.txt``) are written once at the
end from all motions, so a resumed run ends with the same files as one uninterrupted run.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from motionref import formats
from motionref.datasets import (
    BatchOptions,
    MotionResult,
    Outcome,
    existing_result,
    is_complete,
    motion_folders,
    output_lock,
    refuse_existing,
    replace_into,
    run_motions,
    write_summary,
)
from motionref.errors import MotionIOError, UsageError
from motionref.formats.common import resample_for_writing
from motionref.io.folder import (
    discover_motions,
    is_motion_folder,
    load_motion,
    save_motion,
    write_file_atomically,
)
from motionref.motion import FPS, Motion
from motionref.robot.kinematics import recompute_bodies
from motionref.validate.physical import EVERY_FINDING, check_motion, tree_for

if TYPE_CHECKING:
    from motionref.viz.render import RenderOptions

Velocities = Literal["filtered", "central", "keep"]
Progress = Callable[[str], None] | None


def _written(motion: Motion) -> MotionResult:
    return MotionResult(motion.name, motion.frames, motion.num_joints, motion.num_bodies)


# ---- fk --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FkOptions:
    """What ``fk`` recomputes: ``bodies`` (IsaacLab indexes, 0 first; None: the motion's own),
    ``velocities`` (``filtered`` = the stack's, ``central`` differences, or ``keep``), on the
    bundled G1 or the MJCF ``model_path``; CSV ``precision`` (decimals)."""

    bodies: tuple[int, ...] | None = None
    velocities: Velocities = "filtered"
    model_path: str | None = None
    precision: int = 6


def fk_folder(folder: Path, out_dir: Path, options: FkOptions = FkOptions(), resume: bool = False,
              force: bool = False) -> MotionResult:
    """Recompute one motion's bodies and velocities into ``out_dir/<name>``."""
    target = out_dir / folder.name
    if resume and is_complete(target):
        return existing_result(target)
    result = recompute_bodies(load_motion(folder), None if options.bodies is None else list(options.bodies),
                              velocities=options.velocities, tree=tree_for(options.model_path))
    save_motion(result, target, options.precision, force=force or resume)
    return _written(result)


def fk_dataset(in_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str], options: FkOptions = FkOptions(), batch: BatchOptions = BatchOptions(),
               progress: Progress = None) -> list[Outcome[MotionResult]]:
    """``fk`` over a dataset (or one motion folder) into the dataset ``out_dir``; one outcome per
    motion in name order; ``motion_summary.txt`` lists every complete motion. Refuses (raises
    `MotionIOError`) to replace existing motion folders unless ``force`` or ``resume``."""
    in_dir, out_dir = Path(in_dir), Path(out_dir)
    folders = motion_folders(in_dir)
    with output_lock(out_dir):
        refuse_existing([out_dir / f.name for f in folders], batch, what=str(out_dir))
        # checked under the lock: what exists now is this run's own (a retry after a worker died replaces it)
        work = partial(fk_folder, out_dir=out_dir, options=options, resume=batch.resume, force=True)
        outcomes = run_motions(work, folders, [f.name for f in folders], batch, progress)
        write_summary(out_dir, [o.value for o in outcomes])
    return outcomes


# ---- export ----------------------------------------------------------------------------------------
def export_file(folder: Path, target: Path, to: str, resume: bool = False, fps: float | None = None) -> MotionResult:
    """Export one motion folder to the file ``target`` in the per-motion format ``to``; ``fps``:
    resample to that rate first (see `export_rate`), else the rows keep the motion's own rate."""
    if resume and target.is_file():
        return MotionResult(folder.name, status="existing")
    fmt = formats.get(to)
    if fmt.bundle:
        raise UsageError(f"{to}: one file holds every motion; use export_dataset")
    motion = load_motion(folder)
    if fps is not None:
        motion = resample_for_writing(motion, fps)
    target.parent.mkdir(parents=True, exist_ok=True)
    replace_into(target, lambda p: fmt.write([motion], p))
    if fmt.sidecar is not None:
        note = type(fmt).sidecar(motion)
        write_file_atomically(target.with_suffix(".txt"), note.encode("utf-8"))
    return _written(motion)


def export_rate(to: str, fps: float | None = None) -> str | None:
    """The rate decision of ``export --to to`` in words (None for a format that stores its own
    rate in the file); `UsageError` for an ``fps`` such a format cannot take."""
    fmt = formats.get(to)
    if fmt.loader_fps is None:
        if fps is not None:
            raise UsageError(f"--fps: --to {to} stores the motion's rate in the file; --fps is for the formats "
                             f"whose files hold no rate: {', '.join(f.name for f in formats.FORMATS if f.loader_fps)}")
        return None
    if fps is not None:
        if not math.isfinite(fps) or not 1.0 <= fps <= 1000.0:
            raise UsageError(f"--fps {fps:g}: a frame rate between 1 and 1000")
        return (f"{to}: rows resampled to {fps:g} fps (--fps), stated in each same-stem .txt; "
                f"convert reads them back at that rate")
    return (f"{to}: rows at the motion's own {FPS:g} fps, stated in each same-stem .txt (convert reads "
            f"it back); loaders that assume {fmt.loader_fps:g} fps need --fps {fmt.loader_fps:g}")


def export_path(output: str | os.PathLike[str], to: str) -> Path:
    """Where ``export --to`` writes for ``output``: a bundle format's file gets its extension
    when ``output`` has none (``all`` -> ``all.pkl``, so `convert` detects it)."""
    output, fmt = Path(output), formats.get(to)
    if fmt.bundle and not output.suffix and not output.is_dir():
        return output.with_name(output.name + fmt.write_extension)
    return output


def export_targets(source: Path, output: Path, to: str) -> tuple[list[Path], list[Path], bool]:
    """(input folders, output files, one_file): one file per motion in the folder ``output``, or
    ``output`` itself for a bundle format or one motion folder exported to a file name."""
    fmt = formats.get(to)
    if not fmt.writes:
        raise UsageError(f"unknown --to {to!r} (known: {', '.join(formats.writable())})")
    output = export_path(output, to)
    if fmt.bundle and output.is_dir():
        raise UsageError(f"{output}: is a folder; --to {to} writes one file holding every motion: name it, "
                         f"e.g. {output / ('motions' + fmt.write_extension)}")
    folders = motion_folders(source)
    one_file = fmt.bundle or (len(folders) == 1 and is_motion_folder(source)
                              and output.suffix.lower() == fmt.write_extension)
    if one_file:
        return folders, [output], True
    if output.exists() and not output.is_dir():
        raise MotionIOError(f"{output}: exists and is not a folder")
    return folders, [output / (f.name + fmt.write_extension) for f in folders], False


def export_dataset(source: str | os.PathLike[str], output: str | os.PathLike[str], to: str, batch: BatchOptions = BatchOptions(),
                   progress: Progress = None, fps: float | None = None) -> list[Outcome[MotionResult]]:
    """Export every motion of ``source`` to ``output`` in format ``to``; one outcome per motion.

    Per-motion formats write one file per motion on the executor (resumable); bundle formats
    load the motions on the executor and write one file here. ``fps``: for a format whose
    file holds no rate, resample to it (the rate its target loaders assume; `export_rate`).
    """
    export_rate(to, fps)
    source, output = Path(source), export_path(output, to)
    folders, targets, one_file = export_targets(source, output, to)
    if one_file:
        refuse_existing(targets, batch, resumable=False)
        return _export_one_file(folders, output, to, batch, progress, fps)
    with output_lock(output):
        refuse_existing(targets, batch)
        return run_motions(partial(_on_pair, job=export_file, to=to, resume=batch.resume, fps=fps),
                           list(zip(folders, targets, strict=True)), [f.name for f in folders], batch, progress)


def _export_one_file(folders: list[Path], output: Path, to: str, batch: BatchOptions,
                     progress: Progress, fps: float | None) -> list[Outcome[MotionResult]]:
    fmt = formats.get(to)
    names = [f.name for f in folders]
    if not fmt.bundle:
        return run_motions(partial(export_file, target=output, to=to, fps=fps), folders, names, BatchOptions(), progress)
    loaded = run_motions(load_motion, folders, names, batch, progress)
    motions = [o.value for o in loaded if o.value is not None]
    if motions:
        output.parent.mkdir(parents=True, exist_ok=True)
        replace_into(output, lambda p: fmt.write(motions, p))
    return [Outcome(o.name, value=_written(o.value)) if o.value is not None else Outcome(o.name, error=o.error)
            for o in loaded]


def _on_pair(pair: tuple[Path, Path], job: Callable[..., MotionResult], **options: Any) -> MotionResult:
    """``job(folder, target, **options)`` for one (motion folder, output file) pair of a batch."""
    folder, target = pair
    return job(folder, target, **options)


# ---- render (one file per motion) ------------------------------------------------------------------
def render_folder(folder: Path, target: Path, options: RenderOptions | None = None, check: bool = False,
                  resume: bool = False) -> MotionResult:
    """Render one motion folder into ``target`` (.mp4 / .gif / .png), atomically; with ``check``
    its findings stamped on."""
    # lazy: importing the renderer loads MuJoCo's GL backend, which fails for a bad MUJOCO_GL
    from motionref.viz.render import RenderOptions, render_motions
    if resume and target.is_file():
        return MotionResult(folder.name, status="existing")
    motion = load_motion(folder)
    flagged = {motion.name: check_motion(motion, limits=EVERY_FINDING)} if check else None
    replace_into(target, lambda p: render_motions([motion], p, options or RenderOptions(), findings=flagged))
    return _written(motion)


def render_dataset(source: Path, out_dir: Path, suffix: str = ".mp4", options: RenderOptions | None = None,
                   check: bool = False, batch: BatchOptions = BatchOptions(),
                   progress: Progress = None) -> list[Outcome[MotionResult]]:
    """Render every motion of ``source`` to ``out_dir/<name><suffix>`` on the executor."""
    source, out_dir = Path(source), Path(out_dir)
    folders = motion_folders(source)
    targets = [out_dir / f"{f.name}{suffix}" for f in folders]
    with output_lock(out_dir):
        refuse_existing(targets, batch)
        work = partial(_on_pair, job=render_folder, options=options, check=check, resume=batch.resume)
        # forkserver: a worker must not inherit this process's OpenGL state
        return run_motions(work, list(zip(folders, targets, strict=True)), [f.name for f in folders], batch,
                           progress, start_method="forkserver")


# ---- edit (a dataset) ------------------------------------------------------------------------------
def edit_folder(name: str, sources: tuple[Path, ...], out_dir: Path, op: Callable[[list[Motion]], Motion],
                precision: int = 6, force: bool = False, resume: bool = False) -> MotionResult:
    """Edit the motion ``name`` of every dataset in ``sources`` (in play order) into
    ``out_dir/name`` (``resume``: a complete one is kept)."""
    if resume and is_complete(out_dir / name):
        return existing_result(out_dir / name)
    missing = [str(src) for src in sources[1:] if not (src / name).is_dir()]
    if missing:
        raise UsageError(f"no motion {name!r} in {', '.join(missing)}")
    result = op([load_motion(src / name) for src in sources])
    result.name = name
    save_motion(result, out_dir / name, precision, force=force or resume)
    return _written(result)


def edit_dataset(sources: Sequence[Path], out_dir: Path, op: Callable[[list[Motion]], Motion], precision: int = 6,
                 batch: BatchOptions = BatchOptions(), progress: Progress = None) -> list[Outcome[MotionResult]]:
    """Apply ``op`` (a picklable edit, e.g. `motionref.edit.EditOp`) to every motion of the dataset
    ``sources[0]`` (with the motions of the same name in the other datasets, for ``concat``) into
    the dataset ``out_dir``; ``motion_summary.txt`` lists the edited motions."""
    sources, out_dir = [Path(s) for s in sources], Path(out_dir)
    names = [f.name for f in discover_motions(sources[0])]
    with output_lock(out_dir):
        refuse_existing([out_dir / n for n in names], batch, what=str(out_dir))
        # checked under the lock: what exists now is this run's own (a retry after a worker died replaces it)
        work = partial(edit_folder, sources=tuple(sources), out_dir=out_dir, op=op, precision=precision,
                       force=True, resume=batch.resume)
        outcomes = run_motions(work, names, names, batch, progress)
        write_summary(out_dir, [o.value for o in outcomes])
    return outcomes


__all__ = ["FkOptions", "Velocities", "edit_dataset", "edit_folder", "export_dataset", "export_file", "export_path", "export_rate",
           "fk_dataset", "fk_folder", "render_dataset", "render_folder"]
