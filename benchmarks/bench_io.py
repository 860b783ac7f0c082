"""Folder I/O throughput: write and load a 100-motion dataset (~100 MB of CSV).

    python benchmarks/bench_io.py [--motions 100] [--repeat 3]

Prints write MB/s (`save_dataset`, 6 decimals), load MB/s (`load_dataset`) and the load's peak
resident memory (measured in a fresh process, so it is the load alone). Targets on the 2-core dev
machine: load >= 180 MB/s (the C++ reader parses ~90 MB/s), write >= 120 MB/s (the upstream
converter writes ~21 MB/s). Best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import motionref

TRACKING = [0, 4, 10, 18, 5, 11, 19, 9, 16, 22, 28, 17, 23, 29]


def make_motions(count: int, seed: int = 0) -> list[motionref.Motion]:
    rng = np.random.default_rng(seed)
    motions = []
    for i in range(count):
        frames = int(rng.integers(250, 751))
        quat = rng.normal(size=(frames, 14, 4))
        quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
        motions.append(
            motionref.Motion(
                f"motion_{i:04d}",
                joint_pos=rng.uniform(-1.5, 1.5, (frames, 29)),
                joint_vel=rng.normal(0, 2, (frames, 29)),
                body_pos=rng.uniform(-1, 1.5, (frames, 14, 3)),
                body_quat=quat,
                body_lin_vel=rng.normal(0, 1, (frames, 14, 3)),
                body_ang_vel=rng.normal(0, 3, (frames, 14, 3)),
                body_indexes=TRACKING,
            )
        )
    return motions


def csv_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*.csv"))


def load_once(root: str) -> None:
    """Child process: load the dataset, print seconds and peak RSS as JSON."""
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    motions = motionref.load_dataset(root)
    seconds = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"seconds": seconds, "motions": len(motions), "peak_kib": peak, "base_kib": before}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--motions", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--load-only", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.load_only:
        load_once(args.load_only)
        return

    motions = make_motions(args.motions)
    tmp = Path(tempfile.mkdtemp(prefix="bench_io_"))
    try:
        best_write = float("inf")
        for r in range(args.repeat):
            target = tmp / f"ds{r}"
            t0 = time.perf_counter()
            motionref.save_dataset(motions, target)
            best_write = min(best_write, time.perf_counter() - t0)
        size = csv_bytes(tmp / "ds0")
        for r in range(1, args.repeat):
            shutil.rmtree(tmp / f"ds{r}")
        loads = []
        for _ in range(args.repeat):
            res = subprocess.run([sys.executable, __file__, "--load-only", str(tmp / "ds0")],
                                 capture_output=True, text=True, check=True)
            loads.append(json.loads(res.stdout))
        best = min(loads, key=lambda d: d["seconds"])
        mb = size / 1e6
        print(f"dataset: {args.motions} motions, {mb:.1f} MB of CSV")
        print(f"write: {mb / best_write:.0f} MB/s ({best_write:.2f} s, target >= 120 MB/s)")
        print(f"load:  {mb / best['seconds']:.0f} MB/s ({best['seconds']:.2f} s, target >= 180 MB/s)")
        print(f"load peak memory: {best['peak_kib'] / 1024:.0f} MiB resident "
              f"({(best['peak_kib'] - best['base_kib']) / 1024:.0f} MiB above the interpreter)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
