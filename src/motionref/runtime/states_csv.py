"""Recorded robot-state sessions (``--replay-states``): keys and robot state per control tick.

Header (exactly)::

    tick,keys,imu_qw,imu_qx,imu_qy,imu_qz,gyro_x,gyro_y,gyro_z,q_0,...,q_28,dq_0,...,dq_28

``keys``: key characters pressed before the tick; ``imu_q*``: pelvis IMU quaternion (w, x, y, z,
world); ``gyro_*``: pelvis angular velocity (rad/s, pelvis frame); ``q_k`` / ``dq_k``: joint
angles (rad) / velocities (rad/s) in **MuJoCo order**.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

from motionref.errors import InputError
from motionref.robot import g1
from motionref.runtime.robot_state import RobotState

STATES_HEADER: tuple[str, ...] = (
    ("tick", "keys", "imu_qw", "imu_qx", "imu_qy", "imu_qz", "gyro_x", "gyro_y", "gyro_z")
    + tuple(f"q_{k}" for k in range(g1.NUM_JOINTS))
    + tuple(f"dq_{k}" for k in range(g1.NUM_JOINTS))
)
"""The exact header of a robot-state session CSV."""


class StatesFormatError(InputError):
    """A robot-state CSV that does not follow the format."""


@dataclass(frozen=True)
class StateRow:
    """One tick: ``keys`` pressed before it and the robot ``state`` read at its start."""

    tick: int
    keys: str
    state: RobotState


def parse_states(text: str, source: str = "<states>") -> list[StateRow]:
    """Parse the text of a robot-state CSV; raises `StatesFormatError`."""
    reader = csv.reader(io.StringIO(text.lstrip("\ufeff")))
    header = next(reader, None)
    if header is None or tuple(h.strip() for h in header) != STATES_HEADER:
        got = "an empty file" if header is None else f"{len(header)} columns starting {','.join(header[:4])!r}"
        raise StatesFormatError(
            f"{source}: the header must be tick,keys,imu_qw..imu_qz,gyro_x..gyro_z,q_0..q_28,dq_0..dq_28 "
            f"({len(STATES_HEADER)} columns); got {got}"
        )
    rows: list[StateRow] = []
    for lineno, cells in enumerate(reader, start=2):
        if not cells:
            continue
        if len(cells) != len(STATES_HEADER):
            raise StatesFormatError(f"{source}:{lineno}: expected {len(STATES_HEADER)} cells, got {len(cells)}")
        try:
            tick = int(cells[0])
            values = [float(c) for c in cells[2:]]
        except ValueError as exc:
            raise StatesFormatError(f"{source}:{lineno}: {exc}") from None
        if not all(math.isfinite(v) for v in values):
            raise StatesFormatError(f"{source}:{lineno}: non-finite value")
        n = g1.NUM_JOINTS
        state = RobotState.of(values[0:4], values[4:7], values[7 : 7 + n], values[7 + n : 7 + 2 * n])
        rows.append(StateRow(tick, cells[1], state))
    return rows


def read_states(path: str | os.PathLike[str]) -> list[StateRow]:
    """Read a robot-state CSV file (`StatesFormatError`, OSError)."""
    path = Path(path)
    return parse_states(path.read_text(encoding="utf-8"), str(path))
