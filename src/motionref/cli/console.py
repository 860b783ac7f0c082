"""Everything the command line prints, and how it ends: the one module every command uses.

- ``out`` (stdout: tables, reports, ``--json``) and ``err`` (stderr: messages, progress);
- `text` escapes user text (names, keys, paths, messages from files) once, here, so that it
  prints verbatim and is never read as rich markup; `say` / `warn` / `fail` print messages;
- `fail` ends a command with exit 2 (usage or I/O); `run_user` turns user-caused exceptions
  into that, never a traceback; `finish` maps "findings or skipped motions" to exit 1;
- `check_new_output` refuses to overwrite an existing file or folder without ``--force``;
- `progress_bar` is the one progress bar; `print_json` the one JSON printer (exactly one object).

It imports none of the command modules (they all import it).
"""


from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.text import Text

from motionref.errors import EXIT_FINDINGS, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, MotionrefError  # noqa: F401 - re-exported
from motionref.io.names import printable

err = Console(stderr=True, soft_wrap=True, highlight=False)
out = Console(highlight=False)
plain = Console(stderr=True, soft_wrap=True, highlight=False, markup=False)
"""The stderr console handed to library code (play, deploy, demo): it prints text as it is,
never as markup, whatever names or paths the text holds."""

T = TypeVar("T")

USER_ERRORS: tuple[type[BaseException], ...] = (
    MotionrefError,
    FileNotFoundError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
    ValueError,
)


def text(value: object) -> str:
    """``value`` as rich text that prints exactly as it is (``take[#zz]``, ``[/red]``, ``%``),
    control and bidirectional-override characters escaped (`printable`): a newline in a file
    name cannot split an output line, an override cannot reorder it."""
    return escape(printable(str(value)))


def say(message: str) -> None:
    """A message on stderr; ``message`` is rich markup: escape user parts with `text`."""
    err.print(message, highlight=False)


def warn(message: str) -> None:
    """A warning on stderr (``message`` is plain text, printed verbatim)."""
    err.print(f"[yellow]warning:[/] {text(message)}", highlight=False)


def fail(message: str, code: int = EXIT_USAGE) -> NoReturn:
    """End the command: ``error: message`` (plain text, printed verbatim) and exit ``code``."""
    err.print(f"[bold red]error:[/] {text(message)}", highlight=False)
    raise typer.Exit(code)


def finish(ok: bool) -> NoReturn:
    """Exit 0 when ``ok``, else 1 (findings or skipped motions)."""
    raise typer.Exit(EXIT_OK if ok else EXIT_FINDINGS)


def os_error_message(exc: BaseException) -> str:
    """``path: reason`` for an `OSError` from the system (disk full, read-only, is a folder),
    the message itself for motionref's own errors."""
    if isinstance(exc, OSError) and not isinstance(exc, MotionrefError) and exc.strerror:
        where = exc.filename if exc.filename is not None else "output"
        also = f" -> {exc.filename2}" if exc.filename2 is not None else ""
        return f"{where}{also}: {exc.strerror}"
    return str(exc)


def run_user(fn: Callable[[], T]) -> T:
    """Run ``fn``; a user mistake (bad path, bad file) or a system refusal (disk full, read-only
    output) becomes ``error: path: reason`` and exit 2, not a traceback."""
    try:
        return fn()
    except (*USER_ERRORS, OSError) as exc:
        fail(os_error_message(exc))


def check_new_output(path: Path, force: bool, what: str = "") -> None:
    """Refuse (exit 2) to replace an existing ``path`` unless ``force``; its folder must exist."""
    if path.exists() and not force:
        fail(f"{path}: already exists (use --force to overwrite)")
    if not path.parent.resolve().is_dir():
        fail(f"{path.parent}: no such directory{' for ' + what if what else ''}")


@contextmanager
def progress_bar(total: int, label: str) -> Iterator[Callable[[str], None]]:
    """The progress bar on stderr (done / total, percent, rate, ETA); yields ``advance(name)``.

    Hidden for tiny jobs. It redraws from ``advance`` (at most 10 times a second) rather than
    from a thread of its own, so that batch workers can be forked from this process safely.
    """
    import time

    # imported here, by the commands that show a bar: rich.progress brings rich.live and
    # rich.table (~20 ms), which the others (a converted pickle, --help) would pay for nothing
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        Task,
        TaskProgressColumn,
        TextColumn,
        TimeRemainingColumn,
    )

    class RateColumn(ProgressColumn):
        """Items per second of a task (blank until rich has measured a speed)."""

        def render(self, task: Task) -> Text:
            return Text("" if task.speed is None else f"{task.speed:.1f}/s", style="progress.data.speed")

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TaskProgressColumn(),
        RateColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[item]}", markup=False),
        console=err,
        transient=True,
        auto_refresh=False,
        disable=total < 2,
    ) as progress:
        task = progress.add_task(label, total=total, item="")
        drawn = [0.0]

        def advance(name: str) -> None:
            progress.update(task, advance=1, item=str(name))
            now = time.monotonic()
            if now - drawn[0] >= 0.1 or progress.tasks[0].finished:
                drawn[0] = now
                progress.refresh()

        yield advance


def print_json(data: Any) -> None:
    """Exactly one JSON object on stdout."""
    sys.stdout.write(json.dumps(data, indent=1, allow_nan=False, default=_json_default) + "\n")
    sys.stdout.flush()


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


def require_dir(path: Path) -> Path:
    """``path`` when it is an existing folder, else exit 2."""
    if not path.exists():
        fail(f"{path}: no such directory")
    if not path.is_dir():
        fail(f"{path}: not a directory")
    return path


def load_tree(model: Path | None) -> Any:
    """The kinematic tree of the bundled G1 model, or of a user MJCF (29 joint names checked)."""
    from motionref.robot.model import KinematicTree, default_tree, load_model

    if model is None:
        return default_tree()
    if not model.exists():
        fail(f"{model}: no such model file")
    return run_user(lambda: KinematicTree.from_model(load_model(model)))


def report_outcomes(outcomes: Sequence[Any], done: str) -> NoReturn:
    """Print the failed motions of a batch job and a summary (``done`` is markup), then exit:
    0 when every motion succeeded, 1 when some failed (the others were done)."""
    failed = [o for o in outcomes if not o.ok]
    existing = sum(1 for o in outcomes if o.ok and _kept(o.value))
    for o in failed:
        err.print(f"[red]failed[/] {text(o.name)}: {text(o.error)}", highlight=False)
    summary = f"{len(outcomes) - len(failed) - existing} motion(s) {done}"
    if existing:
        summary += f", {existing} kept from an earlier run"
    if failed:
        summary += f", [red]{len(failed)} failed[/]"
    err.print(summary, highlight=False)
    finish(not failed)


def _kept(value: Any) -> bool:
    """A batch value that says "already complete, kept" (``existing``, or a row ending with it)."""
    if getattr(value, "status", None) == "existing":
        return True
    return value == "existing" or (isinstance(value, tuple) and bool(value) and value[-1] == "existing")


def name_width(names: Iterable[str], cap: int = 32) -> int:
    """Width of a table's name column: the longest name up to ``cap`` (long names fold, short
    ones never wrap at 80 columns)."""
    return max(6, min(cap, max((len(str(n)) for n in names), default=6)))
