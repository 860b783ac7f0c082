"""BVH motion capture files: parsing, units, up axis, and world joint positions by FK.

A BVH file has a ``HIERARCHY`` (joints with an ``OFFSET`` from their parent, a list of
``CHANNELS`` and optional ``End Site`` leaves) and a ``MOTION`` block (``Frames:``,
``Frame Time:`` in seconds, then one line of channel values per frame, in the order the
channels appear in the hierarchy).

Conventions, as real files use them (see ``RETARGETING_NOTES.md``):

- A joint's local rotation is the product of its rotation channels in the order listed
  (intrinsic): ``Zrotation Xrotation Yrotation`` gives ``R = Rz @ Rx @ Ry``. Angles in degrees.
- Position channels replace the ``OFFSET`` on their axis (Bandai Namco files put 6 channels on
  every joint). World pose = parent world pose @ local pose.
- Units and up axis are not stated in the file: `length_unit` decides the unit from the legs'
  size, `up_axis` decides the up axis from where the head is relative to the feet.

The reader is tolerant of layout (tabs, blank lines, any joint order or channel order, several
roots) and strict about content: a truncated file, a frame line with the wrong number of values,
a value that is not a number or NaN is a `BvhError` naming the file and line.

Why not a PyPI reader: ``bvh`` tokenizes the file but has no FK and reports no line numbers;
``bvhio`` builds a PyGLM transform object per joint and keyframe ("aims for integrity but not for
performance", its own description) and fixes a Y-up convention. Here the frames are one numpy
array and FK is vectorized over frames, which keeps parsing a minute of 120 fps mocap in
milliseconds.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from motionref.errors import SourceError
from motionref.io.folder import write_file_atomically
from motionref.io.limits import check_frames, read_bytes

ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
_AXIS_OF_CHANNEL = {name: i for i, name in enumerate(POSITION_CHANNELS)} | {
    name: i for i, name in enumerate(ROTATION_CHANNELS)
}
_CHANNEL_BY_LOWER = {c.lower(): c for c in (*POSITION_CHANNELS, *ROTATION_CHANNELS)}

LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "dm": 0.1,
                                  "CMU unit (1/0.45 inch)": 0.0254 / 0.45}
"""Metres per file unit of the units a BVH file may use. The CMU mocap database's ASF/AMC length
unit (1/0.45 inch = 56.4 mm), which its BVH conversions (cgspeed, fairmotion) keep: their legs are
about 15 units long, which read as decimetres would be an impossible 1.5 m leg."""

TYPICAL_LEG_LENGTH = 0.85
"""Typical adult hip-to-ankle length (m), thigh plus shank; the unit making the file's legs
closest to it (on a log scale) is the file's unit."""

PLAUSIBLE_LEG_LENGTH = (0.3, 1.5)
"""Hip-to-ankle lengths (m) accepted as a person (a child to a very tall adult)."""


class BvhError(SourceError):
    """A BVH file that cannot be read (the message names the file and line)."""


@dataclass(frozen=True)
class BvhJoint:
    """One joint of the hierarchy.

    Attributes:
        name: joint name as written in the file.
        parent: index of the parent joint, -1 for a root.
        offset: (3,) position in the parent's frame at rest, file units.
        channels: channel names in file order (``Xposition`` ... ``Zrotation``).
        end_site: (3,) offset of its ``End Site`` in its own frame (file units), or None.
        line: line of the ``ROOT`` / ``JOINT`` statement (1-based).
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    end_site: np.ndarray | None
    line: int

    @property
    def rotation_order(self) -> str:
        """The rotation channel axes in file order (``"ZXY"``), empty without rotation channels."""
        return "".join(c[0] for c in self.channels if c in ROTATION_CHANNELS)


@dataclass(frozen=True)
class BvhClip:
    """A parsed BVH file.

    Attributes:
        path: the file.
        joints: the joints in file order (every parent before its children).
        frame_time: seconds per frame (``Frame Time:``).
        values: (T, C) channel values, one column per channel of the hierarchy in file order
            (positions in file units, rotations in degrees).
        channel_start: (J,) first column of each joint's channels.
    """

    path: Path
    joints: tuple[BvhJoint, ...]
    frame_time: float
    values: np.ndarray
    channel_start: np.ndarray

    @property
    def frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        """Frame rate (Hz) from the frame time: the whole number it rounds from when the file
        wrote a rounded frame time (0.0333333 s -> 30 Hz, 0.008333 s -> 120 Hz), else 3 decimals."""
        rate = 1.0 / self.frame_time
        whole = round(rate)
        if whole > 0 and abs(rate - whole) < 1e-3 * whole:
            return float(whole)
        return round(rate, 3) or rate  # a very slow clip (< 0.0005 Hz) keeps its rate, not 0

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint_index(self, name: str) -> int:
        for i, joint in enumerate(self.joints):
            if joint.name == name:
                return i
        raise KeyError(name)


# ---- parsing -----------------------------------------------------------------------------------
_FRAMES = re.compile(r"^frames\s*:\s*(\d+)$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"^frame\s+time\s*:\s*(\S+)$", re.IGNORECASE)


def _floats(tokens: list[str], where: str) -> np.ndarray:
    try:
        values = np.array([float(t) for t in tokens])
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise BvhError(f"{where}: {bad!r} is not a number") from None
    if not np.all(np.isfinite(values)):
        raise BvhError(f"{where}: {' '.join(tokens)} holds NaN or infinity")
    return values


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class _Lines:
    """The file's lines with 1-based numbers, skipping blank ones."""

    def __init__(self, text: str, path: Path):
        self.lines = text.splitlines()
        self.path = path
        self.index = 0

    def next(self, expecting: str) -> tuple[int, list[str]]:
        while self.index < len(self.lines):
            self.index += 1
            tokens = self.lines[self.index - 1].split()
            if tokens:
                return self.index, tokens
        if not any(line.strip() for line in self.lines):
            raise BvhError(f"{self.path}: the file is empty: expected HIERARCHY (a BVH file)")
        raise BvhError(f"{self.path}: the file ends early (line {len(self.lines)}): expected {expecting}")


def read_bvh(path: str | os.PathLike[str]) -> BvhClip:
    """Parse a BVH file. Raises `BvhError` (a `SourceError`) naming file and line on any problem."""
    path = Path(path)
    try:
        raw = read_bytes(path)  # a regular file within the size limit (a FIFO is refused unopened)
        try:
            text = raw.decode("utf-8-sig", errors="strict")
        except UnicodeDecodeError:
            text = raw.decode("latin-1")
    except FileNotFoundError:
        raise BvhError(f"{path}: no such file") from None
    except OSError as exc:
        raise BvhError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    return parse_bvh(text, path)


def parse_bvh(text: str, path: str | os.PathLike[str] = "<bvh>") -> BvhClip:
    """Parse BVH text (see `read_bvh`); ``path`` only names the file in messages."""
    path = Path(path)
    lines = _Lines(text, path)
    number, tokens = lines.next("HIERARCHY")
    if tokens[0].upper() != "HIERARCHY":
        raise BvhError(f"{path}: line {number}: expected HIERARCHY, found {tokens[0]!r}: not a BVH file")
    joints: list[dict] = []
    stack: list[int | None] = []  # joint index per open brace (None: an End Site)
    pending: tuple[str, int, int] | None = None  # (name, parent, line) awaiting its brace
    while True:
        number, tokens = lines.next("MOTION")
        key = tokens[0].upper()
        where = f"{path}: line {number}"
        if key in ("ROOT", "JOINT"):
            if key == "JOINT" and not stack:
                raise BvhError(f"{where}: JOINT outside any ROOT")
            if key == "JOINT" and stack[-1] is None:
                raise BvhError(f"{where}: JOINT inside an End Site")
            if len(tokens) < 2:
                raise BvhError(f"{where}: {tokens[0]} without a name")
            parent = -1 if key == "ROOT" else stack[-1]
            if key == "ROOT" and stack:
                raise BvhError(f"{where}: ROOT inside another joint (a '}}' is missing)")
            pending = (" ".join(tokens[1:]), parent, number)
        elif key == "END":
            if not stack or stack[-1] is None:
                raise BvhError(f"{where}: End Site outside a joint")
            pending = ("", -2, number)
        elif key == "{":
            if pending is None:
                raise BvhError(f"{where}: '{{' without a ROOT, JOINT or End Site before it")
            name, parent, line = pending
            pending = None
            if parent == -2:
                stack.append(None)
                joints[stack[-2]]["end_site_open"] = True
            else:
                joints.append({"name": name, "parent": parent, "line": line, "offset": None,
                               "channels": None, "end_site": None})
                stack.append(len(joints) - 1)
        elif key == "}":
            if not stack:
                raise BvhError(f"{where}: '}}' without an open joint")
            closed = stack.pop()
            if closed is not None:
                joint = joints[closed]
                if joint["offset"] is None:
                    raise BvhError(f"{path}: line {joint['line']}: joint {joint['name']!r} has no OFFSET")
                if joint["channels"] is None:
                    joint["channels"] = ()
        elif key == "OFFSET":
            if not stack:
                raise BvhError(f"{where}: OFFSET outside a joint")
            if len(tokens) != 4:
                raise BvhError(f"{where}: OFFSET needs 3 numbers, found {len(tokens) - 1}")
            offset = _floats(tokens[1:], where)
            if stack[-1] is None:
                joints[stack[-2]]["end_site"] = offset
            else:
                joints[stack[-1]]["offset"] = offset
        elif key == "CHANNELS":
            if not stack or stack[-1] is None:
                raise BvhError(f"{where}: CHANNELS outside a joint")
            if len(tokens) < 2 or not tokens[1].isdigit():
                raise BvhError(f"{where}: CHANNELS needs a count, then the channel names")
            count = int(tokens[1])
            names = tokens[2:]
            if len(names) != count:
                raise BvhError(
                    f"{where}: CHANNELS says {count} channels but names {len(names)} ({' '.join(names)})"
                )
            channels = []
            for name in names:
                canonical = _CHANNEL_BY_LOWER.get(name.lower())
                if canonical is None:
                    raise BvhError(
                        f"{where}: unknown channel {name!r}; channels are "
                        f"{', '.join(POSITION_CHANNELS + ROTATION_CHANNELS)}"
                    )
                channels.append(canonical)
            if len(set(channels)) != len(channels):
                raise BvhError(f"{where}: a channel is listed twice ({' '.join(names)})")
            joints[stack[-1]]["channels"] = tuple(channels)
        elif key == "MOTION":
            if stack:
                raise BvhError(f"{where}: MOTION before the hierarchy is closed (a '}}' is missing)")
            break
        else:
            raise BvhError(f"{where}: unexpected {tokens[0]!r} in the hierarchy")
    if not joints:
        raise BvhError(f"{path}: the hierarchy has no joints")

    number, tokens = lines.next("Frames:")
    match = _FRAMES.match(" ".join(tokens))
    if match is None:
        raise BvhError(f"{path}: line {number}: expected 'Frames: N', found {' '.join(tokens)!r}")
    frames = int(match.group(1))
    number, tokens = lines.next("Frame Time:")
    match = _FRAME_TIME.match(" ".join(tokens))
    if match is None:
        raise BvhError(f"{path}: line {number}: expected 'Frame Time: SECONDS', found {' '.join(tokens)!r}")
    frame_time = float(_floats([match.group(1)], f"{path}: line {number}")[0])
    if not frame_time > 0:
        raise BvhError(f"{path}: line {number}: Frame Time must be positive, got {match.group(1)}")
    if frames == 0:
        raise BvhError(f"{path}: line {number - 1}: the file has no frames (Frames: 0)")
    # before anything is allocated: the file's own frames, and its length at 50 Hz
    check_frames(frames, f"{path}: line {number - 1}: Frames")
    check_frames(frames * frame_time * 50.0,
                 f"{path}: {frames} frames of Frame Time {frame_time:g} s ({frames * frame_time:g} s) at 50 Hz")

    counts = [len(j["channels"]) for j in joints]
    channel_start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
    width = int(sum(counts))
    values = _motion_values(lines, frames, width, joints, channel_start, path)
    built = tuple(
        BvhJoint(j["name"], j["parent"], j["offset"], j["channels"], j["end_site"], j["line"]) for j in joints
    )
    return BvhClip(path, built, frame_time, values, channel_start)


def _channel_label(column: int, joints: list[dict], channel_start: np.ndarray) -> str:
    joint = int(np.searchsorted(channel_start, column, side="right") - 1)
    while joint > 0 and not joints[joint]["channels"]:
        joint -= 1
    channel = joints[joint]["channels"][column - channel_start[joint]]
    return f"joint {joints[joint]['name']!r} {channel}"


def _motion_values(lines: _Lines, frames: int, width: int, joints: list[dict],
                   channel_start: np.ndarray, path: Path) -> np.ndarray:
    """(frames, width) values of the frame lines, with file/line errors for bad ones."""
    rest = lines.lines[lines.index:]
    numbers = [lines.index + 1 + i for i, line in enumerate(rest) if line.strip()]
    data = [rest[n - lines.index - 1] for n in numbers]
    if len(data) < frames:
        last = numbers[-1] if numbers else lines.index
        raise BvhError(
            f"{path}: truncated: the header says {frames} frames, the file has {len(data)} "
            f"(the last one on line {last})"
        )
    data = data[:frames]
    tokens = " ".join(data).split()
    if len(tokens) != frames * width:
        for index, (line, text) in enumerate(zip(numbers, data, strict=False)):
            count = len(text.split())
            if count < width and index == len(data) - 1 and len(data) == len(numbers) == frames:
                raise BvhError(
                    f"{path}: truncated: the last frame (line {line}) has {count} of its {width} values"
                )
            if count != width:
                raise BvhError(
                    f"{path}: line {line}: {count} values, expected {width} (one per channel of the "
                    "hierarchy); the file is damaged or its CHANNELS lines do not match the frames"
                )
    try:
        values = np.array(tokens, dtype=np.float64).reshape(frames, width)
    except ValueError:
        for line, text in zip(numbers, data, strict=True):
            for column, token in enumerate(text.split()):
                if not _is_float(token):
                    raise BvhError(
                        f"{path}: line {line}: value {column + 1} ({_channel_label(column, joints, channel_start)}) "
                        f"is {token!r}, not a number"
                    ) from None
        raise
    bad = ~np.isfinite(values)
    if bad.any():
        row, column = (int(v) for v in np.argwhere(bad)[0])
        raise BvhError(
            f"{path}: line {numbers[row]}: value {column + 1} ({_channel_label(column, joints, channel_start)}) "
            f"is {values[row, column]}; {int(bad.sum())} NaN/infinite value(s) in the frames"
        )
    return values


# ---- kinematics --------------------------------------------------------------------------------
def _axis_rotations(axis: int, degrees: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices about x / y / z (axis 0 / 1 / 2) by ``degrees``."""
    angle = np.radians(degrees)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def local_rotations(clip: BvhClip, joint: int) -> np.ndarray:
    """(T, 3, 3) local rotation of a joint: its rotation channels multiplied in file order."""
    spec = clip.joints[joint]
    rotation = np.broadcast_to(np.eye(3), (clip.frames, 3, 3)).copy()
    start = int(clip.channel_start[joint])
    for k, channel in enumerate(spec.channels):
        if channel in ROTATION_CHANNELS:
            rotation = rotation @ _axis_rotations(_AXIS_OF_CHANNEL[channel], clip.values[:, start + k])
    return rotation


def local_offsets(clip: BvhClip, joint: int) -> np.ndarray:
    """(T, 3) local translation of a joint: its OFFSET with position channels replacing axes."""
    spec = clip.joints[joint]
    offset = np.broadcast_to(spec.offset, (clip.frames, 3)).copy()
    start = int(clip.channel_start[joint])
    for k, channel in enumerate(spec.channels):
        if channel in POSITION_CHANNELS:
            offset[:, _AXIS_OF_CHANNEL[channel]] = clip.values[:, start + k]
    return offset


def world_poses(clip: BvhClip) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions (T, J, 3) in file units and rotations (T, J, 3, 3), file axes."""
    count = len(clip.joints)
    positions = np.empty((clip.frames, count, 3))
    rotations = np.empty((clip.frames, count, 3, 3))
    for index, joint in enumerate(clip.joints):
        rotation = local_rotations(clip, index)
        offset = local_offsets(clip, index)
        if joint.parent < 0:
            positions[:, index] = offset
            rotations[:, index] = rotation
        else:
            parent_rotation = rotations[:, joint.parent]
            positions[:, index] = positions[:, joint.parent] + np.einsum("tij,tj->ti", parent_rotation, offset)
            rotations[:, index] = parent_rotation @ rotation
    return positions, rotations


# ---- a rest-pose first frame --------------------------------------------------------------------
REST_ANGLE_DEG = 0.01
"""Every non-root rotation channel within this of 0 (deg): the frame is the skeleton's rest pose."""

REST_JUMP_FACTOR = 3.0
"""The jump from a rest first frame to frame 1 must be this many times the clip's own largest
frame-to-frame change (over frames 1 on), and at least `REST_JUMP_MIN_DEG`."""
REST_JUMP_MIN_DEG = 10.0


def _rotation_columns(clip: BvhClip, *, root: bool) -> np.ndarray:
    cols = []
    for index, joint in enumerate(clip.joints):
        if joint.parent < 0 and not root:
            continue
        start = int(clip.channel_start[index])
        cols += [start + k for k, c in enumerate(joint.channels) if c in ROTATION_CHANNELS]
    return np.asarray(cols, dtype=np.intp)


def _wrapped(degrees: np.ndarray) -> np.ndarray:
    """Angle differences (deg) in -180..180 (Euler channels wrap at +-180)."""
    return (degrees + 180.0) % 360.0 - 180.0


def rest_first_frame(clip: BvhClip) -> str | None:
    """Why frame 0 of ``clip`` is a rest pose to drop (None when it is not): CMU-style files
    (cgspeed conversions, fairmotion, deep-motion-editing) start with the skeleton's T-pose —
    every joint rotation 0 — and jump from it to the performance at frame 1, far beyond any
    frame-to-frame change of the clip itself."""
    if clip.frames < 3:
        return None
    cols = _rotation_columns(clip, root=False)
    if cols.size == 0:
        return None
    rot = clip.values[:, cols]
    if float(np.abs(rot[0]).max()) > REST_ANGLE_DEG:
        return None
    jump = float(np.abs(_wrapped(rot[1] - rot[0])).max())
    own = float(np.abs(_wrapped(np.diff(rot[1:], axis=0))).max())
    if jump < max(REST_JUMP_MIN_DEG, REST_JUMP_FACTOR * own):
        return None
    return (f"frame 0 dropped: the skeleton's rest pose (every joint rotation 0), {jump:.0f} deg from "
            f"frame 1 where the clip's own frames change at most {own:.0f} deg")


def drop_first_frame(clip: BvhClip) -> BvhClip:
    """``clip`` without its first frame."""
    return replace(clip, values=clip.values[1:])


# ---- units and up axis -------------------------------------------------------------------------
def length_unit(leg_length_file_units: float, what: str = "the BVH file") -> tuple[str, float]:
    """The file's unit from its hip-to-ankle length: ``(name, metres per unit)``.

    Picks the unit of `LENGTH_UNITS` that makes the legs closest to `TYPICAL_LEG_LENGTH` on a log
    scale; raises `BvhError` when even that is no human leg (`PLAUSIBLE_LEG_LENGTH`).
    """
    if not leg_length_file_units > 0:
        raise BvhError(f"{what}: the legs have zero length; cannot tell the unit")
    name, scale = min(
        LENGTH_UNITS.items(),
        key=lambda item: abs(math.log(leg_length_file_units * item[1] / TYPICAL_LEG_LENGTH)),
    )
    metres = leg_length_file_units * scale
    low, high = PLAUSIBLE_LEG_LENGTH
    if not low <= metres <= high:
        raise BvhError(
            f"{what}: hip-to-ankle length {leg_length_file_units:g} file units is no human leg in any "
            f"unit ({', '.join(LENGTH_UNITS)}); is the skeleton mapping right?"
        )
    return name, scale


UP_AXES: dict[str, np.ndarray] = {
    "+y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    "+z": np.eye(3),
    "-y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "-z": np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]),
    "+x": np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
    "-x": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
}
"""Rotation (3, 3) taking each possible up axis of a file onto +Z (a proper rotation, so the
skeleton's left stays left): Y-up rotates +90 deg about X."""


def up_axis(feet_to_head: np.ndarray) -> str:
    """The file's up axis (``"+y"``, ``"+z"``, ...) from (T, 3) foot-to-head vectors (file axes).

    The axis along which the head is, on average over the frames, above the feet.
    """
    mean = np.asarray(feet_to_head, dtype=np.float64).reshape(-1, 3).mean(axis=0)
    axis = int(np.argmax(np.abs(mean)))
    return ("+" if mean[axis] > 0 else "-") + "xyz"[axis]


# ---- writing -----------------------------------------------------------------------------------
def _number(value: float) -> str:
    text = f"{value:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def format_bvh(clip: BvhClip) -> str:
    """BVH text of a clip (hierarchy with tabs, one line per frame, 6 decimals): what `parse_bvh`
    reads back to the same joints and, to 1e-6, the same values."""
    children: dict[int, list[int]] = {}
    for index, joint in enumerate(clip.joints):
        children.setdefault(joint.parent, []).append(index)
    lines = ["HIERARCHY"]

    def emit(index: int, depth: int) -> None:
        joint = clip.joints[index]
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if joint.parent < 0 else 'JOINT'} {joint.name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET {' '.join(_number(v) for v in joint.offset)}")
        lines.append(f"{pad}\tCHANNELS {len(joint.channels)}{''.join(' ' + c for c in joint.channels)}")
        for child in children.get(index, []):
            emit(child, depth + 1)
        if joint.end_site is not None:
            lines.append(f"{pad}\tEnd Site")
            lines.append(f"{pad}\t{{")
            lines.append(f"{pad}\t\tOFFSET {' '.join(_number(v) for v in joint.end_site)}")
            lines.append(f"{pad}\t}}")
        lines.append(f"{pad}}}")

    for root in children.get(-1, []):
        emit(root, 0)
    lines += ["MOTION", f"Frames: {clip.frames}", f"Frame Time: {clip.frame_time:.7f}"]
    lines.extend(" ".join(_number(v) for v in row) for row in clip.values)
    return "\n".join(lines) + "\n"


def write_bvh(clip: BvhClip, path: str | os.PathLike[str]) -> Path:
    """Write a clip as a BVH file (see `format_bvh`)."""
    path = Path(path)
    write_file_atomically(path, format_bvh(clip).encode("utf-8"))
    return path
