"""pickle -> motion folders: ``motionref convert`` against the upstream converter, whole commands.

    python benchmarks/bench_convert_upstream.py --upstream PATH [--motions 100] [--repeat 3]
                                                [--jobs 2] [--python PY]

``PATH`` is the upstream converter script, ``gear_sonic_deploy/reference/convert_motions.py`` of
NVlabs/GR00T-WholeBodyControl (a yardstick only: nothing of it goes into motionref). Without it
the script says how to get it and exits 0.

Makes one joblib pickle of ``--motions`` motions (250-749 frames each, float32 arrays like the
upstream's input, 14 bodies), then runs, from the shell and interleaved ``--repeat`` times, the
upstream command ``PY convert_motions.py PKL OUT`` and ``PY -m motionref convert PKL OUT`` (serial,
and with ``--jobs N`` when ``--jobs`` is given), each a fresh process (interpreter start-up and
imports count; one warm-up run of each first, bytecode cached in the scratch folder as an
installed package has it). Checks that every output tree is byte-identical to the upstream's, and prints the
best time of each command and the ratio upstream / motionref (issue 25's target: 8x).
"""

from __future__ import annotations

import argparse
import filecmp
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import joblib
import numpy as np

TARGET = 8.0
TRACKING = np.array([0, 4, 10, 18, 5, 11, 19, 9, 16, 22, 28, 17, 23, 29], dtype=np.int64)

HOW_TO_GET = """\
The upstream converter was not given (--upstream PATH). It is
gear_sonic_deploy/reference/convert_motions.py in NVlabs/GR00T-WholeBodyControl:

    git clone --depth 1 https://github.com/NVlabs/GR00T-WholeBodyControl U
    python benchmarks/bench_convert_upstream.py --upstream U/gear_sonic_deploy/reference/convert_motions.py

(or `git -C REPO show HEAD:gear_sonic_deploy/reference/convert_motions.py > convert_motions.py`;
it needs numpy and joblib; it is a yardstick only, nothing of it goes into motionref)"""


def make_pickle(path: Path, count: int, seed: int = 25) -> int:
    """``count`` upstream entries (float32, like the stack's pickles) in one joblib file; frames."""
    rng = np.random.default_rng(seed)
    data = {}
    total = 0
    for i in range(count):
        frames = int(rng.integers(250, 750))
        total += frames
        quat = rng.normal(size=(frames, 14, 4))
        quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
        data[f"motion_{i:04d}"] = {
            "joint_pos": rng.uniform(-1.5, 1.5, (frames, 29)).astype(np.float32),
            "joint_vel": rng.normal(0, 2, (frames, 29)).astype(np.float32),
            "body_pos_w": rng.uniform(-1, 1.5, (frames, 14, 3)).astype(np.float32),
            "body_quat_w": quat.astype(np.float32),
            "body_lin_vel_w": rng.normal(0, 1, (frames, 14, 3)).astype(np.float32),
            "body_ang_vel_w": rng.normal(0, 3, (frames, 14, 3)).astype(np.float32),
            "_body_indexes": TRACKING.copy(),
            "time_step_total": np.int64(frames),
        }
    joblib.dump(data, path)
    return total


def timed(command: list[str], env: dict[str, str]) -> float:
    """Seconds of one whole command (a fresh process); its failure stops the benchmark."""
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return elapsed


def differences(a: Path, b: Path) -> list[str]:
    """Files that differ between two trees (or exist in one only), byte for byte."""
    files_a = {p.relative_to(a) for p in a.rglob("*") if p.is_file()}
    files_b = {p.relative_to(b) for p in b.rglob("*") if p.is_file()}
    out = [f"only in {a.name}: {f}" for f in sorted(files_a - files_b)]
    out += [f"only in {b.name}: {f}" for f in sorted(files_b - files_a)]
    out += [f"differs: {f}" for f in sorted(files_a & files_b) if not filecmp.cmp(a / f, b / f, shallow=False)]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--upstream", type=Path, help="the upstream convert_motions.py")
    parser.add_argument("--motions", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--jobs", type=int, help="also time `motionref convert --jobs N`")
    parser.add_argument("--python", default=sys.executable, help="the interpreter both commands run on")
    args = parser.parse_args(argv)
    if args.upstream is None or not args.upstream.is_file():
        print(HOW_TO_GET)
        return 0

    with tempfile.TemporaryDirectory(prefix="bench_convert_upstream_") as scratch:
        work = Path(scratch)
        # bytecode cached, as an installed package has it (in the scratch folder, not the tree)
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = str(work / "pycache")
        pkl = work / "motions.pkl"
        frames = make_pickle(pkl, args.motions)
        commands = {"upstream": [args.python, str(args.upstream.resolve()), str(pkl)],
                    "motionref": [args.python, "-m", "motionref", "convert", str(pkl)]}
        if args.jobs:
            commands[f"motionref --jobs {args.jobs}"] = [*commands["motionref"], "--jobs", str(args.jobs)]
        for command in commands.values():  # warm-up: bytecode written, files in the page cache
            timed([*command, str(work / "warm-up")], env)
            shutil.rmtree(work / "warm-up")
        best = {side: float("inf") for side in commands}
        times: dict[str, list[float]] = {side: [] for side in commands}
        for rep in range(args.repeat):  # interleaved: every command once per repetition
            for side, command in commands.items():
                out = work / f"{side.replace(' ', '_')}_{rep}"
                elapsed = timed([*command, str(out)], env)
                times[side].append(elapsed)
                best[side] = min(best[side], elapsed)
                if side != "upstream":
                    diff = differences(work / f"upstream_{rep}", out)
                    if diff:
                        print(f"{side} output differs from the upstream's ({len(diff)} files):")
                        print("\n".join(diff[:20]))
                        return 1
                    shutil.rmtree(out)
            shutil.rmtree(work / f"upstream_{rep}", ignore_errors=True)
        size = pkl.stat().st_size / 1e6
        print(f"{args.motions} motions, {frames} frames, pickle {size:.0f} MB; {args.repeat} interleaved runs "
              "of each whole command; outputs byte-identical to the upstream's")
        print(f"{'command':22s} {'runs (s)':>24s} {'best':>7s} {'ratio':>7s}")
        for side in commands:
            runs = " ".join(f"{t:6.2f}" for t in times[side])
            ratio = best["upstream"] / best[side]
            verdict = "" if side == "upstream" else f" {'ok' if ratio >= TARGET else 'BELOW'} {TARGET:g}x"
            print(f"{side:22s} {runs:>24s} {best[side]:6.2f}s {ratio:6.2f}x{verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
