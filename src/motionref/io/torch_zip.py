"""Reading ``torch.save`` zip archives (e.g. ProtoMotions ``.motion`` files) without torch.

A ``torch.save`` file (PyTorch >= 1.6) is a zip archive ``<prefix>/data.pkl`` (a pickle),
``<prefix>/data/<key>`` (the raw bytes of each tensor storage), ``<prefix>/byteorder``
(``little`` or ``big``; absent in old files: little) and ``<prefix>/version``. In the pickle a
tensor is ``torch._utils._rebuild_tensor_v2(storage, offset, size, stride, ...)`` whose storage
is a *persistent id* ``("storage", torch.<Type>Storage, key, location, numel)``.

`load_torch_zip` unpickles ``data.pkl`` with a restricted unpickler: the storage types are
mapped to numpy dtypes, tensors are rebuilt with numpy from the storage bytes (offset, shape,
strides in elements), numpy arrays and builtin containers are allowed as in
`motionref.io.safe_pickle`, and a class of the motion library itself (an enum such as
ProtoMotions' ``StateConversion``) becomes a `PickledLabel` naming it. Nothing from the file is
imported or called; any other global is refused (`UnsafePickleError`).
"""

from __future__ import annotations

import io
import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motionref.io.limits import ResourceLimitError, check_zip_members, open_regular
from motionref.io.safe_pickle import ALLOWED_GLOBALS, PickleLoadError, UnsafePickleError

STORAGE_DTYPES: dict[str, str] = {
    "FloatStorage": "f4",
    "DoubleStorage": "f8",
    "HalfStorage": "f2",
    "LongStorage": "i8",
    "IntStorage": "i4",
    "ShortStorage": "i2",
    "CharStorage": "i1",
    "ByteStorage": "u1",
    "BoolStorage": "?",
}
"""numpy dtype (without byte order) of each ``torch.<Type>Storage``."""

LABEL_MODULES: tuple[str, ...] = ("protomotions.",)
"""Modules whose classes (enums, config objects) are kept as labels instead of imported."""

MAX_STORAGE_BYTES = 1 << 31
"""Largest tensor storage read (bytes)."""


@dataclass(frozen=True)
class PickledLabel:
    """A motion-library object the file names (``module.name(args)``), kept as text, not built."""

    module: str
    name: str
    args: tuple[Any, ...] = ()

    def __str__(self) -> str:
        inner = ", ".join(repr(a) for a in self.args)
        return f"{self.name}({inner})" if self.args else self.name


@dataclass(frozen=True)
class _StorageType:
    name: str
    dtype: str


@dataclass(frozen=True)
class _Storage:
    data: np.ndarray


class _LabelFactory:
    def __init__(self, module: str, name: str) -> None:
        self.module, self.name = module, name

    def __call__(self, *args: Any) -> PickledLabel:
        return PickledLabel(self.module, self.name, tuple(_plain(a) for a in args))


def _plain(value: Any) -> Any:
    return value if isinstance(value, (str, int, float, bool, type(None), PickledLabel)) else repr(value)


class _TorchUnpickler(pickle.Unpickler):
    def __init__(self, data: bytes, archive: zipfile.ZipFile, prefix: str, byteorder: str, what: str) -> None:
        super().__init__(io.BytesIO(data))
        self.archive, self.prefix, self.byteorder, self.what = archive, prefix, byteorder, what
        self.storages: dict[str, _Storage] = {}

    def find_class(self, module: str, name: str) -> Any:
        if module == "torch._utils" and name in ("_rebuild_tensor_v2", "_rebuild_tensor"):
            return self._rebuild_tensor
        if module == "torch._utils" and name == "_rebuild_parameter":
            return lambda tensor, requires_grad=False, hooks=None: tensor
        if module == "torch" and name in STORAGE_DTYPES:
            return _StorageType(name, STORAGE_DTYPES[name])
        if module in ("torch", "torch.storage") and name in ("UntypedStorage", "TypedStorage"):
            return _StorageType(name, "u1")
        if any(module.startswith(m) for m in LABEL_MODULES):
            return _LabelFactory(module, name)
        if (module, name) in ALLOWED_GLOBALS:
            return super().find_class(module, name)
        raise UnsafePickleError(
            f"{self.what}: refuses to load {module}.{name} (only tensors, numpy arrays and builtin "
            "containers are rebuilt; nothing from the file is imported)"
        )

    def persistent_load(self, pid: Any) -> Any:
        if not (isinstance(pid, tuple) and len(pid) >= 5 and pid[0] == "storage"):
            raise PickleLoadError(f"{self.what}: unknown persistent id {pid!r:.80} (not a tensor storage)")
        kind, key, numel = pid[1], str(pid[2]), pid[4]
        if not isinstance(kind, _StorageType):
            raise PickleLoadError(f"{self.what}: storage {key} has no known storage type ({kind!r:.60})")
        if key not in self.storages:
            self.storages[key] = _Storage(self._read_storage(key, kind, int(numel)))
        return self.storages[key]

    def _read_storage(self, key: str, kind: _StorageType, numel: int) -> np.ndarray:
        member = f"{self.prefix}data/{key}"
        try:
            info = self.archive.getinfo(member)
        except KeyError as exc:
            raise PickleLoadError(f"{self.what}: the archive has no {member} (tensor storage {key})") from exc
        if info.file_size > MAX_STORAGE_BYTES:
            raise PickleLoadError(f"{self.what}: storage {key} is {info.file_size} bytes (limit {MAX_STORAGE_BYTES})")
        raw = self.archive.read(member)
        order = "<" if self.byteorder == "little" else ">"
        dtype = np.dtype(kind.dtype if kind.dtype in ("?", "u1", "i1") else order + kind.dtype)
        if len(raw) < numel * dtype.itemsize:
            raise PickleLoadError(f"{self.what}: storage {key} holds {len(raw)} bytes, "
                                  f"{numel} x {dtype.itemsize} expected")
        return np.frombuffer(raw, dtype=dtype, count=numel)

    def _rebuild_tensor(self, storage: Any, offset: int, size: tuple[int, ...], stride: tuple[int, ...],
                        *rest: Any) -> np.ndarray:
        if not isinstance(storage, _Storage):
            raise PickleLoadError(f"{self.what}: a tensor without a storage")
        data = storage.data
        size, stride = tuple(int(s) for s in size), tuple(int(s) for s in stride)
        if len(size) != len(stride) or any(s < 0 for s in size) or any(s < 0 for s in stride):
            raise PickleLoadError(f"{self.what}: tensor size {size} / stride {stride} do not fit")
        if any(s == 0 for s in size):
            return np.zeros(size, dtype=data.dtype)
        last = int(offset) + sum((n - 1) * s for n, s in zip(size, stride, strict=True))
        if offset < 0 or last >= data.size:
            raise PickleLoadError(f"{self.what}: tensor (offset {offset}, size {size}, stride {stride}) "
                                  f"reaches past its storage of {data.size} elements")
        view = np.lib.stride_tricks.as_strided(data[int(offset):], shape=size,
                                               strides=tuple(s * data.itemsize for s in stride))
        return np.array(view, dtype=data.dtype.newbyteorder("="))


def is_torch_zip(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is a zip archive holding a ``data.pkl`` (the ``torch.save`` layout)."""
    try:
        with open_regular(path) as fh, zipfile.ZipFile(fh) as archive:
            return any(n == "data.pkl" or n.endswith("/data.pkl") for n in archive.namelist())
    except (OSError, zipfile.BadZipFile, ResourceLimitError):
        return False  # not a zip (or not a regular file): the other readers say what it is


def load_torch_zip(path: str | os.PathLike[str]) -> Any:
    """The object a ``torch.save`` zip archive holds, tensors as numpy arrays (see module doc).

    Raises `PickleLoadError` for a file that is not such an archive or is damaged,
    `UnsafePickleError` for a pickle naming anything but tensors, arrays and containers,
    `ResourceLimitError` for a file that is not regular, or is or inflates beyond the size limit.
    """
    path = Path(path)
    what = path.name
    with open_regular(path) as fh:  # a regular file within the size limit (never a FIFO or device)
        try:
            archive = zipfile.ZipFile(fh)
        except (OSError, zipfile.BadZipFile) as exc:
            raise PickleLoadError(f"{what}: not a torch.save zip archive ({exc})") from exc
        with archive:
            check_zip_members(path, archive)  # every storage together, before any is inflated
            return _load_archive(archive, what)


def _load_archive(archive: zipfile.ZipFile, what: str) -> Any:
    """The object of an open, size-checked ``torch.save`` archive (see `load_torch_zip`)."""
    pickles = [n for n in archive.namelist() if n == "data.pkl" or n.endswith("/data.pkl")]
    if len(pickles) != 1:
        raise PickleLoadError(f"{what}: expected one data.pkl in the archive, found {len(pickles)}")
    prefix = pickles[0][: -len("data.pkl")]
    try:
        byteorder = archive.read(prefix + "byteorder").decode().strip()
    except KeyError:
        byteorder = "little"
    if byteorder not in ("little", "big"):
        raise PickleLoadError(f"{what}: unknown byteorder {byteorder!r}")
    data = archive.read(pickles[0])
    try:
        return _TorchUnpickler(data, archive, prefix, byteorder, what).load()
    except (UnsafePickleError, PickleLoadError):
        raise
    except Exception as exc:  # noqa: BLE001 - any failure inside unpickling means a bad file
        raise PickleLoadError(f"{what}: not a readable torch.save archive ({type(exc).__name__}: {exc})") from exc


__all__ = ["PickledLabel", "is_torch_zip", "load_torch_zip"]
