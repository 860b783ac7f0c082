"""``motionref simulate``: every motion of a dataset through the PD simulation, as fast as possible.

Each motion starts on its first frame (robot initialised to that pose and velocity) and runs to
its end (one 50 Hz tick per frame); the result is a `MotionSimReport`. ``jobs > 1`` / Ray simulate
motions in parallel (`motionref.executor`), one simulator per process. ``record`` writes each
simulated motion — measured joints, measured root, bodies by FK — into the stack's recorder
layout ``<record_dir>/recorded_motion/YYYYMMDD/<name>_HHMMSS/``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime
from functools import lru_cache, partial
from pathlib import Path

import numpy as np

from motionref.datasets import BatchOptions, Outcome, run_motions
from motionref.io.folder import load_motion
from motionref.motion import FPS, Motion
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints
from motionref.runtime.recorder import save_recorded_motion, take_folder, unique_folder
from motionref.sim.contacts import ContactMonitor
from motionref.sim.report import MotionSimReport, analyze, mark_infeasible
from motionref.sim.simulator import Feedforward, Harness, Simulator
from motionref.sim.trace import SimTrace, simulate_motion
from motionref.validate.physical import start_pose_finding


@dataclass(frozen=True)
class SimOptions:
    """Options of a simulation run.

    Attributes:
        harness: ``reference`` (default), ``band`` or ``none``.
        feedforward: ``bias`` (gravity/Coriolis feedforward, default) or ``none``.
        model_path: a G1 MJCF instead of the bundled model.
        contacts: monitor contacts and self-collisions.
    """

    harness: Harness = "reference"
    feedforward: Feedforward = "bias"
    model_path: str | None = None
    contacts: bool = True


@lru_cache(maxsize=4)
def _simulator(options: SimOptions) -> tuple[Simulator, ContactMonitor | None]:
    """One simulator (and monitor) per process and option set, reused across motions."""
    sim = Simulator(model_path=options.model_path, feedforward=options.feedforward, harness=options.harness)
    monitor = ContactMonitor(sim.model, sim.root_body) if options.contacts else None
    return sim, monitor


def run_one(
    motion: Motion, options: SimOptions, publisher: object | None = None
) -> tuple[MotionSimReport, SimTrace]:
    """Simulate one motion; returns its report and trace.

    A reference whose first frame is no pose to start from (`start_pose_finding`: pelvis tilted
    past 60 deg, or upside down) is reported infeasible, whatever the simulated robot did.
    """
    sim, monitor = _simulator(options)
    sim.set_harness(options.harness)
    trace = simulate_motion(motion, sim, monitor=monitor, publisher=publisher)
    notes = list(sim.notes) + [f"harness {options.harness}, feedforward {options.feedforward}"]
    root_pos = motion.root_pos
    report = analyze(trace, notes, None if root_pos is None else np.asarray(root_pos)[:, 2])
    root_quat = motion.root_quat
    start = None if root_quat is None else start_pose_finding(np.asarray(root_quat))
    if start is not None:
        mark_infeasible(report, start.message)
    return report, trace


def _run_for_pool(motion: Motion, options: SimOptions, keep_trace: bool) -> tuple[MotionSimReport, SimTrace | None]:
    report, trace = run_one(motion, options)
    return report, (trace if keep_trace else None)


def simulate_folder(folder: Path, options: SimOptions, keep_trace: bool = False) -> tuple[MotionSimReport, SimTrace | None]:
    """Load one motion folder and simulate it (raises `MotionFormatError` when it does not load)."""
    return _run_for_pool(load_motion(folder), options, keep_trace)


def simulate_dataset(
    motions: Sequence[Motion],
    options: SimOptions = SimOptions(),
    batch: BatchOptions = BatchOptions(),
    on_done: Callable[[str], None] | None = None,
    *,
    keep_traces: bool = False,
    publisher: object | None = None,
) -> list[tuple[MotionSimReport, SimTrace | None]]:
    """Simulate every motion (in order) on `motionref.executor.run_batch` (``publisher``, which
    streams from this process, forces one job here); raises `RuntimeError` when one fails."""
    if publisher is not None:
        results: list[tuple[MotionSimReport, SimTrace | None]] = []
        for motion in motions:
            report, trace = run_one(motion, options, publisher)
            results.append((report, trace if keep_traces else None))
            if on_done is not None:
                on_done(motion.name)
        return results
    outcomes = _batch(_run_for_pool, motions, [m.name for m in motions], options, keep_traces, batch, on_done)
    failed = [o for o in outcomes if not o.ok]
    if failed:
        raise RuntimeError(f"simulation of {failed[0].name} failed: {failed[0].error}")
    return [o.value for o in outcomes if o.value is not None]


def simulate_folders(
    folders: Sequence[Path],
    options: SimOptions = SimOptions(),
    batch: BatchOptions = BatchOptions(),
    progress: Callable[[str], None] | None = None,
    *,
    keep_traces: bool = False,
) -> list[Outcome[tuple[MotionSimReport, SimTrace | None]]]:
    """Load and simulate every motion folder on `motionref.executor.run_batch`; one outcome per
    folder in order (a motion that does not load is an outcome with an ``error``, the others run)."""
    return _batch(simulate_folder, folders, [f.name for f in folders], options, keep_traces, batch, progress)


def _batch(
    worker: Callable[..., tuple[MotionSimReport, SimTrace | None]],
    items: Sequence[Motion] | Sequence[Path],
    names: list[str],
    options: SimOptions,
    keep_traces: bool,
    batch: BatchOptions,
    progress: Callable[[str], None] | None,
) -> list[Outcome[tuple[MotionSimReport, SimTrace | None]]]:
    """``worker(item, options, keep_trace)`` for every item on the batch's executor."""
    return run_motions(partial(worker, options=options, keep_trace=keep_traces), list(items), names, batch, progress)


# ---- recording ---------------------------------------------------------------------------------
def recorded_bodies(motion: Motion) -> list[int]:
    """The bodies a recorded simulation stores: the motion's body indexes when they start at
    the root and cover all 30 or fewer bodies, else the 14 tracking bodies."""
    indexes = motion.body_indexes
    if indexes and indexes[0] == 0 and len(set(indexes)) == len(indexes):
        return list(indexes)
    return list(g1.TRACKING_BODIES)


def trace_motion(trace: SimTrace, source: Motion, info: dict | None = None) -> Motion:
    """The simulated motion of a trace: measured joints (angles, velocities) and root, FK bodies.

    Frame k is the state after tick k (the pose reached for frame k of the source motion).
    """
    a = trace.arrays()
    quats = a["base_quat"] / np.linalg.norm(a["base_quat"], axis=1, keepdims=True)
    motion = motion_from_root_and_joints(
        source.name,
        a["base_pos"],
        quats,
        g1.mujoco_to_isaaclab(a["q"]),
        fps=FPS,
        bodies=recorded_bodies(source),
    )
    motion.info = dict(info or {})
    motion.joint_vel = np.ascontiguousarray(g1.mujoco_to_isaaclab(a["dq"]))
    return motion


def record_trace(
    trace: SimTrace,
    source: Motion,
    record_dir: str | os.PathLike[str],
    *,
    started: datetime | None = None,
    info: dict | None = None,
) -> Path:
    """Write the simulated motion of ``trace`` into the recorder layout; returns the folder."""
    motion = trace_motion(trace, source, info)
    folder = unique_folder(take_folder(record_dir, source.name, started or datetime.now()))
    return save_recorded_motion(motion, folder)
