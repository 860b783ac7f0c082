"""motionref: reference motions for the SONIC G1 deployment stack (29 joints, 50 Hz).

    import motionref
    motions = motionref.load_dataset("reference/my_motions")
    for motion in motionref.iter_dataset("reference/my_motions"): ...  # one at a time
    reports = motionref.validate("reference/my_motions")
    result = motionref.convert("clips/", "reference/clips")

Every command is one call here (see the README's Python section). The heavier ones (convert,
export, fk, check, simulate, retarget, play, deploy) are imported on first use, so that
``import motionref`` stays light.
"""

import os as _os
import sys as _sys

if "numpy" not in _sys.modules:
    # Our arrays are small (frames x 29): multithreaded OpenBLAS only contends with our own
    # worker threads and processes (measured: 1-D products 50x slower under load). Users who
    # want threaded BLAS set the variable themselves or import numpy first.
    _os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

_GL_VALUES = {"disable", "disabled", "off", "false", "0", "enable", "enabled", "on", "true", "1", "glfw", "",
              "glx", "egl", "osmesa", "wgl", "cgl"}
if "mujoco" not in _sys.modules and _os.environ.get("MUJOCO_GL", "").lower().strip() not in _GL_VALUES:
    # MuJoCo refuses to import at all under an unknown MUJOCO_GL, though only rendering needs it:
    # kinematics, checks and simulation run without GL, and rendering reports the bad value
    # (`motionref.viz.render`, exit 2 with what to use instead).
    _os.environ["MOTIONREF_UNKNOWN_MUJOCO_GL"] = _os.environ["MUJOCO_GL"]
    _os.environ["MUJOCO_GL"] = "disable"

from motionref.findings import Finding  # noqa: E402
from motionref.io import (  # noqa: E402
    MotionFormatError,
    MotionIOError,
    discover_motions,
    iter_dataset,
    load_dataset,
    load_motion,
    save_dataset,
    save_motion,
)
from motionref.motion import FPS, Motion  # noqa: E402
from motionref.validate import MotionReport, validate  # noqa: E402

__version__ = "0.1.0"

_LAZY = {
    # name: (module, attribute) -- one library call per command
    "convert": ("motionref.conversion", "convert"),
    "ConvertOptions": ("motionref.conversion", "ConvertOptions"),
    "BatchOptions": ("motionref.datasets", "BatchOptions"),
    "ImportOptions": ("motionref.formats.common", "ImportOptions"),
    "read_file": ("motionref.formats", "read_file"),
    "info": ("motionref.validate.info", "dataset_info"),
    "export": ("motionref.jobs", "export_dataset"),
    "fk": ("motionref.jobs", "fk_dataset"),
    "FkOptions": ("motionref.jobs", "FkOptions"),
    "edit_motion_folders": ("motionref.edit", "edit_motion_folders"),
    "edit_dataset": ("motionref.jobs", "edit_dataset"),
    "EditOp": ("motionref.edit", "EditOp"),
    "record": ("motionref.formats.qpos", "record_log"),
    "check": ("motionref.validate.physical", "check_dataset"),
    "render": ("motionref.jobs", "render_dataset"),
    "simulate": ("motionref.sim.simulate", "simulate_folders"),
    "retarget_bvh": ("motionref.retarget", "retarget_bvh"),
    "retarget_to_folder": ("motionref.retarget", "retarget_to_folder"),
    "retarget_dataset": ("motionref.retarget", "retarget_dataset"),
    "play": ("motionref.runtime.play", "play"),
    "play_sim": ("motionref.sim.play", "play_sim"),
    "deploy": ("motionref.sim.deploy", "deploy"),
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        value = getattr(importlib.import_module(module), attribute)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'motionref' has no attribute {name!r}")

__all__ = [  # noqa: PLE0604 - the lazy names too
    *_LAZY,
    "FPS",
    "Finding",
    "Motion",
    "MotionFormatError",
    "MotionIOError",
    "MotionReport",
    "__version__",
    "discover_motions",
    "iter_dataset",
    "load_dataset",
    "load_motion",
    "save_dataset",
    "save_motion",
    "validate",
]
