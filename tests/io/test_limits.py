"""Limits that hold: what is read is bounded, not the path; compressed sizes checked before inflating."""

from __future__ import annotations

import io
import os
import pickle
import struct
import subprocess
import sys
import warnings
import zipfile
import zlib
from fractions import Fraction
from pathlib import Path

import joblib
import numpy as np
import pytest

from motionref.io import safe_pickle
from motionref.io.limits import (
    BoundedReader,
    Limits,
    ResourceLimitError,
    check_frames,
    check_npz,
    read_bytes,
)
from motionref.io.safe_pickle import UnsafePickleError, load_pickle
from motionref.io.table import read_table

HEADER = b"joint_0,joint_1\n0.1,0.2\n"


def _cli(args, env=None):
    """The CLI in a subprocess (the size limit comes from the environment at import)."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "motionref", *map(str, args)], capture_output=True, text=True,
                          env=full_env, timeout=300)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_a_symlink_to_dev_zero_is_refused_unread(tmp_path):
    link = tmp_path / "joint_pos.csv"
    link.symlink_to("/dev/zero")
    with pytest.raises(ResourceLimitError, match="a device, not a regular file"):
        read_bytes(link)
    table = read_table(link)
    assert [f.code for f in table.findings] == ["resource_limit"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_before_it_is_opened(tmp_path):
    # Opening a FIFO for reading blocks until a writer comes: this test would hang, not fail.
    from motionref.validate import validate_folder

    folder = tmp_path / "m"
    folder.mkdir()
    (folder / "joint_vel.csv").write_bytes(HEADER)
    os.mkfifo(folder / "joint_pos.csv")
    os.mkfifo(folder / "metadata.txt")
    with pytest.raises(ResourceLimitError, match="a FIFO, not a regular file"):
        read_bytes(folder / "joint_pos.csv")
    report = validate_folder(folder)
    assert {(f.file, f.code) for f in report.errors} >= {("joint_pos.csv", "resource_limit"),
                                                          ("metadata.txt", "resource_limit")}


def test_a_file_over_the_size_limit_and_a_growing_file(tmp_path):
    path = tmp_path / "a.csv"
    path.write_bytes(HEADER)
    with pytest.raises(ResourceLimitError, match="over the 10-byte limit"):
        read_bytes(path, Limits(max_file_bytes=10))
    assert read_bytes(path) == HEADER


def test_a_file_that_grows_after_its_size_was_taken_is_read_whole_or_refused(tmp_path, monkeypatch):
    import os

    from motionref.io import limits as limits_module

    path = tmp_path / "a.csv"
    path.write_bytes(b"x" * 100)
    real_stat, real_fstat = os.stat, os.fstat

    def small(result: os.stat_result) -> os.stat_result:  # st_size (field 6) says 10 bytes
        return os.stat_result((*result[:6], 10, *result[7:]))

    monkeypatch.setattr(limits_module.os, "stat", lambda p, *a, **k: small(real_stat(p, *a, **k)))
    monkeypatch.setattr(limits_module.os, "fstat", lambda fd: small(real_fstat(fd)))
    assert read_bytes(path) == b"x" * 100  # the size said 10 bytes: the rest is read too
    with pytest.raises(ResourceLimitError, match="more than 50 bytes"):
        read_bytes(path, Limits(max_file_bytes=50))


def test_a_header_wider_than_the_row_limit_is_not_split(tmp_path):
    path = tmp_path / "joint_pos.csv"
    path.write_bytes(b",".join(b"c%d" % i for i in range(10_001)) + b"\n1\n")
    table = read_table(path)
    assert [f.code for f in table.findings] == ["resource_limit"]
    assert "header wider than the limit of 10000" in table.findings[0].message
    path.write_bytes(b"a,b,c\n1,2,3\n")
    assert read_table(path, limits=Limits(max_row_values=2)).findings[0].code == "resource_limit"


def _npz(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    np.savez_compressed(path, **arrays)
    return path


def test_npz_members_are_checked_before_inflating(tmp_path):
    bomb = _npz(tmp_path / "bomb.npz", {"joint_pos": np.zeros((20_000, 29))})  # 4.6 MB in, ~10 kB on disk
    assert bomb.stat().st_size < 100_000
    with pytest.raises(ResourceLimitError, match="decompress to more than 1000000 bytes"):
        check_npz(bomb, Limits(max_file_bytes=1_000_000))
    check_npz(bomb)  # within the default limit


def test_an_npy_header_larger_than_its_member_is_refused(tmp_path):
    from numpy.lib import format as npy_format

    header = io.BytesIO()
    npy_format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    path = tmp_path / "liar.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("joint_pos.npy", header.getvalue() + bytes(64))
    with pytest.raises(ResourceLimitError, match=r"needs 8000000000000 bytes"):
        check_npz(path)
    header = io.BytesIO()
    npy_format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (1000,)})
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("joint_pos.npy", header.getvalue() + bytes(64))
    with pytest.raises(ResourceLimitError, match="declares"):
        check_npz(path)


def test_a_pickled_length_over_the_budget_is_refused_unread(tmp_path):
    # zlib-compressed pickle whose bytes object claims 10**12 bytes: refused before reading any
    stream = b"\x80\x04}\x94\x8c\x01m\x94\x8e" + struct.pack("<Q", 10**12) + bytes(1000)
    path = tmp_path / "bomb.pkl"
    path.write_bytes(zlib.compress(stream))
    with pytest.raises(ResourceLimitError, match="decompresses to more than"):
        load_pickle(path)


@pytest.mark.parametrize("allow_unsafe", [False, True])
def test_a_pickle_bomb_is_bounded_even_when_trusted(tmp_path, monkeypatch, allow_unsafe):
    stream = b"\x80\x04}\x94\x8c\x01m\x94\x8e" + struct.pack("<Q", 10**12) + bytes(1000)
    path = tmp_path / "bomb.pkl"
    path.write_bytes(zlib.compress(stream))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the --allow-unsafe-pickle warning
        with pytest.raises(ResourceLimitError, match="decompresses to more than"):
            load_pickle(path, allow_unsafe=allow_unsafe)
        path = tmp_path / "big.pkl"
        joblib.dump({"m": {"joint_pos": np.zeros((20_000, 29))}}, path, compress=3)
        monkeypatch.setattr(safe_pickle, "DEFAULT_LIMITS", Limits(max_file_bytes=1_000_000))
        with pytest.raises(ResourceLimitError, match="beyond the 1000000-byte limit"):
            load_pickle(path, allow_unsafe=allow_unsafe)


def test_a_trusted_pickle_still_builds_any_class(tmp_path):
    path = tmp_path / "trusted.pkl"
    joblib.dump({"m": {"when": Fraction(1, 3), "joint_pos": np.zeros((2, 29))}}, path)
    with pytest.raises(UnsafePickleError):
        load_pickle(path)
    with pytest.warns(UserWarning, match="unsafe"):
        assert load_pickle(path, allow_unsafe=True)["m"]["when"] == Fraction(1, 3)


def test_bounded_reader_counts_decompressed_bytes():
    reader = BoundedReader(io.BytesIO(bytes(100)), 50, "x.pkl")
    assert len(reader.read(30)) == 30
    with pytest.raises(ResourceLimitError, match="x.pkl: decompresses to more than 50 bytes"):
        reader.read(30)
    reader = BoundedReader(io.BytesIO(bytes(100)), 50, "x.pkl")
    with pytest.raises(ResourceLimitError):
        reader.read()


def test_a_joblib_array_declared_beyond_the_limit_is_refused(tmp_path):
    path = tmp_path / "big.pkl"
    joblib.dump({"m": {"joint_pos": np.zeros((20_000, 29))}}, path, compress=3)
    assert path.stat().st_size < 100_000
    result = _cli(["convert", path, tmp_path / "out"], env={"MOTIONREF_MAX_FILE_BYTES": "1000000"})
    assert result.returncode == 2, result.stderr
    assert "1000000" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("fmt", ["gmr-pkl", "beyondmimic-npz"])
def test_the_size_limit_from_the_environment_holds_for_every_reader(tmp_path, fmt):
    from motionref.formats import FORMATS
    from motionref.generate import generate

    motion = generate("stand", seconds=1.0, name="m")
    writer = next(f for f in FORMATS if f.name == fmt)
    path = tmp_path / ("m.pkl" if fmt.endswith("pkl") else "m.npz")
    writer.write([motion], path)
    limit = path.stat().st_size // 2
    result = _cli(["convert", path, tmp_path / "out", "--from", fmt], env={"MOTIONREF_MAX_FILE_BYTES": str(limit)})
    assert result.returncode == 2, result.stderr
    assert f"{limit}-byte limit" in result.stderr and "Traceback" not in result.stderr


def test_check_frames():
    assert check_frames(10.0, "x") == 10
    for bad in (float("nan"), float("inf"), 1e300, 360_001):
        with pytest.raises(ResourceLimitError, match="over the limit of 360000 frames"):
            check_frames(bad, "x")


def test_pickle_module_is_used(tmp_path):
    path = tmp_path / "ok.pkl"
    path.write_bytes(pickle.dumps({"m": {"a": 1}}))
    assert load_pickle(path) == {"m": {"a": 1}}


def test_reading_a_small_file_allocates_its_size_not_the_limit(tmp_path):
    import tracemalloc

    path = tmp_path / "a.csv"
    path.write_bytes(b"x" * 1000)
    tracemalloc.start()
    try:
        assert read_bytes(path) == b"x" * 1000
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000  # read(limit + 1) would take 2 GiB first (refused without overcommit)
