"""CSV tables of the motion format: one header line, then one row of numbers per frame.

Reading gives two answers at once for every file:

- what the deployment stack's C++ reader sees (`ReaderView`: its frame count, which counts every
  line after the header, blank ones included, and how many values survive its lenient cell
  parsing), and
- a strict parse (`Table.values`) with a `Finding` for every problem, located by file, line
  (1 = header) and column (1-based cell number).

Well-formed files (the common case) take a fast path through pyarrow's multithreaded CSV parser;
anything unusual falls back to an exact line-by-line parser. Both give the same result on the
files the fast path accepts.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from motionref.findings import Finding
from motionref.io.cells import DBL_MIN, CellProblem, split_cells, stod_prefix, strict_number
from motionref.io.limits import DEFAULT_LIMITS, Limits, ResourceLimitError, read_bytes

# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReaderView:
    """What the C++ reader's ``ReadCSV`` makes of a file.

    ``frames`` is the number of lines after the header (``std::getline`` count minus one; -1 for
    an empty file, exactly as the C++ code returns it). ``values`` is how many cells parsed.
    """

    frames: int
    values: int


@dataclass
class Table:
    """A strictly parsed CSV table.

    ``values`` is (rows, columns) float64 when every data row has the same number of cells (bad
    cells are NaN there, and have a finding), else None. ``rows`` counts the non-blank data lines.
    """

    path: Path
    header: list[str]
    values: np.ndarray | None
    reader: ReaderView
    findings: list[Finding] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not any(f.severity == "error" for f in self.findings)


_MAX_EXPONENT_SAFE = 300
_EXPONENT = re.compile(rb"[eE][+-]?0*([0-9]+)")


def _looks_like_data(header_cells: list[str]) -> bool:
    cells = [c for c in header_cells if c.strip(" \t\r") != ""]
    return bool(cells) and all(strict_number(c)[1] is None for c in cells)


def read_table(path: str | os.PathLike[str], data: bytes | None = None, limits: Limits = DEFAULT_LIMITS) -> Table:
    """Read one CSV file of the format (header + rows), strictly and as the C++ reader would.

    A file beyond ``limits`` (size, values per row, rows) is not parsed: the table has no values
    and one ``resource_limit`` error.
    """
    path = Path(path)
    try:
        if data is None:
            data = read_bytes(path, limits)  # a regular file only (no FIFO, device), bounded
        elif len(data) > limits.max_file_bytes:
            raise ResourceLimitError(f"{path}: {len(data)} bytes is over the {limits.max_file_bytes}-byte limit")
        newlines = data.count(b"\n")
        if newlines > limits.max_frames + 1:
            raise ResourceLimitError(f"{path}: {newlines} lines is over the limit of {limits.max_frames} frames")
        header_end = data.find(b"\n")
        if data.count(b",", 0, header_end if header_end >= 0 else len(data)) >= limits.max_row_values:
            raise ResourceLimitError(f"{path}: header wider than the limit of {limits.max_row_values} values")
        # Rows wider than the limit are refused after splitting (fast path) or per line (exact
        # path); memory stays proportional to the file either way.
    except ResourceLimitError as exc:
        return Table(path, [], None, ReaderView(0, 0), [Finding(code="resource_limit", file=path.name, message=str(exc))])
    fast = _read_fast(path, data, newlines)
    if fast is not None and fast.values is not None and fast.values.shape[1] > limits.max_row_values:
        return Table(path, [], None, ReaderView(0, 0),
                     [Finding(code="resource_limit", file=path.name, message=f"rows wider than {limits.max_row_values} values")])
    return fast if fast is not None else _read_exact(path, data, limits)


def _read_fast(path: Path, data: bytes, newlines: int | None = None) -> Table | None:
    """Vectorized path for clean files (pyarrow compute kernels, GIL released).

    Returns None when the file needs the exact parser: blank lines, quotes, NUL bytes, ragged
    rows, cells pyarrow does not parse as a whole number, non-finite or out-of-range values.
    """
    first_nl = data.find(b"\n")
    if first_nl < 0:
        return None
    body = data[first_nl + 1 :]
    if not body:
        return None
    if b"\r" in body:
        if body.count(b"\r") != body.count(b"\r\n"):
            return None
        body = body.replace(b"\r\n", b"\n")
    header_line = data[:first_nl].decode("utf-8", errors="replace")
    header_cells = split_cells(header_line)
    if _looks_like_data(header_cells):
        return None
    if body.endswith(b"\n"):
        body = body[:-1]
    # Blank lines, quotes, NUL bytes, empty cells and text all fail the uniform-rows check or
    # the float cast below, and go to the exact parser.
    if newlines is None:
        newlines = data.count(b"\n")
    # one row per line after the header; a final newline ends the last row, it adds none
    rows = newlines - (1 if data.endswith(b"\n") else 0)
    flat_text = body.replace(b"\n", b",")
    try:
        # zero-copy view of the bytes as one string; a non-UTF-8 byte fails the float cast
        text = pa.LargeStringArray.from_buffers(
            1, pa.py_buffer(np.array([0, len(flat_text)], dtype=np.int64)), pa.py_buffer(flat_text)
        )
        cells = pc.split_pattern(text, ",").flatten()
        count = len(cells)
        cols = count // rows
        if cols == 0 or cols * rows != count:
            return None
        # Every row must hold exactly `cols` cells: the separator before cell k*cols must be a
        # newline of the original text. split_pattern drops one separator byte per cell, so cell
        # i starts at offsets[i] + i in the text.
        offsets = np.frombuffer(cells.buffers()[1], dtype=np.int64)[cells.offset : cells.offset + count + 1]
        starts = np.arange(cols, count, cols)
        if not (np.frombuffer(body, dtype=np.uint8)[offsets[starts] + starts - 1] == 10).all():
            return None
        flat = pc.cast(cells, pa.float64()).to_numpy()
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
        return None
    values = flat.reshape(rows, cols)
    if values.size and not np.isfinite(values).all():
        return None
    if values.size and ((values != 0) & (np.abs(values) < DBL_MIN)).any():
        return None
    if b"e" in body or b"E" in body:
        # A zero may hide an underflow ("1e-400") that strtod drops: check large exponents.
        # (a run over 3 digits is large without int(), which refuses 4300-digit strings)
        if any(len(e) > 3 or (len(e) == 3 and int(e) >= _MAX_EXPONENT_SAFE) for e in _EXPONENT.findall(body)):
            return None
    header = [c.strip(" \t\r") for c in header_cells]
    findings: list[Finding] = []
    if header and len(header) != values.shape[1]:
        findings.append(
            Finding(
                code="header_mismatch", file=path.name, line=1,
                message=f"the header names {len(header)} columns but the rows hold {values.shape[1]}",
                severity="warning",
            )
        )
    return Table(path, header, np.ascontiguousarray(values), ReaderView(rows, int(values.size)), findings)


def _read_exact(path: Path, data: bytes, limits: Limits = DEFAULT_LIMITS) -> Table:
    """Line-by-line parser: the C++ reader's view and strict findings with positions."""
    fname = path.name
    text = data.decode("utf-8", errors="surrogateescape")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()  # getline does not yield an empty piece after the final newline
    findings: list[Finding] = []
    if not lines:
        findings.append(Finding(code="empty_file", file=fname, message="the file is empty (no header, no frames)"))
        return Table(path, [], None, ReaderView(-1, 0), findings)

    header_cells = split_cells(lines[0])
    header = [c.strip(" \t\r") for c in header_cells]
    data_lines = lines[1:]
    if _looks_like_data(header_cells):
        findings.append(
            Finding(
                code="missing_header",
                file=fname,
                line=1,
                message="the first line holds numbers, not a header: the C++ reader always skips line 1, "
                "so this frame is lost",
            )
        )

    reader_values = 0
    rows: list[list[float]] = []
    row_lines: list[int] = []
    blank_lines: list[int] = []
    widths: dict[int, int] = {}
    cell_findings = 0
    max_cell_findings = 50
    for i, line in enumerate(data_lines):
        lineno = i + 2
        if line.count(",") >= limits.max_row_values:
            findings.append(Finding(code="resource_limit", file=fname, line=lineno,
                                    message=f"row wider than {limits.max_row_values} values: not parsed"))
            return Table(path, header, None, ReaderView(len(lines) - 1, reader_values), findings)
        cells = split_cells(line)
        for cell in cells:
            if stod_prefix(cell) is not None:
                reader_values += 1
        if line.strip(" \t\r") == "":
            blank_lines.append(lineno)
            continue
        row: list[float] = []
        for col, cell in enumerate(cells, start=1):
            value, problem = strict_number(cell)
            if problem is None:
                row.append(value)  # type: ignore[arg-type]
                continue
            row.append(math.nan)
            cell_findings += 1
            if cell_findings <= max_cell_findings:
                findings.append(Finding(code=problem, file=fname, line=lineno, column=col, message=_cell_message(problem, cell)))
        if line.rstrip("\r").endswith(","):
            findings.append(Finding(code="trailing_comma", file=fname, line=lineno, column=len(cells) + 1,
                                    message="the line ends with a comma (the reader ignores it)", severity="warning"))
        rows.append(row)
        row_lines.append(lineno)
        widths[len(row)] = widths.get(len(row), 0) + 1
    if cell_findings > max_cell_findings:
        findings.append(
            Finding(code="unparsable_cell", file=fname, message=f"{cell_findings - max_cell_findings} more bad cells not listed")
        )

    for lineno in blank_lines:
        where = "at the end of the file" if lineno == len(lines) else "inside the data"
        findings.append(
            Finding(
                code="blank_line",
                file=fname,
                line=lineno,
                message=f"blank line {where}: the C++ reader counts it as a frame with no values",
            )
        )

    values: np.ndarray | None
    expected_width = len(header) if header and not _looks_like_data(header_cells) else None
    if widths:
        common = max(widths.items(), key=lambda kv: (kv[1], kv[0]))[0]
        reference = expected_width if expected_width in widths else common
        if len(widths) > 1:
            for lineno, row in zip(row_lines, rows, strict=True):
                if len(row) != reference:
                    findings.append(
                        Finding(
                            code="ragged_row",
                            file=fname,
                            line=lineno,
                            message=f"{len(row)} cells where the file has {reference}",
                        )
                    )
            values = None
        else:
            values = np.array(rows, dtype=np.float64).reshape(len(rows), common)
            if expected_width is not None and common != expected_width:
                findings.append(
                    Finding(
                        code="header_mismatch",
                        file=fname,
                        line=1,
                        message=f"the header names {expected_width} columns but the rows hold {common}",
                        severity="warning",
                    )
                )
    else:
        values = np.empty((0, len(header)))

    return Table(path, header, values, ReaderView(len(lines) - 1, reader_values), findings)


def _cell_message(problem: str, cell: str) -> str:
    shown = cell.strip(" \t\r")
    if len(shown) > 40:
        shown = shown[:37] + "..."
    if problem == CellProblem.NON_FINITE:
        return f"{shown!r} is not a finite number (the C++ reader loads it as {shown.lower()})"
    if problem == CellProblem.OUT_OF_RANGE:
        return f"{shown!r} is out of double range: the C++ reader drops it and shifts the row"
    reader_value = stod_prefix(cell)
    if reader_value is None:
        return f"{shown!r} is not a number: the C++ reader drops it and shifts the rest of the file"
    return f"{shown!r} is not a number: the C++ reader reads it as {reader_value!r}"


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------

LOSSLESS = 17
"""``precision`` at or above this writes the shortest round-trip representation (exact)."""


def format_rows(values: np.ndarray, precision: int = 6) -> bytes:
    """Rows of numbers as CSV bytes, each value exactly like Python's ``f"{v:.{precision}f}"``.

    ``precision >= 17`` writes ``repr(float(v))`` instead (shortest exact representation, which
    may use scientific notation; the C++ reader parses it), except that subnormal values, which
    the C++ reader cannot read, are written as zero. Lines end with ``\\n``.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = values[None, :]
    rows, cols = values.shape
    if rows == 0:
        return b""
    if cols == 0:
        return b"\n" * rows
    if precision >= LOSSLESS:
        # The C++ reader drops subnormals (strtod ERANGE) and shifts the row: write them as zero.
        values = np.where(np.abs(values) < DBL_MIN, 0.0 * values, values)
        return "".join(",".join(map(repr, r)) + "\n" for r in values.tolist()).encode()
    if precision > 9:
        fmt = f"{{:.{precision}f}}".format
        return "".join(",".join(map(fmt, r)) + "\n" for r in values.tolist()).encode()
    return _format_fixed_vectorized(values, precision)


def _format_fixed_vectorized(values: np.ndarray, precision: int) -> bytes:
    """``.{precision}f`` formatting of every value at numpy speed (digits by integer arithmetic).

    Characters are laid out as a (width, values) uint8 grid, 0 meaning "no character", then
    compacted; values whose float64 scaling is too close to a rounding tie, non-finite or huge
    values are formatted by Python and spliced in by row.
    """
    rows, cols = values.shape
    flat = values.ravel()
    count = flat.size
    scale = 10.0**precision
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = np.abs(flat) * scale
        ok = np.isfinite(scaled) & (scaled < 2.0**50)
        scaled[~ok] = 0.0
        # Too close to a rounding tie to trust the float64 product: format those in Python.
        dist = np.abs(scaled - np.floor(scaled) - 0.5)
        ok &= dist > 4.0 * np.spacing(scaled)
    n = np.rint(scaled).astype(np.int64)
    iscale = 10**precision
    int_part = n // iscale
    frac_part = n - int_part * iscale
    max_int = int(int_part.max()) if count else 0
    int_digits_max = len(str(max_int))
    width = 1 + int_digits_max + (1 + precision if precision > 0 else 0) + 1
    grid = np.zeros((width, count), dtype=np.uint8)
    grid[0] = np.signbit(flat) * np.uint8(ord("-"))
    rest = int_part
    for k in range(int_digits_max):
        quotient = rest // 10
        digit = (rest - quotient * 10).astype(np.uint8) + np.uint8(48)
        if k > 0:  # no leading zeros; the units digit is always written
            digit *= rest > 0
        grid[int_digits_max - k] = digit
        rest = quotient
    pos = 1 + int_digits_max
    if precision > 0:
        grid[pos] = ord(".")
        rest = frac_part
        for k in range(precision):
            quotient = rest // 10
            grid[pos + precision - k] = (rest - quotient * 10).astype(np.uint8) + np.uint8(48)
            rest = quotient
        pos += 1 + precision
    sep = np.full(cols, ord(","), dtype=np.uint8)
    sep[-1] = ord("\n")
    grid[pos] = np.tile(sep, rows)
    chars = np.ascontiguousarray(grid.T)
    present = chars != 0
    fast = chars[present].tobytes()
    if ok.all():
        return fast
    # Rare slow values (non-finite, huge, near ties): splice rows formatted in Python.
    fmt = f"{{:.{precision}f}}".format
    bad_rows = np.unique(np.nonzero(~ok)[0] // cols)
    lengths = present.sum(axis=1).reshape(rows, cols).sum(axis=1)
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    pieces: list[bytes] = []
    start = 0
    for r in bad_rows.tolist():
        pieces.append(fast[offsets[start] : offsets[r]])
        pieces.append((",".join(fmt(v) for v in values[r].tolist()) + "\n").encode())
        start = r + 1
    pieces.append(fast[offsets[start] :])
    return b"".join(pieces)


def format_table(header: list[str], values: np.ndarray, precision: int = 6) -> bytes:
    """A whole CSV file: the header line, then the rows."""
    return (",".join(header) + "\n").encode() + format_rows(values, precision)
