"""``motionref check`` throughput: a 100-motion dataset of ~500 frames with the 14 tracking bodies.

    python benchmarks/bench_check.py [--motions 100] [--frames 500] [--repeat 3]

Writes the dataset (generated squats, waves and steps in place, 10 s each, 6 decimals) to a
temporary folder, then prints motions/s of the whole check (`check_path`: loading the CSVs,
every check including MuJoCo self-collision) and of the checks alone (`check_motion` on the
loaded motions). Best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import motionref
from motionref.generate import generate
from motionref.validate.physical import check_motion, check_path
from motionref.validate.self_collision import SelfCollisionChecker

KINDS = ("squat", "wave", "step-in-place")


def make_dataset(root: Path, motions: int, frames: int) -> None:
    seconds = frames / 50.0
    for i in range(motions):
        kind = KINDS[i % len(KINDS)]
        motion = generate(kind, seconds=seconds, seed=i, name=f"{kind.replace('-', '_')}_{i:03d}")
        motionref.save_motion(motion, root / motion.name)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=int, default=100)
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    tmp = Path(tempfile.mkdtemp(prefix="bench_check_"))
    try:
        make_dataset(tmp, args.motions, args.frames)
        total = float("inf")
        findings = 0
        for _ in range(args.repeat):
            start = time.perf_counter()
            checks = check_path(tmp)
            total = min(total, time.perf_counter() - start)
            findings = sum(len(c.findings) for c in checks)
        motions = motionref.load_dataset(tmp)
        checker = SelfCollisionChecker()
        alone = float("inf")
        for _ in range(args.repeat):
            start = time.perf_counter()
            for m in motions:
                check_motion(m, collisions=checker)
            alone = min(alone, time.perf_counter() - start)
        frames = sum(m.frames for m in motions)
        print(f"dataset: {len(motions)} motions, {frames} frames, {motions[0].num_bodies} bodies, "
              f"{findings} findings")
        print(f"check (load + all checks): {len(motions) / total:.1f} motions/s ({total:.2f} s)")
        print(f"checks alone (check_motion): {len(motions) / alone:.1f} motions/s, "
              f"{frames / alone:,.0f} frames/s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
