"""Every file format motionref reads or writes, listed once, and one call to read any input.

`FORMATS` is the list: each entry is the `Format` of one module in this package (see
`motionref.formats.base` for the contract). Detection tries the formats in list order (the
first whose ``sniff`` answers wins, so a more specific layout comes before a looser one with
the same extension); ``--from`` / ``--to`` choices, their help, ``motionref formats`` and the
README table are generated from it. Adding a format: one module with a `Format` subclass, one
line here.

`detect` names the format of a file from its extension and content; `read_file` reads it with
that format into 50 Hz `Motion` s.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from motionref.errors import SourceError
from motionref.formats import (
    beyondmimic_npz,
    bones_csv,
    gmr_pkl,
    holosoma_npz,
    kimodo_csv,
    lafan_csv,
    mimickit_pkl,
    motion_lib,
    phc_pkl,
    protomotions_motion,
    qpos,
    sonic_pkl,
)
from motionref.formats.base import (
    PICKLE,
    PICKLE_EXTENSIONS,
    Evidence,
    FolderSink,
    Format,
    PendingKind,
    Probe,
    ReadOptions,
)
from motionref.formats.common import ImportOptions, ImportResult

FORMATS: list[Format] = [
    sonic_pkl.FORMAT,
    bones_csv.FORMAT,
    qpos.FORMAT,
    holosoma_npz.FORMAT,
    beyondmimic_npz.FORMAT,
    lafan_csv.FORMAT,
    kimodo_csv.FORMAT,
    gmr_pkl.FORMAT,
    phc_pkl.FORMAT,
    motion_lib.FORMAT,
    mimickit_pkl.FORMAT,
    protomotions_motion.FORMAT,
]
"""Every format, in detection order."""

DEFAULT_EXPORT = beyondmimic_npz.NAME
"""``export --to`` when none is given."""

PENDING_KINDS: tuple[PendingKind, ...] = (PICKLE, lafan_csv.HEADERLESS)
"""Containers whose format their content decides (a folder plan counts them as such)."""


def names() -> tuple[str, ...]:
    """Every ``--from`` name (besides ``auto``)."""
    return tuple(f.name for f in FORMATS)


def writable() -> tuple[str, ...]:
    """Every ``--to`` name."""
    return tuple(f.name for f in FORMATS if f.writes)


def get(name: str) -> Format:
    """The format called ``name``; `SourceError` listing the known ones otherwise."""
    for fmt in FORMATS:
        if fmt.name == name:
            return fmt
    raise SourceError(f"unknown format {name!r}; known: auto, {', '.join(names())}")


def pending_kind(name: str) -> PendingKind | None:
    return next((k for k in PENDING_KINDS if k.name == name), None)


def extensions(name: str = "auto") -> tuple[str, ...]:
    """File name endings of format ``name`` (``auto``: of every format)."""
    if name != "auto":
        return get(name).extensions
    seen: dict[str, None] = {}
    for fmt in FORMATS:
        seen.update(dict.fromkeys(fmt.extensions))
    return tuple(seen)


def description(name: str) -> str:
    """One line on a format (or a pending kind): layout, joint order, quaternions, units, fps."""
    kind = pending_kind(name)
    return kind.description if kind is not None else get(name).description


def choices_help(kind: str = "from") -> str:
    """The ``--from`` / ``--to`` help: every choice with its description."""
    listed = FORMATS if kind == "from" else [f for f in FORMATS if f.writes]
    return "; ".join(f"{f.name}: {f.description}" for f in listed)


def markdown_table() -> str:
    """The README's table of formats (``motionref formats --markdown``), from `FORMATS`."""
    lines = ["| format | reads | writes | source (who writes it) | layout |", "|---|---|---|---|---|"]
    for f in FORMATS:
        layout = f.description.replace("<", "&lt;").replace(">", "&gt;").replace("|", "\\|")
        lines.append(f"| `{f.name}` | {' '.join(f.extensions)} | {f.write_extension or '-'} | {f.source} | {layout} |")
    return "\n".join(lines) + "\n"


# ---- detection -----------------------------------------------------------------------------------
def detect(path: str | os.PathLike[str], options: ImportOptions | None = None, *,
           content: bool = True) -> Evidence:
    """The format of ``path``: the first format in `FORMATS` whose ``sniff`` answers.

    ``content`` False: a cheap look (CSV first line, zip listing) that may answer a pending
    kind (`PICKLE`, a headerless CSV); True: the content decides. `SourceError` when no format
    claims the file (the message says what was seen).
    """
    probe = Probe(path, options, content=content)
    for fmt in FORMATS:
        if probe.suffix in fmt.extensions:
            evidence = fmt.sniff(probe)
            if evidence is not None:
                return evidence
    raise SourceError(_unknown(probe))


def _unknown(probe: Probe) -> str:
    """Why no format claims a file, by its container."""
    name, ext = probe.path.name, probe.suffix
    if ext == ".csv":
        if not probe.first_line().strip():
            return f"{name}: empty CSV file"
        cells = probe.first_cells()
        return (f"{name}: unknown CSV layout (a header of {len(cells)} columns starting "
                f"{probe.first_line()[:60]!r}); pass --from")
    if ext == ".npz":
        return f"{name}: unknown npz layout (keys: {', '.join(sorted(probe.npz_keys()))}); pass --from"
    if ext in PICKLE_EXTENSIONS:
        known = ", ".join(f.name for f in FORMATS if ext in f.extensions)
        return (f"{name}: unknown layout: {describe_content(probe.pickle())}; none of the known pickle "
                f"formats ({known}) has these keys; pass --from to force one")
    if ext in extensions():
        return f"{name}: not a {ext} file of any known format; pass --from"
    return f"{name}: unknown input type {ext or '(no extension)'!r}; pass --from"


def describe_content(data: Any, limit: int = 12) -> str:
    """A short description of unpickled ``data``: its type and keys (and the first entry's keys)."""
    if not isinstance(data, dict):
        return f"a {type(data).__name__}, not a dict"
    keys = [str(k) for k in list(data)[:limit]]
    more = f" (+{len(data) - limit} more)" if len(data) > limit else ""
    text = f"a dict with keys {', '.join(keys) or '(none)'}{more}"
    first = next(iter(data.values()), None)
    if isinstance(first, dict):
        inner = ", ".join(str(k) for k in list(first)[:limit])
        text += f"; its first entry has keys {inner}"
    return text


def peek_pickle(path: str | os.PathLike[str], size: int = 1 << 16) -> Format | None:
    """A guess at a pickle's format from the key names in its first bytes, without loading it.

    Pickles store dict keys as plain strings, so the first motion's keys show early in the
    (decompressed) stream. None when the bytes do not tell.
    """
    from joblib.numpy_pickle_utils import _validate_fileobject_and_memmap

    try:
        with open(path, "rb") as fh, _validate_fileobject_and_memmap(fh, str(path), None) as (fobj, _):
            if isinstance(fobj, str):
                return None
            head = fobj.read(size)
    except Exception:  # any damage: let the full load report it
        return None
    return next((f for f in FORMATS if f.peek(head)), None)


def resolve(path: Path, name: str, options: ImportOptions) -> Evidence:
    """The evidence to read ``path`` with: ``auto`` (or a pending kind) detects from the
    content; a format name is taken as given (``--from``)."""
    if name == "auto" or pending_kind(name) is not None:
        found = detect(path, options, content=True)
        return Evidence(found.format, f"detected: {found.reason}", found.content)
    get(name)
    return Evidence(name, "--from", detected=False)


def read_resolved(path: Path, evidence: Evidence, options: ReadOptions) -> ImportResult:
    """Read ``path`` with the format ``evidence`` names; the result's notes start with it."""
    fmt = get(evidence.format)
    if path.suffix.lower() not in fmt.extensions:
        raise SourceError(f"{path.name}: --from {fmt.name} reads {', '.join(fmt.extensions)} files")
    result = fmt.read(path, options)
    result.notes.insert(0, f"format {fmt.name} ({evidence.reason})")
    return result


def read_file(
    path: str | os.PathLike[str],
    fmt: str = "auto",
    options: ImportOptions | None = None,
    name: str | None = None,
    *,
    rename_unsafe: bool = False,
) -> ImportResult:
    """Read one input file with format ``fmt`` (``auto``: `detect`).

    ``name``: the motion name of single-motion formats (default: the file stem). The result's
    ``notes`` start with what was detected. Raises `SourceError` (and the pickle loader's errors)
    for a file that cannot be read; motions inside a file that cannot be converted are listed in
    ``result.skipped``.
    """
    path = Path(path)
    options = options or ImportOptions()
    if not path.is_file():
        raise SourceError(f"{path}: {'not a file' if path.exists() else 'no such file'}")
    evidence = resolve(path, fmt, options)
    return read_resolved(path, evidence, ReadOptions(options, name, evidence, rename_unsafe))


__all__ = ["FORMATS", "PENDING_KINDS", "PICKLE", "Evidence", "FolderSink", "Format", "ImportOptions",
           "ImportResult", "PendingKind", "Probe", "ReadOptions", "describe_content", "description",
           "detect", "extensions", "get", "markdown_table", "names", "peek_pickle", "read_file", "read_resolved", "resolve",
           "writable"]
