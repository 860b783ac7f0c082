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

import re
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

QUANTITIES = ("joint_positions", "joint_velocities", "root_z_position", "anchor_orientation")
ANCHOR_MODES = ("plain", "heading", "refheading")

# The names the stack registers: (quantity, variant) -> windows (N, K); (1, 1) is the plain name.
_WINDOWS_JOINT = ((1, 1), (3, 1), (5, 5), (10, 1), (10, 5))
_WINDOWS_ANCHOR = ((1, 1), (3, 1), (10, 1), (10, 5))
_WINDOWS_ROOT_Z = ((1, 1), (3, 1), (10, 1), (10, 5))
_WINDOWS_LOWERBODY = ((10, 1), (10, 5))
_WINDOWS_WRISTS = ((2, 1), (4, 1), (10, 1))
_REGISTRY: dict[tuple[str, str | None], tuple[tuple[int, int], ...]] = {
    ("joint_positions", None): _WINDOWS_JOINT,
    ("joint_velocities", None): _WINDOWS_JOINT,
    ("joint_positions", "lowerbody"): _WINDOWS_LOWERBODY,
    ("joint_velocities", "lowerbody"): _WINDOWS_LOWERBODY,
    ("joint_positions", "wrists"): _WINDOWS_WRISTS,
    ("joint_velocities", "wrists"): _WINDOWS_WRISTS,
    ("root_z_position", None): _WINDOWS_ROOT_Z,
    ("anchor_orientation", None): _WINDOWS_ANCHOR,
    ("anchor_orientation", "heading"): _WINDOWS_ANCHOR,
    ("anchor_orientation", "refheading"): _WINDOWS_ANCHOR,
}

_NAME_RE = re.compile(
    r"^motion_(?P<quantity>joint_positions|joint_velocities|root_z_position|anchor_orientation)"
    r"(?:_(?P<variant>lowerbody|wrists|heading|refheading))?"
    r"(?:_(?P<frames>\d+)frame_step(?P<step>\d+))?$"
)


class UnknownObservationError(UsageError):
    """An observation name the stack does not register (the message lists the known names)."""


class ObservationDataError(InputError):
    """A motion lacks the data an observation term needs (the message names the motion)."""


@dataclass(frozen=True)
class ObservationSpec:
    """One observation term, parsed from its name.

    Attributes:
        name: the registered name.
        quantity: ``joint_positions``, ``joint_velocities``, ``root_z_position`` or
            ``anchor_orientation``.
        columns: IsaacLab joint columns for the joint terms (all 29, lowerbody or wrists); empty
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
        """Values per window frame (29, 12, 6 joints; 1 for root z; 6 for anchor terms)."""
        if self.quantity == "root_z_position":
            return 1
        if self.quantity == "anchor_orientation":
            return 6
        return len(self.columns)

    @property
    def dimension(self) -> int:
        """Length of the term's value vector: frames * per_frame."""
        return self.frames * self.per_frame

    @property
    def offsets(self) -> np.ndarray:
        """(N,) window offsets i*K (frames) while playing."""
        return np.arange(self.frames, dtype=np.int64) * self.step


def _format_name(quantity: str, variant: str | None, frames: int, step: int) -> str:
    name = f"motion_{quantity}"
    if variant is not None:
        name += f"_{variant}"
    if (frames, step) != (1, 1):
        name += f"_{frames}frame_step{step}"
    return name


@lru_cache(maxsize=1)
def registered_observations() -> tuple[str, ...]:
    """Every observation name the stack registers, sorted."""
    names = [
        _format_name(q, v, n, k) for (q, v), windows in _REGISTRY.items() for (n, k) in windows
    ]
    return tuple(sorted(names))


def _unknown(name: str) -> UnknownObservationError:
    known = "\n  ".join(registered_observations())
    return UnknownObservationError(f"unknown observation {name!r}; the known names are:\n  {known}")


_PARSED: dict[str, ObservationSpec] = {}


def parse_observation(name: str) -> ObservationSpec:
    """Parse a registered observation name.

    Raises `UnknownObservationError` (a ValueError) listing the registered names when ``name``
    is not one of them.
    """
    spec = _PARSED.get(name) if isinstance(name, str) else None
    if spec is None:
        spec = _PARSED[name] = _parse(name)
    return spec


def _parse(name: str) -> ObservationSpec:
    match = _NAME_RE.match(name) if isinstance(name, str) else None
    if match is None:
        raise _unknown(name)
    quantity = match["quantity"]
    variant = match["variant"]
    if match["frames"] is None:
        frames, step = 1, 1
    else:
        frames, step = int(match["frames"]), int(match["step"])
    if (frames, step) not in _REGISTRY.get((quantity, variant), ()) or (
        name != _format_name(quantity, variant, frames, step)
    ):
        raise _unknown(name)
    if quantity in ("joint_positions", "joint_velocities"):
        columns = {None: tuple(range(NUM_JOINTS)), "lowerbody": LOWERBODY_COLUMNS, "wrists": WRIST_COLUMNS}[
            variant
        ]
    else:
        columns = ()
    anchor_mode = (variant or "plain") if quantity == "anchor_orientation" else None
    return ObservationSpec(name, quantity, columns, anchor_mode, frames, step)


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
        self._root_z: np.ndarray | None = None
        self._root_mats: np.ndarray | None = None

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
                f"observation {term!r} needs body_quat.csv (root at group 0), but motion "
                f"{self.motion.name!r} has none"
            )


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
            cur = min(state.frame, state.num_frames - 1)
            root = arrays.motion.root_quat[cur]
            ref = fq.mul(apply, (float(root[0]), float(root[1]), float(root[2]), float(root[3])))
            left = fq.heading_quat(ref)
        a = fq.to_matrix(fq.mul(fq.conj(left), apply))
        left_mats[mode] = a
    m = a @ mats[idx]  # (N, 3, 3)
    return m[:, :, :2].reshape(-1)


def compute_term(
    spec: ObservationSpec, arrays: _MotionArrays, state: TickState, left_mats: dict | None = None
) -> np.ndarray:
    """The (dimension,) value of one term at one tick (float64)."""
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
    return _anchor_values(spec, arrays, state, idx, {} if left_mats is None else left_mats)


class ObservationComputer:
    """Computes a fixed list of observation terms on a dataset, tick after tick.

    Args:
        motions: the dataset the `TickState` motion indexes refer to.
        names: observation names (each must be registered; see `registered_observations`).

    Raises `UnknownObservationError` for an unknown name. Missing motion data (e.g. no
    ``body_quat`` for an anchor term) raises `ObservationDataError` naming the motion when that
    motion is first observed (use `check` to verify every motion up front).
    """

    def __init__(self, motions: Sequence[Motion], names: Iterable[str]) -> None:
        self.names: tuple[str, ...] = tuple(names)
        if len(set(self.names)) != len(self.names):
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"observation names repeated: {dup}")
        self.specs: tuple[ObservationSpec, ...] = tuple(parse_observation(n) for n in self.names)
        self._arrays = [_MotionArrays(m) for m in motions]

    @property
    def dimensions(self) -> dict[str, int]:
        """Value length per observation name."""
        return {s.name: s.dimension for s in self.specs}

    @property
    def total_dimension(self) -> int:
        """Sum of the term dimensions (the concatenated vector length)."""
        return sum(s.dimension for s in self.specs)

    def check(self) -> None:
        """Raise `ObservationDataError` now if any motion lacks data a term needs."""
        for arrays in self._arrays:
            for spec in self.specs:
                if spec.quantity in ("joint_positions", "joint_velocities"):
                    arrays.joints(spec.quantity, spec.columns, spec.name)
                elif spec.quantity == "root_z_position":
                    arrays.root_z(spec.name)
                else:
                    arrays.root_matrices(spec.name)

    def compute(self, state: TickState) -> dict[str, np.ndarray]:
        """Every term's (dimension,) float64 value for the tick ``state``, by name."""
        arrays = self._arrays[state.motion_index]
        left_mats: dict = {}
        return {s.name: compute_term(s, arrays, state, left_mats) for s in self.specs}

    def compute_vector(self, state: TickState) -> np.ndarray:
        """All terms concatenated in ``names`` order, (total_dimension,)."""
        values = self.compute(state)
        if not values:
            return np.zeros(0)
        return np.concatenate([values[n] for n in self.names])


def compute_observation(name: str, motion: Motion, state: TickState) -> np.ndarray:
    """One term's value for ``state`` on ``motion`` (convenience; no caching across calls)."""
    return compute_term(parse_observation(name), _MotionArrays(motion), state)
