"""``fk_mismatch``: do the body columns agree with forward kinematics of the joints and root?

The deployment stack trusts ``joint_pos.csv`` (IsaacLab order) and the root pose (column group 0
of ``body_pos.csv`` / ``body_quat.csv``); the other body columns feed observations (VR 3-point
targets, body-frame terms). When they disagree with FK of the joints, one of them is wrong. Two
mistakes make the typical disagreement and are diagnosed by name:

- joint angles written in MuJoCo order where IsaacLab order belongs (FK of the reordered angles
  agrees with the bodies);
- body columns labelled with the wrong IsaacLab body indexes (each column agrees with FK of a
  different body than ``metadata.txt`` says, or column group 0 is not the pelvis).

Units: positions in m, orientation errors in rad; frames are 0-based row indexes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionref.findings import Finding, format_frames
from motionref.robot import g1
from motionref.robot.kinematics import forward_kinematics
from motionref.robot.model import KinematicTree
from motionref.validate.check_findings import frame_segments

_DIAGNOSIS_FRAMES = 400
"""At most this many frames (evenly spaced among the disagreeing ones) feed the diagnosis."""


@dataclass(frozen=True)
class FKErrors:
    """Per-frame disagreement of the body columns with FK.

    ``position``: (T, B) distance (m) of each column group's position from FK of its labelled
    body (column 0, the root, is 0). ``orientation``: (T, Bq) rotation angle (rad) between each
    quaternion column and FK (sign-agnostic); columns without a labelled body are 0.
    """

    position: np.ndarray
    orientation: np.ndarray


def fk_errors(
    body_pos: np.ndarray,
    body_quat: np.ndarray,
    joint_pos: np.ndarray,
    indexes: list[int],
    tree: KinematicTree,
    root_column: int = 0,
) -> FKErrors:
    """Disagreement of (T, B, 3) ``body_pos`` / (T, Bq, 4) ``body_quat`` with FK of the joints.

    The root pose is column group ``root_column``; ``indexes`` labels the position columns (and
    the first ``min(Bq, B)`` quaternion columns) with IsaacLab body indexes.
    """
    fk_pos, fk_quat = forward_kinematics(
        body_pos[:, root_column], body_quat[:, root_column], joint_pos, list(indexes), tree
    )
    position = np.linalg.norm(body_pos - fk_pos, axis=-1)
    nq = min(body_quat.shape[1], len(indexes))
    orientation = np.zeros(body_quat.shape[:2])
    orientation[:, :nq] = _angle_between(body_quat[:, :nq], fk_quat[:, :nq])
    return FKErrors(position, orientation)


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between quaternion arrays, sign-agnostic, tolerant to non-unit input."""
    na = np.linalg.norm(a, axis=-1)
    nb = np.linalg.norm(b, axis=-1)
    dot = np.abs(np.sum(a * b, axis=-1)) / np.maximum(na * nb, 1e-12)
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def _sample(frames: np.ndarray, count: int = _DIAGNOSIS_FRAMES) -> np.ndarray:
    if len(frames) <= count:
        return frames
    return frames[np.linspace(0, len(frames) - 1, count).round().astype(np.intp)]


def check_fk(
    body_pos: np.ndarray,
    body_quat: np.ndarray,
    joint_pos: np.ndarray,
    indexes: list[int],
    tree: KinematicTree,
    position_limit: float = 0.02,
    orientation_limit: float = 0.1,
    max_findings: int = 10,
) -> list[Finding]:
    """``fk_mismatch`` findings: body columns farther than the limits from FK of joints + root.

    Args:
        body_pos: (T, B, 3) world positions (m), column group 0 = root.
        body_quat: (T, Bq, 4) world orientations (w, x, y, z), column group 0 = root.
        joint_pos: (T, 29) joint angles (rad), IsaacLab order as the file claims.
        indexes: IsaacLab body index of each column group (``metadata.txt``), first 0.
        tree: kinematic tree to run FK on.
        position_limit: m; orientation_limit: rad.
    """
    if body_pos.shape[1] < 2 and body_quat.shape[1] < 2:
        return []  # only the root: it is the FK input, nothing to compare
    errors = fk_errors(body_pos, body_quat, joint_pos, indexes, tree)
    pos_bad = errors.position > position_limit
    ang_bad = errors.orientation > orientation_limit
    bad = pos_bad.any(axis=1) | ang_bad.any(axis=1)
    if not bad.any():
        return []
    frames = body_pos.shape[0]
    bad_frames = np.flatnonzero(bad)
    sample = _sample(bad_frames)

    diagnosis = _diagnose_joint_order(body_pos, body_quat, joint_pos, indexes, tree, sample, position_limit)
    if diagnosis is None:
        diagnosis = _diagnose_body_columns(body_pos, body_quat, joint_pos, indexes, tree, sample, position_limit)
    fraction = len(bad_frames) / frames

    if diagnosis is not None:
        # a mistake in the files, not in some frames: the finding covers the whole motion
        return [_finding(errors, indexes, (0, frames - 1), len(bad_frames), frames,
                         position_limit, orientation_limit, diagnosis)]
    if fraction > 0.5:
        start, end = int(bad_frames[0]), int(bad_frames[-1])
        return [_finding(errors, indexes, (start, end), len(bad_frames), frames,
                         position_limit, orientation_limit, None)]
    findings = []
    segments = frame_segments(bad, merge_gap=5)
    for start, end in segments[:max_findings]:
        count = int(bad[start : end + 1].sum())
        findings.append(_finding(errors, indexes, (start, end), count, frames,
                                 position_limit, orientation_limit, None))
    if len(segments) > max_findings:
        rest = segments[max_findings:]
        findings.append(Finding(
            code="fk_mismatch", severity="error", frames=(rest[0][0], rest[-1][1]),
            message=f"{len(rest)} more stretches where body data disagree with FK"))
    return findings


def _finding(
    errors: FKErrors,
    indexes: list[int],
    span: tuple[int, int],
    count: int,
    frames: int,
    position_limit: float,
    orientation_limit: float,
    diagnosis: str | None,
) -> Finding:
    start, end = span
    pos = errors.position[start : end + 1]
    ang = errors.orientation[start : end + 1]
    pos_max = float(pos.max(initial=0.0))
    if pos_max > position_limit:
        what = (f"body positions disagree with FK of joint_pos and the root pose by up to "
                f"{pos_max * 100:.1f} cm (limit {position_limit * 100:.0f} cm; worst: column group "
                f"{_worst_column(pos, indexes, start)})")
        value, limit = pos_max, position_limit
    else:
        ang_max = float(ang.max(initial=0.0))
        what = (f"body orientations disagree with FK of joint_pos and the root pose by up to "
                f"{np.degrees(ang_max):.1f} deg (limit {np.degrees(orientation_limit):.1f} deg; worst: "
                f"quaternion column group {_worst_column(ang, indexes, start)})")
        value, limit = ang_max, orientation_limit
    message = f"{what} at {count} of {frames} frames ({format_frames((start, end))})"
    if diagnosis:
        message += f". {diagnosis}"
    elif count < frames:
        message += ("; elsewhere they agree: joint_pos or the body data were edited (or corrupted) "
                    "at these frames only")
    return Finding(code="fk_mismatch", severity="error", frames=span, message=message, value=value, limit=limit)


def _worst_column(errors: np.ndarray, indexes: list[int], start: int) -> str:
    """Where the (t, columns) ``errors`` of the frames from ``start`` on peak:
    ``"C = body B name, frame F"`` (column group, its labelled body, frame)."""
    frame, column = np.unravel_index(int(np.argmax(errors)), errors.shape)
    body = indexes[column]
    return f"{column} = body {body} {g1.BODY_NAMES[body]}, frame {start + frame}"


def _max_error(
    body_pos: np.ndarray, body_quat: np.ndarray, joint_pos: np.ndarray, indexes: list[int],
    tree: KinematicTree, frames: np.ndarray, root_column: int = 0,
) -> float:
    errors = fk_errors(body_pos[frames], body_quat[frames], joint_pos[frames], indexes, tree, root_column)
    return float(errors.position.max(initial=0.0))


def _diagnose_joint_order(
    body_pos: np.ndarray, body_quat: np.ndarray, joint_pos: np.ndarray, indexes: list[int],
    tree: KinematicTree, frames: np.ndarray, limit: float,
) -> str | None:
    """Does FK agree once joint_pos is read in MuJoCo order (or the map was applied backwards)?"""
    if body_pos.shape[1] < 2:
        return None
    as_given = _max_error(body_pos, body_quat, joint_pos, indexes, tree, frames)
    candidates = (
        ("MUJOCO_TO_ISAACLAB", g1.MUJOCO_TO_ISAACLAB,
         "joint_pos.csv holds the angles in MuJoCo order (depth-first) instead of IsaacLab order: "
         "write q_mj[mujoco_to_isaaclab]; joint_vel.csv is probably reordered the same way"),
        ("ISAACLAB_TO_MUJOCO", g1.ISAACLAB_TO_MUJOCO,
         "joint_pos.csv looks reordered with the wrong map (isaaclab_to_mujoco applied where "
         "mujoco_to_isaaclab belongs)"),
    )
    for name, order, text in candidates:
        fixed = _max_error(body_pos, body_quat, joint_pos[:, order], indexes, tree, frames)
        if fixed <= limit and fixed < 0.5 * as_given:
            return (f"Reading joint_pos as q[:, {name}] makes FK agree within {fixed * 100:.2f} cm: "
                    f"{text}. Joint-limit findings may follow from the same mistake")
    return None


def _best_bodies(
    body_pos: np.ndarray, joint_pos: np.ndarray, body_quat: np.ndarray, tree: KinematicTree,
    frames: np.ndarray, root_column: int,
) -> tuple[np.ndarray, np.ndarray]:
    """For each column group: the IsaacLab body whose FK path it follows best, and the max error (m)."""
    bp = body_pos[frames]
    fk_pos, _ = forward_kinematics(bp[:, root_column], body_quat[frames][:, root_column],
                                   joint_pos[frames], None, tree)
    dist = np.linalg.norm(bp[:, :, None, :] - fk_pos[:, None, :, :], axis=-1)  # (t, B, 30)
    worst = dist.max(axis=0)  # (B, 30)
    best = np.argmin(worst, axis=1)
    return best, worst[np.arange(len(best)), best]


def _diagnose_body_columns(
    body_pos: np.ndarray, body_quat: np.ndarray, joint_pos: np.ndarray, indexes: list[int],
    tree: KinematicTree, frames: np.ndarray, limit: float,
) -> str | None:
    """Do the columns hold other bodies than ``indexes`` says (or is column 0 not the pelvis)?"""
    columns = body_pos.shape[1]
    if columns < 2:
        return None
    roots = [0] + [c for c in range(1, columns) if c < body_quat.shape[1]]
    for root in roots:
        best, err = _best_bodies(body_pos, joint_pos, body_quat, tree, frames, root)
        if not np.all(err <= limit) or best[root] != 0:
            continue
        found = [int(b) for b in best]
        if found == list(indexes):
            return None
        wrong = [c for c in range(columns) if found[c] != indexes[c]]
        shown = wrong[:6]
        details = "; ".join(
            f"column group {c} is labelled {indexes[c]} {g1.BODY_NAMES[indexes[c]]} but follows "
            f"body {found[c]} {g1.BODY_NAMES[found[c]]}" for c in shown
        ) + ("; ..." if len(wrong) > len(shown) else "")
        root_note = (f" Column group {root} holds the pelvis (root) pose, but the format needs it "
                     "in column group 0." if root != 0 else "")
        return (f"The body columns are labelled with the wrong IsaacLab body indexes: {details}. "
                f"FK agrees within {float(err.max()) * 100:.2f} cm with the indexes "
                f"[{' '.join(str(b) for b in found)}] instead of metadata.txt's "
                f"[{' '.join(str(b) for b in indexes)}].{root_note} Fix metadata.txt "
                "'Body part indexes' or reorder the columns of body_*.csv")
    return None


__all__ = ["FKErrors", "check_fk", "fk_errors"]
