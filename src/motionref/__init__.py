"""motionref: reference motions for the SONIC G1 deployment stack (29 joints, 50 Hz).

    import motionref
    motions = motionref.load_dataset("reference/my_motions")
    reports = motionref.validate("reference/my_motions")
"""

import os as _os
import sys as _sys

if "numpy" not in _sys.modules:
    # Our arrays are small (frames x 29): multithreaded OpenBLAS only contends with our own
    # worker threads and processes (measured: 1-D products 50x slower under load). Users who
    # want threaded BLAS set the variable themselves or import numpy first.
    _os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from motionref.findings import Finding  # noqa: E402
from motionref.io import (
    MotionFormatError,
    MotionIOError,
    discover_motions,
    load_dataset,
    load_motion,
    save_dataset,
    save_motion,
)
from motionref.motion import FPS, Motion
from motionref.validate import MotionReport, validate

__version__ = "0.1.0"

__all__ = [
    "FPS",
    "Finding",
    "Motion",
    "MotionFormatError",
    "MotionIOError",
    "MotionReport",
    "__version__",
    "discover_motions",
    "load_dataset",
    "load_motion",
    "save_dataset",
    "save_motion",
    "validate",
]
