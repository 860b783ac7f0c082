"""The ``retarget`` command: human motion capture (BVH) to G1 motion folders.

One BVH file -> one motion folder (progress over frames); a folder of BVH files -> a dataset
(progress over clips, ``--jobs``, ``--resume``, ``manifest.csv``). The work is
`motionref.retarget`; this module only parses options and prints.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from motionref.cli.console import (
    fail,
    print_json,
    progress_bar,
    report_outcomes,
    run_user,
    say,
    text,
)
from motionref.cli.options import (
    Executor,
    Force,
    Jobs,
    Json,
    Model,
    Precision,
    RayAddress,
    Resume,
    check_choice,
)
from motionref.datasets import BatchOptions
from motionref.executor import EXECUTORS
from motionref.robot.g1 import parse_body_set

if TYPE_CHECKING:
    from motionref.retarget import RetargetOptions

PANEL = "Create"

SKELETON_HELP = ("auto (default: recognise the joint names), lafan1, bandai, xsens, mixamo, cmu, or a YAML/JSON "
                 "file mapping the key roles (pelvis, chest, head, left_hip, left_knee, left_ankle, left_toe, "
                 "left_shoulder, left_elbow, left_wrist and the right ones) to your joint names.")


def retarget(
    input_path: Annotated[Path, typer.Argument(metavar="INPUT", help="A .bvh file, or a folder of them (searched recursively).")],
    out: Annotated[Path, typer.Argument(help="The motion folder to write (a dataset folder when INPUT is a folder).")],
    skeleton: Annotated[str, typer.Option("--skeleton", help=SKELETON_HELP)] = "auto",
    height: Annotated[float | None, typer.Option("--height", min=0.1, max=10.0, help="The performer's height in metres: scale by it instead of the unit decided from the skeleton.")] = None,
    bodies: Annotated[str | None, typer.Option("--bodies", help="tracking (default), all, root or IsaacLab indexes like 0,4,10.")] = None,
    model: Model = None, precision: Precision = 6, force: Force = False, resume: Resume = False,
    jobs: Jobs = 1, executor: Executor = "process", ray_address: RayAddress = None,
    json_out: Json = False,
) -> None:
    """Retarget human motion capture (BVH) to the G1: validated 50 Hz motion folders.

    Decided from the file: the skeleton (joint naming family), length unit (legs' size), up
    axis (head above the feet), frame rate (Frame Time) and the scale (G1 leg length over the
    performer's). Stance feet are pinned on the floor, joints stay within limits and never
    move faster than the mocap allows. info.txt gets the skeleton, scale and quality figures.
    Exit 1 when some clips of a folder failed (the others are written), 2 on usage errors.
    """
    check_choice(executor, EXECUTORS, "--executor")
    if resume and force:
        fail("--resume keeps complete motions and --force overwrites them: pass one of them")
    if ray_address and executor != "ray":
        fail("--ray-address needs --executor ray")
    if height is not None and not (math.isfinite(height) and height > 0):
        fail(f"--height must be a positive number of metres (got {height})")
    body_set = run_user(lambda: parse_body_set(bodies)) if bodies is not None else None
    if body_set is not None and body_set[0] != 0:
        fail(f"--bodies {bodies}: the body set must start with 0 (the root)")
    if model is not None:
        from motionref.robot.model import load_model

        if not model.exists():
            fail(f"{model}: no such model file")
        run_user(lambda: load_model(model))
    if not input_path.exists():
        fail(f"{input_path}: no such file or directory")
    # the retargeting modules load mink and MuJoCo (about a second): only this command imports them
    from motionref.retarget import RetargetOptions

    options = RetargetOptions(skeleton=skeleton, height=height, model=model, bodies=body_set, precision=precision)
    if input_path.is_dir():
        _retarget_folder(input_path, out, options, run_user(lambda: BatchOptions(jobs, executor, ray_address, resume, force)),
                         json_out)
    else:
        _retarget_file(input_path, out, options, force, json_out)


def _retarget_file(input_path: Path, out: Path, options: RetargetOptions, force: bool, json_out: bool) -> None:
    from motionref.retarget import read_human, retarget_performer, save_clip
    from motionref.retarget.human import resampled_frames

    if out.exists() and not force:
        fail(f"{out}: already exists (use --force to overwrite)")
    human = run_user(lambda: read_human(input_path, skeleton=options.skeleton, height=options.height))
    for key in ("skeleton", "length_unit", "up_axis", "source_fps", "rest_frame"):
        if key in human.info:
            say(f"{key.replace('_', ' ')}: {text(human.info[key])}")
    total = resampled_frames(human.frames, human.fps)
    with progress_bar(total, "retargeting") as advance:
        done = [0]

        def frames(count: int, _total: int) -> None:
            for _ in range(count - done[0]):
                advance(input_path.name)
            done[0] = count

        clip = run_user(lambda: retarget_performer(human, options, progress=frames))
    run_user(lambda: save_clip(clip, out, options.precision, force=force))
    info = clip.motion.info
    say(f"scale: {text(info['scale'])}")
    say(f"stance: {text(info['stance'])}")
    for key, value in clip.quality.info().items():
        say(f"{text(key.removeprefix('quality_').replace('_', ' '))}: {text(value)}")
    say(f"wrote {text(out)} ({clip.motion.frames} frames at 50 Hz)")
    if json_out:
        print_json({"name": clip.motion.name, "frames": clip.motion.frames, "info": human.info,
                    "quality": clip.quality.to_json()})


def _retarget_folder(input_path: Path, out: Path, options: RetargetOptions, batch: BatchOptions,
                     json_out: bool) -> None:
    from motionref.retarget import find_bvh_files, retarget_dataset

    if out.exists() and not out.is_dir():
        fail(f"{out}: exists and is not a folder")
    files = find_bvh_files(input_path)
    if not files:
        fail(f"{input_path}: no .bvh files found")
    say(f"inputs: {len(files)} BVH file(s)")
    with progress_bar(len(files), "retargeting") as advance:
        outcomes = run_user(lambda: retarget_dataset(input_path, out, options, batch, advance))
    if json_out:
        print_json({"motions": [{"name": o.name, "error": o.error,
                                 **({} if o.value is None else o.value._asdict())} for o in outcomes]})
    report_outcomes(outcomes, f"written to {text(out)}")


EXAMPLES = {
    "retarget": "Examples:  motionref retarget walk.bvh walk  ·  motionref retarget mocap/ my_dataset -j 2 --resume"
                "  ·  motionref retarget take.bvh take --skeleton my_skeleton.yaml --height 1.62",
}


def register(app: typer.Typer) -> None:
    app.command("retarget", rich_help_panel=PANEL, epilog=EXAMPLES["retarget"])(retarget)
