"""Input session CSVs (keys and base orientation per tick) and headless session replay.

A session file is what the operator and the IMU gave the playback loop, one row per 50 Hz tick::

    tick,keys,base_qw,base_qx,base_qy,base_qz
    0,,0.955145428,-0.005910010,0.019105456,0.295461105
    1,T,0.954559452,-0.004752835,0.019456551,0.297346778

``keys`` holds the key characters pressed before that tick (usually none or one), ``base_q*`` the
robot base (pelvis IMU) orientation in its world frame, (w, x, y, z). `run_session` replays such
a session through a `Player` and gathers the state and observation terms of every tick.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from motionref.errors import InputError
from motionref.io.folder import atomic_path, save_npz_atomically
from motionref.motion import Motion
from motionref.runtime.observations import ObservationComputer
from motionref.runtime.player import Player

SESSION_HEADER: tuple[str, ...] = ("tick", "keys", "base_qw", "base_qx", "base_qy", "base_qz")
"""The exact header row of a session CSV."""

QUAT_DECIMALS = 9
"""Decimals written for the base quaternion (fixed notation, as the fixture sessions)."""


class SessionFormatError(InputError):
    """A session CSV does not follow the format (wrong header, bad row)."""


@dataclass(frozen=True)
class SessionRow:
    """One tick of input: keys pressed before the tick and the base orientation it reads.

    Attributes:
        tick: tick number (0-based, 50 Hz).
        keys: key characters pressed before this tick ("" for none).
        base_quat: robot base orientation (w, x, y, z) in its world frame.
    """

    tick: int
    keys: str
    base_quat: tuple[float, float, float, float]


def _header_error(found: Sequence[str] | None, source: str) -> SessionFormatError:
    expected = ",".join(SESSION_HEADER)
    got = "an empty file" if found is None else repr(",".join(found))
    return SessionFormatError(f"{source}: the session header must be exactly {expected!r}, got {got}")


def parse_session(text: str, source: str = "<session>") -> list[SessionRow]:
    """Parse the text of a session CSV (see the module doc); raises `SessionFormatError`."""
    reader = csv.reader(io.StringIO(text.lstrip("\ufeff")))
    header = next(reader, None)
    if header is None or tuple(header) != SESSION_HEADER:
        raise _header_error(header, source)
    rows: list[SessionRow] = []
    for lineno, cells in enumerate(reader, start=2):
        if not cells:
            continue  # blank line (e.g. a trailing newline)
        if len(cells) != len(SESSION_HEADER):
            raise SessionFormatError(
                f"{source}:{lineno}: expected {len(SESSION_HEADER)} cells "
                f"({','.join(SESSION_HEADER)}), got {len(cells)}"
            )
        try:
            tick = int(cells[0])
            quat = tuple(float(c) for c in cells[2:6])
        except ValueError as exc:
            raise SessionFormatError(f"{source}:{lineno}: {exc}") from None
        if not all(math.isfinite(v) for v in quat):
            raise SessionFormatError(f"{source}:{lineno}: non-finite base quaternion {quat}")
        rows.append(SessionRow(tick, cells[1], quat))  # type: ignore[arg-type]
    return rows


def read_session(path: str | os.PathLike[str]) -> list[SessionRow]:
    """Read a session CSV file; raises `SessionFormatError` (header, rows) or OSError."""
    path = Path(path)
    return parse_session(path.read_text(encoding="utf-8"), str(path))


def format_row(row: SessionRow) -> list[str]:
    """The CSV cells of one row (quaternion with `QUAT_DECIMALS` decimals)."""
    return [str(int(row.tick)), row.keys] + [f"{float(v):.{QUAT_DECIMALS}f}" for v in row.base_quat]


def write_session(path: str | os.PathLike[str], rows: Iterable[SessionRow]) -> None:
    """Write a session CSV (header then one line per row, ``\\n`` line ends)."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        writer = SessionWriter(fh)
        for row in rows:
            writer.write(row)


class SessionWriter:
    """Incremental session CSV writer (used to record live input tick by tick).

    Args:
        fh: a text file opened with ``newline=""``; the header is written at once.
        flush_every: flush the file every this many rows (0: never, the caller closes it).
    """

    def __init__(self, fh: TextIO, *, flush_every: int = 50) -> None:
        self._fh = fh
        self._writer = csv.writer(fh, lineterminator="\n")
        self._writer.writerow(SESSION_HEADER)
        self._flush_every = flush_every
        self.rows_written = 0

    def write(self, row: SessionRow) -> None:
        """Append one row."""
        self._writer.writerow(format_row(row))
        self.rows_written += 1
        if self._flush_every and self.rows_written % self._flush_every == 0:
            self._fh.flush()


@contextlib.contextmanager
def open_session_writer(path: str | os.PathLike[str] | None) -> Iterator[SessionWriter | None]:
    """A `SessionWriter` on a new session CSV at ``path`` (``--record-input``), closed on exit.

    Yields None when ``path`` is None (no input to record).
    """
    if path is None:
        yield None
        return
    # a temporary, renamed when the run ends (Ctrl-C in the terminal loop is a normal end)
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        yield SessionWriter(fh)


def run_session(
    motions: Sequence[Motion],
    session_rows: Iterable[SessionRow],
    observation_names: Iterable[str],
    *,
    warn_unknown_keys: bool = True,
) -> dict[str, np.ndarray]:
    """Replay a session headlessly and gather, per tick, the state and the observation terms.

    For each row: press its keys, then tick with its base quaternion. If a row presses O (stop
    and exit) the replay ends before that row's tick, as the stack's loop does.

    Returns a dict of arrays with one entry per tick: ``motion_index`` (int64), ``frame``
    (int64), ``playing`` (bool) — the state the tick's observations see, before the advance —
    and one (ticks, dimension) float64 array per observation name.
    """
    player = Player(motions, warn_unknown_keys=warn_unknown_keys)
    computer = ObservationComputer(motions, observation_names)
    log = ObservationLog(computer.dimensions)
    for row in session_rows:
        if row.keys:
            player.press(row.keys)
        if player.exit_requested:
            break
        state = player.tick(row.base_quat)
        log.append(state.motion_index, state.frame, state.playing, computer.compute(state))
    return log.arrays()


class ObservationLog:
    """Accumulates per-tick state and observation values; `arrays` gives the npz layout.

    Args:
        dimensions: observation name -> value length, in output order.
    """

    def __init__(self, dimensions: dict[str, int]) -> None:
        self.dimensions = dict(dimensions)
        self._motion_index: list[int] = []
        self._frame: list[int] = []
        self._playing: list[bool] = []
        self._values: dict[str, list[np.ndarray]] = {n: [] for n in self.dimensions}

    def __len__(self) -> int:
        return len(self._frame)

    def append(
        self, motion_index: int, frame: int, playing: bool, values: dict[str, np.ndarray]
    ) -> None:
        """Add one tick."""
        self._motion_index.append(motion_index)
        self._frame.append(frame)
        self._playing.append(playing)
        for name, buf in self._values.items():
            buf.append(values[name])

    def arrays(self) -> dict[str, np.ndarray]:
        """``motion_index``, ``frame``, ``playing`` (ticks,) and one (ticks, dim) array per name."""
        out: dict[str, np.ndarray] = {
            "motion_index": np.asarray(self._motion_index, dtype=np.int64),
            "frame": np.asarray(self._frame, dtype=np.int64),
            "playing": np.asarray(self._playing, dtype=bool),
        }
        for name, buf in self._values.items():
            dim = self.dimensions[name]
            out[name] = np.asarray(buf, dtype=np.float64).reshape(len(buf), dim)
        return out

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write `arrays` with ``np.savez`` (a temporary, then one rename)."""
        save_npz_atomically(path, self.arrays())
