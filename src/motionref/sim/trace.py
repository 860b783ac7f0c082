"""Driving a `Simulator` from the playback `Player`, and the per-tick trace it leaves.

One control tick (50 Hz), as the stack's loop with a simulated robot:

1. the `Player` ticks with the simulated pelvis orientation (the IMU quaternion), so heading and
   anchor observations are what a policy would see;
2. joint targets: the reference ``joint_pos[frame]`` (IsaacLab -> MuJoCo order), velocity target
   ``joint_vel[frame]`` (zeros without it);
3. the ``reference`` harness aims at the reference root pose of the frame, mapped into the robot's
   world by the heading alignment ``apply`` (see `ReferenceRoot`);
4. four 200 Hz physics steps; the state after them is the tick's *measured sample*, paired with
   the tick's target (tracking error, recording).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from motionref.motion import Motion
from motionref.robot import g1
from motionref.runtime import _fastquat as fq
from motionref.runtime.player import Player, TickState
from motionref.sim.contacts import ContactMonitor, ContactSample
from motionref.sim.simulator import Simulator, TickResult


class MotionTargets:
    """A motion's per-frame targets in the simulator's conventions (MuJoCo order, rad, rad/s)."""

    def __init__(self, motion: Motion) -> None:
        if motion.joint_pos is None or motion.joint_pos.shape[1] != g1.NUM_JOINTS:
            raise ValueError(
                f"motion {motion.name!r} needs joint_pos with {g1.NUM_JOINTS} joints to be simulated"
            )
        self.motion = motion
        self.q = np.ascontiguousarray(g1.isaaclab_to_mujoco(motion.joint_pos))
        if motion.joint_vel is not None and motion.joint_vel.shape == motion.joint_pos.shape:
            self.dq = np.ascontiguousarray(g1.isaaclab_to_mujoco(motion.joint_vel))
        else:
            self.dq = np.zeros_like(self.q)
        self.root_pos = motion.root_pos
        self.root_quat = motion.root_quat
        self.root_lin_vel = None if motion.body_lin_vel is None else motion.body_lin_vel[:, 0]
        self.root_ang_vel = None if motion.body_ang_vel is None else motion.body_ang_vel[:, 0]

    @property
    def has_root(self) -> bool:
        """Whether the motion has a root pose (``body_pos`` and ``body_quat`` group 0)."""
        return self.root_pos is not None and self.root_quat is not None

    def initial_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Frame 0 root pose; without one: upright at the standing pelvis height."""
        if self.has_root:
            return np.array(self.root_pos[0]), np.array(self.root_quat[0])  # type: ignore[index]
        return np.array([0.0, 0.0, g1.STANDING_PELVIS_HEIGHT]), np.array([1.0, 0.0, 0.0, 0.0])


class ReferenceRoot:
    """Target of the ``reference`` harness: the reference root pose in the robot's world.

    ``p* = rotate(apply, root_pos[f]) + offset``, ``q* = apply * root_quat[f]`` (velocities rotated
    by ``apply``), where ``offset`` (horizontal) is captured whenever the player re-initialises the
    heading, so that the target starts where the robot is. When the robot starts on the motion's
    first frame (``motionref simulate``) ``apply`` is the identity and the offset zero.
    """

    def __init__(self) -> None:
        self.offset = np.zeros(3)

    def update(self, sim: Simulator, targets: MotionTargets, state: TickState, reinit: bool) -> None:
        """Aim ``sim``'s harness for the tick ``state`` (``reinit``: the tick re-initialised)."""
        if not targets.has_root or state.apply_quat is None:
            return
        f = state.frame
        apply = state.apply_quat
        pos = np.array(fq.rotate(apply, targets.root_pos[f]))  # type: ignore[index]
        if reinit:
            self.offset = sim.base_pos - pos
            self.offset[2] = 0.0
        r = targets.root_quat[f]  # type: ignore[index]
        quat = fq.mul(apply, (float(r[0]), float(r[1]), float(r[2]), float(r[3])))
        lin = None if targets.root_lin_vel is None else fq.rotate(apply, targets.root_lin_vel[f])
        ang = None if targets.root_ang_vel is None else fq.rotate(apply, targets.root_ang_vel[f])
        sim.set_reference_root(pos + self.offset, quat, lin, ang)


@dataclass
class SimTrace:
    """Per-tick record of a simulated motion (one row per control tick, 50 Hz).

    Attributes:
        name: motion name.
        frame: (T,) frame played at each tick.
        q, dq: (T, 29) measured joint angles (rad) / velocities (rad/s) after the tick, MuJoCo order.
        q_ref: (T, 29) the tick's joint targets (rad, MuJoCo order).
        torque_max: (T, 29) max |total torque| during the tick (N·m).
        saturated: (T, 29) the torque hit the effort limit during the tick.
        base_pos: (T, 3) pelvis position after the tick (m, world).
        base_quat: (T, 4) pelvis orientation after the tick (w, x, y, z, world).
        contacts: per tick `ContactSample` (empty when not monitored).
        effort_limit: (29,) effort limits (N·m).
    """

    name: str
    effort_limit: np.ndarray
    frame: list[int] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    dq: list[np.ndarray] = field(default_factory=list)
    q_ref: list[np.ndarray] = field(default_factory=list)
    torque_max: list[np.ndarray] = field(default_factory=list)
    saturated: list[np.ndarray] = field(default_factory=list)
    base_pos: list[np.ndarray] = field(default_factory=list)
    base_quat: list[np.ndarray] = field(default_factory=list)
    contacts: list[ContactSample] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.frame)

    def append(
        self, sim: Simulator, frame: int, q_ref: np.ndarray, result: TickResult, contact: ContactSample | None
    ) -> None:
        """Add the sample of one tick (the simulator's state after it)."""
        self.frame.append(int(frame))
        self.q.append(sim.q)
        self.dq.append(sim.dq)
        self.q_ref.append(np.array(q_ref))
        self.torque_max.append(result.max_abs_torque)
        self.saturated.append(result.saturated)
        self.base_pos.append(sim.base_pos)
        self.base_quat.append(sim.base_quat)
        if contact is not None:
            self.contacts.append(contact)

    def arrays(self) -> dict[str, np.ndarray]:
        """The numeric fields as stacked arrays."""
        return {
            "frame": np.asarray(self.frame, dtype=np.int64),
            "q": np.asarray(self.q).reshape(-1, g1.NUM_JOINTS),
            "dq": np.asarray(self.dq).reshape(-1, g1.NUM_JOINTS),
            "q_ref": np.asarray(self.q_ref).reshape(-1, g1.NUM_JOINTS),
            "torque_max": np.asarray(self.torque_max).reshape(-1, g1.NUM_JOINTS),
            "saturated": np.asarray(self.saturated, dtype=bool).reshape(-1, g1.NUM_JOINTS),
            "base_pos": np.asarray(self.base_pos).reshape(-1, 3),
            "base_quat": np.asarray(self.base_quat).reshape(-1, 4),
        }


def start_at_first_frame(sim: Simulator, targets: MotionTargets) -> None:
    """Reset ``sim`` to the motion's frame 0 (pose and velocities) and aim the band above it."""
    pos, quat = targets.initial_pose()
    lin = None if targets.root_lin_vel is None else targets.root_lin_vel[0]
    ang = None if targets.root_ang_vel is None else targets.root_ang_vel[0]
    sim.reset(pos, quat, targets.q[0], targets.dq[0], lin, ang)


def simulate_motion(
    motion: Motion,
    sim: Simulator,
    *,
    monitor: ContactMonitor | None = None,
    publisher: object | None = None,
) -> SimTrace:
    """Simulate ``motion`` from its first frame (robot initialised to that pose) to its end.

    The `Player` plays the motion (T pressed before the first tick) and ticks with the simulated
    base orientation until the motion completes: one tick per frame. ``publisher`` (a
    `motionref.runtime.stream.DebugPublisher`) gets target and measured state every tick.
    """
    targets = MotionTargets(motion)
    if sim.harness == "reference" and not targets.has_root:
        raise ValueError(
            f"motion {motion.name!r} has no root pose (body_pos/body_quat): the reference harness "
            "needs one; use --harness band or --no-harness"
        )
    start_at_first_frame(sim, targets)
    player = Player([motion], warn_unknown_keys=False)
    player.press("T")
    reference = ReferenceRoot()
    trace = SimTrace(motion.name, sim.gains.effort_limit.copy())
    while True:
        reinit = player.reinit_heading
        state = player.tick(sim.base_quat)
        step_tick(sim, targets, state, reinit, reference, trace, monitor, publisher)
        if state.completed or not player.playing:
            break
    return trace


def step_tick(
    sim: Simulator,
    targets: MotionTargets,
    state: TickState,
    reinit: bool,
    reference: ReferenceRoot,
    trace: SimTrace | None,
    monitor: ContactMonitor | None,
    publisher: object | None,
) -> TickResult:
    """Command, harness, physics and bookkeeping of one tick whose player state is ``state``."""
    f = state.frame
    sim.command(targets.q[f], targets.dq[f])
    if sim.harness == "reference":
        reference.update(sim, targets, state, reinit)
    result = sim.tick()
    if trace is not None:
        contact = monitor.sample(sim.data) if monitor is not None else None
        trace.append(sim, f, targets.q[f], result, contact)
    if publisher is not None:
        publish_measured(publisher, targets.motion, state, sim)
    return result


def publish_measured(publisher: object, motion: Motion, state: TickState, sim: Simulator, **extra: object) -> None:
    """Send ``g1_debug`` with the reference as target and the simulated robot as measured."""
    # pyzmq and msgpack load only when a run publishes (the publisher has loaded them by now)
    from motionref.runtime.stream import build_debug_message

    message = build_debug_message(motion, state, measured_joint_pos=g1.mujoco_to_isaaclab(sim.q))
    message["base_trans_measured"] = sim.base_pos.tolist()
    message["base_quat_measured"] = sim.base_quat.tolist()
    for key, value in extra.items():
        message[key] = value.tolist() if hasattr(value, "tolist") else value  # type: ignore[union-attr]
    publisher.send(message)  # type: ignore[attr-defined]
