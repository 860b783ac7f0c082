"""The ``motionref`` command line: a thin typer layer over the library.

One module per command group (`format` with `convert`, `create` + `edit`, `verify`, `playback`,
`retarget`); `console` owns printing, escaping of user text, ``--force``, progress, JSON and exit
codes; `options` defines the shared options once; `application` assembles the commands: `main`
just the one it runs, `app` all of them (on first use).
"""

from motionref.cli import application
from motionref.cli.application import main


def __getattr__(name: str) -> object:
    if name == "app":  # the whole application, assembled on first use (`motionref.cli.application`)
        return application.app
    raise AttributeError(f"module 'motionref.cli' has no attribute {name!r}")


__all__ = ["app", "main"]
