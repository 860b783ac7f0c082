"""The options many commands share, defined once: same name, same help, same default everywhere."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from motionref.cli.console import fail

Json = Annotated[bool, typer.Option("--json", help="Print exactly one JSON object on stdout (messages go to stderr).")]
Force = Annotated[bool, typer.Option("--force", help="Overwrite existing outputs (nothing is overwritten without it).")]
Precision = Annotated[int, typer.Option("--precision", min=0, max=17, help="Decimals per value (6 = upstream; 17 = exact).")]
Model = Annotated[Path | None, typer.Option("--model", help="A G1 MJCF with the 29 joints instead of the bundled model (e.g. your SONIC g1_29dof.xml).")]

Jobs = Annotated[int, typer.Option("--jobs", "-j", min=1, max=256, help="Worker processes (1 = in this process).")]
Executor = Annotated[str, typer.Option("--executor", help="process (default: --jobs worker processes) or ray.")]
RayAddress = Annotated[str | None, typer.Option("--ray-address", help="Ray cluster address for --executor ray (default: a local Ray).")]
Resume = Annotated[bool, typer.Option("--resume", help="Keep outputs already complete from an earlier run; do the rest.")]

Check = Annotated[bool, typer.Option("--check/--no-check", help="Run the physical checks and show the flagged codes on the frames.")]

HARNESS_HELP = ("reference (pelvis pulled to the reference root), band (hangs 1 m above the ground; key 9 drops it) "
                "or none. Default: reference without a policy (PD alone cannot balance), none with a policy.")
Harness = Annotated[str | None, typer.Option("--harness", help=HARNESS_HELP)]
Feedforward = Annotated[str, typer.Option("--feedforward", help="bias: add gravity/Coriolis (qfrc_bias) to the PD torque; none: PD alone.")]
ZmqOut = Annotated[str | None, typer.Option("--zmq-out", help="Publish each tick on topic g1_debug, e.g. tcp://127.0.0.1:5557.")]
Record = Annotated[bool, typer.Option("--record", help="Record what was played / simulated into the stack's recorder layout.")]
RecordDir = Annotated[Path, typer.Option("--record-dir", help="Base folder of --record (recorded_motion/YYYYMMDD/... inside).")]
Realtime = Annotated[bool, typer.Option("--realtime/--no-realtime", help="Ask the OS for SCHED_FIFO scheduling in real-time runs, for a steady 50 Hz (skipped silently when not permitted; restored on exit).")]
Viewer = Annotated[bool, typer.Option("--viewer", help="With --sim: show the MuJoCo viewer when a display exists (else headless).")]


def check_choice(value: str, choices: tuple[str, ...], option: str) -> None:
    """Exit 2 unless ``value`` is one of ``choices``."""
    if value not in choices:
        fail(f"{option} must be one of {', '.join(choices)} (got {value!r})")


def harness_or_default(harness: str | None, *, with_policy: bool) -> str:
    """The one harness rule: the given one, else reference without a policy and none with one."""
    return harness if harness is not None else ("none" if with_policy else "reference")
