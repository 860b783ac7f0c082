"""Scalar (one-quaternion) math on plain float tuples, for the per-tick hot path.

The array functions of `motionref.quat` cost several microseconds each on a single (4,)
quaternion (they build stacked arrays); the playback loop does a handful of single-quaternion
products every tick, so it uses these float versions instead. Same conventions as
`motionref.quat`: (w, x, y, z), Hamilton product, heading = atan2(y, x) of the rotated +X axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Quat = tuple[float, float, float, float]
"""A quaternion (w, x, y, z) as plain floats."""

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


def as_quat(q: Sequence[float] | np.ndarray) -> Quat:
    """Four floats from any 4-sequence; raises ValueError on a wrong length or a non-finite value."""
    values = tuple(float(v) for v in np.asarray(q, dtype=np.float64).reshape(-1))
    if len(values) != 4:
        raise ValueError(f"a quaternion needs 4 values (w, x, y, z), got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"quaternion has a non-finite value: {values}")
    return values  # type: ignore[return-value]


def mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product a * b (apply b, then a)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def conj(q: Quat) -> Quat:
    """Conjugate (the inverse of a unit quaternion)."""
    return (q[0], -q[1], -q[2], -q[3])


def heading(q: Quat) -> float:
    """Heading (rad) of q: atan2(y, x) of q rotating (1, 0, 0)."""
    w, x, y, z = q
    # the rotated +X axis, scaled by |q|^2 (so the angle does not depend on the norm of q);
    # for a unit q this is motionref.quat.rotate(q, (1, 0, 0))
    fwd_x = w * w + x * x - y * y - z * z
    fwd_y = 2.0 * (w * z + x * y)
    return math.atan2(fwd_y, fwd_x)


def normalize(q: Quat) -> Quat:
    """q / |q| (a zero quaternion stays zero)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if n == 0.0:
        return q
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def z_quat(angle: float) -> Quat:
    """Rotation about +Z by ``angle`` (rad)."""
    half = 0.5 * angle
    return (math.cos(half), 0.0, 0.0, math.sin(half))


def heading_quat(q: Quat) -> Quat:
    """Rotation about +Z by the heading of q."""
    return z_quat(heading(q))


def inverse_heading_quat(q: Quat) -> Quat:
    """Rotation about +Z by minus the heading of q."""
    return z_quat(-heading(q))


def rotate(q: Quat, v: Sequence[float]) -> tuple[float, float, float]:
    """Rotate the 3-vector v by the unit quaternion q."""
    w, x, y, z = q
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    # t = 2 * cross(u, v); v' = v + w t + cross(u, t)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def to_matrix(q: Quat) -> np.ndarray:
    """(3, 3) rotation matrix of the unit quaternion q (same formula as `motionref.quat.to_matrix`)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
