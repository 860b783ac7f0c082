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


def run_demo(dataset: Path, out: Console, err: Console, *, force: bool = False) -> int:
    """The main job on ``dataset``: validate (C++ reader verdict + strict findings), physical
    checks, then FK + filtered velocities recomputed into ``<dataset>_fk`` (replaced only with
    ``force``) and validated again. Returns the exit code (0 when everything is clean)."""
    from rich.markup import escape
    from rich.table import Table

    from motionref.datasets import BatchOptions
    from motionref.io.folder import MotionIOError
    from motionref.jobs import fk_dataset
    from motionref.validate import validate
    from motionref.validate.physical import check_dataset

    fk_dir = dataset.parent / f"{dataset.name}_fk"
    if fk_dir.exists() and not force:
        raise MotionIOError(f"{fk_dir}: already exists (use --force to overwrite)")
    err.print(f"demo dataset copied to {dataset}")
    reports = validate(dataset)
    checks = {c.name: c for c, _ in check_dataset(dataset)}
    table = Table(title=escape(str(dataset)), title_justify="left")
    for col in ("motion", "C++ reader", "frames", "duration", "errors", "warnings", "check findings"):
        table.add_column(col, justify="left" if col in ("motion", "C++ reader", "check findings") else "right")
    for r in reports:
        check = checks.get(r.name)
        codes = sorted({f.code for f in check.findings}) if check else []
        frames = r.verdict.frames or 0
        table.add_row(escape(r.name), "loads" if r.compatible else "SKIPPED", str(frames), f"{frames / 50:.2f} s",
                      str(len(r.errors)), str(len(r.warnings)), ", ".join(codes) or "none")
    out.print(table)
    recomputed = fk_dataset(dataset, fk_dir, batch=BatchOptions(force=True))  # fk_dir was checked above
    fk_reports = validate(fk_dir)
    done = sum(o.ok for o in recomputed)
    out.print(f"recomputed FK + filtered velocities for {done} motion(s) into {escape(str(fk_dir))}")
    ok = (all(r.ok for r in reports) and all(r.ok for r in fk_reports) and done == len(recomputed)
          and not any(c.findings for c in checks.values()))
    out.print("[green]demo OK: every motion loads in the C++ reader, has no errors and passes the physical checks[/]"
              if ok else "[red]demo found problems[/]")
    return 0 if ok else 1
