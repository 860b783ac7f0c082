"""motionref against the deployment stack's own C++ (reader, FK, velocities), side by side.

    python benchmarks/bench_vs_stack.py --oracle-dir DIR [--motions 100] [--repeat 3] [--dataset DS]
                                        [--xml MODEL] [--check]

``DIR`` holds the two small programs of ``../shared/tools/oracle/`` built against the stack's
public headers (``oracle`` and ``fkbench``; how to build them is printed when they are missing,
and the run then exits 0). Each repetition runs the C++ side and then motionref's on the same
dataset (``DS``, or ``--motions`` synthetic motions of 250-749 frames written to a temporary
folder), interleaved, single thread (BLAS threads pinned to 1), and the best of ``--repeat`` is
compared:

- load: the stack's ``MotionDataReader::ReadFromCSV`` (``LOADTIME_S``) vs `load_dataset`;
- FK: ``MotionSequence::ComputeFK`` with ``RobotFK`` on every motion (``FK_FRAMES``) vs
  `forward_kinematics_many` over the whole dataset (each motion's body indexes, root pose from
  column group 0);
- filtered velocities: ``ComputeGlobalVelocities(true)`` (``VEL_FRAMES``) vs `body_velocities_many`
  over all motions.

Prints frames/s (MB/s for the load) of each side and the ratio motionref / stack. The issue's
targets (issue 25): FK >= 1.5x, velocities >= 2x, load >= 3x. ``--check`` also dumps the stack's
FK and velocities (``%.9f``) and prints motionref's largest difference to them (exact to the
stack: within 2e-9, the dump's rounding).
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"  # single thread, like the C++ (set before numpy loads its BLAS)

import argparse  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import motionref  # noqa: E402
from motionref import quat  # noqa: E402
from motionref.robot import g1  # noqa: E402
from motionref.robot.kinematics import (  # noqa: E402
    body_velocities,
    body_velocities_many,
    forward_kinematics_many,
    motion_from_root_and_joints,
)
from motionref.robot.model import BUNDLED_MODEL_PATH, KinematicTree, load_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
ORACLE = SHARED / "tools" / "oracle"
SONIC_XML = SHARED / "reference" / "g1" / "g1_29dof.xml"
TARGETS = {"load": 3.0, "FK": 1.5, "velocities": 2.0}

BUILD_HELP = f"""\
The stack's programs are not built (looked for {{stack}}/oracle and {{stack}}/fkbench).
Build them (about 35 s, C++17 standard library only) from {ORACLE}:

    # upstream = NVlabs/GR00T-WholeBodyControl, folder gear_sonic_deploy/src/g1/g1_deploy_onnx_ref/
    # copy its include/ (motion_data_reader.hpp, fk.hpp, policy_parameters.hpp, math_utils.hpp,
    # xml.h, robot_parameters.hpp, utils.hpp) and src/fk.cpp into a scratch folder U/
    g++ -O2 -std=c++17 -IU/include -o DIR/oracle {ORACLE}/oracle.cpp
    g++ -O2 -std=c++17 -IU/include -IU/src -o DIR/fkbench {ORACLE}/fkbench.cpp U/src/fk.cpp

then run: python benchmarks/bench_vs_stack.py --oracle-dir DIR
(nothing of the stack goes into motionref; the programs are a yardstick only)"""


def smooth_motion(name: str, frames: int, rng: np.random.Generator) -> motionref.Motion:
    """A motion of the stack's format: smooth random root and joints, FK bodies, velocities."""
    t = np.arange(frames) / 50.0
    root_pos = np.cumsum(rng.normal(0, 0.005, (frames, 3)), axis=0) + [0.0, 0.0, 0.78]
    root_quat = quat.mul(quat.from_rotvec(t[:, None] * rng.normal(0, 0.5, 3)), quat.normalize(rng.normal(size=4)))
    lower, upper = g1.JOINT_LIMITS_ISAACLAB[:, 0], g1.JOINT_LIMITS_ISAACLAB[:, 1]
    phase, omega = rng.uniform(0, 6.3, 29), rng.uniform(0.5, 4.0, 29)
    joints = (lower + upper) / 2 + 0.8 * (upper - lower) / 2 * np.sin(omega * t[:, None] + phase)
    return motion_from_root_and_joints(name, root_pos, root_quat, joints)


def make_dataset(folder: Path, count: int) -> None:
    rng = np.random.default_rng(25)
    motions = [smooth_motion(f"motion_{i:04d}", int(rng.integers(250, 750)), rng) for i in range(count)]
    motionref.save_dataset(motions, folder)


def dataset_megabytes(folder: Path) -> float:
    return sum(f.stat().st_size for f in folder.rglob("*.csv")) / 1e6


def run_stack(program: Path, args: list[str]) -> dict[str, tuple[float, ...]]:
    """Run one C++ program; its ``KEY value...`` stderr lines as numbers."""
    done = subprocess.run([str(program), *args], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{program.name} failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    out = {}
    for line in done.stderr.splitlines():
        match = re.fullmatch(r"([A-Z_]+)((?: [-+0-9.eE]+)+)", line.strip())
        if match:
            out[match.group(1)] = tuple(float(x) for x in match.group(2).split())
    return out


def fk_inputs(motions: list[motionref.Motion]) -> dict[tuple[int, ...], list[int]]:
    """Motion indexes grouped by body set (the stack writes each motion's body_part_indexes)."""
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, m in enumerate(motions):
        if m.joint_pos is None or m.body_pos is None or m.body_quat is None or m.num_joints != 29:
            continue
        groups.setdefault(tuple(m.body_indexes or g1.TRACKING_BODIES), []).append(i)
    return groups


def motionref_side(dataset: Path, tree: KinematicTree) -> dict[str, float]:
    """Seconds for load, FK (all motions) and filtered velocities, and the frame count."""
    start = time.perf_counter()
    motions = motionref.load_dataset(dataset, skip_invalid=True, workers=1)
    load_s = time.perf_counter() - start
    groups = fk_inputs(motions)
    frames = sum(motions[i].frames for idx in groups.values() for i in idx)
    for bodies in groups:  # the FK plans are built once per tree and body set, like RobotFK's parse
        forward_kinematics_many([(np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.zeros((1, 29)))], list(bodies), tree)
    start = time.perf_counter()
    results: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for bodies, idx in groups.items():
        batch = [(motions[i].body_pos[:, 0], motions[i].body_quat[:, 0], motions[i].joint_pos) for i in idx]
        results.update(zip(idx, forward_kinematics_many(batch, list(bodies), tree), strict=True))
    fk_s = time.perf_counter() - start
    start = time.perf_counter()
    body_velocities_many(list(results.values()), "filtered")
    vel_s = time.perf_counter() - start
    return {"load": load_s, "FK": fk_s, "velocities": vel_s, "frames": frames}


def check_exact(dataset: Path, dump: Path, tree: KinematicTree) -> float:
    """Largest difference between motionref's FK + velocities and the stack's ``%.9f`` dump."""
    motions = motionref.load_dataset(dataset, skip_invalid=True, workers=1)
    worst = 0.0
    for bodies, idx in fk_inputs(motions).items():
        batch = [(motions[i].body_pos[:, 0], motions[i].body_quat[:, 0], motions[i].joint_pos) for i in idx]
        for i, (pos, rot) in zip(idx, forward_kinematics_many(batch, list(bodies), tree), strict=True):
            lin, ang = body_velocities(pos, rot, "filtered")
            folder = dump / motions[i].name
            for name, ours in (("body_pos", pos), ("body_quat", rot), ("body_lin_vel", lin), ("body_ang_vel", ang)):
                theirs = np.loadtxt(folder / f"{name}.csv", delimiter=",", ndmin=2).reshape(ours.shape)
                worst = max(worst, float(np.abs(ours - theirs).max()))
    return worst


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stack", "--oracle-dir", dest="stack", type=Path,
                        help="folder with the built oracle and fkbench programs")
    parser.add_argument("--dataset", type=Path, help="a dataset folder (default: synthetic motions)")
    parser.add_argument("--motions", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--xml", type=Path, help="the MJCF both sides use (default: the SONIC model)")
    parser.add_argument("--check", action="store_true", help="also compare to the stack's FK dump")
    args = parser.parse_args(argv)

    stack = args.stack
    if stack is None or not (stack / "oracle").is_file() or not (stack / "fkbench").is_file():
        print(BUILD_HELP.format(stack=stack if stack is not None else "DIR"))
        return 0
    xml = args.xml or (SONIC_XML if SONIC_XML.is_file() else BUNDLED_MODEL_PATH)
    tree = KinematicTree.from_model(load_model(xml))  # the MJCF's written rest rotations, as the stack

    with tempfile.TemporaryDirectory(prefix="bench_vs_stack_") as scratch:
        dataset = args.dataset
        if dataset is None:
            dataset = Path(scratch) / "dataset"
            make_dataset(dataset, args.motions)
        megabytes = dataset_megabytes(dataset)
        best: dict[str, dict[str, float]] = {"stack": {}, "motionref": {}}
        frames = {"stack": 0.0, "motionref": 0.0}
        for _ in range(args.repeat):  # interleaved: the stack, then motionref, each repetition
            loaded = run_stack(stack / "oracle", [str(dataset)])
            fk = run_stack(stack / "fkbench", [str(dataset), str(xml)])
            stack_s = {"load": loaded["LOADTIME_S"][0], "FK": fk["FK_FRAMES"][1], "velocities": fk["VEL_FRAMES"][1]}
            frames["stack"] = fk["FK_FRAMES"][0]
            ours = motionref_side(dataset, tree)
            frames["motionref"] = ours["frames"]
            for side, seconds in (("stack", stack_s), ("motionref", ours)):
                for work in TARGETS:
                    best[side][work] = min(best[side].get(work, float("inf")), seconds[work])
        print(f"dataset: {dataset} ({megabytes:.0f} MB of CSV), best of {args.repeat} interleaved runs, "
              f"model {xml}")
        if frames["stack"] != frames["motionref"]:
            print(f"note: frames differ (stack {frames['stack']:.0f}, motionref {frames['motionref']:.0f})")
        print(f"{'work':12s} {'stack':>16s} {'motionref':>16s} {'ratio':>7s} {'target':>7s}")
        for work, target in TARGETS.items():
            if work == "load":
                rates = {side: megabytes / best[side][work] for side in best}
                unit = "MB/s"
            else:
                rates = {side: frames[side] / best[side][work] for side in best}
                unit = "frames/s"
            ratio = rates["motionref"] / rates["stack"]
            print(f"{work:12s} {rates['stack']:>11,.0f} {unit:<4s} {rates['motionref']:>11,.0f} {unit:<4s}"
                  f" {ratio:6.2f}x {target:5.1f}x {'ok' if ratio >= target else 'BELOW'}")
        if args.check:
            dump = Path(scratch) / "dump"
            run_stack(stack / "fkbench", [str(dataset), str(xml), str(dump)])
            worst = check_exact(dataset, dump, tree)
            print(f"FK + velocities vs the stack's %.9f dump: largest difference {worst:.2e} "
                  f"({'ok' if worst <= 2e-9 else 'ABOVE'} 2e-9)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
