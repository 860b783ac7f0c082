"""Verify commands: ``check``, ``render``, ``view``, ``serve``, ``simulate``.

- ``check DIR [--json] [--report REPORT.html] [--model PATH]``: physical plausibility of every
  motion (`motionref.validate.physical`). Exit 0 no findings, 1 findings, 2 usage / I/O error.
- ``render DIR_OR_MOTION --out FILE``: headless rendering to .mp4 / .gif / .png
  (`motionref.viz.render`). Exit 0, 1 when motions were skipped, 2 (usage, I/O, no OpenGL backend).
- ``view DIR_OR_MOTION``: the interactive MuJoCo viewer (`motionref.viz.viewer`).
- ``serve DATASET``: the browser viewer (`motionref.viz.web`), until Ctrl-C.
- ``simulate DATASET``: every motion through the PD simulation of the G1 (`motionref.sim.simulate`);
  exit 0 when no motion has a finding, 1 otherwise, 2 usage or I/O error.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from motionref.cli.console import check_new_output
from motionref.cli.format import as_dataset
from motionref.cli.options import (
    Check,
    Executor,
    Feedforward,
    Force,
    Harness,
    Jobs,
    Json,
    Model,
    RayAddress,
    Record,
    RecordDir,
    Resume,
    ZmqOut,
    check_choice,
    harness_or_default,
)
from motionref.datasets import BatchOptions
from motionref.findings import format_frames
from motionref.jobs import render_dataset

PANEL = "Verify"



def _load_motions(path: Path) -> tuple[list[Any], list[str]]:
    """Motions of a motion folder or dataset, and messages for the ones that do not load."""
    from motionref.cli.console import run_user
    from motionref.io.folder import MotionFormatError, load_motion
    from motionref.validate.physical import motion_folders

    motions, problems = [], []
    for folder in run_user(lambda: motion_folders(path)):
        try:
            motions.append(load_motion(folder))
        except (MotionFormatError, OSError) as error:
            problems.append(f"{folder.name}: {error}")
    return motions, problems



# ---------------------------------------------------------------------------------------------
# check
# ---------------------------------------------------------------------------------------------


def check_command(
    path: Annotated[Path, typer.Argument(help="A dataset folder (one motion per subfolder), one motion folder, or any file `convert` reads.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout: {\"motions\": [{\"name\", \"findings\"}]}, every finding with its frames.")] = False,
    report: Annotated[Path | None, typer.Option("--report", help="Write a self-contained HTML report (plots, rendered frames).")] = None,
    model: Model = None,
    self_collision: Annotated[bool, typer.Option("--self-collision/--no-self-collision", help="Check link interpenetration (bundled primitive model).")] = True,
    force: Force = False, jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None,
) -> None:
    """Check that motions are physically plausible: joint limits, floor, jumps, FK, velocities, frame rate.

    Each finding has a code, a severity (error / warning), a 0-based inclusive frame range, a
    message, the measured value and the limit. A motion that does not load is a `load_error`
    finding (the others are checked). Exit 0 when no motion has findings, 1 otherwise, 2 for a
    bad path or model.
    """
    from motionref.cli.console import err, fail, load_tree, print_json, progress_bar, run_user, text
    from motionref.cli.format import motion_folders_or_fail
    from motionref.validate.physical import (
        EVERY_FINDING,
        CheckLimits,
        CheckOptions,
        check_dataset,
        every_finding,
    )

    path = as_dataset(path)
    folders = motion_folders_or_fail(path)
    tree = load_tree(model)
    if report is not None:
        check_new_output(report, force, "--report")
    # --json lists every finding with its frames; the table keeps the largest per code and a summary
    limits = EVERY_FINDING if as_json else CheckLimits()
    options = CheckOptions(model_path=model, limits=limits, self_collision=self_collision)
    with progress_bar(len(folders), "check") as advance:
        batch = run_user(lambda: BatchOptions(jobs, executor, ray_address))
        results = run_user(lambda: check_dataset(path, options, batch, advance, keep_motions=report is not None))
    checks = [c for c, _ in results]
    if report is not None:
        if report.exists() and not force:  # appeared while checking
            fail(f"{report}: already exists (use --force to overwrite)")
        from motionref.viz.report import CheckReport

        builder = CheckReport(str(path), tree=tree, model=model)
        try:
            for check, motion in results:  # shaded frames from every finding, not a summary's span
                builder.add(check, motion, None if motion is None else every_finding(check, motion, options))
            written = run_user(lambda: builder.write(report))
        finally:
            builder.close()
        err.print(f"report: {text(written)}")
    if as_json:
        print_json({"motions": [c.to_json() for c in checks]})
    else:
        _print_checks(path, checks)
    raise typer.Exit(0 if all(c.clean for c in checks) else 1)


def _print_checks(path: Path, checks: list[Any]) -> None:
    from rich.markup import escape
    from rich.table import Table

    from motionref.cli.console import out
    from motionref.motion import FPS

    table = Table(title=f"{escape(str(path))} — {len(checks)} motion(s)", title_justify="left")
    from motionref.cli.console import name_width

    table.add_column("motion", overflow="fold", min_width=name_width(c.name for c in checks))
    for col in ("frames", "duration", "errors", "warnings"):
        table.add_column(col, justify="right", no_wrap=True)
    table.add_column("codes", overflow="fold", ratio=1)
    for c in checks:
        table.add_row(escape(c.name), str(c.frames), f"{c.frames / FPS:.2f} s",
                      f"[red]{len(c.errors)}[/]" if c.errors else "0",
                      f"[yellow]{len(c.warnings)}[/]" if c.warnings else "0",
                      ", ".join(c.codes()) or "[green]clean[/]")
    out.print(table)
    for c in checks:
        if not c.findings:
            continue
        out.print(f"[bold]{escape(c.name)}[/]", highlight=False)
        for f in c.findings:
            color = "red" if f.severity == "error" else "yellow"
            where = f" ({format_frames(f.frames)})" if f.frames is not None else ""
            out.print(f"  [{color}]{f.severity}[/] {f.code}{escape(where)}: {escape(f.message)}", highlight=False)
    bad = sum(not c.clean for c in checks)
    out.print(f"[red]{bad} motion(s) with findings[/]" if bad else "[green]no findings[/]")


# ---------------------------------------------------------------------------------------------
# render
# ---------------------------------------------------------------------------------------------


def render_command(
    path: Annotated[Path, typer.Argument(help="A motion folder, or a dataset folder (all its motions, in name order).")],
    out_file: Annotated[Path, typer.Option("--out", help="Output: FILE.mp4 (H.264, 50 fps), FILE.gif or FILE.png (contact sheet) for all motions in one file, or a FOLDER (no suffix) for one file per motion (see --as).")],
    as_type: Annotated[str, typer.Option("--as", help="With --out FOLDER: the file type per motion, mp4, gif or png.")] = "mp4",
    width: Annotated[int, typer.Option("--width", min=16, max=8192, help="Image width in pixels.")] = 640,
    height: Annotated[int, typer.Option("--height", min=16, max=8192, help="Image height in pixels.")] = 480,
    camera: Annotated[str, typer.Option("--camera", help="follow (the root) or fixed.")] = "follow",
    model: Model = None,
    shadows: Annotated[bool, typer.Option("--shadows", help="Render shadows (slower on the CPU).")] = False,
    check: Check = False,
    findings: Annotated[bool, typer.Option("--findings", hidden=True, help="Old name of --check.")] = False,
    force: Force = False, resume: Resume = False, jobs: Jobs = 1, executor: Executor = "process",
    ray_address: RayAddress = None,
) -> None:
    """Render motions offscreen (MUJOCO_GL=egl by default, CPU is fine) to a video, GIF or contact sheet.

    Each image shows the motion name, frame and time; the camera follows the root by default.
    With --out FOLDER every motion gets its own file, rendered in parallel with --jobs and
    resumable. A motion that does not load is skipped and the exit code is 1.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    from motionref.cli.console import err, fail, progress_bar, report_outcomes, run_user, text
    from motionref.cli.format import motion_folders_or_fail
    try:  # an unknown MUJOCO_GL fails on import, an unavailable one when a context is made
        from motionref.viz.render import (
            CAMERA_MODES,
            OUTPUT_SUFFIXES,
            RenderError,
            RenderOptions,
            frames_to_render,
            open_gl_context,
            render_motions,
        )
    except ValueError as error:  # RenderBackendError: what to install, which MUJOCO_GL to use
        fail(str(error))

    check = check or findings
    check_choice(camera, CAMERA_MODES, "--camera")
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    if not path.exists():
        fail(f"{path}: no such file or directory")
    path = as_dataset(path)
    options = RenderOptions(width=width, height=height, camera=camera, model=model, shadows=shadows)
    suffix = out_file.suffix.lower()
    if not suffix:  # a folder: one file per motion, on the executor
        check_choice(as_type, tuple(s.lstrip(".") for s in OUTPUT_SUFFIXES), "--as")
        folders = motion_folders_or_fail(path)
        run_user(lambda: open_gl_context(16, 16).free())  # once here, not once per worker, if GL is missing
        batch = run_user(lambda: BatchOptions(jobs, executor, ray_address, resume, force))
        with progress_bar(len(folders), "render") as advance:
            outcomes = run_user(lambda: render_dataset(path, out_file, "." + as_type, options, check, batch,
                                                       advance))
        report_outcomes(outcomes, f"rendered into {text(out_file)}")
    if suffix not in OUTPUT_SUFFIXES:
        fail(f"{out_file}: --out must end in {', '.join(OUTPUT_SUFFIXES)}, or be a folder")
    check_new_output(out_file, force, "--out")
    motions, problems = _load_motions(path)
    for problem in problems:
        err.print(f"[yellow]skipped[/] {text(problem)}", highlight=False)
    motions = [m for m in motions if m.frames > 0]
    if not motions:
        fail(f"{path}: no motion with frames to render")
    flagged = None
    if check:
        from motionref.validate.physical import EVERY_FINDING, check_motion

        flagged = {m.name: check_motion(m, limits=EVERY_FINDING) for m in motions}  # no summary spans
    total = frames_to_render(motions, suffix)
    try:
        with progress_bar(total, "render") as advance:
            result = run_user(lambda: render_motions(
                motions, out_file, options, findings=flagged, progress=lambda n: advance(out_file.name)))
    except RenderError as error:
        fail(str(error))
    err.print(f"wrote {text(result.path)} ({result.frames} frame(s), {result.width}x{result.height})"
              + (f"; [yellow]{len(problems)} motion(s) skipped[/]" if problems else ""))
    raise typer.Exit(1 if problems else 0)


# ---------------------------------------------------------------------------------------------
# view
# ---------------------------------------------------------------------------------------------


def view_command(
    path: Annotated[Path, typer.Argument(help="A motion folder or a dataset folder.")],
    model: Model = None,
    check: Check = False,
    seconds: Annotated[float | None, typer.Option("--seconds", min=0.0, hidden=True, help="Close after this many seconds (tests).")] = None,
) -> None:
    """Play motions in the interactive MuJoCo viewer at 50 Hz.

    Keys: Space pause/resume, R restart, , and . step one frame, - and = previous / next motion.
    """
    from motionref.cli.console import err, fail, run_user

    if not path.exists():
        fail(f"{path}: no such file or directory")
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        fail("no display: the viewer needs a window (set DISPLAY), or use 'motionref render' headless")
    from motionref.validate.physical import motion_folders
    from motionref.viz.viewer import KEY_HELP, FolderMotions, run_viewer

    # listed, and each motion loaded when shown: a library of any size views in bounded memory
    motions = FolderMotions(run_user(lambda: motion_folders(as_dataset(path))))
    if not motions:
        fail(f"{path}: no motion to view")
    checker = None
    if check:
        from motionref.validate.physical import EVERY_FINDING, check_motion

        def checker(motion: Any) -> list[Any]:
            return check_motion(motion, limits=EVERY_FINDING)  # no summary spans

    err.print(f"{len(motions)} motion(s); keys: {KEY_HELP}")
    run_user(lambda: run_viewer(motions, None, model, max_seconds=seconds, checker=checker))


# ---------------------------------------------------------------------------------------------
# serve
# ---------------------------------------------------------------------------------------------


def serve_command(
    dataset: Annotated[Path, typer.Argument(help="The dataset folder to serve (one motion per subfolder).")],
    host: Annotated[str, typer.Option("--host", help="Address to bind. The default is loopback only; 0.0.0.0 serves every network this machine is on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", min=0, max=65535, help="TCP port (0 = any free port; a busy port moves to the next free one).")] = 8080,
    model: Annotated[Path | None, typer.Option("--model", help="A G1 MJCF with the 29 joints to draw, meshes included (default: the bundled primitive model).")] = None,
    check: Check = False,
    compare: Annotated[Path | None, typer.Option("--compare", help="A second dataset: its motion of the same name plays on a second (orange) robot.")] = None,
) -> None:
    """Serve a dataset in the browser: the G1 playing each motion at 50 Hz, with overlays.

    Open the printed URL. Keys: Space play/pause, R restart, , and . step a frame, - and = previous / next motion, [ and ] slower / faster.

    Binds to loopback by default. Serving only reads: nothing in the dataset is written.
    """
    from motionref.cli.console import err, fail, require_dir, run_user

    if not dataset.exists():
        fail(f"{dataset}: no such file or directory")
    dataset = require_dir(as_dataset(dataset))
    if compare is not None:
        compare = require_dir(as_dataset(compare)) if compare.is_file() else require_dir(compare)
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    try:
        from motionref.viz import web
    except ImportError as error:
        fail(str(error))  # the message names the [web] extra

    def log(message: str) -> None:
        style = "yellow" if message.startswith("warning") else None
        err.print(message, style=style, highlight=False, markup=False)

    try:
        code = run_user(lambda: web.serve(dataset, host=host, port=port, model=model, check=check,
                                          compare=compare, log=log))
    except OSError as error:  # the address cannot be bound
        fail(str(error))
    raise typer.Exit(code)


# ---- simulate ------------------------------------------------------------------------------------
def simulate_command(
    dataset: Annotated[Path, typer.Argument(help="A dataset folder (one motion per subfolder) or one motion folder.")],
    motion: Annotated[list[str] | None, typer.Option("--motion", help="Simulate only this motion (repeatable).")] = None,
    no_harness: Annotated[bool, typer.Option("--no-harness", help="No harness: the robot stands on PD alone (same as --harness none).")] = False,
    harness: Harness = None,
    feedforward: Feedforward = "bias",
    as_json: Json = False,
    report: Annotated[Path | None, typer.Option("--report", help="Also write an HTML report to this file.")] = None,
    record: Record = False,
    record_dir: RecordDir = Path("reference"),
    model: Model = None, force: Force = False, jobs: Jobs = 1, executor: Executor = "process",
    ray_address: RayAddress = None,
    zmq_out: ZmqOut = None,
) -> None:
    """Simulate each motion under the stack's PD (200 Hz physics, 50 Hz targets) and report tracking, torques, contacts and falls.

    Each motion starts on its first frame and runs to its end. A motion that does not load is
    reported and skipped (exit 1); the others are simulated. A reference whose first frame is no
    pose a robot can start from is reported as infeasible.
    """
    from motionref.cli.console import err, fail, out, print_json, progress_bar, run_user, text
    from motionref.cli.format import motion_folders_or_fail
    from motionref.io.folder import load_motion, write_file_atomically
    from motionref.sim.report import format_html, format_text
    from motionref.sim.simulate import SimOptions, record_trace, simulate_dataset, simulate_folders
    from motionref.sim.simulator import FEEDFORWARDS, HARNESSES

    if no_harness and harness not in (None, "none"):
        fail("--no-harness contradicts --harness " + str(harness))
    chosen = "none" if no_harness else harness_or_default(harness, with_policy=False)
    check_choice(chosen, HARNESSES, "--harness")
    check_choice(feedforward, FEEDFORWARDS, "--feedforward")
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    dataset = as_dataset(dataset)
    folders = motion_folders_or_fail(dataset)
    if motion:
        known = {f.name: f for f in folders}
        unknown = [m for m in motion if m not in known]
        if unknown:
            fail(f"no motion named {', '.join(map(repr, unknown))} in {dataset}; known: {', '.join(sorted(known))}")
        folders = [known[m] for m in motion]
    if report is not None:
        check_new_output(report, force, "--report")
    options = SimOptions(harness=chosen, feedforward=feedforward, model_path=None if model is None else str(model))  # type: ignore[arg-type]
    publisher = None
    if zmq_out is not None:
        import zmq

        from motionref.runtime.stream import DebugPublisher

        try:
            publisher = DebugPublisher(zmq_out)
        except (zmq.ZMQError, ValueError) as exc:
            fail(f"--zmq-out {zmq_out}: {exc}")
    results: list[tuple[str, Any, Any, str | None]] = []  # name, report, trace, error
    try:
        with progress_bar(len(folders), "simulate") as advance:
            if publisher is not None:  # streams from this process: one motion after the other, here
                for folder in folders:
                    try:
                        loaded = load_motion(folder)
                    except (ValueError, OSError) as exc:
                        results.append((folder.name, None, None, str(exc).splitlines()[0]))
                        continue
                    ((rep, trace),) = run_user(lambda m=loaded: simulate_dataset(
                        [m], options, keep_traces=record, publisher=publisher))
                    results.append((folder.name, rep, trace, None))
                    advance(folder.name)
            else:
                batch = run_user(lambda: BatchOptions(jobs, executor, ray_address))
                outcomes = run_user(lambda: simulate_folders(folders, options, batch, advance, keep_traces=record))
                results = [(o.name, *(o.value if o.value is not None else (None, None)), o.error) for o in outcomes]
    finally:
        if publisher is not None:
            publisher.close()
    reports = [r for _, r, _, _ in results if r is not None]
    failed = [(name, error) for name, r, _, error in results if r is None]
    if record:
        info = {"harness": chosen, "feedforward": feedforward}
        for folder, (_, _rep, trace, _) in zip(folders, results, strict=True):
            if trace is None:
                continue
            source = load_motion(folder)
            written = run_user(lambda t=trace, s=source: record_trace(t, s, record_dir, info={"simulated_from": s.name, **info}))
            err.print(f"recorded {text(written)}", highlight=False)
    if report is not None:
        run_user(lambda: write_file_atomically(report, format_html(reports, f"motionref simulate {dataset}").encode("utf-8")))
        err.print(f"report written to {text(report)}", highlight=False)
    for name, error in failed:
        err.print(f"[red]skipped[/] {text(name)}: {text(error)}", highlight=False)
    if as_json:
        print_json({"motions": [r.to_json() for r in reports],
                    "skipped": [{"name": name, "error": error} for name, error in failed]})
    else:
        for r in reports:
            out.print(format_text(r), highlight=False, markup=False, soft_wrap=True)
        bad = sum(not r.ok for r in reports)
        err.print(f"{len(reports)} motion(s) simulated, {bad} with findings"
                  + (f", [red]{len(failed)} skipped[/]" if failed else ""), highlight=False)
    raise typer.Exit(0 if all(r.ok for r in reports) and not failed else 1)


EXAMPLES = {
    "check": "Examples:  motionref check motionref_demo  ·  motionref check my_dataset --report report.html -j 2",
    "render": "Examples:  motionref render motionref_demo/demo_squat --out squat.mp4  ·  motionref render motionref_demo --out sheet.png --check",
    "view": "Examples:  motionref view motionref_demo  ·  motionref view motionref_demo/demo_wave --check",
    "serve": "Examples:  motionref serve motionref_demo  ·  motionref serve retargeted --compare original --check",
    "simulate": "Examples:  motionref simulate motionref_demo  ·  motionref simulate my_dataset --json -j 2 --report sim.html",
}


def register(app: typer.Typer) -> None:
    for name, command in (("check", check_command), ("render", render_command), ("view", view_command),
                          ("serve", serve_command), ("simulate", simulate_command)):
        app.command(name, rich_help_panel=PANEL, epilog=EXAMPLES[name])(command)
