"""Loading pickles (joblib or plain, compressed or not) without running code from the file.

A pickle names the callables it wants called while loading; a hostile one names ``os.system``.
`load_pickle` resolves only the classes real motion pickles need (numpy arrays, dtypes and
scalars, joblib's array wrapper, builtin containers and numbers) and refuses anything else
*before* calling it, naming the class. ``allow_unsafe=True`` resolves any class (code in the file
can run) but keeps the byte budget: decompressed bytes and declared array sizes stay bounded.
"""

from __future__ import annotations

import os
import pickle
import warnings
from pathlib import Path
from typing import Any

from joblib.numpy_pickle import NumpyArrayWrapper, NumpyUnpickler
from joblib.numpy_pickle_compat import NDArrayWrapper
from joblib.numpy_pickle_utils import _validate_fileobject_and_memmap

from motionref.errors import InputError
from motionref.io.limits import (
    DEFAULT_LIMITS,
    BoundedReader,
    ResourceLimitError,
    declared_bytes,
    open_regular,
)

ALLOWED_GLOBALS: frozenset[tuple[str, str]] = frozenset(
    {
        # numpy arrays, dtypes and scalars as numpy pickles them (numpy 1.x and 2.x module paths)
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy._core.multiarray", "scalar"),
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy._core.numeric", "_frombuffer"),
        # joblib writes arrays as this wrapper followed by the raw bytes
        ("joblib.numpy_pickle", "NumpyArrayWrapper"),
        # protocol 2 pickles encode bytes with this pure function
        ("_codecs", "encode"),
        # builtin containers and numbers
        ("builtins", "dict"),
        ("builtins", "list"),
        ("builtins", "tuple"),
        ("builtins", "set"),
        ("builtins", "frozenset"),
        ("builtins", "int"),
        ("builtins", "float"),
        ("builtins", "complex"),
        ("builtins", "bool"),
        ("builtins", "str"),
        ("builtins", "bytes"),
        ("builtins", "bytearray"),
        ("builtins", "slice"),
        ("collections", "OrderedDict"),
    }
)
"""(module, name) pairs a motion pickle may reference. Each is a data constructor, not a callable
that touches the file system, the network or the interpreter."""


class UnsafePickleError(InputError):
    """The pickle references a class outside `ALLOWED_GLOBALS`; nothing from it was run."""


class PickleLoadError(InputError):
    """The file is not a readable pickle."""


class _BoundedUnpickler(NumpyUnpickler):
    """joblib's unpickler with every array's declared size checked against what is left of the
    byte budget before joblib allocates it (``--allow-unsafe-pickle`` uses it as it is)."""

    dispatch = NumpyUnpickler.dispatch.copy()
    refuse_objects = False

    def load_build(self) -> None:
        pickle._Unpickler.load_build(self)  # type: ignore[attr-defined]
        top = self.stack[-1]
        if isinstance(top, NDArrayWrapper):
            raise UnsafePickleError(f"{self.filename}: joblib < 0.10 companion-file format is not supported")
        if isinstance(top, NumpyArrayWrapper):
            nbytes = declared_bytes(top.shape, top.dtype)
            budget = getattr(self.file_handle, "remaining", lambda: DEFAULT_LIMITS.max_file_bytes)()
            if nbytes > budget:  # joblib allocates the declared shape before reading the data
                raise ResourceLimitError(
                    f"{self.filename}: an array of shape {tuple(top.shape)} ({nbytes} bytes) is beyond the "
                    f"{DEFAULT_LIMITS.max_file_bytes}-byte limit (set MOTIONREF_MAX_FILE_BYTES to raise it)")
            if top.dtype.hasobject and self.refuse_objects:
                # joblib reads object arrays with an unrestricted pickle.load: refuse them
                raise UnsafePickleError(f"{self.filename}: object arrays are refused (they can run code)")
            wrapper = self.stack.pop()
            self.stack.append(wrapper.read(self, self.ensure_native_byte_order))

    dispatch[pickle.BUILD[0]] = load_build


class _RestrictedUnpickler(_BoundedUnpickler):
    """`_BoundedUnpickler` that builds only `ALLOWED_GLOBALS` and no object arrays."""

    refuse_objects = True

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in ALLOWED_GLOBALS:
            raise UnsafePickleError(
                f"{self.filename or 'pickle'}: refuses to load {module}.{name} "
                "(a pickle can run code while loading; only numpy arrays and builtin containers are "
                "allowed). If you trust this file, pass --allow-unsafe-pickle."
            )
        return super().find_class(module, name)


def load_pickle(path: str | os.PathLike[str], *, allow_unsafe: bool = False) -> Any:
    """Load a joblib or plain pickle, safely unless ``allow_unsafe``.

    Raises `UnsafePickleError` for a forbidden class, `PickleLoadError` for a file that is not a
    pickle, `FileNotFoundError` for a missing path, `ResourceLimitError` for a file that is not
    regular or is over the size limit, or whose (decompressed) stream or arrays would be.
    """
    path = Path(path)
    unpickler = _BoundedUnpickler if allow_unsafe else _RestrictedUnpickler
    with open_regular(path) as fh:  # a regular file within the size limit
        if allow_unsafe:
            warnings.warn(f"{path}: loading with --allow-unsafe-pickle: code in the file can run", stacklevel=2)
        try:
            with _validate_fileobject_and_memmap(fh, str(path), None) as (fobj, _):
                if isinstance(fobj, str):
                    raise PickleLoadError(f"{path}: joblib < 0.10 format is not supported")
                # decompressed bytes are counted as they are read: a small bomb stops at the limit
                bounded = BoundedReader(fobj, DEFAULT_LIMITS.max_file_bytes, str(path))
                return unpickler(str(path), bounded, True).load()
        except (UnsafePickleError, PickleLoadError, ResourceLimitError):
            raise
        except Exception as exc:  # noqa: BLE001 - any failure inside unpickling means a bad file
            raise PickleLoadError(f"{path}: not a readable pickle ({type(exc).__name__}: {exc})") from exc
