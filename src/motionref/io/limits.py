"""Resource limits for untrusted input: a hostile file gets a clear error, not all the memory."""

from __future__ import annotations

import os
from dataclasses import dataclass

from motionref.errors import InputError


@dataclass(frozen=True)
class Limits:
    """Upper bounds checked before and while parsing.

    ``max_file_bytes``: larger files are refused unread (default 2 GiB, or the environment
    variable ``MOTIONREF_MAX_FILE_BYTES``). ``max_row_values``: values per CSV row or per frame of
    an array. ``max_frames``: rows per file / frames per motion.
    """

    max_file_bytes: int = int(os.environ.get("MOTIONREF_MAX_FILE_BYTES", 2 * 1024**3))
    max_row_values: int = 10_000
    max_frames: int = 10_000_000


DEFAULT_LIMITS = Limits()


class ResourceLimitError(InputError):
    """An input beyond `Limits`."""


def check_file_size(path: os.PathLike[str] | str, limits: Limits = DEFAULT_LIMITS) -> int:
    """The file's size in bytes; raises `ResourceLimitError` above ``limits.max_file_bytes``."""
    size = os.path.getsize(path)
    if size > limits.max_file_bytes:
        raise ResourceLimitError(
            f"{path}: {size} bytes is over the {limits.max_file_bytes}-byte limit "
            "(set MOTIONREF_MAX_FILE_BYTES to raise it)"
        )
    return size


def check_array_shape(name: str, shape: tuple[int, ...], limits: Limits = DEFAULT_LIMITS) -> None:
    """Raise `ResourceLimitError` for an array with too many frames or values per frame."""
    if shape and shape[0] > limits.max_frames:
        raise ResourceLimitError(f"{name}: {shape[0]} frames is over the limit of {limits.max_frames}")
    per_frame = 1
    for n in shape[1:]:
        per_frame *= n
    if per_frame > limits.max_row_values:
        raise ResourceLimitError(f"{name}: {per_frame} values per frame is over the limit of {limits.max_row_values}")
