"""A human performer (key points) onto the G1: mink IK and grounding (`retarget_human`).

Frames and units: world frame Z up, metres, radians, 50 Hz; quaternions (w, x, y, z); joint
angles of the result in IsaacLab order.

The steps (`retarget_human`):

1. to 3. **Scale, targets and feet** from the human (`motionref.retarget.targets`): the G1's
   scale, pelvis, torso, bone directions, ankle and foot targets with the stance feet pinned.
4. **IK** with mink on the G1 model (`IKSolver`): frame tasks on pelvis, torso and ankles, a
   bone task on thighs, upper arms and forearms (`BoneTask`: each along the human's), a
   joint-space task on the knee and elbow flexion (the human's), a weak posture task,
   joint-position limits (elbows not past straight, hips not turned past `HIP_TURN_RANGE`),
   joint-velocity limits (the smoothness bound of the clip), collision avoidance (arms vs torso
   / pelvis / legs, hand vs hand, leg vs leg, foot contact spheres vs the floor); warm-started
   from the previous frame, at most 3 solver calls per frame. mink's limits are passed by
   keyword; the joint-position and velocity limits reach the QP as bounds on its variable.
5. **Grounding**: the clip is shifted so the stance feet touch z = 0, and lifted where a foot
   would still be below the floor.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mink
import mujoco
import numpy as np
import qpsolvers

from motionref.errors import SourceError
from motionref.motion import FPS, Motion
from motionref.retarget.human import HumanMotion, arm_length, resample_human
from motionref.retarget.skeletons import SIDES
from motionref.retarget.targets import (
    G1Geometry,
    Targets,
    build_targets,
    key_bodies,
    matrix_to_quat,
    smoothness_bound,
)
from motionref.robot import g1
from motionref.robot.contact import foot_heights
from motionref.robot.kinematics import motion_from_root_and_joints
from motionref.robot.model import KinematicTree, load_model

ProgressFn = Callable[[int, int], None]
"""progress(frames_done, frames_total), called while the IK runs."""


# ---- IK ----------------------------------------------------------------------------------------
ARM_LINKS = ("shoulder_yaw_link", "elbow_link", "wrist_roll_link", "wrist_pitch_link", "wrist_yaw_link")
"""Links of each arm kept away from the body (and, from the elbow down, from the other arm)."""
HAND_LINKS = ("elbow_link", "wrist_roll_link", "wrist_pitch_link", "wrist_yaw_link")
BODY_LINKS = ("pelvis", "waist_yaw_link", "torso_link") + tuple(
    f"{s}_{link}" for s in SIDES for link in ("hip_pitch_link", "hip_roll_link", "hip_yaw_link", "knee_link"))
"""Links the arms stay clear of."""
LEG_LINKS = ("hip_yaw_link", "knee_link", "ankle_roll_link")
"""Links of each leg kept away from the other leg."""
BONES = (("thigh", "hip", "knee"), ("upper_arm", "shoulder", "elbow"), ("forearm", "elbow", "wrist"))
"""The bones the IK aims along the human's: (direction name in `Targets.directions` and length
in `G1Geometry`, parent role, child role of `key_bodies`)."""


def _geoms_of(model: mujoco.MjModel, bodies: list[str]) -> list[int]:
    ids = []
    for name in bodies:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body >= 0:
            ids.extend(int(g) for g in np.flatnonzero(model.geom_bodyid == body))
    return ids


def _floor_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom)
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE and model.geom_bodyid[g] == 0]


def _foot_geoms(model: mujoco.MjModel) -> list[int]:
    out = []
    for side in SIDES:
        for g in _geoms_of(model, [f"{side}_ankle_roll_link"]):
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
                out.append(g)
    return out


ELBOW_HYPEREXTENSION = 0.1
"""rad the IK lets an elbow bend past straight (the G1's range allows 40 deg, a human's a few)."""

HIP_TURN_RANGE = 1.5
"""rad: the IK keeps each hip's yaw and roll within +-this (the G1's reach 2.76 and 2.97 rad, a
human's about 0.8). With the full range a hip can turn through its gimbal onto the other branch
of the same leg pose (pitch, roll and yaw all near +-pi) and then stay there, the leg twisted
against the human's for the rest of the clip (measured on a Bandai kick and dance)."""


STRAIGHT_GRID = 400
"""Joint angles tried (evenly over the joint's range) for `straight_joint_angle`."""


def straight_joint_angle(model: mujoco.MjModel, joint_name: str) -> float:
    """The angle (rad) of a knee or elbow joint at which its two bones are aligned (zero pose):
    the one of `STRAIGHT_GRID` angles over its range where the bones are closest to aligned.

    The bend angle falls and then rises over the range (one straight pose), so every 8th angle
    is tried first and then the angles around the best of those: the same answer as trying all
    of them, with a sixth of the kinematics calls (the IK's start-up)."""
    side, kind = joint_name.split("_")[:2]
    parent, middle, child = (("hip", "knee", "ankle") if kind == "knee" else ("shoulder", "elbow", "wrist"))
    data = mujoco.MjData(model)
    joint = model.joint(joint_name)
    address = model.jnt_qposadr[joint.id]
    bodies = key_bodies(model)
    a, b, c = (bodies[f"{side}_{r}"] for r in (parent, middle, child))
    low, high = model.jnt_range[joint.id]
    grid = np.linspace(low, high, STRAIGHT_GRID)

    def bend(q: float) -> float:
        data.qpos[:] = model.qpos0
        data.qpos[address] = q
        mujoco.mj_kinematics(model, data)
        upper = data.xpos[b] - data.xpos[a]
        lower = data.xpos[c] - data.xpos[b]
        return math.acos(float(np.clip(upper @ lower / np.linalg.norm(upper) / np.linalg.norm(lower), -1, 1)))

    stride = 8
    coarse = range(0, STRAIGHT_GRID, stride)
    centre = min(coarse, key=lambda i: (bend(grid[i]), i))
    best, best_angle = float(high), math.inf
    for i in range(max(0, centre - stride), min(STRAIGHT_GRID, centre + stride + 1)):
        angle = bend(grid[i])
        if angle < best_angle:
            best, best_angle = float(grid[i]), angle
    return best


def flexion_direction(model: mujoco.MjModel, joint_name: str, straight: float) -> float:
    """+1 when a knee or elbow joint bends by increasing its angle from ``straight``, else -1:
    the side with the longer range (the G1 knee bends 165 deg one way and 5 deg the other)."""
    low, high = model.jnt_range[model.joint(joint_name).id]
    return 1.0 if high - straight >= straight - low else -1.0


def ik_model(model_path: str | Path | None = None) -> mujoco.MjModel:
    """The G1 model the IK runs on: the bundled (or a user) MJCF, with the geoms of the
    collision pairs (`ARM_LINKS` vs `BODY_LINKS`, the two hands, the two legs, foot spheres vs the
    floor) made collidable (contype / conaffinity 1) and every other geom left out, the
    elbows' range ending `ELBOW_HYPEREXTENSION` past straight (so an arm never reaches a
    pose by bending its elbow backwards with the upper arm turned round) and the hips' yaw and
    roll within `HIP_TURN_RANGE`."""
    model = load_model(model_path)
    for side in SIDES:
        joint = model.joint(f"{side}_elbow_joint").id
        straight = straight_joint_angle(model, f"{side}_elbow_joint")
        model.jnt_range[joint, 1] = min(model.jnt_range[joint, 1], straight + ELBOW_HYPEREXTENSION)
        for turn in ("yaw", "roll"):
            joint = model.joint(f"{side}_hip_{turn}_joint").id
            model.jnt_range[joint] = np.clip(model.jnt_range[joint], -HIP_TURN_RANGE, HIP_TURN_RANGE)
    model.geom_contype[:] = 0
    model.geom_conaffinity[:] = 0
    arms = [f"{s}_{link}" for s in SIDES for link in ARM_LINKS]
    legs = [f"{s}_{link}" for s in SIDES for link in LEG_LINKS]
    for g in _geoms_of(model, arms + list(BODY_LINKS) + legs) + _floor_geoms(model) + _foot_geoms(model):
        model.geom_contype[g] = 1
        model.geom_conaffinity[g] = 1
    return model


@dataclass(frozen=True)
class IKSettings:
    """Costs (mink units: per m and per rad) and iteration counts of the IK.

    Position costs: pelvis, ankles (free / pinned); bone costs (`BoneTask`, per m): thigh
    (``knee_position``), upper arm (``elbow_position``), forearm (``wrist_position``);
    orientation costs: pelvis, torso, feet (free / pinned); a posture task towards the zero pose
    (weak, keeps the wrists and the waist from drifting). ``iterations``: solver calls per frame
    at most (warm-started), fewer once a call moves no joint by more than ``converged_step`` (rad);
    ``first_iterations``, ``first_converged_step``: the same for the first frame (from the
    default pose).
    """

    pelvis_position: float = 30.0
    pelvis_orientation: float = 10.0
    torso_orientation: float = 5.0
    knee_position: float = 10.0
    ankle_position: float = 20.0
    ankle_position_pinned: float = 200.0
    foot_orientation: float = 2.0
    foot_orientation_pinned: float = 20.0
    elbow_position: float = 10.0
    wrist_position: float = 10.0
    posture: float = 0.05
    wrist_posture: float = 0.5
    shoulder_yaw_posture: float = 0.3
    knee_flexion: float = 3.0
    elbow_flexion: float = 3.0
    damping: float = 1e-3
    iterations: int = 3
    first_iterations: int = 40
    converged_step: float = 0.02
    first_converged_step: float = 1e-4
    solver: str = "daqp"


class StepCollisionLimit(mink.Limit):
    """A `mink.CollisionAvoidanceLimit` whose bound is a distance per IK step.

    mink 1.3 bounds the normal displacement of a geom pair by ``gain * (d - d_min) / dt`` while
    the QP variable is the displacement itself, so with steps of 10 ms the bound is ~100 times
    the gap and geoms pass through each other within one step (measured: a toe sphere 3 cm into
    the floor). Asking the wrapped limit for ``dt = 1`` makes the bound ``gain * (d - d_min)``:
    each step closes at most that fraction of the gap.
    """

    def __init__(self, limit: mink.Limit):
        self.limit = limit

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        # only the rows of pairs within the detection distance: the others are ``0 <= inf``
        # (mink returns a row for every pair), which leaves the QP the same but makes it bigger
        G, h = self.limit.compute_qp_inequalities(configuration, 1.0)
        if G is None or h is None:
            return mink.Constraint()
        active = np.isfinite(h)
        if not active.any():
            return mink.Constraint()
        return mink.Constraint(G=G[active], h=h[active])


class FloorLimit(mink.Limit):
    """`mink.CollisionAvoidanceLimit`'s constraint for spheres against planes, in closed form:
    the distance of a sphere (centre c, radius r) from a plane (point p, normal n) is
    ``n . (c - p) - r``, and the row of a pair closer than ``detection_distance`` is ``-n . J``
    (J: the translational Jacobian of the sphere's centre; along n it is the same at any point
    of the line through c, so at mink's nearest point too) with the bound ``gain * (d - d_min) /
    dt`` (0 once d <= d_min). The same rows as mink's limit, without its per-pair distance and
    contact calls (the foot spheres vs the floor are near on most frames)."""

    def __init__(self, model: mujoco.MjModel, spheres: list[int], planes: list[int], gain: float,
                 minimum_distance: float, detection_distance: float):
        if any(model.geom_type[g] != mujoco.mjtGeom.mjGEOM_SPHERE for g in spheres) or \
                any(model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE for g in planes):
            raise ValueError("FloorLimit takes sphere and plane geoms")
        self.model = model
        self.spheres = np.array(spheres, dtype=np.intp)
        self.planes = np.array(planes, dtype=np.intp)
        self.radius = model.geom_size[self.spheres, 0].copy()
        self.gain = gain
        self.minimum_distance = minimum_distance
        self.detection_distance = detection_distance
        self._jac = np.zeros((3, model.nv))

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        data = configuration.data
        centres = data.geom_xpos[self.spheres]
        rows, bounds = [], []
        for plane in self.planes:
            normal = data.geom_xmat[plane].reshape(3, 3)[:, 2]
            distance = (centres - data.geom_xpos[plane]) @ normal - self.radius
            for k in np.flatnonzero(distance < self.detection_distance):
                mujoco.mj_jacGeom(self.model, data, self._jac, None, int(self.spheres[k]))
                rows.append(-(normal @ self._jac))
                gap = float(distance[k]) - self.minimum_distance
                bounds.append(self.gain * gap / dt if gap > 0 else 0.0)
        if not rows:
            return mink.Constraint()
        return mink.Constraint(G=np.array(rows), h=np.array(bounds))


class BoxBounds:
    """mink limits whose rows each bound one tangent coordinate (the configuration and velocity
    limits: ``G = [P; -P]``) as (lower, upper) bounds on the QP variable: the QP's simple bounds
    instead of its general inequalities (the same feasible set, a smaller problem for the
    solver). Each limit's ``G`` is read once and checked to be the same at every call. The
    bounds of the ``steady`` limits (mink's `VelocityLimit`: ``dt`` times the velocity limits,
    whatever the configuration) are kept per ``dt``."""

    def __init__(self, limits: list[mink.Limit], nv: int, steady: tuple[mink.Limit, ...] = ()):
        self.limits = limits
        self.nv = nv
        self.steady = [any(limit is other for other in steady) for limit in limits]
        self._layout: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._steady_bounds: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def _rows(self, k: int, G: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        layout = self._layout.get(k)
        if layout is not None and layout[0].shape == G.shape and np.array_equal(layout[0], G):
            return layout
        if np.count_nonzero(G) != G.shape[0]:
            raise ValueError(f"{type(self.limits[k]).__name__} does not bound single coordinates")
        column = np.argmax(np.abs(G), axis=1)
        coefficient = G[np.arange(G.shape[0]), column]
        up = coefficient > 0
        if len(set(column[up].tolist())) != int(up.sum()) or len(set(column[~up].tolist())) != int((~up).sum()):
            raise ValueError(f"{type(self.limits[k]).__name__} bounds a coordinate twice")
        layout = (G.copy(), column, coefficient, up)
        self._layout[k] = layout
        return layout

    def _bounds(self, k: int, configuration: mink.Configuration, dt: float,
                lower: np.ndarray, upper: np.ndarray) -> None:
        G, h = self.limits[k].compute_qp_inequalities(configuration, dt)
        if G is None or h is None:
            return
        _, column, coefficient, up = self._rows(k, G)
        bound = h / coefficient
        upper[column[up]] = np.minimum(upper[column[up]], bound[up])
        lower[column[~up]] = np.maximum(lower[column[~up]], bound[~up])

    def __call__(self, configuration: mink.Configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        steady = self._steady_bounds.get(dt)
        if steady is None:
            steady = np.full(self.nv, -np.inf), np.full(self.nv, np.inf)
            for k in range(len(self.limits)):
                if self.steady[k]:
                    self._bounds(k, configuration, dt, *steady)
            self._steady_bounds[dt] = steady
        lower, upper = steady[0].copy(), steady[1].copy()
        for k in range(len(self.limits)):
            if not self.steady[k]:
                self._bounds(k, configuration, dt, lower, upper)
        return lower, upper


class BoneTask(mink.Task):
    """Bone vectors of the G1 towards targets: for each (parent, child) body pair, the child's
    position minus the parent's (world frame, m) towards a target vector (the human bone's
    direction times the G1 bone length). One task for all the bones: error ``(x_child -
    x_parent) - target`` per bone, Jacobian the difference of the two bodies' position
    Jacobians (`mujoco.mj_jacBody`), ``cost`` per bone (mink units: per m).

    Unlike a frame task towards ``x_parent + target`` (a target set from the parent's position
    before the step), the parent's motion is part of the step: the step solves for the bone as
    it will be, so a frame's IK converges in a step or two instead of chasing its parent."""

    def __init__(self, model: mujoco.MjModel, bones: list[tuple[int, int]], costs: list[float],
                 lm_damping: float = 1.0):
        super().__init__(cost=np.repeat(np.asarray(costs, dtype=float), 3), gain=1.0, lm_damping=lm_damping)
        self.model = model
        bodies = sorted({b for bone in bones for b in bone})
        self.bodies = np.array(bodies, dtype=np.intp)
        self._parent_rows = np.array([bodies.index(p) for p, _ in bones], dtype=np.intp)
        self._child_rows = np.array([bodies.index(c) for _, c in bones], dtype=np.intp)
        self.parents = self.bodies[self._parent_rows]
        self.children = self.bodies[self._child_rows]
        self._jacobians = np.zeros((len(bodies), 3, model.nv))
        self.target = np.zeros((len(bones), 3))

    def set_target(self, vectors: np.ndarray) -> None:
        """(bones, 3) target vectors, child minus parent (m, world frame)."""
        vectors = np.asarray(vectors, dtype=float)
        if vectors.shape != self.target.shape:
            raise ValueError(f"bone targets of shape {vectors.shape}, expected {self.target.shape}")
        self.target = vectors.copy()

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        x = configuration.data.xpos
        return ((x[self.children] - x[self.parents]) - self.target).ravel()

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        for row, body in enumerate(self.bodies):
            mujoco.mj_jacBody(self.model, configuration.data, self._jacobians[row], None, int(body))
        j = self._jacobians
        return (j[self._child_rows] - j[self._parent_rows]).reshape(-1, self.model.nv)

    def compute_qp_residual(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
        """(cost-weighted Jacobian, cost-weighted error, Levenberg-Marquardt term), the form of
        mink's `BaseTask.compute_qp_residual`."""
        weighted_error = self.cost * (-self.gain * self.compute_error(configuration))
        weighted_jacobian = self.cost[:, None] * self.compute_jacobian(configuration)
        return weighted_jacobian, weighted_error, self.lm_damping * float(weighted_error @ weighted_error)


class IKSolver:
    """mink differential IK on one G1 model, warm-started from frame to frame."""

    def __init__(self, model: mujoco.MjModel, joint_step: float, settings: IKSettings | None = None,
                 collision_avoidance: bool = True):
        """``joint_step``: the largest change (rad) of any joint between two 50 Hz frames."""
        self.model = model
        self.settings = settings or IKSettings()
        s = self.settings
        self.configuration = mink.Configuration(model)
        self.data = self.configuration.data
        self.joint_names = g1.MJCF_JOINT_NAMES_ISAACLAB
        self.qpos_index = np.array([model.jnt_qposadr[model.joint(n).id] for n in self.joint_names])
        self.dof_index = np.array([model.jnt_dofadr[model.joint(n).id] for n in self.joint_names])
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if not free:
            raise SourceError("the model has no free joint on the pelvis: the IK needs a floating base")
        self.root_qpos = int(model.jnt_qposadr[free[0]])
        self.body = key_bodies(model)

        def task(role: str, position: float, orientation: float) -> mink.FrameTask:
            return mink.FrameTask(frame_name=model.body(self.body[role]).name, frame_type="body",
                                  position_cost=position, orientation_cost=orientation, lm_damping=1.0)

        self.pelvis = task("pelvis", s.pelvis_position, s.pelvis_orientation)
        self.torso = task("torso", 0.0, s.torso_orientation)
        self.ankles = [task(f"{x}_ankle", s.ankle_position, s.foot_orientation) for x in SIDES]
        self._ankle_pin = [0.0, 0.0]  # the pin weight the ankles' costs are set for
        # thigh, upper arm, forearm of each side (`BONES`): knee, elbow, wrist placed from their parent
        b = self.body
        self.bones = BoneTask(model, [(b[f"{x}_{parent}"], b[f"{x}_{child}"]) for x in SIDES for _, parent, child in BONES],
                              [getattr(s, f"{child}_position") for _ in SIDES for _, _, child in BONES])
        posture_cost = np.zeros(model.nv)
        for name in self.joint_names:
            dof = model.jnt_dofadr[model.joint(name).id]
            posture_cost[dof] = (s.wrist_posture if "wrist" in name else
                                 s.shoulder_yaw_posture if "shoulder_yaw" in name else s.posture)
        # knee and elbow flexion straight from the human's (a joint-space target that keeps the
        # IK off solutions that bend a limb the wrong way round)
        flexion_cost = np.zeros(model.nv)
        self.flexion_joints = [f"{x}_{j}_joint" for j in ("knee", "elbow") for x in SIDES]
        self.flexion_qpos = np.array([model.jnt_qposadr[model.joint(n).id] for n in self.flexion_joints])
        flexion_dof = np.array([model.jnt_dofadr[model.joint(n).id] for n in self.flexion_joints])
        self.flexion_zero = np.array([straight_joint_angle(model, n) for n in self.flexion_joints])
        self.flexion_sign = np.array([flexion_direction(model, n, z)
                                      for n, z in zip(self.flexion_joints, self.flexion_zero, strict=True)])
        for n, dof in zip(self.flexion_joints, flexion_dof, strict=True):
            flexion_cost[dof] = s.knee_flexion if "knee" in n else s.elbow_flexion
        # the posture (towards the zero pose) and the flexion (towards the human's) as one mink
        # posture task: per joint, costs a and b towards x and y are the cost sqrt(a^2 + b^2)
        # towards (a^2 x + b^2 y) / (a^2 + b^2) (the same QP, one task less per solve)
        posture_w, flexion_w = posture_cost[flexion_dof] ** 2, flexion_cost[flexion_dof] ** 2
        self._flexion_share = flexion_w / (posture_w + flexion_w)
        self.posture = mink.PostureTask(model=model, cost=np.sqrt(posture_cost ** 2 + flexion_cost ** 2))
        self._posture_target = model.qpos0.copy()
        self._set_flexion_target(model.qpos0[self.flexion_qpos])
        self.tasks = [self.pelvis, self.torso, *self.ankles, self.bones, self.posture]

        self.solver_calls = 0
        self.joint_step = float(joint_step)
        # the joint-position and joint-velocity limits go to the QP as bounds on the step
        # (`box_bounds`), the collision limits as its inequalities
        self.configuration_limit = mink.ConfigurationLimit(model=model)
        self.velocity_limit = mink.VelocityLimit(
            model=model, velocities={n: self.joint_step * FPS for n in self.joint_names})
        self.collision_limits = self._collision_limits(model) if collision_avoidance else []
        self.bounds_first = BoxBounds([self.configuration_limit], model.nv)
        self.bounds = BoxBounds([self.configuration_limit, self.velocity_limit], model.nv, steady=(self.velocity_limit,))

    @staticmethod
    def _collision_limits(model: mujoco.MjModel) -> list[mink.Limit]:
        arms = [_geoms_of(model, [f"{s}_{link}" for link in ARM_LINKS]) for s in SIDES]
        body = _geoms_of(model, list(BODY_LINKS))
        legs = [_geoms_of(model, [f"{s}_{link}" for link in LEG_LINKS]) for s in SIDES]
        hands = [_geoms_of(model, [f"{s}_{link}" for link in HAND_LINKS]) for s in SIDES]
        limits: list[mink.Limit] = []
        pairs = [(arm, body) for arm in arms if arm and body]
        for group in (legs, hands):
            if all(group):
                pairs.append((group[0], group[1]))
        if pairs:
            limits.append(StepCollisionLimit(mink.CollisionAvoidanceLimit(
                model=model, geom_pairs=pairs, gain=0.85, minimum_distance_from_collisions=0.02,
                collision_detection_distance=0.05)))
        floor, feet = _floor_geoms(model), _foot_geoms(model)
        if floor and feet:
            limits.append(StepCollisionLimit(FloorLimit(
                model, feet, floor, gain=0.85, minimum_distance=0.0, detection_distance=0.1)))
        return limits

    def start(self, pelvis_pos: np.ndarray, pelvis_rot: np.ndarray) -> None:
        """Put the robot in its default pose at a pelvis pose (the first frame's warm start)."""
        q = self.model.qpos0.copy()
        q[self.qpos_index] = g1.DEFAULT_JOINT_POS_ISAACLAB
        q[self.root_qpos:self.root_qpos + 3] = pelvis_pos
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pelvis_rot).ravel())
        q[self.root_qpos + 3:self.root_qpos + 7] = quat
        self.configuration.update(q)

    def _set_flexion_target(self, flexion: np.ndarray) -> None:
        """The posture task's target: the zero pose, the knees and elbows between it and
        ``flexion`` (their angles, rad) by the shares of the two costs."""
        zero = self.model.qpos0[self.flexion_qpos]
        self._posture_target[self.flexion_qpos] = zero + self._flexion_share * (flexion - zero)
        self.posture.set_target(self._posture_target)

    def _set_bone_targets(self, directions: dict[str, np.ndarray], t: int, geometry: G1Geometry) -> None:
        """Thigh, upper-arm and forearm targets of frame ``t``: the human bone direction times the
        G1 bone length."""
        self.bones.set_target(np.array([directions[f"{x}_{bone}"][t] * getattr(geometry, bone)
                                        for x in SIDES for bone, _, _ in BONES]))

    def prepare(self, targets: Targets) -> None:
        """Convert a clip's target orientations to quaternions once (before `solve_frame`)."""
        frames = targets.pelvis_rot.shape[0]
        self._pelvis_quat = matrix_to_quat(targets.pelvis_rot)
        self._torso_quat = matrix_to_quat(targets.torso_rot)
        self._foot_quat = matrix_to_quat(targets.foot_rot.reshape(-1, 3, 3)).reshape(frames, 2, 4)
        self._prepared = targets

    def _step(self, bounds: BoxBounds, dt: float) -> np.ndarray:
        """One IK step: the QP of the tasks under the ``bounds`` limits and the collision limits,
        solved by the settings' solver (without the collision limits if that QP has no
        solution); returns the tangent step."""
        s = self.settings
        self.solver_calls += 1
        lower, upper = bounds(self.configuration, dt)
        for chosen in (self.collision_limits, []):
            problem = mink.build_ik(configuration=self.configuration, tasks=self.tasks, dt=dt,
                                    damping=s.damping, limits=chosen)
            problem.lb, problem.ub = lower, upper
            result = qpsolvers.solve_problem(problem, solver=s.solver)
            if result.found and result.x is not None:
                return result.x
        return np.zeros(self.model.nv)

    def solve_frame(self, targets: Targets, t: int, geometry: G1Geometry, first: bool = False) -> np.ndarray:
        """Run the IK for frame ``t`` from the current configuration; returns qpos (a copy)."""
        s = self.settings
        if getattr(self, "_prepared", None) is not targets:
            self.prepare(targets)
        self.pelvis.set_target(_pose(self._pelvis_quat[t], targets.pelvis_pos[t]))
        self.torso.set_target(_pose(self._torso_quat[t], _ORIGIN))
        for k in range(2):
            w = float(targets.pin[t, k])
            if w != self._ankle_pin[k]:
                self.ankles[k].set_position_cost((1 - w) * s.ankle_position + w * s.ankle_position_pinned)
                self.ankles[k].set_orientation_cost((1 - w) * s.foot_orientation + w * s.foot_orientation_pinned)
                self._ankle_pin[k] = w
            self.ankles[k].set_target(_pose(self._foot_quat[t, k], targets.ankle_pos[t, k]))
        if targets.flexion is not None:
            self._set_flexion_target(self.flexion_zero + self.flexion_sign * targets.flexion[t])
        iterations = s.first_iterations if first else s.iterations
        dt = 1.0 / FPS / iterations
        bounds = self.bounds_first if first else self.bounds
        self._set_bone_targets(targets.directions, t, geometry)
        for _ in range(iterations):
            step = self._step(bounds, dt)
            self.configuration.integrate_inplace(step / dt, dt)
            if np.max(np.abs(step[self.dof_index])) < (s.first_converged_step if first else s.converged_step):
                break
        return self.configuration.q.copy()


_ORIGIN = np.zeros(3)


def _pose(wxyz: np.ndarray, xyz: np.ndarray) -> mink.SE3:
    """A mink pose from a unit quaternion (w, x, y, z) and a position (m)."""
    return mink.SE3(wxyz_xyz=np.concatenate([wxyz, xyz]))


# ---- the whole clip ----------------------------------------------------------------------------
@dataclass
class RetargetResult:
    """A retargeted clip: the motion and what the quality figures need.

    Attributes:
        motion: the 50 Hz G1 motion (IsaacLab order, FK bodies, filtered velocities).
        human: the performer at 50 Hz (key points, metres, Z up, grounded like the G1).
        targets: the IK targets (stance masks, pins).
        joint_step_bound: the smoothness bound (rad per frame); human_fastest_step: the human's
            fastest limb-angle change (rad per frame).
        scale: G1 leg / human leg; arm_scale: G1 arm / human arm.
        solver_calls_per_frame: mean QP solves per frame after the first (warm-started).
        tree: the kinematic tree of the IK model the motion's FK was computed on (for more FK
            of the same model: the FK's plans are kept per tree).
    """

    motion: Motion
    human: HumanMotion
    targets: Targets
    joint_step_bound: float
    human_fastest_step: float
    scale: float
    arm_scale: float
    solver_calls_per_frame: float = 0.0
    tree: KinematicTree | None = None


def ground_root_height(root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray,
                       stance: np.ndarray, tree: KinematicTree) -> tuple[np.ndarray, float]:
    """(T,) root height correction (m) and the clip's shift: stance feet to z = 0, nothing below.

    The whole clip moves by one shift so the median height of the stance feet is 0 (the lowest
    foot when the human never stands); frames where a foot is still below the floor are then
    lifted, the lift spread over neighbouring frames so the root does not jump.
    """
    heights = foot_heights(root_pos, root_quat, joint_pos, tree)
    down = heights[stance]
    shift = -float(np.median(down)) if down.size else -float(np.min(heights))
    lowest = heights.min(axis=1) + shift
    lift = np.maximum(0.0, -lowest)
    if lift.any():
        radius = 3
        padded = np.pad(lift, radius, mode="edge")
        windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * radius + 1)
        lift = windows.max(axis=1)
    return shift + lift, shift


def retarget_human(
    human: HumanMotion,
    *,
    model: mujoco.MjModel | None = None,
    bodies: list[int] | None = None,
    settings: IKSettings | None = None,
    collision_avoidance: bool = True,
    progress: ProgressFn | None = None,
) -> RetargetResult:
    """Retarget a human (any frame rate) onto the G1; returns the 50 Hz motion and its context.

    Args:
        human: key points (m, Z up) at their own rate; resampled to 50 Hz here.
        model: the IK model (`ik_model`); default: the bundled G1.
        bodies: IsaacLab bodies stored in the motion (default: the 14 tracking bodies).
        settings: IK costs and iterations.
        collision_avoidance: arms vs body, leg vs leg, feet vs floor in the IK.
        progress: called as ``progress(frames_done, frames_total)`` during the IK.
    """
    model = ik_model() if model is None else model
    geometry = G1Geometry.from_model(model)
    at50 = resample_human(human, FPS)
    if at50.frames < 2:
        raise SourceError(f"{human.name}: the clip is shorter than one 50 Hz frame step; nothing to retarget")
    bound, fastest = smoothness_bound(human)
    targets = build_targets(at50, geometry)
    solver = IKSolver(model, joint_step=0.97 * bound, settings=settings, collision_avoidance=collision_avoidance)
    solver.start(targets.pelvis_pos[0], targets.pelvis_rot[0])
    frames = at50.frames
    qpos = np.empty((frames, model.nq))
    first_calls = 0
    for t in range(frames):
        qpos[t] = solver.solve_frame(targets, t, geometry, first=t == 0)
        if t == 0:
            first_calls = solver.solver_calls
        if progress is not None and (t % 25 == 24 or t == frames - 1):
            progress(t + 1, frames)
    r = solver.root_qpos
    root_pos = qpos[:, r:r + 3].copy()
    root_quat = qpos[:, r + 3:r + 7] / np.linalg.norm(qpos[:, r + 3:r + 7], axis=1, keepdims=True)
    joint_pos = qpos[:, solver.qpos_index]
    joint_pos = np.clip(joint_pos, g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1])
    tree = KinematicTree.from_model(model)
    lift, shift = ground_root_height(root_pos, root_quat, joint_pos, targets.stance, tree)
    root_pos[:, 2] += lift
    motion = motion_from_root_and_joints(human.name, root_pos, root_quat, joint_pos, FPS, bodies, tree=tree)
    arm_scale = geometry.arm / arm_length(at50.points)
    calls = (solver.solver_calls - first_calls) / max(1, frames - 1)
    return RetargetResult(motion, at50, targets, bound, fastest, targets.scale, arm_scale, calls, tree)
