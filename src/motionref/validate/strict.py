"""Strict findings: what would corrupt or misplace data, including what the C++ reader lets through.

``errors`` are problems that change the data the stack plays (unparsable or non-finite cells,
ragged rows, blank lines, a missing header, frame/body count mismatches, non-unit quaternions,
joint files without 29 joints, metadata indexes that do not match the body columns) or make the
reader skip the motion. ``warnings`` are what loads but may hurt later (missing metadata, index
line or recommended files; a missing ``body_quat.csv`` stops the control loop at the anchor term).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motionref.datasets import BatchOptions, run_motions
from motionref.findings import Finding
from motionref.io.folder import FolderScan, discover_motions, is_motion_folder, scan_folder
from motionref.io.layout import CSV_SPECS, METADATA_FILE, ROBOT_FILES, SPEC_BY_FILE
from motionref.validate.compat import ReaderVerdict, dataset_verdicts, reader_verdict

NUM_JOINTS = 29
NUM_BODIES = 30  # IsaacLab bodies of the G1: pelvis + one per joint
QUAT_NORM_TOLERANCE = 1e-3


@dataclass
class MotionReport:
    """Validation result for one motion folder."""

    name: str
    path: Path
    verdict: ReaderVerdict
    errors: list[Finding] = field(default_factory=list)
    warnings: list[Finding] = field(default_factory=list)

    @property
    def compatible(self) -> bool:
        return self.verdict.compatible

    @property
    def ok(self) -> bool:
        """Compatible and without errors (warnings allowed)."""
        return self.verdict.compatible and not self.errors

    def to_json(self) -> dict[str, Any]:
        v = self.verdict
        return {
            "name": self.name,
            "compatible": v.compatible,
            "frames": v.frames if v.compatible else None,
            "joints": v.joints,
            "bodies": v.bodies,
            "body_quaternions": v.body_quaternions,
            "smpl_joints": v.smpl_joints,
            "smpl_poses": v.smpl_poses,
            "body_part_indexes": list(v.body_part_indexes) if v.compatible else [],
            "errors": [f.format_json() for f in self.errors],
            "warnings": [f.format_json() for f in self.warnings],
        }


def validate_scan(scan: FolderScan) -> MotionReport:
    """Reader verdict plus strict findings for one scanned motion folder."""
    verdict = reader_verdict(scan)
    findings: list[Finding] = list(scan.findings)
    if verdict.reason is not None:
        findings.append(verdict.reason)
    # the reader's own "missing" warnings; body_quat.csv gets a more specific one below
    findings.extend(w for w in verdict.warnings if w.file != "body_quat.csv")
    for table in scan.tables.values():
        if table is not None:
            findings.extend(table.findings)
    findings.extend(_shape_findings(scan))
    findings.extend(_quaternion_findings(scan))
    findings.extend(_metadata_findings(scan))
    findings.extend(_missing_file_findings(scan))
    errors = _dedupe([f for f in findings if f.severity == "error"])
    warnings = _dedupe([f for f in findings if f.severity == "warning"])
    return MotionReport(scan.name, scan.folder, verdict, errors, warnings)


def _dedupe(findings: list[Finding]) -> list[Finding]:
    seen: set[tuple[str, str | None, int | None, int | None]] = set()
    out = []
    for f in findings:
        key = (f.code, f.file, f.line, f.column)
        if key in seen:
            continue
        seen.add(key)
        out.append(f)
    return out


def _strict_shape(scan: FolderScan, filename: str) -> tuple[int, int] | None:
    table = scan.tables.get(filename)
    if table is None or table.values is None:
        return None
    return table.values.shape  # type: ignore[return-value]


def _shape_findings(scan: FolderScan) -> list[Finding]:
    out: list[Finding] = []
    shapes = {name: _strict_shape(scan, name) for name in scan.tables}
    # frames: every strictly parsed file should agree with the first one
    frames = {name: s[0] for name, s in shapes.items() if s is not None}
    if frames:
        first_name = next(iter(frames))
        for name, n in frames.items():
            if n != frames[first_name]:
                out.append(Finding(code="frame_count_mismatch", file=name,
                                   message=f"{n} frames where {first_name} has {frames[first_name]}"))
    for name, shape in shapes.items():
        if shape is None:
            continue
        spec = SPEC_BY_FILE[name]
        rows, cols = shape
        if rows == 0:
            out.append(Finding(code="no_frames", file=name, message="the file has a header but no frames"))
        if spec.width is None:
            if cols != NUM_JOINTS and rows > 0:
                out.append(Finding(code="joint_count", file=name, line=1, message=f"{cols} joints per row; the G1 has {NUM_JOINTS}"))
        elif cols % spec.width:
            out.append(Finding(code="bad_column_count", file=name, line=1,
                               message=f"{cols} values per row is not a multiple of {spec.width}"))
    jp, jv = shapes.get("joint_pos.csv"), shapes.get("joint_vel.csv")
    if jp and jv and jp[1] != jv[1]:
        out.append(Finding(code="joint_count_mismatch", file="joint_vel.csv",
                           message=f"{jv[1]} joints where joint_pos.csv has {jp[1]}"))
    bp = shapes.get("body_pos.csv")
    for name in ("body_lin_vel.csv", "body_ang_vel.csv"):
        s = shapes.get(name)
        if bp and s and s[1] != bp[1]:
            out.append(Finding(code="body_count_mismatch", file=name,
                               message=f"{s[1] // 3} bodies where body_pos.csv has {bp[1] // 3}"))
    return out


def _quaternion_findings(scan: FolderScan) -> list[Finding]:
    table = scan.tables.get("body_quat.csv")
    if table is None or table.values is None or table.values.shape[1] % 4 or table.values.size == 0:
        return []
    q = table.values.reshape(table.values.shape[0], -1, 4)
    with np.errstate(invalid="ignore"):
        bad = np.abs(1.0 - np.linalg.norm(q, axis=-1)) > QUAT_NORM_TOLERANCE
    bad &= np.isfinite(q).all(axis=-1)
    if not bad.any():
        return []
    rows, groups = np.nonzero(bad)
    r, g = int(rows[0]), int(groups[0])
    norm = float(np.linalg.norm(q[r, g]))
    return [Finding(code="quat_not_unit", file="body_quat.csv", line=r + 2, column=4 * g + 1,
                    message=f"{int(bad.sum())} quaternions are not unit (first: body group {g}, norm {norm:.6f}; "
                    f"tolerance {QUAT_NORM_TOLERANCE})")]


def _metadata_findings(scan: FolderScan) -> list[Finding]:
    meta = scan.metadata
    has_body = any(n in scan.tables for n in ("body_pos.csv", "body_quat.csv"))
    if meta is None:
        if METADATA_FILE not in {f.file for f in scan.findings}:
            detail = " (body data present: no body-part alignment)" if has_body else ""
            return [Finding(code="missing_metadata", file=METADATA_FILE, message=f"metadata.txt is missing{detail}", severity="warning")]
        return []
    out = list(meta.findings)
    if meta.indexes is None:
        return out
    line = meta.index_line
    out_of_range = [i for i in meta.indexes if i >= NUM_BODIES]
    if out_of_range:
        out.append(Finding(code="body_index_out_of_range", file=METADATA_FILE, line=line,
                           message=f"body indexes {out_of_range} do not exist (the G1 has bodies 0..{NUM_BODIES - 1})"))
    if meta.indexes and meta.indexes[0] != 0:
        out.append(Finding(code="root_not_first", file=METADATA_FILE, line=line,
                           message=f"column group 0 is body {meta.indexes[0]}, but the stack takes group 0 as the root (pelvis, 0)"))
    if len(set(meta.indexes)) != len(meta.indexes):
        out.append(Finding(code="duplicate_body_index", file=METADATA_FILE, line=line, message="a body index is listed twice", severity="warning"))
    bp = _strict_shape(scan, "body_pos.csv")
    if bp is not None and bp[1] % 3 == 0 and len(meta.indexes) != bp[1] // 3:
        out.append(Finding(code="metadata_index_count", file=METADATA_FILE, line=line,
                           message=f"{len(meta.indexes)} body indexes but body_pos.csv has {bp[1] // 3} column groups"))
    bq = _strict_shape(scan, "body_quat.csv")
    if bq is not None and bq[1] % 4 == 0 and len(meta.indexes) != bq[1] // 4:
        out.append(Finding(code="metadata_quat_index_count", file=METADATA_FILE, line=line,
                           message=f"{len(meta.indexes)} body indexes but body_quat.csv has {bq[1] // 4} column groups "
                           "(allowed by the format; the indexes describe body_pos.csv)", severity="warning"))
    frames = next((s[0] for s in (_strict_shape(scan, n) for n in scan.tables) if s is not None), None)
    if meta.timesteps is not None and frames is not None and meta.timesteps != frames:
        out.append(Finding(code="metadata_timesteps", file=METADATA_FILE,
                           message=f"'Total timesteps: {meta.timesteps}' but the files hold {frames} frames", severity="warning"))
    return out


def _missing_file_findings(scan: FolderScan) -> list[Finding]:
    present = set(scan.tables)
    has_robot = bool(present & set(ROBOT_FILES))  # missing others: the reader's own warnings
    if not has_robot:
        return []
    out = []
    if "body_quat.csv" not in present:
        out.append(Finding(code="missing_body_quat", file="body_quat.csv",
                           message="body_quat.csv is missing: the motion loads, but the control loop stops when it "
                           "gathers the anchor-orientation observation (most policies need it)", severity="warning"))
    return out


def validate_folder(folder: str | os.PathLike[str]) -> MotionReport:
    """Validate one motion folder."""
    return validate_scan(scan_folder(folder))


def apply_dataset_verdicts(reports: list[MotionReport]) -> list[MotionReport]:
    """The dataset-level step: when one motion aborts the C++ reader (`ReaderVerdict.aborts`),
    no motion of the dataset loads, so every other report becomes not compatible with a
    ``dataset_aborted`` error naming the aborting motion (see `dataset_verdicts`). New reports
    are returned; the inputs are not modified."""
    verdicts = dataset_verdicts({r.name: r.verdict for r in reports})
    out = []
    for r in reports:
        v = verdicts[r.name]
        if v is r.verdict:
            out.append(r)
            continue
        errors = [v.reason, *r.errors] if v.reason is not None else list(r.errors)
        out.append(MotionReport(r.name, r.path, v, errors, list(r.warnings)))
    return out


def validate(
    path: str | os.PathLike[str],
    batch: BatchOptions = BatchOptions(),
    progress: Callable[[str], None] | None = None,
) -> list[MotionReport]:
    """Validate a dataset folder (every motion, sorted by name) or a single motion folder.

    For a dataset the reports are the reader's verdict on the whole dataset: a motion that
    aborts the C++ program makes every motion not compatible (`apply_dataset_verdicts`).
    ``batch`` runs the motions on its executor (same reports whatever runs them);
    ``progress(name)`` is called per motion.
    """
    path = Path(path)
    folders = [path] if is_motion_folder(path) else discover_motions(path)
    outcomes = run_motions(validate_folder, folders, [f.name for f in folders], batch, progress)
    reports = [o.value if o.value is not None else unreadable_report(f, o.error or "")
               for f, o in zip(folders, outcomes, strict=True)]
    return apply_dataset_verdicts(reports)


def unreadable_report(folder: Path, why: str) -> MotionReport:
    """The report of a motion folder that could not be read at all (permissions, I/O)."""
    finding = Finding(code="unreadable", message=f"cannot read the motion folder: {why}")
    return MotionReport(folder.name, folder, ReaderVerdict(False, reason=finding), errors=[finding])


__all__ = ["CSV_SPECS", "MotionReport", "apply_dataset_verdicts", "validate", "validate_folder", "validate_scan"]
