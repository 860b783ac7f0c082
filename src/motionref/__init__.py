"""motionref: reference motions for the SONIC G1 deployment stack (29 joints, 50 Hz).

    import motionref
    motions = motionref.load_dataset("reference/my_motions")
    reports = motionref.validate("reference/my_motions")
"""

from motionref.findings import Finding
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
