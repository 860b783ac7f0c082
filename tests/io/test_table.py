"""CSV cells, tables and value formatting: the C++ reader's view, the strict parser, the writer."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motionref import native
from motionref.io.cells import split_cells, stod_prefix, strict_number
from motionref.io.table import _parse_clean_rows, _read_exact, _read_fast, format_rows, read_table

# --- cells: std::stod semantics (READER_BEHAVIOR.md, "Cell parsing, exactly") -----------------


@pytest.mark.parametrize(
    ("cell", "value"),
    [
        ("1.5abc", 1.5), ("1e", 1.0), ("1_000", 1.0), ("0x1p3", 8.0), ("5.", 5.0), (".5", 0.5),
        ("  -2.25", -2.25), ("+3", 3.0), ("inf", math.inf), ("-inf", -math.inf), ("infinity", math.inf),
        ("5\"", 5.0), ("1e5x", 1e5), ("0x", 0.0), ("0e-400", 0.0), ("1.5\r", 1.5),
    ],
)
def test_stod_prefix_values(cell, value):
    assert stod_prefix(cell) == value


@pytest.mark.parametrize("cell", ["nan", "NaN", "nan(123)", "-nan"])
def test_stod_prefix_nan(cell):
    assert math.isnan(stod_prefix(cell))


@pytest.mark.parametrize("cell", ["abc", "", "1e999", "1e-320", "1e-400", "\u0661", '"1', "\r", "-", ".", "e5"])
def test_stod_prefix_dropped(cell):
    assert stod_prefix(cell) is None


def test_split_cells_like_getline():
    assert split_cells("a,b,") == ["a", "b"]
    assert split_cells(",a") == ["", "a"]
    assert split_cells("a,,b") == ["a", "", "b"]
    assert split_cells(",") == [""]
    assert split_cells("") == []
    assert split_cells('"1,5"') == ['"1', '5"']


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_strict_number_accepts_python_repr(value):
    parsed, problem = strict_number(repr(value))
    if value != 0 and abs(value) < 2.2250738585072014e-308:
        assert problem == "out_of_range"
    else:
        assert problem is None and parsed == value
    assert stod_prefix(repr(value)) == (parsed if problem is None else None)


@given(st.text(alphabet="0123456789.eE+- x,abn", max_size=12))
def test_strict_implies_reader_value(cell):
    """Whatever the strict parser accepts, the C++ reader reads as the same value."""
    parsed, problem = strict_number(cell)
    if problem is None:
        assert stod_prefix(cell) == parsed


# --- formatting: byte-identical to f"{v:.{p}f}" -------------------------------------------------

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(FLOATS, min_size=1, max_size=60),
    st.integers(min_value=1, max_value=7),
    st.integers(min_value=0, max_value=9),
)
def test_format_rows_matches_python(values, cols, precision):
    rows = len(values) // cols
    if rows == 0:
        return
    arr = np.array(values[: rows * cols]).reshape(rows, cols)
    expected = "".join(",".join(f"{v:.{precision}f}" for v in r) + "\n" for r in arr.tolist()).encode()
    assert format_rows(arr, precision) == expected


def test_format_rows_ties_and_float32():
    rng = np.random.default_rng(1)
    special = np.array([0.0078125, -0.0078125, 0.5e-6, 2.5e-6, -0.0, 1e-7, -1e-7, 123456.5, 0.125, 1e15])
    f32 = rng.normal(size=2000).astype(np.float32).astype(np.float64)
    quarter = rng.integers(-4000, 4000, size=2000) / 128.0
    arr = np.concatenate([special, f32, quarter]).reshape(-1, 2)
    expected = "".join(",".join(f"{v:.6f}" for v in r) + "\n" for r in arr.tolist()).encode()
    assert format_rows(arr, 6) == expected


def test_format_rows_float32_blocks_and_wide_integer_parts():
    """float32 arrays as given (their scaling is exact: no tie check), several blocks, integer
    parts from 0 to a million (4- and 8-byte heads), ties and Python-formatted rows spliced in."""
    rng = np.random.default_rng(7)
    for dtype in (np.float32, np.float64):
        for magnitude in (1.0, 900.0, 5e4, 2e6):
            arr = (rng.normal(0, magnitude, (1500, 7))).astype(dtype)
            arr[3, 2], arr[700, 0], arr[1499, 6] = 0.0078125, -0.0, np.nan
            for precision in (1, 4, 6, 9):
                expected = "".join(",".join(f"{v:.{precision}f}" for v in r) + "\n" for r in arr.tolist()).encode()
                assert format_rows(arr, precision) == expected, (dtype, magnitude, precision)


def test_format_rows_lossless_and_empty():
    arr = np.array([[0.1, 1e-300, -2.5e12]])
    text = format_rows(arr, 17).decode()
    assert [float(c) for c in text.strip().split(",")] == arr[0].tolist()
    assert format_rows(np.empty((3, 0)), 6) == b"\n\n\n"
    assert format_rows(np.empty((0, 4)), 6) == b""


# --- tables: the fast path agrees with the exact parser ---------------------------------------


def _write(tmp_path: Path, data: bytes) -> Path:
    path = tmp_path / "joint_pos.csv"
    path.write_bytes(data)
    return path


@settings(max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.integers(min_value=1, max_value=30),
    st.integers(min_value=1, max_value=12),
    st.integers(min_value=0, max_value=2**32 - 1),
    st.sampled_from(["\n", "\r\n"]),
)
def test_fast_and_exact_agree_on_clean_files(tmp_path, rows, cols, seed, newline):
    rng = np.random.default_rng(seed)
    arr = rng.normal(size=(rows, cols)) * 10.0 ** rng.integers(-3, 4)
    body = format_rows(arr, 6).decode().replace("\n", newline).encode()
    data = (",".join(f"joint_{i}" for i in range(cols)) + newline).encode() + body
    path = _write(tmp_path, data)
    fast, exact = _read_fast(path, data), _read_exact(path, data)
    assert fast is not None
    assert fast.reader == exact.reader
    np.testing.assert_array_equal(fast.values, exact.values)
    assert not [f for f in exact.findings if f.severity == "error"]


MUTATIONS = ["", "abc", "nan", "inf", "1e999", "1e-320", "1e-400", "0x10", '"1', " 2 ", "1.5abc", ",", "\n", "\r"]


@settings(max_examples=300, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(min_value=0, max_value=2**32 - 1), st.sampled_from(MUTATIONS), st.integers(0, 10**6))
def test_reader_view_is_exact_under_mutation(tmp_path, seed, insert, where):
    """Any single mutation: if the fast path accepts the file, it agrees with the exact parser."""
    rng = np.random.default_rng(seed)
    arr = rng.normal(size=(int(rng.integers(1, 8)), int(rng.integers(1, 6))))
    data = b"joint_0,joint_1\n" + format_rows(arr, 6)
    pos = where % (len(data) + 1)
    data = data[:pos] + insert.encode() + data[pos:]
    path = _write(tmp_path, data)
    fast, exact = _read_fast(path, data), _read_exact(path, data)
    if fast is not None:
        assert fast.reader == exact.reader
        np.testing.assert_array_equal(fast.values, exact.values)
    # the reader view counts lines after the header, blank ones included
    n_lines = data.count(b"\n") + (0 if data.endswith(b"\n") or not data else 1)
    assert exact.reader.frames == n_lines - 1


def test_empty_file_is_minus_one_frame_like_cpp(tmp_path):
    table = read_table(_write(tmp_path, b""))
    assert table.reader.frames == -1 and table.findings[0].code == "empty_file"


def test_positions_of_problems(tmp_path):
    data = b"joint_0,joint_1,joint_2\n1,2,3\n4,x,6\n\n7,8\n"
    table = read_table(_write(tmp_path, data))
    codes = {(f.code, f.line, f.column) for f in table.findings}
    assert ("unparsable_cell", 3, 2) in codes
    assert ("blank_line", 4, None) in codes
    assert ("ragged_row", 5, None) in codes
    assert table.reader.frames == 4 and table.reader.values == 7


def test_resource_limits_give_clear_errors(tmp_path):
    from motionref.io.limits import Limits

    wide = _write(tmp_path, b"h\n" + b",".join([b"1"] * 20001) + b"\n")
    table = read_table(wide)
    assert table.values is None and table.findings[0].code == "resource_limit"
    small = Limits(max_file_bytes=10, max_row_values=10_000, max_frames=10)
    big = _write(tmp_path, b"joint_0\n" + b"1\n" * 20)
    assert read_table(big, limits=small).findings[0].code == "resource_limit"
    assert "limit" in read_table(big, limits=small).findings[0].message


needs_csv_kernel = pytest.mark.skipif(native.library("motionref.io._csv") is None, reason="the compiled CSV kernel is not built")

EDGE_FILES = [
    b"a,b\n1,2\n3,4\n", b"a,b\n1,2\n3,4", b"a,b\r\n1,2\r\n3,4\r\n", b"a\n-0\n+1.\n.5\n", b"a,b\n1e5,1.5E-3\n",
    b"a\n1e-305\n", b"a\n1e-400\n", b"a\n" + b"0." + b"0" * 400 + b"1\n", b"a\n12345678901234567890123\n",
    b"a\n1.7976931348623157e308\n", b"a\n1e309\n", b"a\n inf\n", b"a\nnan\n", b"a,b\n1,2,\n", b"a,b\n1,2\n\n",
    b"a,b\n1,,2\n", b"a\n1\r2\n", b"a\n1\r", b"a\n0.1234567890123456789\n", b"a\n9007199254740993\n",
    b"a\n123.456e-20\n", b"a\n4.9e-324\n", b"a\n2.2250738585072011e-308\n", b"a\n\"1\"\n", b"a\n1 \n",
    b"a\n\xff\n", b"a\n1\x002\n", b"a\n-\n", b"a\n.\n", b"a\n1e\n", b"a\n1e+\n", b"a,b\n1,2\n3\n",
    b"a\n0.000000\n-0.000000\n", b"a\n" + b"9" * 300 + b"\n",
]


def _tables_both_ways(monkeypatch, path: Path, data: bytes):
    compiled = read_table(path, data)
    monkeypatch.setenv("MOTIONREF_NATIVE", "0")
    fallback = read_table(path, data)
    monkeypatch.delenv("MOTIONREF_NATIVE")
    return compiled, fallback


def _assert_same_table(a, b):
    assert a.reader == b.reader
    assert [(f.code, f.line, f.column) for f in a.findings] == [(f.code, f.line, f.column) for f in b.findings]
    assert (a.values is None) == (b.values is None)
    if a.values is not None:
        assert a.values.shape == b.values.shape
        np.testing.assert_array_equal(a.values.view(np.int64), b.values.view(np.int64))  # -0.0 too


@needs_csv_kernel
@pytest.mark.parametrize("data", EDGE_FILES)
def test_compiled_csv_agrees_on_edge_cases(tmp_path, monkeypatch, data):
    path = _write(tmp_path, data)
    _assert_same_table(*_tables_both_ways(monkeypatch, path, data))


@needs_csv_kernel
@settings(max_examples=200, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(min_value=0, max_value=2**32 - 1), st.sampled_from(["%.6f", "%.9f", "%.18e", "%r", "%.17g", "%g", "%.3e"]),
       st.sampled_from(MUTATIONS + [""] * 6), st.integers(0, 10**6))
def test_compiled_csv_agrees_on_numbers_of_every_form(tmp_path, monkeypatch, seed, form, insert, where):
    """Numbers as writers print them (fixed, exponent, shortest repr, 17 digits), over 60 orders of
    magnitude, with one mutation or none: the compiled path gives the fallback's table exactly."""
    rng = np.random.default_rng(seed)
    values = rng.normal(size=(int(rng.integers(1, 30)), int(rng.integers(1, 8)))) * 10.0 ** rng.integers(-30, 30)
    rows = [",".join(repr(float(x)) if form == "%r" else form % x for x in row) for row in values]
    data = ("h\n" + "\n".join(rows) + "\n").encode()
    pos = where % (len(data) + 1)
    data = data[:pos] + insert.encode() + data[pos:]
    _assert_same_table(*_tables_both_ways(monkeypatch, _write(tmp_path, data), data))


@needs_csv_kernel
def test_compiled_csv_takes_clean_files():
    values = np.random.default_rng(3).normal(size=(40, 29))
    body = format_rows(values, 6)
    parsed = _parse_clean_rows(body)
    assert parsed is not None and parsed.shape == (40, 29)
    np.testing.assert_array_equal(parsed, np.array([[float(c) for c in line.split(",")] for line in body.decode().splitlines()]))
    assert _parse_clean_rows(body.replace(b",", b", ", 1)) is None  # a blank: the general parsers


def test_long_header_lines_are_not_kept():
    from motionref.io import table

    before = table._parse_header_cached.cache_info().currsize
    names, is_data = table._fast_header(b"joint_0," + b"x" * (table._CACHED_HEADER_BYTES + 1))
    assert names[0] == "joint_0" and not is_data
    assert table._parse_header_cached.cache_info().currsize == before  # parsed, not cached
    assert table._fast_header(b"joint_0,joint_1") == (("joint_0", "joint_1"), False)
