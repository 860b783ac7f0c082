"""G1 forward kinematics, body and joint velocities, resampling, as the deployment stack does them.

Frames and units: world frame Z up, m, rad, s; quaternions (w, x, y, z); joint angles in IsaacLab
order; bodies by IsaacLab body index (0 = pelvis). Everything is vectorized over frames.

- `forward_kinematics`: world poses of bodies from the root pose and joint angles, the stack's
  recursion ``pos = parent_pos + rotate(parent_rot, offset)``,
  ``rot = parent_rot * rest_rot * axis_angle(axis, angle)`` (equal to MuJoCo's ``mj_kinematics``).
- `body_velocities`, `joint_velocities`: the stack's ``ComputeGlobalVelocities``: one-frame
  differences at the edges and central differences inside (lin), one-frame quaternion
  differences (ang), then a Gaussian of sigma 2 frames (radius 8, edges clamped).
- `resample`: a motion to another frame rate (linear / slerp), velocities recomputed.
- `recompute_bodies`, `motion_from_root_and_joints`: whole-`Motion` helpers (FK + velocities).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from motionref import quat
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

_CHUNK_FRAMES = 4096
"""Frames per FK block (keeps the working set in cache)."""


class KinematicsError(ValueError):
    """A motion or an argument cannot be used for kinematics (missing joints / root, bad body)."""


# ---- forward kinematics ------------------------------------------------------------------------
def _right_mul_matrix(a: np.ndarray) -> np.ndarray:
    """(4, 4) M with ``quat.mul(p, a) == p @ M`` for every quaternion p."""
    return np.stack([quat.mul(e, a) for e in np.eye(4)])


_QUAD_I = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 3])
_QUAD_J = np.array([0, 1, 2, 3, 1, 2, 3, 2, 3, 3])
"""The 10 quadratic monomials q_i q_j (i <= j) of a quaternion: ww wx wy wz xx xy xz yy yz zz."""


def _stack_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The stack's ``quat_rotate``: ``v (2w^2 - 1) + 2w (u x v) + 2u (u . v)`` (q not normalized)."""
    w = q[..., :1]
    u = q[..., 1:]
    return (
        v * (2.0 * w * w - 1.0)
        + np.cross(u, v) * w * 2.0
        + u * np.sum(u * v, axis=-1, keepdims=True) * 2.0
    )


def _rotation_coefficients(offset: np.ndarray) -> np.ndarray:
    """(10, 3) K with ``_stack_rotate(q, t) == -t + monomials(q) @ K`` for the fixed vector t."""
    const = _stack_rotate(np.zeros(4), offset)
    coeff = np.zeros((10, 3))
    eye = np.eye(4)
    square = {i: _stack_rotate(eye[i], offset) - const for i in range(4)}
    for row, (i, j) in enumerate(zip(_QUAD_I, _QUAD_J, strict=True)):
        if i == j:
            coeff[row] = square[i]
        else:
            coeff[row] = _stack_rotate(eye[i] + eye[j], offset) - const - square[i] - square[j]
    return coeff


@dataclass(frozen=True)
class _ParentStep:
    """Children of one parent body, computed together from the parent's world pose."""

    parent: int
    children: np.ndarray  # (k,) body indexes
    joint_columns: np.ndarray  # (k,) IsaacLab joint columns
    quat_matrix: np.ndarray  # (4, 8k): parent quat -> [parent*rest, parent*rest*(0,axis)] per child
    pos_matrix: np.ndarray  # (10, 3k): parent monomials -> rotate(parent, offset) + offset
    offsets: np.ndarray  # (3k,) the children's offsets, flattened


@lru_cache(maxsize=8)
def _fk_plan(tree: KinematicTree, needed: tuple[int, ...]) -> tuple[_ParentStep, ...]:
    """Steps (parents in topological order) computing every body in ``needed`` and its ancestors."""
    required = np.zeros(tree.num_bodies, dtype=bool)
    for b in needed:
        while b >= 0 and not required[b]:
            required[b] = True
            b = int(tree.parent[b])
    steps = []
    for p in tree.topological_order():
        children = [c for c in range(tree.num_bodies) if tree.parent[c] == p and required[c]]
        if not children:
            continue
        blocks_q, blocks_p = [], []
        for c in children:
            rest = tree.rest_quat[c]
            blocks_q.append(_right_mul_matrix(rest))
            blocks_q.append(_right_mul_matrix(quat.mul(rest, np.r_[0.0, tree.joint_axis[c]])))
            blocks_p.append(_rotation_coefficients(tree.offset_pos[c]))
        steps.append(
            _ParentStep(
                parent=p,
                children=np.array(children, dtype=np.intp),
                joint_columns=tree.joint_index_isaaclab[children],
                quat_matrix=np.concatenate(blocks_q, axis=1),
                pos_matrix=np.concatenate(blocks_p, axis=1),
                offsets=tree.offset_pos[children].reshape(-1),
            )
        )
    return tuple(steps)


def _check_bodies(bodies: list[int] | np.ndarray, num_bodies: int) -> list[int]:
    out = []
    for b in bodies:
        if isinstance(b, bool) or not isinstance(b, (int, np.integer)):
            raise KinematicsError(f"body index {b!r} is not an integer")
        if not 0 <= int(b) < num_bodies:
            raise KinematicsError(f"unknown body index {b}: IsaacLab body indexes are 0..{num_bodies - 1}")
        out.append(int(b))
    return out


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
    bodies = list(range(tree.num_bodies)) if bodies is None else _check_bodies(bodies, tree.num_bodies)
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

    steps = _fk_plan(tree, tuple(sorted(set(bodies))))
    out_pos = np.empty((frames, len(bodies), 3))
    out_quat = np.empty((frames, len(bodies), 4))
    for start in range(0, frames, _CHUNK_FRAMES):
        stop = min(start + _CHUNK_FRAMES, frames)
        half = 0.5 * joint_pos_isaaclab[start:stop]
        cos_half = np.cos(half)
        sin_half = np.sin(half)
        world_pos: dict[int, np.ndarray] = {0: root_pos[start:stop]}
        world_quat: dict[int, np.ndarray] = {0: root_quat[start:stop]}
        n = stop - start
        for step in steps:
            q_parent = world_quat[step.parent]
            k = len(step.children)
            # quaternions: parent * rest * (cos, sin * axis) = cos * (parent*rest) + sin * (parent*rest*axis)
            products = (q_parent @ step.quat_matrix).reshape(n, k, 2, 4)
            q_children = products[:, :, 0, :] * cos_half[:, step.joint_columns, None]
            q_children += products[:, :, 1, :] * sin_half[:, step.joint_columns, None]
            # positions: parent_pos + rotate(parent_quat, offset), rotate quadratic in the quaternion
            monomials = q_parent[:, _QUAD_I] * q_parent[:, _QUAD_J]
            p_children = monomials @ step.pos_matrix
            p_children -= step.offsets
            p_children = p_children.reshape(n, k, 3)
            p_children += world_pos[step.parent][:, None, :]
            for j, c in enumerate(step.children):
                world_quat[int(c)] = q_children[:, j]
                world_pos[int(c)] = p_children[:, j]
        for column, b in enumerate(bodies):
            out_pos[start:stop, column] = world_pos[b]
            out_quat[start:stop, column] = world_quat[b]
    return out_pos, out_quat


# ---- velocities --------------------------------------------------------------------------------
def gaussian_kernel(sigma: float = FILTER_SIGMA) -> np.ndarray:
    """Normalized Gaussian weights at offsets -r..r, r = int(4 sigma + 0.5) (sigma in frames)."""
    radius = int(4.0 * sigma + 0.5)
    offsets = np.arange(-radius, radius + 1, dtype=np.float64)
    weights = np.exp(-0.5 / (sigma * sigma) * offsets * offsets)
    return weights / weights.sum()


def gaussian_smooth(values: np.ndarray, sigma: float = FILTER_SIGMA) -> np.ndarray:
    """Smooth along axis 0 (frames) with a Gaussian, edges by index clamping.

    Equal (to rounding) to ``scipy.ndimage.gaussian_filter1d(values, sigma, axis=0,
    mode="nearest", truncate=4.0)`` and to the stack's filter loop.
    """
    values = np.asarray(values, dtype=np.float64)
    frames = values.shape[0]
    if frames == 0:
        return values.copy()
    weights = gaussian_kernel(sigma)
    radius = (len(weights) - 1) // 2
    flat = values.reshape(frames, -1)
    index = np.clip(np.arange(-radius, frames + radius), 0, frames - 1)
    padded = flat[index]
    out = padded[radius : radius + frames] * weights[radius]
    pair = np.empty_like(out)
    for k in range(1, radius + 1):
        np.add(padded[radius + k : radius + k + frames], padded[radius - k : radius - k + frames], out=pair)
        pair *= weights[radius + k]
        out += pair
    return out.reshape(values.shape)


def _check_method(method: str) -> None:
    if method not in VELOCITY_METHODS:
        raise KinematicsError(f"unknown velocity method {method!r}; use one of {VELOCITY_METHODS}")


def finite_difference(values: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Per-frame rate of change along axis 0, the stack's way (units of values per second).

    Frame f uses ``(x[f1] - x[f0]) * fps / max(1, f1 - f0)`` with f0 = max(f-1, 0) and
    f1 = min(f+1, T-1): central differences inside, one-frame differences at the ends.
    """
    values = np.asarray(values, dtype=np.float64)
    frames = values.shape[0]
    out = np.zeros_like(values)
    if frames < 2:
        return out
    out[1:-1] = (values[2:] - values[:-2]) * fps / 2
    out[0] = (values[1] - values[0]) * fps
    out[-1] = (values[-1] - values[-2]) * fps
    return out


def linear_velocity(
    body_pos: np.ndarray, method: VelocityMethod = "filtered", fps: float = FPS
) -> np.ndarray:
    """(T, B, 3) world linear velocities (m/s) from (T, B, 3) world positions (m)."""
    _check_method(method)
    lin = finite_difference(body_pos, fps)
    return gaussian_smooth(lin) if method == "filtered" else lin


def angular_velocity(
    body_quat: np.ndarray, method: VelocityMethod = "filtered", fps: float = FPS
) -> np.ndarray:
    """(T, B, 3) world angular velocities (rad/s) from (T, B, 4) world orientations (w, x, y, z).

    Frame f uses ``dq = q[f1] * conj(q[f1 - 1])``, f1 = min(f+1, T-1) (so frames 0 and 1 share
    the first difference), converted as the stack's ``quat_to_angle_axis`` does:
    angle = 2 asin(|v|), axis = v / max(|v|, 1e-9) for dq = (w, v), without a sign check on w;
    ``ang = axis * angle * fps``. Consecutive quaternions are therefore expected to be
    sign-continuous (FK output of a sign-continuous root is).
    """
    _check_method(method)
    body_quat = np.asarray(body_quat, dtype=np.float64)
    frames = body_quat.shape[0]
    ang = np.zeros(body_quat.shape[:-1] + (3,))
    if frames >= 2:
        q1 = body_quat[1:]
        q0 = body_quat[:-1]
        # vector part of q1 * conj(q0)
        w1, v1 = q1[..., :1], q1[..., 1:]
        w0, v0 = q0[..., :1], q0[..., 1:]
        vec = w0 * v1 - w1 * v0 - np.cross(v1, v0)
        sin_half = np.sqrt(np.sum(vec * vec, axis=-1, keepdims=True))
        angle = 2.0 * np.arcsin(np.minimum(sin_half, 1.0))
        diff = vec / np.maximum(sin_half, _AXIS_EPS) * angle * fps
        ang[:-1] = diff
        ang[-1] = diff[-1]
    return gaussian_smooth(ang) if method == "filtered" else ang


def body_velocities(
    body_pos: np.ndarray,
    body_quat: np.ndarray,
    method: VelocityMethod = "filtered",
    fps: float = FPS,
) -> tuple[np.ndarray, np.ndarray]:
    """World linear (m/s) and angular (rad/s) velocities, (T, B, 3) each, the stack's method.

    ``method="filtered"`` is what the stack's ``ComputeGlobalVelocities`` produces (differences,
    then a Gaussian of sigma 2 frames); ``"central"`` skips the Gaussian. ``body_pos`` (T, B, 3)
    and ``body_quat`` (T, B', 4) are world poses; the two body counts may differ.
    """
    return linear_velocity(body_pos, method, fps), angular_velocity(body_quat, method, fps)


def joint_velocities(
    joint_pos: np.ndarray, method: VelocityMethod = "filtered", fps: float = FPS
) -> np.ndarray:
    """(T, J) joint velocities (rad/s) from (T, J) joint angles (rad), like linear velocities."""
    _check_method(method)
    vel = finite_difference(joint_pos, fps)
    return gaussian_smooth(vel) if method == "filtered" else vel


# ---- resampling --------------------------------------------------------------------------------
def resample_times(frames: int, source_fps: float, target_fps: float = FPS) -> np.ndarray:
    """Output sample times (s): 0, 1/target, ... up to the last input time (frames - 1) / source."""
    if frames <= 0:
        return np.zeros(0)
    last = (frames - 1) / source_fps
    count = int(np.floor(last * target_fps + 1e-9)) + 1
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
    body_lin_vel = (
        linear_velocity(body_pos, velocities, target_fps) if body_pos is not None else lin(motion.body_lin_vel)
    )
    num_vel_bodies = motion.body_ang_vel.shape[1] if motion.body_ang_vel is not None else motion.num_bodies
    if body_quat is not None and body_quat.shape[1] == num_vel_bodies:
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
        missing = " and ".join(n for n, a in (("body_pos", root_pos), ("body_quat", root_quat)) if a is None)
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
    info: dict | None = None,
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
        info: provenance for ``info.txt``.
    """
    _check_method(velocities)
    tree = default_tree() if tree is None else tree
    bodies = _check_body_set(list(g1.TRACKING_BODIES if bodies is None else bodies), tree.num_bodies)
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
        info=dict(info or {}),
    )
