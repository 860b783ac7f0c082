"""Mutation fuzzing of every parser that reads untrusted files.

    python -m tests.fuzz --minutes 10        # a long run
    python -m tests.fuzz --inputs 10000      # the CI budget

Each target starts from valid seed files and feeds random mutations (bit flips, byte insertions,
interesting tokens, truncations, duplicated chunks) to one parser; one input in eight instead comes
from a hostile generator (`HOSTILE`: long and unclosed lines, wrapped numpy prints, huge headers,
long digit runs), placed where the target reads it. Every input must end in a
result or a *clear* error (the exception types the target documents) — never another exception
(a traceback for the user), a hang (an input over the per-input time budget, finished or interrupted) or a file written outside the target's
output folder. The run prints the count of each outcome and exits 1 if any input misbehaved.
"""

from __future__ import annotations

import argparse
import io
import os
import pickle
import random
import shutil
import signal
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import joblib
import numpy as np

from motionref.io.folder import MotionFormatError, MotionIOError
from motionref.io.limits import ResourceLimitError
from motionref.io.metadata import parse_metadata
from motionref.io.names import UnsafeNameError
from motionref.io.safe_pickle import PickleLoadError, UnsafePickleError
from motionref.io.table import format_rows, read_table

TOKENS = [b"nan", b"inf", b"-", b"1e999", b"1e-320", b"0x1p3", b'"', b",", b"\n", b"\r\n", b"\x00", b"abc",
          b"\xff\xfe", b"[", b"]", b"Body part indexes:", b"99999999999", b"..", b"/", b"\t", b" "]


class FuzzTimeout(Exception):
    """An input took longer than the per-input limit."""


@dataclass
class Target:
    """One parser under test: seed inputs and a runner that raises only ``clear`` exceptions."""

    name: str
    seeds: list[bytes]
    run: Callable[[bytes, Path], object]
    clear: tuple[type[BaseException], ...] = ()
    hostile: Callable[[bytes], bytes] | None = None
    """Places a hostile generator's text in this target's input (None: the target gets none)."""


@dataclass
class Report:
    counts: dict[str, Counter[str]] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def add(self, target: str, outcome: str, detail: str | None = None) -> None:
        self.counts.setdefault(target, Counter())[outcome] += 1
        if detail is not None and len(self.failures) < 20:
            self.failures.append(f"[{target}] {outcome}: {detail}")

    @property
    def bad(self) -> int:
        return sum(c[o] for c in self.counts.values() for o in ("traceback", "hang", "slow", "escape"))

    def total(self) -> int:
        return sum(sum(c.values()) for c in self.counts.values())


def mutate(data: bytes, rng: random.Random) -> bytes:
    """A random mutation of ``data`` (one to four edits)."""
    buf = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(6)
        pos = rng.randrange(len(buf) + 1)
        if op == 0 and buf:  # flip a bit
            i = rng.randrange(len(buf))
            buf[i] ^= 1 << rng.randrange(8)
        elif op == 1:  # insert a token
            buf[pos:pos] = rng.choice(TOKENS)
        elif op == 2 and buf:  # delete a span
            buf[pos : pos + rng.randint(1, 16)] = b""
        elif op == 3:  # truncate
            del buf[pos:]
        elif op == 4 and buf:  # duplicate a chunk
            start = rng.randrange(len(buf))
            chunk = buf[start : start + rng.randint(1, 64)]
            buf[pos:pos] = chunk * rng.randint(1, 3)
        else:  # random bytes
            buf[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
    return bytes(buf)


# ---------------------------------------------------------------------------------------------
# hostile generators: inputs a mutation rarely reaches (long, unclosed, wrapped, wide)
# ---------------------------------------------------------------------------------------------


def _numbers(rng: random.Random, count: int) -> list[bytes]:
    return [str(rng.randrange(10 ** rng.randint(1, 3))).encode() for _ in range(count)]


def gen_unclosed_index_line(rng: random.Random) -> bytes:
    """An index list without its ``]`` (the pattern it replaced never finished at 30 numbers)."""
    sep = rng.choice([b" ", b"  ", b", ", b","])
    return b"[" + sep.join(_numbers(rng, rng.randint(20, 2000))) + rng.choice([b"", b" ", b",", b"\r"])


def gen_wrapped_numpy_print(rng: random.Random) -> bytes:
    """numpy's print of a long index array: wrapped onto several lines, maybe cut short."""
    text = str(np.arange(rng.randint(20, 400))).encode()
    if rng.random() < 0.3:
        text = text[: rng.randrange(len(text))]
    return text


def gen_long_line(rng: random.Random) -> bytes:
    """One long line: a digit run (a 4300-digit ``int()`` refuses), a number followed by junk,
    or blanks; up to 60 kB."""
    n = rng.choice([5000, 20_000, 60_000])
    kind = rng.randrange(4)
    if kind == 0:
        return b"1" * n + b"x"
    if kind == 1:
        return b"0e-" + b"1" * n
    if kind == 2:
        return b"[" + b" " * n + b"1"
    return b"\n" * (n // 10) + b"  joint_pos: (" + b"1, " * (n // 10)


def gen_huge_header(rng: random.Random) -> bytes:
    """A header line far wider than any row limit, then one short row."""
    cols = rng.choice([10_001, 30_000])
    return b",".join(b"c%d" % i for i in range(cols)) + b"\n" + b",".join([b"0.5"] * rng.randint(1, 40)) + b"\n"


HOSTILE: list[Callable[[random.Random], bytes]] = [gen_unclosed_index_line, gen_wrapped_numpy_print, gen_long_line,
                                                   gen_huge_header]


def _as_metadata(text: bytes) -> bytes:
    return b"Metadata for: m\n" + b"=" * 30 + b"\n\nBody part indexes:\n" + text + b"\n\nTotal timesteps: 6\n"


def _as_csv(text: bytes) -> bytes:
    return text if b"\n" in text[:-1] else b"h\n" + text + b"\n"


def _as_folder(text: bytes) -> bytes:
    seed = _folder_seed()
    head, _, _ = seed.partition(b"@@metadata.txt\n")
    if text.startswith(b"c0,"):  # a huge header: on a CSV of the folder
        return seed.replace(b"@@joint_pos.csv\nh\n", b"@@joint_pos.csv\n" + text.partition(b"\n")[0] + b"\n")
    return head + b"@@metadata.txt\n" + _as_metadata(text)


# ---------------------------------------------------------------------------------------------
# targets
# ---------------------------------------------------------------------------------------------


def _csv_seeds() -> list[bytes]:
    rng = np.random.default_rng(0)
    seeds = []
    for rows, cols in ((5, 29), (3, 12), (4, 3)):
        header = ",".join(f"c{i}" for i in range(cols)).encode() + b"\n"
        seeds.append(header + format_rows(rng.normal(size=(rows, cols)), 6))
    seeds.append(seeds[0].replace(b"\n", b"\r\n"))
    return seeds


def _run_csv(data: bytes, tmp: Path) -> object:
    path = tmp / "joint_pos.csv"
    path.write_bytes(data)
    table = read_table(path)
    assert table.reader.frames >= -1
    return table


def _metadata_seeds() -> list[bytes]:
    return [b"Metadata for: m\n" + b"=" * 30 + b"\n\nBody part indexes:\n[ 0  4 10 18]\n\nTotal timesteps: 40\n",
            b"Body part indexes:\n[0]\n"]


def _run_metadata(data: bytes, tmp: Path) -> object:
    return parse_metadata(data.decode("utf-8", errors="replace"))


def _folder_seed() -> bytes:
    """A motion folder packed as one blob: files separated by a marker line."""
    rng = np.random.default_rng(1)
    q = rng.normal(size=(6, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    parts = {
        "joint_pos.csv": b"h\n" + format_rows(rng.normal(size=(6, 29)), 6),
        "body_pos.csv": b"h\n" + format_rows(rng.normal(size=(6, 6)), 6),
        "body_quat.csv": b"h\n" + format_rows(q.reshape(6, 8), 6),
        "metadata.txt": b"Body part indexes:\n[0 4]\n",
    }
    return b"".join(b"@@" + name.encode() + b"\n" + body for name, body in parts.items())


def _run_folder(data: bytes, tmp: Path) -> object:
    from motionref.validate import validate_folder

    folder = tmp / "motion"
    folder.mkdir()
    for chunk in data.split(b"@@")[1:]:
        name, _, body = chunk.partition(b"\n")
        safe = name.decode("ascii", errors="replace")
        if safe in ("joint_pos.csv", "joint_vel.csv", "body_pos.csv", "body_quat.csv", "metadata.txt"):
            (folder / safe).write_bytes(body)
    report = validate_folder(folder)
    try:
        from motionref.io.folder import load_motion

        load_motion(folder)
    except MotionFormatError:
        pass
    return report


def _pickle_seeds() -> list[bytes]:
    rng = np.random.default_rng(2)
    entry = {
        "joint_pos": rng.normal(size=(3, 29)).astype(np.float32),
        "joint_vel": rng.normal(size=(3, 29)).astype(np.float32),
        "body_pos_w": rng.normal(size=(3, 1, 3)).astype(np.float32),
        "body_quat_w": np.tile(np.array([1, 0, 0, 0], np.float32), (3, 1, 1)),
        "body_lin_vel_w": np.zeros((3, 1, 3), np.float32),
        "body_ang_vel_w": np.zeros((3, 1, 3), np.float32),
        "_body_indexes": np.array([0]),
        "time_step_total": np.int64(3),
    }
    seeds = []
    for protocol in (2, 4):
        seeds.append(pickle.dumps({"m": entry, "../x": entry}, protocol=protocol))
    buf = io.BytesIO()
    joblib.dump({"m": entry}, buf)
    seeds.append(buf.getvalue())
    return seeds


def _run_pickle(data: bytes, tmp: Path) -> object:
    from motionref.formats.sonic_pkl import SourceError, convert_sonic_pickle

    path = tmp / "in.pkl"
    path.write_bytes(data)
    try:
        return convert_sonic_pickle(path, tmp / "out", force=True)
    except SourceError:
        raise
    except (UnsafePickleError, PickleLoadError):
        raise


def default_targets() -> list[Target]:
    from motionref.errors import SourceError

    clear_pickle = (UnsafePickleError, PickleLoadError, SourceError, MotionIOError, UnsafeNameError,
                    ResourceLimitError)
    targets = [
        Target("csv", _csv_seeds(), _run_csv, hostile=_as_csv),
        Target("metadata", _metadata_seeds(), _run_metadata, hostile=_as_metadata),
        Target("folder", [_folder_seed()], _run_folder, hostile=_as_folder),
        Target("sonic-pkl", _pickle_seeds(), _run_pickle, clear_pickle),
    ]
    targets.extend(_importer_targets())
    return targets


def _importer_targets() -> list[Target]:
    """One target per importer, seeded with files its own exporter writes for a small motion."""
    from motionref.formats import (
        beyondmimic_npz,
        bones_csv,
        gmr_pkl,
        lafan_csv,
        phc_pkl,
        qpos,
        read_file,
    )
    from motionref.formats.common import ImportOptions, SourceError
    from motionref.generate import generate
    from motionref.robot.kinematics import KinematicsError

    motion = generate("wave", seconds=3.0, seed=0, name="seed")
    motion = motion.copy(**{k: v[::10] for k, v in motion.arrays().items()})  # small seeds: 15 frames
    clear = (SourceError, UnsafePickleError, PickleLoadError, MotionIOError, UnsafeNameError,
             ResourceLimitError, KinematicsError)
    writers = {
        "beyondmimic-npz": (beyondmimic_npz.write, ".npz", False),
        "qpos": (qpos.write, ".npz", False),
        "lafan-csv": (lafan_csv.write, ".csv", False),
        "bones-csv": (bones_csv.write, ".csv", False),
        "gmr-pkl": (gmr_pkl.write, ".pkl", False),
        "phc-pkl": (phc_pkl.write, ".pkl", True),
    }
    targets = []
    with tempfile.TemporaryDirectory() as tmp:
        for fmt, (write, ext, takes_list) in writers.items():
            path = Path(tmp) / f"seed{ext}"
            write([motion] if takes_list else motion, path)
            seed_bytes = path.read_bytes()

            def run(data: bytes, work: Path, fmt: str = fmt, ext: str = ext) -> object:
                path = work / f"input{ext}"
                path.write_bytes(data)
                return read_file(path, fmt, ImportOptions())

            targets.append(Target(fmt, [seed_bytes], run, clear, _as_csv if ext == ".csv" else None))
    return targets


# ---------------------------------------------------------------------------------------------
# the loop
# ---------------------------------------------------------------------------------------------


def _alarm(_signum: int, _frame: object) -> None:
    raise FuzzTimeout


def _snapshot(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def run_fuzz(
    inputs: int | None = None,
    seconds: float | None = None,
    seed: int = 0,
    time_limit: float = 2.0,
    targets: list[Target] | None = None,
) -> Report:
    """Fuzz ``targets`` round-robin for ``inputs`` inputs or ``seconds`` of wall time.

    ``time_limit`` is the budget per input: an input still running then is interrupted
    (``hang``); one that finished after it is ``slow``. Both are failures.
    """
    rng = random.Random(seed)
    targets = targets or default_targets()
    report = Report()
    sandbox = Path(tempfile.mkdtemp(prefix="motionref_fuzz_"))
    outside = sandbox / "outside"
    outside.mkdir()
    use_alarm = hasattr(signal, "setitimer")
    old_handler = signal.signal(signal.SIGALRM, _alarm) if use_alarm else None
    deadline = time.monotonic() + seconds if seconds else None
    count = 0
    try:
        while True:
            if inputs is not None and count >= inputs:
                break
            if deadline is not None and time.monotonic() > deadline:
                break
            target = targets[count % len(targets)]
            count += 1
            if target.hostile is not None and rng.random() < 1 / 8:
                data = target.hostile(rng.choice(HOSTILE)(rng))
            else:
                data = mutate(rng.choice(target.seeds), rng)
            work = outside / "work"
            work.mkdir()
            before = _snapshot(sandbox)
            outcome, detail = "ok", None
            started = time.monotonic()
            try:
                if use_alarm:
                    signal.setitimer(signal.ITIMER_REAL, time_limit)
                target.run(data, work)
            except FuzzTimeout:
                outcome, detail = "hang", repr(data[:80])
            except target.clear:
                outcome = "clear_error"
            except Exception:  # noqa: BLE001 - anything else is a finding of the fuzzer
                outcome, detail = "traceback", traceback.format_exc(limit=3).strip().splitlines()[-1] + f" <- {data[:80]!r}"
            finally:
                if use_alarm:
                    signal.setitimer(signal.ITIMER_REAL, 0)
            elapsed = time.monotonic() - started
            if outcome != "hang" and elapsed > time_limit:
                outcome, detail = "slow", f"{elapsed:.1f} s <- {data[:80]!r}"
            after = _snapshot(sandbox)
            escaped = {p for p in after - before if not p.startswith("outside/work")}
            if escaped:
                outcome, detail = "escape", f"wrote {sorted(escaped)[:3]}"
            report.add(target.name, outcome, detail)
            shutil.rmtree(work, ignore_errors=True)
            for stray in escaped:
                p = sandbox / stray
                if p.is_dir():
                    shutil.rmtree(p, ignore_errors=True)
                elif p.exists():
                    p.unlink()
    finally:
        if use_alarm and old_handler is not None:
            signal.signal(signal.SIGALRM, old_handler)
        shutil.rmtree(sandbox, ignore_errors=True)
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.fuzz", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=None, help="run for this long")
    parser.add_argument("--inputs", type=int, default=None, help="run this many inputs (default 10000)")
    parser.add_argument("--seed", type=int, default=int(os.environ.get("MOTIONREF_FUZZ_SEED", "0")))
    parser.add_argument("--time-limit", type=float, default=2.0, help="seconds per input: an input over it is a failure (hang or slow)")
    args = parser.parse_args(argv)
    inputs = args.inputs if args.inputs is not None or args.minutes else 10_000
    report = run_fuzz(inputs=inputs, seconds=None if args.minutes is None else args.minutes * 60,
                      seed=args.seed, time_limit=args.time_limit)
    for name, counter in report.counts.items():
        print(f"{name:<14} " + "  ".join(f"{k}={v}" for k, v in sorted(counter.items())))
    print(f"total inputs: {report.total()}, misbehaving: {report.bad}")
    for line in report.failures:
        print("  " + line)
    return 1 if report.bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
