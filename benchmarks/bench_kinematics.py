"""Kinematics throughput: FK of all 30 G1 bodies and the stack's filtered body velocities.

    python benchmarks/bench_kinematics.py [--frames 50000] [--repeat 7]

Prints FK frames/s (30 bodies, random root poses and joint angles within limits, bundled model),
FK of a dataset (100 motions of 250-749 frames, 14 tracking bodies) one motion at a time and in
one pass (`forward_kinematics_many`), side by side, and filtered-velocity frames/s
(`body_velocities`, 14 tracking bodies). Targets on the 2-core dev
machine: FK >= 700,000 frames/s, velocities >= 500,000 frames/s. Best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from motionref import quat
from motionref.robot import g1
from motionref.robot.kinematics import body_velocities, forward_kinematics, forward_kinematics_many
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

    motions = []
    for _ in range(100):
        count = int(rng.integers(250, 750))
        pick = rng.integers(0, frames - count)
        motions.append((root_pos[pick : pick + count], root_quat[pick : pick + count], joint_pos[pick : pick + count]))
    dataset_frames = sum(len(m[0]) for m in motions)
    one_at_a_time, one_pass = float("inf"), float("inf")
    for _ in range(args.repeat):  # interleaved
        one_at_a_time = min(one_at_a_time, best_seconds(
            lambda: [forward_kinematics(*m, g1.TRACKING_BODIES) for m in motions], 1))
        one_pass = min(one_pass, best_seconds(lambda: forward_kinematics_many(motions, g1.TRACKING_BODIES), 1))

    fk_rate = frames / fk_seconds
    vel_rate = frames / vel_seconds
    print(f"frames: {frames}, best of {args.repeat}")
    print(
        f"FK, 30 bodies:                 {fk_rate:12,.0f} frames/s  ({fk_seconds * 1e3:7.1f} ms)"
        f"  target {FK_TARGET:,}  {'ok' if fk_rate >= FK_TARGET else 'BELOW'}"
    )
    print(
        f"FK, 100 motions, 14 bodies:     {dataset_frames / one_at_a_time:11,.0f} frames/s one motion at a time,"
        f" {dataset_frames / one_pass:,.0f} in one pass ({one_at_a_time / one_pass:.2f}x)"
    )
    print(
        f"filtered velocities, 14 bodies: {vel_rate:11,.0f} frames/s  ({vel_seconds * 1e3:7.1f} ms)"
        f"  target {VELOCITY_TARGET:,}  {'ok' if vel_rate >= VELOCITY_TARGET else 'BELOW'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
