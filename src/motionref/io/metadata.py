"""``metadata.txt``, ``info.txt`` and ``motion_summary.txt``: parsing and writing.

The C++ reader takes two things from ``metadata.txt``: the line after ``Body part indexes:``
(every run of digits on it is one index) and ``Total timesteps: N`` (noted, then overridden by
the CSV frame count). `parse_metadata` returns both the reader's view and strict findings.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from motionref.findings import Finding
from motionref.io.limits import ResourceLimitError, read_bytes

INDEX_LINE = "Body part indexes:"
TIMESTEPS_LINE = "Total timesteps:"
INT_MAX = 2**31 - 1


@dataclass
class Metadata:
    """What ``metadata.txt`` says.

    ``reader_indexes`` is what the C++ reader parses (empty when the line is missing);
    ``indexes`` the strictly parsed list (None when missing or malformed);
    ``reader_aborts`` is True when the reader's ``std::stoi`` would throw (an index beyond
    int range), which terminates the whole C++ program.
    """

    reader_indexes: list[int] = field(default_factory=list)
    indexes: list[int] | None = None
    timesteps: int | None = None
    index_line: int | None = None
    reader_aborts: bool = False
    findings: list[Finding] = field(default_factory=list)


_DIGIT_RUNS = re.compile(r"[0-9]+")


def _is_strict_index_list(text: str) -> bool:
    """Whether ``text`` is a bracketed list of integers, in one linear pass (no backtracking).

    The language: blanks, ``[``, then digit runs separated by blanks and at most one comma
    each, an optional trailing comma (or a lone comma in an empty list), ``]``, blanks.
    Blanks are ``str.isspace`` characters and digits ``str.isdecimal`` ones, as the ``\\s`` and
    ``\\d`` of the regular expression this replaces (which backtracked exponentially on a list
    without its ``]``).
    """
    stripped = text.strip()
    if len(stripped) < 2 or stripped[0] != "[" or stripped[-1] != "]":
        return False
    inner = stripped[1:-1]
    if _NOT_LIST_CHAR.search(inner):
        return False
    # Blanks only separate numbers (and numbers with blanks between may be one): drop them, and
    # each digit run becomes one "0"; what is left alternates strictly, so the last pattern
    # cannot backtrack.
    squeezed = _ANY_DIGITS.sub("0", _BLANKS.sub("", inner))
    return squeezed in ("", ",") or _SQUEEZED_LIST.fullmatch(squeezed) is not None


_NOT_LIST_CHAR = re.compile(r"[^\s\d,]")
_BLANKS = re.compile(r"\s+")
_ANY_DIGITS = re.compile(r"\d+")
_SQUEEZED_LIST = re.compile(r"0(?:,0)*,?")


_MAX_INDEX_DIGITS = 19
"""Digit runs longer than this (leading zeros aside) are not converted: ``int()`` of a
4300-digit run raises, and anything over 10 digits is beyond ``int`` for the reader anyway."""


def _run_value(run: str) -> int:
    digits = run.lstrip("0") or "0"
    return int(digits) if len(digits) <= _MAX_INDEX_DIGITS else 10**_MAX_INDEX_DIGITS


def parse_metadata(text: str, file: str = "metadata.txt") -> Metadata:
    """Parse ``metadata.txt`` text the C++ way and the strict way."""
    meta = Metadata()
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    i = 0
    while i < len(lines):
        line = lines[i]
        if INDEX_LINE in line:
            if i + 1 < len(lines):
                index_text = lines[i + 1]
                runs = _DIGIT_RUNS.findall(index_text)
                meta.reader_indexes = [_run_value(r) for r in runs]
                if any(v > INT_MAX for v in meta.reader_indexes):
                    meta.reader_aborts = True
                meta.index_line = i + 2
                meta.indexes = _strict_indexes(index_text, i + 2, file, meta.findings)
                i += 2  # the reader consumes the index line
                continue
            meta.reader_indexes = []
            meta.indexes = None
            meta.findings.append(Finding(code="missing_body_indexes", file=file, line=i + 1,
                                         message="'Body part indexes:' is the last line: no index list follows"))
        elif TIMESTEPS_LINE in line:
            parts = line.split()
            try:
                meta.timesteps = int(parts[2]) if len(parts) >= 3 else None
            except ValueError:
                meta.findings.append(Finding(code="bad_timesteps", file=file, line=i + 1,
                                             message=f"cannot read the timestep count in {line.strip()!r}", severity="warning"))
        i += 1
    if meta.index_line is None and not any(f.code == "missing_body_indexes" for f in meta.findings):
        meta.findings.append(
            Finding(code="missing_body_indexes", file=file,
                    message="no 'Body part indexes:' line: the stack loads the motion without body-part alignment",
                    severity="warning")
        )
    return meta


def _strict_indexes(text: str, lineno: int, file: str, findings: list[Finding]) -> list[int] | None:
    stripped = text.strip()
    if not _is_strict_index_list(text):
        if stripped.startswith("[") and "]" not in stripped:
            msg = ("the index list continues past this line (a wrapped numpy print?): the C++ reader "
                   "reads only this line")
        else:
            msg = f"expected a bracketed list of non-negative integers, got {stripped[:60]!r}"
        findings.append(Finding(code="bad_body_indexes", file=file, line=lineno, message=msg))
        return None
    runs = _DIGIT_RUNS.findall(text)
    if any(len(r.lstrip("0")) > _MAX_INDEX_DIGITS for r in runs):
        findings.append(Finding(code="bad_body_indexes", file=file, line=lineno,
                                message=f"an index over {_MAX_INDEX_DIGITS} digits long: not a body index"))
        return None
    return [_run_value(r) for r in runs]


def read_metadata(path: Path) -> Metadata:
    """Parse a ``metadata.txt`` file (a regular file within the size limit, else one
    ``resource_limit`` error and no indexes)."""
    try:
        data = read_bytes(path)
    except ResourceLimitError as exc:
        return Metadata(findings=[Finding(code="resource_limit", file=path.name, message=str(exc))])
    return parse_metadata(data.decode("utf-8", errors="replace"), path.name)


# ---------------------------------------------------------------------------------------------
# writing (our own files; the upstream converter's exact bytes live in sources/sonic_pkl.py)
# ---------------------------------------------------------------------------------------------


def format_indexes(indexes: list[int]) -> str:
    """One line in numpy's print style (``[ 0  4 10]``), never wrapped: the reader reads one line."""
    if not indexes:
        return "[]"
    width = max(len(str(i)) for i in indexes)
    return "[" + " ".join(f"{i:>{width}}" for i in indexes) + "]"


def format_metadata(name: str, indexes: list[int] | None, timesteps: int,
                    arrays: dict[str, np.ndarray]) -> str:
    out = [f"Metadata for: {name}", "=" * 30, ""]
    if indexes is not None:
        out += [INDEX_LINE, format_indexes(indexes), ""]
    out += [f"{TIMESTEPS_LINE} {timesteps}", "", "Data arrays summary:"]
    out += [f"  {key}: {tuple(a.shape)} ({a.dtype})" for key, a in arrays.items()]
    return "\n".join(out) + "\n"


def format_info(name: str, arrays: dict[str, np.ndarray], extra: dict[str, object] | None = None) -> str:
    """Human-readable ``info.txt`` (not read by the stack)."""
    out = [f"Motion Information: {name}", "=" * 50, ""]
    for key, a in arrays.items():
        out.append(f"{key}:")
        out.append(f"  Shape: {tuple(a.shape)}")
        out.append(f"  Dtype: {a.dtype}")
        if a.size:
            flat = a.ravel()
            out.append(f"  Range: [{np.nanmin(flat):.3f}, {np.nanmax(flat):.3f}]")
            out.append(f"  Sample: {flat[:5]}")
        out.append("")
    for key, value in (extra or {}).items():
        out.append(f"{key}:")
        out.append(f"  Value: {value}")
        out.append("")
    return "\n".join(out) + "\n"


def format_summary(entries: list[tuple[str, int, int, int]]) -> str:
    """``motion_summary.txt``: (name, timesteps, joints, bodies) per motion, upstream layout."""
    out = ["G1 Motion Capture Data Summary", "=" * 40, "", f"Total motion sequences: {len(entries)}", "",
           "Detailed motion list:"]
    for name, frames, joints, bodies in entries:
        out += [f"  {name}:", f"    Timesteps: {frames}", f"    Joints: {joints}", f"    Body parts: {bodies}", ""]
    return "\n".join(out) + "\n"
