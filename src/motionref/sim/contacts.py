"""Contact and self-collision monitoring of a simulated G1.

Two sources, sampled once per control tick:

- **Physical contacts** of the simulation (``MjData.contact``): each is classified as a foot on
  the ground, another body on the ground (a knee, a hand, the pelvis...) or a robot-robot contact.
- **Self-collision probe**: the physical model of a G1 usually has few collision geoms (the
  bundled one: the pelvis, the shoulders and the foot spheres), so arms passing through the torso
  would go unnoticed. The probe is a copy of the model in which *every* robot geom (visual ones
  included) collides with every other robot geom and nothing else; per tick it copies the joint
  configuration, runs the collision detection only (no dynamics, no forces) and reports body pairs
  in penetration. Pairs that touch structurally (a parent and its child, bodies two joints apart,
  or any pair already in contact in the default standing pose or the zero pose) are ignored.

A robot-robot pair (physical or probe) counts when its links overlap by more than
`motionref.validate.self_collision.SELF_COLLISION_DEPTH` (1 cm): the threshold of ``check`` and
``retarget``. What differs is the pose: ``simulate`` measures the *simulated* robot, which lags
or overshoots the reference (an arm swinging into a hip), while ``check`` and ``retarget``
measure the reference's own poses; so a motion can be clear there and collide here.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from motionref.robot import g1
from motionref.robot.model import tree_distance
from motionref.validate.self_collision import SELF_COLLISION_DEPTH

ROBOT_BIT = 1 << 3
"""contype / conaffinity bit the probe gives the robot geoms (robot-robot only)."""

PENETRATION = SELF_COLLISION_DEPTH
"""Penetration depth (m) above which a robot-robot contact counts as a self-collision (the one
threshold of ``check`` and ``retarget``)."""


@dataclass(frozen=True)
class ContactSample:
    """Contacts of one tick.

    Attributes:
        ground_bodies: names of the non-foot robot bodies touching the ground (sorted).
        feet: (left, right) foot in ground contact.
        self_pairs: sorted (body, body) name pairs in collision (physical or probe).
    """

    ground_bodies: tuple[str, ...]
    feet: tuple[bool, bool]
    self_pairs: tuple[tuple[str, str], ...]


class ContactMonitor:
    """Classifies the contacts of a `motionref.sim.simulator.Simulator`'s model and data.

    Args:
        model: the simulation model (after `motionref.sim.simulator.prepare_model`).
        root_body: the pelvis body id.
        probe: also run the self-collision probe (see the module doc).
    """

    def __init__(self, model: mujoco.MjModel, root_body: int, *, probe: bool = True) -> None:
        self.model = model
        self.robot = _subtree(model, root_body)
        self.body_names = [model.body(b).name for b in range(model.nbody)]
        feet = []
        for index in g1.FOOT_BODIES:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, g1.BODY_NAMES[index])
            feet.append(int(body))
        self.feet = tuple(feet)
        self._probe_model: mujoco.MjModel | None = None
        self._probe_data: mujoco.MjData | None = None
        self._ignored: set[tuple[int, int]] = {
            (a, b) for a in self.robot for b in self.robot if a < b and tree_distance(model, a, b) <= 2}
        if probe:
            self._build_probe(root_body)

    # ---- probe -------------------------------------------------------------------------------
    def _build_probe(self, root_body: int) -> None:
        pm = copy.deepcopy(self.model)
        for gid in range(pm.ngeom):
            body = int(pm.geom_bodyid[gid])
            on_robot = body in self.robot and pm.geom_size[gid].any()
            pm.geom_contype[gid] = ROBOT_BIT if on_robot else 0
            pm.geom_conaffinity[gid] = ROBOT_BIT if on_robot else 0
            pm.geom_margin[gid] = 0.0
        for body in range(pm.nbody):  # the broad phase filters on the per-body union of flags
            flag = ROBOT_BIT if body in self.robot else 0
            pm.body_contype[body] = flag
            pm.body_conaffinity[body] = flag
        self._probe_model = pm
        self._probe_data = mujoco.MjData(pm)
        ignored = set(self._ignored)
        # pairs already touching in the rest poses are structural, not collisions
        for qpos in _rest_poses(pm):
            self._probe_data.qpos[:] = qpos
            for pair in self._probe_pairs():
                ignored.add(pair)
        self._ignored = ignored

    def _probe_pairs(self) -> set[tuple[int, int]]:
        pm, pd = self._probe_model, self._probe_data
        assert pm is not None and pd is not None
        mujoco.mj_kinematics(pm, pd)
        mujoco.mj_collision(pm, pd)
        pairs: set[tuple[int, int]] = set()
        for i in range(pd.ncon):
            c = pd.contact[i]
            if c.dist > -PENETRATION:
                continue
            a, b = int(pm.geom_bodyid[c.geom1]), int(pm.geom_bodyid[c.geom2])
            pairs.add((min(a, b), max(a, b)))
        return pairs

    # ---- per tick ------------------------------------------------------------------------------
    def sample(self, data: mujoco.MjData) -> ContactSample:
        """Classify the contacts of ``data`` (the simulation's current state)."""
        m = self.model
        robot, feet = self.robot, self.feet
        ground: set[int] = set()
        foot_contact = [False, False]
        pairs: set[tuple[int, int]] = set()
        for i in range(data.ncon):
            c = data.contact[i]
            a, b = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            ra, rb = a in robot, b in robot
            if ra and rb:
                if c.dist < -PENETRATION and (min(a, b), max(a, b)) not in self._ignored:
                    pairs.add((min(a, b), max(a, b)))
            elif ra or rb:
                body = a if ra else b
                if body == feet[0]:
                    foot_contact[0] = True
                elif body == feet[1]:
                    foot_contact[1] = True
                else:
                    ground.add(body)
        if self._probe_data is not None:
            self._probe_data.qpos[:] = data.qpos
            pairs |= {p for p in self._probe_pairs() if p not in self._ignored}
        names = self.body_names
        return ContactSample(
            tuple(sorted(names[b] for b in ground)),
            (foot_contact[0], foot_contact[1]),
            tuple(sorted((names[a], names[b]) for a, b in pairs)),
        )


def _subtree(model: mujoco.MjModel, root: int) -> set[int]:
    bodies = {root}
    for b in range(model.nbody):
        x = b
        while x not in (0, root):
            x = int(model.body_parentid[x])
        if x == root:
            bodies.add(b)
    return bodies


def _rest_poses(model: mujoco.MjModel) -> list[np.ndarray]:
    """qpos of the default standing pose and of the zero pose (joints at 0)."""
    poses = []
    for joints in (g1.DEFAULT_JOINT_POS_MUJOCO, np.zeros(g1.NUM_JOINTS)):
        qpos = model.qpos0.copy()
        for name, angle in zip(g1.MJCF_JOINT_NAMES_MUJOCO, joints, strict=True):
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            qpos[model.jnt_qposadr[jid]] = angle
        poses.append(qpos)
    return poses
