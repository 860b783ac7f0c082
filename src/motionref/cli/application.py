"""The ``motionref`` application: every command, grouped as the help shows them, and the
console-script entry point.

`main` assembles only the command it runs: ``motionref convert ...`` imports
`motionref.cli.convert` and what converting needs, not the other command modules and the
library modules they import. `COMMANDS` names the module that registers each command; no
arguments, ``--help``, ``--version`` or an unknown name assemble every command, so the help and
the errors are the same as the whole application's (`app`, assembled on first use;
`tests/cli/test_application.py` keeps `COMMANDS` and `app` in step).

Exit codes everywhere: 0 ok, 1 findings (or skipped motions), 2 usage or I/O error, 130
interrupted. Machine-readable output (``--json``) goes to stdout alone; messages and progress go to
stderr.
"""

from __future__ import annotations

import importlib
import inspect
import re
from collections.abc import Iterable
from typing import Annotated, Any

import typer
import typer.core
import typer.main

from motionref.cli.console import EXIT_INTERRUPTED, EXIT_USAGE, err, os_error_message, text

MODULES = ("format", "create", "retarget", "edit", "verify", "playback")
"""The modules of `motionref.cli` whose ``register(app)`` add the commands, in the help's order."""

COMMANDS = {
    # command (or group) -> the module of `motionref.cli` whose register(app) adds it alone
    "validate": "format", "info": "format", "convert": "convert", "layouts": "format",
    "export": "format", "formats": "format",
    "record": "create", "fk": "create",
    "retarget": "retarget",
    "generate": "edit", "edit": "edit",
    "check": "verify", "render": "verify", "view": "verify", "serve": "verify", "simulate": "verify",
    "play": "playback", "deploy": "playback", "demo": "playback", "stream": "playback",
    "observations": "playback",
}
"""Which module registers each command (``convert`` has its own, which `format` registers too)."""


def _version(value: bool) -> None:
    if value:
        from motionref import __version__

        typer.echo(f"motionref {__version__}")
        raise typer.Exit(0)


def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")] = False,
) -> None:
    """Reference motions for the SONIC G1 deployment stack."""


def build_app(modules: Iterable[str] = MODULES) -> typer.Typer:
    """The application with the commands that ``modules`` (names from `MODULES` or `COMMANDS`)
    register; every command by default."""
    typer_app = typer.Typer(
        name="motionref",
        help="Reference motions for the SONIC G1 deployment stack (29 joints, 50 Hz): read and write "
        "motion folders exactly, predict the C++ reader's verdict, bring your own data, create, verify, "
        "play and deploy.\n\nStart with: motionref demo",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
    )
    typer_app.callback()(_root)
    for name in modules:
        # by name, so that a command imports only its own module (see the module's docstring)
        importlib.import_module(f"motionref.cli.{name}").register(typer_app)
    _use_help_classes(typer_app)
    return typer_app


def __getattr__(name: str) -> Any:
    if name == "app":  # every command, assembled once on first use
        value = globals()["app"] = build_app()
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---- help that reads at any width (80 columns too) -----------------------------------------------
_LINE_START = re.compile(r"^(\s|[-*] |\d+[.)] |Examples?:)")
"""A help line that starts a line of its own (a list item, an indented line, an example)."""


def reflow(help_text: str | None) -> str | None:
    """``help_text`` with each paragraph's line breaks joined into spaces, so the terminal wraps
    whole sentences at its width; list items, indented lines and examples keep their own line
    (typer's rich mode keeps every single newline after the first paragraph, breaking sentences
    mid-way once the terminal is narrower than the docstring's lines)."""
    if not help_text:
        return help_text
    text, form_feed, rest = inspect.cleandoc(help_text).partition("\f")
    paragraphs = []
    for paragraph in text.split("\n\n"):
        lines: list[str] = []
        for line in paragraph.split("\n"):
            if lines and not _LINE_START.match(line):
                lines[-1] = f"{lines[-1].rstrip()} {line.strip()}"
            else:
                lines.append(line.rstrip())
        paragraphs.append("\n".join(lines))
    return "\n\n".join(paragraphs) + form_feed + rest


def _readable(params: list[Any]) -> None:
    """Flags show no ``<bool>`` placeholder (they take no value)."""
    for param in params:
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""


class _ReflowedHelp:
    """Help that reflows at the terminal's width, flags without a value placeholder (mixed into
    typer's command and group classes)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.help, self.epilog = reflow(self.help), reflow(self.epilog)  # type: ignore[attr-defined]

    def get_params(self, ctx: Any) -> list[Any]:
        params = super().get_params(ctx)  # type: ignore[misc]  # with --help, which click adds here
        _readable(params)
        return params


class HelpCommand(_ReflowedHelp, typer.core.TyperCommand):
    """A command with `_ReflowedHelp`."""


class HelpGroup(_ReflowedHelp, typer.core.TyperGroup):
    """A command group (``edit``, the app) with `_ReflowedHelp`."""


def _use_help_classes(typer_app: typer.Typer) -> None:
    typer_app.info.cls = HelpGroup
    for command in typer_app.registered_commands:
        command.cls = HelpCommand
    for group in typer_app.registered_groups:
        group.cls = HelpGroup
        if group.typer_instance is not None:
            _use_help_classes(group.typer_instance)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point. Ctrl-C ends with one line and exit 130, never a traceback
    (every output is written atomically, so what was finished is complete and nothing is half)."""
    import sys

    click_exception = typer.BadParameter.__mro__[2]  # typer's ClickException (typer vendors click)

    args = sys.argv[1:] if argv is None else argv
    module = COMMANDS.get(args[0]) if args else None
    command = typer.main.get_command(build_app([module] if module else MODULES))
    try:
        code = command.main(args=argv, prog_name="motionref", standalone_mode=False)
    except (KeyboardInterrupt, typer.Abort, *_abort_types()):
        code = EXIT_INTERRUPTED
    except OSError as exc:  # the system refused (disk full, read-only): one line, never a traceback
        err.print(f"[bold red]error:[/] {text(os_error_message(exc))}", highlight=False)
        code = EXIT_USAGE
    except click_exception as exc:  # usage errors, formatted as typer does
        try:
            from typer import rich_utils

            rich_utils.rich_format_error(exc)
        except Exception:  # pragma: no cover - typer without rich
            exc.show()
        sys.exit(exc.exit_code)
    if code == EXIT_INTERRUPTED:  # typer turns Ctrl-C into a silent exit 130
        err.print("interrupted: outputs already finished are complete; "
                  "run again with --resume where the command has it", highlight=False)
    sys.exit(code if isinstance(code, int) else 0)


def _abort_types() -> tuple[type[BaseException], ...]:
    """click's Abort as typer raises it (typer's own class, or its vendored click's)."""
    found: list[type[BaseException]] = []
    for module_name in ("typer._click.exceptions", "click.exceptions"):
        try:
            module = __import__(module_name, fromlist=["Abort"])
            found.append(module.Abort)
        except (ImportError, AttributeError):
            continue
    return tuple(found)
