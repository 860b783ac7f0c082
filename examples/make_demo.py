"""Regenerate the demo dataset bundled in ``src/motionref/data/demo`` (run from the repo root).

Short, FK-consistent 50 Hz motions from the procedural generators: standing, a squat, a wave and
stepping in place, each on the bundled G1 model with the feet on the floor.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import motionref
from motionref.generate import generate

TARGET = Path(__file__).resolve().parents[1] / "src" / "motionref" / "data" / "demo"
KINDS = {"stand": 2.0, "squat": 4.0, "wave": 4.0, "step-in-place": 4.0}


def main() -> None:
    motions = [generate(kind, seconds=seconds, seed=0, name=f"demo_{kind.replace('-', '_')}")
               for kind, seconds in KINDS.items()]
    if TARGET.exists():
        shutil.rmtree(TARGET)
    motionref.save_dataset(motions, TARGET)
    print(f"wrote {len(motions)} motions to {TARGET}")


if __name__ == "__main__":
    main()
