"""Retarget human motion capture (BVH) to the G1: the public API of ``motionref retarget``.

    from motionref.retarget import retarget_bvh
    motion = retarget_bvh("walk.bvh")              # a 50 Hz G1 Motion, quality in motion.info

The modules: `bvh` (BVH files: parsing, FK, units, up axis, writing), `skeletons` (joint naming
families and mapping files), `human` (the performer as key points), `targets` (scale, bone
directions, stance feet: the IK targets), `ik` (the mink IK and grounding: `retarget_human`),
`quality` (the quality figures) and `pipeline` (files and folders of BVH files to validated motion
folders and datasets; what this package exports).
"""

from motionref.retarget.pipeline import (
    ClipRow,
    RetargetedClip,
    RetargetOptions,
    RetargetQuality,
    find_bvh_files,
    read_human,
    retarget_bvh,
    retarget_clip,
    retarget_dataset,
    retarget_one,
    retarget_performer,
    retarget_to_folder,
    save_clip,
    save_validated,
)

__all__ = [
    "ClipRow",
    "RetargetOptions",
    "RetargetQuality",
    "RetargetedClip",
    "find_bvh_files",
    "read_human",
    "retarget_bvh",
    "retarget_clip",
    "retarget_dataset",
    "retarget_one",
    "retarget_performer",
    "retarget_to_folder",
    "save_clip",
    "save_validated",
]
