"""Retargeting throughput: input BVH frames per second of the whole ``motionref retarget`` command.

    python benchmarks/bench_retarget.py [--repeats 10] [--bvh FILE] [--profile]

Builds a long clip by repeating a real BVH (default: the Bandai Namco walk of
``../shared/fixtures/real/bvh``, 195 frames at 30 fps), each repetition moved on by the walker's
own displacement so the path continues, then times ``motionref retarget LONG.bvh OUT`` in a fresh
process (interpreter start-up, parsing, IK, FK, velocities, quality figures, validation and
writing included). Prints input frames/s of the command and of the retargeting alone
(in-process, without start-up), by the wall clock and per CPU second (the latter does not depend
on what else runs on the machine); ``--profile`` prints the top functions of the in-process run.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import pstats
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from motionref.retarget import retarget_to_folder
from motionref.retarget.bvh import POSITION_CHANNELS, read_bvh, up_axis, world_poses, write_bvh

DEFAULT_BVH = Path(__file__).resolve().parents[2] / "shared" / "fixtures" / "real" / "bvh" / (
    "bandai_dataset-1_walk_normal_001.bvh")


def repeated_clip(source: Path, repeats: int, target: Path) -> int:
    """Write ``source`` repeated ``repeats`` times to ``target`` (the horizontal root position of
    every repetition continues from the previous one); returns the frame count."""
    clip = read_bvh(source)
    positions, _ = world_poses(clip)
    up = up_axis(positions[:, -1] - positions[:, 0])  # any two joints far apart: only the axis matters
    vertical = "xyz".index(up[1])
    blocks = []
    for k in range(repeats):
        block = clip.values.copy()
        for index, joint in enumerate(clip.joints):
            if joint.parent >= 0 and clip.joints[joint.parent].parent >= 0:
                continue  # the roots and their direct children carry the trajectory
            start = int(clip.channel_start[index])
            for c, channel in enumerate(joint.channels):
                axis = POSITION_CHANNELS.index(channel) if channel in POSITION_CHANNELS else None
                if axis is None or axis == vertical:
                    continue
                column = clip.values[:, start + c]
                block[:, start + c] = column + k * (column[-1] - column[0])
        blocks.append(block)
    long = dataclasses.replace(clip, values=np.concatenate(blocks))
    write_bvh(long, target)
    return long.frames


def _children_cpu() -> float:
    """CPU seconds (user + system) used by finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--bvh", type=Path, default=DEFAULT_BVH)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    if not args.bvh.is_file():
        raise SystemExit(f"{args.bvh}: not found (pass --bvh FILE)")
    with tempfile.TemporaryDirectory() as tmp:
        long = Path(tmp) / "long.bvh"
        frames = repeated_clip(args.bvh, args.repeats, long)
        start = time.perf_counter()
        cpu_start = _children_cpu()
        proc = subprocess.run([sys.executable, "-m", "motionref", "retarget", str(long), str(Path(tmp) / "out")],
                              capture_output=True, text=True)
        elapsed = time.perf_counter() - start
        cpu = _children_cpu() - cpu_start
        if proc.returncode != 0:
            raise SystemExit(f"retarget failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        print(f"{frames} input frames ({args.bvh.name} x {args.repeats}): command {elapsed:.2f} s wall, "
              f"{frames / elapsed:.0f} input frames/s ({cpu:.2f} s CPU: {frames / cpu:.0f} input frames per CPU second)")
        for line in proc.stderr.splitlines():
            if line.startswith(("limb angle", "stance foot", "max joint")):
                print("  " + line)

        profiler = cProfile.Profile() if args.profile else None
        start, cpu_start = time.perf_counter(), time.process_time()
        if profiler:
            profiler.enable()
        retarget_to_folder(long, Path(tmp) / "out2")
        if profiler:
            profiler.disable()
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        print(f"in-process (no start-up): {elapsed:.2f} s wall, {frames / elapsed:.0f} input frames/s "
              f"({frames / cpu:.0f} per CPU second)")
        if profiler:
            pstats.Stats(profiler).sort_stats("tottime").print_stats(30)


if __name__ == "__main__":
    main()
