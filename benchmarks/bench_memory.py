"""Peak memory of a library: ``fk``, ``convert``, ``export``, ``serve`` and ``iter_dataset`` over
20,000 clips against 1,000 (issue 25: a 142k-clip library on a 24 GiB machine).

    python benchmarks/bench_memory.py [--clips 20000 1000] [--jobs 2] [--frames 50 150]
                                      [--commands fk,convert,serve,iter_dataset] [--keep DIR]

Writes each library directly (a dozen generated template motions of ``--frames`` 50 Hz frames,
their files' bytes copied into one folder per clip; for ``convert`` one MuJoCo qpos ``.npz`` per
clip), then runs every command on the smaller and the larger library one after the other (the
two sides of a ratio interleaved, so a loaded machine slows both alike), each in its own process:

- ``fk``, ``convert``, ``export --to qpos``: the command line, ``--jobs N`` (worker processes);
- ``serve``: a `WebViewer` on a free port; a websocket client connects (the page's state is sent
  to it), five motions across the library are shown (`WebViewer.select`), then it stops;
- ``iter_dataset``: ``for m in motionref.iter_dataset(DATA)`` touching every motion's arrays.

Peak RSS is of the whole process tree: every 20 ms the VmRSS of the command's process and of
all its descendants is read from ``/proc`` and summed (``tree peak``); each process's own VmHWM
(its peak, read while it runs) is also kept and summed (``sum of peaks``: an upper bound, the
processes need not peak at once). ``ru_maxrss`` of children is not used: a forked worker inherits
its parent's. Throughput is clips per second of the whole command (start-up included; for
``serve`` the listing and the five switches). Prints one line per command and size, then the
ratio peak(larger) / peak(smaller) per command (acceptance: at most 2).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

TEMPLATES = 12
KINDS = ("stand", "squat", "wave", "step-in-place")
COMMANDS = ("fk", "convert", "export", "serve", "iter_dataset")


# ---- the libraries ---------------------------------------------------------------------------------
def templates(frames: tuple[int, int], seed: int = 0) -> list[tuple[dict[str, bytes], bytes]]:
    """(motion folder files, qpos .npz bytes) of ``TEMPLATES`` generated motions."""
    from motionref.formats import get
    from motionref.generate import MIN_SECONDS, generate
    from motionref.io.folder import motion_files

    rng = np.random.default_rng(seed)
    made = []
    work = Path(tempfile.mkdtemp(prefix="bench_memory_tmpl_"))
    try:
        for i in range(TEMPLATES):
            kind = KINDS[i % len(KINDS)]
            count = int(rng.integers(frames[0], frames[1] + 1))
            motion = generate(kind, seconds=max(count / 50.0, MIN_SECONDS[kind]), seed=i, name=f"t{i}")
            if motion.frames > count:  # a kind with a longer minimum: its first frames
                motion = motion.copy(**{k: v[:count].copy() for k, v in motion.arrays().items()})
            npz = work / f"t{i}.npz"
            get("qpos").write([motion], npz)
            made.append((motion_files(motion), npz.read_bytes()))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return made


def write_library(root: Path, clips: int, made: list[tuple[dict[str, bytes], bytes]]) -> tuple[Path, Path]:
    """``root/data`` (one motion folder per clip) and ``root/qpos`` (one .npz per clip)."""
    data, qpos = root / "data", root / "qpos"
    data.mkdir(parents=True)
    qpos.mkdir(parents=True)
    for i in range(clips):
        files, npz = made[i % len(made)]
        folder = data / f"clip_{i:06d}"
        os.mkdir(folder)
        for name, payload in files.items():
            with open(folder / name, "wb") as fh:
                fh.write(payload)
        with open(qpos / f"clip_{i:06d}.npz", "wb") as fh:
            fh.write(npz)
    return data, qpos


# ---- measuring a process tree ----------------------------------------------------------------------
def _status(pid: int) -> dict[str, int]:
    values = {}
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith(("VmRSS:", "VmHWM:")):
                    key, value = line.split(":", 1)
                    values[key] = int(value.split()[0]) * 1024
    except OSError:
        pass
    return values


def _descendants(pid: int) -> list[int]:
    found, todo = [], [pid]
    while todo:
        current = todo.pop()
        found.append(current)
        try:
            for task in os.listdir(f"/proc/{current}/task"):
                with open(f"/proc/{current}/task/{task}/children") as fh:
                    todo.extend(int(c) for c in fh.read().split())
        except OSError:
            continue
    return found


@dataclass
class Measure:
    seconds: float
    tree_peak: int
    sum_of_peaks: int
    processes: int
    returncode: int


def run_measured(argv: list[str], env: dict[str, str], interval: float = 0.02) -> Measure:
    """Run ``argv``; the peak of its process tree's summed VmRSS, polled every ``interval`` s."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    tree_peak, hwm = 0, {}
    while proc.poll() is None:
        total = 0
        for pid in _descendants(proc.pid):
            status = _status(pid)
            total += status.get("VmRSS", 0)
            if "VmHWM" in status:
                hwm[pid] = max(hwm.get(pid, 0), status["VmHWM"])
        tree_peak = max(tree_peak, total)
        time.sleep(interval)
    seconds = time.perf_counter() - start
    stderr = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.returncode not in (0, 1):
        print(f"  {' '.join(argv[:4])}... exited {proc.returncode}:\n{stderr[-2000:]}", file=sys.stderr)
    return Measure(seconds, tree_peak, sum(hwm.values()), len(hwm), proc.returncode)


# ---- the serve and iter_dataset children -----------------------------------------------------------
def serve_child(dataset: str) -> int:
    """Start the browser viewer, connect a websocket client, show five motions, stop."""
    import asyncio
    import threading

    import websockets

    from motionref.viz.web import WebViewer

    viewer = WebViewer(dataset, host="127.0.0.1", port=0).start()
    received = {"messages": 0, "bytes": 0}
    stop = threading.Event()

    async def client() -> None:
        async with websockets.connect(f"ws://127.0.0.1:{viewer.port}", max_size=None,
                                      subprotocols=[f"viser-v{_viser_version()}"]) as ws:
            while not stop.is_set():
                try:
                    message = await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    continue
                received["messages"] += 1
                received["bytes"] += len(message)

    thread = threading.Thread(target=lambda: asyncio.run(client()), daemon=True)
    thread.start()
    try:
        names = viewer.catalog.names
        for index in np.linspace(0, len(names) - 1, 5).astype(int):
            viewer.select(names[int(index)])
        deadline = time.monotonic() + 60
        while received["messages"] == 0 and time.monotonic() < deadline:  # the client has the page's state
            time.sleep(0.05)
        time.sleep(1.5)  # the list redraws at most once a second: let it run
    finally:
        stop.set()
        thread.join(5)
        viewer.stop()
    print(f"serve: {len(names)} motions, {received['messages']} websocket messages, {received['bytes']} bytes",
          file=sys.stderr)
    return 0


def _viser_version() -> str:
    import viser

    return viser.__version__


def iter_child(dataset: str) -> int:
    import motionref

    frames = 0
    for motion in motionref.iter_dataset(dataset):
        frames += int(motion.joint_pos.shape[0]) + int(motion.body_pos.size > 0)
    print(f"iter_dataset: {frames} frames", file=sys.stderr)
    return 0


# ---- main ------------------------------------------------------------------------------------------
def command_line(command: str, data: Path, qpos: Path, out: Path, jobs: int) -> list[str]:
    python = [sys.executable]
    if command == "fk":
        return [*python, "-m", "motionref", "fk", str(data), str(out), "--jobs", str(jobs)]
    if command == "convert":
        return [*python, "-m", "motionref", "convert", str(qpos), str(out), "--jobs", str(jobs)]
    if command == "export":
        return [*python, "-m", "motionref", "export", str(data), str(out), "--to", "qpos", "--jobs", str(jobs)]
    if command == "serve":
        return [*python, __file__, "--serve-child", str(data)]
    return [*python, __file__, "--iter-child", str(data)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, nargs=2, default=(20_000, 1_000), metavar=("LARGE", "SMALL"))
    parser.add_argument("--frames", type=int, nargs=2, default=(50, 150), metavar=("MIN", "MAX"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--commands", default=",".join(c for c in COMMANDS if c != "export"),
                        help=f"comma-separated, of {', '.join(COMMANDS)}")
    parser.add_argument("--keep", type=Path, help="write the libraries here and keep them (default: a temporary folder)")
    parser.add_argument("--serve-child", help=argparse.SUPPRESS)
    parser.add_argument("--iter-child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve_child:
        return serve_child(args.serve_child)
    if args.iter_child:
        return iter_child(args.iter_child)
    commands = [c.strip() for c in args.commands.split(",") if c.strip()]
    unknown = set(commands) - set(COMMANDS)
    if unknown:
        parser.error(f"unknown command(s): {', '.join(sorted(unknown))}")
    large, small = max(args.clips), min(args.clips)
    work = args.keep or Path(tempfile.mkdtemp(prefix="bench_memory_"))
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    try:
        made = templates(tuple(args.frames))
        libraries = {}
        for size in (small, large):
            root = work / f"lib_{size}"
            started = time.perf_counter()
            if not (root / "data").is_dir():
                shutil.rmtree(root, ignore_errors=True)
                write_library(root, size, made)
            libraries[size] = (root / "data", root / "qpos")
            print(f"library of {size} clips ({args.frames[0]}-{args.frames[1]} frames): written in "
                  f"{time.perf_counter() - started:.1f} s", flush=True)
        results: dict[tuple[str, int], Measure] = {}
        print(f"{'command':<13} {'clips':>6} {'tree peak':>10} {'sum of peaks':>13} {'procs':>5} "
              f"{'seconds':>8} {'clips/s':>8}", flush=True)
        for command in commands:
            for size in (small, large):
                data, qpos = libraries[size]
                out = work / f"out_{command}_{size}"
                shutil.rmtree(out, ignore_errors=True)
                m = run_measured(command_line(command, data, qpos, out, args.jobs), env)
                shutil.rmtree(out, ignore_errors=True)
                results[command, size] = m
                flag = "" if m.returncode in (0, 1) else f"  (exit {m.returncode})"
                print(f"{command:<13} {size:>6} {m.tree_peak / 2**20:>8.0f} MB {m.sum_of_peaks / 2**20:>10.0f} MB "
                      f"{m.processes:>5} {m.seconds:>8.1f} {size / m.seconds:>8.1f}{flag}", flush=True)
        print(f"\npeak RSS ratio {large} / {small} clips (acceptance: <= 2.0)")
        for command in commands:
            a, b = results[command, large], results[command, small]
            print(f"  {command:<13} tree peak {a.tree_peak / b.tree_peak:.2f}x   sum of peaks "
                  f"{a.sum_of_peaks / b.sum_of_peaks:.2f}x")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
