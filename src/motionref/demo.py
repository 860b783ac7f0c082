"""The bundled demo dataset and the ``motionref demo`` job (validate, then recompute kinematics).

`run_demo` returns a `DemoResult` and prints nothing: the command line shows its `DemoCheck` (a
table, as soon as the validation is done) and its summary.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from motionref.datasets import BatchOptions
from motionref.io.folder import MotionIOError, atomic_folder
from motionref.jobs import fk_dataset
from motionref.validate import MotionReport, validate
from motionref.validate.physical import check_dataset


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


@dataclass(frozen=True)
class DemoCheck:
    """The demo dataset validated, before its kinematics are recomputed.

    Attributes:
        dataset: the dataset folder.
        reports: one validation report per motion (C++ reader verdict + strict findings).
        check_codes: per motion name, the codes the physical checks found (sorted; empty when
            clean).
    """

    dataset: Path
    reports: tuple[MotionReport, ...]
    check_codes: Mapping[str, tuple[str, ...]]


@dataclass(frozen=True)
class DemoResult:
    """What `run_demo` did.

    Attributes:
        check: the validation of the dataset.
        fk_dir: where the recomputed dataset went (``<dataset>_fk``).
        recomputed: motions whose FK and filtered velocities were recomputed.
        ok: every motion loads in the C++ reader, has no errors and passes the physical checks,
            before and after the recomputation, and every motion was recomputed.
    """

    check: DemoCheck
    fk_dir: Path
    recomputed: int
    ok: bool


def run_demo(
    dataset: Path, *, force: bool = False, on_checked: Callable[[DemoCheck], None] | None = None
) -> DemoResult:
    """The main job on ``dataset``: validate (C++ reader verdict + strict findings), physical
    checks (passed to ``on_checked`` as soon as they are done), then FK + filtered velocities
    recomputed into ``<dataset>_fk`` (replaced only with ``force``: else `MotionIOError` before
    anything runs) and validated again."""
    fk_dir = dataset.parent / f"{dataset.name}_fk"
    if fk_dir.exists() and not force:
        raise MotionIOError(f"{fk_dir}: already exists (use --force to overwrite)")
    reports = validate(dataset)
    checks = {c.name: c for c, _ in check_dataset(dataset)}
    checked = DemoCheck(
        dataset=dataset,
        reports=tuple(reports),
        check_codes={name: tuple(sorted({f.code for f in c.findings})) for name, c in checks.items()},
    )
    if on_checked is not None:
        on_checked(checked)
    recomputed = fk_dataset(dataset, fk_dir, batch=BatchOptions(force=True))  # fk_dir was checked above
    fk_reports = validate(fk_dir)
    done = sum(o.ok for o in recomputed)
    ok = (all(r.ok for r in reports) and all(r.ok for r in fk_reports) and done == len(recomputed)
          and not any(c.findings for c in checks.values()))
    return DemoResult(check=checked, fk_dir=fk_dir, recomputed=done, ok=ok)
