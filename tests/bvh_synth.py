"""Synthetic BVH clips made from real ones, for tests: other naming families, units, up axis,
frame rates, Euler orders and channel layouts, and broken files.

Independent of the retargeter: rotations go through SciPy (``Rotation.from_euler`` with the
upper-case, intrinsic axis order a BVH ``CHANNELS`` line lists), not through
`motionref.retarget.bvh`'s own matrices. Every function takes and returns a `BvhClip`.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from motionref.retarget.bvh import POSITION_CHANNELS, ROTATION_CHANNELS, BvhClip, BvhJoint

# ---- joint names of the families, from a LAFAN1 or Bandai clip ---------------------------------
LAFAN_TO_BANDAI_ROLES = {
    "LeftUpLeg": "UpperLeg_L", "LeftLeg": "LowerLeg_L", "LeftFoot": "Foot_L", "LeftToe": "Toes_L",
    "LeftShoulder": "Shoulder_L", "LeftArm": "UpperArm_L", "LeftForeArm": "LowerArm_L", "LeftHand": "Hand_L",
}  # fmt: skip

BANDAI_TO_XSENS = {
    "joint_Root": "Reference", "Hips": "Hips", "Spine": "Chest", "Chest": "Chest2", "Neck": "Neck",
    "Head": "Head",
    **{f"{b}_{s}": f"{side}{x}" for s, side in (("L", "Left"), ("R", "Right")) for b, x in (
        ("Shoulder", "Collar"), ("UpperArm", "Shoulder"), ("LowerArm", "Elbow"), ("Hand", "Wrist"),
        ("UpperLeg", "Hip"), ("LowerLeg", "Knee"), ("Foot", "Ankle"), ("Toes", "Toe"))},
}  # fmt: skip
"""Bandai names -> Xsens / 3ds Max names (its ``LeftShoulder`` is the upper arm)."""

BANDAI_TO_LAFAN = {
    "joint_Root": "Root", "Hips": "Hips", "Spine": "Spine", "Chest": "Spine1", "Neck": "Neck", "Head": "Head",
    **{f"{b}_{s}": f"{side}{x}" for s, side in (("L", "Left"), ("R", "Right")) for b, x in (
        ("Shoulder", "Shoulder"), ("UpperArm", "Arm"), ("LowerArm", "ForeArm"), ("Hand", "Hand"),
        ("UpperLeg", "UpLeg"), ("LowerLeg", "Leg"), ("Foot", "Foot"), ("Toes", "Toe"))},
}  # fmt: skip


def rename(clip: BvhClip, names: dict[str, str], prefix: str = "", toe: str | None = None) -> BvhClip:
    """Joints renamed by ``names`` (others kept), with a namespace ``prefix`` (``mixamorig:``), and
    the toe joints renamed ``Left{toe}`` / ``Right{toe}`` when ``toe`` is given (``ToeBase``)."""
    joints = []
    for joint in clip.joints:
        name = names.get(joint.name, joint.name)
        if toe is not None and name in ("LeftToe", "RightToe"):
            name = name[:-3] + toe
        joints.append(dataclasses.replace(joint, name=prefix + name))
    return dataclasses.replace(clip, joints=tuple(joints))


# ---- units, up axis ------------------------------------------------------------------------------
def _position_columns(clip: BvhClip) -> list[int]:
    return [int(clip.channel_start[i]) + k for i, j in enumerate(clip.joints)
            for k, c in enumerate(j.channels) if c in POSITION_CHANNELS]


def scale_units(clip: BvhClip, factor: float) -> BvhClip:
    """Every length (offsets, end sites, position channels) times ``factor`` (cm -> inch: 1/2.54)."""
    values = clip.values.copy()
    cols = _position_columns(clip)
    values[:, cols] *= factor
    joints = tuple(dataclasses.replace(j, offset=j.offset * factor,
                                       end_site=None if j.end_site is None else j.end_site * factor)
                   for j in clip.joints)
    return dataclasses.replace(clip, joints=joints, values=values)


def _euler(joint: BvhJoint) -> str:
    return "".join(c[0] for c in joint.channels if c in ROTATION_CHANNELS)


def _rotation_columns(clip: BvhClip, index: int) -> list[int]:
    joint = clip.joints[index]
    start = int(clip.channel_start[index])
    return [start + k for k, c in enumerate(joint.channels) if c in ROTATION_CHANNELS]


def _position_triplet(clip: BvhClip, index: int) -> list[int] | None:
    joint = clip.joints[index]
    start = int(clip.channel_start[index])
    cols = {c: start + k for k, c in enumerate(joint.channels) if c in POSITION_CHANNELS}
    return [cols[c] for c in POSITION_CHANNELS] if len(cols) == 3 else None


def rotate_world(clip: BvhClip, rotation: Rotation) -> BvhClip:
    """The whole clip turned by ``rotation`` about the origin (Y-up -> Z-up: +90 deg about X): each
    root's position and orientation are pre-multiplied; everything below is relative to them."""
    values = clip.values.copy()
    joints = list(clip.joints)
    for index, joint in enumerate(clip.joints):
        if joint.parent >= 0:
            continue
        order = _euler(joint)
        cols = _rotation_columns(clip, index)
        local = Rotation.from_euler(order, values[:, cols], degrees=True)
        with warnings.catch_warnings():  # gimbal lock: the angles still compose to the rotation
            warnings.simplefilter("ignore")
            values[:, cols] = (rotation * local).as_euler(order, degrees=True)
        triplet = _position_triplet(clip, index)
        if triplet is not None:
            values[:, triplet] = rotation.apply(values[:, triplet])
        joints[index] = dataclasses.replace(joint, offset=rotation.apply(joint.offset))
    return dataclasses.replace(clip, joints=tuple(joints), values=values)


# ---- time, Euler orders, channels ------------------------------------------------------------------
def resample(clip: BvhClip, fps: float) -> BvhClip:
    """The clip at ``fps``: positions interpolated linearly, every rotation by slerp."""
    times = np.arange(clip.frames) * clip.frame_time
    new = np.arange(0.0, times[-1] + 1e-9, 1.0 / fps)
    values = np.empty((len(new), clip.values.shape[1]))
    for col in _position_columns(clip):
        values[:, col] = np.interp(new, times, clip.values[:, col])
    for index, joint in enumerate(clip.joints):
        cols = _rotation_columns(clip, index)
        if not cols:
            continue
        order = _euler(joint)
        slerp = Slerp(times, Rotation.from_euler(order, clip.values[:, cols], degrees=True))
        values[:, cols] = slerp(new).as_euler(order, degrees=True)
    return dataclasses.replace(clip, values=values, frame_time=1.0 / fps)


def reorder_rotations(clip: BvhClip, order: str) -> BvhClip:
    """Every joint's rotation channels re-expressed in the Euler ``order`` (``"YXZ"``)."""
    joints, blocks = [], []
    for index, joint in enumerate(clip.joints):
        start = int(clip.channel_start[index])
        own = clip.values[:, start:start + len(joint.channels)]
        positions = [(c, own[:, k]) for k, c in enumerate(joint.channels) if c in POSITION_CHANNELS]
        cols = [k for k, c in enumerate(joint.channels) if c in ROTATION_CHANNELS]
        channels = [c for c, _ in positions]
        block = [v for _, v in positions]
        if cols:
            angles = Rotation.from_euler(_euler(joint), own[:, cols], degrees=True).as_euler(order, degrees=True)
            channels += [f"{a}rotation" for a in order]
            block += list(angles.T)
        joints.append(dataclasses.replace(joint, channels=tuple(channels)))
        blocks.append(np.stack(block, axis=1) if block else np.zeros((clip.frames, 0)))
    return _rebuild(clip, joints, blocks)


def six_channels_everywhere(clip: BvhClip) -> BvhClip:
    """Position channels (holding the OFFSET) added to every joint that lacks them (Bandai style)."""
    joints, blocks = [], []
    for index, joint in enumerate(clip.joints):
        start = int(clip.channel_start[index])
        own = clip.values[:, start:start + len(joint.channels)]
        if any(c in POSITION_CHANNELS for c in joint.channels):
            joints.append(joint)
            blocks.append(own)
            continue
        joints.append(dataclasses.replace(joint, channels=POSITION_CHANNELS + joint.channels))
        blocks.append(np.concatenate([np.tile(joint.offset, (clip.frames, 1)), own], axis=1))
    return _rebuild(clip, joints, blocks)


def three_channels_below_root(clip: BvhClip) -> BvhClip:
    """Position channels removed from every joint whose channels hold a constant offset (Bandai
    repeats the OFFSET there), their values moved into the OFFSET; the joint that carries the
    trajectory keeps them."""
    joints, blocks = [], []
    for index, joint in enumerate(clip.joints):
        start = int(clip.channel_start[index])
        own = clip.values[:, start:start + len(joint.channels)]
        moving = [k for k, c in enumerate(joint.channels) if c in POSITION_CHANNELS and np.ptp(own[:, k]) > 1e-6]
        if moving or not any(c in POSITION_CHANNELS for c in joint.channels):
            joints.append(joint)
            blocks.append(own)
            continue
        offset = joint.offset.copy()
        keep = []
        for k, c in enumerate(joint.channels):
            if c in POSITION_CHANNELS:
                offset[POSITION_CHANNELS.index(c)] = own[0, k]
            else:
                keep.append(k)
        joints.append(dataclasses.replace(joint, offset=offset, channels=tuple(joint.channels[k] for k in keep)))
        blocks.append(own[:, keep])
    return _rebuild(clip, joints, blocks)


def _rebuild(clip: BvhClip, joints: list[BvhJoint], blocks: list[np.ndarray]) -> BvhClip:
    counts = [len(j.channels) for j in joints]
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
    return dataclasses.replace(clip, joints=tuple(joints), values=np.concatenate(blocks, axis=1),
                               channel_start=starts)


def crop(clip: BvhClip, start: int, stop: int) -> BvhClip:
    return dataclasses.replace(clip, values=clip.values[start:stop].copy())


def faster(clip: BvhClip, factor: float) -> BvhClip:
    """The same frames played ``factor`` times faster (the frame time divided by it)."""
    return dataclasses.replace(clip, frame_time=clip.frame_time / factor)
