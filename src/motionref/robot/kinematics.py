"""G1 forward kinematics, body and joint velocities, resampling, as the deployment stack does them.

Frames and units: world frame Z up, m, rad, s; quaternions (w, x, y, z); joint angles in IsaacLab
order; bodies by IsaacLab body index (0 = pelvis). Everything is vectorized over frames.

- `forward_kinematics`: world poses of bodies from the root pose and joint angles, the stack's
  recursion ``pos = parent_pos + rotate(parent_rot, offset)``,
  ``rot = parent_rot * axis_angle(rotate(rest_rot, axis), angle) * rest_rot`` with the rest
  rotations as the MJCF writes them (unnormalised, like the stack; with unit rest rotations this
  is MuJoCo's ``mj_kinematics``). `forward_kinematics_many`: the same for many motions in one pass.
  Computed by the compiled kernel ``_fk.c`` where it is built (`motionref.native`), else by the
  numpy blocks below; the two agree to 1e-13 (tests/robot/test_kinematics.py).
- `body_velocities`, `joint_velocities`: the stack's ``ComputeGlobalVelocities``: one-frame
  differences at the edges and central differences inside (lin), one-frame quaternion
  differences (ang), then a Gaussian of sigma 2 frames (radius 8, edges clamped).
- `resample`: a motion to another frame rate (linear / slerp), velocities recomputed.
- `recompute_bodies`, `motion_from_root_and_joints`: whole-`Motion` helpers (FK + velocities).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from motionref import native, quat
from motionref.errors import InputError
from motionref.io.limits import check_frames
from motionref.motion import FPS, Motion
from motionref.robot import g1
from motionref.robot.model import KinematicTree, default_tree

VelocityMethod = Literal["filtered", "central"]
VELOCITY_METHODS: tuple[str, ...] = ("filtered", "central")

FILTER_SIGMA = 2.0
"""Gaussian smoothing of the stack's velocities, in frames."""

FILTER_RADIUS = int(4.0 * FILTER_SIGMA + 0.5)
"""Half width of the Gaussian kernel in frames (8)."""

_AXIS_EPS = float(np.float32(1e-9))
"""The stack's ``normalize_vector`` floor for the rotation axis length (a float 1e-9)."""

_CHUNK_FRAMES = 1000
"""Frames per FK block: the ~40 numpy calls of a block cost little per frame, and the work
arrays (~5 MB) stay near the core (every pass is memory-bound: 1000 and 768 measured faster
than 5000 and 2000); not a power of two, which would make the rows of the (component, frame)
buffers alias in the cache."""


class KinematicsError(InputError):
    """A motion or an argument cannot be used for kinematics (missing joints / root, bad body)."""


# ---- forward kinematics ------------------------------------------------------------------------
# The numpy form (the compiled kernel's fallback). Layout: per block of n frames, body orientations q (slots, 4, n) and features f (slots, 14, n),
# components first so that every elementwise operation runs over n contiguous frames. A slot's
# features are the 10 monomials q_i q_j (i <= j) of its quaternion, a constant 1 and its position
# (rows 11..13: the position array is a view of them). Slots are the bodies sorted by depth and
# parent, so each tree level is a contiguous slice (for the G1 tree the slot order is the
# IsaacLab body order), and a level is computed in a few numpy calls whatever its width: batched
# matrix products over its slots: the orientations level by level, then the monomials of every
# parent in one pass, then the positions level by level. The outputs leave by one strided copy
# per block and array, (bodies, xyz, n) into (n, bodies, xyz). Every pass is memory-bound (about
# 1-2 ns per element on the 2-core dev machine, a third of it in cache), which is what bounds
# this numpy form: see benchmarks/bench_vs_stack.py.
# Per child c of parent p (joint angle a, ch = cos(a/2), sh = sin(a/2)), the stack's RobotFK:
#   quat[c] = quat[p] * (ch, sh n_c) * rest[c] = A_c (ch quat[p]) + B_c (sh quat[p])
#     with n_c = normalize(rotate(rest[c], axis[c])), A_c / B_c the matrices of the right
#     products by rest[c] and (0, n_c) * rest[c] (rest as the MJCF writes it, not normalised);
#   pos[c] = pos[p] + rotate(quat[p], offset[c]); the stack's rotate is quadratic in quat[p], so
#     pos[c] = W_c @ f[p] with W_c = [weights of the monomials, rotate's constant, I3].
_MONOMIALS = 10
"""Feature rows 0..9: ww wx wy wz xx xy xz yy yz zz (row i * 4 - i * (i - 1) / 2 + j - i)."""

_FEATURES = 14
"""Feature rows: 10 monomials, a constant 1 (row 10), the position (rows 11..13)."""

_POS = slice(11, 14)

def _monomial_row(i: int, j: int) -> int:
    """The feature row of q_i q_j, i <= j: rows of i = 0 (4), 1 (3), 2 (2), 3 (1)."""
    return (0, 4, 7, 9)[i] + j - i


def _right_mul_matrix(a: np.ndarray) -> np.ndarray:
    """(4, 4) M with ``quat.mul(p, a) == p @ M`` for every quaternion p."""
    return np.stack([quat.mul(e, a) for e in np.eye(4)])


def _stack_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The stack's ``quat_rotate``: ``v (2w^2 - 1) + 2w (u x v) + 2u (u . v)`` (q not normalized).

    For unit quaternions this is the rotation of v; the FK uses this exact form so that a root
    quaternion off unit length (rounded CSV values) gives the stack's numbers.
    """
    w = q[..., :1]
    u = q[..., 1:]
    return (
        v * (2.0 * w * w - 1.0)
        + np.cross(u, v) * w * 2.0
        + u * np.sum(u * v, axis=-1, keepdims=True) * 2.0
    )


def _position_weights(offset: np.ndarray) -> np.ndarray:
    """(3, 14) W with ``pos[p] + _stack_rotate(q, offset) == W @ features(q, pos[p])``."""
    const = _stack_rotate(np.zeros(4), offset)
    eye = np.eye(4)
    square = {i: _stack_rotate(eye[i], offset) - const for i in range(4)}
    weights = np.zeros((3, _FEATURES))
    for i in range(4):
        for j in range(i, 4):
            if i == j:
                weights[:, _monomial_row(i, j)] = square[i]
            else:
                weights[:, _monomial_row(i, j)] = _stack_rotate(eye[i] + eye[j], offset) - const - square[i] - square[j]
    weights[:, _MONOMIALS] = const
    weights[:, _POS] = np.eye(3)
    return weights


def _world_axis(tree: KinematicTree, body: int) -> np.ndarray:
    """The stack's hinge axis of ``body`` in its parent's frame:
    ``normalize_vector(quat_rotate(rest_quat, axis))`` (float eps 1e-9), as ``RobotFK`` builds
    ``quat_from_angle_axis(angle, quat_rotate(rest, axis))`` (the rest quaternion as written)."""
    axis = _stack_rotate(tree.rest_quat[body], tree.joint_axis[body])
    return axis / max(float(np.sqrt(np.sum(axis * axis))), _AXIS_EPS)


@dataclass(frozen=True)
class _Level:
    """One tree depth: slots [first, stop), computed from the slots ``parents``."""

    first: int
    stop: int
    parents: slice | np.ndarray  # a slice when the parents are one slot or a run of slots
    quat_weights: np.ndarray  # (k, 4, 8): [A_c | B_c] per child
    pos_weights: np.ndarray  # (k, 3, 14)


@dataclass(frozen=True)
class _FKPlan:
    slot_of_body: np.ndarray  # (num_bodies,) slot of each body index, -1 if not computed
    joint_columns: np.ndarray  # (slots - 1,) IsaacLab joint column of slots 1..
    levels: tuple[_Level, ...]
    num_slots: int
    parent_slots: int  # slots 0 .. parent_slots - 1 include every parent (their monomials are needed)
    widest: int  # the most slots of one level


def _parent_index(parents: list[int]) -> slice | np.ndarray:
    """The slots ``parents`` (one per child) as a slice when they are one slot or a run."""
    if all(p == parents[0] for p in parents):
        return slice(parents[0], parents[0] + 1)  # broadcast over the children
    if parents == list(range(parents[0], parents[0] + len(parents))):
        return slice(parents[0], parents[0] + len(parents))
    return np.array(parents, dtype=np.intp)


def _with_ancestors(tree: KinematicTree, needed: tuple[int, ...]) -> np.ndarray:
    """(num_bodies,) bool: the bodies ``needed`` and every ancestor of them (the root included)."""
    required = np.zeros(tree.num_bodies, dtype=bool)
    for b in needed:
        while b >= 0 and not required[b]:
            required[b] = True
            b = int(tree.parent[b])
    return required


@lru_cache(maxsize=16)
def _fk_plan(tree: KinematicTree, needed: tuple[int, ...]) -> _FKPlan:
    """The computation order for the bodies ``needed`` (and their ancestors) of ``tree``."""
    required = _with_ancestors(tree, needed)
    depth = np.zeros(tree.num_bodies, dtype=np.intp)
    for b in tree.topological_order():
        if tree.parent[b] >= 0:
            depth[b] = depth[tree.parent[b]] + 1
    slots = [0]  # body index of each slot; the root first
    parent_of_slot = [-1]
    slot_of_body = np.full(tree.num_bodies, -1, dtype=np.intp)
    slot_of_body[0] = 0
    levels = []
    for d in range(1, int(depth.max(initial=0)) + 1):
        first = len(slots)
        quat_rows, pos_rows = [], []
        parents = {int(tree.parent[b]) for b in range(tree.num_bodies) if required[b] and depth[b] == d}
        for p in sorted(parents, key=slot_of_body.__getitem__):
            for c in range(tree.num_bodies):
                if not (required[c] and tree.parent[c] == p):
                    continue
                slot_of_body[c] = len(slots)
                slots.append(c)
                parent_of_slot.append(int(slot_of_body[p]))
                rest = tree.rest_quat[c]
                spin = quat.mul(np.r_[0.0, _world_axis(tree, c)], rest)
                quat_rows.append(np.concatenate([_right_mul_matrix(rest).T, _right_mul_matrix(spin).T], axis=1))
                pos_rows.append(_position_weights(tree.offset_pos[c]))
        if quat_rows:
            levels.append((first, len(slots), np.stack(quat_rows), np.stack(pos_rows)))
    plan_levels = tuple(_Level(a, b, _parent_index(parent_of_slot[a:b]), qw, pw) for a, b, qw, pw in levels)
    joint_columns = tree.joint_index_isaaclab[np.array(slots[1:], dtype=np.intp)]
    widest = max((level.stop - level.first for level in plan_levels), default=1)
    return _FKPlan(slot_of_body, joint_columns, plan_levels, len(slots), max(parent_of_slot) + 1, widest)


def _check_bodies(bodies: list[int] | np.ndarray, num_bodies: int) -> list[int]:
    out = []
    for b in bodies:
        if isinstance(b, bool) or not isinstance(b, (int, np.integer)):
            raise KinematicsError(f"body index {b!r} is not an integer")
        if not 0 <= int(b) < num_bodies:
            raise KinematicsError(
                f"unknown body index {b}: IsaacLab body indexes are 0..{num_bodies - 1}"
            )
        out.append(int(b))
    return out


class _FKBuffers:
    """Work arrays of one FK block of ``frames`` frames (every array C-contiguous)."""

    def __init__(self, slots: int, frames: int, widest: int) -> None:
        self.frames = frames
        self.quat = np.empty((slots, 4, frames))
        self.features = np.empty((slots, _FEATURES, frames))
        self.features[:, _MONOMIALS] = 1.0
        self.pos = self.features[:, _POS]  # a view: (slots, 3, frames)
        self.scaled = np.empty((widest, 2, 4, frames))  # per child of a level: ch quat[p], sh quat[p]
        self.half = np.empty((max(slots - 1, 1), 2, frames))  # per joint: ch, sh


def _write_monomials(features: np.ndarray, q: np.ndarray) -> None:
    """features[:, 0:10] (k, 14, n) <- the monomials q_i q_j (i <= j) of q (k, 4, n): one
    product per i, ``q_i * (q_i, ..., q_3)``."""
    for i, row in enumerate((0, 4, 7, 9)):
        np.multiply(q[:, i : i + 1], q[:, i:], out=features[:, row : row + 4 - i])


def _half_angle_cos_sin(angles: np.ndarray, half: np.ndarray) -> None:
    """half[:, 0] / half[:, 1] (a, b) <- cos / sin of half the ``angles`` (a, b), from
    t = tan(angle / 4) (numpy's tan is much faster than cos and sin):
    cos = (1 - t^2) / (1 + t^2) = 2 / (1 + t^2) - 1, sin = 2t / (1 + t^2)."""
    hc, hs = half[:, 0], half[:, 1]
    np.multiply(angles, 0.25, out=hs)
    np.tan(hs, out=hs)
    np.multiply(hs, hs, out=hc)
    hc += 1.0
    np.divide(2.0, hc, out=hc)
    hs *= hc
    hc -= 1.0


def _fk_block(
    plan: _FKPlan, buffers: _FKBuffers, root_pos: np.ndarray, root_quat: np.ndarray, angles: np.ndarray
) -> None:
    """World poses of the plan's slots for one block: buffers.quat / buffers.pos (slots, k, n).

    Three passes over the tree, each a few numpy calls per level: the orientations level by
    level, the monomials of every parent at once, then the positions level by level."""
    q, f, scaled = buffers.quat, buffers.features, buffers.scaled
    q[0] = root_quat.T
    buffers.pos[0] = root_pos.T
    if not plan.levels:
        return
    half = buffers.half[: angles.shape[0]]
    _half_angle_cos_sin(angles, half)
    for level in plan.levels:
        a, b, parents = level.first, level.stop, level.parents
        x = scaled[: b - a]
        np.multiply(q[parents, None], half[a - 1 : b - 1, :, None], out=x)
        np.matmul(level.quat_weights, x.reshape(b - a, 8, -1), out=q[a:b])
    _write_monomials(f[: plan.parent_slots], q[: plan.parent_slots])
    for level in plan.levels:
        np.matmul(level.pos_weights, f[level.parents], out=buffers.pos[level.first : level.stop])


def forward_kinematics(
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos_isaaclab: np.ndarray,
    bodies: list[int] | None = None,
    tree: KinematicTree | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """World poses of G1 bodies for every frame.

    Args:
        root_pos: (T, 3) pelvis position, world frame (m).
        root_quat: (T, 4) pelvis orientation (w, x, y, z), world frame. Used as given, like the
            stack (it does not normalize); pass unit quaternions.
        joint_pos_isaaclab: (T, 29) joint angles (rad), IsaacLab order.
        bodies: IsaacLab body indexes to return (default: all 30, in index order).
        tree: kinematic tree (default: the bundled SONIC G1 model's).

    Returns:
        body_pos (T, B, 3) world positions (m) and body_quat (T, B, 4) world orientations
        (w, x, y, z) of ``bodies``, in that order. The root entry is the input root pose.
    """
    tree = default_tree() if tree is None else tree
    if bodies is None:
        bodies = list(range(tree.num_bodies))
    else:
        bodies = _check_bodies(bodies, tree.num_bodies)
    root_pos = np.asarray(root_pos, dtype=np.float64)
    root_quat = np.asarray(root_quat, dtype=np.float64)
    joint_pos_isaaclab = np.asarray(joint_pos_isaaclab, dtype=np.float64)
    num_joints = tree.num_bodies - 1
    if root_pos.ndim != 2 or root_pos.shape[1] != 3:
        raise KinematicsError(f"root_pos must be (T, 3), got {root_pos.shape}")
    frames = root_pos.shape[0]
    if root_quat.shape != (frames, 4):
        raise KinematicsError(f"root_quat must be ({frames}, 4), got {root_quat.shape}")
    if joint_pos_isaaclab.shape != (frames, num_joints):
        raise KinematicsError(
            f"joint_pos_isaaclab must be ({frames}, {num_joints}), got {joint_pos_isaaclab.shape}"
        )

    kernel = native.library("motionref.robot._fk")
    if kernel is not None:
        native_tree = _native_tree(tree, tuple(sorted(set(bodies))))
        return _fk_compiled(kernel, native_tree, native_tree.slot_of_body[bodies],
                            (root_pos, root_quat, joint_pos_isaaclab))
    plan = _fk_plan(tree, tuple(sorted(set(bodies))))
    out_slots = plan.slot_of_body[bodies]
    # a run of consecutive slots (e.g. all 30 bodies in index order) is read by slicing, not gathering
    out_index: slice | np.ndarray = out_slots
    if len(bodies) and np.array_equal(out_slots, np.arange(out_slots[0], out_slots[0] + len(bodies))):
        out_index = slice(int(out_slots[0]), int(out_slots[0]) + len(bodies))
    out_pos = np.empty((frames, len(bodies), 3))
    out_quat = np.empty((frames, len(bodies), 4))
    if frames == 0:
        return out_pos, out_quat
    chunk = min(_CHUNK_FRAMES, frames)
    if np.array_equal(plan.joint_columns, np.arange(num_joints)):
        angles = joint_pos_isaaclab.T  # the whole G1 tree: slot order is IsaacLab order
    else:
        angles = joint_pos_isaaclab[:, plan.joint_columns].T  # (slots - 1, T)
    buffers = _FKBuffers(plan.num_slots, chunk, plan.widest)
    for start in range(0, frames, chunk):
        stop = min(start + chunk, frames)
        if stop - start != buffers.frames:
            buffers = _FKBuffers(plan.num_slots, stop - start, plan.widest)
        _fk_block(plan, buffers, root_pos[start:stop], root_quat[start:stop], angles[:, start:stop])
        # (slots, xyz, n) -> (n, bodies, xyz) in one strided copy each (a gather first unless a slice)
        out_pos[start:stop].transpose(1, 2, 0)[...] = buffers.pos[out_index]
        out_quat[start:stop].transpose(1, 2, 0)[...] = buffers.quat[out_index]
    return out_pos, out_quat


@dataclass(frozen=True)
class _NativeTree:
    """The tree's slots (the bodies computed, parents first) as the compiled kernel
    (``robot/_fk.c``) takes them, C-contiguous."""

    parent: np.ndarray  # (slots,) C long: parent slot (slot 0: 0)
    joint_column: np.ndarray  # (slots,) C long: IsaacLab joint column (slot 0: 0)
    rest: np.ndarray  # (slots, 4) rest rotation as the MJCF writes it
    axis: np.ndarray  # (slots, 3) hinge axis in the parent frame (`_world_axis`)
    offset: np.ndarray  # (slots, 3) body origin in the parent frame (m)
    slot_of_body: np.ndarray  # (num_bodies,) slot of each body index, -1 if not computed


@lru_cache(maxsize=16)
def _native_tree(tree: KinematicTree, needed: tuple[int, ...]) -> _NativeTree:
    """The bodies ``needed`` and their ancestors in topological order (the root first), for the
    kernel: a few array lookups, none of the numpy form's weight matrices."""
    slot_of_body = np.full(tree.num_bodies, -1, dtype=np.intp)
    required = _with_ancestors(tree, needed)
    slot_bodies = [b for b in tree.topological_order() if required[b]]
    slot_of_body[slot_bodies] = np.arange(len(slot_bodies))
    parent = np.zeros(len(slot_bodies), dtype=ctypes.c_long)
    column = np.zeros(len(slot_bodies), dtype=ctypes.c_long)
    axis = np.zeros((len(slot_bodies), 3))
    for slot, body in enumerate(slot_bodies[1:], start=1):
        parent[slot] = slot_of_body[tree.parent[body]]
        column[slot] = tree.joint_index_isaaclab[body]
        axis[slot] = _world_axis(tree, int(body))
    return _NativeTree(parent, column, np.ascontiguousarray(tree.rest_quat[slot_bodies], dtype=np.float64),
                       axis, np.ascontiguousarray(tree.offset_pos[slot_bodies], dtype=np.float64), slot_of_body)


def _fk_compiled(
    kernel: ctypes.CDLL, tree: _NativeTree, out_slots: np.ndarray, motion: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """`forward_kinematics` by the compiled kernel, a block of frames per call (the half-angle
    cosines and sines of a block come from numpy first)."""
    root_pos, root_quat, joints = (np.ascontiguousarray(a, dtype=np.float64) for a in motion)
    frames, slots, width = root_pos.shape[0], tree.parent.shape[0], joints.shape[1]
    out_slots = np.ascontiguousarray(out_slots, dtype=ctypes.c_long)
    pos = np.empty((frames, len(out_slots), 3))
    rot = np.empty((frames, len(out_slots), 4))
    chunk = max(1, min(_CHUNK_FRAMES, frames))
    half = np.empty((2, chunk, width))  # cos(a/2), sin(a/2) of every angle (each contiguous: numpy's SIMD loops)
    work_pos, work_quat = np.empty((slots, 3)), np.empty((slots, 4))
    pointer = ctypes.c_void_p
    tree_args = [pointer(a.ctypes.data) for a in (tree.parent, tree.joint_column, tree.rest, tree.axis, tree.offset)]
    out_args = [ctypes.c_long(len(out_slots)), *(pointer(a.ctypes.data) for a in (out_slots, work_pos, work_quat))]
    for start in range(0, frames, chunk):
        n = min(chunk, frames - start)
        block = half[:, :n]
        _half_angle_cos_sin(joints[start : start + n], block.transpose(1, 0, 2))
        kernel.motionref_fk(
            ctypes.c_long(n), ctypes.c_long(slots), *tree_args,
            pointer(root_pos[start].ctypes.data), pointer(root_quat[start].ctypes.data),
            pointer(block[0].ctypes.data), pointer(block[1].ctypes.data), ctypes.c_long(width),
            *out_args, pointer(pos[start].ctypes.data), pointer(rot[start].ctypes.data),
        )
    return pos, rot


def forward_kinematics_many(
    motions: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    bodies: list[int] | None = None,
    tree: KinematicTree | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """`forward_kinematics` of many motions in one pass over the kinematic tree.

    ``motions`` holds ``(root_pos (T, 3), root_quat (T, 4), joint_pos_isaaclab (T, 29))`` per
    motion (frame counts may differ). The frames of all motions are concatenated and computed
    together (blocks of frames run across motion boundaries: FK is per frame), so a dataset of
    short motions costs no per-motion overhead. Returns ``(body_pos, body_quat)`` per motion, each
    a view into one array for all frames; the numbers are `forward_kinematics`'s on each motion to
    the last bits (numpy form: BLAS may round a block of another width differently, ~1e-16).
    """
    if not motions:
        return []
    counts = []
    for index, motion in enumerate(motions):
        if len(motion) != 3:
            raise KinematicsError(f"motion {index}: expected (root_pos, root_quat, joint_pos_isaaclab)")
        counts.append(int(np.shape(motion[0])[0]) if np.ndim(motion[0]) == 2 else -1)
        for name, array, width in zip(("root_pos", "root_quat", "joint_pos_isaaclab"), motion, (3, 4, None), strict=True):
            shape = np.shape(array)
            if len(shape) != 2 or shape[0] != counts[-1] or (width is not None and shape[1] != width):
                raise KinematicsError(f"motion {index}: {name} has shape {shape}; frames must agree")
    root_pos = np.concatenate([np.asarray(m[0], dtype=np.float64) for m in motions])
    root_quat = np.concatenate([np.asarray(m[1], dtype=np.float64) for m in motions])
    joints = np.concatenate([np.asarray(m[2], dtype=np.float64) for m in motions])
    body_pos, body_quat = forward_kinematics(root_pos, root_quat, joints, bodies, tree)
    bounds = np.cumsum(counts)[:-1]
    return list(zip(np.split(body_pos, bounds), np.split(body_quat, bounds), strict=True))


# ---- velocities --------------------------------------------------------------------------------
# One implementation for one motion and for many: per motion, its raw rates (linear differences,
# or the angular rate of each consecutive pair of quaternions) go into a work array with the
# filter's clamped ends, and the Gaussian is a banded matrix product into the output.
_VELOCITY_CHUNK_FRAMES = 1000
"""Frames per block of the quaternion-pair rates (their temporaries stay in cache)."""

_VELOCITY_PACK_ROWS = 2000
"""Frames of the motions `body_velocities_many` computes the pair rates of together."""


def gaussian_kernel(sigma: float = FILTER_SIGMA) -> np.ndarray:
    """Normalized Gaussian weights at offsets -r..r, r = int(4 sigma + 0.5) (sigma in frames)."""
    radius = int(4.0 * sigma + 0.5)
    offsets = np.arange(-radius, radius + 1, dtype=np.float64)
    weights = np.exp(-0.5 / (sigma * sigma) * offsets * offsets)
    return weights / weights.sum()


_KERNEL = gaussian_kernel(FILTER_SIGMA)

_SMOOTH_TILE = 16
"""Output rows per matrix product of the Gaussian (a band of 16 x (16 + 2r) weights)."""


@lru_cache(maxsize=8)
def _band(weights: bytes, tile: int) -> np.ndarray:
    """(tile, tile + taps - 1): row i holds the taps at columns i..i + taps - 1."""
    taps = np.frombuffer(weights)
    band = np.zeros((tile, tile + len(taps) - 1))
    for i in range(tile):
        band[i, i : i + len(taps)] = taps
    return band


def _smooth_into(source: np.ndarray, weights: np.ndarray, out: np.ndarray) -> None:
    """out (n, W) <- ``sum_j weights[j] source[i + j]`` (source (n + taps - 1, W)): the Gaussian
    along frames, as matrix products of a band of weights with overlapping tiles of 16 + taps - 1
    rows (BLAS: several times faster than one pass per tap, and equal to it to rounding, ~1e-16)."""
    n, width = out.shape
    taps, tile = len(weights), _SMOOTH_TILE
    band = _band(np.asarray(weights, dtype=np.float64).tobytes(), tile)
    if source.dtype != np.float64 or not source.flags.c_contiguous:
        source = np.ascontiguousarray(source, dtype=np.float64)
    target = out if out.flags.c_contiguous else np.empty((n, width))
    full = n // tile
    if full:
        row = source.strides[0]
        # overlapping tiles (a view; np.ndarray on the buffer costs less than as_strided)
        tiles = np.ndarray((full, tile + taps - 1, width), np.float64, source, strides=(tile * row, row, source.itemsize))
        np.matmul(band, tiles, out=target[: full * tile].reshape(full, tile, width))
    rest = n - full * tile
    if rest:
        np.matmul(band[:rest, : rest + taps - 1], source[full * tile :], out=target[full * tile :])
    if target is not out:
        out[...] = target


class _Scratch:
    """Work arrays reused from one motion or pack to the next (fresh arrays cost page faults)."""

    def __init__(self) -> None:
        self._buffers: dict[str, np.ndarray] = {}

    def array(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        size = math.prod(shape)
        buffer = self._buffers.get(name)
        if buffer is None or buffer.size < size:
            buffer = self._buffers[name] = np.empty(max(size, 1))
        return buffer[:size].reshape(shape)


RawFill = Callable[[int, np.ndarray], None]
"""fill(i, rows): write the raw (unfiltered) values of motion i into rows (T_i, W)."""


def _filter_each(
    counts: Sequence[int], fill: RawFill, weights: np.ndarray | None, out: np.ndarray, scratch: _Scratch
) -> None:
    """out (sum counts, W): per motion (its rows one after the other) its raw values, smoothed
    along frames by ``weights`` (None: not smoothed) with frame indexes clamped at its ends."""
    pad = 0 if weights is None else (len(weights) - 1) // 2
    first = 0
    for i, frames in enumerate(counts):
        target = out[first : first + frames]
        first += frames
        if weights is None or not frames:
            fill(i, target)
            continue
        work = scratch.array("raw", (frames + 2 * pad, out.shape[1]))
        fill(i, work[pad : pad + frames])
        work[:pad] = work[pad]
        work[pad + frames :] = work[pad + frames - 1]
        _smooth_into(work, weights, target)


def _linear_rates(x: np.ndarray, fps: float, out: np.ndarray) -> None:
    """out (T, W) <- the stack's ``(x[f1] - x[f0]) * fps / (f1 - f0)`` of x (T, W), f0 = max(f-1, 0),
    f1 = min(f+1, T-1): central differences inside, one-frame differences at the ends."""
    frames = x.shape[0]
    if frames >= 3:
        np.subtract(x[2:], x[:-2], out=out[1:-1])
        out[1:-1] *= fps
        out[1:-1] /= 2.0
    if frames >= 2:
        np.subtract(x[1], x[0], out=out[0])
        np.subtract(x[-1], x[-2], out=out[-1])
        out[0] *= fps
        out[-1] *= fps
    elif frames == 1:
        out[0] = (x[0] - x[0]) * fps


def _pair_rates(comps: np.ndarray, fps: float, out: np.ndarray, work: np.ndarray) -> None:
    """out (P, ..., 3) <- the stack's angular velocity of each consecutive pair of quaternions
    ``comps`` (4, P + 1, ...) (components first): ``quat_to_angle_axis(q1 * conj(q0)) * fps``;
    ``work`` (5, P, ...) holds the temporaries."""
    w1, x1, y1, z1 = comps[:, 1:]
    w0, x0, y0, z0 = comps[:, :-1]
    vx, vy, vz, sin_half, tmp = work
    # vector part of q1 * conj(q0) = w0 v1 - w1 v0 - v1 x v0
    for v, a1, a0, b1, b0, c1, c0 in ((vx, x1, x0, y1, z0, z1, y0), (vy, y1, y0, z1, x0, x1, z0),
                                      (vz, z1, z0, x1, y0, y1, x0)):
        np.multiply(w0, a1, out=v)
        v -= np.multiply(w1, a0, out=tmp)
        v -= np.multiply(b1, b0, out=tmp)
        v += np.multiply(c1, c0, out=tmp)
    np.multiply(vx, vx, out=sin_half)
    sin_half += np.multiply(vy, vy, out=tmp)
    sin_half += np.multiply(vz, vz, out=tmp)
    np.sqrt(sin_half, out=sin_half)
    # quat_to_angle_axis: angle = 2 asin(|v|), axis = v / max(|v|, 1e-9); ang = axis * angle * fps
    scale = np.minimum(sin_half, 1.0, out=tmp)
    np.arcsin(scale, out=scale)
    scale *= 2.0 * fps
    np.maximum(sin_half, _AXIS_EPS, out=sin_half)
    scale /= sin_half
    np.multiply(vx, scale, out=out[..., 0])
    np.multiply(vy, scale, out=out[..., 1])
    np.multiply(vz, scale, out=out[..., 2])


def _all_pair_rates(rotations: np.ndarray, fps: float, scratch: _Scratch) -> np.ndarray:
    """(R - 1, B * 3) the rates of the consecutive pairs of rotations (R, B, 4), in blocks."""
    rows, bodies = rotations.shape[0], rotations.shape[1]
    pairs = scratch.array("pairs", (max(rows - 1, 0), bodies, 3))
    for start in range(0, pairs.shape[0], _VELOCITY_CHUNK_FRAMES):
        stop = min(start + _VELOCITY_CHUNK_FRAMES, pairs.shape[0])
        comps = scratch.array("comps", (4, stop + 1 - start, bodies))
        np.copyto(comps, np.moveaxis(rotations[start : stop + 1], -1, 0))
        _pair_rates(comps, fps, pairs[start:stop], scratch.array("pair_work", (5, stop - start, bodies)))
    return pairs.reshape(pairs.shape[0], bodies * 3)


def _angular_fill(pairs: np.ndarray, starts: Sequence[int]) -> RawFill:
    """fill(i, rows): motion i's angular rates, its rotations from row ``starts[i]`` of the pair
    rates: frame f uses the pair (d, d + 1), d = min(f, T - 2); zero for a single frame."""

    def fill(i: int, rows: np.ndarray) -> None:
        frames, first = rows.shape[0], starts[i]
        if frames >= 2:
            rows[: frames - 1] = pairs[first : first + frames - 1]
            rows[frames - 1] = pairs[first + frames - 2]
        elif frames == 1:
            rows[0] = 0.0

    return fill


def _check_method(method: str) -> None:
    if method not in VELOCITY_METHODS:
        raise KinematicsError(f"unknown velocity method {method!r}; use one of {VELOCITY_METHODS}")


def _rows(values: np.ndarray) -> np.ndarray:
    """``values`` (T, ...) as a C-contiguous float64 (T, W) array (a view when it already is one)."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    return values.reshape(values.shape[0], _width(values.shape))


def _width(shape: tuple[int, ...]) -> int:
    """Values per frame of an array of ``shape`` (T, ...)."""
    return math.prod(shape[1:])


def _linear_many(
    arrays: Sequence[np.ndarray], weights: np.ndarray | None, fps: float, out: np.ndarray, scratch: _Scratch
) -> None:
    """out (sum T_i, W) <- the linear rates of each (T_i, W) array, smoothed by ``weights``."""
    _filter_each([a.shape[0] for a in arrays], lambda i, rows: _linear_rates(arrays[i], fps, rows), weights, out, scratch)


def gaussian_smooth(values: np.ndarray, sigma: float = FILTER_SIGMA) -> np.ndarray:
    """Smooth along axis 0 (frames) with a Gaussian, frame indexes clamped at the ends.

    Radius int(4 sigma + 0.5), weights exp(-x^2 / (2 sigma^2)) normalized: the stack's filter
    loop, and (to rounding) ``scipy.ndimage.gaussian_filter1d(values, sigma, axis=0,
    mode="nearest", truncate=4.0)``.
    """
    values = np.asarray(values, dtype=np.float64)
    rows = _rows(values)
    weights = _KERNEL if sigma == FILTER_SIGMA else gaussian_kernel(sigma)
    out = np.empty(values.shape)

    def fill(_: int, target: np.ndarray) -> None:
        target[...] = rows

    _filter_each([rows.shape[0]], fill, weights, out.reshape(rows.shape), _Scratch())
    return out


def finite_difference(values: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Per-frame rate of change along axis 0, the stack's way (units of values per second).

    Frame f uses ``(x[f1] - x[f0]) * fps / max(1, f1 - f0)`` with f0 = max(f-1, 0) and
    f1 = min(f+1, T-1): central differences inside, one-frame differences at the ends.
    """
    return _differentiate(values, "central", fps)


def _differentiate(values: np.ndarray, method: VelocityMethod, fps: float) -> np.ndarray:
    """Per-frame rates of ``values`` along axis 0: differences, then the Gaussian if filtered."""
    _check_method(method)
    values = np.asarray(values, dtype=np.float64)
    rows = _rows(values)
    out = np.empty(values.shape)
    _linear_many([rows], _KERNEL if method == "filtered" else None, fps, out.reshape(rows.shape), _Scratch())
    return out


def linear_velocity(
    body_pos: np.ndarray, method: VelocityMethod = "filtered", fps: float = FPS
) -> np.ndarray:
    """(T, B, 3) world linear velocities (m/s) from (T, B, 3) world positions (m).

    Central differences inside, one-frame differences at the ends (`finite_difference`), then
    for ``method="filtered"`` the stack's Gaussian (sigma 2 frames, radius 8, ends clamped).
    """
    return _differentiate(body_pos, method, fps)


def angular_velocity(
    body_quat: np.ndarray, method: VelocityMethod = "filtered", fps: float = FPS
) -> np.ndarray:
    """(T, B, 3) world angular velocities (rad/s) from (T, B, 4) world orientations (w, x, y, z).

    Frame f uses ``dq = q[f1] * conj(q[f1 - 1])``, f1 = min(f+1, T-1) (so frames 0 and 1 share
    the first difference), converted as the stack's ``quat_to_angle_axis`` does:
    angle = 2 asin(|v|), axis = v / max(|v|, 1e-9) for dq = (w, v), without a sign check on w;
    ``ang = axis * angle * fps``. Consecutive quaternions are therefore expected to be
    sign-continuous (FK output of a sign-continuous root is). ``method="filtered"`` then applies
    the stack's Gaussian.
    """
    _check_method(method)
    body_quat = np.ascontiguousarray(body_quat, dtype=np.float64)
    frames = body_quat.shape[0]
    out = np.empty(body_quat.shape[:-1] + (3,))
    scratch = _Scratch()
    rotations = body_quat.reshape(frames, _width(body_quat.shape[:-1]), 4)
    pairs = _all_pair_rates(rotations, fps, scratch)
    weights = _KERNEL if method == "filtered" else None
    _filter_each([frames], _angular_fill(pairs, [0]), weights, out.reshape(frames, _width(out.shape)), scratch)
    return out


def body_velocities(
    body_pos: np.ndarray,
    body_quat: np.ndarray,
    method: VelocityMethod = "filtered",
    fps: float = FPS,
) -> tuple[np.ndarray, np.ndarray]:
    """World linear (m/s) and angular (rad/s) velocities, (T, B, 3) each, the stack's method.

    ``method="filtered"`` is what the stack's ``ComputeGlobalVelocities`` produces (differences,
    then a Gaussian of sigma 2 frames); ``"central"`` skips the Gaussian. ``body_pos`` (T, B, 3)
    and ``body_quat`` (T, B', 4) are world poses; the two body counts may differ. ``fps`` is the
    frame rate (the stack assumes 50).
    """
    return linear_velocity(body_pos, method, fps), angular_velocity(body_quat, method, fps)


def body_velocities_many(
    motions: Sequence[tuple[np.ndarray, np.ndarray]],
    method: VelocityMethod = "filtered",
    fps: float = FPS,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """`body_velocities` of many motions ``(body_pos (T, B, 3), body_quat (T, B', 4))`` at once.

    The same arithmetic as `body_velocities` on each motion (equal bit for bit); the quaternion
    pair rates of the motions of one shape are computed together, in packs of about
    ``_VELOCITY_PACK_ROWS`` frames, so many short motions cost little per-motion overhead.
    Returns ``(lin, ang)`` per motion, views into one array per pack.
    """
    _check_method(method)
    groups: dict[tuple[int, int], list[int]] = {}
    for index, (pos, rot) in enumerate(motions):
        pos_shape, rot_shape = np.shape(pos), np.shape(rot)
        if len(pos_shape) != 3 or pos_shape[2] != 3 or len(rot_shape) != 3 or rot_shape[2] != 4:
            raise KinematicsError(
                f"motion {index}: body_pos must be (T, B, 3) and body_quat (T, B', 4), got {pos_shape} and {rot_shape}"
            )
        if pos_shape[0] != rot_shape[0]:
            raise KinematicsError(f"motion {index}: body_pos has {pos_shape[0]} frames, body_quat {rot_shape[0]}")
        groups.setdefault((pos_shape[1], rot_shape[1]), []).append(index)
    results: list[tuple[np.ndarray, np.ndarray]] = [None] * len(motions)  # type: ignore[list-item]
    weights = _KERNEL if method == "filtered" else None
    scratch = _Scratch()
    for (bodies, quat_bodies), indexes in groups.items():
        packs: list[list[int]] = [[]]
        rows = 0
        for i in indexes:  # packs of about _VELOCITY_PACK_ROWS frames: their arrays stay in cache
            frames = int(np.shape(motions[i][0])[0])
            if packs[-1] and rows + frames > _VELOCITY_PACK_ROWS:
                packs.append([])
                rows = 0
            packs[-1].append(i)
            rows += frames
        for pack in packs:
            counts = [int(np.shape(motions[i][0])[0]) for i in pack]
            total = sum(counts)
            lin_out, ang_out = np.empty((total, bodies, 3)), np.empty((total, quat_bodies, 3))
            _linear_many([_rows(motions[i][0]) for i in pack], weights, fps, lin_out.reshape(total, bodies * 3), scratch)
            rotations = scratch.array("rotations", (total, quat_bodies, 4))
            np.concatenate([np.asarray(motions[i][1], dtype=np.float64) for i in pack], out=rotations)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).tolist()
            pairs = _all_pair_rates(rotations, fps, scratch)  # pairs across two motions are unused
            _filter_each(counts, _angular_fill(pairs, starts), weights, ang_out.reshape(total, quat_bodies * 3), scratch)
            bounds = np.cumsum(counts)[:-1]
            for i, pair in zip(pack, zip(np.split(lin_out, bounds), np.split(ang_out, bounds), strict=True), strict=True):
                results[i] = pair
    return results


def joint_velocities(
    joint_pos: np.ndarray, method: VelocityMethod = "filtered", fps: float = FPS
) -> np.ndarray:
    """(T, J) joint velocities (rad/s) from (T, J) joint angles (rad), as `linear_velocity`."""
    return _differentiate(joint_pos, method, fps)


# ---- resampling --------------------------------------------------------------------------------
def resample_times(frames: int, source_fps: float, target_fps: float = FPS) -> np.ndarray:
    """Output sample times (s): 0, 1/target, ... up to the last input time (frames - 1) / source."""
    if frames <= 0:
        return np.zeros(0)
    last = (frames - 1) / source_fps
    count = check_frames(np.floor(last * target_fps + 1e-9) + 1, f"resampling {frames} frames at {source_fps:g} Hz to {target_fps:g} Hz")
    return np.arange(count) / target_fps


def _interp_linear(values: np.ndarray, index0: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    a = alpha.reshape((-1,) + (1,) * (values.ndim - 1))
    return values[index0] * (1.0 - a) + values[index0 + 1] * a


def _interp_quat(values: np.ndarray, index0: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    continuous = quat.make_continuous(values, axis=0)
    a = alpha.reshape((-1,) + (1,) * (values.ndim - 2))
    a = np.broadcast_to(a, continuous[index0].shape[:-1])
    return quat.slerp(continuous[index0], continuous[index0 + 1], a)


def resample(
    motion: Motion, target_fps: float = FPS, velocities: VelocityMethod = "filtered"
) -> Motion:
    """The motion sampled at ``target_fps`` (Hz), at t = 0, 1/target, ... up to its last frame time.

    Positions, joint angles and SMPL joints interpolate linearly; body quaternions by slerp
    (after making them sign-continuous); SMPL poses (axis-angle) by slerp of their quaternions.
    Then ``joint_vel`` is recomputed from ``joint_pos``, ``body_lin_vel`` from ``body_pos`` and
    ``body_ang_vel`` from ``body_quat`` (``velocities`` method); a velocity array that cannot be
    recomputed (no source, or body counts differ) is interpolated linearly.
    """
    _check_method(velocities)
    if target_fps <= 0 or motion.fps <= 0:
        raise KinematicsError(f"frame rates must be positive (source {motion.fps}, target {target_fps})")
    frames = motion.frames
    counts = {name: a.shape[0] for name, a in motion.arrays().items()}
    if len(set(counts.values())) > 1:
        raise KinematicsError(f"motion {motion.name!r}: arrays disagree on the frame count {counts}")
    times = resample_times(frames, motion.fps, target_fps)
    if frames == 0:
        return motion.copy(fps=float(target_fps))
    if frames == 1:
        index0 = np.zeros(len(times), dtype=np.intp)
        alpha = np.zeros(len(times))
    else:
        position = times * motion.fps
        index0 = np.clip(np.floor(position + 1e-9).astype(np.intp), 0, frames - 2)
        alpha = np.clip(position - index0, 0.0, 1.0)

    def lin(values: np.ndarray | None) -> np.ndarray | None:
        if values is None:
            return None
        if frames == 1:
            return values[index0].copy()
        return _interp_linear(values, index0, alpha)

    def rot(values: np.ndarray | None) -> np.ndarray | None:
        if values is None:
            return None
        if frames == 1:
            return values[index0].copy()
        return _interp_quat(values, index0, alpha)

    smpl_pose = None
    if motion.smpl_pose is not None:
        smpl_quat = rot(quat.from_rotvec(motion.smpl_pose))
        smpl_pose = quat.to_rotvec(smpl_quat)

    joint_pos = lin(motion.joint_pos)
    body_pos = lin(motion.body_pos)
    body_quat = rot(motion.body_quat)

    if joint_pos is not None:
        joint_vel = joint_velocities(joint_pos, velocities, target_fps)
    else:
        joint_vel = lin(motion.joint_vel)
    if body_pos is not None:
        body_lin_vel = linear_velocity(body_pos, velocities, target_fps)
    else:
        body_lin_vel = lin(motion.body_lin_vel)
    # body_ang_vel has one column group per body_pos group (the reader's rule)
    vel_bodies = motion.num_bodies if body_pos is not None else motion.num_body_quats
    if body_quat is not None and body_quat.shape[1] == vel_bodies:
        body_ang_vel = angular_velocity(body_quat, velocities, target_fps)
    else:
        body_ang_vel = lin(motion.body_ang_vel)

    info = dict(motion.info)
    info["resampled"] = f"{motion.fps:g} Hz -> {target_fps:g} Hz ({frames} -> {len(times)} frames)"
    return Motion(
        name=motion.name,
        fps=float(target_fps),
        joint_pos=joint_pos,
        joint_vel=joint_vel,
        body_pos=body_pos,
        body_quat=body_quat,
        body_lin_vel=body_lin_vel,
        body_ang_vel=body_ang_vel,
        smpl_joint=lin(motion.smpl_joint),
        smpl_pose=smpl_pose,
        body_indexes=None if motion.body_indexes is None else list(motion.body_indexes),
        info=info,
    )


# ---- whole motions -----------------------------------------------------------------------------
def _check_body_set(bodies: list[int], num_bodies: int) -> list[int]:
    bodies = _check_bodies(bodies, num_bodies)
    if not bodies:
        raise KinematicsError("the body set is empty")
    if len(set(bodies)) != len(bodies):
        raise KinematicsError(f"the body set {bodies} has duplicate indexes")
    if bodies[0] != 0:
        raise KinematicsError(
            f"the body set {bodies} must start with 0 (the root): column group 0 holds the root pose"
        )
    return bodies


def recompute_bodies(
    motion: Motion,
    bodies: list[int] | None = None,
    velocities: Literal["filtered", "central", "keep"] = "filtered",
    tree: KinematicTree | None = None,
) -> Motion:
    """A copy of ``motion`` whose body poses come from FK of its joints and root pose.

    Keeps ``joint_pos`` and the root pose (column group 0 of ``body_pos`` / ``body_quat``);
    ``body_pos`` / ``body_quat`` get one column group per body of ``bodies`` (IsaacLab indexes,
    starting with 0; default ``motion.body_indexes``, else the 14 tracking bodies) and
    ``body_indexes`` is set to ``bodies``.

    ``velocities``: ``"filtered"`` (the stack's) or ``"central"`` recompute ``body_lin_vel`` /
    ``body_ang_vel`` from the new poses at ``motion.fps``; ``joint_vel`` is kept, or computed
    from ``joint_pos`` the same way when absent. ``"keep"`` leaves every velocity array as it is
    (only allowed when their body count equals the new one).

    Raises `KinematicsError` for a motion without 29 joint angles or without a root pose, or an
    unknown / duplicate body index.
    """
    tree = default_tree() if tree is None else tree
    if velocities not in (*VELOCITY_METHODS, "keep"):
        raise KinematicsError(
            f"unknown velocities option {velocities!r}; use 'filtered', 'central' or 'keep'"
        )
    num_joints = tree.num_bodies - 1
    if motion.joint_pos is None:
        raise KinematicsError(f"motion {motion.name!r} has no joint_pos: FK needs the joint angles")
    if motion.joint_pos.ndim != 2 or motion.joint_pos.shape[1] != num_joints:
        raise KinematicsError(
            f"motion {motion.name!r} has {motion.num_joints} joints; FK needs {num_joints} (IsaacLab order)"
        )
    root_pos, root_quat = motion.root_pos, motion.root_quat
    if root_pos is None or root_quat is None:
        pairs = (("body_pos", root_pos), ("body_quat", root_quat))
        missing = " and ".join(name for name, array in pairs if array is None)
        raise KinematicsError(f"motion {motion.name!r} has no root pose ({missing} missing)")
    if motion.body_indexes is not None and motion.body_indexes and motion.body_indexes[0] != 0:
        raise KinematicsError(
            f"motion {motion.name!r}: body_indexes start with {motion.body_indexes[0]}, "
            "so column group 0 is not the root"
        )
    if bodies is None:
        bodies = list(motion.body_indexes) if motion.body_indexes else list(g1.TRACKING_BODIES)
    bodies = _check_body_set(list(bodies), tree.num_bodies)

    body_pos, body_quat = forward_kinematics(root_pos, root_quat, motion.joint_pos, bodies, tree)
    changes: dict = {"body_pos": body_pos, "body_quat": body_quat, "body_indexes": list(bodies)}
    if velocities == "keep":
        for name in ("body_lin_vel", "body_ang_vel"):
            kept = getattr(motion, name)
            if kept is not None and kept.shape[1] != len(bodies):
                raise KinematicsError(
                    f"cannot keep {name}: it has {kept.shape[1]} bodies, the new set has {len(bodies)}"
                )
    else:
        lin, ang = body_velocities(body_pos, body_quat, velocities, motion.fps)
        changes["body_lin_vel"] = lin
        changes["body_ang_vel"] = ang
        if motion.joint_vel is None:
            changes["joint_vel"] = joint_velocities(motion.joint_pos, velocities, motion.fps)
    info = dict(motion.info)
    info["fk"] = f"bodies {list(bodies)} from joint_pos and the root pose; velocities: {velocities}"
    changes["info"] = info
    return motion.copy(**changes)


def motion_from_root_and_joints(
    name: str,
    root_pos: np.ndarray,
    root_quat: np.ndarray,
    joint_pos_isaaclab: np.ndarray,
    fps: float = FPS,
    bodies: list[int] | None = None,
    velocities: VelocityMethod = "filtered",
    tree: KinematicTree | None = None,
) -> Motion:
    """A complete robot `Motion` (joints, bodies, velocities) from a root trajectory and joints.

    Args:
        name: motion name.
        root_pos: (T, 3) pelvis position, world frame (m).
        root_quat: (T, 4) pelvis orientation (w, x, y, z), world frame.
        joint_pos_isaaclab: (T, 29) joint angles (rad), IsaacLab order.
        fps: frame rate of the inputs (Hz); velocities use it. The format is 50 Hz.
        bodies: IsaacLab bodies to store, starting with 0 (default: the 14 tracking bodies).
        velocities: ``"filtered"`` (the stack's) or ``"central"``.
        tree: kinematic tree (default: the bundled SONIC G1 model's).

    Its ``info`` (provenance for ``info.txt``) is empty: the caller sets it.
    """
    _check_method(velocities)
    tree = default_tree() if tree is None else tree
    bodies = list(g1.TRACKING_BODIES if bodies is None else bodies)
    bodies = _check_body_set(bodies, tree.num_bodies)
    joint_pos_isaaclab = np.asarray(joint_pos_isaaclab, dtype=np.float64)
    body_pos, body_quat = forward_kinematics(root_pos, root_quat, joint_pos_isaaclab, bodies, tree)
    lin, ang = body_velocities(body_pos, body_quat, velocities, fps)
    return Motion(
        name=name,
        fps=float(fps),
        joint_pos=joint_pos_isaaclab.copy(),
        joint_vel=joint_velocities(joint_pos_isaaclab, velocities, fps),
        body_pos=body_pos,
        body_quat=body_quat,
        body_lin_vel=lin,
        body_ang_vel=ang,
        body_indexes=list(bodies),
    )
