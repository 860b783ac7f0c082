"""``motionref stream`` (issue 21 point 5): the stack's packed pose message, decoded here by an
independent subscriber written from the spec (topic ``pose``, 1280-byte NUL-padded JSON header,
raw little-endian arrays in field order)."""

from __future__ import annotations

import json
import socket
import struct
import subprocess
import sys
import threading

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionref.io.folder import motion_files
from motionref.motion import Motion

zmq = pytest.importorskip("zmq")

SIZES = {"f32": ("<f", 4), "f64": ("<d", 8), "i32": ("<i", 4), "i64": ("<q", 8)}


def decode(data: bytes) -> tuple[dict, dict[str, np.ndarray]]:
    assert data[:4] == b"pose"
    raw = data[4:4 + 1280]
    assert len(raw) == 1280
    header = json.loads(raw.split(b"\x00", 1)[0].decode())
    assert raw[len(raw.split(b"\x00", 1)[0]):] == b"\x00" * (1280 - len(raw.split(b"\x00", 1)[0]))
    offset = 4 + 1280
    fields = {}
    for f in header["fields"]:
        fmt, size = SIZES[f["dtype"]]
        n = int(np.prod(f["shape"]))
        values = struct.unpack("<" + fmt[1] * n, data[offset:offset + n * size])
        fields[f["name"]] = np.array(values).reshape(f["shape"])
        offset += n * size
    assert offset == len(data)
    return header, fields


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_motion(name: str, frames: int) -> Motion:
    rng = np.random.default_rng(len(name))
    q = Rotation.random(frames, random_state=2).as_quat()[:, [3, 0, 1, 2]].reshape(frames, 1, 4)
    return Motion(name, joint_pos=rng.normal(size=(frames, 29)), joint_vel=rng.normal(size=(frames, 29)),
                  body_pos=rng.normal(size=(frames, 1, 3)), body_quat=q, body_lin_vel=np.zeros((frames, 1, 3)),
                  body_ang_vel=np.zeros((frames, 1, 3)), smpl_joint=rng.normal(size=(frames, 24, 3)),
                  smpl_pose=rng.normal(size=(frames, 21, 3)), body_indexes=[0])


@pytest.mark.parametrize("protocol", [1, 3])
def test_stream_publishes_the_motion_frame_by_frame(tmp_path, protocol):
    motion = make_motion("m", 60)
    folder = tmp_path / "ds" / "m"
    folder.mkdir(parents=True)
    for name, data in motion_files(motion, precision=9).items():
        (folder / name).write_bytes(data)
    port = free_port()
    ctx = zmq.Context()
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"pose")
    sub.connect(f"tcp://127.0.0.1:{port}")
    received: list[bytes] = []
    done = threading.Event()

    def listen():
        while not done.is_set():
            if sub.poll(100):
                received.append(sub.recv())

    thread = threading.Thread(target=listen)
    thread.start()
    try:
        proc = subprocess.run([sys.executable, "-m", "motionref", "stream", str(tmp_path / "ds"), "--address",
                               f"tcp://127.0.0.1:{port}", "--protocol", str(protocol), "--wait-for-subscriber"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        while sub.poll(500):  # drain what is still queued
            received.append(sub.recv())
    finally:
        done.set()
        thread.join()
        sub.close()
        ctx.term()
    assert len(received) >= 0.9 * motion.frames
    last = -1
    for data in received:
        header, fields = decode(data)
        assert header["v"] == protocol and header["endian"] == "le"
        idx = fields["frame_index"].astype(int)
        assert idx[-1] > last and list(idx) == list(range(idx[0], idx[-1] + 1)) and len(idx) <= 5
        last = idx[-1]
        np.testing.assert_allclose(fields["joint_pos"], motion.joint_pos[idx], atol=1e-6)
        np.testing.assert_allclose(fields["joint_vel"], motion.joint_vel[idx], atol=1e-6)
        np.testing.assert_allclose(fields["body_quat"], motion.body_quat[idx, 0], atol=1e-6)
        if protocol == 3:
            np.testing.assert_allclose(fields["smpl_joints"], motion.smpl_joint[idx], atol=1e-6)
            np.testing.assert_allclose(fields["smpl_pose"], motion.smpl_pose[idx], atol=1e-6)
        else:
            assert "smpl_joints" not in fields
