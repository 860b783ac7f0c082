"""``motionref deploy``: run the user's tracking policy on a dataset, sim2sim or on recorded states.

One control tick (50 Hz), as the stack's loop in reference-motion tracking mode: keys -> read the
robot state (IMU quaternion, gyro, joints) -> `Player` tick with the IMU orientation (heading
update) -> observations and encoder -> decoder -> joint targets ``q_target`` (MuJoCo order) ->
advance the motion frame (`motionref.runtime.policy.TrackingPolicy`).

The motions come from a dataset, or (``--input zmq://HOST:PORT``) from the stack's ZMQ pose
stream (`motionref.runtime.pose_input`): the newest message is merged into the streamed motion
before each tick, ticks are paced at 50 Hz, the stream is read during the ramp too, and
``--record`` records the streamed motion as the stack's recorder does. Keys G/H and B/V change
the left / right arm's ``vr_3point_compliance`` by 0.1 (`COMPLIANCE_KEYS`).

Robot states come from

- ``--replay-states STATES.csv`` (`motionref.runtime.states_csv`): recorded states and keys, as
  fast as possible; or
- ``--sim``: the G1 simulated in MuJoCo (`motionref.sim.simulator.Simulator`, 200 Hz physics, PD at
  the stack's gains, no feedforward: ``tau = kp (q_target - q) - kd dq``, clipped to the effort
  limits). The robot starts in the model's initial pose (joints at zero; with ``--harness band``
  hanging 1 m above the ground, key ``9`` drops it); a 3 s linear ramp takes the PD targets from
  the measured pose to the default pose before control starts. Safety: if any joint turns faster
  than 35 rad/s the policy stops and a damping command (``kp = 0``) holds for the rest of the run.

Outputs: ``--log OUT.npz`` (per control tick ``encoder_input``, ``policy_input``, ``action``,
``q_target``, ``motion_index``, ``frame``, ``playing``), ``--zmq-out`` (``g1_debug``),
``--record`` (simulated takes), and a tracking summary per motion: mean joint error (rad, measured
against the reference frame), root drift (m, horizontal, the robot's displacement against the
heading-aligned reference's since the motion (re)started; sim only) and falls (pelvis below
0.4 m; sim only).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rich.text import Text

from motionref.errors import UsageError
from motionref.io.folder import save_npz_atomically
from motionref.motion import Motion
from motionref.robot import g1
from motionref.runtime import _fastquat as fq
from motionref.runtime.play import (
    SILENT,
    Pacer,
    PathArg,
    PlayerLoop,
    RawKeyboard,
    Reporter,
    load_motions,
    report_recorded,
    run_outputs,
)
from motionref.runtime.player import TickState
from motionref.runtime.policy import PolicyInputError, PolicyStep, TrackingPolicy
from motionref.runtime.pose_input import (
    PoseSubscriber,
    StreamedMotion,
    StreamPlayer,
    StreamProtocolError,
)
from motionref.runtime.recorder import StreamRecorder
from motionref.runtime.robot_state import RobotState
from motionref.runtime.states_csv import StateRow, read_states
from motionref.sim.play import BAND_KEY
from motionref.sim.session_recorder import SimRecorder
from motionref.sim.simulator import FALL_HEIGHT, HARNESSES, Simulator
from motionref.sim.trace import MotionTargets, ReferenceRoot, publish_measured
from motionref.sim.viewer import Viewer

SAFETY_JOINT_SPEED = 35.0
"""Joint speed (rad/s) above which the policy is stopped (damping command)."""

RAMP_SECONDS = 3.0
"""Duration (s) of the ramp from the measured pose to the default pose before control starts."""

COMPLIANCE_KEYS = {"G": (0, 0.1), "H": (0, -0.1), "B": (1, 0.1), "V": (1, -0.1)}
"""The stack's compliance keys: G / H raise / lower the left arm's ``vr_3point_compliance`` by
0.1, B / V the right arm's (clamped to [0, 0.5])."""

LOG_KEYS = ("encoder_input", "policy_input", "action", "q_target", "motion_index", "frame", "playing", "encoder_mode")


@dataclass(frozen=True)
class DeployOptions:
    """How `deploy` runs: the ``motionref deploy`` flags.

    Attributes:
        decoder: the decoder ONNX model (input ``obs_dict``, output ``action``).
        obs_config: the observation config YAML of the policy.
        encoder: the encoder ONNX model (needed when ``token_state`` is enabled).
        replay_states: feed these recorded robot states (`motionref.runtime.states_csv`) instead
            of a simulator; exactly one of ``replay_states`` and ``sim``.
        sim: run the policy on the simulated G1 (MuJoCo, the stack's PD).
        harness: ``sim`` only: ``none`` (default), ``band`` (hangs 1 m above the ground; key 9
            drops it) or ``reference``.
        model_path: ``sim`` only: a G1 MJCF instead of the bundled model (None: bundled).
        viewer: ``sim`` only: show the MuJoCo viewer when a display exists.
        zmq_out: publish ``g1_debug`` on this ZMQ address.
        record: ``sim`` only: record the simulated takes under ``<record_dir>/recorded_motion/``.
        record_dir: base folder of ``record`` (the stack's is ``reference``).
        log: write the per-tick log (``LOG_KEYS``, ``np.savez``) to this file.
        seconds: ``sim``: stop after this many seconds of control (s, after the 3 s ramp;
            None: until O, or the end of ``autoplay``).
        autoplay: press T when control starts and N, T whenever a motion completes.
        realtime: ask for ``SCHED_FIFO`` scheduling during a real-time run (Linux, needs the
            privilege; skipped without it).
        encoder_mode: ``stack`` (every motion starts in mode 0), ``auto`` (motions with SMPL data
            in mode 2), a mode name (``g1``, ``teleop``, ``smpl``) or id; failing modes fall back.
        compliance: ``vr_3point_compliance`` [left, right, head] (default 0.5, 0.5, 0).
        input: play the stack's ZMQ pose stream from this address (``zmq://HOST:PORT``) instead
            of a dataset (`motionref.runtime.pose_input`); ticks are then paced at 50 Hz and
            ``record`` records the streamed motion (no ``sim`` needed).
        input_timeout: seconds to wait for the first pose message (s).
    """

    decoder: PathArg
    obs_config: PathArg
    encoder: PathArg | None = None
    replay_states: PathArg | None = None
    sim: bool = False
    harness: str = "none"
    model_path: PathArg | None = None
    viewer: bool = False
    zmq_out: str | None = None
    record: bool = False
    record_dir: PathArg = "reference"
    log: PathArg | None = None
    seconds: float | None = None
    autoplay: bool = False
    realtime: bool = False
    encoder_mode: str = "stack"
    compliance: tuple[float, float, float] = (0.5, 0.5, 0.0)
    input: str | None = None
    input_timeout: float = 10.0


# ---- log ---------------------------------------------------------------------------------------
class DeployLog:
    """Per control tick inputs and outputs of the policy (the ``--log`` npz)."""

    def __init__(self) -> None:
        self._rows: dict[str, list] = {k: [] for k in LOG_KEYS}

    def __len__(self) -> int:
        return len(self._rows["frame"])

    def append(self, state: TickState, step: PolicyStep) -> None:
        r = self._rows
        r["encoder_input"].append(step.encoder_input)
        r["policy_input"].append(step.policy_input)
        r["action"].append(step.action)
        r["q_target"].append(step.q_target)
        r["motion_index"].append(state.motion_index)
        r["frame"].append(state.frame)
        r["playing"].append(state.playing)
        r["encoder_mode"].append(step.encoder_mode)

    def arrays(self) -> dict[str, np.ndarray]:
        """``encoder_input`` / ``policy_input`` (ticks, n) float32, ``action`` / ``q_target``
        (ticks, 29) float64, ``motion_index`` / ``frame`` / ``encoder_mode`` (the mode id that
        fed the encoder, -1 without one) int64, ``playing`` bool."""
        r = self._rows
        n = len(self)
        enc = r["encoder_input"][0].size if n else 0
        pol = r["policy_input"][0].size if n else 0
        return {
            "encoder_input": np.asarray(r["encoder_input"], dtype=np.float32).reshape(n, enc),
            "policy_input": np.asarray(r["policy_input"], dtype=np.float32).reshape(n, pol),
            "action": np.asarray(r["action"], dtype=np.float64).reshape(n, g1.NUM_JOINTS),
            "q_target": np.asarray(r["q_target"], dtype=np.float64).reshape(n, g1.NUM_JOINTS),
            "motion_index": np.asarray(r["motion_index"], dtype=np.int64),
            "frame": np.asarray(r["frame"], dtype=np.int64),
            "playing": np.asarray(r["playing"], dtype=bool),
            "encoder_mode": np.asarray(r["encoder_mode"], dtype=np.int64),
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        save_npz_atomically(path, self.arrays())


# ---- tracking summary ------------------------------------------------------------------------------
@dataclass
class MotionTracking:
    """Tracking numbers of one motion over the control ticks it was the current motion.

    Attributes:
        name: the motion.
        ticks: control ticks; ``playing_ticks`` of them playing.
        mean_joint_error_rad: mean over ticks and joints of |measured - reference| (rad).
        max_root_drift_m: largest horizontal root drift (m; None without a measured position).
        falls: times the pelvis went below 0.4 m (None without a measured position).
    """

    name: str
    ticks: int = 0
    playing_ticks: int = 0
    error_sum: float = 0.0
    max_root_drift_m: float | None = None
    falls: int | None = None
    mode_ticks: dict[int, int] = field(default_factory=dict)
    """Control ticks per encoder mode id (empty without an encoder)."""

    @property
    def mean_joint_error_rad(self) -> float:
        return self.error_sum / self.ticks if self.ticks else math.nan


class TrackingSummary:
    """Accumulates `MotionTracking` per motion, tick by tick."""

    def __init__(self, motions: Sequence[Motion]) -> None:
        self.motions = list(motions)
        self.per_motion = [MotionTracking(m.name) for m in self.motions]
        self._anchor: tuple[np.ndarray, np.ndarray] | None = None
        self._down = False
        self.safety_stop: str | None = None

    def update(
        self, state: TickState, robot: RobotState, base_pos: np.ndarray | None, reinit: bool, mode: int = -1
    ) -> None:
        """One control tick: ``robot`` read at the tick, ``base_pos`` the pelvis (m, world),
        ``mode`` the encoder mode id that fed the encoder (-1: none)."""
        motion = self.motions[state.motion_index]
        entry = self.per_motion[state.motion_index]
        entry.ticks += 1
        if mode >= 0 or entry.mode_ticks:
            entry.mode_ticks[mode] = entry.mode_ticks.get(mode, 0) + 1
        entry.playing_ticks += int(state.playing)
        if motion.joint_pos is not None:
            ref = motion.joint_pos[state.frame]
            entry.error_sum += float(np.mean(np.abs(g1.mujoco_to_isaaclab(robot.q) - ref)))
        if base_pos is None:
            return
        if entry.falls is None:
            entry.falls = 0
        down = bool(base_pos[2] < FALL_HEIGHT)
        if down and not self._down:
            entry.falls += 1  # counted for the motion during which the robot went down
        self._down = down
        root = motion.root_pos
        if root is None or state.apply_quat is None:
            return
        ref_xy = np.array(fq.rotate(state.apply_quat, root[state.frame]))[:2]
        if reinit or self._anchor is None:
            self._anchor = (np.array(base_pos[:2]), ref_xy)
        robot0, ref0 = self._anchor
        drift = float(np.linalg.norm((base_pos[:2] - robot0) - (ref_xy - ref0)))
        entry.max_root_drift_m = drift if entry.max_root_drift_m is None else max(entry.max_root_drift_m, drift)

    def lines(self) -> list[str]:
        """The human-readable summary."""
        out = ["tracking summary:"]
        for e in self.per_motion:
            if e.ticks == 0:
                continue
            drift = "n/a" if e.max_root_drift_m is None else f"{e.max_root_drift_m:.3f} m"
            falls = "n/a" if e.falls is None else str(e.falls)
            modes = ""
            if e.mode_ticks:
                modes = ", encoder mode " + " ".join(f"{m}x{n}" for m, n in sorted(e.mode_ticks.items()))
            out.append(
                f"  {e.name}: {e.ticks} ticks ({e.playing_ticks} playing), mean joint error "
                f"{e.mean_joint_error_rad:.4f} rad, max root drift {drift}, falls {falls}{modes}"
            )
        if self.safety_stop:
            out.append(f"  safety stop: {self.safety_stop}")
        return out


# ---- the control loop ----------------------------------------------------------------------------
class DeployRuntime(PlayerLoop):
    """Player + policy (+ outputs), one control tick per `control_tick` call.

    Args:
        motions: the dataset.
        policy: the tracking policy on ``motions``.
        log: per-tick log; publisher: ``g1_debug``; recorder: simulated takes (sim only).
        autoplay: press T at the first tick and, when a motion completes, N then T.
        stream: the pose stream whose newest message is merged before each tick (its player
            replaces the keyboard player; the streamed motion is motion 0).
    """

    recorder: SimRecorder | None

    def __init__(
        self,
        motions: Sequence[Motion],
        policy: TrackingPolicy,
        *,
        log: DeployLog | None = None,
        publisher: object | None = None,
        recorder: SimRecorder | None = None,
        autoplay: bool = False,
        stream: StreamedMotion | None = None,
    ) -> None:
        super().__init__(motions, publisher=publisher, recorder=recorder)
        self.stream = stream
        self.stream_recorder: StreamRecorder | None = None
        if stream is not None and stream.player is not None:
            self.player = stream.player
        self.policy = policy
        self.log = log
        self.summary = TrackingSummary(self.motions)
        self.autoplay = autoplay
        self.completed_motions = 0
        self._pending = "T" if autoplay else ""
        self.last_reinit = False

    def control_tick(
        self, keys: str, robot: RobotState, base_pos: np.ndarray | None = None
    ) -> tuple[TickState, PolicyStep] | None:
        """Press ``keys``, tick with ``robot`` (read at this tick); None once O was pressed."""
        player = self.player
        if self.stream is not None:
            self._merge_stream()
        keys = self._pending + keys
        self._pending = ""
        if "Z" in keys.upper():  # the stack's key Z: the current motion's encoder mode 0 -> 1, else -> 0
            for _ in range(keys.upper().count("Z")):
                self.policy.toggle_mode(player.motion_index)
            keys = keys.replace("Z", "").replace("z", "")
        for key, (side, delta) in COMPLIANCE_KEYS.items():  # the stack's compliance keys, +-0.1
            count = keys.upper().count(key)
            for _ in range(count):
                self.policy.adjust_compliance(side, delta)
            if count:
                keys = keys.replace(key, "").replace(key.lower(), "")
        if not self.press(keys, robot.imu_quat):
            return None
        reinit = self.last_reinit = player.reinit_heading
        state = player.tick(robot.imu_quat)
        step = self.policy.step(state, robot)
        if isinstance(player, StreamPlayer):
            player.advance(self.policy.window_span)
        if self.stream_recorder is not None:
            self.stream_recorder.record(self.motions[state.motion_index], state)
        if self.log is not None:
            self.log.append(state, step)
        self.summary.update(state, robot, base_pos, reinit, step.encoder_mode)
        if state.completed:
            self.completed_motions += 1
            if self.autoplay:
                self._pending = "NT" if len(self.motions) > 1 else "T"
        return state, step

    def _merge_stream(self) -> None:
        """The newest pose message, merged: the streamed motion's new window everywhere."""
        assert self.stream is not None
        result = self.stream.update(0)
        if result is None:
            return
        self.motions[0] = self.summary.motions[0] = result.motion
        self.policy.replace_motion(0, result.motion, result.encoder_mode)
        if self.stream.vr is not None:
            self.policy.set_vr_input(self.stream.vr)


@dataclass(frozen=True)
class DeployResult:
    """What a `deploy` run did.

    Attributes:
        control_ticks: ticks the policy ran (the ramp and the damping after a safety stop
            excluded).
        elapsed_s: wall time of the run (s).
        tracking: the tracking numbers of each motion (`MotionTracking`; ``ticks`` 0 for a
            motion never played).
        safety_stop: why the policy was stopped (sim), None when it was not.
        simulated_s: simulated time (s), the ramp included (None for replayed states).
        pelvis_height_m: the simulated pelvis height at the end (m; None for replayed states).
        interrupted: Ctrl-C ended it (what was written up to then is complete).
        recorded: the simulated take folders written (``record``).
    """

    control_ticks: int
    elapsed_s: float
    tracking: tuple[MotionTracking, ...]
    safety_stop: str | None = None
    simulated_s: float | None = None
    pelvis_height_m: float | None = None
    interrupted: bool = False
    recorded: tuple[Path, ...] = ()


def run_replay(runtime: DeployRuntime, rows: Sequence[StateRow]) -> int:
    """Feed recorded states tick by tick (keys, then the state read at the tick); returns ticks.

    As fast as possible, or at 50 Hz when the motion is streamed."""
    ticks = 0
    pacer = Pacer(g1.CONTROL_FREQUENCY) if runtime.stream is not None else None
    for row in rows:
        if pacer is not None:
            pacer.wait()
        result = runtime.control_tick(row.keys, row.state)
        if result is None:
            break
        ticks += 1
        if runtime.publisher is not None:
            state, step = result
            _publish_replayed(runtime.publisher, runtime.motions[state.motion_index], state, row.state.q, step)
    return ticks


def _publish_replayed(publisher: object, motion: Motion, state: TickState, q_mj: np.ndarray, step: PolicyStep) -> None:
    """``g1_debug`` of a replayed tick: the recorded joints as measured, the policy's targets."""
    # pyzmq and msgpack load only when a run publishes (the publisher has loaded them by now)
    from motionref.runtime.stream import build_debug_message

    message = build_debug_message(motion, state, measured_joint_pos=g1.mujoco_to_isaaclab(np.asarray(q_mj)))
    message["policy_q_target"] = step.q_target.tolist()
    publisher.send(message)  # type: ignore[attr-defined]


class SimDeploy:
    """The simulated robot under the policy: start pose, ramp, control, safety stop.

    Args:
        runtime: the control loop.
        sim: the simulator (``feedforward="none"``: the stack's PD).
    """

    def __init__(self, runtime: DeployRuntime, sim: Simulator) -> None:
        self.runtime = runtime
        self.sim = sim
        self.configured_harness = sim.harness
        start_pos, start_quat = sim.initial_base_pose()
        sim.reset(start_pos, start_quat, np.zeros(g1.NUM_JOINTS))
        if sim.harness == "reference":
            sim.set_harness("band")  # nothing to follow before control starts
        self.ramp_ticks = int(round(RAMP_SECONDS * g1.CONTROL_FREQUENCY))
        self._ramp_from = sim.q
        self.ticks = 0
        self.control_ticks = 0
        self.stopped = False
        self._reference = ReferenceRoot()
        self._targets = [MotionTargets(m) for m in runtime.motions] if self.configured_harness == "reference" else []

    @property
    def ramping(self) -> bool:
        return self.ticks < self.ramp_ticks

    def _band_key(self, keys: str) -> str:
        if BAND_KEY not in keys:
            return keys
        for _ in range(keys.count(BAND_KEY)):
            if self.sim.harness == "none":
                self.sim.set_harness("band")
            else:
                self.sim.drop()
        return keys.replace(BAND_KEY, "")

    def tick(self, keys: str = "") -> bool:
        """One 50 Hz tick (ramp, control or damping); False once O was pressed."""
        sim = self.sim
        keys = self._band_key(keys)
        if self.runtime.stream is not None and (self.ramping or self.stopped):
            self.runtime.stream.hold()  # keep reading: no stale backlog when control starts
        if self.ramping:
            if "O" in keys.upper():
                return False
            s = (self.ticks + 1) / self.ramp_ticks
            sim.command((1.0 - s) * self._ramp_from + s * np.array(g1.DEFAULT_JOINT_POS_MUJOCO))
            sim.tick()
            self.ticks += 1
            return True
        if self.stopped:
            if "O" in keys.upper():
                return False
            sim.command(sim.q, kp=np.zeros(g1.NUM_JOINTS), kd=sim.gains.kd)
            sim.tick()
            self.ticks += 1
            return True
        robot = RobotState.of(sim.base_quat, sim.gyro, sim.q, sim.dq)
        speed = np.abs(robot.dq)
        if float(speed.max()) > SAFETY_JOINT_SPEED:
            k = int(speed.argmax())
            self.stopped = True
            self.runtime.summary.safety_stop = (
                f"{g1.JOINT_NAMES_MUJOCO[k]} at {speed[k]:.1f} rad/s > {SAFETY_JOINT_SPEED:g} rad/s "
                f"after {self.control_ticks / g1.CONTROL_FREQUENCY:.2f} s of control: damping command"
            )
            return self.tick("")
        if self.control_ticks == 0 and self.configured_harness == "reference":
            sim.set_harness("reference")
        result = self.runtime.control_tick(keys, robot, sim.base_pos)
        if result is None:
            return False
        state, step = result
        sim.command(step.q_target)
        if sim.harness == "reference":
            self._reference.update(sim, self._targets[state.motion_index], state, self.runtime.last_reinit)
        tick = sim.tick()
        self.ticks += 1
        self.control_ticks += 1
        motion = self.runtime.motions[state.motion_index]
        if self.runtime.recorder is not None:
            self.runtime.recorder.record(motion, state, sim, tick)
        if self.runtime.publisher is not None:
            publish_measured(self.runtime.publisher, motion, state, sim, policy_q_target=step.q_target)
        return True


def deploy(
    dataset_path: PathArg | None,
    options: DeployOptions,
    *,
    motions: Sequence[Motion] | None = None,
    reporter: Reporter | None = None,
) -> DeployResult:
    """Run the policy on ``options.replay_states`` or ``options.sim``; reports the tracking
    summary (and what was written) to ``reporter``.

    Raises `UsageError` for options that cannot be used, `InputError` / ``OSError`` for inputs
    that cannot be read (a policy, config or states file).
    """
    say = reporter or SILENT
    o = options
    if (o.replay_states is None) == (not o.sim):
        raise UsageError("choose the robot states: --replay-states STATES.csv or --sim")
    if o.harness not in HARNESSES:
        raise UsageError(f"--harness must be one of {', '.join(HARNESSES)}, got {o.harness!r}")
    if not o.sim and (o.record and o.input is None or o.viewer or o.harness != "none" or o.model_path is not None):
        raise UsageError("--record (without --input), --viewer, --harness and --model need --sim")
    if o.seconds is not None and o.seconds <= 0:
        raise UsageError(f"--seconds must be positive, got {o.seconds}")
    rows = read_states(o.replay_states) if o.replay_states is not None else None
    with contextlib.ExitStack() as resources:
        stream = None
        if o.input is not None:
            if dataset_path is not None or motions is not None:
                raise UsageError("--input plays the streamed motion: give no DATASET with it")
            stream = _open_stream(o, resources, say)
            assert stream.player is not None
            all_motions = [stream.player.motion]
        else:
            if dataset_path is None and motions is None:
                raise UsageError("give a DATASET to play, or --input zmq://HOST:PORT")
            all_motions = load_motions(dataset_path, motions)
        policy = TrackingPolicy(all_motions, o.obs_config, o.decoder, o.encoder, o.encoder_mode, o.compliance)
        if stream is not None:
            policy.replace_motion(0, all_motions[0], 0 if stream.merger.protocol == 1 else 2)
            policy.set_vr_input(stream.vr)
        return _deploy(policy, rows, stream, o, say)


def _open_stream(o: DeployOptions, resources: contextlib.ExitStack, say: Reporter) -> StreamedMotion:
    """Subscribe to ``o.input`` and wait for the first message that merges."""
    if o.input_timeout <= 0:
        raise UsageError(f"--input-timeout must be positive, got {o.input_timeout}")
    if o.sim and o.seconds is None and not sys.stdin.isatty():
        raise UsageError("headless --sim with --input needs --seconds S (a streamed motion never ends)")
    subscriber = resources.enter_context(PoseSubscriber(o.input))  # type: ignore[arg-type]
    stream = StreamedMotion(subscriber)
    say.message(f"waiting for the pose stream on {subscriber.endpoint}")
    stream.wait_first(o.input_timeout)
    return stream


def _deploy(
    policy: TrackingPolicy, rows: Sequence[StateRow] | None, stream: StreamedMotion | None, o: DeployOptions,
    say: Reporter,
) -> DeployResult:
    """The run of `deploy` once the motions and the policy are there."""
    all_motions = list(policy.motions)
    deploy_log = DeployLog() if o.log is not None else None
    recorder = stream_recorder = None
    if o.record and stream is not None:
        stream_recorder = StreamRecorder(o.record_dir)
    elif o.record:
        recorder = SimRecorder(o.record_dir, info={"policy": str(o.decoder), "harness": o.harness})
    driver: SimDeploy | None = None
    interrupted = False
    t0 = time.perf_counter()
    failure: PolicyInputError | StreamProtocolError | None = None
    ticks = 0
    with run_outputs(o.zmq_out, recorder) as outputs:
        runtime = DeployRuntime(all_motions, policy, log=deploy_log, publisher=outputs.publisher, recorder=recorder,
                                autoplay=o.autoplay and stream is None, stream=stream)
        runtime.stream_recorder = stream_recorder
        try:
            if rows is not None:
                ticks = run_replay(runtime, rows)
            else:
                interrupted, driver = _run_sim(runtime, o, say)
                ticks = driver.control_ticks
        except (PolicyInputError, StreamProtocolError) as exc:  # the stack stops control / leaves ZMQ mode
            failure = exc
            ticks = len(deploy_log) if deploy_log is not None else runtime.player.ticks
    elapsed = time.perf_counter() - t0
    saved = list(outputs.saved) + (stream_recorder.close() if stream_recorder is not None else [])
    say.message(f"{ticks} control ticks in {elapsed:.2f} s")
    if stream is not None:
        say.message(f"pose stream: {stream.merged} messages merged ({stream.merger.resets} window resets), "
                    f"{stream.merger.rejected + stream.malformed} refused"
                    + (f" (last: {stream.last_error})" if stream.last_error else ""))
    for line in runtime.summary.lines():
        say.message(line)
    if deploy_log is not None and o.log is not None:
        deploy_log.save(o.log)
        say.message(f"log written to {o.log}")
    report_recorded(say, saved)
    if failure is not None:
        raise failure
    return DeployResult(
        control_ticks=ticks,
        elapsed_s=elapsed,
        tracking=tuple(runtime.summary.per_motion),
        safety_stop=runtime.summary.safety_stop,
        simulated_s=None if driver is None else driver.ticks / g1.CONTROL_FREQUENCY,
        pelvis_height_m=None if driver is None else float(driver.sim.base_pos[2]),
        interrupted=interrupted,
        recorded=tuple(saved),
    )


def _run_sim(runtime: DeployRuntime, options: DeployOptions, say: Reporter) -> tuple[bool, SimDeploy]:
    """The ``--sim`` run: ramp, then control until O, ``seconds``, the end of ``autoplay`` or
    Ctrl-C; returns (interrupted, the driver)."""
    seconds = options.seconds
    sim = Simulator(model_path=options.model_path, harness=options.harness, feedforward="none")  # type: ignore[arg-type]
    for note in sim.notes:
        say.message(note)
    driver = SimDeploy(runtime, sim)
    window = Viewer(sim.model, sim.data, enabled=options.viewer)
    if window.error:
        say.message(window.error)
    interactive = sys.stdin.isatty() or window.active
    if not interactive and seconds is None and not runtime.autoplay:
        window.close()
        raise UsageError("headless --sim needs --seconds S or --autoplay (no keyboard to stop it)")
    limit = None if seconds is None else driver.ramp_ticks + int(round(seconds * g1.CONTROL_FREQUENCY))

    def done() -> bool:
        if limit is not None and driver.ticks >= limit:
            return True
        return seconds is None and runtime.autoplay and runtime.completed_motions >= len(runtime.motions)

    say.message(f"ramping to the default pose for {RAMP_SECONDS:g} s, then control "
                "(keys: T play, N/P next/prev, R restart, Q/E heading, I re-init, Z encoder mode, G/H B/V "
                "compliance, 9 band, O quit)")
    interrupted = False
    try:
        with contextlib.ExitStack() as stack:
            stack.callback(window.close)
            read_keys: Callable[[], str] = lambda: ""  # noqa: E731
            if interactive and sys.stdin.isatty():
                read_keys = stack.enter_context(RawKeyboard()).read
            paced = interactive or runtime.stream is not None
            pacer = Pacer(g1.CONTROL_FREQUENCY, realtime=options.realtime) if paced else None
            if pacer is not None:
                pacer.start()
                stack.callback(pacer.stop)
            while not done():
                if pacer is not None:
                    pacer.wait()
                keys = read_keys() + window.read()
                if "\x03" in keys:
                    raise KeyboardInterrupt
                if not driver.tick(keys):
                    break
                if window.active:
                    window.sync()
                elif options.viewer and window.error is None:
                    break  # the window was closed
    except KeyboardInterrupt:
        say.message("interrupted")
        interrupted = True
    if driver.stopped:
        say.message(Text.assemble(("safety stop:", "yellow"), f" {runtime.summary.safety_stop}"))
    say.message(f"simulated {driver.ticks / g1.CONTROL_FREQUENCY:.2f} s ({driver.control_ticks} control ticks); "
                f"pelvis at {sim.base_pos[2]:.3f} m")
    return interrupted, driver
