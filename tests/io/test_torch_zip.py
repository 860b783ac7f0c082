"""``torch.save`` archives are bounded like every other input (issue 23): only regular files are
opened, and the members' stated sizes are checked before any storage is inflated."""

from __future__ import annotations

import os
import pickle
import zipfile

import pytest

from motionref.io import limits
from motionref.io.limits import Limits, ResourceLimitError
from motionref.io.torch_zip import is_torch_zip, load_torch_zip


def _archive(path, storage_bytes: int):
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("m/data.pkl", pickle.dumps({"fps": 30}))
        archive.writestr("m/byteorder", "little")
        archive.writestr("m/data/0", bytes(storage_bytes))
    return path


def test_a_small_archive_loads(tmp_path):
    path = _archive(tmp_path / "ok.motion", 1000)
    assert is_torch_zip(path) and load_torch_zip(path) == {"fps": 30}


def test_members_inflating_beyond_the_limit_are_refused_before_reading(tmp_path, monkeypatch):
    path = _archive(tmp_path / "bomb.motion", 2_000_000)  # 2 MB of storage in a few kB
    assert path.stat().st_size < 20_000
    monkeypatch.setattr(limits, "DEFAULT_LIMITS", Limits(max_file_bytes=1_000_000))
    monkeypatch.setattr(limits.check_zip_members, "__defaults__", (limits.DEFAULT_LIMITS,))
    with pytest.raises(ResourceLimitError, match="decompress to more than 1000000 bytes"):
        load_torch_zip(path)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_not_opened(tmp_path):
    fifo = tmp_path / "x.motion"
    os.mkfifo(fifo)
    assert not is_torch_zip(fifo)  # would block forever if opened
    with pytest.raises(ResourceLimitError, match="not a regular file"):
        load_torch_zip(fifo)
