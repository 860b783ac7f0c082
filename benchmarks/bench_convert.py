"""Conversion throughput: LAFAN-style 30 Hz CSV clips -> 50 Hz motion folders (tracking bodies).

    python benchmarks/bench_convert.py [--clips 1000] [--frames 300] [--no-ray]

Generates ``--clips`` headerless LAFAN CSVs (root xyz, quat xyzw, 29 MuJoCo-order joints, 30 fps,
``--frames`` rows each), then times ``motionref convert CLIPS OUT`` (resampling to 50 Hz, FK of
the 14 tracking bodies, filtered velocities, CSV writing) three ways: serial, ``--jobs 2`` and
``--executor ray --jobs 2`` (when Ray is installed; its start-up is included). Each run is a
fresh CLI process, so interpreter start-up is included too. Prints clips/s per mode and checks
that the three outputs are byte-identical.
"""

from __future__ import annotations

import argparse
import filecmp
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def make_clips(folder: Path, count: int, frames: int, seed: int = 0) -> None:
    """Smooth random LAFAN-style clips: walking root, yaw turning, joints as sums of sines."""
    from motionref.io.table import format_rows

    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    t = np.arange(frames) / 30.0
    for i in range(count):
        speed, turn, phase = rng.uniform(0.2, 1.2), rng.uniform(-0.5, 0.5), rng.uniform(0, 6.3)
        yaw = turn * t + phase
        root = np.stack([speed * t * np.cos(phase), speed * t * np.sin(phase),
                         0.76 + 0.03 * np.sin(4 * t + phase)], axis=1)
        quat_xyzw = np.stack([np.zeros(frames), np.zeros(frames), np.sin(yaw / 2), np.cos(yaw / 2)], axis=1)
        amp = rng.uniform(0.05, 0.5, 29)
        freq = rng.uniform(0.5, 2.5, 29)
        joints = amp * np.sin(t[:, None] * freq * 2 * np.pi + rng.uniform(0, 6.3, 29))
        (folder / f"clip_{i:05d}.csv").write_bytes(format_rows(np.concatenate([root, quat_xyzw, joints], axis=1), 6))


def run(args: list[str]) -> float:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "motionref", "convert", *args], capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"convert failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return elapsed


def same_tree(a: Path, b: Path) -> bool:
    cmp = filecmp.dircmp(a, b)
    if cmp.left_only or cmp.right_only or cmp.diff_files:
        return False
    files = [p.relative_to(a) for p in a.rglob("*") if p.is_file()]
    return all(filecmp.cmp(a / f, b / f, shallow=False) for f in files)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=1000)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--no-ray", action="store_true")
    opts = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_convert_"))
    try:
        clips = work / "clips"
        start = time.perf_counter()
        make_clips(clips, opts.clips, opts.frames)
        print(f"generated {opts.clips} clips x {opts.frames} frames at 30 Hz in {time.perf_counter() - start:.1f} s")
        modes = [("serial", []), ("--jobs 2", ["--jobs", "2"])]
        try:
            import ray  # noqa: F401

            if not opts.no_ray:
                modes.append(("ray (2 CPUs)", ["--executor", "ray", "--jobs", "2"]))
        except ImportError:
            print("ray not installed: skipping the Ray run")
        outputs = []
        for label, extra in modes:
            out = work / f"out_{len(outputs)}"
            elapsed = run([str(clips), str(out), "--bodies", "tracking", *extra])
            outputs.append(out)
            print(f"{label:>14}: {opts.clips / elapsed:7.1f} clips/s  ({elapsed:.1f} s)")
        identical = all(same_tree(outputs[0], o) for o in outputs[1:])
        print(f"outputs byte-identical across modes: {identical}")
        if not identical:
            raise SystemExit(1)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
