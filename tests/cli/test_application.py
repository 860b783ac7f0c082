"""`motionref.cli.application`: `main` assembles only the command it runs, and what the user sees
is the whole application's (help, errors, exit codes); `COMMANDS` cannot drift from `app`."""

from __future__ import annotations

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from motionref.cli import app, application

runner = CliRunner()
ENV = {"COLUMNS": "80", "TERMINAL_WIDTH": "80"}  # as tests/cli/test_help.py: typer reads the width once


def _names(typer_app) -> list[str]:  # noqa: ANN001
    return [c.name for c in typer_app.registered_commands] + [g.name for g in typer_app.registered_groups]


def test_commands_names_every_command_and_group_of_the_app_once():
    names = _names(app)
    assert len(names) == len(set(names)) > 20 and "edit" in names and "convert" in names
    assert sorted(application.COMMANDS) == sorted(names)
    assert set(application.COMMANDS.values()) <= {*application.MODULES, "convert"}


@pytest.mark.parametrize("name", sorted(application.COMMANDS))
def test_a_command_alone_has_the_same_help_and_errors_as_in_the_app(name):
    alone = application.build_app([application.COMMANDS[name]])
    assert name in _names(alone)
    for args in ([name, "--help"], [name, "--no-such-option"]):
        whole, single = runner.invoke(app, args, env=ENV), runner.invoke(alone, args, env=ENV)
        assert (single.exit_code, single.output) == (whole.exit_code, whole.output), args


def test_a_group_alone_has_the_same_subcommands():
    alone = application.build_app([application.COMMANDS["edit"]])
    group = next(g.typer_instance for g in alone.registered_groups if g.name == "edit")
    whole = next(g.typer_instance for g in app.registered_groups if g.name == "edit")
    assert _names(group) == _names(whole) and len(_names(group)) > 5
    result = runner.invoke(alone, ["edit", "trim", "--help"], env=ENV)
    assert result.output == runner.invoke(app, ["edit", "trim", "--help"], env=ENV).output


def _imported_after(argv: list[str]) -> set[str]:
    """The command modules of `motionref.cli` a fresh interpreter imported to run ``argv``."""
    driver = ("import sys\nfrom motionref.cli import main\ntry:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
              "print('imported:', *(m for m in sys.modules if m.startswith('motionref.cli.')))")
    done = subprocess.run([sys.executable, "-c", driver, *argv], capture_output=True, text=True, check=True)
    imported = done.stdout.splitlines()[-1].split()
    assert imported[0] == "imported:", done.stdout
    return set(imported[1:]) - {"motionref.cli.application", "motionref.cli.console", "motionref.cli.options"}


def test_main_imports_only_the_module_of_the_command_it_runs():
    assert _imported_after(["convert", "--help"]) == {"motionref.cli.convert"}
    assert "motionref.cli.playback" not in _imported_after(["check", "--help"])
    every = {f"motionref.cli.{m}" for m in (*application.MODULES, "convert")}
    for argv in ([], ["--help"], ["--version"], ["conver"]):
        assert _imported_after(argv) == every, argv
