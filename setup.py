"""Build of the compiled kernels (everything else is in pyproject.toml).

The kernels are plain C loaded with ctypes (`motionref.native`); they are optional: without a C
compiler the build goes on without them and motionref runs its numpy forms of the same code.
"""

import sys

from setuptools import Extension, setup

# strict IEEE arithmetic: no fused multiply-adds, so results do not depend on the CPU
FLAGS = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off", "-fno-fast-math"]

setup(
    ext_modules=[
        Extension("motionref.robot._fk", ["src/motionref/robot/_fk.c"], extra_compile_args=FLAGS, optional=True),
        Extension("motionref.io._csv", ["src/motionref/io/_csv.c"], extra_compile_args=FLAGS, optional=True),
    ]
)
