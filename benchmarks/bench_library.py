"""Library-scale conversion: BONES-style mocap CSVs (120 fps, 3-8 s, cm / degrees) -> 50 Hz.

    python benchmarks/bench_library.py [--clips 2000] [--jobs 2] [--target 142000]

Generates ``--clips`` BONES CSVs (header ``Frame, root_translateX, ...``, 29 ``*_joint_dof``
columns, random lengths 3-8 s at 120 fps) in a two-level folder tree, converts the tree with
``motionref convert --jobs N`` (auto-detection, cm -> m, degrees -> rad, Euler xyz root,
resampling to 50 Hz, FK of the tracking bodies, velocities, manifest), and prints clips/s and
the wall time extrapolated linearly to ``--target`` clips (the full library).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def make_clips(folder: Path, count: int, seed: int = 0) -> int:
    """BONES-style clips in ``folder/batch_XX/``; returns the total number of frames."""
    from motionref.formats.bones_csv import JOINT_COLUMNS, ROOT_COLUMNS
    from motionref.io.table import format_rows
    from motionref.robot import g1

    header = (", ".join(ROOT_COLUMNS + JOINT_COLUMNS) + "\n").encode()
    rng = np.random.default_rng(seed)
    total = 0
    for i in range(count):
        frames = int(rng.uniform(3.0, 8.0) * 120)
        total += frames
        t = np.arange(frames) / 120.0
        heading = rng.uniform(-180, 180) + rng.uniform(-20, 20) * t
        speed = rng.uniform(20, 120)  # cm/s
        root = np.stack([speed * t, rng.uniform(-5, 5) * np.sin(t), 76 + 3 * np.sin(4 * t)], axis=1)
        rot = np.stack([2 * np.sin(3 * t), 3 * np.sin(2 * t), heading], axis=1)  # degrees, extrinsic xyz
        limits = np.rad2deg(g1.JOINT_LIMITS_MUJOCO)
        centre, half = limits.mean(axis=1), 0.3 * (limits[:, 1] - limits[:, 0]) / 2
        joints = centre + half * np.sin(t[:, None] * rng.uniform(1, 8, 29) + rng.uniform(0, 6.3, 29))
        rows = np.concatenate([np.arange(frames)[:, None], root, rot, joints], axis=1)
        target = folder / f"batch_{i % 20:02d}" / f"clip_{i:06d}.csv"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(header + format_rows(rows, 4))
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=2000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--target", type=int, default=142_000)
    opts = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_library_"))
    try:
        clips = work / "bones"
        start = time.perf_counter()
        frames = make_clips(clips, opts.clips)
        print(f"generated {opts.clips} BONES clips ({frames / 120 / 3600:.2f} h at 120 fps) "
              f"in {time.perf_counter() - start:.1f} s")
        out = work / "out"
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "motionref", "convert", str(clips), str(out),
                               "--jobs", str(opts.jobs)], capture_output=True, text=True)
        elapsed = time.perf_counter() - start
        if proc.returncode != 0:
            raise SystemExit(f"convert failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        converted = (out / "manifest.csv").read_text().count(",converted,")
        if converted != opts.clips:
            raise SystemExit(f"only {converted} of {opts.clips} clips converted")
        rate = opts.clips / elapsed
        full = opts.target / rate
        print(f"converted {opts.clips} clips with --jobs {opts.jobs} in {elapsed:.1f} s: {rate:.1f} clips/s")
        print(f"extrapolated wall time for {opts.target:,} clips: {full / 3600:.2f} h ({full / 60:.0f} min)")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
