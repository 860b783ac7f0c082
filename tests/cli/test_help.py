"""Every command's ``--help`` at 80 columns: whole sentences wrapped at the width (no break
mid-sentence from the docstring's own line ends), no ``<bool>`` placeholder for a flag, and an
example on every command and command group."""

from __future__ import annotations

import re

import pytest
import typer.main
from typer.testing import CliRunner

from motionref.cli import app

runner = CliRunner()
WIDTH = 80
LIST_ITEM = re.compile(r"^([-*•] |\d+[.)] |Examples?:)")


def _commands(command=None, path=()):
    command = command or typer.main.get_command(app)
    yield path
    for name, sub in sorted(getattr(command, "commands", {}).items()):
        if not sub.hidden:
            yield from _commands(sub, (*path, name))


COMMANDS = list(_commands())


def _help(path: tuple[str, ...]) -> str:
    res = runner.invoke(app, [*path, "--help"], env={"COLUMNS": str(WIDTH), "TERMINAL_WIDTH": str(WIDTH)})
    assert res.exit_code == 0, res.output
    return res.output


def test_the_tree_holds_every_command_and_group():
    assert len(COMMANDS) > 20 and ("edit",) in COMMANDS and ("edit", "trim") in COMMANDS


@pytest.mark.parametrize("path", COMMANDS, ids=lambda p: " ".join(p) or "motionref")
def test_help_at_80_columns(path):
    out = _help(path)
    assert "<bool>" not in out
    lines = out.splitlines()
    assert all(len(line) <= WIDTH for line in lines), max(lines, key=len)
    assert "Example" in out or "Start with: motionref demo" in out, " ".join(path)
    # the prose above the panels is wrapped greedily: a line ends early only where its paragraph does
    prose = []
    for line in lines:
        if line.lstrip().startswith(("╭", "│", "╰")):
            break
        prose.append(line.strip())
    for here, after in zip(prose, prose[1:], strict=False):
        if not here or not after or LIST_ITEM.match(after) or here.startswith("Usage:"):
            continue
        first_word = after.split()[0]
        assert len(here) + 1 + len(first_word) > WIDTH - 4, f"{' '.join(path)}: a break mid-sentence:\n{here}\n{after}"
