"""Quality figures of a retargeted clip, against the human it came from.

All figures compare the 50 Hz G1 motion with the 50 Hz human key points (world frame Z up,
metres); they are written to ``info.txt`` and returned by `motionref.retarget`:

- ``limb_angle_error``: mean |G1 - human| over frames of the 8 limb angles of
  `motionref.retarget.human.LIMB_ANGLE_NAMES` (deg); they do not depend on scale or heading.
- ``stance_foot_speed``: mean horizontal speed (cm/s) of a G1 foot (the ankle roll link, the
  foot body) while it stands: lowest contact point within 2 cm of the floor for at least 5
  frames, the first and last frame of each stance left out.
- ``deepest_penetration``: how far (cm) the lowest foot contact point goes below z = 0 (0: never).
- ``median_lower_foot_height``: median over frames of the lower foot's lowest point (cm); near
  0 means the robot is not floating.
- ``max_joint_step`` vs ``joint_step_bound``: the largest change of any joint between two frames
  (rad) and the smoothness bound max(0.4, 1.3 x the human's fastest limb-angle change).
- ``joint_limit_margin``: smallest distance (rad) of any joint to its limit (negative: beyond).
- ``self_collision``: frames in which two non-adjacent links overlap by more than 1 cm (the
  check of ``motionref check``) and the deepest overlap.
- ``path_ratio``: root path length in leg lengths, G1 over human; ``heading_change``: the G1's
  and the human's total change of heading (deg).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from motionref import quat
from motionref.motion import Motion
from motionref.retarget.human import (
    LIMB_ANGLE_NAMES,
    HumanMotion,
    human_limb_angles,
    leg_length,
    limb_angles,
)
from motionref.retarget.skeletons import SIDES
from motionref.robot import g1
from motionref.robot.contact import foot_contact_centres
from motionref.robot.kinematics import forward_kinematics
from motionref.robot.model import KinematicTree, default_tree
from motionref.validate.self_collision import SELF_COLLISION_DEPTH, SelfCollisionChecker

STANCE_FLOOR_DISTANCE = 0.02
"""m: a foot whose lowest point is this close to the floor counts as standing."""

STANCE_MIN_FRAMES = 5
"""A stance lasts at least this many frames."""

LIMB_BODIES: dict[str, str] = {
    f"{s}_{role}": f"{s}_{link}" for s in SIDES for role, link in (
        ("hip", "hip_roll_link"), ("knee", "knee_link"), ("ankle", "ankle_roll_link"),
        ("shoulder", "shoulder_roll_link"), ("elbow", "elbow_link"), ("wrist", "wrist_roll_link"))
}  # fmt: skip
"""The G1 link of each limb key point."""


@dataclass(frozen=True)
class RetargetQuality:
    """The quality figures of one clip (units in the names; see the module doc)."""

    limb_angle_error_deg: float
    worst_limb_angle: str
    worst_limb_angle_error_deg: float
    stance_foot_speed_cm_s: float | None
    stance_frames: int
    deepest_penetration_cm: float
    median_lower_foot_height_cm: float
    max_joint_step_rad: float
    max_joint_step_joint: str
    joint_step_bound_rad: float
    joint_limit_margin_rad: float
    self_collision_frames: int
    self_collision_depth_cm: float
    path_ratio: float | None
    heading_change_deg: float
    human_heading_change_deg: float

    def to_json(self) -> dict[str, float | int | str | None]:
        return asdict(self)

    def info(self) -> dict[str, str]:
        """The lines of ``info.txt`` (key -> value with units)."""
        speed = "n/a (no stance)" if self.stance_foot_speed_cm_s is None else f"{self.stance_foot_speed_cm_s:.2f} cm/s"
        path = "n/a (the human stays in place)" if self.path_ratio is None else f"{self.path_ratio:.3f}"
        return {
            "quality_limb_angle_error": f"{self.limb_angle_error_deg:.2f} deg mean over 8 limb angles "
                                        f"(worst: {self.worst_limb_angle} {self.worst_limb_angle_error_deg:.2f} deg)",
            "quality_stance_foot_speed": f"{speed} over {self.stance_frames} stance foot-frames",
            "quality_deepest_penetration": f"{self.deepest_penetration_cm:.2f} cm below the floor",
            "quality_median_lower_foot_height": f"{self.median_lower_foot_height_cm:.2f} cm",
            "quality_max_joint_step": f"{self.max_joint_step_rad:.3f} rad ({self.max_joint_step_joint}); "
                                      f"bound {self.joint_step_bound_rad:.3f} rad per frame",
            "quality_joint_limit_margin": f"{self.joint_limit_margin_rad:.4f} rad (smallest distance to a limit)",
            "quality_self_collision": f"{self.self_collision_frames} frame(s) with links overlapping more than "
                                      f"{SELF_COLLISION_DEPTH * 100:g} cm, deepest {self.self_collision_depth_cm:.2f} cm",
            "quality_path_ratio": f"{path} (root path in leg lengths, G1 / human)",
            "quality_heading_change": f"{self.heading_change_deg:.1f} deg (human {self.human_heading_change_deg:.1f} deg)",
        }


def g1_limb_points(motion: Motion, tree: KinematicTree | None = None) -> dict[str, np.ndarray]:
    """(T, 3) world positions of the G1 limb key points by role (FK of the motion's joints)."""
    roles = list(LIMB_BODIES)
    bodies = [g1.body_index(LIMB_BODIES[r]) for r in roles]
    pos, _ = forward_kinematics(motion.root_pos, motion.root_quat, motion.joint_pos, bodies, tree)
    return {role: pos[:, i] for i, role in enumerate(roles)}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def stance_foot_speed(foot_xy: np.ndarray, lowest: np.ndarray, fps: float) -> tuple[float | None, int]:
    """(mean horizontal speed m/s, frames counted) of one foot over its stances.

    ``foot_xy`` (T, 2): the foot body's position; ``lowest`` (T,): height of the foot's lowest
    point (m).
    """
    speeds = []
    for start, stop in _runs(lowest < STANCE_FLOOR_DISTANCE):
        if stop - start < STANCE_MIN_FRAMES:
            continue
        inner = np.arange(start + 1, stop - 1)
        step = (foot_xy[inner + 1] - foot_xy[inner - 1]) * 0.5 * fps
        speeds.append(np.linalg.norm(step, axis=-1))
    if not speeds:
        return None, 0
    joined = np.concatenate(speeds)
    return float(joined.mean()), int(joined.size)


def path_length(xy: np.ndarray) -> float:
    """Length (m) of a (T, 2) path."""
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=-1)))


def heading_change(heading: np.ndarray) -> float:
    """Total change (rad) of an unwrapped heading series, last minus first."""
    unwrapped = np.unwrap(heading)
    return float(unwrapped[-1] - unwrapped[0])


def human_heading(human: HumanMotion) -> np.ndarray:
    """(T,) heading (rad) of the human's pelvis: the forward direction normal to the hip line."""
    left = human.point("left_hip") - human.point("right_hip")
    return np.arctan2(-left[:, 0], left[:, 1])


def measure(
    motion: Motion,
    human: HumanMotion,
    joint_step_bound: float,
    tree: KinematicTree | None = None,
    self_collision: bool = True,
) -> RetargetQuality:
    """The quality figures of a 50 Hz G1 ``motion`` retargeted from the 50 Hz ``human``."""
    tree = default_tree() if tree is None else tree
    frames = min(motion.frames, human.frames)
    g1_angles = limb_angles(g1_limb_points(motion, tree))[:frames]
    human_angles = human_limb_angles(human)[:frames]
    error = np.degrees(np.abs(g1_angles - human_angles))
    per_angle = error.mean(axis=0)
    worst = int(np.argmax(per_angle))

    centres = foot_contact_centres(motion.root_pos, motion.root_quat, motion.joint_pos, tree)
    lowest = centres[..., 2].min(axis=-1) - g1.FOOT_CONTACT_RADIUS  # (T, 2)
    feet, _ = forward_kinematics(motion.root_pos, motion.root_quat, motion.joint_pos, list(g1.FOOT_BODIES), tree)
    speeds, counted = [], 0
    for k in range(2):
        mean, n = stance_foot_speed(feet[:, k, :2], lowest[:, k], motion.fps)
        if mean is not None:
            speeds.append(mean * n)
            counted += n
    speed = None if counted == 0 else 100.0 * sum(speeds) / counted

    steps = np.abs(np.diff(motion.joint_pos, axis=0)) if motion.frames > 1 else np.zeros((1, g1.NUM_JOINTS))
    step_joint = int(np.unravel_index(np.argmax(steps), steps.shape)[1])
    low, high = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    margin = float(np.min(np.minimum(motion.joint_pos - low, high - motion.joint_pos)))

    collision_frames, collision_depth = 0, 0.0
    if self_collision:
        result = SelfCollisionChecker(SELF_COLLISION_DEPTH).run(motion.joint_pos, motion.root_pos, motion.root_quat)
        if result.depth:
            stacked = np.stack(list(result.depth.values()))
            collision_frames = int(np.count_nonzero(stacked.max(axis=0) > 0))
            collision_depth = float(stacked.max()) * 100.0

    human_legs = leg_length(human.points)
    g1_legs = _g1_leg_length(tree)
    human_path = path_length(0.5 * (human.point("left_hip") + human.point("right_hip"))[:, :2]) / human_legs
    robot_path = path_length(motion.root_pos[:, :2]) / g1_legs
    ratio = robot_path / human_path if human_path > 0.25 else None
    return RetargetQuality(
        limb_angle_error_deg=float(error.mean()),
        worst_limb_angle=LIMB_ANGLE_NAMES[worst],
        worst_limb_angle_error_deg=float(per_angle[worst]),
        stance_foot_speed_cm_s=speed,
        stance_frames=counted,
        deepest_penetration_cm=max(0.0, -float(lowest.min()) * 100.0),
        median_lower_foot_height_cm=float(np.median(lowest.min(axis=1))) * 100.0,
        max_joint_step_rad=float(steps.max()),
        max_joint_step_joint=g1.JOINT_NAMES_ISAACLAB[step_joint],
        joint_step_bound_rad=float(joint_step_bound),
        joint_limit_margin_rad=margin,
        self_collision_frames=collision_frames,
        self_collision_depth_cm=collision_depth,
        path_ratio=ratio,
        heading_change_deg=math.degrees(heading_change(quat.heading(motion.root_quat))),
        human_heading_change_deg=math.degrees(heading_change(human_heading(human))),
    )


def _g1_leg_length(tree: KinematicTree) -> float:
    """Hip-to-ankle length (m) of the G1 in its zero pose (both legs' mean)."""
    names = [f"{s}_{link}" for s in SIDES for link in ("hip_roll_link", "knee_link", "ankle_roll_link")]
    # the FK of the limb key points' bodies (`g1_limb_points`), picked from: one FK plan for both
    limb_bodies = [g1.body_index(LIMB_BODIES[r]) for r in LIMB_BODIES]
    pos, _ = forward_kinematics(np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.zeros((1, g1.NUM_JOINTS)),
                                limb_bodies, tree)
    p = pos[0][[limb_bodies.index(g1.body_index(n)) for n in names]]
    legs = [np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1]),
            np.linalg.norm(p[4] - p[3]) + np.linalg.norm(p[5] - p[4])]
    return float(np.mean(legs))
