"""The deployment stack's C++ ``MotionDataReader`` verdict, reproduced from a `FolderScan`.

The reader checks files in a fixed order and skips the motion at the first failing check. Its
frame counts come from line counts (blank lines included, header always skipped) and its value
counts from lenient cell parsing, so the verdict and the shapes it reports can differ from what a
strict parser sees. This module only answers "would the stack load it, and with which shapes".
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motionref.findings import Finding
from motionref.io.folder import FolderScan
from motionref.io.table import ReaderView


@dataclass
class ReaderVerdict:
    """What the C++ reader reports for one motion folder (counts 0 and frames None when skipped)."""

    compatible: bool
    frames: int | None = None
    joints: int = 0
    bodies: int = 0
    body_quaternions: int = 0
    smpl_joints: int = 0
    smpl_poses: int = 0
    body_part_indexes: list[int] = field(default_factory=list)
    reason: Finding | None = None
    warnings: list[Finding] = field(default_factory=list)


class _Skip(Exception):
    def __init__(self, code: str, file: str | None, message: str):
        self.finding = Finding(code, file, None, None, f"the C++ reader skips this motion: {message}")


def _view(scan: FolderScan, filename: str) -> ReaderView | None:
    """The reader's view of a file, or None when the file does not exist."""
    if filename not in scan.tables:
        return None
    table = scan.tables[filename]
    return ReaderView(0, 0) if table is None else table.reader  # unopenable: ReadCSV returns 0


def _csv3d(view: ReaderView, coords: int) -> tuple[int, int]:
    """``ReadCSV3D<coords>``: (returned frame count, number of entries stored)."""
    lines, total = view.frames, view.values
    if lines == 0:
        return 0, 0
    if lines < 0:
        # size_t(total) / size_t(-1) == 0: passes both checks, stores nothing, returns -1
        return lines, 0
    line_size = total // lines
    if line_size * lines != total:
        return 0, 0
    per_line = line_size // coords
    if per_line * coords != line_size:
        return 0, 0
    return lines, lines * per_line


def reader_verdict(scan: FolderScan) -> ReaderVerdict:
    """Predict the C++ reader's verdict and shapes for one motion folder."""
    indexes = list(scan.metadata.reader_indexes) if scan.metadata is not None else []
    if scan.metadata is not None and scan.metadata.reader_aborts:
        return ReaderVerdict(
            False,
            reason=Finding("reader_abort", "metadata.txt", scan.metadata.index_line, None,
                           "a body index is beyond int range: std::stoi throws and the C++ program aborts"),
        )
    try:
        return _verdict(scan, indexes)
    except _Skip as skip:
        return ReaderVerdict(False, reason=skip.finding)


def _verdict(scan: FolderScan, indexes: list[int]) -> ReaderVerdict:
    missing: list[str] = []
    frames = 0
    joints_pos = joints_vel = 0

    for filename in ("joint_pos.csv", "joint_vel.csv"):
        view = _view(scan, filename)
        if view is None:
            missing.append(filename)
            continue
        if view.frames > 0:
            if frames == 0:
                frames = view.frames
            elif frames != view.frames:
                raise _Skip("frame_count_mismatch", filename, f"frame count mismatch (expected {frames}, got {view.frames})")
            if filename == "joint_pos.csv":
                joints_pos = view.values // view.frames
            else:
                joints_vel = view.values // view.frames
    if joints_pos > 0 and joints_vel > 0 and joints_pos != joints_vel:
        raise _Skip("joint_count_mismatch", "joint_vel.csv",
                    f"joint counts differ between joint_pos.csv ({joints_pos}) and joint_vel.csv ({joints_vel})")
    joints = joints_pos if joints_pos > 0 else joints_vel

    bodies = body_quats = 0
    body_entries = 0
    view = _view(scan, "body_pos.csv")
    if view is None:
        missing.append("body_pos.csv")
    elif frames == 0:
        frames, body_entries = _csv3d(view, 3)
    else:
        body_frames, body_entries = _csv3d(view, 3)
        if frames != body_frames:
            raise _Skip("frame_count_mismatch", "body_pos.csv",
                        f"frame count mismatch in body_pos.csv (expected {frames}, got {body_frames})")
    if frames > 0 and body_entries > 0:
        bodies = body_entries // frames

    view = _view(scan, "body_quat.csv")
    if view is None:
        missing.append("body_quat.csv")
    else:
        quat_frames, quat_entries = _csv3d(view, 4)
        if frames == 0:
            frames = quat_frames
        elif frames != quat_frames:
            raise _Skip("frame_count_mismatch", "body_quat.csv",
                        f"frame count mismatch in body_quat.csv (expected {frames}, got {quat_frames})")
        if frames > 0:
            body_quats = quat_entries // frames

    for filename in ("body_lin_vel.csv", "body_ang_vel.csv"):
        view = _view(scan, filename)
        if view is None:
            missing.append(filename)
            continue
        vel_frames, vel_entries = _csv3d(view, 3)
        if frames != vel_frames:
            raise _Skip("frame_count_mismatch", filename,
                        f"frame count mismatch in {filename} (expected {frames}, got {vel_frames})")
        if vel_entries != frames * bodies:
            raise _Skip("body_count_mismatch", filename, f"body count differs between body_pos.csv and {filename}")

    smpl_counts = {}
    for filename in ("smpl_joint.csv", "smpl_pose.csv"):
        view = _view(scan, filename)
        smpl_counts[filename] = 0
        if view is None:
            missing.append(filename)
            continue
        smpl_frames, smpl_entries = _csv3d(view, 3)
        if frames > 0 and frames != smpl_frames:
            raise _Skip("frame_count_mismatch", filename,
                        f"frame count mismatch in {filename} (expected {frames}, got {smpl_frames})")
        if frames == 0:
            frames = smpl_frames
        if smpl_frames > 0:
            smpl_counts[filename] = smpl_entries // smpl_frames

    if frames == 0:
        raise _Skip("no_valid_data", None, "no valid data (no file with frames)")

    has_robot = joints > 0 or bodies > 0 or body_quats > 0
    has_smpl = smpl_counts["smpl_joint.csv"] > 0 or smpl_counts["smpl_pose.csv"] > 0
    warnings = []
    for filename in missing:
        is_smpl = filename.startswith("smpl_")
        if (not is_smpl and has_robot) or (is_smpl and has_smpl):
            warnings.append(Finding("missing_file", filename, None, None, f"{filename} is missing", "warning"))
    return ReaderVerdict(
        True,
        frames=frames,
        joints=joints,
        bodies=bodies,
        body_quaternions=body_quats,
        smpl_joints=smpl_counts["smpl_joint.csv"],
        smpl_poses=smpl_counts["smpl_pose.csv"],
        body_part_indexes=indexes,
        warnings=warnings,
    )
