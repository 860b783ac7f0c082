"""SONIC / PHC ``motion_lib`` pickle (``motion-lib``): the PHC layout under the name SONIC
users know it by.

Same layout as `motionref.formats.phc_pkl` (``{name: {root_trans_offset, root_rot (x y z w),
dof (MuJoCo order), fps, smpl_joints?, pose_aa?}}``). All-zero ``smpl_joints`` are the
placeholders such libraries carry for robot-only clips: no ``smpl_joint.csv`` is written for
them.
"""

from __future__ import annotations

import os
from collections.abc import (
    Callable,
)
from typing import Any

from motionref.formats import phc_pkl
from motionref.formats.base import PICKLE, Evidence, Probe
from motionref.formats.common import ImportOptions, ImportResult

NAME = "motion-lib"
EXTENSIONS = phc_pkl.EXTENSIONS
DESCRIPTION = "SONIC/PHC motion_lib pickle (PHC layout); all-zero smpl_joints are placeholders"
matches = phc_pkl.matches
write = phc_pkl.write


def read(path: str | os.PathLike[str], options: ImportOptions, name: str | None = None,
         data: Any = None, *, rename_unsafe: bool = False,
         want: Callable[[str], bool] | None = None) -> ImportResult:
    """Read every motion of a motion_lib pickle (see `motionref.formats.phc_pkl.read`)."""
    return phc_pkl.read(path, options, name, data, format_name=NAME, rename_unsafe=rename_unsafe,
                        want=want)


class MotionLibPickle(phc_pkl.PhcPickle):
    source = 'SONIC motion_lib (the PHC layout)'
    name = NAME
    description = DESCRIPTION

    def sniff(self, probe: Probe) -> Evidence | None:
        if not probe.content:
            return probe.pending(PICKLE, "pickle: its content decides")
        if phc_pkl.matches(probe.pickle()):
            return Evidence(NAME, "pickle of motions with root_trans_offset, root_rot, dof (PHC / motion_lib "
                                  "layout)", probe.pickle())
        return None

    def peek(self, head: bytes) -> bool:
        return b"root_trans_offset" in head


FORMAT = MotionLibPickle()
