"""Validation: the C++ reader's verdict (compat) and strict findings, and their reports."""

from motionref.findings import Finding
from motionref.validate.compat import ReaderVerdict, dataset_verdicts, reader_verdict
from motionref.validate.strict import (
    MotionReport,
    apply_dataset_verdicts,
    validate,
    validate_folder,
    validate_scan,
)

__all__ = [
    "Finding",
    "MotionReport",
    "ReaderVerdict",
    "apply_dataset_verdicts",
    "dataset_verdicts",
    "reader_verdict",
    "validate",
    "validate_folder",
    "validate_scan",
]
