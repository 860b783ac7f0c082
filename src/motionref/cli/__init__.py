"""The ``motionref`` command line: a thin typer layer over the library.

One module per command group (`format`, `create` + `edit`, `verify`, `playback`); `console` owns
printing, escaping of user text, ``--force``, progress, JSON and exit codes; `options` defines the
shared options once; `app` assembles the commands.
"""

from motionref.cli.app import app, main

__all__ = ["app", "main"]
