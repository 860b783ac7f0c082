"""Conventions a file does not state, decided from its data — with the evidence and its margin.

Each decision returns a note that says what was decided and why, with the runner-up's score,
e.g. ``root quaternion w x y z: pelvis upright at frame 0 (tilt 1 deg) vs 180 deg read as x y z
w``. When the evidence does not separate the candidates, a `SourceError` names the option that
settles it. Nothing here guesses silently.

- `decide_quat_order`: headerless CSV root quaternions (LAFAN1 x y z w vs Kimodo w x y z), by
  the pelvis tilt at frame 0, the supporting foot staying put, the clip not being upside down,
  and (last) the walking direction relative to the heading.
- `decide_layout`: which known joint layout (`motionref.robot.layouts`) a joint array is in,
  by per-joint rotation axes a file stores (HumanoidVerse ``pose_aa``), joint limits and self
  collision of each candidate reading, and the source's signature keys.
- `frame_rate_from_name`: a frame rate written in a file or folder name (``_60hz``, ``120fps``,
  ``@30``).
- `frame_rate_from_sibling` / `frame_rate_from_card`: a rate stated by a same-stem sibling file
  (same folder, or a sibling folder of the parent: ``retarget/walk.csv`` and
  ``training/walk.npz``) or by a dataset card (``DATASET_CARD.md``, ``README*``) in the folder
  or up to three parents that states exactly one rate; `stated_quat_order`: the root quaternion
  order a same-stem sibling states (what ``export --to lafan-csv`` writes beside each file).

Angles in the notes are degrees, distances millimetres or metres as labelled.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from motionref import quat
from motionref.errors import SourceError
from motionref.robot import g1
from motionref.robot.contact import lowest_foot_height
from motionref.robot.layouts import JointLayout, layouts_with

if TYPE_CHECKING:
    from motionref.validate.self_collision import SelfCollisionChecker

UPRIGHT_LIMIT_DEG = 60.0
"""A pelvis tilted more than this from vertical at frame 0 is not a pose a clip starts from."""

EVIDENCE_FRAMES = 120
"""Frames (evenly spaced) evaluated per candidate reading."""

LIMIT_EXCESS = 0.05
"""rad beyond a joint limit for a frame to count against a reading."""

COLLISION_DEPTH = 0.01
"""m of link interpenetration for a frame to count against a reading."""


def tilt_deg(root_quat: np.ndarray) -> np.ndarray:
    """Angle (deg) between the pelvis z axis and world +Z of (..., 4) w x y z quaternions."""
    q = quat.normalize(root_quat)
    cos = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _sample(frames: int, count: int = EVIDENCE_FRAMES) -> np.ndarray:
    return np.unique(np.linspace(0, frames - 1, min(frames, count)).round().astype(int))


# ---- root quaternion order ---------------------------------------------------------------------
QUAT_ORDERS = {"xyzw": "x y z w", "wxyz": "w x y z"}


@dataclass(frozen=True)
class _QuatReading:
    order: str
    tilt0: float
    """Pelvis tilt (deg) at frame 0."""
    median_tilt: float
    """Median pelvis tilt (deg) over the clip."""
    slide: float | None
    """Median horizontal speed (m/s) of the lower foot: ~0 when the supporting foot stays put."""
    forward: float
    """Share of the horizontal root travel along the pelvis heading, over upright frames
    (-1 backwards .. 1 forwards)."""
    travel: float
    """Horizontal root travel (m) over upright frames."""


MOVING_SPEED = 0.1
"""m/s of the pelvis (horizontal), or `MOVING_TURN` rad/s, for a frame to show foot evidence."""
MOVING_TURN = 0.3


def _moving_frames(root_pos: np.ndarray, raw: np.ndarray, fps: float) -> np.ndarray:
    """Frame steps (t -> t+1) in which the pelvis moves or turns. The same under both quaternion
    readings: the angle between two quaternions does not depend on the component order."""
    speed = np.linalg.norm(np.diff(root_pos[:, :2], axis=0), axis=1) * fps
    q = quat.normalize(raw)
    dot = np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0.0, 1.0)
    turn = 2.0 * np.arccos(dot) * fps
    return np.flatnonzero((speed > MOVING_SPEED) | (turn > MOVING_TURN))


def _foot_slide(root_pos: np.ndarray, q: np.ndarray, joints_il: np.ndarray, fps: float,
                moving: np.ndarray) -> float | None:
    """Median horizontal speed (m/s) of the lower foot over the ``moving`` frame steps."""
    from motionref.robot.contact import foot_contact_centres

    if moving.size < 10:
        return None
    centres = foot_contact_centres(root_pos, q, joints_il)  # (T, 2, 4, 3)
    feet = centres.mean(axis=2)  # (T, 2, 3)
    lower = np.argmin(centres[..., 2].min(axis=2), axis=1)  # (T,)
    step = feet[moving + 1, lower[moving], :2] - feet[moving, lower[moving], :2]
    return float(np.median(np.linalg.norm(step, axis=1)) * fps)


def _quat_reading(order: str, root_pos: np.ndarray, raw: np.ndarray, joints_il: np.ndarray | None,
                  fps: float, world: np.ndarray | None = None) -> _QuatReading:
    moving = _moving_frames(root_pos, raw, fps)
    q = quat.normalize(quat.from_xyzw(raw) if order == "xyzw" else raw)
    if world is not None:
        q = quat.mul(world, q)
    tilt = tilt_deg(q)
    slide = None if joints_il is None else _foot_slide(root_pos, q, joints_il, fps, moving)
    upright = np.flatnonzero(tilt[:-1] < 45.0)
    step = np.diff(root_pos[:, :2], axis=0)[upright]
    travel = float(np.linalg.norm(step, axis=1).sum())
    heading = quat.heading(q[upright])
    along = step[:, 0] * np.cos(heading) + step[:, 1] * np.sin(heading)
    forward = float(along.sum() / travel) if travel > 0 else 0.0
    return _QuatReading(order, float(tilt[0]), float(np.median(tilt)), slide, forward, travel)


def looks_y_up(root_pos: np.ndarray) -> bool:
    """True when a root trajectory (T, 3) (m) keeps its height in y: a steady standing height
    (0.3..2 m) in y while the median z stays within 0.15 m of 0 — a Y-up source, whatever its
    quaternions say."""
    if root_pos.shape[0] == 0:
        return False
    z, y = root_pos[:, 2], root_pos[:, 1]
    med_y = float(np.median(y))
    return bool(abs(float(np.median(z))) < 0.15 and 0.3 < abs(med_y) < 2.0
                and float(np.std(y)) < 0.2 * abs(med_y))


_Y_TO_Z = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.array(math.pi / 2))


def decide_quat_order(root_pos: np.ndarray, raw_quat: np.ndarray, what: str, *,
                      options_hint: str, up_axis: str = "auto", joints_il: np.ndarray | None = None,
                      fps: float = 30.0) -> tuple[str, str]:
    """The order (``xyzw`` or ``wxyz``) of (T, 4) root quaternion columns, and the decision note.

    ``root_pos`` (T, 3) m, world; ``joints_il`` (T, 29) rad, IsaacLab order (None: no foot
    evidence); ``fps`` the clip's rate (Hz, for speeds). Evidence in turn:

    1. the pelvis tilt at frame 0: a clip starts from a pose a robot can hold (at most 60 deg),
       the other reading at least 30 deg more;
    2. the supporting foot while the pelvis moves or turns: read right, the lower foot stays put
       (median horizontal speed at most 0.25 m/s); read wrong, the body is turned about the
       pelvis and the feet slide (at least 0.5 m/s and 3x as fast). Walking backwards does not
       fool it;
    3. upside down over the clip: one reading's median tilt at most 30 deg, the other's at least
       120 (read wrong, an upright clip facing +x (w x y z data) or -x (x y z w data) is upside
       down). Not a smaller margin: read wrong, a fall to the side can look upright;
    4. the walking direction, for clips no foot evidence decides (no 29 joints, or nothing moves
       the feet): the pelvis faces where it travels (upright frames; 0.5 m or more, 0.2 m in either reading) in one
       reading (50%+ of the travel forward) and walks backwards (20%+) in the other.

    1-3 must agree (else refused); 4 counts only without them. ``options_hint`` names the
    options that settle it; a `SourceError` carries it when no evidence separates the orders (e.g. standing still, facing +x under one reading and -x under
    the other). A Y-up source (``up_axis`` ``y``, or ``auto`` and a root trajectory that
    `looks_y_up`) is weighed with +Y up.
    """
    root_pos = np.asarray(root_pos, dtype=np.float64)
    raw_quat = np.asarray(raw_quat, dtype=np.float64)
    if root_pos.size and max(abs(float(np.median(root_pos[:, 2]))), abs(float(np.median(root_pos[:, 1])))) > 3.0:
        root_pos = root_pos * 0.01  # centimetres (refused later unless --length-unit): weigh in metres
    world = None
    if up_axis == "y" or (up_axis == "auto" and looks_y_up(root_pos)):
        root_pos = quat.rotate(_Y_TO_Z, root_pos)
        world = _Y_TO_Z
    if joints_il is not None and (joints_il.ndim != 2 or joints_il.shape != (root_pos.shape[0], g1.NUM_JOINTS)
                                  or not np.all(np.isfinite(joints_il))):
        joints_il = None
    if not (np.all(np.isfinite(root_pos)) and np.all(np.isfinite(raw_quat))):
        raise SourceError(f"{what}: NaN or infinite values in the root columns")
    a, b = (_quat_reading(o, root_pos, raw_quat, joints_il, fps, world) for o in ("xyzw", "wxyz"))

    def label(r: _QuatReading) -> str:
        return QUAT_ORDERS[r.order]

    strong: list[tuple[str, str]] = []  # (order, note) of each decisive piece of evidence
    for first, second in ((a, b), (b, a)):
        if first.tilt0 <= UPRIGHT_LIMIT_DEG and second.tilt0 >= first.tilt0 + 30.0:
            strong.append((first.order, f"root quaternion {label(first)}: pelvis upright at frame 0 (tilt "
                                        f"{first.tilt0:.0f} deg) vs {second.tilt0:.0f} deg read as {label(second)}"))
    if a.slide is not None and b.slide is not None:
        for first, second in ((a, b), (b, a)):
            if first.slide <= 0.25 and second.slide >= max(0.5, 3.0 * first.slide):
                strong.append((first.order, (
                    f"root quaternion {label(first)}: the supporting foot stays put (median "
                    f"{first.slide:.2f} m/s; pelvis tilt {first.tilt0:.0f} deg at frame 0) vs sliding at "
                    f"{second.slide:.2f} m/s read as {label(second)}")))
    for first, second in ((a, b), (b, a)):
        if first.median_tilt <= 30.0 and second.median_tilt >= 120.0:
            strong.append((first.order, (
                f"root quaternion {label(first)}: pelvis upright over the clip (median tilt "
                f"{first.median_tilt:.0f} deg) vs upside down ({second.median_tilt:.0f} deg) read as {label(second)}")))
    if strong:
        orders = {order for order, _ in strong}
        if len(orders) == 1:
            return strong[0]
        raise SourceError(
            f"{what}: the data contradicts itself on the root quaternion order: "
            f"{'; '.join(note for _, note in strong)}; {options_hint}")
    if max(a.travel, b.travel) >= 0.5 and min(a.travel, b.travel) >= 0.2:
        for first, second in ((a, b), (b, a)):
            if first.forward >= 0.5 and second.forward <= -0.2:
                return first.order, (
                    f"root quaternion {label(first)}: the pelvis faces where it travels ({first.forward:.0%} of "
                    f"{first.travel:.1f} m along its heading; tilt {first.tilt0:.0f} deg at frame 0) vs "
                    f"{second.forward:.0%} (backwards) read as {label(second)}")

    def shown(r: _QuatReading) -> str:
        slide = "" if r.slide is None else f", supporting foot {r.slide:.2f} m/s"
        return f"read as {label(r)} the pelvis tilts {r.tilt0:.0f} deg at frame 0{slide}"

    raise SourceError(
        f"{what}: cannot tell the root quaternion order from the data ({shown(a)}; {shown(b)}); "
        f"{options_hint}"
    )


# ---- joint layouts -----------------------------------------------------------------------------
@dataclass(frozen=True)
class LayoutHints:
    """What a file tells about its joint layout besides the angles.

    ``axes``: the rotation axis (``x``/``y``/``z``, or ``?`` when unknown) of each column, e.g.
    from HumanoidVerse ``pose_aa``; ``signature``: (layout name, why) of a source whose keys
    identify its robot config; ``stated``: the layout the format documents (for a column count
    it fixes); ``root_pos`` / ``root_quat`` (T, 3) m, (T, 4) w x y z for self-collision and body
    positions; ``body_names`` / ``body_pos_local`` (L names, (T, L, 3) m): link positions the file
    stores relative to the root, in the root frame (GMR ``link_body_list`` / ``local_body_pos``),
    compared with FK of each candidate reading (``body_from`` names them in the note).
    """

    axes: str | None = None
    axes_from: str = ""
    signature: tuple[str, str] | None = None
    stated: JointLayout | None = None
    stated_by: str = "the format's order"
    root_pos: np.ndarray | None = None
    root_quat: np.ndarray | None = None
    body_names: tuple[str, ...] | None = None
    body_pos_local: np.ndarray | None = None
    body_from: str = ""


def _body_residual(layout: JointLayout, values: np.ndarray, hints: LayoutHints, pick: np.ndarray) -> float | None:
    """Median over frames of the worst link distance (m) between the file's root-frame link
    positions and FK of ``layout``'s reading, or None when the hints hold no usable links."""
    from motionref.robot.kinematics import forward_kinematics

    if hints.body_names is None or hints.body_pos_local is None or hints.root_quat is None:
        return None
    local = np.asarray(hints.body_pos_local, dtype=np.float64)
    pairs = [(i, g1.BODY_INDEX[n]) for i, n in enumerate(hints.body_names) if n in g1.BODY_INDEX and g1.BODY_INDEX[n]]
    if local.ndim != 3 or local.shape[0] != values.shape[0] or local.shape[1] != len(hints.body_names) or not pairs:
        return None
    root_quat = quat.normalize(np.asarray(hints.root_quat)[pick])
    zero = np.zeros((len(pick), 3))
    fk, _ = forward_kinematics(zero, root_quat, layout.to_isaaclab(values[pick]), [b for _, b in pairs])
    rel = quat.rotate_inverse(root_quat[:, None], fk)
    err = np.linalg.norm(local[pick][:, [i for i, _ in pairs]] - rel, axis=-1)
    return float(np.median(err.max(axis=1)))


def axes_from_pose_aa(pose_aa: np.ndarray, dof: np.ndarray) -> str | None:
    """Per-column rotation axes from HumanoidVerse ``pose_aa`` (T, 1 + N + extra, 3) and ``dof`` (T, N).

    ``pose_aa[:, 1 + k]`` is joint k's axis times its angle; the axis is read at the frame of the
    largest angle. ``?`` where a joint never moves; None when the shapes do not fit.
    """
    pose_aa = np.asarray(pose_aa, dtype=np.float64)
    dof = np.asarray(dof, dtype=np.float64)
    if pose_aa.ndim != 3 or pose_aa.shape[2] != 3 or dof.ndim != 2 or pose_aa.shape[0] != dof.shape[0] \
            or pose_aa.shape[1] < dof.shape[1] + 1 or dof.shape[0] == 0:
        return None
    out = []
    for k in range(dof.shape[1]):
        frame = int(np.argmax(np.abs(dof[:, k])))
        angle = dof[frame, k]
        vec = pose_aa[frame, 1 + k]
        if abs(angle) < 1e-3 or not np.all(np.isfinite(vec)):
            out.append("?")
            continue
        axis = vec / angle
        main = int(np.argmax(np.abs(axis)))
        out.append("xyz"[main] if abs(abs(axis[main]) - 1.0) < 0.05 else "?")
    return "".join(out)


@dataclass(frozen=True)
class _Reading:
    layout: JointLayout
    limit_share: float
    collision_share: float | None

    @property
    def bad(self) -> float:
        return max(self.limit_share, self.collision_share or 0.0)

    def describe(self) -> str:
        text = f"{self.limit_share:.0%} of frames beyond joint limits"
        if self.collision_share is not None:
            text += f", {self.collision_share:.0%} in self-collision"
        return text


@lru_cache(maxsize=1)
def _collision_checker() -> SelfCollisionChecker:
    """One self-collision checker per process (compiling the model takes a few ms)."""
    from motionref.validate.self_collision import SelfCollisionChecker

    return SelfCollisionChecker(COLLISION_DEPTH)


def _collision_share(joints: np.ndarray, root_pos: np.ndarray | None, root_quat: np.ndarray | None) -> float:
    """Share of the frames in which non-adjacent links interpenetrate by more than 1 cm."""
    result = _collision_checker().run(joints, root_pos, root_quat)
    hit = np.zeros(joints.shape[0], dtype=bool)
    for depth in result.depth.values():
        hit |= depth > 0
    return float(hit.mean()) if hit.size else 0.0


def _reading(layout: JointLayout, values: np.ndarray, hints: LayoutHints, pick: np.ndarray,
             collisions: bool) -> _Reading:
    joints = layout.to_isaaclab(values[pick])
    lo, hi = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    excess = np.maximum(lo - joints, joints - hi).max(axis=1)
    limit_share = float((excess > LIMIT_EXCESS).mean())
    share = None
    if collisions:
        root_pos = None if hints.root_pos is None else hints.root_pos[pick]
        root_quat = None if hints.root_quat is None else hints.root_quat[pick]
        share = _collision_share(joints, root_pos, root_quat)
    return _Reading(layout, limit_share, share)


class NotG1Error(SourceError):
    """The joint values fit no G1 layout, or their count is another robot's: the whole file is
    refused once (not motion by motion), and never with advice to name the columns."""


OTHER_ROBOTS: dict[int, str] = {19: "Unitree H1 (19 DoF: 5 per leg, 1 torso, 4 per arm)"}
"""Joint counts no G1 layout has that are another humanoid's."""

NOT_G1_SHARE = 0.9
"""Share of frames beyond the G1's joint limits, under every candidate layout, that refuses a file
as not a G1 (a G1 clip read in its right layout stays far below it — the real G1 files here at most
a few percent — while a Unitree H2 clip with the same 36 columns breaks them in 97% of frames)."""

TALL_PELVIS = 0.93
"""Median pelvis height (m) above which a clip whose joints also fit no G1 layout is named as a
taller robot's (a G1 stands at about 0.76-0.79 m; a Unitree H2 at about 0.99 m)."""


def _not_g1(what: str, readings: Sequence[_Reading], hints: LayoutHints) -> NotG1Error:
    shown = "; ".join(f"{r.limit_share:.0%} as {r.layout.name}" for r in readings)
    text = f"{what}: not a Unitree G1 motion: the joint values fit no G1 layout (frames beyond the G1's joint limits: {shown})"
    if hints.root_pos is not None and len(hints.root_pos):
        height = float(np.median(np.asarray(hints.root_pos)[:, 2]))
        text += f"; the pelvis stands at {height:.2f} m (median) where a G1's stands at about {g1.STANDING_PELVIS_HEIGHT:.2f} m"
        if height >= TALL_PELVIS:
            text += ": a taller robot, such as a Unitree H2"
    return NotG1Error(text + "; nothing converted (motionref reads G1 motions only)")


FLOOR_CLEARANCE = 0.1
"""m: a clip in which the G1's lowest foot point, by FK of its joints under the file's pelvis,
comes within this of the floor (z = 0) in any frame stands on the floor: a G1 motion, however it
jumps, climbs, crouches or lies (the real G1 files here reach -0.08 .. 0 m)."""

TALL_RATIO = 1.15
"""Pelvis height over the height a G1 with the same joint angles stands at (FK, pelvis to its
lowest sole), median over the straight-legged frames, from which a clip whose feet never reach the
floor is a taller robot's (a Unitree H2 with G1-like joint values: 0.99 / 0.79 = 1.25)."""

STRAIGHT_SHARE = 0.2
"""Share of frames whose legs stand near straight (the G1's pelvis-to-sole height at least 90% of
its standing one) a clip needs for the pelvis height test (sitting and lying clips have fewer)."""


def check_standing_height(root_pos: np.ndarray, root_quat: np.ndarray, joints_il: np.ndarray, what: str) -> None:
    """Refuse (`NotG1Error`) a clip whose joint values fit the G1 but whose pelvis stands too high
    for them: the height a G1 with these joint angles stands at (FK from the pelvis to the lowest
    foot contact point) against the file's pelvis height above the floor (z = 0, Z up, metres).

    Refused only when every test agrees: the G1's feet come within `FLOOR_CLEARANCE` of the floor
    in no frame (a jump, a box, a crouch or lying down all touch it somewhere); at least
    `STRAIGHT_SHARE` of the frames stand on near-straight legs, where the pelvis is `TALL_RATIO`
    times the G1's height or more (median); and the gap grows with the leg height, as a taller
    robot's does, rather than staying constant, as a raised floor's does (when the leg height
    varies by 10 cm or more; a clip that only stands cannot tell the two, and is refused).
    """
    pick = _sample(root_pos.shape[0], 4 * EVIDENCE_FRAMES)
    z = np.asarray(root_pos, dtype=np.float64)[pick, 2]
    q = quat.normalize(np.asarray(root_quat, dtype=np.float64)[pick])
    height = -lowest_foot_height(np.zeros((len(pick), 3)), q, np.asarray(joints_il, dtype=np.float64)[pick])
    clearance = z - height
    if not clearance.size or float(clearance.min()) <= FLOOR_CLEARANCE:
        return
    straight = height >= 0.9 * g1.STANDING_PELVIS_HEIGHT
    if straight.mean() < STRAIGHT_SHARE:
        return
    ratio = float(np.median(z[straight] / height[straight]))
    if ratio < TALL_RATIO:
        return
    if float(np.ptp(height)) >= 0.1:
        offset_residual = float(np.sqrt(np.mean((clearance - np.median(clearance)) ** 2)))
        scale_residual = float(np.sqrt(np.mean((z - ratio * height) ** 2)))
        if offset_residual < scale_residual:
            return  # a constant gap: a G1 on a raised floor
    standing = float(np.median(z[straight]))
    g1_height = float(np.median(height[straight]))
    text = (f"{what}: not a Unitree G1 motion: the joint values fit the G1, but on straight legs the pelvis "
            f"stands {standing:.2f} m above the floor (median) where a G1 with these joint angles stands "
            f"{g1_height:.2f} m (FK, pelvis to sole; {ratio:.2f}x), and its feet stay "
            f"{float(clearance.min()):.2f} m or more above the floor (z = 0) in every frame")
    if standing >= TALL_PELVIS:
        text += ": a taller robot, such as a Unitree H2 (pelvis ~0.99 m standing)"
    raise NotG1Error(text + "; nothing converted (motionref reads G1 motions only; a G1 clip on a raised "
                     "floor: lower its root z)")


def _options_text(width: int, candidates: Sequence[JointLayout]) -> str:
    names = " or ".join(f"--layout {c.name}" for c in candidates)
    return (f"pass {names + ', or ' if names else ''}--joint-names FILE (one G1 joint name per column, "
            f"in column order; `motionref layouts` lists the known layouts)")


def decide_layout(values: np.ndarray, what: str, hints: LayoutHints) -> tuple[JointLayout, str]:
    """The known layout of (T, N) joint columns, and the decision note (or a `SourceError`).

    Candidates are the layouts of N columns. One the format states (``hints.stated``) is taken
    unless its reading breaks the joint limits in 30%+ of the frames while another stays within
    them (then refused). Otherwise, in turn: per-column axes (a candidate matching every known
    axis, the runner-up fewer); link positions the file stores (FK within 80 mm, the runner-up
    at least 150 mm and 3x farther); joint limits and self-collision (the best reading at most 25% of
    frames off, the runner-up at least 30% and 3x as many); the source signature, when the
    readings do not contradict it. A column count with one known layout the format does not
    state is refused with the option naming it (it is too easy to be another layout of N).
    """
    width = values.shape[1]
    candidates = layouts_with(width)
    if not candidates:
        from motionref.robot.layouts import known_widths

        if width in OTHER_ROBOTS:
            raise NotG1Error(
                f"{what}: not a Unitree G1 motion: {width} joint columns is the joint count of a "
                f"{OTHER_ROBOTS[width]}, and no G1 layout has {width} (known: "
                f"{', '.join(map(str, known_widths()))}); nothing converted (motionref reads G1 motions only)")
        raise SourceError(
            f"{what}: found {width} joint columns; known layouts have "
            f"{', '.join(map(str, known_widths()))} columns. Name the {width} columns with --joint-names FILE "
            "(one G1 joint name per line, in column order, e.g. left_hip_pitch_joint); unknown names are dropped"
        )
    pick = _sample(values.shape[0])
    stated = hints.stated
    if stated is not None and stated.width == width:
        others = [c for c in candidates if c is not stated]
        if not others:
            return stated, f"joints: {stated.name} ({hints.stated_by})"
        if hints.axes is not None and len(hints.axes) == width:
            known = [i for i, a in enumerate(hints.axes) if a != "?"]
            own_axes = sum(stated.axes[i] == hints.axes[i] for i in known)
            better = [c for c in others if sum(c.axes[i] == hints.axes[i] for i in known) == len(known)]
            if known and own_axes < len(known) and better:
                raise SourceError(
                    f"{what}: the joint axes in {hints.axes_from} match {better[0].name}, not {stated.name} "
                    f"({hints.stated_by}: {own_axes}/{len(known)} columns); "
                    f"{_options_text(width, [stated, better[0]])}")
        readings = [_reading(c, values, hints, pick, collisions=False) for c in [stated, *others]]
        if all(r.limit_share >= NOT_G1_SHARE for r in readings):
            raise _not_g1(what, readings, hints)
        own, best_other = readings[0], min(readings[1:], key=lambda r: r.limit_share)
        if own.limit_share >= 0.3 and best_other.limit_share <= 0.05:
            raise SourceError(
                f"{what}: the joints do not read as {stated.name} ({hints.stated_by}): {own.describe()}, "
                f"vs {best_other.describe()} as {best_other.layout.name}; "
                f"{_options_text(width, [stated, best_other.layout])}"
            )
        return stated, (f"joints: {stated.name} ({hints.stated_by}; {own.describe()}, vs "
                        f"{best_other.limit_share:.0%} as {best_other.layout.name})")
    if len(candidates) == 1:
        only = candidates[0]
        raise SourceError(
            f"{what}: found {width} joint columns; the only known {width}-column layout is {only.name} "
            f"({only.summary}), which is not taken without being asked: {_options_text(width, [only])}"
        )
    if hints.axes is not None and len(hints.axes) == width:
        known = [i for i, a in enumerate(hints.axes) if a != "?"]
        scores = sorted(((sum(c.axes[i] == hints.axes[i] for i in known), c) for c in candidates),
                        key=lambda s: -s[0])
        (top, best), (runner, second) = scores[0], scores[1]
        if known and top == len(known) and runner < top:
            return best, (f"joint layout {best.name} ({best.summary}): the joint axes in {hints.axes_from} "
                          f"match {top}/{len(known)} columns vs {runner}/{len(known)} as {second.name}")
    residuals = {c.name: _body_residual(c, values, hints, pick) for c in candidates}
    if all(r is not None and np.isfinite(r) for r in residuals.values()):
        ranked = sorted(candidates, key=lambda c: residuals[c.name])
        best, second = ranked[0], ranked[1]
        top, runner = residuals[best.name], residuals[second.name]
        if top <= 0.08 and runner >= max(0.15, 3.0 * top):
            return best, (f"joint layout {best.name} ({best.summary}): the links in {hints.body_from} lie within "
                          f"{top * 1000:.0f} mm of FK (median worst link) vs {runner * 1000:.0f} mm as {second.name}")
    readings = sorted((_reading(c, values, hints, pick, collisions=True) for c in candidates),
                      key=lambda r: r.bad)
    if all(r.limit_share >= NOT_G1_SHARE for r in readings):
        raise _not_g1(what, readings, hints)
    best_r, second_r = readings[0], readings[1]
    if best_r.bad <= 0.25 and second_r.bad >= max(0.3, 3 * best_r.bad):
        return best_r.layout, (f"joint layout {best_r.layout.name} ({best_r.layout.summary}): "
                               f"{best_r.describe()} vs {second_r.describe()} as {second_r.layout.name}")
    if hints.signature is not None:
        name, why = hints.signature
        chosen = next((r for r in readings if r.layout.name == name), None)
        if chosen is not None and chosen.bad <= max(0.1, min(r.bad for r in readings) + 0.05):
            rest = "; ".join(f"{r.layout.name}: {r.describe()}" for r in readings if r is not chosen)
            return chosen.layout, (f"joint layout {name} ({chosen.layout.summary}): {why}; readings do not "
                                   f"tell ({chosen.describe()}; {rest})")
    shown = "; ".join(f"as {r.layout.name} {r.describe()}" for r in readings)
    raise SourceError(
        f"{what}: {width} joint columns, and the data does not tell which layout ({shown}); "
        f"{_options_text(width, candidates)}"
    )


# ---- frame rate in a name ----------------------------------------------------------------------
_RATE_IN_NAME = re.compile(r"(?<![\d.])(\d{2,4}(?:\.\d+)?)[ _-]?(?:hz|fps)(?![a-z])", re.IGNORECASE)
_RATE_AT = re.compile(r"@(\d{2,4}(?:\.\d+)?)(?![\d])")


def frame_rate_from_name(path: str | os.PathLike[str], levels: int = 2) -> tuple[float, str] | None:
    """(fps, where) of a rate in the file name or its ``levels`` parent folder names, nearest first.

    Recognised: ``60hz``, ``_60Hz``, ``120fps``, ``30 fps``, ``@30``; rates 10..1000 Hz.
    """
    path = Path(path)
    parts = [path.name] + [p.name for p in list(path.parents)[:levels] if p.name]
    for i, part in enumerate(parts):
        for pattern in (_RATE_IN_NAME, _RATE_AT):
            match = pattern.search(part)
            if match:
                fps = float(match.group(1))
                if 10.0 <= fps <= 1000.0 and math.isfinite(fps):
                    where = "file name" if i == 0 else "folder name"
                    return fps, f"{where} {part!r}"
    return None


# ---- frame rate stated beside a file -------------------------------------------------------------
_RATE_STATED = (
    re.compile(r"(?:frame[ _-]?rate|sampl(?:e|ing)[ _-]?rate|\bfps)[*_`]*\s*(?:of|is|=|:)?\s*[*_`]*\s*(\d{1,4}(?:\.\d+)?)",
               re.IGNORECASE),
    re.compile(r"(?<![\d.])(\d{1,4}(?:\.\d+)?)\s*(?:fps|hz|frames per second|frames/s)(?![a-z])", re.IGNORECASE),
)
_TEXT_SUFFIXES = (".txt", ".json", ".yaml", ".yml", ".md", ".toml", ".cfg", ".ini", "")
_TEXT_LIMIT = 1 << 16
"""Bytes of a sibling or card read for a statement."""
_SIBLING_FOLDERS = 64
"""Sibling folders of the parent looked into (a huge tree is not scanned)."""
CARD_NAMES = ("DATASET_CARD.md", "dataset_card.md")


def _read_text(path: Path) -> str | None:
    try:
        with open(path, "rb") as fh:
            return fh.read(_TEXT_LIMIT).decode("utf-8", errors="replace")
    except OSError:
        return None


def rates_stated(text: str) -> set[float]:
    """Every frame rate (10..1000 Hz) a text states ("Frame rate: 60 FPS", "fps: 30", "120 Hz")."""
    found: set[float] = set()
    for pattern in _RATE_STATED:
        for match in pattern.finditer(text):
            fps = float(match.group(1))
            if 10.0 <= fps <= 1000.0:
                found.add(fps)
    return found


def _npz_fps(path: Path) -> tuple[float, int] | None:
    """(``fps``, frames) of an npz sibling: its ``fps`` array and the leading length of its
    ``joint_pos`` / ``qpos`` / ``body_pos_w`` (read from the array header; never unpickles)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            if "fps.npy" not in names:
                return None
            frames = None
            for key in ("joint_pos.npy", "qpos.npy", "body_pos_w.npy", "dof_pos.npy"):
                if key in names:
                    with archive.open(key) as fh:
                        major, _ = np.lib.format.read_magic(fh)
                        read_header = (np.lib.format.read_array_header_1_0 if major == 1
                                       else np.lib.format.read_array_header_2_0)
                        shape, _, _ = read_header(fh)
                    frames = int(shape[0]) if shape else None
                    break
        with np.load(path, allow_pickle=False) as data:
            value = np.asarray(data["fps"], dtype=np.float64).ravel()
    except Exception:  # noqa: BLE001 - a damaged sibling is no evidence
        return None
    if value.size != 1 or not (10.0 <= float(value[0]) <= 1000.0) or not frames or frames < 2:
        return None
    return float(value[0]), frames


COMMON_RATES = (24.0, 25.0, 29.97, 30.0, 50.0, 60.0, 100.0, 120.0, 240.0)
"""Rates a sibling's duration may imply for a file (a converted sibling is often resampled)."""


def _rate_from_npz(sibling: tuple[float, int], frames: int | None) -> tuple[float, str] | None:
    """The rate of a ``frames``-frame file whose same-stem npz holds the same clip: its own fps
    when the frame counts agree, else the common rate at which both span the same time (1%)."""
    fps, count = sibling
    if frames is None or frames < 2:
        return None
    implied = (frames - 1) * fps / (count - 1)
    if abs(implied - fps) <= 0.01 * fps:
        return fps, f"its fps {fps:g}, {count} frames"
    near = [r for r in COMMON_RATES if abs(implied - r) <= 0.01 * r]
    if near:
        return near[0], f"its {count} frames at {fps:g} fps span the same time"
    return None


def _listing(folder: str) -> tuple[tuple[str, str], ...]:
    """(stem, name) of every file in ``folder``, listed once per change of the folder (a dataset
    of many files in parallel folders is listed once per folder, not once per file)."""
    try:
        stamp = os.stat(folder).st_mtime_ns
    except OSError:
        return ()
    return _listing_at(folder, stamp)


@lru_cache(maxsize=256)
def _listing_at(folder: str, stamp: int) -> tuple[tuple[str, str], ...]:
    try:
        with os.scandir(folder) as entries:
            return tuple(sorted((Path(e.name).stem, e.name) for e in entries if e.is_file()))
    except OSError:
        return ()


def _same_stem(folder: Path, stem: str) -> list[Path]:
    return [folder / name for s, name in _listing(str(folder)) if s == stem]


def _siblings(path: Path) -> list[Path]:
    """Files with ``path``'s stem (other suffix) in its folder, then in sibling folders of it that
    look like another view of the same dataset (``retarget/`` and ``training/``: at least two file
    stems in common, so one unrelated folder that happens to hold a same-named file is not one)."""
    folder = path.parent
    found = [p for p in _same_stem(folder, path.stem) if p.name != path.name]
    parent = folder.parent
    if parent == folder:
        return found
    try:
        dirs = sorted(d for d in parent.iterdir() if d.is_dir() and d != folder)[:_SIBLING_FOLDERS]
    except OSError:
        return found
    own = {s for s, _ in _listing(str(folder))}
    for d in dirs:
        same = _same_stem(d, path.stem)
        if same and len(own & {s for s, _ in _listing(str(d))}) >= 2:
            found += same
    return found


def frame_rate_from_sibling(path: str | os.PathLike[str], frames: int | None = None) -> tuple[float, str] | None:
    """(fps, where) stated by a same-stem sibling of ``path``: a text file (``.txt``, ``.json``,
    ``.yaml``, ...) stating one rate, or an npz of the same clip (``frames`` long: the rate at
    which both span the same time); the nearest sibling that tells."""
    path = Path(path)
    for sib in _siblings(path):
        where = sib.name if sib.parent == path.parent else f"{sib.parent.name}/{sib.name}"
        if sib.suffix.lower() == ".npz":
            held = _npz_fps(sib)
            rate = _rate_from_npz(held, frames) if held is not None else None
            if rate is not None:
                return rate[0], f"same-stem sibling {where} ({rate[1]})"
        elif sib.suffix.lower() in _TEXT_SUFFIXES:
            text = _read_text(sib)
            rates = rates_stated(text) if text else set()
            if len(rates) == 1:
                return rates.pop(), f"same-stem sibling {where}"
    return None


def frame_rate_from_card(path: str | os.PathLike[str], levels: int = 3) -> tuple[float, str] | None:
    """(fps, where) stated by a dataset card (``DATASET_CARD.md``, ``README*``) in ``path``'s
    folder or up to ``levels`` parents, nearest first; a card stating several rates is no evidence
    (and stops the search: a nearer card that does not tell is not overruled by a farther one)."""
    path = Path(path)
    folders = [path.parent, *list(path.parent.parents)[:levels]]
    for folder in folders:
        try:
            cards = [folder / n for n in CARD_NAMES if (folder / n).is_file()]
            cards += sorted(p for p in folder.glob("README*") if p.is_file())
        except OSError:
            continue
        for card in cards:
            text = _read_text(card)
            rates = rates_stated(text) if text else set()
            if len(rates) == 1:
                shown = card.name if folder == path.parent else f"{os.path.relpath(card, path.parent)}"
                return rates.pop(), f"dataset card {shown}"
            if len(rates) > 1:
                return None
    return None


_QUAT_STATED = re.compile(r"quaternion(?: order)?\s*[:=]?\s*\(?\s*([wxyz])[ ,]*([wxyz])[ ,]*([wxyz])[ ,]*([wxyz])",
                          re.IGNORECASE)


def stated_quat_order(path: str | os.PathLike[str]) -> tuple[str, str] | None:
    """(``xyzw`` or ``wxyz``, where) of a root quaternion order a same-stem text sibling states
    ("Root quaternion: x y z w"), None when none (or one stating both) does."""
    path = Path(path)
    for sib in _siblings(path):
        if sib.suffix.lower() not in _TEXT_SUFFIXES:
            continue
        text = _read_text(sib) or ""
        orders = {"".join(m.groups()).lower() for m in _QUAT_STATED.finditer(text)} & set(QUAT_ORDERS)
        if len(orders) == 1:
            where = sib.name if sib.parent == path.parent else f"{sib.parent.name}/{sib.name}"
            return orders.pop(), f"same-stem sibling {where}"
    return None


__all__ = ["OTHER_ROBOTS", "LayoutHints", "NotG1Error", "axes_from_pose_aa", "decide_layout", "decide_quat_order", "frame_rate_from_card",
           "frame_rate_from_name", "frame_rate_from_sibling", "looks_y_up", "rates_stated", "stated_quat_order",
           "tilt_deg"]
