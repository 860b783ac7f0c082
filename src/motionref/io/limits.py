"""Resource limits for untrusted input: a hostile file gets a clear error, not all the memory.

Sizes are checked on what is read, not on the path: a symlink is followed and only a regular
file is read (a FIFO, a device such as ``/dev/zero`` or a socket is refused before it is
opened for reading); compressed containers are checked on their decompressed sizes before
anything is inflated (`check_npz`, `BoundedReader`). One frame limit (`Limits.max_frames`,
`check_frames`) bounds every reader, resampler, generator and edit before it allocates.
"""

from __future__ import annotations

import io
import math
import os
import stat
import zipfile
from dataclasses import dataclass, field
from typing import BinaryIO

import numpy as np

from motionref.errors import InputError

FPS = 50.0


def _env_int(name: str, default: int) -> int:
    try:
        return max(1, int(os.environ.get(name, default)))
    except ValueError:
        return default


@dataclass(frozen=True)
class Limits:
    """Upper bounds checked before and while parsing.

    ``max_file_bytes``: larger files, and decompressed streams or archive members beyond it, are
    refused unread (default 2 GiB, or the environment variable ``MOTIONREF_MAX_FILE_BYTES``).
    ``max_row_values``: values per CSV row or per frame of an array. ``max_frames``: rows per
    file / frames per motion, read, resampled, generated or edited (default 360,000 = two hours
    at 50 Hz, or ``MOTIONREF_MAX_FRAMES``).
    """

    max_file_bytes: int = field(default_factory=lambda: _env_int("MOTIONREF_MAX_FILE_BYTES", 2 * 1024**3))
    max_row_values: int = 10_000
    max_frames: int = field(default_factory=lambda: _env_int("MOTIONREF_MAX_FRAMES", 360_000))


DEFAULT_LIMITS = Limits()


class ResourceLimitError(InputError):
    """An input beyond `Limits` (or a file that cannot be bounded: not a regular file)."""


_BYTES_HINT = "(set MOTIONREF_MAX_FILE_BYTES to raise it)"
_FRAMES_HINT = "(set MOTIONREF_MAX_FRAMES to raise it)"


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _check_stat(path: os.PathLike[str] | str, st: os.stat_result, limits: Limits) -> int:
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(21, "Is a directory", str(path))
    if not stat.S_ISREG(st.st_mode):
        raise ResourceLimitError(f"{path}: {_kind(st.st_mode)}, not a regular file: refused unread")
    if st.st_size > limits.max_file_bytes:
        raise ResourceLimitError(f"{path}: {st.st_size} bytes is over the {limits.max_file_bytes}-byte limit {_BYTES_HINT}")
    return st.st_size


def check_file_size(path: os.PathLike[str] | str, limits: Limits = DEFAULT_LIMITS) -> int:
    """The size in bytes of the regular file ``path`` resolves to (symlinks followed).

    Raises `ResourceLimitError` for a FIFO, device or socket (nothing opens it) and for a file
    over ``limits.max_file_bytes``; `IsADirectoryError` for a directory; `OSError` as ``stat``.
    """
    return _check_stat(path, os.stat(path), limits)


def open_regular(path: os.PathLike[str] | str, limits: Limits = DEFAULT_LIMITS) -> BinaryIO:
    """Open a regular file for binary reading after `check_file_size`, race-free.

    The path is checked first (a FIFO is never opened), then opened non-blocking and checked
    again on the descriptor, so a path swapped in between is refused too.
    """
    check_file_size(path, limits)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        _check_stat(path, os.fstat(fd), limits)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path: os.PathLike[str] | str, limits: Limits = DEFAULT_LIMITS) -> bytes:
    """The bytes of a regular file, at most ``limits.max_file_bytes`` (a growing file is cut off
    with `ResourceLimitError`, never read without end)."""
    with open_regular(path, limits) as fh:
        # read(n) allocates n bytes first (2 GiB for the default limit, which a machine without
        # memory overcommit refuses): ask for the size the file has, then for what it grew by
        size = min(os.fstat(fh.fileno()).st_size, limits.max_file_bytes) + 1
        data = fh.read(size)
        if len(data) == size:
            data += fh.read(limits.max_file_bytes + 1 - size)
    if len(data) > limits.max_file_bytes:
        raise ResourceLimitError(f"{path}: more than {limits.max_file_bytes} bytes {_BYTES_HINT}")
    return data


class BoundedReader(io.RawIOBase):
    """A read-only stream over ``inner`` that raises `ResourceLimitError` past ``limit`` bytes.

    Wraps a decompressing stream (joblib's zlib/lzma/bz2 readers) so a small compressed file
    cannot inflate beyond the limit: the count is of decompressed bytes as they are read.
    """

    def __init__(self, inner: BinaryIO, limit: int, what: str) -> None:
        super().__init__()
        self._inner, self._limit, self._what, self._count = inner, limit, what, 0

    def _account(self, n: int) -> None:
        self._count += n
        if self._count > self._limit:
            raise ResourceLimitError(
                f"{self._what}: decompresses to more than {self._limit} bytes {_BYTES_HINT}")

    def readable(self) -> bool:
        return True

    def read(self, size: int | None = -1) -> bytes:
        if size is None or size < 0:
            size = self._limit - self._count + 1
        elif size > self._limit - self._count:
            self._account(size)  # a declared length (a pickled bytes object) over the budget: refused unread
        data = self._inner.read(min(size, self._limit - self._count + 1))
        self._account(len(data))
        return data

    def readinto(self, buffer) -> int:  # type: ignore[no-untyped-def,override]
        data = self.read(len(buffer))
        buffer[: len(data)] = data
        return len(data)

    def readline(self, size: int | None = -1) -> bytes:
        budget = self._limit - self._count + 1
        data = self._inner.readline(budget if size is None or size < 0 else min(size, budget))
        self._account(len(data))
        return data

    def remaining(self) -> int:
        return self._limit - self._count


def check_npz(path: os.PathLike[str] | str, limits: Limits = DEFAULT_LIMITS) -> None:
    """Refuse an ``.npz`` whose arrays would inflate beyond ``limits.max_file_bytes``.

    Reads the member sizes from the zip's central directory and each ``.npy`` member's header
    (shape and dtype: what numpy allocates before reading), never the data. Raises
    `ResourceLimitError`; a file that is not a zip is left to the loader's own error.
    """
    check_file_size(path, limits)
    try:
        with open_regular(path, limits) as fh, zipfile.ZipFile(fh) as archive:
            check_zip_members(path, archive, limits)
            for info in archive.infolist():
                if info.filename.endswith(".npy"):
                    _check_npy_header(path, archive, info, limits)
    except ResourceLimitError:
        raise  # (a ValueError too: not to be taken for numpy's header errors below)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError, NotImplementedError, RuntimeError,
            OSError):  # a damaged zip (a seek before the start): the loader's own error says so
        return  # not a readable zip / npy: np.load reports it


def check_zip_members(path: os.PathLike[str] | str, archive: zipfile.ZipFile, limits: Limits = DEFAULT_LIMITS) -> None:
    """Raise `ResourceLimitError` when the members of ``archive`` (the zip ``path``) together
    decompress beyond ``limits.max_file_bytes``, from the sizes in its central directory
    (`zipfile` stops a member at its stated size, so a member cannot inflate past it)."""
    total = 0
    for info in archive.infolist():
        total += info.file_size
        if total > limits.max_file_bytes:
            raise ResourceLimitError(
                f"{path}: its members decompress to more than {limits.max_file_bytes} bytes {_BYTES_HINT}")


def _check_npy_header(path: os.PathLike[str] | str, archive: zipfile.ZipFile, info: zipfile.ZipInfo,
                      limits: Limits) -> None:
    from numpy.lib import format as npy_format  # numpy's own header reader

    with archive.open(info) as member:
        version = npy_format.read_magic(member)
        if version == (1, 0):
            shape, _, dtype = npy_format.read_array_header_1_0(member, max_header_size=10_000)
        else:
            shape, _, dtype = npy_format.read_array_header_2_0(member, max_header_size=10_000)
    nbytes = declared_bytes(shape, dtype)
    if nbytes > limits.max_file_bytes:
        raise ResourceLimitError(
            f"{path}: array {info.filename[:-4]!r} {tuple(shape)} needs {nbytes} bytes, over the "
            f"{limits.max_file_bytes}-byte limit {_BYTES_HINT}")
    if nbytes > info.file_size:
        raise ResourceLimitError(
            f"{path}: array {info.filename[:-4]!r} declares {tuple(shape)} ({nbytes} bytes) but its member "
            f"holds {info.file_size} bytes")


def declared_bytes(shape: tuple[int, ...], dtype: np.dtype | str) -> int:
    """Bytes an array of ``shape`` and ``dtype`` needs (what a loader allocates before reading)."""
    return math.prod(int(n) for n in shape) * np.dtype(dtype).itemsize


def check_frames(frames: float, what: str, limits: Limits = DEFAULT_LIMITS) -> int:
    """``frames`` as an int; raises `ResourceLimitError` when over ``limits.max_frames``.

    Call it with the count about to be allocated (a resampled or generated length, an edit's
    result), before allocating. NaN and infinities are over the limit.
    """
    if not frames < limits.max_frames + 1:  # also catches nan
        shown = f"{float(frames):.0f}" if float(frames) < 1e15 else f"{float(frames):.3g}"
        raise ResourceLimitError(
            f"{what}: {shown} frames is over the limit of {limits.max_frames} frames "
            f"({limits.max_frames / FPS / 3600:.1f} h at 50 Hz) {_FRAMES_HINT}")
    return int(frames)


def check_array_shape(name: str, shape: tuple[int, ...], limits: Limits = DEFAULT_LIMITS) -> None:
    """Raise `ResourceLimitError` for an array with too many frames or values per frame."""
    if shape and shape[0] > limits.max_frames:
        raise ResourceLimitError(f"{name}: {shape[0]} frames is over the limit of {limits.max_frames} {_FRAMES_HINT}")
    per_frame = 1
    for n in shape[1:]:
        per_frame *= n
    if per_frame > limits.max_row_values:
        raise ResourceLimitError(f"{name}: {per_frame} values per frame is over the limit of {limits.max_row_values}")
