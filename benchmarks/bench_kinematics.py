"""Kinematics throughput: FK of all 30 G1 bodies and the stack's filtered body velocities.

    python benchmarks/bench_kinematics.py [--frames 50000] [--repeat 7]

Prints FK frames/s (30 bodies, random root poses and joint angles within limits, bundled model)
and filtered-velocity frames/s (`body_velocities`, 14 tracking bodies). Targets on the 2-core dev
machine: FK >= 700,000 frames/s, velocities >= 500,000 frames/s. Best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from motionref import quat
from motionref.robot import g1
from motionref.robot.kinematics import body_velocities, forward_kinematics
from motionref.robot.model import default_tree

FK_TARGET = 700_000
VELOCITY_TARGET = 500_000


def best_seconds(run: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=50_000)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args(argv)

    rng = np.random.default_rng(0)
    frames = args.frames
    root_pos = rng.uniform(-2.0, 2.0, (frames, 3))
    root_quat = quat.normalize(rng.normal(size=(frames, 4)))
    lower, upper = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    joint_pos = rng.uniform(lower, upper, (frames, g1.NUM_JOINTS))
    default_tree()  # load the bundled model outside the timing
    forward_kinematics(root_pos[:10], root_quat[:10], joint_pos[:10])

    fk_seconds = best_seconds(lambda: forward_kinematics(root_pos, root_quat, joint_pos), args.repeat)
    body_pos, body_quat = forward_kinematics(root_pos, root_quat, joint_pos, g1.TRACKING_BODIES)
    vel_seconds = best_seconds(lambda: body_velocities(body_pos, body_quat, "filtered"), args.repeat)

    fk_rate = frames / fk_seconds
    vel_rate = frames / vel_seconds
    print(f"frames: {frames}, best of {args.repeat}")
    print(
        f"FK, 30 bodies:                 {fk_rate:12,.0f} frames/s  ({fk_seconds * 1e3:7.1f} ms)"
        f"  target {FK_TARGET:,}  {'ok' if fk_rate >= FK_TARGET else 'BELOW'}"
    )
    print(
        f"filtered velocities, 14 bodies: {vel_rate:11,.0f} frames/s  ({vel_seconds * 1e3:7.1f} ms)"
        f"  target {VELOCITY_TARGET:,}  {'ok' if vel_rate >= VELOCITY_TARGET else 'BELOW'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
