"""Benchmark of the playback runtime.

1. Microseconds per tick of the 13 observation terms of the runtime fixture (and of the player
   tick alone), replaying the fixture session several times.
2. Tick jitter of the real-time 50 Hz loop (wake-up lateness against the ideal schedule, p50 /
   p99 / max) over ``--seconds`` seconds, with the 13 terms computed and optionally the
   ``g1_debug`` stream published every tick. Target: p99 < 2 ms.

Usage::

    python benchmarks/bench_runtime.py [--seconds 10] [--zmq] [--no-realtime] [--compare] [--dataset DIR --session CSV]
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np

from motionref import Motion
from motionref.io import load_dataset
from motionref.runtime import ObservationComputer, Player, read_session
from motionref.runtime.play import Pacer, PlaybackRuntime, run_realtime

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATASET = SHARED / "fixtures" / "sonic_pkl" / "expected_output"
FIXTURE = SHARED / "fixtures" / "runtime"


def _percentiles(values_s: list[float]) -> str:
    us = np.asarray(values_s) * 1e6
    return (
        f"mean {us.mean():7.1f} µs  p50 {np.percentile(us, 50):7.1f} µs  "
        f"p99 {np.percentile(us, 99):7.1f} µs  max {us.max():7.1f} µs"
    )


def bench_observations(motions: list[Motion], rows, names: list[str], repeats: int) -> None:
    computer = ObservationComputer(motions, names)
    obs_times: list[float] = []
    tick_times: list[float] = []
    for _ in range(repeats):
        player = Player(motions)
        for row in rows:
            if row.keys:
                player.press(row.keys)
            t0 = time.perf_counter()
            state = player.tick(row.base_quat)
            t1 = time.perf_counter()
            computer.compute(state)
            t2 = time.perf_counter()
            tick_times.append(t1 - t0)
            obs_times.append(t2 - t1)
    print(f"{len(names)} observation terms ({computer.total_dimension} values), {len(obs_times)} ticks:")
    print(f"  observations  {_percentiles(obs_times)}")
    print(f"  player.tick   {_percentiles(tick_times)}")


def bench_realtime(
    motions: list[Motion], names: list[str], seconds: float, zmq: bool, realtime: bool = False
) -> None:
    publisher = None
    if zmq:
        from motionref.runtime.stream import DebugPublisher

        publisher = DebugPublisher("tcp://127.0.0.1:*")
    runtime = PlaybackRuntime(motions, names, publisher=publisher)
    # play everything in a loop: T at the start and after every completion (player stops)
    keys = itertools.cycle(["T"] + [""] * 24)
    pacer = Pacer(50.0, realtime=realtime)
    ticks = int(round(seconds * 50))
    t0 = time.perf_counter()
    try:
        run_realtime(runtime, lambda: next(keys), (1.0, 0.0, 0.0, 0.0), pacer=pacer, max_ticks=ticks)
    finally:
        if publisher is not None:
            publisher.close()
    elapsed = time.perf_counter() - t0
    stats = pacer.stats()
    extra = (" + g1_debug publish" if zmq else "") + (", SCHED_FIFO" if pacer.realtime_granted else "")
    print(f"real-time 50 Hz loop ({len(names)} terms{extra}) for {elapsed:.2f} s:")
    print(f"  {stats}")
    print(f"  target p99 < 2 ms: {'met' if stats.p99_ms < 2.0 else 'NOT met'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, default=DATASET)
    parser.add_argument("--session", type=Path, default=FIXTURE / "session.csv")
    parser.add_argument("--expected", type=Path, default=FIXTURE / "expected.npz",
                        help="npz whose non-state keys name the observation terms")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--zmq", action="store_true", help="also publish g1_debug every tick")
    parser.add_argument("--no-realtime", action="store_true",
                        help="run the loop without SCHED_FIFO (motionref play --no-realtime)")
    parser.add_argument("--compare", action="store_true", help="run the loop both ways")
    args = parser.parse_args()

    motions = load_dataset(args.dataset)
    rows = read_session(args.session)
    names = [k for k in np.load(args.expected).files if k not in ("motion_index", "frame", "playing")]
    bench_observations(motions, rows, names, args.repeats)
    # `motionref play` asks for SCHED_FIFO by default (falls back silently when not permitted)
    bench_realtime(motions, names, args.seconds, args.zmq, realtime=not args.no_realtime)
    if args.compare:
        bench_realtime(motions, names, args.seconds, args.zmq, realtime=args.no_realtime)


if __name__ == "__main__":
    main()
