"""`MotionCatalog`: the motions of a dataset for a viewer, listed cheaply and opened on demand.

Listing a dataset parses nothing: it discovers the motion folders (as the C++ reader does); a
motion's frame count is the line count of its ``joint_pos.csv``, counted when first asked for (a
viewer shows a page of the list, so a 142k-clip library lists in seconds and in bounded memory).
A motion is loaded only when it is opened (shown), and the last few opened stay loaded (an LRU of
`OPEN_MOTIONS`) so that switching back does not read them again. A motion is validated (strict,
`motionref.validate`) when it is opened or when a background worker gets to it (which keeps
nothing loaded); an invalid one keeps its first validation error and cannot be opened. With a
checker (``--check``), a valid motion also gets its physical-plausibility findings.

The catalog only reads: nothing under the dataset is ever written. It is thread-safe (one lock
around the entries); ``version`` grows on every change so a UI can tell when to redraw.
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from motionref.errors import InputError
from motionref.findings import Finding
from motionref.io.folder import (
    MotionFormatError,
    discover_motions,
    motion_from_scan,
    scan_folder,
)
from motionref.motion import FPS, Motion
from motionref.robot import g1
from motionref.validate.strict import MotionReport, validate_scan

Status = Literal["pending", "ok", "invalid"]
Checker = Callable[[Motion], list[Finding]]
"""Physical check of one motion (``motionref.validate.physical.check_motion`` or a stand-in)."""

FRAMES_FILE = "joint_pos.csv"
"""The file whose line count gives a motion's frame count before it is parsed."""

OPEN_MOTIONS = 4
"""Motions a catalog keeps loaded (the most recently opened); the others are read again when opened."""

_CHUNK = 1 << 20
_UNCOUNTED = object()


class MotionUnplayable(InputError):
    """A motion that cannot be played; the message is its (first) validation error."""


@dataclass
class MotionEntry:
    """One motion of the catalog.

    Attributes:
        name: folder name.
        path: the motion folder.
        counted: the frame count once known; read it as ``frames`` (line count of
            ``joint_pos.csv``, counted on first use, until validated, then exact; None when it
            cannot be told).
        status: ``pending`` (not validated yet), ``ok`` (plays) or ``invalid``.
        error: why the motion is invalid (its first validation error), else None.
        warnings: number of validation warnings.
        findings: physical-check findings (``--check``); None when not checked.
    """

    name: str
    path: Path
    counted: int | None | object = field(default=_UNCOUNTED, repr=False)
    """The frame count once known (`frames`); not counted yet until then."""
    status: Status = "pending"
    error: str | None = None
    warnings: int = 0
    findings: list[Finding] | None = None

    @property
    def frames(self) -> int | None:
        """Frame count: the line count of ``joint_pos.csv`` (counted on first use) until
        validated, then exact; None when it cannot be told."""
        if self.counted is _UNCOUNTED:
            self.counted = count_frames(self.path / FRAMES_FILE)
        return self.counted  # type: ignore[return-value]

    @frames.setter
    def frames(self, value: int | None) -> None:
        self.counted = value

    @property
    def duration(self) -> float | None:
        """Seconds at 50 Hz, or None when the frame count is unknown."""
        return None if self.frames is None else self.frames / FPS

    @property
    def playable(self) -> bool:
        return self.status != "invalid"

    @property
    def severity(self) -> str:
        """``pending``, ``invalid``, then by the check: ``error``, ``warning`` or ``ok``."""
        if self.status != "ok" or not self.findings:
            return self.status
        return "error" if any(f.severity == "error" for f in self.findings) else "warning"

    def status_text(self) -> str:
        """``pending``, ``invalid``, ``ok`` or, once checked, ``2 errors, 1 warning`` / ``clean``."""
        if self.status != "ok":
            return self.status
        if self.findings is None:
            return "ok"
        errors = sum(f.severity == "error" for f in self.findings)
        warnings = len(self.findings) - errors
        if not self.findings:
            return "clean"
        parts = []
        if errors:
            parts.append(f"{errors} error{'s' * (errors != 1)}")
        if warnings:
            parts.append(f"{warnings} warning{'s' * (warnings != 1)}")
        return ", ".join(parts)

    def label(self) -> str:
        """One line for a list: ``walk_01 · 250 f · 5.00 s · ok``."""
        frames = "? f" if self.frames is None else f"{self.frames} f"
        duration = "? s" if self.duration is None else f"{self.duration:.2f} s"
        return f"{self.name} · {frames} · {duration} · {self.status_text()}"

    def matches(self, query: str) -> bool:
        """Every whitespace-separated term of ``query`` occurs (case-insensitively) in the name or
        the status (so ``invalid`` or ``error`` finds motions by status)."""
        haystack = f"{self.name} {self.status_text()}".lower()
        return all(term in haystack for term in query.lower().split())


def count_frames(path: Path) -> int | None:
    """Frames of a CSV file from its line count (header excluded), without parsing it.

    A last line without a newline counts; None when the file cannot be read. Exact for a
    well-formed file; validation gives the exact count for the others.
    """
    lines = 0
    last = b"\n"
    try:
        with open(path, "rb") as fh:
            while chunk := fh.read(_CHUNK):
                lines += chunk.count(b"\n")
                last = chunk[-1:]
    except OSError:
        return None
    if last != b"\n":
        lines += 1
    return max(lines - 1, 0)


def playable_problem(motion: Motion) -> str | None:
    """Why a loaded motion cannot be shown on the G1 (None when it can)."""
    if motion.frames == 0:
        return "the motion has no frames"
    if motion.joint_pos is None or motion.joint_pos.shape[1] != g1.NUM_JOINTS:
        got = "no joint_pos.csv" if motion.joint_pos is None else f"{motion.joint_pos.shape[1]} joints"
        return f"joint_pos.csv must hold the {g1.NUM_JOINTS} G1 joints ({got})"
    if motion.root_pos is None or motion.root_quat is None:
        return "no root pose: body_pos.csv and body_quat.csv must hold the root (column group 0)"
    return None


def first_error(report: MotionReport) -> str | None:
    """The error text of a validation report (None when the motion is ok)."""
    if report.errors:
        more = f" (+{len(report.errors) - 1} more)" if len(report.errors) > 1 else ""
        return f"{report.errors[0]}{more}"
    if not report.compatible:
        reason = report.verdict.reason
        return str(reason) if reason is not None else "the C++ reader skips this motion"
    return None


class MotionCatalog:
    """The motions of one dataset folder, sorted by name (see the module docstring)."""

    def __init__(self, dataset: str | os.PathLike[str], checker: Checker | None = None) -> None:
        """List ``dataset`` (raises `motionref.io.MotionIOError` for a missing folder)."""
        self.dataset = Path(dataset)
        self.checker = checker
        self._lock = threading.RLock()
        self._entries: dict[str, MotionEntry] = {}
        self._open: OrderedDict[str, Motion] = OrderedDict()
        """The last `OPEN_MOTIONS` motions opened, the most recent last."""
        for folder in discover_motions(self.dataset):
            entry = MotionEntry(folder.name, folder)
            if not (folder / FRAMES_FILE).is_file():
                entry.status, entry.counted = "invalid", None
                entry.error = f"no {FRAMES_FILE}: nothing to play"
            self._entries[folder.name] = entry
        self.version = 0

    # ---- listing --------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    @property
    def names(self) -> list[str]:
        return list(self._entries)

    def entries(self) -> list[MotionEntry]:
        """Every entry, in name order."""
        with self._lock:
            return list(self._entries.values())

    def get(self, name: str) -> MotionEntry:
        """The entry of ``name`` (KeyError when the dataset has no such motion)."""
        return self._entries[name]

    def search(self, query: str) -> list[MotionEntry]:
        """Entries matching ``query`` (`MotionEntry.matches`), in name order; all when empty."""
        with self._lock:
            return [e for e in self._entries.values() if e.matches(query)]

    def pending(self) -> list[str]:
        """Names still to validate (or, with a checker, to check), in name order."""
        with self._lock:
            return [e.name for e in self._entries.values()
                    if e.status == "pending" or (self.checker and e.status == "ok" and e.findings is None)]

    def counts(self) -> dict[str, int]:
        """How many entries are ``pending`` / ``ok`` / ``invalid``."""
        with self._lock:
            counts = {"pending": 0, "ok": 0, "invalid": 0}
            for e in self._entries.values():
                counts[e.status] += 1
            return counts

    # ---- reading --------------------------------------------------------------------------------
    def loaded(self) -> list[str]:
        """Names of the motions kept loaded (at most `OPEN_MOTIONS`), the most recently opened last."""
        with self._lock:
            return list(self._open)

    def open(self, name: str, *, keep: bool = True) -> Motion:
        """Validate and load ``name``; raises `MotionUnplayable` (with the error) when invalid.

        The folder is read once: the same scan is validated and turned into the `Motion`; with
        ``keep`` (a motion to show) it stays loaded among the last `OPEN_MOTIONS`, and opening it
        again reads nothing. The checker is not run here (see `refresh`), so opening stays fast.
        """
        entry = self.get(name)
        if entry.status == "invalid":
            raise MotionUnplayable(entry.error or "invalid motion")
        with self._lock:
            motion = self._open.get(name)
            if motion is not None:
                self._open.move_to_end(name)
                return motion
        motion = self._read(name)
        if keep:
            with self._lock:
                self._open[name] = motion
                self._open.move_to_end(name)
                while len(self._open) > OPEN_MOTIONS:
                    self._open.popitem(last=False)
        return motion

    def _read(self, name: str) -> Motion:
        entry = self.get(name)
        scan = scan_folder(entry.path)
        report = validate_scan(scan)
        error = first_error(report)
        motion: Motion | None = None
        if error is None:
            try:
                motion = motion_from_scan(scan)
                error = playable_problem(motion)
            except MotionFormatError as exc:
                error = str(exc.findings[0]) if exc.findings else str(exc)
        if error is not None or motion is None:
            error = error or "invalid motion"
            self._update(name, status="invalid", error=error, warnings=len(report.warnings))
            raise MotionUnplayable(error)
        self._update(name, status="ok", error=None, frames=motion.frames, warnings=len(report.warnings))
        return motion

    def refresh(self, name: str) -> MotionEntry:
        """Validate ``name`` and, with a checker, check it, if not done yet; the entry afterwards
        (an invalid motion only gets its error recorded, nothing is raised)."""
        entry = self.get(name)
        done = entry.status == "invalid" or (
            entry.status == "ok" and (self.checker is None or entry.findings is not None))
        if done:
            return entry
        try:
            motion = self.open(name, keep=False)  # the background pass keeps nothing loaded
        except MotionUnplayable:
            return self.get(name)
        if self.checker is not None and self.get(name).findings is None:
            try:
                findings = self.checker(motion)
            except Exception as exc:  # noqa: BLE001 - a failing check is reported, not fatal
                findings = [Finding(code="check_error", severity="error", message=f"the physical check failed: {exc}")]
            self.set_findings(name, findings)
        return self.get(name)

    def set_findings(self, name: str, findings: list[Finding]) -> None:
        """Record the physical-check findings of ``name``."""
        self._update(name, findings=list(findings))

    def _update(self, name: str, **changes: object) -> None:
        with self._lock:
            entry = self._entries[name]
            for key, value in changes.items():
                setattr(entry, key, value)
            self.version += 1
