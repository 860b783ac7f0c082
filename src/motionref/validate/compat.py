"""The deployment stack's C++ ``MotionDataReader`` verdict, reproduced from a `FolderScan`.

The reader checks files in a fixed order and skips the motion at the first failing check. Its
frame counts come from line counts (blank lines included, header always skipped) and its value
counts from lenient cell parsing, so the verdict and the shapes it reports can differ from what a
strict parser sees. This module only answers "would the stack load it, and with which shapes".

Two inputs make the reader throw an exception nothing catches, so the deployment program aborts
while loading and *no* motion of the dataset loads: a metadata body index beyond ``int`` range
(``std::stoi`` throws ``std::out_of_range``) and a 0-byte 3-D CSV that sets the frame count to -1
(``resize(size_t(-1))`` throws ``std::length_error``). `reader_verdict` reports such a motion with
a ``reader_abort`` reason (`ReaderVerdict.aborts`); `dataset_verdicts` then turns every other
motion of the dataset into "not loaded" (``dataset_aborted``), as the stack would.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from motionref.findings import Finding
from motionref.io.folder import FolderScan
from motionref.io.table import ReaderView

ABORT_CODE = "reader_abort"  #: the motion aborts the whole C++ program
DATASET_ABORTED_CODE = "dataset_aborted"  #: not loaded because another motion aborts the program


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
    #: the uncaught C++ exception when this motion aborts the reader (e.g. ``std::length_error``)
    abort_exception: str | None = None
    #: for a motion not loaded only because another motion aborts the reader: its own verdict
    standalone: ReaderVerdict | None = None

    @property
    def aborts(self) -> bool:
        """True when loading this motion aborts the whole C++ program (so the dataset loads nothing)."""
        return self.abort_exception is not None



class _Skip(Exception):
    def __init__(self, code: str, file: str | None, message: str):
        self.finding = Finding(code=code, file=file, message=f"the C++ reader skips this motion: {message}")


class _Abort(Exception):
    def __init__(self, file: str | None, line: int | None, exception: str, message: str):
        self.exception = exception
        self.finding = Finding(code=ABORT_CODE, file=file, line=line,
                               message=f"{message}; nothing catches it: the C++ program aborts, so no motion of "
                               "this dataset loads")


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
    try:
        if scan.metadata is not None and scan.metadata.reader_aborts:
            raise _Abort("metadata.txt", scan.metadata.index_line, "std::out_of_range",
                         "a body part index does not fit an int: std::stoi throws std::out_of_range")
        return _verdict(scan, indexes)
    except _Skip as skip:
        return ReaderVerdict(False, reason=skip.finding)
    except _Abort as abort:
        return ReaderVerdict(False, reason=abort.finding, abort_exception=abort.exception)


def dataset_verdicts(verdicts: Mapping[str, ReaderVerdict]) -> dict[str, ReaderVerdict]:
    """The reader's verdicts for a whole dataset, from each motion's own `reader_verdict`.

    When any motion aborts the reader, the program terminates while loading: the aborting
    motions keep their ``reader_abort`` reason and every other motion becomes not loaded, with a
    ``dataset_aborted`` reason naming the aborting motion(s) (its own verdict kept in
    ``standalone``). Otherwise the verdicts are returned unchanged. Pure: the inputs are not modified.
    """
    aborting = [name for name, v in verdicts.items() if v.aborts]
    if not aborting:
        return dict(verdicts)
    causes = ", ".join(f"'{name}' ({_where(verdicts[name])})" for name in aborting)
    plural = "s" if len(aborting) > 1 else ""
    out: dict[str, ReaderVerdict] = {}
    for name, v in verdicts.items():
        if v.aborts:
            out[name] = v
            continue
        reason = Finding(code=DATASET_ABORTED_CODE,
                         message=f"not loaded: the C++ reader aborts the whole program on motion{plural} {causes}, "
                         "so no motion of this dataset loads")
        out[name] = ReaderVerdict(False, reason=reason, standalone=v)
    return out


def _where(verdict: ReaderVerdict) -> str:
    where = verdict.reason.where() if verdict.reason is not None else ""
    return ": ".join(p for p in (where, verdict.abort_exception) if p)


def _verdict(scan: FolderScan, indexes: list[int]) -> ReaderVerdict:
    missing: list[str] = []
    frames = 0
    source: str | None = None  # the file that set the frame count (for the -1 abort)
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
        source = "body_pos.csv"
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
            frames, source = quat_frames, "body_quat.csv"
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
            frames, source = smpl_frames, filename
        if smpl_frames > 0:
            smpl_counts[filename] = smpl_entries // smpl_frames

    if frames == 0:
        raise _Skip("no_valid_data", None, "no valid data (no file with frames)")
    if frames < 0:
        # only a file with no line at all gives -1 (a 0-byte file, or a directory): the checks
        # above let it through, the frame count becomes -1 and the per-frame buffer resize throws
        table = scan.tables.get(source) if source is not None else None
        empty = table is not None and any(f.code == "empty_file" for f in table.findings)
        what = "is empty (0 bytes, not even a header line)" if empty else "yields no line at all"
        raise _Abort(source, None, "std::length_error",
                     f"{source} {what}: the reader counts -1 frames and resize(size_t(-1)) throws std::length_error")

    has_robot = joints > 0 or bodies > 0 or body_quats > 0
    has_smpl = smpl_counts["smpl_joint.csv"] > 0 or smpl_counts["smpl_pose.csv"] > 0
    warnings = []
    for filename in missing:
        is_smpl = filename.startswith("smpl_")
        if (not is_smpl and has_robot) or (is_smpl and has_smpl):
            warnings.append(Finding(code="missing_file", file=filename, message=f"{filename} is missing", severity="warning"))
    for filename, count, expected, what in (("smpl_joint.csv", smpl_counts["smpl_joint.csv"], 24, "joints"),
                                            ("smpl_pose.csv", smpl_counts["smpl_pose.csv"], 21, "poses")):
        if count and count != expected:
            warnings.append(Finding(
                code="smpl_count", file=filename, severity="warning",
                message=f"{filename} has {count} SMPL {what} a row; the stack's SMPL terms read {expected} "
                        f"({3 * expected} values a frame) with the file's stride, so they misalign silently"))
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
