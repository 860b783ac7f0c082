"""Batch jobs on the one executor: ``--jobs 1`` vs ``--jobs 2`` vs Ray, on the same dataset.

    python benchmarks/bench_scale.py [--motions 240] [--frames 250] [--sim-motions 24]

Writes a dataset of generated motions (squats, waves, steps in place; ``--frames`` 50 Hz frames
each) to a temporary folder, then times the library calls the commands make:

- ``check`` (`check_dataset`) with ``jobs=1``, ``jobs=2`` and Ray (2 CPUs): the ratio
  jobs1 / jobs2 (aim >= 1.7 on 2 cores) and Ray / jobs2 (aim <= 1.3) on a Ray that is already
  up, as on a cluster (a local Ray's start-up, paid once per command, is printed apart);
- ``check`` over the first 48 motions, jobs1 / jobs2 (issue 18 asks >= 1.5; worker start-up
  included, as a user pays it);
- clips/s of ``validate``, ``check``, ``fk`` and ``simulate`` (on ``--sim-motions`` motions) for
  each executor.

Ratios are measured in one run, so a loaded machine slows both sides alike. Outputs are also
compared: every executor must give identical results.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import motionref
from motionref.datasets import BatchOptions
from motionref.generate import generate

KINDS = ("squat", "wave", "step-in-place")
EXECUTORS = (("jobs 1", {"jobs": 1}), ("jobs 2", {"jobs": 2}), ("ray", {"executor": "ray", "jobs": 2}))


def make_dataset(root: Path, motions: int, frames: int) -> None:
    for i in range(motions):
        kind = KINDS[i % len(KINDS)]
        motion = generate(kind, seconds=frames / 50.0, seed=i, name=f"{kind.replace('-', '_')}_{i:03d}")
        motionref.save_motion(motion, root / motion.name)


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=int, default=240)
    parser.add_argument("--frames", type=int, default=250)
    parser.add_argument("--sim-motions", type=int, default=24)
    args = parser.parse_args(argv)

    from motionref.jobs import fk_dataset
    from motionref.sim.simulate import SimOptions, simulate_folders
    from motionref.validate import validate
    from motionref.validate.physical import check_dataset

    work = Path(tempfile.mkdtemp(prefix="motionref_bench_scale_"))
    try:
        data = work / "data"
        make_dataset(data, args.motions, args.frames)
        sim_data = work / "sim"
        sim_data.mkdir()
        for folder in sorted(data.iterdir())[: args.sim_motions]:
            shutil.copytree(folder, sim_data / folder.name)
        sims = sorted(p for p in sim_data.iterdir() if p.is_dir())
        print(f"dataset: {args.motions} motions x {args.frames} frames; simulate on {len(sims)}")

        jobs_of = {
            "validate": lambda kw: [r.to_json() for r in validate(data, BatchOptions(**kw))],
            "check": lambda kw: [c.to_json() for c, _ in check_dataset(data, batch=BatchOptions(**kw))],
            "fk": lambda kw: [o.value for o in fk_dataset(data, work / f"fk_{len(kw)}_{kw.get('jobs')}",
                                                          batch=BatchOptions(force=True, **kw))],
            "simulate": lambda kw: [o.value[0].to_json() for o in simulate_folders(sims, SimOptions(),
                                                                                   BatchOptions(**kw))],
        }
        # the process pools first: a running Ray has threads, and a process with threads forks
        # its workers through a forkserver (slower to start) instead of forking them directly
        seconds: dict[tuple[str, str], float] = {}
        results: dict[str, list[object]] = {job: [] for job in jobs_of}
        for label, kw in EXECUTORS:
            if label == "ray":
                import ray

                start_up, _ = timed(lambda: ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                                                     logging_level="ERROR"))
                print(f"local Ray start-up: {start_up:.2f} s (once per command when no cluster is given)")
            for job, run in jobs_of.items():
                elapsed, result = timed(lambda run=run, kw=kw: run(kw))
                seconds[(job, label)] = elapsed
                results[job].append(result)
                count = len(sims) if job == "simulate" else args.motions
                print(f"{job:9s} {label:7s} {elapsed:7.2f} s  {count / elapsed:8.1f} clips/s")
        for job, outputs in results.items():
            same = all(r == outputs[0] for r in outputs)
            print(f"{job:9s} identical results across executors: {same}")
            if not same:
                return 1
        ray.shutdown()
        small = work / "small"
        small.mkdir()
        for folder in sorted(p for p in data.iterdir() if p.is_dir())[:48]:
            shutil.copytree(folder, small / folder.name)
        one, _ = timed(lambda: check_dataset(small, batch=BatchOptions(jobs=1)))
        two, _ = timed(lambda: check_dataset(small, batch=BatchOptions(jobs=2)))
        print(f"check over 48 motions: jobs 1 {one:.2f} s, jobs 2 {two:.2f} s, ratio {one / two:.2f} (issue: >= 1.5)")
        ratio = seconds[("check", "jobs 1")] / seconds[("check", "jobs 2")]
        overhead = seconds[("check", "ray")] / seconds[("check", "jobs 2")]
        print(f"check: jobs1/jobs2 = {ratio:.2f} (aim >= 1.7); ray/jobs2 = {overhead:.2f} (aim <= 1.3)")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
