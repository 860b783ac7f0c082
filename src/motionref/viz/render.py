"""Headless MuJoCo rendering of motions: MP4 (H.264, 50 fps, real time), GIF, PNG contact sheets.

Rendering is offscreen: ``MUJOCO_GL`` defaults to ``egl`` (set before MuJoCo is imported when this
module is the first to import it; the GL context is chosen from ``MUJOCO_GL`` either way), which
runs on the CPU with Mesa's llvmpipe when there is no GPU. ``osmesa`` works too. When the chosen
backend cannot give an OpenGL context (``osmesa`` without OSMesa installed, ``glfw`` without a
display, no libEGL...), `RenderBackendError` says what to install or which ``MUJOCO_GL`` to use.

Each image shows the motion name, the frame number and the time (s, at 50 Hz) in the top-left
corner and, when findings are given, the codes flagged at that frame at the bottom. The camera
follows the root (pelvis) by default (``camera="follow"``, its view direction from the model's
``<visual><global azimuth elevation>``) or stays put looking at the middle of the root
trajectory (``"fixed"``). Joint angles (IsaacLab order) are written into ``qpos`` by joint name
(`motionref.viz.scene.PoseWriter`), so user models with another joint order work.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import io  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable, Iterable, Iterator, Sequence  # noqa: E402
from dataclasses import dataclass, replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from motionref.errors import MotionrefError  # noqa: E402
from motionref.io.folder import atomic_path, write_file_atomically  # noqa: E402


class RenderError(MotionrefError, RuntimeError):
    """Rendering cannot run (no OpenGL backend, bad size, unknown output type)."""


class RenderBackendError(RenderError, ValueError):
    """The ``MUJOCO_GL`` backend cannot give an OpenGL context; the message says what to install or
    which ``MUJOCO_GL`` to use. A `RenderError` and (so that command lines treat it as a user
    problem, not a crash) a `ValueError`."""


_DISABLED = ("disable", "disabled", "off", "false", "0")
_BACKENDS = {  # MUJOCO_GL value: (where it works, what it needs)
    "egl": ("headless, GPU or CPU; the default",
            "install EGL and Mesa (Debian/Ubuntu: apt install libegl1 libgl1-mesa-dri)"),
    "osmesa": ("headless, CPU", "install OSMesa (Debian/Ubuntu: apt install libosmesa6)"),
    "glfw": ("with a display", "run it with a display (DISPLAY or WAYLAND_DISPLAY set) and GLFW "
                               "(Debian/Ubuntu: apt install libglfw3)"),
}


def backend_help(backend: str | None = None) -> str:
    """What to do when ``backend`` (default: ``MUJOCO_GL``) cannot render: what to install, or
    which ``MUJOCO_GL`` to use instead (one sentence)."""
    backend = _backend_name(os.environ.get("MUJOCO_GL", "egl") if backend is None else backend)
    others = " or ".join(f"MUJOCO_GL={name} ({where})" for name, (where, _) in _BACKENDS.items() if name != backend)
    if backend not in _BACKENDS:
        return f"Use {others}."
    needs = _BACKENDS[backend][1]
    return f"{needs[:1].upper()}{needs[1:]}, or use {others}."


def _backend_name(value: str) -> str:
    value = value.strip().lower()
    if value in ("egl", "osmesa") or value in _DISABLED:
        return value
    return "glfw" if value in ("", "glfw", "glx", "enable", "enabled", "on", "true", "1") else value


def _backend_error(backend: str, problem: str) -> RenderBackendError:
    return RenderBackendError(f"MUJOCO_GL={backend} cannot render here ({problem.rstrip('. ')}). {backend_help(backend)}")


if os.environ.get("MOTIONREF_UNKNOWN_MUJOCO_GL") is not None:  # set aside by `motionref` on import
    _unknown = os.environ["MOTIONREF_UNKNOWN_MUJOCO_GL"]
    raise _backend_error(_unknown, f"invalid value for environment variable MUJOCO_GL: {_unknown.lower().strip()}")
try:
    import mujoco  # noqa: E402
except RuntimeError as _error:  # MuJoCo rejects an unknown MUJOCO_GL value when imported
    raise _backend_error(os.environ.get("MUJOCO_GL", ""), str(_error)) from _error
import numpy as np  # noqa: E402

from motionref.motion import FPS, Motion  # noqa: E402
from motionref.robot.kinematics import gaussian_smooth  # noqa: E402
from motionref.robot.model import load_model  # noqa: E402
from motionref.viz.scene import PoseWriter, flagged_codes  # noqa: E402

DEFAULT_WIDTH = 640
DEFAULT_HEIGHT = 480
CAMERA_MODES = ("follow", "fixed")
OUTPUT_SUFFIXES = (".mp4", ".gif", ".png")
SHEET_FRAMES = 12
"""Frames in the contact sheet of one motion (evenly spaced, first and last included)."""
SHEET_COLUMNS = 4
FOLLOW_DISTANCE = 2.3
"""m from the look-at point of the following camera."""
FOLLOW_SMOOTHING = 10.0
"""Gaussian sigma (frames) of the following camera's look-at point (steadies jitter)."""


def _gl_context_class(backend: str) -> Any:
    if backend in _DISABLED:
        raise _backend_error(backend, "rendering is disabled")
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        elif backend == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.glfw import GLContext
    except Exception as error:  # ImportError, or the backend's own errors (no libEGL...)
        raise _backend_error(backend, f"cannot load it ({_short(error)})") from error
    return GLContext


def _short(error: BaseException) -> str:
    """``Type: first sentence of the message``."""
    text = str(error).strip().split("\n")[0].split(". ")[0].rstrip(".")
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def open_gl_context(width: int, height: int) -> Any:
    """A current offscreen OpenGL context of the ``MUJOCO_GL`` backend (``free()`` it when done);
    raises `RenderBackendError` (what to install / which ``MUJOCO_GL``) when it cannot be made."""
    backend = _backend_name(os.environ.get("MUJOCO_GL", "egl"))
    cls = _gl_context_class(backend)
    if backend == "glfw" and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise _backend_error(backend, "no display: DISPLAY is not set")
    # MuJoCo's context classes free themselves in __del__, which fails on an instance whose
    # __init__ raised before setting _context (noise on stderr): preset it
    context = cls.__new__(cls)
    context._context = None
    try:
        with warnings.catch_warnings(record=True) as caught:  # glfw reports failures as warnings
            warnings.simplefilter("always")
            cls.__init__(context, width, height)
            if context._context:
                context.make_current()
    except Exception as error:  # NullFunctionError (no libOSMesa), EGL / GLFW errors...
        _free_quietly(context)
        raise _backend_error(backend, _short(error)) from error
    if not context._context:
        _free_quietly(context)
        raise _backend_error(backend, str(caught[0].message) if caught else "the context was not created")
    return context


def _free_quietly(context: Any) -> None:
    try:
        context.free()
    except Exception:
        pass


# ---- camera ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CameraTrack:
    """Per-frame free-camera look-at points (T, 3) in m, plus distance (m) and angles (deg)."""

    lookat: np.ndarray
    distance: float
    azimuth: float
    elevation: float


def camera_track(motion: Motion, mode: str = "follow", azimuth: float = 150.0, elevation: float = -20.0) -> CameraTrack:
    """The camera for every frame of ``motion``: following the (smoothed) root, or fixed."""
    if mode not in CAMERA_MODES:
        raise RenderError(f"unknown camera {mode!r}; use one of {', '.join(CAMERA_MODES)}")
    frames = max(motion.frames, 1)
    root = motion.root_pos
    if root is None or root.shape[0] == 0:
        root = np.tile([0.0, 0.0, 0.757], (frames, 1))
    root = np.nan_to_num(root)
    target = root.copy()
    target[:, 2] = np.clip(root[:, 2] - 0.1, 0.25, 1.2)
    if mode == "follow":
        return CameraTrack(gaussian_smooth(target, FOLLOW_SMOOTHING), FOLLOW_DISTANCE, azimuth, elevation)
    low, high = target.min(axis=0), target.max(axis=0)
    centre = (low + high) / 2.0
    extent = float(np.linalg.norm((high - low)[:2]))
    return CameraTrack(np.tile(centre, (frames, 1)), FOLLOW_DISTANCE + 1.2 * extent, azimuth, elevation)


# ---- renderer ----------------------------------------------------------------------------------
class MotionRenderer:
    """Offscreen renderer of motion frames for one model and image size (RGB uint8 images).

    Use as a context manager (or call `close`): it owns an OpenGL context.

    Args:
        model: a compiled model, an MJCF path, or None for the bundled G1.
        width, height: image size in pixels.
        camera: ``"follow"`` or ``"fixed"``.
        shadows: render shadows (prettier, about 2x slower on the CPU).
    """

    def __init__(
        self,
        model: mujoco.MjModel | str | os.PathLike[str] | None = None,
        width: int = DEFAULT_WIDTH,
        height: int = DEFAULT_HEIGHT,
        camera: str = "follow",
        shadows: bool = False,
    ) -> None:
        if not (16 <= width <= 8192 and 16 <= height <= 8192):
            raise RenderError(f"image size {width}x{height} is outside 16..8192 pixels")
        if camera not in CAMERA_MODES:
            raise RenderError(f"unknown camera {camera!r}; use one of {', '.join(CAMERA_MODES)}")
        if model is None or not isinstance(model, mujoco.MjModel):
            model = load_model(model)
        self.model = model
        self.width, self.height, self.camera_mode = int(width), int(height), camera
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        self.data = mujoco.MjData(model)
        self.pose = PoseWriter(model)
        self._context = open_gl_context(self.width, self.height)
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 4 * model.ngeom))
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(shadows)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._perturb = mujoco.MjvPerturb()
        scale = (mujoco.mjtFontScale.mjFONTSCALE_50 if self.width < 280 else
                 mujoco.mjtFontScale.mjFONTSCALE_100 if self.width < 560 else mujoco.mjtFontScale.mjFONTSCALE_150)
        try:
            self._mjr = mujoco.MjrContext(model, scale)
        except mujoco.FatalError as error:  # the context exists but is not a usable OpenGL one
            context, self._context = self._context, None
            _free_quietly(context)
            backend = _backend_name(os.environ.get("MUJOCO_GL", "egl"))
            raise _backend_error(backend, _short(error)) from error
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._viewport = mujoco.MjrRect(0, 0, self.width, self.height)
        self._pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._has_floor = any(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE for g in range(model.ngeom))
        self._track: CameraTrack | None = None
        self._track_of: int | None = None

    # context management
    def close(self) -> None:
        """Free the OpenGL resources (idempotent)."""
        if getattr(self, "_context", None) is not None:
            self._mjr.free()
            self._context.free()
            self._context = None

    def __enter__(self) -> MotionRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def _camera_for(self, motion: Motion, frame: int) -> None:
        if self._track_of != id(motion) or self._track is None:
            glob = self.model.vis.global_
            self._track = camera_track(motion, self.camera_mode, float(glob.azimuth), float(glob.elevation))
            self._track_of = id(motion)
        track = self._track
        self._camera.lookat[:] = track.lookat[min(frame, len(track.lookat) - 1)]
        self._camera.distance = track.distance
        self._camera.azimuth = track.azimuth
        self._camera.elevation = track.elevation

    def _add_floor(self) -> None:
        """A grey floor for models without a plane geom (visual only)."""
        scene = self._scene
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_PLANE, np.array([5.0, 5.0, 0.05]),
                            np.array([self._camera.lookat[0], self._camera.lookat[1], 0.0]),
                            np.eye(3).ravel(), np.array([0.45, 0.47, 0.5, 1.0], dtype=np.float32))
        scene.ngeom += 1

    def render(self, motion: Motion, frame: int, flagged: Sequence[str] = (), label: bool = True) -> np.ndarray:
        """(height, width, 3) uint8 image of ``motion`` at ``frame`` (0-based).

        ``flagged``: finding codes to print at the bottom (in red). The returned array is reused
        by the next call; copy it to keep it.
        """
        self._context.make_current()
        self.pose.write_frame(self.data, motion, frame)
        mujoco.mj_kinematics(self.model, self.data)
        self._camera_for(motion, frame)
        mujoco.mjv_updateScene(self.model, self.data, self._option, self._perturb, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        if not self._has_floor:
            self._add_floor()
        mujoco.mjr_render(self._viewport, self._scene, self._mjr)
        if label:
            seconds = frame / FPS
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, self._viewport,
                               f"{motion.name}\nframe {frame} / {max(motion.frames - 1, 0)}   {seconds:.2f} s",
                               "", self._mjr)
        if flagged:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, self._viewport,
                               "flagged: " + ", ".join(flagged), "", self._mjr)
            mujoco.mjr_rectangle(mujoco.MjrRect(0, 0, self.width, 4), 0.9, 0.2, 0.15, 1.0)
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._mjr)
        return np.flipud(self._pixels)

    def frames(
        self, motion: Motion, findings: Sequence[Any] = (), indexes: Iterable[int] | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> Iterator[np.ndarray]:
        """Images of the frames ``indexes`` (default: all) of ``motion``; ``progress(1)`` after each."""
        for frame in (range(motion.frames) if indexes is None else indexes):
            image = self.render(motion, int(frame), flagged_codes(list(findings), int(frame)))
            if progress is not None:
                progress(1)
            yield image


# ---- contact sheets ----------------------------------------------------------------------------
def sheet_frames(frames: int, count: int = SHEET_FRAMES) -> list[int]:
    """``count`` evenly spaced frame indexes of a motion of ``frames`` frames (first and last included)."""
    if frames <= 0:
        return []
    count = max(1, min(count, frames))
    return sorted(set(np.linspace(0, frames - 1, count).round().astype(int).tolist()))


def tile(images: Sequence[np.ndarray], columns: int, gap: int = 4, background: int = 255) -> np.ndarray:
    """Images of one size laid out in rows of ``columns`` with ``gap`` pixels between them."""
    if not images:
        raise RenderError("no images to lay out")
    h, w = images[0].shape[:2]
    rows = math.ceil(len(images) / columns)
    cols = min(columns, len(images))
    sheet = np.full((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), background, dtype=np.uint8)
    for i, image in enumerate(images):
        r, c = divmod(i, columns)
        sheet[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = image
    return sheet


def contact_sheet(
    renderer: MotionRenderer, motion: Motion, count: int = SHEET_FRAMES, columns: int = SHEET_COLUMNS,
    findings: Sequence[Any] = (), progress: Callable[[int], None] | None = None,
) -> np.ndarray:
    """A grid of ``count`` evenly spaced rendered frames of ``motion`` (RGB uint8)."""
    images = [img.copy() for img in renderer.frames(motion, findings, sheet_frames(motion.frames, count), progress)]
    if not images:
        raise RenderError(f"motion {motion.name!r} has no frames to render")
    return tile(images, columns)


def png_bytes(image: np.ndarray) -> bytes:
    """PNG encoding of an RGB uint8 image."""
    from PIL import Image  # Pillow: only for PNG / GIF output

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", optimize=False, compress_level=6)
    return buffer.getvalue()


# ---- writers -----------------------------------------------------------------------------------
def _even(image: np.ndarray) -> np.ndarray:
    """Pad to even width and height (H.264 with 4:2:0 chroma needs them)."""
    h, w = image.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return image
    return np.pad(image, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_mp4(images: Iterable[np.ndarray], path: Path, fps: float = FPS) -> int:
    """Encode RGB frames as H.264 MP4 (yuv420p, ``fps`` frames per second); returns the frame count."""
    import imageio_ffmpeg  # the ffmpeg binary wrapper: only for MP4 output

    writer = None
    count = 0
    try:
        for image in images:
            image = _even(np.ascontiguousarray(image))
            if writer is None:
                writer = imageio_ffmpeg.write_frames(
                    str(path), (image.shape[1], image.shape[0]), fps=fps, codec="libx264",
                    pix_fmt_out="yuv420p", quality=None, macro_block_size=1,
                    output_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart"],
                )
                writer.send(None)
            writer.send(image)
            count += 1
    finally:
        if writer is not None:
            writer.close()
    return count


def write_gif(images: Iterable[np.ndarray], path: Path, fps: float = FPS) -> int:
    """An animated GIF at ``fps`` (looping; GIF delays are whole centiseconds); returns the frame count.

    Frames are palettized (one byte per pixel) and held until the file is written.
    """
    from PIL import Image  # Pillow: only for PNG / GIF output

    frames = [Image.fromarray(image).quantize(colors=128, method=Image.Quantize.FASTOCTREE) for image in images]
    if not frames:
        raise RenderError("no frames to write")
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=round(1000.0 / fps),
                   loop=0, optimize=False, disposal=1)
    return len(frames)


# ---- whole jobs ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RenderOptions:
    """How `render_motions` renders (the defaults are those of ``motionref render``)."""

    width: int = DEFAULT_WIDTH
    """Image width in pixels (16..8192); a dataset's PNG contact sheet uses tiles of half that."""
    height: int = DEFAULT_HEIGHT
    """Image height in pixels (16..8192); halved like ``width`` for a dataset's contact sheet."""
    camera: str = "follow"
    """``follow`` (the smoothed root) or ``fixed`` (see `CAMERA_MODES`)."""
    model: mujoco.MjModel | str | os.PathLike[str] | None = None
    """A compiled model, an MJCF path, or None for the bundled G1."""
    shadows: bool = False
    """Render shadows (prettier, about 2x slower on the CPU)."""


@dataclass(frozen=True)
class RenderResult:
    """What `render_motions` wrote: the file, its frame count (images in the sheet for PNG), size."""

    path: Path
    frames: int
    width: int
    height: int


def frames_to_render(motions: Sequence[Motion], suffix: str) -> int:
    """How many images `render_motions` renders (for a progress bar)."""
    if suffix == ".png":
        if len(motions) == 1:
            return len(sheet_frames(motions[0].frames))
        return sum(len(sheet_frames(m.frames, SHEET_COLUMNS)) for m in motions)
    return sum(m.frames for m in motions)


def render_motions(
    motions: Sequence[Motion],
    out: str | os.PathLike[str],
    options: RenderOptions | None = None,
    *,
    findings: dict[str, Sequence[Any]] | None = None,
    progress: Callable[[int], None] | None = None,
) -> RenderResult:
    """Render motions into ``out`` (by suffix): ``.mp4`` / ``.gif`` play every frame of every motion
    in order at 50 fps (real time); ``.png`` is a contact sheet: 12 evenly spaced frames of a
    single motion (4 columns), or one row of 4 frames per motion of a dataset (tiles of half the
    size). ``options``: size, camera, model, shadows (default `RenderOptions()`). ``findings``
    maps motion names to their check findings (flagged codes are drawn); ``progress(1)`` after
    each rendered image.
    """
    options = RenderOptions() if options is None else options
    width, height = options.width, options.height
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in OUTPUT_SUFFIXES:
        raise RenderError(f"{out}: unknown output type {suffix or '(none)'}; use {', '.join(OUTPUT_SUFFIXES)}")
    motions = [m for m in motions if m.frames > 0]
    if not motions:
        raise RenderError("nothing to render: no motion has frames")
    findings = findings or {}
    if not out.parent.exists():
        raise RenderError(f"{out.parent}: no such directory")
    tile_w, tile_h = (width, height) if suffix != ".png" or len(motions) == 1 else (max(width // 2, 16), max(height // 2, 16))
    with atomic_path(out) as tmp:  # a temporary next to ``out``, renamed once complete
        result = _render_into(motions, tmp, options, (tile_w, tile_h), findings, progress)
    return replace(result, path=out)


def _render_into(motions: Sequence[Motion], out: Path, options: RenderOptions, tile_size: tuple[int, int],
                 findings: dict[str, Sequence[Any]], progress: Callable[[int], None] | None) -> RenderResult:
    suffix = out.suffix.lower()
    tile_w, tile_h = tile_size
    with MotionRenderer(options.model, tile_w, tile_h, options.camera, options.shadows) as renderer:
        if suffix == ".png":
            if len(motions) == 1:
                image = contact_sheet(renderer, motions[0], findings=findings.get(motions[0].name, ()),
                                      progress=progress)
                count = len(sheet_frames(motions[0].frames))
            else:
                rows = [contact_sheet(renderer, m, SHEET_COLUMNS, SHEET_COLUMNS, findings.get(m.name, ()), progress)
                        for m in motions]
                widest = max(r.shape[1] for r in rows)
                rows = [np.pad(r, ((0, 0), (0, widest - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
                image = tile(rows, 1)
                count = sum(len(sheet_frames(m.frames, SHEET_COLUMNS)) for m in motions)
            write_file_atomically(out, png_bytes(image))
            return RenderResult(out, count, image.shape[1], image.shape[0])
        images = (img for m in motions for img in renderer.frames(m, findings.get(m.name, ()), progress=progress))
        count = write_mp4(images, out) if suffix == ".mp4" else write_gif(images, out)
        return RenderResult(out, count, tile_w + tile_w % 2 if suffix == ".mp4" else tile_w,
                            tile_h + tile_h % 2 if suffix == ".mp4" else tile_h)


__all__ = [
    "CAMERA_MODES",
    "CameraTrack",
    "MotionRenderer",
    "RenderBackendError",
    "RenderError",
    "RenderOptions",
    "RenderResult",
    "backend_help",
    "camera_track",
    "contact_sheet",
    "frames_to_render",
    "open_gl_context",
    "png_bytes",
    "render_motions",
    "sheet_frames",
    "tile",
    "write_gif",
    "write_mp4",
]
