"""The stack's ZMQ ``pose`` stream, subscriber side: decode, merge into a streamed motion, play.

What ``motionref deploy --input zmq://HOST:PORT`` (and ``play --input``) do with the stream that
``motionref stream`` (`motionref.runtime.pose_stream`) or the PICO teleoperation server publishes
(``OBSERVATIONS_EXTRA.md`` section 4):

- `PoseSubscriber`: a SUB socket connected to the address, topic prefix ``pose``, receive
  high-water mark 3 and a bound on the message size, read by a background thread that keeps
  only the newest message (as the stack's subscriber thread does); `PoseSubscriber.newest`
  never waits longer than the timeout it is given.
- `decode_pose_message`: one single-part message, the topic bytes, a 1280-byte NUL-padded JSON
  header ``{"v", "endian", "count", "fields": [{"name", "dtype", "shape"}]}``, then each field's
  raw C-order array in field order (``f32``/``f64``/``i32``/``i64``; little endian unless
  ``endian`` is ``"be"``, where SMPL fields are still read as little endian, as the stack does).
  Anything else (a short message, a header that is not JSON, an unknown dtype, sizes that do not
  add up, missing fields of the protocol) raises `PoseMessageError`.
- `StreamMerger`: the stack's sliding window (``streamed_motion_merger.hpp``). With ``g`` the
  global index of the frame 5 frames behind the playback frame
  (``g = window_start + step * max(0, frame - 5)``), a chunk **resets** the window (window = the
  chunk, frame 0, play, re-initialise the heading) when it is the first, when it starts at or
  before the window start, ends at or before the window end, leaves a hole
  (``start > end + step``) or would need more than 205 frames bridged; otherwise the new window
  starts at ``min(g, chunk start)``, holds the old frames up to the chunk, then the chunk, and
  the playback frame moves back by the window shift (clamped to ``[0, T-1]``). A chunk whose
  frame step differs from the stream's, whose indexes are not uniform or that changes the stride
  phase is dropped (counted in ``rejected``).
- `StreamPlayer`: the `Player` of a streamed motion: it never completes (when the advanced
  frame reaches ``T - W``, W the widest window the tick's observations read, it steps back
  one), keys T/R/N/P/I do nothing (the stack skips them in ZMQ mode), Q/E turn the heading by
  0.1 rad.

Optional fields: ``heading_increment`` is added to the heading offset when its message arrives;
``vr_position`` (with ``vr_orientation``, else the stack's default orientations) in a merged
message becomes the VR 3-point input (`StreamedMotion.vr`) that the ``vr_3point_*`` targets read
from then on instead of the motion's bodies; a ``vr_compliance`` field is ignored, as the stack
ignores it.

The streamed motion is a `Motion` named ``streamed`` with body indexes ``[0]``, the chunk's
``joint_pos`` / ``joint_vel`` / ``body_quat`` / ``smpl_joint`` / ``smpl_pose`` and zero root
positions (the stack keeps no root position for a streamed motion). Each merged message is a new
motion whose encoder mode is 0 (protocol 1) or 2 (protocols 2 and 3).

pyzmq is imported by `PoseSubscriber`, not with the module.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from motionref.errors import InputError, UsageError
from motionref.motion import Motion
from motionref.runtime.observations import VR3_DEFAULT_ORIENTATION
from motionref.runtime.player import Player
from motionref.runtime.pose_stream import HEADER_SIZE, POSE_TOPIC, WIRE_DTYPES

HISTORY_FRAMES = 5
"""Frames the window keeps behind the playback frame."""

MAX_GAP_FRAMES = 200
"""With `HISTORY_FRAMES`: more than 205 frames to bridge resets the window."""

MAX_CHUNK_FRAMES = 512
"""Frames one message may carry."""

MAX_WINDOW_FRAMES = 15000
"""The stack's capacity of a streamed motion (frames)."""

MAX_MESSAGE_BYTES = 16 * 1024 * 1024
"""Largest message accepted (bytes); larger ones are refused by the socket or the decoder."""

STREAM_HEADING_STEP = 0.1
"""Q / E in ZMQ mode turn the heading by this much (rad)."""

RECEIVE_HWM = 3
"""The stack's receive high-water mark (messages)."""

STREAMED_NAME = "streamed"

_SMPL_FIELDS = ("smpl_joints", "smpl_pose")
_FIELD_ALIASES = {"body_quat_w": "body_quat", "last_smpl_global_frames": "frame_index"}


class PoseMessageError(InputError):
    """A message on the pose topic that is not a valid packed pose message."""


class StreamProtocolError(InputError):
    """The stream changed its protocol version mid-session (the stack leaves ZMQ mode)."""


# ---- decoding ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class PoseChunk:
    """One decoded message.

    Attributes:
        protocol: the header's ``v`` (1, 2 or 3).
        frame_index: (N,) int64 global frame indexes.
        body_quat: (N, B, 4) quaternions (w, x, y, z), group 0 the root.
        joint_pos, joint_vel: (N, J) (protocols 1 and 3), else None.
        smpl_joints: (N, 24, 3), smpl_pose: (N, 21, 3) (protocols 2 and 3), else None.
        vr_position: the optional ``vr_position`` (9: left wrist, right wrist, head xyz; it turns
            the VR 3-point input on), None when absent or not 9 values.
        vr_orientation: the optional ``vr_orientation`` (12: three w x y z quaternions), None
            when absent or not 12 values (the stack's defaults are used then).
        heading_increment: the optional ``heading_increment`` (rad, added to the heading offset
            when the message arrives), 0 when absent.
    """

    protocol: int
    frame_index: np.ndarray
    body_quat: np.ndarray
    joint_pos: np.ndarray | None = None
    joint_vel: np.ndarray | None = None
    smpl_joints: np.ndarray | None = None
    smpl_pose: np.ndarray | None = None
    vr_position: np.ndarray | None = None
    vr_orientation: np.ndarray | None = None
    heading_increment: float = 0.0

    @property
    def frames(self) -> int:
        return int(self.frame_index.shape[0])


def _header(data: bytes, topic: bytes) -> dict:
    if len(data) > MAX_MESSAGE_BYTES:
        raise PoseMessageError(f"pose message of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}")
    if not data.startswith(topic):
        raise PoseMessageError(f"message does not start with the topic {topic!r}")
    raw = data[len(topic):len(topic) + HEADER_SIZE]
    if len(raw) < HEADER_SIZE:
        raise PoseMessageError(f"pose message of {len(data)} bytes is shorter than its {HEADER_SIZE}-byte header")
    text = raw.split(b"\x00", 1)[0]
    try:
        header = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise PoseMessageError("the pose message header is not JSON") from None
    if not isinstance(header, dict) or not isinstance(header.get("fields"), list):
        raise PoseMessageError("the pose message header has no 'fields' list")
    return header


def _field_specs(header: dict) -> list[tuple[str, np.dtype, tuple[int, ...]]]:
    endian = header.get("endian", "le")
    if endian not in ("le", "be"):
        raise PoseMessageError(f"pose message endian must be 'le' or 'be', got {endian!r}")
    specs = []
    for spec in header["fields"]:
        if not isinstance(spec, dict):
            raise PoseMessageError("a pose message field is not an object")
        name, dtype, shape = spec.get("name"), spec.get("dtype"), spec.get("shape")
        if not isinstance(name, str) or dtype not in WIRE_DTYPES:
            raise PoseMessageError(f"pose message field {name!r}: dtype must be f32, f64, i32 or i64, got {dtype!r}")
        if not isinstance(shape, list) or len(shape) > 4 or not all(
                isinstance(d, int) and not isinstance(d, bool) and 0 <= d <= MAX_MESSAGE_BYTES for d in shape):
            raise PoseMessageError(f"pose message field {name!r}: bad shape {shape!r}")
        order = "<" if endian == "le" or name in _SMPL_FIELDS else ">"
        specs.append((name, np.dtype(order + WIRE_DTYPES[dtype]), tuple(shape)))
    return specs


def decode_pose_message(data: bytes, topic: bytes = POSE_TOPIC) -> PoseChunk:
    """The `PoseChunk` of one packed message; raises `PoseMessageError` when it is malformed."""
    header = _header(data, topic)
    version = header.get("v")
    if version not in (1, 2, 3):
        raise PoseMessageError(f"pose message version must be 1, 2 or 3, got {version!r}")
    offset = len(topic) + HEADER_SIZE
    fields: dict[str, np.ndarray] = {}
    for name, dtype, shape in _field_specs(header):
        count = math.prod(shape)
        size = count * dtype.itemsize
        if offset + size > len(data):
            raise PoseMessageError(f"pose message field {name!r} runs past the end of the message")
        arr = np.frombuffer(data, dtype=dtype, count=count, offset=offset).reshape(shape)
        fields[_FIELD_ALIASES.get(name, name)] = arr.astype(np.float64 if dtype.kind == "f" else np.int64)
        offset += size
    if offset != len(data):
        raise PoseMessageError(f"pose message has {len(data) - offset} bytes after its fields")
    return _chunk(int(version), fields)


def _chunk(version: int, fields: dict[str, np.ndarray]) -> PoseChunk:
    index = fields.get("frame_index")
    quat = fields.get("body_quat")
    if index is None or quat is None:
        raise PoseMessageError("pose message lacks frame_index or body_quat")
    index = index.reshape(-1)
    n = index.shape[0]
    if not 1 <= n <= MAX_CHUNK_FRAMES:
        raise PoseMessageError(f"pose message carries {n} frames (1..{MAX_CHUNK_FRAMES})")
    if quat.ndim == 2:
        quat = quat[:, None, :]
    if quat.ndim != 3 or quat.shape[0] != n or quat.shape[2] != 4 or not 1 <= quat.shape[1] <= 256:
        raise PoseMessageError(f"body_quat must be [N, 4] or [N, B, 4] with N = {n}, got {list(quat.shape)}")
    need = {1: ("joint_pos", "joint_vel"), 2: _SMPL_FIELDS, 3: ("joint_pos", "joint_vel", *_SMPL_FIELDS)}[version]
    missing = [f for f in need if f not in fields]
    if missing:
        raise PoseMessageError(f"protocol {version} pose message lacks {', '.join(missing)}")
    arrays: dict[str, np.ndarray | None] = {}
    for name in ("joint_pos", "joint_vel"):
        value = fields.get(name)
        if value is not None and (value.ndim != 2 or value.shape[0] != n or value.shape[1] > 256):
            raise PoseMessageError(f"{name} must be [N, J] with N = {n}, got {list(value.shape)}")
        arrays[name] = value
    for name, count in (("smpl_joints", 24), ("smpl_pose", 21)):
        value = fields.get(name)
        if value is not None and value.shape != (n, count, 3):
            raise PoseMessageError(f"{name} must be [{n}, {count}, 3], got {list(value.shape)}")
        arrays[name] = value
    jp, jv = arrays["joint_pos"], arrays["joint_vel"]
    if (jp is None) != (jv is None) or (jp is not None and jv is not None and jp.shape != jv.shape):
        raise PoseMessageError("joint_pos and joint_vel must come together with the same shape")
    vr_pos, vr_orn = fields.get("vr_position"), fields.get("vr_orientation")
    increment = fields.get("heading_increment")
    return PoseChunk(
        version, index.astype(np.int64), quat, jp, jv, arrays["smpl_joints"], arrays["smpl_pose"],
        vr_position=None if vr_pos is None or vr_pos.size != 9 else vr_pos.reshape(9).astype(np.float64),
        vr_orientation=None if vr_orn is None or vr_orn.size != 12 else vr_orn.reshape(12).astype(np.float64),
        heading_increment=float(increment.reshape(-1)[0]) if increment is not None and increment.size else 0.0,
    )


# ---- merging -----------------------------------------------------------------------------------
_ARRAYS = (("joint_pos", "joint_pos"), ("joint_vel", "joint_vel"), ("body_quat", "body_quat"),
           ("smpl_joints", "smpl_joint"), ("smpl_pose", "smpl_pose"))


@dataclass(frozen=True)
class MergeResult:
    """What one merged chunk did.

    Attributes:
        motion: the new streamed motion (the window).
        window_start: global index of its frame 0.
        frame_offset_adjustment: frames to subtract from the playback frame (0 on a reset).
        reset: the window was reset (playback restarts at frame 0 with a new heading).
        encoder_mode: the mode the new motion starts in (0 for protocol 1, 2 for 2 and 3).
    """

    motion: Motion
    window_start: int
    frame_offset_adjustment: int
    reset: bool
    encoder_mode: int


class StreamMerger:
    """The stack's sliding-window merger of streamed chunks (see the module doc)."""

    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] | None = None
        self.window_start = 0
        self.step: int | None = None
        self.protocol: int | None = None
        self.rejected = 0
        self.last_rejection = ""
        self.resets = 0

    @property
    def frames(self) -> int:
        return 0 if self.arrays is None else int(self.arrays["body_quat"].shape[0])

    def _reject(self, why: str) -> None:
        self.rejected += 1
        self.last_rejection = why

    def merge(self, chunk: PoseChunk, frame: int) -> MergeResult | None:
        """Merge ``chunk`` with the playback at ``frame``; None when the chunk is dropped.

        Raises `StreamProtocolError` when the protocol differs from the stream's first message.
        """
        if self.protocol is not None and chunk.protocol != self.protocol:
            raise StreamProtocolError(
                f"the pose stream changed its protocol from {self.protocol} to {chunk.protocol} "
                "mid-session (the stack leaves ZMQ mode)")
        idx = chunk.frame_index
        steps = np.diff(idx)
        if np.any(idx < 0) or np.any(steps <= 0) or np.any(steps > 1000) or (steps.size and np.any(steps != steps[0])):
            self._reject("frame indexes are not uniform and increasing")
            return None
        step = int(steps[0]) if steps.size else 1
        if self.step is not None and step != self.step:
            self._reject(f"frame step changed from {self.step} to {step}")
            return None
        start, end = int(idx[0]), int(idx[-1])
        if self.arrays is not None and self.step is not None and (start - self.window_start) % step:
            self._reject("incoming frames changed stride phase")
            return None
        new_start, dst, reset = self._window(start, end, step, frame)
        if dst + chunk.frames > MAX_WINDOW_FRAMES:
            self._reject("merged window exceeds capacity")
            return None
        merged: dict[str, np.ndarray] = {}
        for src, _ in _ARRAYS:
            value = getattr(chunk, src)
            if value is None:
                continue
            out = np.zeros((dst + chunk.frames, *value.shape[1:]))
            old = None if self.arrays is None else self.arrays.get(src)
            if dst > 0 and old is not None:
                first = (new_start - self.window_start) // step  # old row of new frame 0
                width = tuple(slice(0, min(a, b)) for a, b in zip(value.shape[1:], old.shape[1:], strict=True))
                out[(slice(0, dst), *width)] = old[(slice(first, first + dst), *width)]
            out[dst:] = value
            merged[src] = out
        adjustment = 0 if reset else (new_start - self.window_start) // step
        self.arrays, self.window_start, self.step, self.protocol = merged, new_start, step, chunk.protocol
        self.resets += int(reset)
        return MergeResult(self._motion(), new_start, adjustment, reset, 0 if chunk.protocol == 1 else 2)

    def _window(self, start: int, end: int, step: int, frame: int) -> tuple[int, int, bool]:
        """(new window start, row of the chunk's first frame, reset)."""
        if self.arrays is None or self.frames == 0:
            return start, 0, True
        window_end = self.window_start + step * (self.frames - 1)
        if start <= self.window_start or end <= window_end:
            return start, 0, True
        playback = self.window_start + step * max(0, frame - HISTORY_FRAMES)
        new_start = min(playback, start)
        dst = (start - new_start) // step
        if dst > MAX_GAP_FRAMES + HISTORY_FRAMES or start > window_end + step:
            return start, 0, True
        return new_start, dst, False

    def _motion(self) -> Motion:
        assert self.arrays is not None
        a = self.arrays
        t = a["body_quat"].shape[0]
        return Motion(
            STREAMED_NAME,
            joint_pos=a.get("joint_pos"),
            joint_vel=a.get("joint_vel"),
            body_pos=np.zeros((t, 1, 3)),
            body_quat=a["body_quat"],
            smpl_joint=a.get("smpl_joints"),
            smpl_pose=a.get("smpl_pose"),
            body_indexes=[0],
        )


# ---- playing ---------------------------------------------------------------------------------
class StreamPlayer(Player):
    """The `Player` of the streamed motion (motion index 0), fed by `apply`.

    ``window`` is W, the widest window (``(N-1)K+1`` frames) the last tick's joint, root-z and
    SMPL terms read; the advance steps back one frame when it reaches ``T - W``.
    """

    def __init__(self, first: Motion, *, warn_unknown_keys: bool = True) -> None:
        super().__init__([first], warn_unknown_keys=warn_unknown_keys)
        self.window = 0
        self._pending = False

    def apply(self, result: MergeResult) -> None:
        """Play the merged window: frame 0 and a new heading on a reset, else the frame moved
        back by the window shift (clamped); playing either way."""
        self.motions[0] = result.motion
        self._root_quats[0] = result.motion.root_quat
        if result.reset:
            self.frame = 0
            self.reinit_heading = True
        else:
            self.frame = min(max(self.frame - result.frame_offset_adjustment, 0), result.motion.frames - 1)
        self.playing = True

    def _press_one(self, ch: str) -> bool:
        k = ch.upper()
        if k == "Q":
            self.delta_heading += STREAM_HEADING_STEP
        elif k == "E":
            self.delta_heading -= STREAM_HEADING_STEP
        elif k in "TRNPI":
            pass  # the stack skips the keyboard motion controls in ZMQ mode
        else:
            return super()._press_one(ch)
        return True

    def _advance(self) -> bool:
        self._pending = True  # the advance needs W, known once the tick's terms are computed
        return False

    def advance(self, window: int) -> None:
        """The tick's advance, after its observations (W = ``window``): if playing,
        ``frame += 1``, and back one when it reaches ``T - W`` (a streamed motion never
        completes). Call once after every `tick`."""
        if not self._pending:
            return
        self._pending = False
        self.window = window
        if self.playing:
            self.frame += 1
            if self.frame >= self.num_frames - window:
                self.frame -= 1


# ---- the socket --------------------------------------------------------------------------------
def zmq_endpoint(address: str) -> str:
    """``zmq://HOST:PORT`` -> ``tcp://HOST:PORT``; ``tcp://`` / ``ipc://`` / ``inproc://`` as given.

    Raises `UsageError` for anything else.
    """
    text = address.strip()
    if text.startswith("zmq://"):
        rest = text[len("zmq://"):]
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise UsageError(f"--input {address}: expected zmq://HOST:PORT")
        return f"tcp://{host}:{port}"
    if text.startswith(("tcp://", "ipc://", "inproc://")):
        return text
    raise UsageError(f"--input {address}: expected zmq://HOST:PORT (or tcp://, ipc://)")


class PoseSubscriber:
    """A SUB socket on the pose topic (receive high-water mark 3, messages above
    `MAX_MESSAGE_BYTES` dropped by ZMQ), read by a background thread that keeps only the newest
    message, as the stack's subscriber thread does (so a loop that is busy, e.g. during the ramp,
    never plays a backlog later). Use as a context manager or call `close`."""

    def __init__(self, address: str, topic: bytes = POSE_TOPIC) -> None:
        import zmq  # pyzmq loads only when a stream is read

        self.endpoint = zmq_endpoint(address)
        self.topic = topic
        socket = zmq.Context.instance().socket(zmq.SUB)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.RCVHWM, RECEIVE_HWM)
        socket.setsockopt(zmq.MAXMSGSIZE, MAX_MESSAGE_BYTES)
        socket.setsockopt(zmq.SUBSCRIBE, topic)
        try:
            socket.connect(self.endpoint)
        except zmq.ZMQError as exc:
            socket.close()
            raise UsageError(f"--input {address}: {exc}") from None
        self.received = 0
        self._latest: bytes | None = None
        self._ready = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(socket, zmq.POLLIN), name="pose-subscriber",
                                        daemon=True)
        self._thread.start()

    def _run(self, socket: object, pollin: int) -> None:
        try:
            while not self._stop.is_set():
                if socket.poll(100, pollin):  # type: ignore[attr-defined]
                    data = socket.recv(copy=True)  # type: ignore[attr-defined]
                    with self._ready:
                        self._latest = data
                        self.received += 1
                        self._ready.notify_all()
        finally:
            socket.close()  # type: ignore[attr-defined]

    def newest(self, timeout_ms: int = 0) -> bytes | None:
        """The newest message received since the last call (older ones are skipped), waiting at
        most ``timeout_ms`` for one; None if none came."""
        with self._ready:
            if self._latest is None and timeout_ms > 0:
                self._ready.wait(timeout_ms / 1000)
            data, self._latest = self._latest, None
        return data

    receive = newest

    def close(self) -> None:
        """Stop the reading thread (within 100 ms) and close the socket."""
        self._stop.set()
        self._thread.join()

    def __enter__(self) -> PoseSubscriber:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class StreamedMotion:
    """The subscriber, the merger and the streamed motion's player, tick by tick.

    Args:
        subscriber: where messages come from (anything with ``newest(timeout_ms)``).
        topic: the topic prefix of the messages.
    """

    def __init__(self, subscriber: PoseSubscriber, topic: bytes = POSE_TOPIC) -> None:
        self.subscriber = subscriber
        self.topic = topic
        self.merger = StreamMerger()
        self.player: StreamPlayer | None = None
        self.malformed = 0
        self.last_error = ""
        self.merged = 0
        self._held: bytes | None = None
        self.vr: tuple[np.ndarray, np.ndarray] | None = None
        """The VR 3-point input (9 positions, 12 orientation values) once a merged message
        carried ``vr_position``; None before (the VR terms then come from the motion)."""

    def wait_first(self, timeout_s: float, stop: Callable[[], bool] = lambda: False) -> MergeResult:
        """Block (polling every 100 ms) until a message merges; `InputError` after ``timeout_s``."""
        waited = 0.0
        while waited < timeout_s and not stop():
            result = self.update(100)
            if result is not None:
                return result
            waited += 0.1
        why = f" (last message refused: {self.last_error})" if self.last_error else ""
        raise InputError(f"no pose message merged from {self.subscriber.endpoint} within {timeout_s:g} s{why}")

    def update(self, timeout_ms: int = 0) -> MergeResult | None:
        """Merge the newest waiting message (None when there is none or it was dropped)."""
        data = self.subscriber.newest(timeout_ms)
        if data is None:
            data = self._held
        self._held = None
        if data is None:
            return None
        return self.feed(data)

    def hold(self) -> None:
        """Read what is waiting and keep only the newest message for the next `update` (while
        nothing plays, e.g. the ramp before control, so that no backlog builds up: the stack's
        subscriber thread reads all the time)."""
        data = self.subscriber.newest(0)
        if data is not None:
            self._held = data

    def feed(self, data: bytes) -> MergeResult | None:
        """Decode and merge one message into the playback (malformed ones are counted)."""
        try:
            chunk = decode_pose_message(data, self.topic)
        except PoseMessageError as exc:
            self.malformed += 1
            self.last_error = str(exc)
            return None
        if self.player is not None and chunk.heading_increment:
            self.player.delta_heading += chunk.heading_increment  # on arrival, merged or not
        frame = 0 if self.player is None else self.player.frame
        result = self.merger.merge(chunk, frame)
        if result is None:
            self.last_error = self.merger.last_rejection
            return None
        self.merged += 1
        if self.player is None:
            self.player = StreamPlayer(result.motion)
        self.player.apply(result)
        if chunk.vr_position is not None:
            orientation = chunk.vr_orientation if chunk.vr_orientation is not None else np.array(VR3_DEFAULT_ORIENTATION)
            self.vr = (chunk.vr_position, orientation)
        return result
