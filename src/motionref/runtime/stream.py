"""ZMQ publisher of the stack's ``g1_debug`` visualisation stream.

Wire format (as the SONIC deployment's ZMQ output handler sends it, and as its viewers read it):
one **single-part** ZMQ PUB message per tick, the topic bytes (``b"g1_debug"``) immediately
followed by a msgpack map (no separator). Subscribers filter on the topic prefix, strip
``len(topic)`` bytes and ``msgpack.unpackb`` the rest. Numeric arrays are msgpack arrays of
doubles.

Keys of the map (joints in **MuJoCo order**, quaternions (w, x, y, z)):

- ``base_trans_target`` (3, m): the reference root position ``body_pos[frame][0]`` rotated by the
  heading alignment ``apply`` (robot world frame), zeros without ``body_pos``/``body_quat``.
- ``base_quat_target`` (4): ``apply * root_quat[frame]``; identity without ``body_quat``.
- ``body_q_target`` (29, rad): ``joint_pos[frame]`` reordered to MuJoCo order (zeros without it).
- ``base_trans_measured`` (3, m): the stack's fixed default ``(0, -1, 0.793)``.
- ``base_quat_measured`` (4): the base (IMU) orientation the tick read.
- ``body_q_measured`` (29, rad): there is no robot in playback, so by default the reference joint
  positions (ideal tracking); pass measured angles to `build_debug_message` to override.
- ``index`` (int, tick), ``base_quat`` (4), ``init_base_quat`` (4), ``delta_heading`` (rad), and
  ``motion_index`` / ``frame`` / ``playing`` (extras of this tool; viewers ignore unknown keys).

Socket options as the stack: send high-water mark 10, linger 0, non-blocking sends (a message that
cannot be queued is dropped rather than stalling the 50 Hz loop).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import msgpack
import numpy as np
import zmq

from motionref.motion import Motion
from motionref.robot.g1 import ISAACLAB_TO_MUJOCO
from motionref.runtime import _fastquat as fq
from motionref.runtime.player import TickState

DEFAULT_TOPIC = b"g1_debug"
"""The stack's per-tick state + visualisation topic."""

DEFAULT_PORT = 5557
"""The stack's ``g1_debug`` port."""

BASE_TRANS_MEASURED = (0.0, -1.0, 0.793)
"""The stack's fixed 'measured' base translation (m)."""

TARGET_KEYS = ("base_trans_target", "base_quat_target", "body_q_target")
MEASURED_KEYS = ("base_trans_measured", "base_quat_measured", "body_q_measured")


def normalize_address(addr: str | int) -> str:
    """A ZMQ endpoint from ``tcp://host:port``, ``host:port``, ``:port`` or a bare port.

    A bare port (``5557``) or ``:5557`` means ``tcp://*:5557`` (bind on every interface).
    """
    text = str(addr).strip()
    if "://" in text:
        return text
    if text.isdigit():
        return f"tcp://*:{text}"
    if text.startswith(":") and text[1:].isdigit():
        return f"tcp://*{text}"
    if ":" in text:
        return f"tcp://{text}"
    raise ValueError(f"not a ZMQ address: {addr!r} (use e.g. tcp://*:{DEFAULT_PORT} or {DEFAULT_PORT})")


def build_debug_message(
    motion: Motion,
    state: TickState,
    *,
    measured_joint_pos: Sequence[float] | np.ndarray | None = None,
) -> dict[str, Any]:
    """The ``g1_debug`` map for one tick (see the module doc for the keys and frames).

    Args:
        motion: the motion ``state`` refers to (``state.motion_index``).
        state: the tick's state (before the advance), as `Player.tick` returns it.
        measured_joint_pos: measured joint angles, IsaacLab order (rad); default: the reference.
    """
    frame = state.frame
    if motion.joint_pos is not None and motion.joint_pos.shape[1] >= len(ISAACLAB_TO_MUJOCO):
        q_target = motion.joint_pos[frame][ISAACLAB_TO_MUJOCO]
    else:
        q_target = np.zeros(len(ISAACLAB_TO_MUJOCO))
    if measured_joint_pos is None:
        q_measured = q_target
    else:
        q_measured = np.asarray(measured_joint_pos, dtype=np.float64)[ISAACLAB_TO_MUJOCO]

    trans_target: tuple[float, ...] = (0.0, 0.0, 0.0)
    quat_target: tuple[float, ...] = fq.IDENTITY
    apply = state.apply_quat
    root_quat = motion.root_quat
    if apply is not None and root_quat is not None:
        r = root_quat[frame]
        quat_target = fq.mul(apply, (float(r[0]), float(r[1]), float(r[2]), float(r[3])))
        root_pos = motion.root_pos
        if root_pos is not None:
            trans_target = fq.rotate(apply, root_pos[frame])

    return {
        "index": int(state.tick),
        "base_quat": list(state.base_quat),
        "init_base_quat": list(state.init_base_quat),
        "delta_heading": float(state.delta_heading),
        "base_trans_target": [float(v) for v in trans_target],
        "base_quat_target": [float(v) for v in quat_target],
        "body_q_target": q_target.tolist(),
        "base_trans_measured": list(BASE_TRANS_MEASURED),
        "base_quat_measured": list(state.base_quat),
        "body_q_measured": np.asarray(q_measured, dtype=np.float64).tolist(),
        "motion_index": int(state.motion_index),
        "frame": int(frame),
        "playing": bool(state.playing),
    }


def encode_message(payload: dict[str, Any], topic: bytes = DEFAULT_TOPIC) -> bytes:
    """One single-part frame: ``topic + msgpack(payload)``."""
    return topic + msgpack.packb(payload, use_bin_type=True)


def decode_message(data: bytes, topic: bytes = DEFAULT_TOPIC) -> dict[str, Any]:
    """Inverse of `encode_message`; raises ValueError if ``data`` does not start with ``topic``."""
    if not data.startswith(topic):
        raise ValueError(f"message does not start with topic {topic!r}")
    return msgpack.unpackb(data[len(topic) :], raw=False)


class DebugPublisher:
    """Publishes the ``g1_debug`` map every tick on a ZMQ PUB socket.

    Args:
        address: endpoint (see `normalize_address`); bound by default, connected if ``bind`` is
            False.
        topic: topic prefix bytes.
        context: a ZMQ context to use (default: the process-wide instance).
        sndhwm: send high-water mark (messages); the stack uses 10 so a slow viewer gets fresh
            states instead of a backlog. A PUB socket drops silently above it.

    Use as a context manager or call `close`.
    """

    def __init__(
        self,
        address: str | int = DEFAULT_PORT,
        *,
        topic: bytes = DEFAULT_TOPIC,
        bind: bool = True,
        context: zmq.Context | None = None,
        sndhwm: int = 10,
    ) -> None:
        self.address = normalize_address(address)
        self.topic = topic
        self._socket = (context or zmq.Context.instance()).socket(zmq.PUB)
        self._socket.setsockopt(zmq.SNDHWM, sndhwm)
        self._socket.setsockopt(zmq.LINGER, 0)
        try:
            if bind:
                self._socket.bind(self.address)
            else:
                self._socket.connect(self.address)
        except zmq.ZMQError:
            self._socket.close()
            raise
        self.sent = 0
        self.dropped = 0

    @property
    def endpoint(self) -> str:
        """The bound/connected endpoint (with the real port when bound to ``tcp://*:*``)."""
        last = self._socket.getsockopt(zmq.LAST_ENDPOINT)
        return last.decode() if last else self.address

    def send(self, payload: dict[str, Any]) -> bool:
        """Send one map without blocking; False (counted in ``dropped``) if it was refused.

        A PUB socket at its high-water mark drops messages silently, so True means "handed to
        ZMQ", not "delivered".
        """
        try:
            self._socket.send(encode_message(payload, self.topic), flags=zmq.NOBLOCK)
        except zmq.Again:
            self.dropped += 1
            return False
        self.sent += 1
        return True

    def publish(
        self,
        motion: Motion,
        state: TickState,
        *,
        measured_joint_pos: Sequence[float] | np.ndarray | None = None,
    ) -> bool:
        """Build (`build_debug_message`) and send the map of one tick."""
        return self.send(build_debug_message(motion, state, measured_joint_pos=measured_joint_pos))

    def close(self) -> None:
        """Close the socket (pending messages are dropped: linger 0)."""
        self._socket.close()

    def __enter__(self) -> DebugPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
