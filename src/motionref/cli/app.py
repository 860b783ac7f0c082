"""The ``motionref`` application: every command, grouped as the help shows them.

Exit codes everywhere: 0 ok, 1 findings (or skipped motions), 2 usage or I/O error, 130
interrupted. Machine-readable output (``--json``) goes to stdout alone; messages and progress go to
stderr.
"""

from __future__ import annotations

from typing import Annotated

import typer
import typer.main

from motionref.cli import create, edit, format, playback, retarget, verify
from motionref.cli.console import EXIT_INTERRUPTED, EXIT_USAGE, err, os_error_message, text

app = typer.Typer(
    name="motionref",
    help="Reference motions for the SONIC G1 deployment stack (29 joints, 50 Hz): read and write "
    "motion folders exactly, predict the C++ reader's verdict, bring your own data, create, verify, "
    "play and deploy.\n\nStart with: motionref demo",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        from motionref import __version__

        typer.echo(f"motionref {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")] = False,
) -> None:
    """Reference motions for the SONIC G1 deployment stack."""


for module in (format, create, retarget, edit, verify, playback):
    module.register(app)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point. Ctrl-C ends with one line and exit 130, never a traceback
    (every output is written atomically, so what was finished is complete and nothing is half)."""
    import sys

    click_exception = typer.BadParameter.__mro__[2]  # typer's ClickException (typer vendors click)

    command = typer.main.get_command(app)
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
