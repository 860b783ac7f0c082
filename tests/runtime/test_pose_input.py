"""The pose stream's subscriber side (issue 21 point 5): decoding the stack's packed message, the
merger's rules (history of 5 frames, resets on old / overlapping chunks and holes, the 205-frame
bound), the streamed motion that never completes, and ``stream`` -> subscriber on one machine.

Messages are built here by an encoder written from ``OBSERVATIONS_EXTRA.md`` section 4 (topic,
1280-byte NUL-padded JSON header, raw little-endian arrays in field order), not by
`motionref.runtime.pose_stream`; expected windows are worked out by hand from the merge rule.
"""

from __future__ import annotations

import json
import socket
import struct

import numpy as np
import pytest

from motionref.errors import InputError, UsageError
from motionref.runtime import pose_input as pi
from motionref.runtime.pose_input import (
    PoseMessageError,
    StreamedMotion,
    StreamMerger,
    StreamProtocolError,
    decode_pose_message,
)

FORMATS = {"f32": "f", "f64": "d", "i32": "i", "i64": "q", "u8": "B"}


def pack(fields, v=1, endian="le", topic=b"pose", header_extra=None) -> bytes:
    """fields: (name, dtype, array) in order."""
    order = "<" if endian == "le" else ">"
    header = {"v": v, "endian": endian, "count": 1,
              "fields": [{"name": n, "dtype": d, "shape": list(np.shape(a))} for n, d, a in fields]}
    header.update(header_extra or {})
    raw = json.dumps(header).encode()
    assert len(raw) <= 1280
    body = b""
    for name, dtype, arr in fields:
        flat = np.asarray(arr).reshape(-1).tolist()
        o = "<" if name.startswith("smpl") else order
        body += struct.pack(o + FORMATS[dtype] * len(flat), *flat)
    return topic + raw + b"\x00" * (1280 - len(raw)) + body


def rows(indexes, width=29):
    """Recognisable data: row value = global frame index + column / 100."""
    idx = np.asarray(indexes, dtype=float)
    return idx[:, None] + np.arange(width)[None, :] / 100


def chunk(indexes, v=1, dtype="f64"):
    n = len(indexes)
    quat = np.tile([1.0, 0, 0, 0], (n, 1))
    quat[:, 1] = np.asarray(indexes) / 1000  # a recognisable (unnormalised) x
    fields = [("frame_index", "i64", np.asarray(indexes))]
    if v in (1, 3):
        fields += [("joint_pos", dtype, rows(indexes)), ("joint_vel", dtype, -rows(indexes))]
    if v in (2, 3):
        fields += [("smpl_joints", dtype, rows(indexes, 72).reshape(n, 24, 3)),
                   ("smpl_pose", dtype, rows(indexes, 63).reshape(n, 21, 3))]
    fields.append(("body_quat", dtype, quat))
    return pack(fields, v=v)


def window_of(merger: StreamMerger) -> list[int]:
    """Global frame indexes of the window's rows, read back from the data."""
    return [int(round(v)) for v in merger.arrays["joint_pos"][:, 0]]


# ---- decoding ----------------------------------------------------------------------------------
def test_decode_reads_every_field_as_the_spec_packs_it():
    c = decode_pose_message(chunk([7, 8, 9], v=3, dtype="f32"))
    assert c.protocol == 3 and list(c.frame_index) == [7, 8, 9]
    np.testing.assert_allclose(c.joint_pos, rows([7, 8, 9]), atol=1e-5)
    np.testing.assert_allclose(c.joint_vel, -rows([7, 8, 9]), atol=1e-5)
    np.testing.assert_allclose(c.smpl_joints.reshape(3, -1), rows([7, 8, 9], 72), atol=1e-5)
    assert c.body_quat.shape == (3, 1, 4) and c.body_quat[2, 0, 1] == pytest.approx(0.009)


def test_big_endian_messages_swap_all_but_the_smpl_fields():
    fields = [("frame_index", "i32", np.array([3, 4])), ("smpl_joints", "f64", np.ones((2, 24, 3))),
              ("smpl_pose", "f64", np.full((2, 21, 3), 2.0)), ("body_quat", "f64", np.tile([1.0, 0, 0, 0], (2, 1)))]
    c = decode_pose_message(pack(fields, v=2, endian="be"))
    assert list(c.frame_index) == [3, 4] and c.smpl_joints[1, 23, 2] == 1.0 and c.body_quat[0, 0, 0] == 1.0


@pytest.mark.parametrize(("data", "message"), [
    (b"pose" + b"{}", "shorter than its 1280-byte header"),
    (b"other" + b"\x00" * 1300, "topic"),
    (b"pose" + b"not json".ljust(1280, b"\x00"), "not JSON"),
    (pack([("frame_index", "u8", np.array([1]))]), "dtype"),
    (pack([("frame_index", "i64", np.array([1, 2]))])[:-3], "runs past the end"),
    (chunk([1, 2]) + b"xx", "bytes after its fields"),
    (chunk([1, 2])[:4] + json.dumps({"v": 5, "fields": []}).encode().ljust(1280, b"\x00"), "version"),
    (pack([("frame_index", "i64", np.array([1, 2])), ("body_quat", "f64", np.zeros((2, 4)))], v=1), "lacks joint_pos"),
    (pack([("frame_index", "i64", np.array([1, 2])), ("joint_pos", "f64", np.zeros((2, 29))),
           ("joint_vel", "f64", np.zeros((2, 29))), ("body_quat", "f64", np.zeros((3, 4)))]), "body_quat must be"),
    (pack([("frame_index", "i64", np.array([1]))], header_extra={"fields": [{"name": "x", "dtype": "f64",
                                                                            "shape": [-1]}]}), "bad shape"),
])
def test_malformed_messages_are_refused_clearly(data, message):
    with pytest.raises(PoseMessageError, match=message):
        decode_pose_message(data)


def test_an_oversized_message_is_refused_before_it_is_parsed():
    with pytest.raises(PoseMessageError, match="exceeds"):
        decode_pose_message(b"pose" + b"\x00" * pi.MAX_MESSAGE_BYTES)


# ---- merging -------------------------------------------------------------------------------------
def merge(merger, indexes, frame, v=1):
    return merger.merge(decode_pose_message(chunk(indexes, v=v)), frame)


def test_chunks_merge_keeping_five_frames_behind_the_playback_frame():
    m = StreamMerger()
    r = merge(m, range(0, 5), 0)
    assert r.reset and r.window_start == 0 and window_of(m) == [0, 1, 2, 3, 4]
    r = merge(m, range(5, 10), 3)  # g = 0 + max(0, 3 - 5) = 0: the window grows
    assert not r.reset and r.window_start == 0 and r.frame_offset_adjustment == 0
    assert window_of(m) == list(range(10))
    r = merge(m, range(10, 15), 8)  # g = 0 + 8 - 5 = 3: rows 3..9 kept, then the chunk
    assert not r.reset and r.window_start == 3 and r.frame_offset_adjustment == 3
    assert window_of(m) == list(range(3, 15))
    np.testing.assert_allclose(r.motion.joint_vel[:, 0], -np.arange(3, 15))
    np.testing.assert_allclose(r.motion.body_quat[:, 0, 1], np.arange(3, 15) / 1000)
    assert r.motion.name == "streamed" and r.motion.body_indexes == [0] and not r.motion.body_pos.any()
    r = merge(m, range(15, 20), 2)  # g = 3 + 0: the window start stays
    assert r.window_start == 3 and window_of(m) == list(range(3, 20))


@pytest.mark.parametrize(("indexes", "why"), [
    (range(2, 7), "starts before the window start"),
    (range(3, 8), "starts at the window start"),
    (range(5, 10), "ends inside the window (overlap)"),
    (range(10, 15), "ends at the window end"),
    (range(16, 21), "leaves a hole"),
])
def test_old_overlapping_and_holed_chunks_reset_the_window(indexes, why):
    m = StreamMerger()
    merge(m, range(0, 10), 0)
    merge(m, range(10, 15), 8)
    assert window_of(m) == list(range(3, 15))
    r = merge(m, indexes, 9)
    assert r.reset, why
    assert r.window_start == indexes[0] and window_of(m) == list(indexes) and r.frame_offset_adjustment == 0


def test_the_next_chunk_after_the_window_end_merges():
    m = StreamMerger()
    merge(m, range(0, 10), 0)
    r = merge(m, range(10, 15), 0)
    assert not r.reset and window_of(m) == list(range(15))


def test_more_than_205_frames_to_bridge_resets():
    m = StreamMerger()
    merge(m, range(0, 100), 0)
    assert not merge(m, range(100, 200), 0).reset
    assert not merge(m, range(200, 300), 0).reset  # 200 frames bridged
    assert window_of(m) == list(range(300))
    r = merge(m, range(300, 400), 0)  # 300 > 205
    assert r.reset and window_of(m) == list(range(300, 400))


def test_step_changes_and_non_uniform_indexes_are_dropped_and_protocol_changes_stop():
    m = StreamMerger()
    merge(m, range(0, 5), 0)
    assert merge(m, [5, 7, 9], 0) is None and m.rejected == 1
    assert merge(m, [5, 6, 8], 0) is None and m.rejected == 2
    assert window_of(m) == list(range(5))
    with pytest.raises(StreamProtocolError, match="from 1 to 3"):
        merge(m, range(5, 10), 0, v=3)


def test_protocols_set_the_encoder_mode_and_smpl_fields():
    m = StreamMerger()
    r = merge(m, range(0, 5), 0, v=2)
    assert r.encoder_mode == 2 and r.motion.joint_pos is None
    np.testing.assert_allclose(r.motion.smpl_joint.reshape(5, -1)[:, 0], np.arange(5))
    assert merge(StreamMerger(), range(0, 5), 0, v=1).encoder_mode == 0


# ---- the streamed motion's playback -----------------------------------------------------------------
class Messages:
    def __init__(self, items):
        self.items = list(items)
        self.endpoint = "test"

    def newest(self, timeout_ms=0):
        return self.items.pop(0) if self.items else None


def test_a_streamed_motion_plays_at_once_never_completes_and_ignores_motion_keys():
    s = StreamedMotion(Messages([chunk(range(0, 10))]))
    first = s.wait_first(1.0)
    assert first.reset
    player = s.player
    assert player.playing and player.frame == 0 and player.reinit_heading
    frames = []
    for _ in range(12):
        player.press("TRNPI")
        state = player.tick([1, 0, 0, 0])
        frames.append(state.frame)
        assert not state.completed and state.playing
        player.advance(3)  # W = 3: the frame stops at T - W - 1 = 6
    assert frames == [0, 1, 2, 3, 4, 5, 6, 6, 6, 6, 6, 6]
    player.press("Q")
    player.press("Q")
    player.press("E")
    assert player.delta_heading == pytest.approx(0.1)
    s.feed(chunk(range(10, 15)))  # g = 0 + 6 - 5 = 1: the window moves by 1, so does the frame
    assert player.frame == 5 and player.motion.frames == 14 and player.playing


def test_waiting_for_the_first_message_is_bounded_and_says_why():
    s = StreamedMotion(Messages([b"pose-garbage"]))
    with pytest.raises(InputError, match="within 0.3 s.*topic|within 0.3 s.*shorter"):
        s.wait_first(0.3)
    assert s.malformed == 1


# ---- stream -> subscriber on one machine ----------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_stream_to_the_subscriber_every_frame_equal():
    pytest.importorskip("zmq")
    from motionref.motion import Motion
    from motionref.runtime.pose_stream import PosePublisher, messages

    rng = np.random.default_rng(3)
    t = 30
    q = rng.normal(size=(t, 1, 4))
    motion = Motion("m", joint_pos=rng.normal(size=(t, 29)), joint_vel=rng.normal(size=(t, 29)),
                    body_pos=rng.normal(size=(t, 1, 3)), body_quat=q / np.linalg.norm(q, axis=-1, keepdims=True),
                    smpl_joint=rng.normal(size=(t, 24, 3)), smpl_pose=rng.normal(size=(t, 21, 3)), body_indexes=[0])
    port = free_port()
    publisher = PosePublisher(f"tcp://127.0.0.1:{port}")
    try:
        with pi.PoseSubscriber(f"zmq://127.0.0.1:{port}") as sub:
            assert publisher.wait_for_subscriber(stop=_deadline(20.0))
            stream = StreamedMotion(sub)
            for _motion, end, data in messages([motion], 3, 5):
                publisher.send(data)
                got = sub.receive(5000)
                assert got == data, end
                result = stream.feed(got)
                assert result is not None, stream.last_error
                window = result.window_start + np.arange(result.motion.frames)
                assert window[-1] == end
                np.testing.assert_allclose(result.motion.joint_pos, motion.joint_pos[window], atol=1e-12)
                np.testing.assert_allclose(result.motion.joint_vel, motion.joint_vel[window], atol=1e-12)
                np.testing.assert_allclose(result.motion.body_quat[:, 0], motion.body_quat[window, 0], atol=1e-12)
                np.testing.assert_allclose(result.motion.smpl_joint, motion.smpl_joint[window], atol=1e-12)
                np.testing.assert_allclose(result.motion.smpl_pose, motion.smpl_pose[window], atol=1e-12)
                state = stream.player.tick([1, 0, 0, 0])
                np.testing.assert_allclose(result.motion.joint_pos[state.frame],
                                           motion.joint_pos[result.window_start + state.frame])
                stream.player.advance(1)
            # the first chunks ([0], [0, 1], ... [0..4]) start at the window start: each resets
            assert stream.merger.resets == 5 and stream.merged == t
    finally:
        publisher.close()


def _deadline(seconds: float):
    import time

    end = time.monotonic() + seconds
    return lambda: time.monotonic() > end


def test_input_addresses():
    assert pi.zmq_endpoint("zmq://127.0.0.1:5556") == "tcp://127.0.0.1:5556"
    assert pi.zmq_endpoint("ipc:///tmp/x") == "ipc:///tmp/x"
    for bad in ("zmq://host", "zmq://:5", "http://x:1", "zmq://h:99999"):
        with pytest.raises(UsageError, match="--input"):
            pi.zmq_endpoint(bad)


def test_the_stream_recorder_writes_a_row_per_playing_tick_in_the_recorder_layout(tmp_path):
    from datetime import datetime

    from motionref.io import load_motion
    from motionref.runtime.recorder import StreamRecorder

    s = StreamedMotion(Messages([chunk(range(0, 6), v=3)]))
    s.wait_first(1.0)
    player = s.player
    rec = StreamRecorder(tmp_path, clock=lambda: datetime(2026, 1, 2, 3, 4, 5))
    played = []
    for tick in range(8):
        if tick == 5:
            s.feed(chunk(range(6, 9), v=3))  # g = 0: the window grows to 9, the frame stays
        state = player.tick([1, 0, 0, 0])
        rec.record(player.motion, state)
        played.append(state.frame)
        player.advance(4)  # W = 4: held at frame 1 while T = 6 (frame 2 >= T - W)
    assert played == [0, 1, 1, 1, 1, 1, 2, 3]
    (folder,) = rec.close()
    assert folder == tmp_path / "recorded_motion" / "20260102" / "streamed_030405"
    take = load_motion(folder)
    assert take.body_indexes == [0] and take.frames == 8
    np.testing.assert_allclose(take.joint_pos[:, 0], played)  # held frames repeat
    np.testing.assert_allclose(take.smpl_joint.reshape(8, -1)[:, 0], played)
    np.testing.assert_allclose(take.smpl_pose.reshape(8, -1)[:, 0], played)
    assert {"smpl_joint.csv", "smpl_pose.csv", "body_lin_vel.csv", "metadata.txt"} <= {p.name for p in folder.iterdir()}


def test_the_stream_recorder_starts_only_at_frame_0():
    from motionref.runtime.recorder import StreamRecorder

    s = StreamedMotion(Messages([chunk(range(0, 9))]))
    s.wait_first(1.0)
    player = s.player
    player.tick([1, 0, 0, 0])
    player.advance(1)
    rec = StreamRecorder("unused")
    rec.record(player.motion, player.tick([1, 0, 0, 0]))  # frame 1: no take starts
    assert not rec.recording and rec.close() == []


def test_stream_to_play_input_zmq_logs_the_streamed_frames(tmp_path):
    pytest.importorskip("zmq")
    import threading

    from typer.testing import CliRunner

    from motionref.cli import app
    from motionref.motion import Motion
    from motionref.runtime.pose_stream import StreamOptions, stream_motions
    from motionref.runtime.session import SessionRow, write_session

    rng = np.random.default_rng(5)
    t = 40
    motion = Motion("m", joint_pos=rng.normal(size=(t, 29)), joint_vel=rng.normal(size=(t, 29)),
                    body_pos=np.zeros((t, 1, 3)), body_quat=np.tile([1.0, 0, 0, 0], (t, 1, 1)), body_indexes=[0])
    port = free_port()
    options = StreamOptions(address=f"tcp://127.0.0.1:{port}", protocol=1, wait_for_subscriber=True)
    publisher = threading.Thread(target=stream_motions, args=([motion], options), daemon=True)
    publisher.start()
    session = tmp_path / "session.csv"
    write_session(session, [SessionRow(i, "", (1.0, 0.0, 0.0, 0.0)) for i in range(25)])
    log = tmp_path / "obs.npz"
    result = CliRunner().invoke(app, [
        "play", "--input", f"zmq://127.0.0.1:{port}", "--playback-input", str(session), "--observations",
        "motion_joint_positions_3frame_step1", "--log-observations", str(log), "--record", "--record-dir",
        str(tmp_path / "rec"), "--input-timeout", "30"])
    publisher.join(timeout=30)
    assert result.exit_code == 0, result.output
    got = dict(np.load(log))
    assert got["playing"].all() and len(got["frame"]) == 25
    for values in got["motion_joint_positions_3frame_step1"]:
        frames = [int(np.argmin(np.abs(motion.joint_pos - v).max(axis=1))) for v in values.reshape(3, 29)]
        np.testing.assert_allclose(values.reshape(3, 29), motion.joint_pos[frames], atol=1e-12)
        assert frames == sorted(frames) and frames[-1] - frames[0] <= 2
    (folder,) = (tmp_path / "rec" / "recorded_motion").glob("*/streamed_*")
    assert (folder / "joint_pos.csv").read_text().count("\n") == 1 + 25  # the header, a row per tick


def test_vr_position_turns_the_vr_input_on_and_heading_increment_turns_the_heading():
    from motionref.runtime.observations import ObservationComputer

    default_orn = [.7295, .3145, .5533, -.2506, .7320, -.2639, .5395, .3217, .9991, .011, .0402, -.0002]  # spec II:206-217

    base = decode_pose_message(chunk(range(0, 5)))
    fields = [("frame_index", "i64", base.frame_index), ("joint_pos", "f64", base.joint_pos),
              ("joint_vel", "f64", base.joint_vel), ("body_quat", "f64", base.body_quat[:, 0]),
              ("vr_position", "f64", np.arange(9.0)), ("heading_increment", "f64", np.array([0.25])),
              ("vr_compliance", "f64", np.array([0.1, 0.1, 0.1]))]
    s = StreamedMotion(Messages([chunk(range(0, 5)), pack(fields)]))
    s.wait_first(1.0)
    assert s.vr is None
    computer = ObservationComputer(s.player.motions, ["vr_3point_local_target", "vr_3point_local_orn_target",
                                                      "vr_3point_compliance"])
    state = s.player.tick([1, 0, 0, 0])
    s.player.advance(0)
    before = computer.compute(state)
    np.testing.assert_allclose(before["vr_3point_local_target"],  # defaults: a stream has only the root
                               [0.0903, 0.1615, -0.2411, 0.1280, -0.1522, -0.2461, 0.0241, -0.0081, 0.4028])
    s.update()  # frames 0..4 again: a reset, but the VR input and the increment still apply
    assert s.player.delta_heading == pytest.approx(0.25)
    np.testing.assert_allclose(s.vr[0], np.arange(9.0))
    np.testing.assert_allclose(s.vr[1], default_orn)
    computer.vr_input = s.vr
    computer.replace_motion(0, s.player.motion)
    after = computer.compute(s.player.tick([1, 0, 0, 0]))
    np.testing.assert_allclose(after["vr_3point_local_target"], np.arange(9.0))
    np.testing.assert_allclose(after["vr_3point_local_orn_target"], default_orn)
    np.testing.assert_allclose(after["vr_3point_compliance"], [0.5, 0.5, 0.0])  # the stream's is ignored
