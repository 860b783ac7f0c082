"""Benchmark of the policy pipeline of ``motionref deploy``: ticks per second of observations
(robot-state histories, motion terms), encoder and decoder (onnxruntime, CPU, one thread),
replaying the shared fixture's robot states (``../shared/fixtures/policy``). Target >= 1,000.

Usage::

    python benchmarks/bench_policy.py [--repeats 20] [--dataset DIR --policy-dir DIR]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from motionref.io import load_dataset
from motionref.runtime.player import Player
from motionref.runtime.policy import TrackingPolicy
from motionref.runtime.states_csv import read_states

SHARED = Path(__file__).resolve().parents[1].parent / "shared"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, default=SHARED / "fixtures" / "sonic_pkl" / "expected_output")
    parser.add_argument("--policy-dir", type=Path, default=SHARED / "fixtures" / "policy",
                        help="folder with decoder.onnx, encoder.onnx, observation_config.yaml, states.csv")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    d = args.policy_dir
    if not (d / "decoder.onnx").exists():
        raise SystemExit(f"{d}: no decoder.onnx (the shared fixtures are needed)")
    motions = load_dataset(args.dataset)
    policy = TrackingPolicy(motions, d / "observation_config.yaml", d / "decoder.onnx", d / "encoder.onnx")
    rows = read_states(d / "states.csv")
    step_times: list[float] = []
    parts = {"observations+encoder input": 0.0, "encoder": 0.0, "decoder": 0.0}
    for _ in range(args.repeats):
        policy.reset()
        player = Player(motions)
        for row in rows:
            if row.keys:
                player.press(row.keys)
            state = player.tick(row.state.imu_quat)
            t0 = time.perf_counter()
            policy.step(state, row.state)
            step_times.append(time.perf_counter() - t0)
    # split one pass into model time and the rest
    enc, dec = policy.encoder, policy.decoder
    x_enc = np.zeros(enc.input_size, dtype=np.float32)  # type: ignore[union-attr,arg-type]
    x_dec = np.zeros(dec.input_size, dtype=np.float32)  # type: ignore[arg-type]
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        enc.run(x_enc)  # type: ignore[union-attr]
    parts["encoder"] = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n):
        dec.run(x_dec)
    parts["decoder"] = (time.perf_counter() - t0) / n
    us = np.asarray(step_times) * 1e6
    parts["observations+encoder input"] = us.mean() / 1e6 - parts["encoder"] - parts["decoder"]
    print(f"policy step (observations + encoder + decoder), {len(us)} ticks: mean {us.mean():.1f} µs, "
          f"p50 {np.percentile(us, 50):.1f} µs, p99 {np.percentile(us, 99):.1f} µs")
    print("  " + ", ".join(f"{k} {v * 1e6:.1f} µs" for k, v in parts.items()))
    rate = 1e6 / us.mean()
    print(f"  {rate:,.0f} policy ticks/s (target >= 1,000: {'met' if rate >= 1000 else 'NOT met'})")


if __name__ == "__main__":
    main()
