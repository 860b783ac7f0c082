"""The stack's ZMQ ``pose`` stream (the deploy program's ``--input-type zmq``), publisher side.

Wire format (``OBSERVATIONS_EXTRA.md`` section 4): one single-part message, the topic bytes
(``b"pose"``), a 1280-byte JSON header padded with NUL bytes
``{"v": protocol, "endian": "le", "count": 1, "fields": [{"name", "dtype", "shape"}, ...]}``
(dtypes ``f32``, ``f64``, ``i32``, ``i64``), then each field's raw little-endian C-order array
in field order.

Fields per protocol: always ``frame_index`` (i64, one per frame) and ``body_quat`` [N, 4] (the
root quaternion, w x y z); protocol 1 adds ``joint_pos`` / ``joint_vel`` [N, 29]; protocol 2
``smpl_joints`` [N, 24, 3] / ``smpl_pose`` [N, 21, 3]; protocol 3 all four. Floats are sent as
f64. A message at tick i carries the last ``chunk`` frames up to frame i (fewer at the start),
as the PICO streamer sends 5-frame chunks at 50 Hz with index step 1; each motion's
``frame_index`` counts from 0.

pyzmq is imported by `PosePublisher` (the ``stream`` command), not with the package.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from motionref.errors import InputError, UsageError
from motionref.motion import Motion

HEADER_SIZE = 1280
"""Bytes of the NUL-padded JSON header."""

POSE_TOPIC = b"pose"
DEFAULT_ADDRESS = "tcp://*:5556"
PROTOCOLS = (1, 2, 3)

WIRE_DTYPES = {"f32": "f4", "f64": "f8", "i32": "i4", "i64": "i8"}
"""The header's dtype names and their numpy codes (byte order aside); decoding is
`motionref.runtime.pose_input.decode_pose_message`."""
_DTYPES = {np.dtype("<" + code): name for name, code in WIRE_DTYPES.items()}


def pack_message(fields: dict[str, np.ndarray], protocol: int, topic: bytes = POSE_TOPIC) -> bytes:
    """Topic + 1280-byte header + the arrays (converted to little endian, C order)."""
    specs = []
    payload = []
    for name, value in fields.items():
        arr = np.ascontiguousarray(value)
        arr = arr.astype(arr.dtype.newbyteorder("<"), copy=False)
        if arr.dtype not in _DTYPES:
            raise ValueError(f"{name}: dtype {arr.dtype} is not one of f32, f64, i32, i64")
        specs.append({"name": name, "dtype": _DTYPES[arr.dtype], "shape": list(arr.shape)})
        payload.append(arr.tobytes())
    header = json.dumps({"v": protocol, "endian": "le", "count": 1, "fields": specs}, separators=(",", ":")).encode()
    if len(header) > HEADER_SIZE:
        raise ValueError(f"header of {len(header)} bytes exceeds {HEADER_SIZE}")
    return topic + header.ljust(HEADER_SIZE, b"\x00") + b"".join(payload)


def check_motion(motion: Motion, protocol: int) -> None:
    """Raise `InputError` when the motion lacks what ``protocol`` sends."""
    needs = ["body_quat"]
    if protocol in (1, 3):
        needs += ["joint_pos", "joint_vel"]
    if protocol in (2, 3):
        needs += ["smpl_joint", "smpl_pose"]
    missing = [n for n in needs if getattr(motion, n) is None]
    if missing:
        raise InputError(f"motion {motion.name!r} cannot be streamed with protocol {protocol}: no "
                         + ", ".join(f"{n}.csv" for n in missing))
    if protocol in (2, 3) and (motion.smpl_joint.shape[1] != 24 or motion.smpl_pose.shape[1] != 21):
        raise InputError(f"motion {motion.name!r}: protocol {protocol} sends 24 SMPL joints and 21 poses a frame")


def chunk_fields(motion: Motion, protocol: int, end: int, chunk: int) -> dict[str, np.ndarray]:
    """The fields of the message whose newest frame is ``end``: frames ``max(0, end-chunk+1)..end``."""
    frames = np.arange(max(0, end - chunk + 1), end + 1)
    fields: dict[str, np.ndarray] = {"frame_index": frames.astype(np.int64)}
    if protocol in (1, 3):
        fields["joint_pos"] = motion.joint_pos[frames]
        fields["joint_vel"] = motion.joint_vel[frames]
    if protocol in (2, 3):
        fields["smpl_joints"] = motion.smpl_joint[frames]
        fields["smpl_pose"] = motion.smpl_pose[frames]
    fields["body_quat"] = motion.root_quat[frames]
    return fields


def messages(motions: Sequence[Motion], protocol: int, chunk: int) -> Iterator[tuple[Motion, int, bytes]]:
    """(motion, newest frame, packed message) for every tick of every motion, in order."""
    for motion in motions:
        for end in range(motion.frames):
            yield motion, end, pack_message(chunk_fields(motion, protocol, end, chunk), protocol)


@dataclass(frozen=True)
class StreamOptions:
    """``motionref stream``: where and how to publish.

    Attributes:
        address: the PUB socket's bind address (``tcp://*:5556``).
        protocol: 1 (joints), 2 (SMPL) or 3 (both).
        chunk: frames per message (the last ``chunk`` up to the current one).
        realtime: pace at 50 Hz by the clock (False: as fast as possible).
        wait_for_subscriber: hold the first message until a subscriber has subscribed.
        loop: start again after the last motion (until interrupted).
    """

    address: str = DEFAULT_ADDRESS
    protocol: int = 1
    chunk: int = 5
    realtime: bool = True
    wait_for_subscriber: bool = False
    loop: bool = False


@dataclass(frozen=True)
class StreamResult:
    """What a `stream_motions` run sent: ``messages`` and ``frames`` (newest frames, all motions)."""

    messages: int
    motions: int
    interrupted: bool = False


class PosePublisher:
    """A bound ZMQ socket publishing packed messages (XPUB, so that it can wait for a subscriber;
    SUB sockets see a plain PUB)."""

    def __init__(self, address: str) -> None:
        import zmq  # pyzmq loads only when something is streamed

        self._zmq = zmq
        self.context = zmq.Context.instance()
        self.socket = self.context.socket(zmq.XPUB)
        self.socket.setsockopt(zmq.LINGER, 1000)
        self.socket.setsockopt(zmq.SNDHWM, 1000)
        try:
            self.socket.bind(address)
        except zmq.ZMQError as exc:
            self.socket.close()
            raise UsageError(f"cannot bind {address}: {exc}") from None
        self.address = address

    def wait_for_subscriber(self, stop: Callable[[], bool] = lambda: False) -> bool:
        """Block until a subscription message arrives (True), or ``stop()`` turns true (False)."""
        poller = self._zmq.Poller()
        poller.register(self.socket, self._zmq.POLLIN)
        while not stop():
            if poller.poll(100):
                message = self.socket.recv()
                if message[:1] == b"\x01":
                    return True
        return False

    def send(self, data: bytes) -> None:
        self.socket.send(data)

    def close(self) -> None:
        self.socket.close()


def stream_motions(motions: Sequence[Motion], options: StreamOptions) -> StreamResult:
    """Publish ``motions`` in the stack's packed message format (see the module doc)."""
    o = options
    if o.protocol not in PROTOCOLS:
        raise UsageError(f"--protocol must be 1, 2 or 3, got {o.protocol}")
    if o.chunk < 1:
        raise UsageError(f"--chunk must be at least 1, got {o.chunk}")
    for motion in motions:
        check_motion(motion, o.protocol)
    publisher = PosePublisher(o.address)
    sent = 0
    interrupted = False
    try:
        if o.wait_for_subscriber:
            publisher.wait_for_subscriber()
        period = 1.0 / 50.0
        start = time.perf_counter()
        while True:
            for _motion, _end, data in messages(motions, o.protocol, o.chunk):
                if o.realtime:
                    delay = start + sent * period - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                publisher.send(data)
                sent += 1
            if not o.loop:
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        publisher.close()
    return StreamResult(sent, len(motions), interrupted)
