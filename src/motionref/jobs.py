"""Dataset writers that run per motion on the one executor: ``fk`` and ``export``.

Each job is a pure per-motion function (read one motion folder, write one output atomically)
run by `motionref.executor.run_batch`, so every job count and executor writes the same bytes.
With ``resume`` an output that is already complete is kept and skipped (its outcome value says
``existing``); the dataset files (``motion_summary.txt``) are written once at the end from all
motions, so a resumed run ends with the same files as one uninterrupted run.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any, Literal

from motionref.executor import Outcome, run_batch
from motionref.io.folder import (
    MotionIOError,
    discover_motions,
    is_motion_folder,
    load_motion,
    save_motion,
    write_file_atomically,
)
from motionref.io.layout import SUMMARY_FILE
from motionref.io.metadata import format_summary

Velocities = Literal["filtered", "central", "keep"]


def input_folders(path: Path) -> list[Path]:
    """``path`` itself when it is a motion folder, else the motions of the dataset (none: error)."""
    if not path.is_dir():
        raise MotionIOError(f"{path}: no such directory")
    folders = [path] if is_motion_folder(path) else discover_motions(path)
    if not folders:
        raise MotionIOError(f"{path}: no motion folders found")
    return folders


def existing_outputs(targets: Sequence[Path]) -> list[Path]:
    return [t for t in targets if t.exists()]


# ---- fk --------------------------------------------------------------------------------------------
def fk_folder(
    folder: Path,
    out_dir: Path,
    *,
    bodies: tuple[int, ...] | None = None,
    velocities: Velocities = "filtered",
    model_path: str | None = None,
    precision: int = 6,
    force: bool = False,
    resume: bool = False,
) -> tuple[str, int, int, int, str]:
    """Recompute one motion's bodies and velocities into ``out_dir/<name>``; returns
    ``(name, frames, joints, bodies, status)`` with status ``written`` or ``existing``."""
    from motionref.robot.kinematics import recompute_bodies
    from motionref.sources.batch import existing_row, is_complete
    from motionref.validate.physical import tree_for

    target = out_dir / folder.name
    if resume and is_complete(target):
        row = existing_row(target, folder.name)
        return row.name, int(row.frames or 0), row.joints, row.bodies, "existing"
    motion = load_motion(folder)
    result = recompute_bodies(motion, None if bodies is None else list(bodies), velocities=velocities,
                              tree=tree_for(model_path))
    save_motion(result, target, precision, force=force or resume)
    return result.name, result.frames, result.num_joints, result.num_bodies, "written"


def fk_dataset(
    in_dir: Path,
    out_dir: Path,
    *,
    bodies: Sequence[int] | None = None,
    velocities: Velocities = "filtered",
    model_path: str | os.PathLike[str] | None = None,
    precision: int = 6,
    force: bool = False,
    resume: bool = False,
    jobs: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Outcome[tuple[str, int, int, int, str]]]:
    """``fk`` over a dataset (or one motion folder) into the dataset ``out_dir``; one outcome per
    motion in name order; ``motion_summary.txt`` lists every complete motion. Refuses (raises
    `MotionIOError`) to replace existing motion folders unless ``force`` or ``resume``."""
    from motionref.sources.batch import remove_stale_temporaries

    folders = input_folders(in_dir)
    clash = existing_outputs([out_dir / f.name for f in folders])
    if clash and not (force or resume):
        raise MotionIOError(f"{out_dir}: {len(clash)} motion folder(s) already exist "
                            f"({', '.join(c.name for c in clash[:3])}); use --force or --resume")
    if resume:
        remove_stale_temporaries(out_dir)
    work = partial(fk_folder, out_dir=out_dir, bodies=None if bodies is None else tuple(bodies),
                   velocities=velocities, model_path=None if model_path is None else str(model_path),
                   precision=precision, force=force, resume=resume)
    outcomes = run_batch(work, folders, names=[f.name for f in folders], jobs=jobs, executor=executor,
                         ray_address=ray_address, progress=progress)
    summary = [o.value[:4] for o in outcomes if o.value is not None]
    if summary:
        write_file_atomically(out_dir / SUMMARY_FILE, format_summary(summary).encode())
    return outcomes


# ---- export ----------------------------------------------------------------------------------------
def exporters() -> dict[str, tuple[str, str, Callable[..., Any]]]:
    """Format -> (kind, extension, writer): ``file`` = one file per motion, ``bundle`` = one file."""
    from motionref.sources import beyondmimic_npz, bones_csv, gmr_pkl, lafan_csv, phc_pkl, qpos
    from motionref.sources.export import write_sonic_pickle

    return {
        "beyondmimic-npz": ("file", ".npz", beyondmimic_npz.write),
        "sonic-pkl": ("bundle", ".pkl", write_sonic_pickle),
        "qpos": ("file", ".npz", qpos.write),
        "lafan-csv": ("file", ".csv", lafan_csv.write),
        "gmr-pkl": ("file", ".pkl", gmr_pkl.write),
        "bones-csv": ("file", ".csv", bones_csv.write),
        "phc-pkl": ("bundle", ".pkl", phc_pkl.write),
        "motion-lib": ("bundle", ".pkl", phc_pkl.write),
    }


EXPORT_FORMATS = ("beyondmimic-npz", "sonic-pkl", "qpos", "lafan-csv", "gmr-pkl", "bones-csv", "phc-pkl",
                  "motion-lib")


def replace_into(path: Path, write: Callable[[Path], Any]) -> None:
    """Write ``path`` atomically: ``write(temporary)`` in the same folder, then one rename."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def export_file(folder: Path, target: Path, *, to: str, resume: bool = False) -> str:
    """Export one motion folder to the file ``target`` (format ``to``); ``written`` or ``existing``."""
    if resume and target.is_file():
        return "existing"
    kind, _, writer = exporters()[to]
    if kind != "file":
        raise ValueError(f"{to}: one file holds every motion; use export_dataset")
    motion = load_motion(folder)
    target.parent.mkdir(parents=True, exist_ok=True)
    replace_into(target, lambda p: writer(motion, p))
    return "written"


def export_targets(source: Path, output: Path, to: str) -> tuple[list[Path], list[Path], bool]:
    """(input folders, output files, one_file): one file per motion in the folder ``output``, or
    ``output`` itself for a bundle format or one motion folder exported to a file name."""
    if to not in exporters():
        raise ValueError(f"unknown --to {to!r} (known: {', '.join(EXPORT_FORMATS)})")
    kind, ext, _ = exporters()[to]
    folders = input_folders(source)
    one_file = kind == "bundle" or (len(folders) == 1 and is_motion_folder(source) and output.suffix.lower() == ext)
    if one_file:
        return folders, [output], True
    if output.exists() and not output.is_dir():
        raise MotionIOError(f"{output}: exists and is not a folder")
    return folders, [output / (f.name + ext) for f in folders], False


def export_dataset(
    source: Path,
    output: Path,
    to: str,
    *,
    force: bool = False,
    resume: bool = False,
    jobs: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Outcome[str]]:
    """Export every motion of ``source`` to ``output`` in format ``to``; one outcome per motion.

    Per-motion formats write one file per motion on the executor (resumable); bundle formats
    (sonic-pkl, phc-pkl, motion-lib) load the motions on the executor and write one file here.
    """
    folders, targets, one_file = export_targets(source, output, to)
    clash = existing_outputs(targets)
    if clash and not force and not (resume and not one_file):
        more = f" (and {len(clash) - 1} more)" if len(clash) > 1 else ""
        raise MotionIOError(f"{clash[0]}{more} already exists; use --force to overwrite"
                            + ("" if one_file else " or --resume to keep finished files"))
    kind, _, writer = exporters()[to]
    names = [f.name for f in folders]
    if not one_file:
        return run_batch(partial(_on_pair, job=export_file, to=to, resume=resume),
                         list(zip(folders, targets, strict=True)), names=names, jobs=jobs, executor=executor,
                         ray_address=ray_address, progress=progress)
    if kind == "file":
        return run_batch(partial(export_file, target=output, to=to), folders, names=names, progress=progress)
    loaded = run_batch(load_motion, folders, names=names, jobs=jobs, executor=executor,
                       ray_address=ray_address, progress=progress)
    motions = [o.value for o in loaded if o.value is not None]
    if motions:
        output.parent.mkdir(parents=True, exist_ok=True)
        replace_into(output, lambda p: writer(motions, p))
    return [Outcome(o.name, value="written", error=None) if o.ok else Outcome(o.name, error=o.error) for o in loaded]


def _on_pair(pair: tuple[Path, Path], job: Callable[..., str], **options: Any) -> str:
    """``job(folder, target, **options)`` for one (motion folder, output file) pair of a batch."""
    folder, target = pair
    return job(folder, target, **options)


# ---- render (one file per motion) ------------------------------------------------------------------
def render_folder(
    folder: Path,
    target: Path,
    *,
    width: int = 640,
    height: int = 480,
    camera: str = "follow",
    model_path: str | None = None,
    shadows: bool = False,
    check: bool = False,
    resume: bool = False,
) -> str:
    """Render one motion folder into ``target`` (.mp4 / .gif / .png), atomically; ``written`` or
    ``existing`` (with ``resume``)."""
    from motionref.viz.render import RenderOptions, render_motions

    if resume and target.is_file():
        return "existing"
    motion = load_motion(folder)
    flagged = None
    if check:
        from motionref.validate.physical import check_motion

        flagged = {motion.name: check_motion(motion)}
    tmp = target.with_name(f".{target.stem}.tmp-{os.getpid()}{target.suffix}")
    try:
        render_motions([motion], tmp, RenderOptions(width=width, height=height, camera=camera, model=model_path,
                                                    shadows=shadows), findings=flagged)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return "written"


def render_dataset(
    source: Path,
    out_dir: Path,
    suffix: str = ".mp4",
    *,
    width: int = 640,
    height: int = 480,
    camera: str = "follow",
    model_path: str | os.PathLike[str] | None = None,
    shadows: bool = False,
    check: bool = False,
    force: bool = False,
    resume: bool = False,
    jobs: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Outcome[str]]:
    """Render every motion of ``source`` to ``out_dir/<name><suffix>`` on the executor."""
    folders = input_folders(source)
    targets = [out_dir / f"{f.name}{suffix}" for f in folders]
    clash = existing_outputs(targets)
    if clash and not (force or resume):
        raise MotionIOError(f"{clash[0]}{f' (and {len(clash) - 1} more)' if len(clash) > 1 else ''} "
                            "already exists; use --force to overwrite or --resume to keep finished files")
    out_dir.mkdir(parents=True, exist_ok=True)
    work = partial(_on_pair, job=render_folder, width=width, height=height, camera=camera,
                   model_path=None if model_path is None else str(model_path), shadows=shadows, check=check,
                   resume=resume)
    # forkserver: a worker must not inherit this process's OpenGL state
    return run_batch(work, list(zip(folders, targets, strict=True)), names=[f.name for f in folders], jobs=jobs,
                     executor=executor, ray_address=ray_address, progress=progress, start_method="forkserver")



# ---- edit (a dataset) ------------------------------------------------------------------------------
def edit_folder(name: str, *, sources: tuple[Path, ...], out_dir: Path, op: Callable[[list[Any]], Any],
                precision: int = 6, force: bool = False) -> tuple[str, int, int, int]:
    """Edit the motion ``name`` of every dataset in ``sources`` (in play order) into
    ``out_dir/name``; returns ``(name, frames, joints, bodies)``."""
    missing = [str(src) for src in sources[1:] if not (src / name).is_dir()]
    if missing:
        raise ValueError(f"no motion {name!r} in {', '.join(missing)}")
    result = op([load_motion(src / name) for src in sources])
    result.name = name
    save_motion(result, out_dir / name, precision, force=force)
    return name, result.frames, result.num_joints, result.num_bodies


def edit_dataset(
    sources: Sequence[Path],
    out_dir: Path,
    op: Callable[[list[Any]], Any],
    *,
    precision: int = 6,
    force: bool = False,
    jobs: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Outcome[tuple[str, int, int, int]]]:
    """Apply ``op`` (a picklable edit, e.g. `motionref.edit.EditOp`) to every motion of the dataset
    ``sources[0]`` (with the motions of the same name in the other datasets, for ``concat``) into
    the dataset ``out_dir``; ``motion_summary.txt`` lists the edited motions."""
    names = [f.name for f in discover_motions(sources[0])]
    clash = existing_outputs([out_dir / n for n in names])
    if clash and not force:
        raise MotionIOError(f"{out_dir}: {len(clash)} motion folder(s) already exist "
                            f"({', '.join(c.name for c in clash[:3])}); use --force")
    work = partial(edit_folder, sources=tuple(sources), out_dir=out_dir, op=op, precision=precision, force=force)
    outcomes = run_batch(work, names, names=names, jobs=jobs, executor=executor, ray_address=ray_address,
                         progress=progress)
    summary = [o.value for o in outcomes if o.value is not None]
    if summary:
        write_file_atomically(out_dir / SUMMARY_FILE, format_summary(summary).encode())
    return outcomes
