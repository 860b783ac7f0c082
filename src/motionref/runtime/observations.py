"""The stack's motion observation terms, computed from a `TickState` (playback contract).

Names follow the stack's observation config: ``motion_<quantity>[_<variant>][_{N}frame_step{K}]``.

Window: a term with N frames and step K reads frames ``f_i = min(frame + i*K, T-1)``
(i = 0..N-1) while playing, and ``f_i = frame`` for every i when not playing. Values are
concatenated frame after frame. Plain names (no ``_{N}frame_step{K}`` suffix) are N = 1.

- ``motion_joint_positions*``: ``joint_pos[f_i]`` (29 each, IsaacLab order, rad).
- ``motion_joint_velocities*``: ``joint_vel[f_i]`` (rad/s) when playing, zeros when not.
- ``*_lowerbody_*``: IsaacLab columns ``[0, 3, 6, 9, 13, 17, 1, 4, 7, 10, 14, 18]`` (left leg then
  right leg); ``*_wrists_*``: columns ``[23, 24, 25, 26, 27, 28]``.
- ``motion_root_z_position*``: ``body_pos[f_i][0].z`` (m, motion world frame).
- ``motion_anchor_orientation*`` (6 each): ``ref_i = apply * root_quat[f_i]`` (the reference root
  orientation in the robot's world frame), ``left`` = ``base_quat`` (plain),
  ``heading_quat(base_quat)`` (``_heading_``) or ``heading_quat(apply * root_quat[min(frame, T-1)])``
  (``_refheading_``, the same for every i); ``M = rotation_matrix(conj(left) * ref_i)``, output
  ``[M00, M01, M10, M11, M20, M21]`` (the first two columns, row by row). Quaternions are taken
  as rotations: the root and base quaternions are normalized first (the CSVs hold 6 decimals), so
  the matrix is a proper rotation, as the contract's fixture gives it.

Use `parse_observation` for one name and `ObservationComputer` for a set of terms on a dataset
(it caches per-motion arrays; one tick of the 13 fixture terms takes tens of microseconds).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from motionref import quat
from motionref.errors import InputError, UsageError
from motionref.motion import Motion
from motionref.runtime import _fastquat as fq
from motionref.runtime.player import TickState

LOWERBODY_COLUMNS = (0, 3, 6, 9, 13, 17, 1, 4, 7, 10, 14, 18)
"""IsaacLab joint columns of the ``lowerbody`` variants: left hip pitch/roll/yaw, knee, ankle
pitch/roll, then the same for the right leg."""

WRIST_COLUMNS = (23, 24, 25, 26, 27, 28)
"""IsaacLab joint columns of the ``wrists`` variants: left/right wrist roll, pitch, yaw."""

NUM_JOINTS = 29

SMPL_JOINTS = 24
"""Joints per row of ``smpl_joint.csv`` the stack's terms assume (72 values a frame)."""

SMPL_POSES = 21
"""Axis-angle triplets per row of ``smpl_pose.csv`` (SMPL joints 1..21, 63 values a frame)."""

SMPL_LOWER_JOINTS = (0, 1, 2, 4, 5, 7, 8, 10, 11)
"""``smpl_joints_lower_*``: pelvis, L/R hip, L/R knee, L/R ankle, L/R foot."""

SMPL_ELBOW_WRIST_POSES = (17, 18, 19, 20)
"""``smpl_elbow_wrist_poses_*``: pose entries of SMPL joints 18..21 (L/R elbow, L/R wrist)."""

VR3_BODIES = (28, 29, 9)
"""IsaacLab body indexes of the 3 VR points: left / right wrist-yaw link, torso (head)."""

VR3_OFFSETS = ((0.18, -0.025, 0.0), (0.18, 0.025, 0.0), (0.0, 0.0, 0.35))
"""Offsets (m, in each body's frame) from the 3 VR bodies to the tracked points."""

VR5_BODIES = (28, 29, 0, 18, 19)
"""IsaacLab body indexes of the 5 VR points: left / right wrist, pelvis, left / right ankle roll
(no offsets)."""

VR3_DEFAULT_POSITION = (0.0903, 0.1615, -0.2411, 0.1280, -0.1522, -0.2461, 0.0241, -0.0081, 0.4028)
VR3_DEFAULT_ORIENTATION = (0.7295, 0.3145, 0.5533, -0.2506, 0.7320, -0.2639, 0.5395, 0.3217,
                           0.9991, 0.011, 0.0402, -0.0002)
VR5_DEFAULT_POSITION = (0.0903, 0.1615, -0.2411, 0.1280, -0.1522, -0.2461) + (0.0,) * 9
VR5_DEFAULT_ORIENTATION = VR3_DEFAULT_ORIENTATION + (1.0, 0.0, 0.0, 0.0) * 2
"""The stack's VR values when neither VR input nor the motion's bodies provide them."""

DEFAULT_COMPLIANCE = (0.5, 0.5, 0.0)
"""``vr_3point_compliance`` [left arm, right arm, head] when no option sets it."""

QUANTITIES = (
    "joint_positions", "joint_velocities", "root_z_position", "anchor_orientation", "smpl_joints",
    "smpl_pose", "heading_diff", "vr_position", "vr_orientation", "vr_compliance",
)
ANCHOR_MODES = ("plain", "heading", "refheading")
_SPAN_QUANTITIES = ("joint_positions", "joint_velocities", "root_z_position", "smpl_joints", "smpl_pose")


class UnknownObservationError(UsageError):
    """An observation name the stack does not register (the message lists the known names)."""


class ObservationDataError(InputError):
    """A motion lacks the data an observation term needs (the message names the motion)."""


@dataclass(frozen=True)
class ObservationSpec:
    """One observation term, as the stack registers it.

    Attributes:
        name: the registered name.
        quantity: one of `QUANTITIES`.
        columns: IsaacLab joint columns for the joint terms (all 29, lowerbody or wrists); SMPL
            joint / pose entries for the SMPL terms; the VR point bodies for VR terms; empty
            for the other quantities.
        anchor_mode: ``plain``, ``heading`` or ``refheading`` for anchor terms, else None.
        frames: N, the number of window frames.
        step: K, frames between window entries.
    """

    name: str
    quantity: str
    columns: tuple[int, ...]
    anchor_mode: str | None
    frames: int
    step: int

    @property
    def per_frame(self) -> int:
        """Values per window frame."""
        q = self.quantity
        if q == "root_z_position":
            return 1
        if q in ("anchor_orientation", "heading_diff"):
            return 6
        if q in ("smpl_joints", "smpl_pose", "vr_position", "vr_compliance"):
            return 3 * len(self.columns) if q != "vr_compliance" else 3
        if q == "vr_orientation":
            return 4 * len(self.columns)
        return len(self.columns)

    @property
    def dimension(self) -> int:
        """Length of the term's value vector: frames * per_frame."""
        return self.frames * self.per_frame

    @property
    def span(self) -> int:
        """Frames the window reaches, ``(N-1)K+1``, for the joint, root-z and SMPL terms (what
        holds a streamed motion back from its end); 0 for the others."""
        if self.quantity in _SPAN_QUANTITIES:
            return (self.frames - 1) * self.step + 1
        return 0

    @property
    def offsets(self) -> np.ndarray:
        """(N,) window offsets i*K (frames) while playing."""
        return np.arange(self.frames, dtype=np.int64) * self.step


def _window_suffix(frames: int, step: int) -> str:
    return "" if (frames, step) == (1, 1) else f"_{frames}frame_step{step}"


def _build_registry() -> dict[str, ObservationSpec]:
    specs: list[ObservationSpec] = []

    def add(prefix: str, quantity: str, columns: tuple[int, ...], windows: tuple, anchor: str | None = None) -> None:
        for n, k in windows:
            specs.append(ObservationSpec(prefix + _window_suffix(n, k), quantity, columns, anchor, n, k))

    all_joints = tuple(range(NUM_JOINTS))
    for q in ("joint_positions", "joint_velocities"):
        add(f"motion_{q}", q, all_joints, ((1, 1), (3, 1), (5, 5), (10, 1), (10, 5)))
        add(f"motion_{q}_lowerbody", q, LOWERBODY_COLUMNS, ((10, 1), (10, 5)))
    add("motion_joint_positions_wrists", "joint_positions", WRIST_COLUMNS, ((2, 1), (4, 1), (10, 1)))
    add("motion_joint_velocities_wrists", "joint_velocities", WRIST_COLUMNS, ((10, 1),))
    add("motion_root_z_position", "root_z_position", (), ((1, 1), (3, 1), (10, 1), (10, 5)))
    for mode in ANCHOR_MODES:
        infix = "" if mode == "plain" else f"_{mode}"
        add(f"motion_anchor_orientation{infix}", "anchor_orientation", (), ((1, 1), (10, 1), (10, 5)), mode)
    smpl_all = tuple(range(SMPL_JOINTS))
    add("smpl_joints", "smpl_joints", smpl_all, ((1, 1), (2, 1), (4, 1), (5, 5), (10, 1), (10, 5)))
    add("smpl_joints_lower", "smpl_joints", SMPL_LOWER_JOINTS, ((10, 1),))
    add("smpl_pose", "smpl_pose", tuple(range(SMPL_POSES)), ((1, 1), (5, 5), (10, 1), (10, 5)))
    add("smpl_elbow_wrist_poses", "smpl_pose", SMPL_ELBOW_WRIST_POSES, ((10, 1),))
    add("smpl_root_z", "root_z_position", (), ((10, 1),))
    add("smpl_anchor_orientation", "anchor_orientation", (), ((2, 1), (4, 1), (10, 1)), "plain")
    add("smpl_anchor_orientation_heading", "anchor_orientation", (), ((2, 1), (10, 1)), "heading")
    add("smpl_anchor_orientation_refheading", "anchor_orientation", (), ((2, 1), (10, 1)), "refheading")
    add("heading_diff_robot_ref", "heading_diff", (), ((1, 1),))
    add("vr_3point_local_target", "vr_position", VR3_BODIES, ((1, 1),))
    add("vr_3point_local_target_compliant", "vr_position", VR3_BODIES, ((1, 1),))
    add("vr_3point_local_orn_target", "vr_orientation", VR3_BODIES, ((1, 1),))
    add("vr_3point_compliance", "vr_compliance", (), ((1, 1),))
    add("vr_5point_local_target", "vr_position", VR5_BODIES, ((1, 1),))
    add("vr_5point_local_orn_target", "vr_orientation", VR5_BODIES, ((1, 1),))
    return {s.name: s for s in specs}


_REGISTRY: dict[str, ObservationSpec] = _build_registry()


@lru_cache(maxsize=1)
def registered_observations() -> tuple[str, ...]:
    """Every reference-motion / input observation name the stack registers, sorted (the robot
    state, encoder mode and token terms are in `motionref.runtime.policy_config`)."""
    return tuple(sorted(_REGISTRY))


def _unknown(name: str) -> UnknownObservationError:
    known = "\n  ".join(registered_observations())
    return UnknownObservationError(f"unknown observation {name!r}; the known names are:\n  {known}")


def parse_observation(name: str) -> ObservationSpec:
    """The spec of a registered observation name.

    Raises `UnknownObservationError` listing the registered names when ``name`` is not one of
    them.
    """
    spec = _REGISTRY.get(name) if isinstance(name, str) else None
    if spec is None:
        raise _unknown(name)
    return spec


def observation_dimension(name: str) -> int:
    """Length of the value vector of a registered observation name."""
    return parse_observation(name).dimension


def window_frames(frame: int, playing: bool, num_frames: int, frames: int, step: int) -> np.ndarray:
    """(frames,) window frame indexes: ``min(frame + i*step, T-1)`` if playing, else ``frame``."""
    if playing:
        return np.minimum(frame + np.arange(frames, dtype=np.int64) * step, num_frames - 1)
    return np.full(frames, frame, dtype=np.int64)


# ---- per-motion cached arrays -------------------------------------------------------------------
class _MotionArrays:
    """Arrays derived once per motion for the hot path."""

    def __init__(self, motion: Motion) -> None:
        self.motion = motion
        self.num_frames = motion.frames
        self._joint: dict[tuple[str, tuple[int, ...]], np.ndarray] = {}
        self._smpl: dict[tuple[str, tuple[int, ...]], np.ndarray] = {}
        self._root_z: np.ndarray | None = None
        self._root_mats: np.ndarray | None = None
        self._slots: dict[tuple[int, ...], tuple[int, ...] | None] = {}

    def joints(self, quantity: str, columns: tuple[int, ...], term: str) -> np.ndarray:
        key = (quantity, columns)
        arr = self._joint.get(key)
        if arr is None:
            attr = "joint_pos" if quantity == "joint_positions" else "joint_vel"
            data = getattr(self.motion, attr)
            if data is None:
                raise ObservationDataError(
                    f"observation {term!r} needs {attr}.csv, but motion {self.motion.name!r} has none"
                )
            if data.shape[1] <= max(columns):
                raise ObservationDataError(
                    f"observation {term!r} needs {max(columns) + 1} joints, but motion "
                    f"{self.motion.name!r} has {data.shape[1]} in {attr}.csv"
                )
            arr = np.ascontiguousarray(data[:, list(columns)])
            self._joint[key] = arr
        return arr

    def smpl(self, quantity: str, columns: tuple[int, ...], term: str) -> np.ndarray:
        """(T, len(columns) * 3) rows of ``smpl_joint.csv`` / ``smpl_pose.csv``, copied unchanged."""
        key = (quantity, columns)
        arr = self._smpl.get(key)
        if arr is None:
            joints = quantity == "smpl_joints"
            data = self.motion.smpl_joint if joints else self.motion.smpl_pose
            what, file, count = (
                ("SMPL joints", "smpl_joint.csv", SMPL_JOINTS) if joints else ("SMPL poses", "smpl_pose.csv", SMPL_POSES)
            )
            if data is None or data.shape[1] == 0:
                raise ObservationDataError(
                    f"observation {term!r}: no {what} (motion {self.motion.name!r} has no {file})"
                )
            if data.shape[1] != count:
                raise ObservationDataError(
                    f"observation {term!r} needs {count} entries a row in {file}, but motion "
                    f"{self.motion.name!r} has {data.shape[1]}"
                )
            arr = np.ascontiguousarray(data[:, list(columns)].reshape(data.shape[0], -1))
            self._smpl[key] = arr
        return arr

    def root_z(self, term: str) -> np.ndarray:
        if self._root_z is None:
            root = self.motion.root_pos
            if root is None:
                raise ObservationDataError(
                    f"observation {term!r} needs body_pos.csv (root at group 0), but motion "
                    f"{self.motion.name!r} has none"
                )
            self._root_z = np.ascontiguousarray(root[:, 2])
        return self._root_z

    def root_matrices(self, term: str) -> np.ndarray:
        if self._root_mats is None:
            self._check_quat(term)
            unit = quat.normalize(self.motion.root_quat)
            self._root_mats = np.ascontiguousarray(quat.to_matrix(unit))
        return self._root_mats

    def _check_quat(self, term: str) -> None:
        if self.motion.root_quat is None:
            raise ObservationDataError(
                f"observation {term!r}: no body_quat.csv (motion {self.motion.name!r} has none)"
            )

    def body_slots(self, bodies: tuple[int, ...]) -> tuple[int, ...] | None:
        """Column groups of ``bodies`` (first match in the metadata indexes), or None when the
        metadata lacks one of them or the body arrays do not reach it (the stack's defaults)."""
        if bodies not in self._slots:
            m = self.motion
            idx = m.body_indexes
            slots: tuple[int, ...] | None = None
            if idx is not None and all(b in idx for b in bodies):
                slots = tuple(idx.index(b) for b in bodies)
                if m.body_pos is None or m.body_quat is None or max(slots) >= min(m.num_bodies, m.num_body_quats):
                    slots = None
            self._slots[bodies] = slots
        return self._slots[bodies]


def _anchor_values(
    spec: ObservationSpec, arrays: _MotionArrays, state: TickState, idx: np.ndarray, left_mats: dict
) -> np.ndarray:
    mats = arrays.root_matrices(spec.name)
    if state.apply_quat is None:  # pragma: no cover - the player sets it whenever body_quat exists
        arrays._check_quat(spec.name)
        raise ObservationDataError(f"no heading alignment for motion {arrays.motion.name!r}")
    mode = spec.anchor_mode
    # A = R(conj(left)) R(apply): the left factor shared by every window frame
    a = left_mats.get(mode)
    if a is None:
        apply = state.apply_quat
        if mode == "plain":
            left = fq.normalize(state.base_quat)
        elif mode == "heading":
            left = fq.heading_quat(state.base_quat)
        else:
            left = fq.heading_quat(_current_ref(arrays, state))
        a = fq.to_matrix(fq.mul(fq.conj(left), apply))
        left_mats[mode] = a
    m = a @ mats[idx]  # (N, 3, 3)
    return m[:, :, :2].reshape(-1)


def _current_ref(arrays: _MotionArrays, state: TickState) -> fq.Quat:
    """``apply * root_quat[min(frame, T-1)]``: the reference root in the robot's world."""
    cur = min(state.frame, state.num_frames - 1)
    root = arrays.motion.root_quat[cur]
    assert state.apply_quat is not None
    return fq.mul(state.apply_quat, (float(root[0]), float(root[1]), float(root[2]), float(root[3])))


def _heading_diff(spec: ObservationSpec, arrays: _MotionArrays, state: TickState) -> np.ndarray:
    arrays._check_quat(spec.name)
    if state.apply_quat is None:  # pragma: no cover - set whenever body_quat exists
        raise ObservationDataError(f"no heading alignment for motion {arrays.motion.name!r}")
    q = fq.mul(fq.conj(fq.heading_quat(state.base_quat)), fq.heading_quat(_current_ref(arrays, state)))
    return fq.to_matrix(fq.normalize(q))[:, :2].reshape(-1)


def _vr_values(
    spec: ObservationSpec, arrays: _MotionArrays, state: TickState, vr_input: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """VR points from the VR input (3-point terms, when there is one), else from the motion's
    bodies at ``frame % T`` in the pelvis frame (full rotation), or the stack's defaults when
    the metadata lacks the bodies."""
    bodies = spec.columns
    if vr_input is not None and len(bodies) == 3:
        return np.array(vr_input[0] if spec.quantity == "vr_position" else vr_input[1], dtype=np.float64)
    slots = arrays.body_slots(bodies)
    three = len(bodies) == 3
    if slots is None:
        if spec.quantity == "vr_position":
            return np.array(VR3_DEFAULT_POSITION if three else VR5_DEFAULT_POSITION)
        return np.array(VR3_DEFAULT_ORIENTATION if three else VR5_DEFAULT_ORIENTATION)
    m = arrays.motion
    f = state.frame % m.frames
    q0 = tuple(float(v) for v in m.body_quat[f, 0])
    inv0 = fq.conj(q0)  # type: ignore[arg-type]
    out: list[float] = []
    if spec.quantity == "vr_position":
        p0 = m.body_pos[f, 0]
        for i, s in enumerate(slots):
            qs = tuple(float(v) for v in m.body_quat[f, s])
            offset = VR3_OFFSETS[i] if three else (0.0, 0.0, 0.0)
            p = np.asarray(m.body_pos[f, s]) + np.asarray(fq.rotate(qs, offset))  # type: ignore[arg-type]
            out.extend(fq.rotate(inv0, p - p0))
    else:
        for s in slots:
            qs = tuple(float(v) for v in m.body_quat[f, s])
            out.extend(fq.mul(inv0, qs))  # type: ignore[arg-type]
    return np.array(out)


def compute_term(
    spec: ObservationSpec,
    arrays: _MotionArrays,
    state: TickState,
    left_mats: dict | None = None,
    compliance: tuple[float, float, float] = DEFAULT_COMPLIANCE,
    vr_input: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The (dimension,) value of one term at one tick (float64); ``vr_input`` (9 positions, 12
    orientation values) replaces the motion's VR 3-point targets."""
    if state.playing:
        idx = np.minimum(state.frame + spec.offsets, state.num_frames - 1)
    else:
        idx = np.full(spec.frames, state.frame, dtype=np.int64)
    q = spec.quantity
    if q == "joint_positions":
        return arrays.joints(q, spec.columns, spec.name)[idx].reshape(-1)
    if q == "joint_velocities":
        data = arrays.joints(q, spec.columns, spec.name)
        if not state.playing:
            return np.zeros(spec.dimension)
        return data[idx].reshape(-1)
    if q == "root_z_position":
        return arrays.root_z(spec.name)[idx]
    if q in ("smpl_joints", "smpl_pose"):
        return arrays.smpl(q, spec.columns, spec.name)[idx].reshape(-1)
    if q == "heading_diff":
        return _heading_diff(spec, arrays, state)
    if q in ("vr_position", "vr_orientation"):
        return _vr_values(spec, arrays, state, vr_input)
    if q == "vr_compliance":
        return np.array([min(max(float(c), 0.0), 0.5) for c in compliance])
    return _anchor_values(spec, arrays, state, idx, {} if left_mats is None else left_mats)


class ObservationComputer:
    """Computes a fixed list of observation terms on a dataset, tick after tick.

    Args:
        motions: the dataset the `TickState` motion indexes refer to.
        names: observation names (each must be registered; see `registered_observations`).
        compliance: ``vr_3point_compliance`` [left, right, head], each clamped to [0, 0.5].

    Raises `UnknownObservationError` for an unknown name. Missing motion data (e.g. no
    ``body_quat`` for an anchor term) raises `ObservationDataError` naming the motion when that
    motion is first observed (use `check` to verify every motion up front).
    """

    def __init__(
        self,
        motions: Sequence[Motion],
        names: Iterable[str],
        compliance: tuple[float, float, float] = DEFAULT_COMPLIANCE,
    ) -> None:
        self.names: tuple[str, ...] = tuple(names)
        if len(set(self.names)) != len(self.names):
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"observation names repeated: {dup}")
        self.specs: tuple[ObservationSpec, ...] = tuple(parse_observation(n) for n in self.names)
        self._arrays = [_MotionArrays(m) for m in motions]
        self.compliance = tuple(float(c) for c in compliance)
        self.span = 0
        """The widest `ObservationSpec.span` computed since the caller last set it to 0."""
        self.vr_input: tuple[np.ndarray, np.ndarray] | None = None
        """VR 3-point input (9 positions, 12 orientation values) the ``vr_3point_*`` targets
        read instead of the motion's bodies (a stream's ``vr_position``); None: from the motion."""

    def replace_motion(self, index: int, motion: Motion) -> None:
        """Motion ``index`` is now ``motion`` (a streamed motion's new window)."""
        self._arrays[index] = _MotionArrays(motion)

    @property
    def dimensions(self) -> dict[str, int]:
        """Value length per observation name."""
        return {s.name: s.dimension for s in self.specs}

    @property
    def total_dimension(self) -> int:
        """Sum of the term dimensions (the concatenated vector length)."""
        return sum(s.dimension for s in self.specs)

    def check_motion(self, index: int) -> None:
        """Raise `ObservationDataError` now if motion ``index`` lacks data a term needs."""
        arrays = self._arrays[index]
        for spec in self.specs:
            q = spec.quantity
            if q in ("joint_positions", "joint_velocities"):
                arrays.joints(q, spec.columns, spec.name)
            elif q == "root_z_position":
                arrays.root_z(spec.name)
            elif q in ("smpl_joints", "smpl_pose"):
                arrays.smpl(q, spec.columns, spec.name)
            elif q in ("anchor_orientation", "heading_diff"):
                arrays.root_matrices(spec.name)

    def check(self) -> None:
        """Raise `ObservationDataError` now if any motion lacks data a term needs."""
        for i in range(len(self._arrays)):
            self.check_motion(i)

    def compute(self, state: TickState) -> dict[str, np.ndarray]:
        """Every term's (dimension,) float64 value for the tick ``state``, by name."""
        arrays = self._arrays[state.motion_index]
        left_mats: dict = {}
        out: dict[str, np.ndarray] = {}
        for s in self.specs:
            out[s.name] = compute_term(s, arrays, state, left_mats, self.compliance, self.vr_input)  # type: ignore[arg-type]
            if s.span > self.span:
                self.span = s.span
        return out

    def compute_vector(self, state: TickState) -> np.ndarray:
        """All terms concatenated in ``names`` order, (total_dimension,)."""
        values = self.compute(state)
        if not values:
            return np.zeros(0)
        return np.concatenate([values[n] for n in self.names])


def compute_observation(name: str, motion: Motion, state: TickState) -> np.ndarray:
    """One term's value for ``state`` on ``motion`` (convenience; no caching across calls)."""
    return compute_term(parse_observation(name), _MotionArrays(motion), state)
