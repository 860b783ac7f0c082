"""The bundled demo dataset and the ``motionref demo`` job (validate, then recompute kinematics)."""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

from rich.console import Console

from motionref.io.folder import MotionIOError, atomic_folder


def demo_dataset() -> Path:
    """Path of the demo dataset shipped inside the package (read-only: copy before editing)."""
    return Path(str(resources.files("motionref") / "data" / "demo"))


def copy_demo(target: Path, *, force: bool = False) -> Path:
    """Copy the bundled demo dataset to ``target`` (atomically); returns ``target``."""
    source = demo_dataset()
    if not source.is_dir():
        raise MotionIOError(f"{source}: the demo dataset is missing from this installation")
    with atomic_folder(target, force=force) as tmp:
        for item in sorted(source.iterdir()):
            if item.is_dir():
                shutil.copytree(item, tmp / item.name)
            else:
                shutil.copy2(item, tmp / item.name)
    return target


def run_demo(dataset: Path, out: Console, err: Console) -> int:
    """Validate the dataset, recompute FK into ``<dataset>_fk`` and validate that; exit code."""
    from motionref.io.folder import load_dataset, save_dataset
    from motionref.robot.kinematics import recompute_bodies
    from motionref.validate import validate

    err.print(f"demo dataset copied to {dataset}")
    reports = validate(dataset)
    for r in reports:
        verdict = "loads" if r.compatible else "SKIPPED"
        out.print(f"  {r.name:<24} C++ reader: {verdict:<7} frames: {r.verdict.frames}  "
                  f"errors: {len(r.errors)}  warnings: {len(r.warnings)}")
    recomputed = [recompute_bodies(m) for m in load_dataset(dataset)]
    fk_dir = dataset.parent / f"{dataset.name}_fk"
    save_dataset(recomputed, fk_dir, force=True)
    fk_reports = validate(fk_dir)
    out.print(f"recomputed FK + filtered velocities for {len(recomputed)} motion(s) into {fk_dir}")
    ok = all(r.ok for r in reports) and all(r.ok for r in fk_reports)
    out.print("[green]demo OK: every motion loads in the C++ reader and has no errors[/]" if ok
              else "[red]demo found problems[/]")
    return 0 if ok else 1
