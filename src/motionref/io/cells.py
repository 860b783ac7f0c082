"""How one CSV cell becomes a number: the C++ reader's way and the strict way.

The deployment stack's reader passes every cell to C++ ``std::stod``: leading whitespace is
skipped, the longest valid floating-point prefix is converted and the rest of the cell ignored;
a cell without a valid prefix, or whose value is out of double range (overflow *and* underflow,
which ``strtod`` reports as ``ERANGE``), throws and is silently dropped. `stod_prefix` reproduces
that. `strict_number` is what a careful reader accepts: the whole cell is one finite decimal
number (optionally signed, optionally in scientific notation, surrounded by blanks).
"""

from __future__ import annotations

import math
import re

# strtod's grammar in the "C" locale (ASCII digits only): hex floats, decimal floats,
# inf/infinity, nan with an optional (n-char-sequence).
_STOD_PREFIX = re.compile(
    r"[ \t\n\v\f\r]*"
    r"(?P<tok>[+-]?(?:"
    r"(?P<hex>0[xX](?:[0-9a-fA-F]+(?:\.[0-9a-fA-F]*)?|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?)"
    r"|(?P<dec>(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
    r"|(?P<inf>[iI][nN][fF](?:[iI][nN][iI][tT][yY])?)"
    r"|(?P<nan>[nN][aA][nN](?:\([0-9A-Za-z_]*\))?)"
    r"))"
)

# "[0-9]+(?:\.[0-9]*)?" and not "[0-9]+\.?[0-9]*": the latter splits a run of digits every way
# before failing, quadratic in the cell length (8000 digits and an "x" took 17 s).
_STRICT_NUMBER = re.compile(r"[ \t\r]*[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t\r]*")
_NON_FINITE = re.compile(r"[ \t\r]*[+-]?(?:inf(?:inity)?|nan(?:\([0-9a-z_]*\))?)[ \t\r]*", re.IGNORECASE)

DBL_MIN = 2.2250738585072014e-308
"""Smallest normal double: ``strtod`` flags results below it (subnormal or flushed) as ERANGE."""


def stod_prefix(cell: str) -> float | None:
    """The value C++ ``std::stod(cell)`` returns, or None where it throws (the reader drops it)."""
    m = _STOD_PREFIX.match(cell)
    if m is None:
        return None
    tok = m.group("tok")
    negative = tok.startswith("-")
    if m.group("inf") is not None:
        return -math.inf if negative else math.inf
    if m.group("nan") is not None:
        return math.nan
    try:
        value = float.fromhex(tok) if m.group("hex") is not None else float(tok)
    except OverflowError:
        return None
    if math.isinf(value):
        return None  # overflow: ERANGE
    if abs(value) < DBL_MIN and _has_nonzero_mantissa(m):
        return None  # underflow (to zero or to a subnormal): ERANGE
    return value


def _has_nonzero_mantissa(m: re.Match[str]) -> bool:
    hex_part = m.group("hex")
    if hex_part is not None:
        return re.search(r"[1-9a-fA-F]", re.split(r"[pP]", hex_part[2:])[0]) is not None
    return re.search(r"[1-9]", re.split(r"[eE]", m.group("dec"))[0]) is not None


class CellProblem:
    """Why a cell is rejected by the strict parser (a short code and a phrase)."""

    UNPARSABLE = "unparsable_cell"
    NON_FINITE = "non_finite"
    OUT_OF_RANGE = "out_of_range"


def strict_number(cell: str) -> tuple[float | None, str | None]:
    """Parse a whole cell strictly: ``(value, None)`` or ``(None, problem_code)``.

    NaN and infinities are recognised (returned with code ``non_finite``) so a report can say
    what they are rather than "unparsable".
    """
    if _STRICT_NUMBER.fullmatch(cell):
        value = float(cell)
        if math.isinf(value):
            return None, CellProblem.OUT_OF_RANGE
        if value != 0.0 and abs(value) < DBL_MIN:
            return None, CellProblem.OUT_OF_RANGE
        if value == 0.0 and re.search(r"[1-9]", re.split(r"[eE]", cell)[0]):
            return None, CellProblem.OUT_OF_RANGE
        return value, None
    if _NON_FINITE.fullmatch(cell):
        return None, CellProblem.NON_FINITE
    return None, CellProblem.UNPARSABLE


def split_cells(line: str) -> list[str]:
    """Split a line like ``std::getline(ss, cell, ',')``: a trailing comma adds no cell."""
    if line == "":
        return []
    cells = line.split(",")
    if cells[-1] == "":
        cells.pop()
    return cells
