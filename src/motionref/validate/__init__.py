"""Validation: the C++ reader's verdict (compat) and strict findings, and their reports."""

from motionref.findings import Finding
from motionref.validate.compat import ReaderVerdict, reader_verdict
from motionref.validate.strict import MotionReport, validate, validate_folder, validate_scan

__all__ = ["Finding", "MotionReport", "ReaderVerdict", "reader_verdict", "validate", "validate_folder", "validate_scan"]
