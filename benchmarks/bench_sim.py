"""Benchmark of the PD simulation (``motionref simulate``).

1. Simulated seconds per wall second for one motion on one core (target >= 5x real time), with
   and without the contact / self-collision monitor.
2. Motions per minute for a 100-motion dataset written to disk (procedural stand / squat / wave /
   step-in-place, 3-8 s each), loaded and simulated with ``--jobs`` processes (default 2).

Usage::

    python benchmarks/bench_sim.py [--seconds 20] [--motions 100] [--jobs 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from motionref.datasets import BatchOptions
from motionref.io import load_dataset, save_dataset
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints
from motionref.sim.simulate import SimOptions, run_one, simulate_dataset


def wave(seconds: float, name: str = "wave", phase: float = 0.0) -> Motion:
    """Standing; the right forearm waves at 1 Hz (built from joints, FK bodies)."""
    frames = int(round(seconds * 50))
    t = np.arange(frames) / 50.0
    q = np.tile(g1.DEFAULT_JOINT_POS_ISAACLAB, (frames, 1))
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.clip(t / 1.5, 0, 1))
    il = g1.JOINT_NAMES_ISAACLAB.index
    q[:, il("right_shoulder_roll")] -= ramp
    q[:, il("right_elbow")] += ramp * 0.3 * np.sin(2 * np.pi * t + phase)
    root = np.tile([0.0, 0.0, g1.STANDING_PELVIS_HEIGHT], (frames, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    return motion_from_root_and_joints(name, root, quat, q)


def dataset_motions(count: int) -> list[Motion]:
    """``count`` procedural motions (the generator when available, else waves)."""
    try:
        from motionref.generate import generate
    except ImportError:  # pragma: no cover - before the generator exists
        return [wave(3.0 + (k % 6), f"wave_{k:03d}", 0.1 * k) for k in range(count)]
    kinds = ("stand", "squat", "wave", "step-in-place")
    return [generate(kinds[k % 4], seed=k, name=f"{kinds[k % 4].replace('-', '_')}_{k:03d}") for k in range(count)]


def bench_single(seconds: float) -> None:
    motion = wave(seconds)
    for contacts in (True, False):
        options = SimOptions(contacts=contacts)
        run_one(wave(0.2), options)  # build the simulator (model compile) outside the timing
        t0 = time.perf_counter()
        report, _ = run_one(motion, options)
        wall = time.perf_counter() - t0
        label = "with contact monitor" if contacts else "physics + PD only  "
        print(f"one motion ({seconds:g} s, {report.frames} ticks, {4 * report.frames} physics steps) {label}: "
              f"{wall:.3f} s wall -> {seconds / wall:.1f} simulated s per wall s (target >= 5)")


def bench_dataset(count: int, jobs: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "dataset"
        motions = dataset_motions(count)
        save_dataset(motions, root)
        seconds = sum(m.frames for m in motions) / 50.0
        t0 = time.perf_counter()
        loaded = load_dataset(root)
        results = simulate_dataset(loaded, SimOptions(), BatchOptions(jobs=jobs))
        wall = time.perf_counter() - t0
    bad = sum(not r.ok for r, _ in results)
    print(f"{len(results)} motions ({seconds:.0f} s of motion) loaded and simulated with --jobs {jobs}: "
          f"{wall:.2f} s wall -> {60.0 * len(results) / wall:.0f} motions/minute "
          f"({seconds / wall:.1f} simulated s per wall s); {bad} with findings")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=20.0, help="length of the single motion (s)")
    parser.add_argument("--motions", type=int, default=100, help="motions in the dataset")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    bench_single(args.seconds)
    bench_dataset(args.motions, args.jobs)


if __name__ == "__main__":
    main()
