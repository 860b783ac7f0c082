"""An OpenGL backend that cannot render: a clear message (what to install, which MUJOCO_GL), exit 2.

MuJoCo reads ``MUJOCO_GL`` when it is first imported, so every case runs in a fresh process.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys

import pytest

from motionref.demo import demo_dataset

DEMO_MOTION = demo_dataset() / "demo_wave"


def _render(tmp_path, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY",
                                                                "PYOPENGL_PLATFORM")}
    environ.update(env)
    return subprocess.run([sys.executable, "-m", "motionref", "render", str(DEMO_MOTION), "--out",
                           str(tmp_path / "x.png")], capture_output=True, text=True, env=environ, timeout=300)


def _assert_clear_failure(result: subprocess.CompletedProcess[str], tmp_path) -> str:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and "Traceback" not in result.stdout
    assert not (tmp_path / "x.png").exists()
    return " ".join(result.stderr.split())  # the console may wrap long lines


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None, reason="OSMesa is installed here")
def test_osmesa_without_osmesa_says_what_to_install(tmp_path):
    message = _assert_clear_failure(_render(tmp_path, MUJOCO_GL="osmesa"), tmp_path)
    assert "MUJOCO_GL=osmesa" in message
    assert "apt install libosmesa6" in message
    assert "MUJOCO_GL=egl" in message and "MUJOCO_GL=glfw" in message


def test_glfw_without_a_display_points_to_egl(tmp_path):
    message = _assert_clear_failure(_render(tmp_path, MUJOCO_GL="glfw"), tmp_path)
    assert "MUJOCO_GL=glfw" in message and "display" in message
    assert "MUJOCO_GL=egl (headless" in message


def test_disabled_rendering_points_to_a_backend(tmp_path):
    message = _assert_clear_failure(_render(tmp_path, MUJOCO_GL="off"), tmp_path)
    assert "rendering is disabled" in message and "MUJOCO_GL=egl" in message


def test_backend_error_is_a_render_error_and_a_user_error():
    from motionref.viz.render import RenderBackendError, RenderError, backend_help

    assert issubclass(RenderBackendError, RenderError) and issubclass(RenderBackendError, ValueError)
    assert "apt install libosmesa6" in backend_help("osmesa")
    assert "MUJOCO_GL=osmesa" in backend_help("egl") and "MUJOCO_GL=egl" not in backend_help("egl")
    assert "with a display" in backend_help("osmesa")
