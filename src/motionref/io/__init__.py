"""Motion folders on disk: CSV tables, metadata/info/summary files, discovery, atomic saving."""

from motionref.io.folder import (
    FolderScan,
    MotionFormatError,
    MotionIOError,
    atomic_folder,
    discover_motions,
    is_motion_folder,
    iter_dataset,
    load_dataset,
    load_motion,
    motion_files,
    save_dataset,
    save_motion,
    scan_folder,
    write_file_atomically,
    write_files_atomically,
)
from motionref.io.table import Table, format_rows, format_table, read_table

__all__ = [
    "FolderScan",
    "MotionFormatError",
    "MotionIOError",
    "Table",
    "atomic_folder",
    "discover_motions",
    "format_rows",
    "format_table",
    "is_motion_folder",
    "iter_dataset",
    "load_dataset",
    "load_motion",
    "motion_files",
    "read_table",
    "save_dataset",
    "save_motion",
    "scan_folder",
    "write_file_atomically",
    "write_files_atomically",
]
