"""Where the numpy FK's time goes: per-phase cost of one block, and what one numpy pass costs.

    python benchmarks/bench_fk_phases.py [--frames 1000] [--repeat 50]

For one FK block of ``--frames`` frames (the default block size; all 30 G1 bodies, random poses)
prints the CPU time per frame of each phase of `motionref.robot.kinematics._fk_block` (half-angle
trigonometry, orientations level by level, monomials, positions level by level) and of the output
copy, then the cost of one elementwise multiply per element at the block's working-set size and
in L2. Best of ``--repeat`` (CPU time, single thread: BLAS threads pinned to 1).

The point (issue 25): the FK is about 20 numpy passes per body and frame (18 products, the rest in
BLAS); when each pass costs 1-2 ns per element (working set beyond L2, other processes on the
cores) the FK stays near the stack's scalar C++ whatever the batching, since the C++ keeps a
frame's whole tree in registers. Compare the phase sum with ``bench_vs_stack.py``'s FK figure.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"  # single thread (set before numpy loads its BLAS)

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

from motionref import quat  # noqa: E402
from motionref.robot import g1  # noqa: E402
from motionref.robot import kinematics as kin  # noqa: E402
from motionref.robot.model import default_tree  # noqa: E402


def best_cpu(run: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        run()
        best = min(best, time.process_time() - start)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=kin._CHUNK_FRAMES)
    parser.add_argument("--repeat", type=int, default=50)
    args = parser.parse_args(argv)
    n = args.frames
    rng = np.random.default_rng(0)
    root_pos = rng.uniform(-2.0, 2.0, (n, 3))
    root_quat = quat.normalize(rng.normal(size=(n, 4)))
    lower, upper = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    angles = np.ascontiguousarray(rng.uniform(lower, upper, (n, g1.NUM_JOINTS)).T)
    plan = kin._fk_plan(default_tree(), tuple(range(30)))
    buffers = kin._FKBuffers(plan.num_slots, n, plan.widest)
    kin._fk_block(plan, buffers, root_pos, root_quat, angles)
    q, f, half = buffers.quat, buffers.features, buffers.half[: angles.shape[0]]

    def trig() -> None:
        kin._half_angle_cos_sin(angles, half)

    def orientations() -> None:
        for level in plan.levels:
            a, b = level.first, level.stop
            x = buffers.scaled[: b - a]
            np.multiply(q[level.parents, None], half[a - 1 : b - 1, :, None], out=x)
            np.matmul(level.quat_weights, x.reshape(b - a, 8, -1), out=q[a:b])

    def monomials() -> None:
        kin._write_monomials(f[: plan.parent_slots], q[: plan.parent_slots])

    def positions() -> None:
        for level in plan.levels:
            np.matmul(level.pos_weights, f[level.parents], out=buffers.pos[level.first : level.stop])

    out_pos, out_quat = np.empty((n, 14, 3)), np.empty((n, 14, 4))
    slots = plan.slot_of_body[list(g1.TRACKING_BODIES)]

    def outputs() -> None:
        out_pos.transpose(1, 2, 0)[...] = buffers.pos[slots]
        out_quat.transpose(1, 2, 0)[...] = buffers.quat[slots]

    phases = {"trigonometry": trig, "orientations": orientations, "monomials": monomials,
              "positions": positions, "output copy (14 bodies)": outputs,
              "whole block": lambda: kin._fk_block(plan, buffers, root_pos, root_quat, angles)}
    print(f"one FK block of {n} frames, 30 bodies, best of {args.repeat} (CPU time):")
    total = 0.0
    for name, run in phases.items():
        per_frame = best_cpu(run, args.repeat) / n * 1e6
        if name != "whole block":
            total += per_frame
        print(f"  {name:26s} {per_frame:6.3f} us/frame")
    print(f"  {'sum of the phases':26s} {total:6.3f} us/frame")
    size = q.size + f.size
    a, b, c = (rng.random(size) for _ in range(3))
    sa, sb, sc = (rng.random(8192) for _ in range(3))
    big = best_cpu(lambda: np.multiply(a, b, out=c), args.repeat) / size * 1e9
    hot = best_cpu(lambda: [np.multiply(sa, sb, out=sc) for _ in range(50)], args.repeat) / (50 * 8192) * 1e9
    print(f"one multiply pass: {big:.2f} ns/element over {size * 8 / 1e6:.1f} MB (the block's quaternions and"
          f" features), {hot:.2f} ns/element over 192 kB (in L2)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
