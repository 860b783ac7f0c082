"""``motionref serve``: the browser viewer (`motionref.viz.web`), a thin command registered by
`motionref.cli`.

``serve DATASET [--host 127.0.0.1] [--port 8080] [--model PATH] [--check] [--compare OTHER]``
serves until Ctrl-C. Exit 0, or 2 (bad path or model, address not bindable, viser not installed).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape


def serve_command(
    dataset: Annotated[Path, typer.Argument(help="The dataset folder to serve (one motion per subfolder).")],
    host: Annotated[str, typer.Option("--host", help="Address to bind. The default is loopback only; 0.0.0.0 serves every network this machine is on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", min=0, max=65535, help="TCP port (0 = any free port; a busy port moves to the next free one).")] = 8080,
    model: Annotated[Path | None, typer.Option("--model", help="A G1 MJCF with the 29 joints to draw, meshes included (default: the bundled primitive model).")] = None,
    check: Annotated[bool, typer.Option("--check", help="Run the physical checks on every motion; findings as a clickable timeline under the frame slider.")] = False,
    compare: Annotated[Path | None, typer.Option("--compare", help="A second dataset: its motion of the same name plays on a second (orange) robot.")] = None,
) -> None:
    """Serve a dataset in the browser: the G1 playing each motion at 50 Hz, with overlays.

    Open the printed URL. Keys: Space play/pause, R restart, , and . step a frame, - and = previous / next motion, [ and ] slower / faster.

    Binds to loopback by default. Serving only reads: nothing in the dataset is written.
    """
    from motionref.cli import err, fail, require_dir, run_user

    require_dir(dataset)
    if compare is not None:
        require_dir(compare)
    if model is not None and not model.exists():
        fail(f"{model}: no such model file")
    try:
        from motionref.viz import web
    except ImportError as error:
        fail(escape(str(error)))  # the message names the [web] extra

    def log(message: str) -> None:
        style = "yellow" if message.startswith("warning") else None
        err.print(message, style=style, highlight=False, markup=False)

    try:
        code = run_user(lambda: web.serve(dataset, host=host, port=port, model=model, check=check,
                                          compare=compare, log=log))
    except OSError as error:  # the address cannot be bound
        fail(escape(str(error)))
    raise typer.Exit(code)
