"""Motion names that become folder names: checked so nothing is written outside the output."""

from __future__ import annotations

import hashlib
import re

from motionref.errors import UsageError

MAX_NAME_BYTES = 255

_CONTROL = re.compile(r"[\x00-\x1f\x7f]")
_PRINT_ESCAPED = re.compile(r"[\x00-\x08\x0a-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")
_BIDI = re.compile(r"[\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")
"""Bidirectional marks, embeddings, overrides and isolates: they reorder how a name displays
(``evil\u202egpj.exe`` shows as ``evilexe.jpg``)."""

WINDOWS_RESERVED = frozenset(
    ["CON", "PRN", "AUX", "NUL", "CONIN$", "CONOUT$"]
    + [f"{p}{i}" for p in ("COM", "LPT") for i in [*"123456789", "\u00b9", "\u00b2", "\u00b3"]]
)
"""Device names Windows reserves, with any extension (``aux.txt``) and in any case."""


def printable(value: str) -> str:
    """``value`` with control characters (tab aside) and bidirectional overrides escaped
    (``\\n``, ``\\x1b``, ``\\u202e``), for one-line messages."""
    if not _PRINT_ESCAPED.search(value):
        return value
    return _PRINT_ESCAPED.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), value)


def _windows_reserved(name: str) -> bool:
    return name.split(".", 1)[0].rstrip(" ").upper() in WINDOWS_RESERVED


class UnsafeNameError(UsageError):
    """A motion name that is not a safe single folder name."""


def name_problem(name: str) -> str | None:
    """Why ``name`` is not a safe folder name (None when it is)."""
    if name == "":
        return "the name is empty"
    if "/" in name or "\\" in name:
        return "the name contains a path separator"
    if name in (".", ".."):
        return "the name is a relative path component"
    if name.startswith("."):
        return "the name starts with a dot (hidden; the stack's reader skips it)"
    if _CONTROL.search(name):
        return "the name contains control characters"
    if _BIDI.search(name):
        return "the name contains bidirectional-override characters (they reorder how it displays)"
    if _windows_reserved(name):
        return "the name is a device name Windows reserves (CON, NUL, AUX, COM1...; with any extension)"
    if len(name.encode("utf-8", errors="surrogateescape")) > MAX_NAME_BYTES:
        return f"the name is longer than {MAX_NAME_BYTES} bytes"
    if name == "motion_summary.txt":
        return "the name is reserved (the reader skips a folder of that name)"
    return None


def safe_name(name: str) -> str:
    """A safe folder name derived from ``name`` (separators and control characters to '_')."""
    fixed = _CONTROL.sub("_", name.replace("/", "_").replace("\\", "_")).lstrip(".")
    fixed = _BIDI.sub("", fixed)
    if _windows_reserved(fixed):
        stem, dot, rest = fixed.partition(".")
        fixed = f"{stem}_{dot}{rest}"
    if fixed in ("", "motion_summary.txt"):
        fixed = "motion_" + hashlib.sha1(name.encode("utf-8", "surrogateescape")).hexdigest()[:8]
    encoded = fixed.encode("utf-8", errors="surrogateescape")
    if len(encoded) > MAX_NAME_BYTES:
        digest = hashlib.sha1(encoded).hexdigest()[:8]
        fixed = encoded[: MAX_NAME_BYTES - 9].decode("utf-8", errors="ignore") + "_" + digest
    return fixed


def check_motion_name(name: str, *, rename: bool = False, taken: set[str] | None = None) -> str:
    """Return the folder name for motion ``name``; raise `UnsafeNameError` unless ``rename``."""
    problem = name_problem(name)
    if problem is None:
        return name
    if not rename:
        raise UnsafeNameError(f"unsafe motion name {name!r}: {problem} (use --rename-unsafe to map it)")
    candidate = safe_name(name)
    taken = taken or set()
    base, i = candidate, 1
    while candidate in taken:
        i += 1
        candidate = f"{base[: MAX_NAME_BYTES - 8]}_{i}"
    return candidate


def name_from_key(key: str, *, taken: set[str], rename: bool = False) -> tuple[str, str | None]:
    """The folder name for motion key ``key`` of a many-motion file, and a note when it differs.

    A key that is a path (``/home/.../ASAP/SharedMotions/walk_0.5``) becomes its last component
    (dots kept: ``walk_0.5``). A name already in ``taken`` (another motion of the same file)
    gets the first free suffix ``_2``, ``_3``... Never writes over: the caller adds the result to
    ``taken``. A name that is still unsafe raises `UnsafeNameError` unless ``rename``
    (`check_motion_name`). The note reads ``motion key 'old' -> 'new' (why)``.
    """
    why = []
    name = key
    if ("/" in key or "\\" in key) and key.strip("/\\"):
        last = re.split(r"[\\/]+", key.strip("/\\"))[-1]
        if name_problem(last) is None:
            name, why = last, ["a path: its last component"]
    if name_problem(name) is not None:
        name = check_motion_name(name, rename=rename, taken=taken)
        why.append("unsafe name, --rename-unsafe")
    if name in taken:
        base, i = name, 2
        while f"{base[: MAX_NAME_BYTES - 8]}_{i}" in taken:
            i += 1
        name = f"{base[: MAX_NAME_BYTES - 8]}_{i}"
        why.append(f"{base!r} is taken by an earlier motion of the file")
    if name == key:
        return name, None
    return name, f"motion key {key!r} -> {name!r} ({'; '.join(why)})"
