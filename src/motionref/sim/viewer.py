"""Optional MuJoCo viewer for the real-time simulation loops (``--viewer``).

The passive viewer (``mujoco.viewer.launch_passive``) shows the simulated robot and forwards the
keys typed into its window (the playback keys, the band key) to the loop. Without a display
(no ``DISPLAY`` / ``WAYLAND_DISPLAY`` on Linux) or when the viewer cannot start, the loops run
headless.
"""

from __future__ import annotations

import os
import sys
import threading
from typing import Any

import mujoco


def has_display() -> bool:
    """Whether a window can be opened (always assumed on macOS and Windows)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


class Viewer:
    """A passive MuJoCo viewer, or nothing (``active`` False) when it cannot be opened.

    Args:
        model, data: the simulation's.
        enabled: try to open the window.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, *, enabled: bool = True) -> None:
        self._handle: Any = None
        self._keys: list[str] = []
        self._lock = threading.Lock()
        self.error: str | None = None
        if not enabled:
            return
        if not has_display():
            self.error = "no display: running headless"
            return
        try:
            import mujoco.viewer

            self._handle = mujoco.viewer.launch_passive(model, data, key_callback=self._on_key)
        except Exception as exc:  # no OpenGL, no GLFW, macOS without mjpython...
            self.error = f"cannot open the viewer ({exc}): running headless"
            self._handle = None

    @property
    def active(self) -> bool:
        """The window is open."""
        return self._handle is not None and self._handle.is_running()

    def _on_key(self, keycode: int) -> None:
        if 32 <= keycode < 127:
            with self._lock:
                self._keys.append(chr(keycode))

    def read(self) -> str:
        """Keys typed into the window since the last call."""
        with self._lock:
            keys, self._keys = "".join(self._keys), []
        return keys

    def sync(self) -> None:
        """Show the current state of the simulation."""
        if self._handle is not None and self._handle.is_running():
            self._handle.sync()

    def close(self) -> None:
        """Close the window."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None
