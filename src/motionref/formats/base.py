"""The contract every file format implements: `Format`, with the `Probe` it sniffs and the
`Evidence` it answers.

A format is one module in ``motionref/formats/`` holding one `Format` subclass (its name,
extensions, one-line description, ``sniff``, ``read`` and, when it can, ``write``) and is
listed once in `motionref.formats.FORMATS`. Detection, the ``--from`` / ``--to`` choices, their
help, ``motionref formats`` and the README table all come from that list.

Detection is two-step for containers whose layout only their content tells (pickles, a CSV
without header): a cheap pass (planning a folder of inputs) reads headers and zip listings only
and may answer a *pending* kind (`PICKLE`, or the headerless-CSV kind of `lafan_csv`); the
content pass (``Probe.content`` True) loads what it needs and hands it to ``read`` through
`Evidence.content`, so nothing is loaded twice.
"""

from __future__ import annotations

import io
import os
import zipfile
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from motionref.errors import SourceError
from motionref.formats.common import ImportOptions, ImportResult
from motionref.io.folder import motion_files
from motionref.io.limits import check_file_size, open_regular
from motionref.io.safe_pickle import load_pickle
from motionref.motion import Motion

PICKLE_EXTENSIONS = (".pkl", ".pickle", ".joblib")


@dataclass(frozen=True)
class PendingKind:
    """A container whose format its content decides (a pickle, a headerless CSV): what a folder
    plan calls it (``label``), what one input of it says (``single``), and ``description``."""

    name: str
    label: str
    single: str
    description: str = ""


PICKLE = PendingKind("pickle", "pickle (by content)", "format: decided by the pickle's content")
"""Pickles: every pickle format's ``sniff`` needs the unpickled content."""


@dataclass(frozen=True)
class Evidence:
    """What detection found: the ``format`` name (or a `PendingKind` name with ``pending`` set),
    why (``reason``), and the ``content`` it loaded to decide (handed on to ``read``)."""

    format: str
    reason: str
    content: Any = field(default=None, compare=False, repr=False)
    pending: PendingKind | None = None
    detected: bool = True
    """False when the user named the format (``--from``)."""


class Probe:
    """Cached looks at one input file for `Format.sniff`.

    ``content`` False (planning): only the first line of a CSV, the names inside a zip; a
    format whose layout needs more answers a pending `Evidence`. ``content`` True: sniffs may
    load the file (``pickle()``), once for all of them.
    """

    def __init__(self, path: str | os.PathLike[str], options: ImportOptions | None = None, *,
                 content: bool = True):
        self.path = Path(path)
        self.suffix = self.path.suffix.lower()
        self.options = options or ImportOptions()
        self.content = content
        self._first_line: str | None = None
        self._zip_names: set[str] | None = None
        self._pickle: Any = None
        self._pickle_loaded = False

    def first_line(self) -> str:
        """The first line of a text file (BOM and line end stripped)."""
        if self._first_line is None:
            try:
                # a regular file only (a FIFO would block); a first line is read up to 1 MiB
                with io.TextIOWrapper(open_regular(self.path), encoding="utf-8-sig", newline="") as fh:
                    self._first_line = fh.readline(1 << 20).rstrip("\r\n")
            except (OSError, UnicodeDecodeError) as exc:
                raise SourceError(f"{self.path.name}: cannot read ({exc})") from exc
        return self._first_line

    def first_cells(self) -> list[str]:
        """The comma-separated cells of the first line, stripped."""
        return [c.strip() for c in self.first_line().split(",")]

    def first_line_numeric(self) -> bool:
        try:
            [float(c) for c in self.first_cells()]
        except ValueError:
            return False
        return True

    def npz_keys(self) -> set[str]:
        """The array names inside an ``.npz`` (from the zip listing; nothing is loaded)."""
        if self._zip_names is None:
            try:
                check_file_size(self.path)  # a FIFO would block the zip reader
                with zipfile.ZipFile(self.path) as archive:
                    self._zip_names = {n[:-4] if n.endswith(".npy") else n for n in archive.namelist()}
            except (OSError, zipfile.BadZipFile) as exc:
                raise SourceError(f"{self.path.name}: not a readable .npz file ({exc})") from exc
        return self._zip_names

    def pickle(self) -> Any:
        """The unpickled content (restricted unpickler unless ``--allow-unsafe-pickle``), once."""
        if not self._pickle_loaded:
            self._pickle = load_pickle(self.path, allow_unsafe=self.options.allow_unsafe_pickle)
            self._pickle_loaded = True
        return self._pickle

    def pending(self, kind: PendingKind, reason: str) -> Evidence:
        return Evidence(kind.name, reason, pending=kind)


@dataclass(frozen=True)
class ReadOptions:
    """How to read one file: the user's ``importer`` options and what is known of this file."""

    importer: ImportOptions = field(default_factory=ImportOptions)
    name: str | None = None
    """Motion name of a one-motion file (default: the file stem)."""
    evidence: Evidence | None = None
    """What detection found (its ``content`` is used instead of reading the file again)."""
    rename_unsafe: bool = False
    """Many-motion files: rename keys that are unsafe folder names instead of skipping them."""
    want: Callable[[str], bool] | None = None
    """Many-motion files: a motion whose folder name this rejects is not built (``--resume``)."""

    @property
    def content(self) -> Any:
        return None if self.evidence is None else self.evidence.content

    @property
    def decided(self) -> str | None:
        """The detection reason when the format was detected (None for ``--from``)."""
        if self.evidence is None or not self.evidence.detected:
            return None
        return self.evidence.reason


class FolderSink:
    """Where `Format.write_folders` puts the motion folders of one input file (the convert
    job: it claims names, honours ``--force`` / ``--resume`` and records manifest rows)."""

    precision: int = 6
    """Decimals per CSV value of the folders written."""

    def save(self, name: str, files: dict[str, bytes], *, frames: int, joints: int, bodies: int,
             key: str = "") -> None:
        """Write one motion folder of ``files`` (or record why not)."""
        raise NotImplementedError

    def fail(self, name: str, why: str, key: str = "") -> None:
        """Record a motion of the input that cannot be converted."""
        raise NotImplementedError

    def note(self, result: ImportResult) -> None:
        """Record the notes and warnings of a read."""

    def keep(self, names: Sequence[str]) -> None:
        """Record motions left as they are (complete from an earlier run)."""


class Format(ABC):
    """One file format. Subclass it in its own module and list the instance in `FORMATS`."""

    name: ClassVar[str]
    """The ``--from`` / ``--to`` name."""
    extensions: ClassVar[tuple[str, ...]]
    """File name endings it reads (lower case, with the dot)."""
    description: ClassVar[str]
    """One line: layout, joint order, quaternion convention, units, fps."""
    source: ClassVar[str] = ""
    """Who writes such files (projects, tools), for ``motionref formats`` and the README."""
    title: ClassVar[str] = ""
    """A few words naming the format where it converts a file itself (``convert_file``)."""
    many_motions: ClassVar[bool] = False
    """One file holds several named motions (else one motion, named after the file)."""
    bundle: ClassVar[bool] = False
    """``write`` puts every motion in one file (else one file per motion)."""
    write_extension: ClassVar[str] = ""
    """Extension of the files ``write`` makes (empty: the format does not write)."""
    write_one: ClassVar[Callable[[Motion, Path], Path] | None] = None
    """A one-motion format's writer of one motion to one file (what `write` calls)."""
    sidecar: ClassVar[Callable[[Motion], str] | None] = None
    """The text of a same-stem ``.txt`` file written beside each exported file, for what the
    format cannot carry (a headerless CSV's rate and quaternion order) and `convert` reads back."""
    loader_fps: ClassVar[float | None] = None
    """For a format whose file holds no rate (its `sidecar` states it): the rate the target
    project's own loaders assume. ``export`` writes the motion's own rate unless ``--fps`` asks
    for this one (or another); a format that stores its rate has None and refuses ``--fps``."""

    def sniff(self, probe: Probe) -> Evidence | None:
        """Evidence that ``probe``'s file is in this format, None when it is not (default: the
        format is never detected, only named with ``--from``)."""
        return None

    def peek(self, head: bytes) -> bool:
        """Whether the first (decompressed) bytes of a pickle look like this format (a guess
        before loading; default: no)."""
        return False

    @abstractmethod
    def read(self, path: Path, options: ReadOptions) -> ImportResult:
        """The 50 Hz motions of ``path`` (iterate the result), with notes, warnings and the
        motions that could not be converted; `SourceError` for a file that cannot be read."""

    @property
    def writes(self) -> bool:
        return bool(self.write_extension)

    def write(self, motions: Sequence[Motion], path: Path) -> Path:
        """Write ``motions`` to ``path`` (one motion unless `bundle`)."""
        if type(self).write_one is None:
            raise SourceError(f"{self.name}: cannot be written")
        return type(self).write_one(motions[0], path)

    def write_folders(self, path: Path, options: ReadOptions, sink: FolderSink) -> str:
        """Convert ``path`` into motion folders through ``sink``; returns the format name used.

        Default: `read`, then each motion's folder files as `motionref.io.save_motion` writes
        them. A format whose folders must be written another way (as stored) overrides this.
        """
        result = self.read(path, options)
        if options.evidence is not None:
            result.notes.insert(0, f"format {self.name} ({options.evidence.reason})")
        sink.note(result)
        sink.keep(result.kept)
        for motion in result:
            sink.save(motion.name, motion_files(motion, sink.precision), frames=motion.frames,
                      joints=motion.num_joints, bodies=motion.num_bodies,
                      key=str(motion.info.get("source_key", "")))
        for name, why in result.skipped.items():
            sink.fail(name, why, key=name)
        return result.format

    def convert_file(self, path: Path, output: Path | None, options: ReadOptions, *, precision: int,
                     force: bool, resume: bool = False, jobs: int = 1) -> Any:
        """Convert one input file on its own, the way its own tools do (None: the generic
        convert job applies; ``jobs`` worker processes write motions side by side). The SONIC pickle
        overrides this to match the upstream converter."""
        return None


__all__ = ["PICKLE", "PICKLE_EXTENSIONS", "Evidence", "FolderSink", "Format", "PendingKind", "Probe",
           "ReadOptions"]
