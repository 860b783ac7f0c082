"""motionref: reference motions for the SONIC G1 deployment stack (29 joints, 50 Hz)."""

from motionref.motion import FPS, Motion

__version__ = "0.1.0"

__all__ = ["FPS", "Motion", "__version__"]
