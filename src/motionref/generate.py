"""Procedural G1 reference motions: standing, squats, a wave, a joint sweep, stepping in place.

`generate(kind, seconds, seed, name)` returns a complete `Motion` at 50 Hz: joint angles (IsaacLab
order, rad) built from minimum-jerk keyframes (so joint angle, velocity and acceleration are
continuous, and every motion that moves starts and ends at rest in the default pose), a root
(pelvis) trajectory, and body poses / velocities from the deployment stack's FK
(`motion_from_root_and_joints`).

Root placement: the pelvis stays upright with heading 0 and starts at x = y = 0. For every frame
the pelvis position is solved from FK so that the feet that stand on the floor (both, or the
stance foot while the other one is lifted) have their lowest contact point (the bottom of the
contact spheres of `motionref.robot.contact`) at z = 0, and the supporting foot does not slide in
x, y. Lifted feet stay above the floor. Every joint stays inside the model's joint limits.

Kinds (default duration in brackets; ``seconds`` changes it, the motion is re-timed to fit):

- ``stand`` [3 s]: the default standing pose (CONVENTIONS.md), still.
- ``squat`` [8 s]: squats with the feet flat and the arms reaching forward.
- ``wave`` [6 s]: the right arm rises, the forearm points up and waves side to side, then lowers.
- ``joint-sweep`` [about 150 s]: for calibration, every joint in turn (waist, left arm, right arm,
  left leg, right leg; MuJoCo order inside each group) goes from its base pose to its lower limit,
  to its upper limit and back, each limit less `SWEEP_LIMIT_MARGIN`. Leg joints are swept with that
  leg lifted (the other foot stands). There is no self-collision check: some arm and hip extremes
  pass through other links, as calibration sweeps on a stand do.
- ``step-in-place`` [8 s]: the pelvis shifts over one foot (hip and ankle roll), the other foot
  lifts and sets down on the same spot, then the other side.

``seed`` draws the free parameters (depth, amplitude, period, lift height...) of ``squat``,
``wave`` and ``step-in-place`` from documented ranges; the same seed gives the same motion.
``stand`` and ``joint-sweep`` do not depend on it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionref.errors import UsageError
from motionref.io.limits import check_frames
from motionref.motion import FPS, Motion
from motionref.robot import g1
from motionref.robot.contact import foot_contact_centres
from motionref.robot.kinematics import motion_from_root_and_joints

GENERATOR_KINDS: tuple[str, ...] = ("stand", "squat", "wave", "joint-sweep", "step-in-place")
"""The motion kinds `generate` knows."""

DEFAULT_SECONDS: dict[str, float | None] = {
    "stand": 3.0,
    "squat": 8.0,
    "wave": 6.0,
    "joint-sweep": None,  # the natural length: every sweep at SWEEP_SPEED
    "step-in-place": 8.0,
}
"""Duration (s) of each kind when ``seconds`` is not given."""

MIN_SECONDS: dict[str, float] = {
    "stand": 0.02,
    "squat": 2.5,
    "wave": 3.0,
    "step-in-place": 3.0,
}
"""Shortest duration (s) per kind (``joint-sweep``: limited by `SWEEP_MAX_SPEED` instead)."""

REST_SECONDS = 0.5
"""Still time (s) in the default pose at the start and at the end of every moving kind."""

SWEEP_LIMIT_MARGIN = 0.05
"""How far (rad) the joint sweep stops short of each joint limit."""

SWEEP_SPEED = 1.5
"""Mean joint speed (rad/s) of each sweep segment at the natural duration."""

SWEEP_MAX_SPEED = 4.0
"""Highest allowed mean joint speed (rad/s) of a sweep segment (peak = 1.875 x mean)."""

SWEEP_MIN_SEGMENT = 0.4
"""Shortest sweep segment (s), for small ranges such as the ankle roll."""

SWEEP_LIFT_SECONDS = 1.5
"""Time (s) to lift a leg before its sweeps and to set it down after them."""

_JOINT = {name: i for i, name in enumerate(g1.JOINT_NAMES_ISAACLAB)}
_LEFT, _RIGHT = 0, 1
_BOTH = (True, True)


class GenerateError(UsageError):
    """A request `generate` cannot satisfy (unknown kind, duration too short, bad name)."""


# ---- keyframes -----------------------------------------------------------------------------------
def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 10u^3 - 15u^4 + 6u^5 of u clipped to [0, 1]: 0 -> 0, 1 -> 1, flat ends."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


@dataclass
class _Timeline:
    """Joint keyframes joined by minimum-jerk segments, with the feet on the floor per segment.

    Segment i runs from key i to key i + 1 and lasts ``durations[i]`` (nominal seconds, scaled
    later); ``on_floor[i]`` says which feet (left, right) stand during it, ``support[i]`` which
    foot holds its x, y (it must be on the floor).
    """

    poses: list[np.ndarray]
    durations: list[float] = field(default_factory=list)
    on_floor: list[tuple[bool, bool]] = field(default_factory=list)
    support: list[int] = field(default_factory=list)

    def to(self, pose: np.ndarray, seconds: float, on_floor: tuple[bool, bool] = _BOTH,
           support: int | None = None) -> _Timeline:
        """Append a segment reaching ``pose`` after ``seconds``."""
        if support is None:
            previous = self.support[-1] if self.support else _LEFT
            support = previous if on_floor[previous] else (_LEFT if on_floor[_LEFT] else _RIGHT)
        self.poses.append(np.asarray(pose, dtype=np.float64).copy())
        self.durations.append(float(seconds))
        self.on_floor.append(on_floor)
        self.support.append(support)
        return self

    def hold(self, seconds: float) -> _Timeline:
        """Stay in the last pose for ``seconds`` (both feet down unless the last segment lifted one)."""
        floor = self.on_floor[-1] if self.on_floor else _BOTH
        return self.to(self.poses[-1], seconds, floor)

    def sample(self, frames: int, fps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Joint angles (frames, 29), on-floor flags (frames, 2), support foot (frames,), key times.

        The segment durations are scaled so that the last key falls on the last frame, and every
        key is moved to the nearest frame (keys stay at least one frame apart when there are
        enough frames).
        """
        times = np.arange(frames) / fps
        poses = np.stack(self.poses)
        if not self.durations:
            return (np.repeat(poses[:1], frames, axis=0), np.ones((frames, 2), dtype=bool),
                    np.zeros(frames, dtype=np.intp), np.zeros(1))  # fmt: skip
        nominal = np.concatenate([[0.0], np.cumsum(self.durations)])
        key_times = nominal * (times[-1] / nominal[-1]) if frames > 1 else nominal * 0.0
        # every key on a frame (so key poses, e.g. the sweep's limits, are sampled exactly)
        key_frames = np.round(key_times * fps)
        if len(key_frames) <= frames:
            for k in range(1, len(key_frames)):  # keep keys strictly increasing
                key_frames[k] = max(key_frames[k], key_frames[k - 1] + 1)
            for k in range(len(key_frames) - 2, -1, -1):
                key_frames[k] = min(key_frames[k], key_frames[k + 1] - 1)
            key_times = key_frames / fps
        segment = np.clip(np.searchsorted(key_times, times, side="left") - 1, 0, len(self.durations) - 1)
        span = np.maximum(key_times[segment + 1] - key_times[segment], 1e-12)
        blend = minimum_jerk((times - key_times[segment]) / span)[:, None]
        joint_pos = poses[segment] + (poses[segment + 1] - poses[segment]) * blend
        on_floor = np.array(self.on_floor, dtype=bool)[segment]
        support = np.array(self.support, dtype=np.intp)[segment]
        return joint_pos, on_floor, support, key_times


# ---- root placement ------------------------------------------------------------------------------
def place_root_on_floor(
    joint_pos: np.ndarray, on_floor: np.ndarray, support: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Upright pelvis trajectory (heading 0) that keeps the standing feet on the floor.

    Args:
        joint_pos: (T, 29) joint angles (rad), IsaacLab order.
        on_floor: (T, 2) bool, the feet (left, right) whose lowest contact point must be at z = 0.
            At least one per frame.
        support: (T,) 0 (left) or 1 (right): the foot that does not slide in x, y. It must be on
            the floor, and when it changes the new one must have been on the floor the frame before.

    Returns:
        root_pos (T, 3) world position (m), starting at x = y = 0, and root_quat (T, 4) identity.
        Per frame, z puts the lowest on-floor contact point at z = 0; x, y keep the centre of
        the support foot's contact points where it was when that foot became the support.
    """
    frames = joint_pos.shape[0]
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    centres = foot_contact_centres(np.zeros((frames, 3)), root_quat, joint_pos)  # pelvis at origin
    lowest = centres[..., 2].min(axis=-1) - g1.FOOT_CONTACT_RADIUS  # (T, 2)
    foot_xy = centres[..., :2].mean(axis=2)  # (T, 2, 2): centre of each foot, relative to the pelvis
    root_pos = np.zeros((frames, 3))
    root_pos[:, 2] = -np.where(on_floor, lowest, np.inf).min(axis=1)
    anchor = foot_xy[0, support[0]].copy()
    for t in range(frames):
        if t > 0 and support[t] != support[t - 1]:
            anchor = root_pos[t - 1, :2] + foot_xy[t - 1, support[t]]
        root_pos[t, :2] = anchor - foot_xy[t, support[t]]
    return root_pos, root_quat


# ---- poses ---------------------------------------------------------------------------------------
def default_pose() -> np.ndarray:
    """(29,) the default standing pose (rad), IsaacLab order (a writable copy)."""
    return np.array(g1.DEFAULT_JOINT_POS_ISAACLAB, dtype=np.float64)


def _with(pose: np.ndarray, **deltas: float) -> np.ndarray:
    """A copy of ``pose`` with joint angles changed by ``deltas`` (rad), by joint name."""
    out = pose.copy()
    for name, delta in deltas.items():
        out[_JOINT[name]] += delta
    return out


def _leg_fold(pose: np.ndarray, side: str, fold: float, ankle: float) -> np.ndarray:
    """Bend one leg: hip pitch -fold, knee +2 fold, ankle pitch ``ankle`` (rad, all deltas).

    With ``ankle = -fold`` the foot stays parallel to the pelvis and rises (nearly) straight up;
    for both legs at once it lowers the pelvis over the feet.
    """
    return _with(pose, **{f"{side}_hip_pitch": -fold, f"{side}_knee": 2.0 * fold,
                          f"{side}_ankle_pitch": ankle})  # fmt: skip


# ---- kinds ---------------------------------------------------------------------------------------
def _stand(rng: np.random.Generator) -> tuple[_Timeline, dict[str, Any]]:
    return _Timeline([default_pose()]), {}


def _squat(rng: np.random.Generator, seconds: float) -> tuple[_Timeline, dict[str, Any]]:
    depth = float(rng.uniform(0.35, 0.5))  # hip flexion added at the bottom (rad)
    reach = float(rng.uniform(0.5, 0.9))  # arms forward (shoulder pitch, rad)
    period = float(rng.uniform(2.5, 3.5))  # s per squat
    active = seconds - 2 * REST_SECONDS
    reps = max(1, int(round(active / period)))
    stand = default_pose()
    bottom = _leg_fold(_leg_fold(stand, "left", depth, -depth), "right", depth, -depth)
    bottom = _with(bottom, left_shoulder_pitch=-reach, right_shoulder_pitch=-reach,
                   left_elbow=-0.3, right_elbow=-0.3)  # fmt: skip
    line = _Timeline([stand]).hold(REST_SECONDS)
    for _ in range(reps):
        line.to(bottom, 0.45 * period).hold(0.1 * period).to(stand, 0.45 * period)
    line.hold(REST_SECONDS)
    return line, {"depth_rad": depth, "arm_reach_rad": reach, "period_s": active / reps, "squats": reps}


def _wave_pose() -> np.ndarray:
    """Right upper arm out to the side, forearm up (elbow at 90 degrees)."""
    return _with(default_pose(), right_shoulder_roll=-1.15, right_shoulder_yaw=-1.45,
                 right_shoulder_pitch=-0.2, right_elbow=-0.6)  # fmt: skip


def _wave(rng: np.random.Generator, seconds: float) -> tuple[_Timeline, dict[str, Any]]:
    raise_s = 1.0
    waving = max(seconds - 2 * REST_SECONDS - 2 * raise_s, 0.5)
    line = _Timeline([default_pose()]).hold(REST_SECONDS).to(_wave_pose(), raise_s)
    line.hold(waving).to(default_pose(), raise_s).hold(REST_SECONDS)
    return line, {
        "amplitude_rad": float(rng.uniform(0.3, 0.4)),  # elbow swing
        "frequency_hz": float(rng.uniform(1.0, 1.5)),
    }


def _wave_oscillation(times: np.ndarray, key_times: np.ndarray, amplitude: float,
                      frequency: float) -> np.ndarray:
    """(T,) elbow offset (rad) of the wave: a sine under an envelope that is 0 off the raised part."""
    start, stop = key_times[2], key_times[3]  # arm raised .. arm lowering
    ramp = min(0.5, 0.25 * (stop - start))
    envelope = minimum_jerk((times - start) / ramp) * minimum_jerk((stop - times) / ramp)
    return amplitude * envelope * np.sin(2.0 * np.pi * frequency * (times - start))


def _step_in_place(rng: np.random.Generator, seconds: float) -> tuple[_Timeline, dict[str, Any]]:
    roll = float(rng.uniform(0.10, 0.15))  # hip roll of the weight shift (rad)
    lift = float(rng.uniform(0.22, 0.30))  # fold of the lifted leg (rad)
    tempo = float(rng.uniform(0.9, 1.1))
    shift_s, up_s, down_s = 0.5 * tempo, 0.35 * tempo, 0.35 * tempo
    active = seconds - 2 * REST_SECONDS
    steps = max(2, int((active - shift_s) / (shift_s + up_s + down_s)))
    stand = default_pose()
    # both hip rolls +r move both feet to +y under the pelvis: the pelvis goes over the right foot
    over_right = _with(stand, left_hip_roll=roll, right_hip_roll=roll, left_ankle_roll=-roll,
                       right_ankle_roll=-roll)  # fmt: skip
    over_left = _with(stand, left_hip_roll=-roll, right_hip_roll=-roll, left_ankle_roll=roll,
                      right_ankle_roll=roll)  # fmt: skip
    line = _Timeline([stand]).hold(REST_SECONDS)
    for step in range(steps):
        side, shifted, stance = (("left", over_right, _RIGHT) if step % 2 == 0
                                 else ("right", over_left, _LEFT))  # fmt: skip
        lifted = _leg_fold(shifted, side, lift, -lift)
        floor = (False, True) if stance == _RIGHT else (True, False)
        line.to(shifted, shift_s)
        line.to(lifted, up_s, floor, stance).to(shifted, down_s, floor, stance)
    line.to(stand, shift_s).hold(REST_SECONDS)
    return line, {"shift_roll_rad": roll, "lift_rad": lift, "steps": steps}


def _sweep_segments() -> tuple[list[tuple[np.ndarray, tuple[bool, bool], int, float]], list[str]]:
    """The joint sweep as (target pose, on_floor, support, minimum seconds) plus the joint order."""
    lo = g1.JOINT_LIMITS_ISAACLAB[:, 0] + SWEEP_LIMIT_MARGIN
    hi = g1.JOINT_LIMITS_ISAACLAB[:, 1] - SWEEP_LIMIT_MARGIN
    stand = default_pose()
    segments: list[tuple[np.ndarray, tuple[bool, bool], int, float]] = []
    order: list[str] = []

    def sweep(base: np.ndarray, names: list[str], floor: tuple[bool, bool], support: int) -> None:
        for name in names:
            j = _JOINT[name]
            for value in (lo[j], hi[j], base[j]):
                pose = base.copy()
                pose[j] = value
                segments.append((pose, floor, support, SWEEP_MIN_SEGMENT))
            order.append(name)

    upper = [n for n in g1.JOINT_NAMES_MUJOCO if n.startswith("waist")]
    upper += [n for n in g1.JOINT_NAMES_MUJOCO if n.startswith("left_") and "hip" not in n
              and "knee" not in n and "ankle" not in n]  # fmt: skip
    upper += [n for n in g1.JOINT_NAMES_MUJOCO if n.startswith("right_") and "hip" not in n
              and "knee" not in n and "ankle" not in n]  # fmt: skip
    sweep(stand, upper, _BOTH, _LEFT)
    for side, stance, floor in (("left", _RIGHT, (False, True)), ("right", _LEFT, (True, False))):
        lifted = _leg_fold(stand, side, 0.8, -0.4)  # foot about 25 cm up
        segments.append((lifted, floor, stance, SWEEP_LIFT_SECONDS))
        legs = [n for n in g1.JOINT_NAMES_MUJOCO if n.startswith(side + "_")
                and ("hip" in n or "knee" in n or "ankle" in n)]  # fmt: skip
        sweep(lifted, legs, floor, stance)
        segments.append((stand, floor, stance, SWEEP_LIFT_SECONDS))
    return segments, order


def _sweep_durations(distances: np.ndarray, minimums: np.ndarray, speed: float) -> np.ndarray:
    """Segment durations (s) at mean joint ``speed`` (rad/s), never below their minimums."""
    return np.maximum(distances / speed, minimums)


def _joint_sweep(seconds: float | None) -> tuple[_Timeline, dict[str, Any], float]:
    segments, order = _sweep_segments()
    poses = [default_pose()] + [s[0] for s in segments]
    distances = np.array([np.abs(poses[i + 1] - poses[i]).max() for i in range(len(segments))])
    minimums = np.array([s[3] for s in segments])
    fixed = 2 * REST_SECONDS
    if seconds is None:
        speed = SWEEP_SPEED
    else:
        fastest = fixed + _sweep_durations(distances, minimums, SWEEP_MAX_SPEED).sum()
        if seconds < fastest:
            raise GenerateError(
                f"joint-sweep needs at least {fastest:.1f} s (mean joint speed {SWEEP_MAX_SPEED} rad/s); "
                f"got {seconds:g} s"
            )
        # mean speed that fills ``seconds`` (total duration decreases with speed): bisection
        low, high = 1e-3, SWEEP_MAX_SPEED
        for _ in range(100):
            speed = 0.5 * (low + high)
            if fixed + _sweep_durations(distances, minimums, speed).sum() > seconds:
                low = speed
            else:
                high = speed
        speed = high
    durations = _sweep_durations(distances, minimums, speed)
    line = _Timeline([default_pose()]).hold(REST_SECONDS)
    for (pose, floor, support, _), duration in zip(segments, durations, strict=True):
        line.to(pose, float(duration), floor, support)
    line.hold(REST_SECONDS)
    natural = fixed + float(durations.sum())
    return line, {"joint_order": order, "mean_speed_rad_s": round(speed, 4),
                  "limit_margin_rad": SWEEP_LIMIT_MARGIN}, natural  # fmt: skip


# ---- entry point ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Plan:
    """Sampled joint angles and the feet planned on the floor, before the root is placed."""

    joint_pos: np.ndarray  # (T, 29) rad, IsaacLab order
    on_floor: np.ndarray  # (T, 2) bool, left / right
    support: np.ndarray  # (T,) 0 left, 1 right
    params: dict[str, Any]


def _plan(kind: str, seconds: float | None, seed: int) -> _Plan:
    """Check the request, build the kind's keyframes and sample them at 50 Hz."""
    if kind not in GENERATOR_KINDS:
        raise GenerateError(f"unknown motion kind {kind!r}; known: {', '.join(GENERATOR_KINDS)}")
    if seconds is not None and not np.isfinite(seconds):
        raise GenerateError(f"seconds must be a finite number, got {seconds!r}")
    if seconds is not None:
        check_frames(seconds * FPS, f"generate {kind} --seconds {seconds:g}")
    if kind in MIN_SECONDS and seconds is not None and seconds < MIN_SECONDS[kind]:
        raise GenerateError(f"{kind} needs at least {MIN_SECONDS[kind]:g} s, got {seconds:g} s")
    rng = np.random.default_rng(seed)
    if kind == "joint-sweep":
        line, params, natural = _joint_sweep(seconds)
        seconds = natural if seconds is None else seconds
    else:
        seconds = float(DEFAULT_SECONDS[kind] if seconds is None else seconds)  # type: ignore[arg-type]
        if kind == "stand":
            line, params = _stand(rng)
        elif kind == "squat":
            line, params = _squat(rng, seconds)
        elif kind == "wave":
            line, params = _wave(rng, seconds)
        else:
            line, params = _step_in_place(rng, seconds)
    frames = max(1, int(round(seconds * FPS)))
    joint_pos, on_floor, support, key_times = line.sample(frames, FPS)
    if kind == "wave":
        times = np.arange(frames) / FPS
        joint_pos[:, _JOINT["right_elbow"]] += _wave_oscillation(
            times, key_times, params["amplitude_rad"], params["frequency_hz"]
        )
    return _Plan(joint_pos, on_floor, support, params)


def contact_schedule(kind: str, seconds: float | None = None, seed: int = 0) -> np.ndarray:
    """(T, 2) bool: which feet (left, right) `generate` keeps on the floor in each frame.

    Same arguments as `generate`; a foot marked True has its lowest contact point at z <= 0.01 m
    (in double support) or exactly 0 (the support foot); False marks a lifted foot.
    """
    return _plan(kind, seconds, seed).on_floor.copy()


def generate(
    kind: str,
    seconds: float | None = None,
    seed: int = 0,
    name: str | None = None,
    bodies: list[int] | None = None,
) -> Motion:
    """A procedural G1 reference motion at 50 Hz (see the module docstring for the kinds).

    Args:
        kind: one of `GENERATOR_KINDS`.
        seconds: duration (s); the motion has ``round(seconds * 50)`` frames. Default:
            `DEFAULT_SECONDS` of the kind.
        seed: draws the free parameters of ``squat``, ``wave`` and ``step-in-place``.
        name: motion name (default: the kind with ``-`` replaced by ``_``).
        bodies: IsaacLab bodies stored in the body arrays, starting with 0 (default: the 14
            tracking bodies).

    Returns:
        A `Motion` with joint_pos / joint_vel (IsaacLab order), FK body poses, the stack's
        filtered velocities, ``body_indexes`` and ``info`` (generator, seed, parameters).

    Raises:
        GenerateError: unknown kind, or a duration too short for the kind.
    """
    plan = _plan(kind, seconds, seed)
    joint_pos, on_floor, support, params = plan.joint_pos, plan.on_floor, plan.support, plan.params
    root_pos, root_quat = place_root_on_floor(joint_pos, on_floor, support)
    info = {
        "source": "motionref generate",
        "generator": kind,
        "seconds": round(joint_pos.shape[0] / FPS, 6),
        "seed": seed if kind in ("squat", "wave", "step-in-place") else "unused",
        "parameters": {k: (round(v, 6) if isinstance(v, float) else v) for k, v in params.items()},
    }
    motion = motion_from_root_and_joints(name or kind.replace("-", "_"), root_pos, root_quat, joint_pos, fps=FPS,
                                         bodies=bodies)
    motion.info = info
    return motion
