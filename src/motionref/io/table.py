"""CSV tables of the motion format: one header line, then one row of numbers per frame.

Reading gives two answers at once for every file:

- what the deployment stack's C++ reader sees (`ReaderView`: its frame count, which counts every
  line after the header, blank ones included, and how many values survive its lenient cell
  parsing), and
- a strict parse (`Table.values`) with a `Finding` for every problem, located by file, line
  (1 = header) and column (1-based cell number).

Well-formed files (the common case) take a fast path: the compiled kernel (``_csv.c``, one pass
over the bytes) where it is built and the text is plain decimal cells, else pyarrow's compute
kernels; anything unusual falls back to an exact line-by-line parser. All three give the same
result on the files the fast paths accept.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
from dataclasses import dataclass, field
from functools import cache, lru_cache
from pathlib import Path

import numpy as np

from motionref import native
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
    """Fast path for clean files (the compiled kernel, else pyarrow's compute kernels).

    Returns None when the file needs the exact parser: blank lines, quotes, NUL bytes, ragged
    rows, cells that are not one whole number, non-finite or out-of-range values.
    """
    first_nl = data.find(b"\n")
    if first_nl < 0:
        return None
    body = data[first_nl + 1 :]
    if not body:
        return None
    header, header_is_data = _fast_header(data[:first_nl])
    if header_is_data:
        return None
    values = _parse_clean_rows(body)
    if values is None:
        values = _parse_rows_pyarrow(body, newlines - 1 if newlines is not None else None, data.endswith(b"\n"))
    if values is None:
        return None
    findings: list[Finding] = []
    if header and len(header) != values.shape[1]:
        findings.append(
            Finding(
                code="header_mismatch", file=path.name, line=1,
                message=f"the header names {len(header)} columns but the rows hold {values.shape[1]}",
                severity="warning",
            )
        )
    return Table(path, list(header), values, ReaderView(values.shape[0], int(values.size)), findings)


_CACHED_HEADER_BYTES = 65536
"""Header lines up to this size are parsed once per process (`_fast_header`); a longer one (a
hostile file's) is parsed each time rather than kept."""


def _fast_header(line: bytes) -> tuple[tuple[str, ...], bool]:
    """The header names of a first line and whether it holds numbers instead (cached: the files
    of a dataset share a few headers, and checking each name is most of a small file's time)."""
    return _parse_header(line) if len(line) > _CACHED_HEADER_BYTES else _parse_header_cached(line)


def _parse_header(line: bytes) -> tuple[tuple[str, ...], bool]:
    cells = split_cells(line.decode("utf-8", errors="replace"))
    return tuple(c.strip(" \t\r") for c in cells), _looks_like_data(cells)


_parse_header_cached = lru_cache(maxsize=64)(_parse_header)


def _parse_clean_rows(body: bytes) -> np.ndarray | None:
    """The rows of ``body`` by the compiled kernel (``io/_csv.c``: one pass, plain decimal cells
    only, correctly rounded, no subnormal), or None when it is not built or the text is not that
    clean."""
    kernel = native.library("motionref.io._csv")
    if kernel is None:
        return None
    capacity = len(body) // 2 + 1  # cells at most (each takes a byte and a separator); pages
    flat = np.empty(capacity)  # not written are never touched, so never resident
    rows, cols = ctypes.c_long(0), ctypes.c_long(0)
    failed = kernel.motionref_parse_rows(
        ctypes.c_char_p(body), ctypes.c_long(len(body)), ctypes.c_void_p(flat.ctypes.data), ctypes.c_long(capacity),
        ctypes.byref(rows), ctypes.byref(cols),
    )
    if failed:
        return None
    flat.resize(rows.value * cols.value, refcheck=False)  # in place: the unused pages are given back
    return flat.reshape(rows.value, cols.value)


def _parse_rows_pyarrow(body: bytes, body_newlines: int | None, final_newline: bool) -> np.ndarray | None:
    """The rows of ``body`` by pyarrow's compute kernels (GIL released), or None when the text
    needs the exact parser (see `_read_fast`)."""
    # lazy: pyarrow takes ~0.2 s to import, and writing (convert, save) never needs it
    import pyarrow as pa
    import pyarrow.compute as pc

    # one row per line after the header; a final newline ends the last row, it adds none
    rows = (body.count(b"\n") if body_newlines is None else body_newlines) + (0 if final_newline else 1)
    if b"\r" in body:
        if body.count(b"\r") != body.count(b"\r\n"):
            return None
        body = body.replace(b"\r\n", b"\n")
    if body.endswith(b"\n"):
        body = body[:-1]
    # Blank lines, quotes, NUL bytes, empty cells and text all fail the uniform-rows check or
    # the float cast below, and go to the exact parser.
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
    return np.ascontiguousarray(values)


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
    the C++ reader cannot read, are written as zero. Lines end with ``\\n``. float32 values are
    written as the float64 numbers they are (as Python formats them), without a copy.
    """
    values = np.asarray(values)
    if values.dtype != np.float32:
        values = values.astype(np.float64, copy=False)
    if values.ndim == 1:
        values = values[None, :]
    rows, cols = values.shape
    if rows == 0:
        return b""
    if cols == 0:
        return b"\n" * rows
    if precision >= LOSSLESS:
        # The C++ reader drops subnormals (strtod ERANGE) and shifts the row: write them as zero.
        values = values.astype(np.float64)
        values = np.where(np.abs(values) < DBL_MIN, 0.0 * values, values)
        return "".join(",".join(map(repr, r)) + "\n" for r in values.tolist()).encode()
    if precision > 9 or precision == 0:
        return _format_python(values, precision)
    # blocks of a few thousand values: the work arrays stay in the CPU caches
    step = max(1, _BLOCK_VALUES // cols)
    if rows <= step:
        return _format_fixed_vectorized(values, precision)
    return b"".join(_format_fixed_vectorized(values[i : i + step], precision) for i in range(0, rows, step))


_BLOCK_VALUES = 4096
"""Values formatted per block (measured fastest between 2,000 and 8,000 on the 2-core machine)."""


def _format_python(values: np.ndarray, precision: int) -> bytes:
    fmt = f"{{:.{precision}f}}".format
    return "".join(",".join(map(fmt, r)) + "\n" for r in values.tolist()).encode()


@cache
def _heads(fixed_width: int) -> tuple[np.ndarray, np.ndarray]:
    """Index ``i`` (0-999): the integer ``i`` as text right-aligned in 4 NUL-padded bytes (as
    uint32); index ``1000 + i``: ``-i``. And each value's text length with its fixed part."""
    texts = [f"{i}".encode() for i in range(1000)] + [f"-{i}".encode() for i in range(1000)]
    heads = np.frombuffer(b"".join(t.rjust(4, b"\0") for t in texts), dtype=np.uint32)
    return heads, np.array([len(t) + fixed_width for t in texts], dtype=np.int64)


@cache
def _fixed_tables(precision: int) -> tuple[list[int], list[list[tuple[int, np.ndarray]]]]:
    """How the fixed part ``".ddd...d,"`` of ``precision`` digits is made of uint64 words.

    Returns the digit groups (3 digits each, the last fewer) and, per word, ``(group, table)``
    pairs: ``table[g]`` holds the bytes of group value ``g`` that fall in that word, in place
    (the first table of the first word holds the point, the last of the last the separator).
    """
    groups = [3] * (precision // 3) + ([precision % 3] if precision % 3 else [])
    width = precision + 2
    words = (width + 7) // 8
    tables: list[list[tuple[int, np.ndarray]]] = [[] for _ in range(words)]
    for j, k in enumerate(groups):
        placed = np.zeros((10**k, 8 * words), dtype=np.uint8)
        placed[:, 1 + 3 * j : 1 + 3 * j + k] = [list(f"{i:0{k}d}".encode()) for i in range(10**k)]
        if j == 0:
            placed[:, 0] = ord(".")
        if j == len(groups) - 1:
            placed[:, width - 1] = ord(",")
        as_words = placed.view(np.uint64)
        for w in range(words):
            if as_words[:, w].any():
                tables[w].append((j, np.ascontiguousarray(as_words[:, w])))
    return groups, tables


def _format_fixed_vectorized(values: np.ndarray, precision: int) -> bytes:
    """``.{precision}f`` formatting (1 to 9 digits) of every value at numpy speed.

    Each value is a head (sign and integer part, from a table, right-aligned in 4 or 8 bytes)
    and a fixed part (point, digits from tables of 3-digit groups, separator: one or two uint64
    words). Both are scattered into the output at offsets from the cumulative text lengths:
    first the heads, whose leading padding lands in the previous value's fixed part, then the
    fixed parts over it. Values whose float64 scaling is too close to a rounding tie (never for
    float32 values: their scaling is exact, and ``rint`` rounds ties to even like Python),
    non-finite or huge values are formatted by Python and spliced in by row.
    """
    rows, cols = values.shape
    flat = values.ravel()
    scale = 10.0**precision
    fixed_width = precision + 2  # ".ddd,"
    with np.errstate(invalid="ignore", over="ignore"):
        whole = np.multiply(np.abs(flat), scale, dtype=np.float64)
        if flat.dtype == np.float32:  # m * 2**e * 10**p with m < 2**24: exact in float64
            np.rint(whole, out=whole)
            ok = None
        else:
            # Too close to a rounding tie to trust the float64 product: format those in
            # Python (4 ulps of margin: spacing(x) <= x * 2**-52).
            scaled = whole
            whole = np.rint(scaled)
            tie = np.subtract(scaled, whole)
            np.abs(tie, out=tie)
            np.subtract(0.5, tie, out=tie)
            scaled *= 2.0**-50
            ok = tie > scaled
        top = whole.max()  # NaN when a value is NaN
        if not top < 1e6 * scale:  # integer parts below a million; not NaN or infinite
            ok = (whole < 1e6 * scale) if ok is None else ok & (whole < 1e6 * scale)
    if ok is not None and ok.all():
        ok = None
    if ok is not None:
        whole[~ok] = 0.0  # a placeholder, replaced with its row
        top = whole.max()
    negative = np.signbit(flat)
    heads, lengths = _heads(fixed_width)
    if top < 1000 * scale:  # heads of 4 bytes: sign and integer part index the table
        head_width = 4
        whole += np.multiply(negative, 1000 * scale)
        rest = whole.astype(np.int64)
    else:  # a million and beyond: 8-byte heads (the thousands' head, then three digits)
        head_width = 8
        if fixed_width < head_width - 1:  # a head's padding would reach into the previous head
            return _format_python(values, precision)
        rest = whole.astype(np.int64)
    # the fixed part: the digits in groups of three from the right, looked up in tables
    groups, tables = _fixed_tables(precision)
    group_values = [rest] * len(groups)
    for j in range(len(groups) - 1, -1, -1):
        unit = 10 ** groups[j]
        high = rest // unit
        group_values[j] = rest - high * unit
        rest = high
    words = np.empty((flat.size, len(tables)), dtype=np.uint64)
    for w, parts in enumerate(tables):
        (j, table), *more = parts
        word = table[group_values[j]]
        for j, table in more:
            word |= table[group_values[j]]
        words[:, w] = word
    newline = np.zeros(8 * len(tables), dtype=np.uint8)
    newline[fixed_width - 1] = ord(",") ^ ord("\n")
    words.reshape(rows, cols, -1)[:, -1] ^= newline.view(np.uint64)  # a newline ends each row
    if head_width == 4:
        head = heads[rest].view(np.dtype((np.void, 4)))
        length = lengths[rest]
    else:
        high = rest // 1000
        low = rest - high * 1000
        big = high > 0
        signed_low = low + 1000 * negative
        wide = np.zeros((flat.size, 8), dtype=np.uint8)
        wide[:, 4:] = heads[signed_low].view(np.uint8).reshape(-1, 4)  # below 1000: the 4-byte head
        wide[big, 1:5] = heads[(high + 1000 * negative)[big]].view(np.uint8).reshape(-1, 4)
        wide[big, 5:] = np.array([list(f"{i:03d}".encode()) for i in range(1000)], dtype=np.uint8)[low[big]]
        head = wide.view(np.dtype((np.void, 8))).ravel()
        length = np.where(big, lengths[high + 1000 * negative] + 3, lengths[signed_low])
    ends = np.cumsum(length)  # where each value's text ends
    total = int(ends[-1])
    pad = head_width + fixed_width
    out = np.empty(pad + total, dtype=np.uint8)  # the text from out[pad]; heads end at ends - fixed_width
    np.ndarray((total + 1,), np.dtype((np.void, head_width)), out, 0, (1,))[ends] = head
    np.ndarray((total + 1,), np.dtype((np.void, fixed_width)), out, head_width, (1,))[ends] = (
        np.ndarray((flat.size,), np.dtype((np.void, fixed_width)), words, strides=(words.strides[0],)))
    text = out[pad:].tobytes()
    if ok is None:
        return text
    # Rare slow values (non-finite, huge, near ties): splice rows formatted in Python.
    fmt = f"{{:.{precision}f}}".format
    bad_rows = np.unique(np.nonzero(~ok)[0] // cols)
    offsets = np.concatenate([[0], ends[cols - 1 :: cols]])
    pieces: list[bytes] = []
    start = 0
    for r in bad_rows.tolist():
        pieces.append(text[offsets[start] : offsets[r]])
        pieces.append((",".join(fmt(v) for v in values[r].tolist()) + "\n").encode())
        start = r + 1
    pieces.append(text[offsets[start] :])
    return b"".join(pieces)


def format_table(header: list[str], values: np.ndarray, precision: int = 6) -> bytes:
    """A whole CSV file: the header line, then the rows."""
    return (",".join(header) + "\n").encode() + format_rows(values, precision)
