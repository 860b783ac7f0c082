"""`Motion`: one reference motion clip, the one data type of motionref.

Arrays follow the motion folder format (see the format page):

- ``joint_pos``, ``joint_vel``: (T, J) float64, IsaacLab joint order, rad and rad/s.
- ``body_pos``, ``body_lin_vel``, ``body_ang_vel``: (T, B, 3) float64, world frame, m, m/s, rad/s.
- ``body_quat``: (T, Bq, 4) float64, world frame, (w, x, y, z). Bq may differ from B.
- ``smpl_joint``: (T, S, 3), ``smpl_pose``: (T, P, 3) (axis-angle).
- ``body_indexes``: the IsaacLab body index of each body column group (``metadata.txt``).

Any array may be ``None`` (the file is absent). Column group 0 of the body arrays is the root
(pelvis) when present.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

FPS = 50.0
"""The format's frame rate (Hz). Every motion folder is played at 50 Hz."""

ARRAY_FIELDS = (
    "joint_pos",
    "joint_vel",
    "body_pos",
    "body_quat",
    "body_lin_vel",
    "body_ang_vel",
    "smpl_joint",
    "smpl_pose",
)
"""The array attributes of `Motion`, in the order of the format page."""


@dataclass
class Motion:
    """A reference motion: named arrays at ``fps`` frames per second (50 in the format)."""

    name: str
    fps: float = FPS
    joint_pos: np.ndarray | None = None
    joint_vel: np.ndarray | None = None
    body_pos: np.ndarray | None = None
    body_quat: np.ndarray | None = None
    body_lin_vel: np.ndarray | None = None
    body_ang_vel: np.ndarray | None = None
    smpl_joint: np.ndarray | None = None
    smpl_pose: np.ndarray | None = None
    body_indexes: list[int] | None = None
    info: dict[str, Any] = field(default_factory=dict)
    """Free-form provenance (source file, edits); written to ``info.txt``, never read back."""

    def __post_init__(self) -> None:
        for name in ARRAY_FIELDS:
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, np.asarray(value, dtype=np.float64))
        if self.body_indexes is not None:
            self.body_indexes = [int(i) for i in self.body_indexes]

    # ---- shapes -------------------------------------------------------------------------------
    @property
    def frames(self) -> int:
        """Number of frames T (0 for a motion without arrays)."""
        for name in ARRAY_FIELDS:
            value = getattr(self, name)
            if value is not None:
                return int(value.shape[0])
        return 0

    @property
    def duration(self) -> float:
        """Length in seconds at ``fps`` (frames / fps)."""
        return self.frames / self.fps if self.fps else 0.0

    @property
    def num_joints(self) -> int:
        arr = self.joint_pos if self.joint_pos is not None else self.joint_vel
        return 0 if arr is None else int(arr.shape[1])

    @property
    def num_bodies(self) -> int:
        return 0 if self.body_pos is None else int(self.body_pos.shape[1])

    @property
    def num_body_quats(self) -> int:
        return 0 if self.body_quat is None else int(self.body_quat.shape[1])

    def arrays(self) -> dict[str, np.ndarray]:
        """The present arrays by field name, in format order."""
        return {n: getattr(self, n) for n in ARRAY_FIELDS if getattr(self, n) is not None}

    def copy(self, **changes: Any) -> Motion:
        """A deep copy with some fields replaced."""
        base = {n: (None if getattr(self, n) is None else getattr(self, n).copy()) for n in ARRAY_FIELDS}
        base["body_indexes"] = None if self.body_indexes is None else list(self.body_indexes)
        base["info"] = dict(self.info)
        base.update(changes)
        return replace(self, **base)

    # ---- root pose ----------------------------------------------------------------------------
    @property
    def root_pos(self) -> np.ndarray | None:
        """(T, 3) world position of the root (body column group 0), or None."""
        return None if self.body_pos is None or self.body_pos.shape[1] == 0 else self.body_pos[:, 0]

    @property
    def root_quat(self) -> np.ndarray | None:
        """(T, 4) world orientation (w, x, y, z) of the root (quaternion group 0), or None."""
        return None if self.body_quat is None or self.body_quat.shape[1] == 0 else self.body_quat[:, 0]

    def __repr__(self) -> str:
        parts = [f"name={self.name!r}", f"frames={self.frames}", f"fps={self.fps:g}"]
        for n, a in self.arrays().items():
            parts.append(f"{n}={tuple(a.shape)}")
        if self.body_indexes is not None:
            parts.append(f"body_indexes={self.body_indexes}")
        return "Motion(" + ", ".join(parts) + ")"
