"""The README's code blocks run as written, against (a copy of) the bundled demo dataset.

Rules, so that a README edit knows what it commits to:
- Every fenced block (```python, ```bash / ```sh / ```shell / ```console, or a bare ```) runs in a
  fresh temporary folder.
- A ```python block runs with ``exec`` there, with ``reference/my_motions`` = a copy of the demo
  dataset (plus its ``demo_step_in_place`` as ``walk``).
- In a shell block every ``motionref ...`` line runs in order, in this process (the same `app`) (the comment after ``#`` is dropped)
  and must exit 0 with no traceback. The input a line reads (its first path argument) is made
  from the demo dataset when it does not exist yet (see ``INPUTS``: ``reference/my_motions`` is
  the demo itself, ``motions.pkl`` its sonic-pkl export...; formats ``export`` does not write come
  from ``../shared/fixtures/real``, and the block skips where that is absent); what a line
  writes, later lines read. A new example input needs an ``INPUTS`` entry.
  A line that is not a ``motionref`` command fails the test: give it a rule or mark the block.
- A block that cannot run here (a robot, a Ray cluster, released ONNX policies...) is marked with
  ``<!-- no-run: why -->`` on the line just before its opening fence; it is reported as skipped.
- Indented (4-space) blocks are synopses with placeholders (``DIR``, ``OUT``...): they do not run,
  but every ``motionref`` command they (and the fenced blocks) name must exist and every ``--option``
  on that line must be in that command's ``--help``.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import motionref
from motionref.demo import copy_demo
from tests.conftest import shared_path

README = Path(__file__).resolve().parents[1] / "README.md"
SHELL_LANGUAGES = {"", "bash", "sh", "shell", "console"}
NO_RUN = re.compile(r"<!--\s*no-run\b(?P<why>.*?)-->")
FENCE = re.compile(r"^```(?P<lang>[\w+-]*)\s*$")


@dataclass
class Block:
    language: str
    code: str
    line: int  # 1-based line of the opening fence
    no_run: str | None  # the reason, when marked <!-- no-run -->

    @property
    def id(self) -> str:
        return f"README.md:{self.line}:{self.language or 'text'}"


def fenced_blocks(text: str) -> list[Block]:
    blocks: list[Block] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        match = FENCE.match(lines[i])
        if not match:
            i += 1
            continue
        start, body = i, []
        i += 1
        while i < len(lines) and not lines[i].startswith("```"):
            body.append(lines[i])
            i += 1
        previous = next((lines[j] for j in range(start - 1, -1, -1) if lines[j].strip()), "")
        marker = NO_RUN.search(previous)
        blocks.append(Block(match["lang"].lower(), "\n".join(body) + "\n", start + 1,
                            (marker["why"].strip(" :") or "marked no-run") if marker else None))
        i += 1
    return blocks


def command_lines(text: str) -> list[tuple[int, list[str]]]:
    """``motionref ...`` lines of every code block, fenced or indented (joined continuations)."""
    out = []
    in_fence = False
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            in_fence = not in_fence
        elif in_fence or line.startswith("    "):
            code = line.strip()
            number = i + 1
            while code.endswith("\\") and i + 1 < len(lines):
                i += 1
                code = code[:-1] + " " + lines[i].strip()
            if code.startswith("motionref "):
                out.append((number, shlex.split(code, comments=True)))
        i += 1
    return out


# ---- the inputs the shell examples name, made from the demo dataset ------------------------------
def _export(fmt: str, pick: str | None = None) -> Callable[[Path, Path], None]:
    """Make ``target`` with ``motionref export DEMO ... --to fmt`` (``pick``: one file of a
    per-motion export)."""
    def make(root: Path, target: Path) -> None:
        out = target if pick is None else root / f".export-{fmt}"
        run_motionref(root, ["export", str(_demo(root)), str(out), "--to", fmt])
        if pick is not None:
            shutil.copy(out / pick, target)
    return make


def _turning_lafan(root: Path, target: Path) -> None:
    """LAFAN1 G1 CSVs of a motion that walks and turns: the importer tells x y z w from w x y z by
    the root's travel and tilt, which a demo motion standing on the spot does not show."""
    from motionref import quat
    from motionref.robot import g1
    from motionref.robot.kinematics import motion_from_root_and_joints

    t = np.arange(150) / 50.0
    pos = np.column_stack([0.5 * t, 0.1 * np.sin(t), np.full(t.size, g1.STANDING_PELVIS_HEIGHT)])
    joints = np.zeros((t.size, 29))
    joints[:, g1.JOINT_NAMES_ISAACLAB.index("left_knee")] = 0.3 + 0.3 * np.sin(3 * t)
    motion = motion_from_root_and_joints("walk_turn", pos, quat.from_z_angle(0.4 + 0.3 * t), joints)
    motionref.save_motion(motion, root / ".turning" / "walk_turn")
    run_motionref(root, ["export", ".turning", str(target), "--to", "lafan-csv"])


def _demo(root: Path) -> Path:
    """The demo dataset copied once into ``root/.demo``."""
    demo = root / ".demo"
    if not demo.exists():
        copy_demo(demo)
    return demo


def _real(relative: str, folder: bool = False) -> Callable[[Path, Path], None]:
    """A real file of ``../shared/fixtures/real`` (skips where that is absent), or a folder of it."""
    def make(root: Path, target: Path) -> None:
        source = shared_path("fixtures", "real", relative)
        if folder:
            target.mkdir(parents=True)
            shutil.copy(source, target / source.name)
        else:
            shutil.copy(source, target)
    return make


INPUTS: dict[str, Callable[[Path, Path], None]] = {
    "reference/my_motions": lambda root, target: shutil.copytree(_demo(root), target),
    "motions.pkl": _export("sonic-pkl"),
    "npz_motions": _export("beyondmimic-npz"),
    "lafan_g1": _turning_lafan,
    "walk_gmr.pkl": _export("gmr-pkl", "demo_wave.pkl"),
    "motion_lib.pkl": _export("motion-lib"),
    "rollout.npz": _export("qpos", "demo_wave.npz"),
    "bones": _export("bones-csv"),
    "clips": _export("bones-csv"),  # BONES-SEED CSVs are centimetres: what --length-unit cm reads
    "Side_kick.pkl": _real("phc-pkl-23dof/Side_kick.pkl"),
    "g1_crouch_to_run.motion": _real("protomotions-motion/g1_crouch_to_run.motion"),
    "clips_23": _real("gmr-pkl-23dof/squat.pkl", folder=True),
    "walk.bvh": _real("bvh/bandai_dataset-1_walk_normal_001.bvh"),  # the retarget examples
    "mocap": _real("bvh/lafan1_dance1_subject2_10frames.bvh", folder=True),
    "take.bvh": _real("bvh/lafan1_dance1_subject2_10frames.bvh"),
}


def run_motionref(cwd: Path, args: list[str]) -> Any:
    """``motionref ARGS`` in ``cwd``, in this process (the installed entry point is the same `app`;
    the README's set-up lines run it as a program in CI): about 1.5 s of start-up saved per line."""
    from typer.testing import CliRunner

    from motionref.cli import app

    here = Path.cwd()
    os.chdir(cwd)
    try:
        result = CliRunner().invoke(app, args, env={"COLUMNS": "200"}, terminal_width=200)
    finally:
        os.chdir(here)
    shown = f"motionref {shlex.join(args)}\n{result.output[-3000:]}"
    assert result.exit_code == 0, shown
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        shown + "".join(traceback.format_exception(result.exception)))
    assert "Traceback" not in result.output, shown
    return result




BLOCKS = fenced_blocks(README.read_text(encoding="utf-8"))


def test_the_readme_has_runnable_blocks():
    assert any(b.language == "python" for b in BLOCKS)
    assert any(b.language in SHELL_LANGUAGES for b in BLOCKS)
    for block in BLOCKS:
        assert block.language == "python" or block.language in SHELL_LANGUAGES, (
            f"{block.id}: no rule to run a ```{block.language} block; add one here or mark it <!-- no-run -->")


@pytest.mark.parametrize("block", BLOCKS, ids=[b.id for b in BLOCKS])
def test_readme_block_runs(block: Block, tmp_path: Path, monkeypatch):
    if block.no_run is not None:
        pytest.skip(f"{block.id}: {block.no_run}")
    monkeypatch.chdir(tmp_path)
    if block.language == "python":
        dataset = tmp_path / "reference" / "my_motions"
        INPUTS["reference/my_motions"](tmp_path, dataset)
        shutil.copytree(dataset / "demo_step_in_place", dataset / "walk")
        for name in re.findall(r'"([^"/]+\.bvh)"', block.code):  # input files the snippet reads
            if name in INPUTS and not (tmp_path / name).exists():
                INPUTS[name](tmp_path, tmp_path / name)
        exec(compile(block.code, block.id, "exec"), {"__name__": "__readme__"})
        return
    for offset, raw in enumerate(block.code.splitlines()):
        args = shlex.split(raw, comments=True)
        if not args:
            continue
        where = f"{block.id} (line {block.line + 1 + offset})"
        assert args[0] == "motionref", f"{where}: only motionref commands run here; mark the block no-run: {raw}"
        paths = [a for a in args[2:] if not a.startswith("-")]
        source = paths[0].rstrip("/") if paths else None
        if source in INPUTS and not (tmp_path / source).exists():
            INPUTS[source](tmp_path, tmp_path / source)
        elif source and not (tmp_path / source).exists() and ("." in Path(source).name or paths[0].endswith("/")):
            pytest.fail(f"{where}: the example reads {source}, which nothing made: add an INPUTS entry to "
                        "tests/test_readme.py, or mark the block <!-- no-run: why -->")
        run_motionref(tmp_path, args[1:])


@pytest.fixture(scope="module")
def help_texts() -> Callable[[list[str]], str]:
    """``help(args)``: the ``--help`` of the command ``args`` names: ``edit concat`` for a group's
    subcommand, else ``edit`` (``edit OP`` is a placeholder)."""
    from typer.testing import CliRunner

    from motionref.cli import app

    runner = CliRunner()
    cache: dict[tuple[str, ...], Any] = {}

    def run(command: tuple[str, ...]) -> Any:
        if command not in cache:  # in this process: the same help as the installed command prints
            cache[command] = runner.invoke(app, [*command, "--help"], env={"COLUMNS": "200"}, terminal_width=200)
        return cache[command]

    def get(args: list[str]) -> str:
        top = run((args[1],))
        assert top.exit_code == 0, f"motionref {args[1]} --help: {top.output[-2000:]}"
        if len(args) > 2 and re.fullmatch(r"[a-z][a-z-]*", args[2]) and re.search(rf"\b{args[2]}\b", top.output):
            sub = run((args[1], args[2]))
            if sub.exit_code == 0:
                return sub.output
        return top.output

    return get


def test_every_readme_command_and_option_exists(help_texts):
    commands = command_lines(README.read_text(encoding="utf-8"))
    assert len(commands) > 10
    missing = []
    for number, args in commands:
        help_text = help_texts(args)
        for option in sorted({m for a in args[2:] for m in re.findall(r"--[a-z][a-z0-9-]*", a)}):
            if option not in help_text:
                missing.append(f"README.md:{number}: motionref {args[1]} has no {option}")
    assert missing == []


def test_block_rules_on_a_sample():
    sample = ("text\n\n<!-- no-run: needs a robot -->\n```bash\nmotionref deploy x\n```\n\n"
              "```python\nx = 1\n```\n\n    motionref validate DIR --json   # synopsis\n")
    blocks = fenced_blocks(sample)
    assert [(b.language, b.no_run, b.line) for b in blocks] == [("bash", "needs a robot", 4), ("python", None, 8)]
    assert command_lines(sample) == [(5, ["motionref", "deploy", "x"]), (12, ["motionref", "validate", "DIR", "--json"])]


def test_the_formats_table_is_the_generated_one():
    """The README's formats table is `motionref formats --markdown`: it cannot drift from the list."""
    from motionref import formats

    assert formats.markdown_table() in README.read_text(encoding="utf-8")
