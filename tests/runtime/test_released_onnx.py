"""Issue 21 acceptance 1 end to end: ``motionref deploy --replay-states`` with synthetic ONNX encoder
/ decoder models of the released sizes (encoder 1762, 1247, 1751; decoder 994) on a dataset folder
where one motion has SMPL data, one all 14 tracking bodies and one only the root, over a session
with play, restart, next / previous, heading keys and re-initialise, in the stack's mode choice,
``--encoder-mode smpl`` and ``--encoder-mode teleop``; and ``stream`` -> ``deploy --input zmq`` on
one machine, recording the streamed motion.

The expected values come from ``Stack`` (``test_released_stack.py``), the small reference written
from ``OBSERVATIONS_EXTRA.md`` / ``RUNTIME_BEHAVIOR.md`` / ``POLICY_BEHAVIOR.md`` (scipy rotations,
its own state machine), with the models' weights applied in float64 here; the CLI runs the ONNX
files with onnxruntime in float32. Kept short (48 ticks a run) because it runs 9 sessions.
"""

from __future__ import annotations

import socket
import threading

import numpy as np
import pytest

from motionref.io import load_motion, save_motion
from motionref.runtime.policy_config import load_observation_config
from motionref.runtime.robot_state import RobotState
from motionref.runtime.states_csv import STATES_HEADER, StateRow
from tests.runtime.test_released_stack import (
    LOW_LATENCY,
    RELEASE,
    V1_1,
    VR3_DEFAULT,
    Stack,
    dataset,
    rand_quats,
)

onnx = pytest.importorskip("onnx")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

from motionref.cli import app  # noqa: E402

SESSION = {0: "T", 3: "Q", 5: "E", 8: "R", 9: "T", 14: "N", 15: "T", 19: "I", 21: "Q", 25: "N", 26: "T",
           31: "P", 32: "T", 36: "N", 37: "N", 38: "T", 43: "R", 44: "T"}
TICKS = 48


def linear_onnx(path, weights: np.ndarray, output: str) -> None:
    """``output = obs_dict @ weights.T``: a [1, n] float32 input, a [1, m] output."""
    m, n = weights.shape
    w = numpy_helper.from_array(np.ascontiguousarray(weights.T.astype(np.float32)), name="w")
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs_dict", "w"], [output])], "linear",
        [helper.make_tensor_value_info("obs_dict", TensorProto.FLOAT, [1, n])],
        [helper.make_tensor_value_info(output, TensorProto.FLOAT, [1, m])], initializer=[w])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    path.write_bytes(model.SerializeToString())


def write_states(path, rows: list[StateRow]) -> None:
    lines = [",".join(STATES_HEADER)]
    for r in rows:
        s = r.state
        values = [*s.imu_quat, *s.gyro, *s.q, *s.dq]
        lines.append(",".join([str(r.tick), r.keys] + [repr(float(v)) for v in values]))
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("released_onnx")
    motions = dataset()
    for m in motions:
        save_motion(m, root / "dataset" / m.name, precision=17)
    assert load_motion(root / "dataset" / "b_bodies").body_indexes == motions[1].body_indexes
    rng = np.random.default_rng(11)
    w_dec = rng.normal(scale=0.02, size=(29, 994))
    linear_onnx(root / "decoder.onnx", w_dec, "action")
    encoders = {}
    for config in (RELEASE, LOW_LATENCY, V1_1):
        cfg = load_observation_config(config)
        w_enc = rng.normal(scale=0.02, size=(64, cfg.encoder.input_dimension))
        linear_onnx(root / f"encoder_{cfg.encoder.input_dimension}.onnx", w_enc, "encoded_tokens")
        encoders[config] = (cfg, root / f"encoder_{cfg.encoder.input_dimension}.onnx", w_enc)
    quats = rand_quats(TICKS, 9)
    rows = [StateRow(i, SESSION.get(i, ""), RobotState.of(quats[i], rng.normal(size=3), rng.normal(size=29),
                                                          rng.normal(size=29))) for i in range(TICKS)]
    write_states(root / "states.csv", rows)
    return root, motions, rows, w_dec, encoders


@pytest.mark.parametrize("config", [RELEASE, LOW_LATENCY, V1_1], ids=["release", "low_latency", "v1_1"])
@pytest.mark.parametrize(("choice", "start", "expect_modes"), [
    ("stack", [0, 0, 0], {0}), ("smpl", [2, 2, 2], {0, 2}), ("teleop", [1, 1, 1], {1})])
def test_deploy_replay_states_matches_the_reference_tick_for_tick(setup, config, choice, start, expect_modes):
    from typer.testing import CliRunner

    root, motions, rows, w_dec, encoders = setup
    cfg, encoder_path, w_enc = encoders[config]
    log = root / f"log_{cfg.encoder.input_dimension}_{choice}.npz"
    result = CliRunner().invoke(app, [
        "deploy", str(root / "dataset"), "--policy", str(root / "decoder.onnx"), "--encoder", str(encoder_path),
        "--obs-config", str(config), "--replay-states", str(root / "states.csv"), "--log", str(log),
        "--encoder-mode", choice])
    assert result.exit_code == 0, result.output
    got = dict(np.load(log))
    assert got["encoder_input"].shape == (TICKS, cfg.encoder.input_dimension)
    assert got["policy_input"].shape == (TICKS, 994)
    ref = Stack(motions, cfg, start)
    seen = set()
    worst = 0.0
    for i, row in enumerate(rows):
        enc_in, pol_in, action, target, mode = ref.tick(row.keys, row.state, w_enc, w_dec)
        assert got["encoder_mode"][i] == mode, i
        seen.add(mode)
        for key, want in (("encoder_input", enc_in), ("policy_input", pol_in), ("action", action), ("q_target", target)):
            np.testing.assert_allclose(got[key][i], want, atol=1e-5, rtol=0, err_msg=f"{key} tick {i}")
            worst = max(worst, float(np.max(np.abs(got[key][i] - want))))
    assert seen == expect_modes
    assert set(got["motion_index"]) == {0, 1, 2} and got["playing"].any() and not got["playing"].all()
    assert worst < 1e-5
    if choice == "teleop":  # VR targets: the 14-body motion's bodies, the defaults for the root-only one
        names = [t.name for t in cfg.encoder.observations]
        first = sum(t.dimension for t in cfg.encoder.observations[:names.index("vr_3point_local_target")])
        vr = got["encoder_input"][:, first:first + 9]
        on_root = got["motion_index"] == 2
        np.testing.assert_allclose(vr[on_root], np.tile(VR3_DEFAULT, (on_root.sum(), 1)), atol=1e-6)
        assert not np.allclose(vr[got["motion_index"] == 1], VR3_DEFAULT, atol=1e-3)


# ---- stream -> deploy --input zmq on one machine ------------------------------------------------------
def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_stream_to_deploy_input_zmq_plays_and_records_the_streamed_motion(setup):
    pytest.importorskip("zmq")
    from typer.testing import CliRunner

    from motionref.runtime.pose_stream import StreamOptions, stream_motions

    root, motions, rows, _w_dec, encoders = setup
    cfg, encoder_path, _w = encoders[RELEASE]
    motion = motions[0]  # joints and SMPL: protocol 3
    port = free_port()
    options = StreamOptions(address=f"tcp://127.0.0.1:{port}", protocol=3, wait_for_subscriber=True, loop=False)
    publisher = threading.Thread(target=stream_motions, args=([motion] * 3, options), daemon=True)
    publisher.start()
    states = root / "states_stream.csv"
    write_states(states, [StateRow(r.tick, "", r.state) for r in rows[:40]])
    log = root / "stream_log.npz"
    result = CliRunner().invoke(app, [
        "deploy", "--input", f"zmq://127.0.0.1:{port}", "--policy", str(root / "decoder.onnx"),
        "--encoder", str(encoder_path), "--obs-config", str(RELEASE), "--replay-states", str(states),
        "--log", str(log), "--record", "--record-dir", str(root / "rec"), "--input-timeout", "30"])
    publisher.join(timeout=30)
    assert result.exit_code == 0, result.output
    assert "messages merged" in result.output
    got = dict(np.load(log))
    assert len(got["frame"]) == 40 and got["playing"].all()
    assert set(got["encoder_mode"]) == {2}  # protocol 3: the SMPL mode
    # encoder input: smpl_joints_10frame_step1 holds SMPL rows of the motion, in order
    names = [t.name for t in cfg.encoder.observations]
    first = sum(t.dimension for t in cfg.encoder.observations[:names.index("smpl_joints_10frame_step1")])
    flat = motion.smpl_joint.reshape(motion.frames, 72)
    for i in range(40):
        window = got["encoder_input"][i, first:first + 720].reshape(10, 72)
        found = [int(np.argmin(np.abs(flat - w).max(axis=1))) for w in window]
        for w, f in zip(window, found, strict=True):
            np.testing.assert_allclose(w, flat[f], atol=1e-5)
        assert found == sorted(found)
    folders = list((root / "rec" / "recorded_motion").glob("*/streamed_*"))
    assert len(folders) == 1
    take = load_motion(folders[0])
    assert take.body_indexes == [0] and take.frames == 40
    assert take.smpl_joint is not None and take.smpl_pose is not None
    idx = [int(np.argmin(np.abs(motion.joint_pos - jp).max(axis=1))) for jp in take.joint_pos]
    np.testing.assert_allclose(take.joint_pos, motion.joint_pos[idx], atol=1e-8)
    np.testing.assert_allclose(take.smpl_joint, motion.smpl_joint[idx], atol=1e-8)
    np.testing.assert_allclose(take.body_quat[:, 0], motion.body_quat[idx, 0], atol=1e-8)
    assert not take.body_pos.any()


def test_compliance_keys_move_each_arm_by_a_tenth_within_0_and_half():
    from motionref.runtime.policy import TrackingPolicy
    from motionref.sim.deploy import DeployLog, DeployRuntime
    from tests.runtime.test_released_stack import Linear

    motions = dataset()
    cfg = load_observation_config(RELEASE)
    policy = TrackingPolicy(motions, cfg, Linear("decoder", np.zeros((29, 994))), Linear("encoder", np.zeros((64, 1762))),
                            encoder_mode="teleop", compliance=(0.2, 0.3, 0.0))
    runtime = DeployRuntime(motions, policy, log=DeployLog())
    state = RobotState.of([1, 0, 0, 0], np.zeros(3), np.zeros(29), np.zeros(29))
    expected = []
    left, right = 0.2, 0.3
    for keys, dl, dr in (("", 0, 0), ("g", 0.1, 0), ("GG", 0.2, 0), ("h", -0.1, 0), ("b", 0, 0.1), ("vvvvvv", 0, -0.6)):
        left = min(max(left + dl, 0), 0.5)
        right = min(max(right + dr, 0), 0.5)
        expected.append((left, right, 0.0))
        assert runtime.control_tick(keys, state) is not None
    assert expected[-1] == pytest.approx((0.4, 0.0, 0.0))
    assert policy.compliance == pytest.approx(expected[-1])
    # the terms read it: vr_3point_compliance computed by the policy's own observation computers
    from motionref.runtime.observations import compute_term, parse_observation

    state_now = runtime.player.tick(state.imu_quat)
    for computer in (policy._decoder_motion, *policy._computers.values()):
        value = compute_term(parse_observation("vr_3point_compliance"), computer._arrays[0], state_now, None,
                             computer.compliance)
        np.testing.assert_allclose(value, [0.4, 0.0, 0.0])
