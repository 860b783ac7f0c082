"""MuJoCo simulation of the G1 under the deployment stack's joint PD (sim2sim of reference motions).

Physics runs at 200 Hz (``dt = 0.005 s``), control at 50 Hz: every control tick sets joint
targets that are held for the four physics steps of the tick. Each physics step applies, per joint
(MuJoCo order, through ``qfrc_applied``; the model's own actuators are disabled)::

    tau = kp * (q_target - q) + kd * (dq_target - dq) [+ qfrc_bias]     (N·m)
    tau = clip(tau, -effort_limit, effort_limit)

with ``kp``, ``kd`` the stack's gains (`motionref.robot.g1.STIFFNESS_MUJOCO` /
``DAMPING_MUJOCO``), the optional gravity/Coriolis feedforward ``qfrc_bias`` of the joint DOFs
(computed by ``mj_step1`` for the current state) and the model's effort limits. The reported
torque is the total, after clipping.

Every joint carries its motor armature (the motor's, doubled where the gains are doubled); a
model whose MJCF lacks it gets it set on the compiled model (PD at these gains is unstable at a
200 Hz step without it).

Harnesses act on the pelvis through ``xfrc_applied`` (world frame) with the stack simulator's
elastic band spring-damper: force ``10000·(p* - p) - 1000·(v - v*)`` (N), torque
``1000·rotvec(q* conj(q)) - 10·(w - w*)`` (N·m):

- ``band``: ``p*`` 1 m above the ground over the initial pelvis position, ``q*`` the initial
  heading (upright), zero target velocities: the robot hangs. `Simulator.drop` releases it.
- ``reference``: ``p*``, ``q*`` (and ``v*``, ``w*`` when given) follow the reference root pose
  of the current frame.
- ``none``: the robot is free.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from motionref.robot import g1
from motionref.robot.model import load_model

Harness = Literal["none", "band", "reference"]
HARNESSES: tuple[str, ...] = ("none", "band", "reference")
Feedforward = Literal["bias", "none"]
FEEDFORWARDS: tuple[str, ...] = ("bias", "none")

PHYSICS_DT = 1.0 / g1.SIMULATION_FREQUENCY
"""Physics step (s): 0.005."""

CONTROL_DT = 1.0 / g1.CONTROL_FREQUENCY
"""Control period (s): 0.02."""

SUBSTEPS = int(round(CONTROL_DT / PHYSICS_DT))
"""Physics steps per control tick (4)."""

FALL_HEIGHT = 0.4
"""Pelvis height (m) under which the robot counts as fallen."""

_ARMATURE_RTOL = 1e-9


@dataclass(frozen=True)
class JointGains:
    """Per-joint PD gains and limits, MuJoCo order (29,).

    Attributes:
        kp: stiffness (N·m/rad).
        kd: damping (N·m·s/rad).
        effort_limit: torque limit (N·m, > 0).
    """

    kp: np.ndarray
    kd: np.ndarray
    effort_limit: np.ndarray

    @classmethod
    def stack(cls, effort_limit: np.ndarray | None = None) -> JointGains:
        """The stack's gains (CONVENTIONS.md) with the given (default: G1) effort limits."""
        limit = g1.EFFORT_LIMIT_MUJOCO if effort_limit is None else effort_limit
        return cls(
            np.array(g1.STIFFNESS_MUJOCO), np.array(g1.DAMPING_MUJOCO), np.array(limit, dtype=np.float64)
        )


@dataclass
class TickResult:
    """What one control tick (four physics steps) did.

    Attributes:
        torque: (29,) total joint torque of the last physics step (N·m, MuJoCo order, clipped).
        max_abs_torque: (29,) max |torque| over the tick's physics steps (N·m).
        saturated: (29,) bool, the command was clipped at the effort limit in a physics step.
    """

    torque: np.ndarray
    max_abs_torque: np.ndarray
    saturated: np.ndarray


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def rotation_vector(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis·angle, rad) of a unit quaternion (w, x, y, z), angle in [0, pi]."""
    w = float(q[0])
    v = np.asarray(q[1:4], dtype=np.float64)
    if w < 0.0:
        w, v = -w, -v
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return 2.0 * v
    return v * (2.0 * math.atan2(s, w) / s)


def heading_only(q: Sequence[float] | np.ndarray) -> np.ndarray:
    """The rotation about world +Z by the heading of q (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    yaw = math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def tilt_angle(q: Sequence[float] | np.ndarray) -> float:
    """Angle (rad) between the body +Z axis of orientation q and world +Z."""
    w, x, y, z = (float(v) for v in q)
    n2 = w * w + x * x + y * y + z * z
    c = 1.0 - 2.0 * (x * x + y * y) / n2 if n2 > 0 else 1.0
    return math.acos(max(-1.0, min(1.0, c)))


def model_effort_limits(model: mujoco.MjModel, dof_joint_ids: Sequence[int]) -> np.ndarray:
    """(29,) effort limits (N·m) of the G1 joints: the joint's ``actuatorfrcrange`` when limited,
    else the actuator's ``forcerange`` / ``ctrlrange·gear`` of a motor on it, else the G1 table."""
    limits = np.array(g1.EFFORT_LIMIT_MUJOCO, dtype=np.float64)
    for k, jid in enumerate(dof_joint_ids):
        if model.jnt_actfrclimited[jid]:
            lo, hi = model.jnt_actfrcrange[jid]
            value = min(abs(lo), abs(hi))
            if value > 0:
                limits[k] = value
                continue
        for a in range(model.nu):
            if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or model.actuator_trnid[a, 0] != jid:
                continue
            gear = abs(float(model.actuator_gear[a, 0])) or 1.0
            if model.actuator_forcelimited[a]:
                value = min(abs(v) for v in model.actuator_forcerange[a])
            elif model.actuator_ctrllimited[a] and model.actuator_gaintype[a] == 0 and model.actuator_biastype[a] == 0:
                value = min(abs(v) for v in model.actuator_ctrlrange[a]) * gear
            else:
                continue
            if value > 0:
                limits[k] = value
                break
    return limits


def prepare_model(model: mujoco.MjModel) -> tuple[mujoco.MjModel, list[str]]:
    """Make a compiled G1 model ready for the PD simulation, in place; returns it and notes.

    Sets the 200 Hz step, disables the model's actuators (torques go through ``qfrc_applied``)
    and sets each G1 joint's armature to the motor armature where the model has none.
    """
    notes: list[str] = []
    model.opt.timestep = PHYSICS_DT
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    filled = []
    for k, name in enumerate(g1.MJCF_JOINT_NAMES_MUJOCO):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        dof = int(model.jnt_dofadr[jid])
        if model.dof_armature[dof] <= 0.0:
            model.dof_armature[dof] = g1.ARMATURE_MUJOCO[k]
            filled.append(g1.JOINT_NAMES_MUJOCO[k])
    if filled:
        notes.append(f"motor armature set on {len(filled)} joint(s) the model left without it")
    return model, notes


class Simulator:
    """The G1 in MuJoCo under the stack's PD, stepped one 50 Hz control tick at a time.

    Args:
        model: a compiled G1 model (default: the bundled one); prepared with `prepare_model`
            (modified in place: pass a model of your own, not a shared one).
        model_path: an MJCF to load instead (``--model``).
        feedforward: ``"bias"`` adds ``qfrc_bias`` (gravity, Coriolis) of the joint DOFs to the PD
            torque; ``"none"`` is PD alone (the stack's robot).
        harness: ``"reference"``, ``"band"`` or ``"none"`` (see the module doc).
        gains: PD gains (default: the stack's, with the model's effort limits).

    Joint arrays are MuJoCo order, angles in rad; the base pose is the pelvis free joint (world
    frame, quaternion w, x, y, z).
    """

    def __init__(
        self,
        model: mujoco.MjModel | None = None,
        *,
        model_path: str | os.PathLike[str] | None = None,
        feedforward: Feedforward = "bias",
        harness: Harness = "reference",
        gains: JointGains | None = None,
    ) -> None:
        if feedforward not in FEEDFORWARDS:
            raise ValueError(f"feedforward must be one of {', '.join(FEEDFORWARDS)}, got {feedforward!r}")
        if harness not in HARNESSES:
            raise ValueError(f"harness must be one of {', '.join(HARNESSES)}, got {harness!r}")
        if model is None:
            model = load_model(None if model_path is None else Path(model_path))
        self.model, self.notes = prepare_model(model)
        self.data = mujoco.MjData(self.model)
        m = self.model
        joint_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in g1.MJCF_JOINT_NAMES_MUJOCO]
        self.joint_ids = np.array(joint_ids, dtype=np.intp)
        qadr = np.array([m.jnt_qposadr[j] for j in joint_ids], dtype=np.intp)
        dadr = np.array([m.jnt_dofadr[j] for j in joint_ids], dtype=np.intp)
        self._qidx: slice | np.ndarray = _as_slice(qadr)
        self._didx: slice | np.ndarray = _as_slice(dadr)
        self.root_body = self._find_root_body()
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE and m.jnt_bodyid[j] == self.root_body]
        if not free:
            raise ValueError("the model's pelvis has no free joint; it cannot be simulated as a floating robot")
        self._root_q = int(m.jnt_qposadr[free[0]])
        self._root_v = int(m.jnt_dofadr[free[0]])
        limits = model_effort_limits(m, joint_ids)
        self.gains = gains if gains is not None else JointGains.stack(limits)
        self.feedforward: Feedforward = feedforward
        self.harness: Harness = harness
        self._q_target = np.array(g1.DEFAULT_JOINT_POS_MUJOCO)
        self._dq_target = np.zeros(g1.NUM_JOINTS)
        self._kp = self.gains.kp.copy()
        self._kd = self.gains.kd.copy()
        self._h_pos = np.array([0.0, 0.0, g1.ELASTIC_BAND_HEIGHT])
        self._h_quat = np.array([1.0, 0.0, 0.0, 0.0])
        self._h_vel = np.zeros(3)
        self._h_angvel = np.zeros(3)
        self.time_ticks = 0

    # ---- setup -------------------------------------------------------------------------------
    def _find_root_body(self) -> int:
        m = self.model
        pelvis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, g1.ROOT_BODY_NAME)
        if pelvis >= 0:
            return int(pelvis)
        body = int(m.jnt_bodyid[self.joint_ids[0]])
        while m.body_parentid[body] != 0:
            body = int(m.body_parentid[body])
        return body

    def reset(
        self,
        root_pos: Sequence[float] | np.ndarray,
        root_quat: Sequence[float] | np.ndarray,
        joint_pos: Sequence[float] | np.ndarray,
        joint_vel: Sequence[float] | np.ndarray | None = None,
        root_lin_vel: Sequence[float] | np.ndarray | None = None,
        root_ang_vel: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Put the robot into a pose (velocities default to zero) and aim the band above it.

        Args:
            root_pos: pelvis position (m, world).
            root_quat: pelvis orientation (w, x, y, z, world); normalized.
            joint_pos: (29,) joint angles (rad, MuJoCo order); also the initial targets.
            joint_vel: (29,) joint velocities (rad/s, MuJoCo order).
            root_lin_vel: pelvis linear velocity (m/s, world).
            root_ang_vel: pelvis angular velocity (rad/s, world frame).
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        quat = np.asarray(root_quat, dtype=np.float64)
        quat = quat / np.linalg.norm(quat)
        rq, rv = self._root_q, self._root_v
        d.qpos[rq : rq + 3] = root_pos
        d.qpos[rq + 3 : rq + 7] = quat
        d.qpos[self._qidx] = joint_pos
        if joint_vel is not None:
            d.qvel[self._didx] = joint_vel
        if root_lin_vel is not None:
            d.qvel[rv : rv + 3] = root_lin_vel
        if root_ang_vel is not None:  # free-joint angular velocity is in the body frame
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, quat)
            d.qvel[rv + 3 : rv + 6] = rot.reshape(3, 3).T @ np.asarray(root_ang_vel, dtype=np.float64)
        self._q_target = np.array(joint_pos, dtype=np.float64)
        self._dq_target = np.zeros(g1.NUM_JOINTS)
        self._kp = self.gains.kp.copy()
        self._kd = self.gains.kd.copy()
        self.aim_band()
        self.time_ticks = 0
        mujoco.mj_forward(m, d)

    def aim_band(self) -> None:
        """Band target: 1 m above the ground over the pelvis, upright with its current heading."""
        pos = self.base_pos
        self._h_pos = np.array([pos[0], pos[1], g1.ELASTIC_BAND_HEIGHT])
        self._h_quat = heading_only(self.base_quat)
        self._h_vel = np.zeros(3)
        self._h_angvel = np.zeros(3)

    def drop(self) -> None:
        """Release the harness (the robot is free from now on)."""
        self.harness = "none"
        self.data.xfrc_applied[self.root_body] = 0.0

    def set_harness(self, harness: Harness) -> None:
        """Switch the harness mode (``band`` re-aims the band above the pelvis)."""
        if harness not in HARNESSES:
            raise ValueError(f"harness must be one of {', '.join(HARNESSES)}, got {harness!r}")
        self.harness = harness
        if harness == "band":
            self.aim_band()
        elif harness == "none":
            self.data.xfrc_applied[self.root_body] = 0.0

    # ---- commands ----------------------------------------------------------------------------
    def command(
        self,
        q_target: Sequence[float] | np.ndarray,
        dq_target: Sequence[float] | np.ndarray | None = None,
        *,
        kp: np.ndarray | None = None,
        kd: np.ndarray | None = None,
    ) -> None:
        """Set the joint targets (rad, rad/s, MuJoCo order) held until the next command.

        ``kp`` / ``kd`` override the gains for this command (e.g. ``kp = 0`` for a damping stop).
        """
        self._q_target = np.array(q_target, dtype=np.float64)
        self._dq_target = np.zeros(g1.NUM_JOINTS) if dq_target is None else np.array(dq_target, dtype=np.float64)
        self._kp = self.gains.kp if kp is None else np.asarray(kp, dtype=np.float64)
        self._kd = self.gains.kd if kd is None else np.asarray(kd, dtype=np.float64)

    def set_reference_root(
        self,
        pos: Sequence[float] | np.ndarray,
        quat: Sequence[float] | np.ndarray,
        lin_vel: Sequence[float] | np.ndarray | None = None,
        ang_vel: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Target of the ``reference`` harness: root pose (m, w-x-y-z, world) and velocities
        (m/s, rad/s, world; default zero)."""
        self._h_pos = np.array(pos, dtype=np.float64)
        q = np.array(quat, dtype=np.float64)
        self._h_quat = q / np.linalg.norm(q)
        self._h_vel = np.zeros(3) if lin_vel is None else np.array(lin_vel, dtype=np.float64)
        self._h_angvel = np.zeros(3) if ang_vel is None else np.array(ang_vel, dtype=np.float64)

    # ---- stepping ----------------------------------------------------------------------------
    def _harness_wrench(self) -> np.ndarray:
        d = self.data
        rq, rv = self._root_q, self._root_v
        pos = d.qpos[rq : rq + 3]
        quat = d.qpos[rq + 3 : rq + 7]
        vel = d.qvel[rv : rv + 3]
        rot = d.xmat[self.root_body].reshape(3, 3)
        omega = rot @ d.qvel[rv + 3 : rv + 6]
        force = g1.ELASTIC_BAND_KP_POS * (self._h_pos - pos) - g1.ELASTIC_BAND_KD_POS * (vel - self._h_vel)
        err = _quat_mul(self._h_quat, np.array([quat[0], -quat[1], -quat[2], -quat[3]]))
        torque = g1.ELASTIC_BAND_KP_ROT * rotation_vector(err) - g1.ELASTIC_BAND_KD_ROT * (omega - self._h_angvel)
        return np.concatenate([force, torque])

    def tick(self) -> TickResult:
        """Run one control tick: `SUBSTEPS` physics steps with the current command."""
        m, d = self.model, self.data
        qi, di = self._qidx, self._didx
        kp, kd, qt, dqt = self._kp, self._kd, self._q_target, self._dq_target
        limit = self.gains.effort_limit
        use_bias = self.feedforward == "bias"
        max_abs = np.zeros(g1.NUM_JOINTS)
        saturated = np.zeros(g1.NUM_JOINTS, dtype=bool)
        tau = np.zeros(g1.NUM_JOINTS)
        for _ in range(SUBSTEPS):
            mujoco.mj_step1(m, d)
            raw = kp * (qt - d.qpos[qi]) + kd * (dqt - d.qvel[di])
            if use_bias:
                raw += d.qfrc_bias[di]
            saturated |= np.abs(raw) >= limit
            tau = np.clip(raw, -limit, limit)
            np.maximum(max_abs, np.abs(tau), out=max_abs)
            d.qfrc_applied[di] = tau
            if self.harness != "none":
                d.xfrc_applied[self.root_body] = self._harness_wrench()
            mujoco.mj_step2(m, d)
        self.time_ticks += 1
        return TickResult(tau, max_abs, saturated)

    # ---- state -------------------------------------------------------------------------------
    def initial_base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The pelvis pose of the model's initial configuration (``qpos0``): position (m), w-x-y-z."""
        q0 = self.model.qpos0
        rq = self._root_q
        quat = np.array(q0[rq + 3 : rq + 7])
        return np.array(q0[rq : rq + 3]), quat / np.linalg.norm(quat)

    @property
    def q(self) -> np.ndarray:
        """(29,) joint angles (rad, MuJoCo order), a copy."""
        return np.array(self.data.qpos[self._qidx])

    @property
    def dq(self) -> np.ndarray:
        """(29,) joint velocities (rad/s, MuJoCo order), a copy."""
        return np.array(self.data.qvel[self._didx])

    @property
    def base_pos(self) -> np.ndarray:
        """Pelvis position (m, world)."""
        return np.array(self.data.qpos[self._root_q : self._root_q + 3])

    @property
    def base_quat(self) -> np.ndarray:
        """Pelvis orientation (w, x, y, z, world): the IMU quaternion ``qpos[3:7]``."""
        return np.array(self.data.qpos[self._root_q + 3 : self._root_q + 7])

    @property
    def gyro(self) -> np.ndarray:
        """Pelvis angular velocity (rad/s) in the pelvis frame: the free joint's ``qvel[3:6]``."""
        return np.array(self.data.qvel[self._root_v + 3 : self._root_v + 6])

    @property
    def q_target(self) -> np.ndarray:
        """(29,) current joint position targets (rad, MuJoCo order)."""
        return self._q_target.copy()

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return float(self.data.time)


def _as_slice(indexes: np.ndarray) -> slice | np.ndarray:
    """A slice when the indexes are consecutive (faster numpy access), else the index array."""
    if len(indexes) and np.all(np.diff(indexes) == 1):
        return slice(int(indexes[0]), int(indexes[-1]) + 1)
    return indexes
