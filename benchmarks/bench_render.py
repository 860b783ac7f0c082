"""Offscreen rendering throughput at 640x480 on the CPU (``MUJOCO_GL=egl`` unless set; llvmpipe).

    python benchmarks/bench_render.py [--frames 200] [--width 640] [--height 480] [--shadows]

Renders a generated step-in-place motion with the bundled model and prints frames/s of the
renderer alone (`MotionRenderer.render`, image read back) and of a whole MP4 (rendering + H.264
encoding with `render_motions`).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from motionref.generate import generate  # noqa: E402
from motionref.viz.render import MotionRenderer, RenderOptions, render_motions  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--shadows", action="store_true")
    args = parser.parse_args(argv)

    motion = generate("step-in-place", seconds=args.frames / 50.0, seed=0)
    with MotionRenderer(None, args.width, args.height, shadows=args.shadows) as renderer:
        renderer.render(motion, 0)  # warm up (shader compilation)
        start = time.perf_counter()
        for frame in range(motion.frames):
            renderer.render(motion, frame)
        seconds = time.perf_counter() - start
    print(f"render {args.width}x{args.height}{' with shadows' if args.shadows else ''}: "
          f"{motion.frames / seconds:.1f} frames/s (MUJOCO_GL={os.environ['MUJOCO_GL']})")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mp4"
        start = time.perf_counter()
        result = render_motions([motion], out, RenderOptions(width=args.width, height=args.height, shadows=args.shadows))
        seconds = time.perf_counter() - start
    print(f"mp4 (render + H.264): {result.frames / seconds:.1f} frames/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
