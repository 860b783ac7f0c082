"""The ``motionref`` application: every command, grouped as the help shows them.

Exit codes everywhere: 0 ok, 1 findings (or skipped motions), 2 usage or I/O error, 130
interrupted. Machine-readable output (``--json``) goes to stdout alone; messages and progress go to
stderr.
"""

from __future__ import annotations

from typing import Annotated

import typer

from motionref.cli import create, edit, format, playback, verify
from motionref.cli.console import EXIT_INTERRUPTED, err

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


for module in (format, create, edit, verify, playback):
    module.register(app)


def main() -> None:
    """Console-script entry point: Ctrl-C ends with a message and exit 130, not a traceback."""
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted", highlight=False)
        raise SystemExit(EXIT_INTERRUPTED) from None
