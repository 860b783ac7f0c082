"""sim2sim with an ONNX tracking policy (issue 11): config, robot-state terms, histories, encoder
modes, action mapping, the shared replay fixture, ``deploy --sim``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from motionref.cli import app
from motionref.motion import Motion
from motionref.robot import g1
from motionref.runtime.player import Player
from motionref.runtime.policy import PolicyModelError, TrackingPolicy, actions_to_targets
from motionref.runtime.policy_config import (
    PolicyConfigError,
    known_terms,
    load_observation_config,
    parse_observation_config,
    parse_term,
)
from motionref.runtime.robot_state import RobotState, StateHistory, entry_values, gravity_dir
from motionref.runtime.states_csv import STATES_HEADER, StatesFormatError, parse_states

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
POLICY = SHARED / "fixtures" / "policy"
DATASET = SHARED / "fixtures" / "sonic_pkl" / "expected_output"
needs_shared = pytest.mark.skipif(not (POLICY / "expected.npz").exists(), reason="shared fixtures absent")
runner = CliRunner()


def random_state(seed: int) -> RobotState:
    rng = np.random.default_rng(seed)
    quat = Rotation.random(random_state=seed).as_quat()[[3, 0, 1, 2]]
    return RobotState.of(quat, rng.normal(size=3), rng.normal(size=29), rng.normal(size=29))


class FakeModel:
    """A stand-in for an ONNX model: output k = sum of the inputs + k."""

    def __init__(self, role: str, input_size: int, output_size: int) -> None:
        self.role, self.path = role, Path(f"<{role}>")
        self.input_size, self.output_size = input_size, output_size
        self.inputs: list[np.ndarray] = []

    def run(self, values: np.ndarray) -> np.ndarray:
        self.inputs.append(np.array(values))
        return float(np.sum(values)) + np.arange(self.output_size, dtype=np.float64) * 1e-3


def make_motion(name: str, frames: int = 20, *, quats: bool = True) -> Motion:
    rng = np.random.default_rng(len(name))
    body_quat = None
    if quats:
        body_quat = Rotation.random(frames, random_state=3).as_quat()[:, [3, 0, 1, 2]].reshape(frames, 1, 4)
    return Motion(name=name, joint_pos=rng.normal(size=(frames, 29)), joint_vel=rng.normal(size=(frames, 29)),
                  body_pos=rng.normal(size=(frames, 1, 3)), body_quat=body_quat, body_indexes=[0])


# ---- robot-state terms -----------------------------------------------------------------------------
def test_base_angular_velocity_is_the_gyro():
    s = random_state(1)
    np.testing.assert_array_equal(entry_values(s, np.zeros(29))["base_angular_velocity"], s.gyro)


def test_body_joint_positions_are_isaaclab_angles_minus_default():
    s = random_state(2)
    got = entry_values(s, np.zeros(29))["body_joint_positions"]
    for i, name in enumerate(g1.JOINT_NAMES_ISAACLAB):
        k = g1.JOINT_NAMES_MUJOCO.index(name)
        assert got[i] == pytest.approx(s.q[k] - g1.DEFAULT_JOINT_POS_ISAACLAB[i])
    # the default pose reads zeros
    default = RobotState.of([1, 0, 0, 0], np.zeros(3), g1.DEFAULT_JOINT_POS_MUJOCO, np.zeros(29))
    np.testing.assert_allclose(entry_values(default, np.zeros(29))["body_joint_positions"], 0, atol=1e-15)


def test_body_joint_velocities_are_in_isaaclab_order():
    s = random_state(3)
    np.testing.assert_array_equal(entry_values(s, np.zeros(29))["body_joint_velocities"], g1.mujoco_to_isaaclab(s.dq))


def test_last_actions_are_the_previous_raw_action():
    a = np.arange(29.0)
    np.testing.assert_array_equal(entry_values(random_state(4), a)["last_actions"], a)


def test_gravity_dir_rotates_down_into_the_pelvis_frame():
    np.testing.assert_allclose(gravity_dir(np.array([1.0, 0, 0, 0])), [0, 0, -1])
    for seed in range(5):
        q = Rotation.random(random_state=seed)
        wxyz = q.as_quat()[[3, 0, 1, 2]]
        expected = q.inv().apply([0.0, 0.0, -1.0])
        np.testing.assert_allclose(gravity_dir(wxyz), expected, atol=1e-12)
    # not normalised: the formula is used as is (a zero quaternion gives +Z)
    np.testing.assert_allclose(gravity_dir(np.zeros(4)), [0, 0, 1])
    np.testing.assert_allclose(gravity_dir(np.array([2.0, 0, 0, 0])), [0, 0, -7])


# ---- histories ------------------------------------------------------------------------------------
def test_history_pads_the_missing_oldest_slots_with_zero_entries():
    h = StateHistory(10)
    s = random_state(5)
    h.push(s, np.zeros(29))
    grav = h.history("gravity_dir", 10).reshape(10, 3)
    np.testing.assert_array_equal(grav[:9], np.tile([0.0, 0.0, 1.0], (9, 1)))  # padded: quaternion (0,0,0,0)
    np.testing.assert_allclose(grav[9], gravity_dir(s.imu_quat))
    pos = h.history("body_joint_positions", 10).reshape(10, 29)
    np.testing.assert_array_equal(pos[:9], 0.0)  # the default pose
    for term in ("base_angular_velocity", "body_joint_velocities", "last_actions"):
        rows = h.history(term, 10).reshape(10, -1)
        np.testing.assert_array_equal(rows[:9], 0.0)
    assert h.history("base_angular_velocity", 4).shape == (12,)


def test_history_is_oldest_first_and_actions_lag_one_tick():
    h = StateHistory(4)
    actions = [np.full(29, float(k)) for k in range(7)]
    last = np.zeros(29)
    for k in range(6):
        h.push(random_state(k), last)
        last = actions[k]
    gyro = h.history("base_angular_velocity", 4).reshape(4, 3)
    for slot, k in enumerate(range(2, 6)):
        np.testing.assert_array_equal(gyro[slot], random_state(k).gyro)
    acts = h.history("last_actions", 4).reshape(4, 29)[:, 0]
    # at tick 5 the action history is [a(1) .. a(4)]
    np.testing.assert_array_equal(acts, [1.0, 2.0, 3.0, 4.0])


# ---- config ------------------------------------------------------------------------------------------
def _config(decoder: list[str], encoder: list[str] | None = None, modes: list[dict] | None = None) -> dict:
    data: dict = {"observations": [{"name": n, "enabled": True} for n in decoder]}
    if encoder is not None:
        data["encoder"] = {"dimension": 8, "use_fp16": False,
                           "encoder_observations": [{"name": n, "enabled": True} for n in encoder],
                           "encoder_modes": modes or []}
    return data


def test_term_dimensions():
    assert parse_term("his_base_angular_velocity_10frame_step1", 64).dimension == 30
    assert parse_term("his_body_joint_positions_4frame_step1", 64).dimension == 116
    assert parse_term("his_gravity_dir_10frame_step1", 64).dimension == 30
    assert parse_term("token_state", 64).dimension == 64
    assert parse_term("encoder_mode_4", 64).dimension == 4
    assert parse_term("motion_anchor_orientation_10frame_step5", 64).dimension == 60
    assert parse_term("last_actions", 64).dimension == 29


def test_release_layout_is_994_values():
    cfg = parse_observation_config(_config(
        ["token_state", "his_base_angular_velocity_10frame_step1", "his_body_joint_positions_10frame_step1",
         "his_body_joint_velocities_10frame_step1", "his_last_actions_10frame_step1", "his_gravity_dir_10frame_step1"],
        ["encoder_mode_4"], [{"name": "g1", "mode_id": 0, "required_observations": ["encoder_mode_4"]}]))
    assert cfg.input_dimension - 8 + 64 == 994
    assert cfg.history_frames == 10


def test_unknown_term_is_refused_listing_the_known_ones():
    with pytest.raises(PolicyConfigError) as info:
        parse_observation_config(_config(["his_base_angular_velocity_7frame_step1"]))
    message = str(info.value)
    assert "his_base_angular_velocity_7frame_step1" in message
    for name in ("his_gravity_dir_10frame_step1", "motion_joint_positions_10frame_step5", "token_state"):
        assert name in message
    assert set(known_terms()) >= {"gravity_dir", "encoder_mode", "encoder_mode_4"}


def test_disabled_terms_do_not_count_and_token_state_needs_an_encoder():
    data = _config(["gravity_dir"])
    data["observations"].append({"name": "bogus_term", "enabled": False})
    assert [t.name for t in parse_observation_config(data).observations] == ["gravity_dir"]
    with pytest.raises(PolicyConfigError, match="no encoder section"):
        parse_observation_config(_config(["token_state"]))
    with pytest.raises(PolicyConfigError, match="which the enabled encoder_observations do not include"):
        parse_observation_config(_config(["token_state"], ["encoder_mode_4"],
                                         [{"name": "g1", "mode_id": 0, "required_observations": ["gravity_dir"]}]))


@needs_shared
def test_config_whose_terms_do_not_add_up_is_refused_naming_each_term(tmp_path):
    data = yaml.safe_load((POLICY / "observation_config.yaml").read_text())
    data["observations"][5]["enabled"] = False  # drop his_gravity_dir_10frame_step1: 994 -> 964
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(PolicyModelError) as info:
        TrackingPolicy([], load_observation_config(path), POLICY / "decoder.onnx", POLICY / "encoder.onnx")
    message = str(info.value)
    for line in ("token_state: 64", "his_base_angular_velocity_10frame_step1: 30",
                 "his_body_joint_positions_10frame_step1: 290", "his_last_actions_10frame_step1: 290",
                 "total: 964"):
        assert line in message
    assert "takes 994" in message
    result = runner.invoke(app, ["deploy", str(DATASET), "--policy", str(POLICY / "decoder.onnx"),
                                 "--encoder", str(POLICY / "encoder.onnx"), "--obs-config", str(path),
                                 "--replay-states", str(POLICY / "states.csv")])
    assert result.exit_code == 2 and "his_last_actions_10frame_step1: 290" in result.output
    assert "Traceback" not in result.output


# ---- encoder modes --------------------------------------------------------------------------------
def _mode_policy(motions: list[Motion]) -> tuple[TrackingPolicy, FakeModel]:
    cfg = parse_observation_config(_config(
        ["token_state", "gravity_dir"],
        ["encoder_mode_4", "motion_anchor_orientation", "motion_root_z_position", "motion_joint_positions"],
        [{"name": "full", "mode_id": 0,
          "required_observations": ["encoder_mode_4", "motion_anchor_orientation", "motion_joint_positions"]},
         {"name": "joints", "mode_id": 2, "required_observations": ["encoder_mode_4", "motion_joint_positions"]}]))
    encoder = FakeModel("encoder", 4 + 6 + 1 + 29, 8)
    policy = TrackingPolicy(motions, cfg, FakeModel("decoder", 8 + 3, 29), encoder)
    return policy, encoder


def test_encoder_mode_falls_back_when_a_required_term_fails():
    motions = [make_motion("a_full"), make_motion("b_no_quat", quats=False)]
    policy, encoder = _mode_policy(motions)
    player = Player(motions, warn_unknown_keys=False)
    robot = random_state(0)
    step = policy.step(player.tick([1, 0, 0, 0]), robot)
    assert step.encoder_mode == 0
    enc = step.encoder_input
    np.testing.assert_array_equal(enc[:4], [0, 0, 0, 0])
    assert np.any(enc[4:10] != 0)  # anchor filled in mode 0
    assert enc[10] == 0.0  # root z is not required by any mode: stays zero
    player.press("N")
    step = policy.step(player.tick([1, 0, 0, 0]), robot)
    assert step.encoder_mode == 2 and policy.encoder_mode_of(1) == 2
    enc = step.encoder_input
    np.testing.assert_array_equal(enc[:4], [2, 0, 0, 0])  # the mode id, not one-hot
    np.testing.assert_array_equal(enc[4:11], 0.0)  # anchor and root z not filled
    np.testing.assert_allclose(enc[11:], motions[1].joint_pos[0].astype(np.float32))
    # the first motion keeps mode 0
    player.press("P")
    assert policy.step(player.tick([1, 0, 0, 0]), robot).encoder_mode == 0
    # the token is the encoder's output of this tick, fed to the decoder first
    np.testing.assert_allclose(policy.decoder.inputs[-1][:8], encoder.run(encoder.inputs[-1]).astype(np.float32))


def test_every_motion_starts_in_mode_0():
    motions = [make_motion("a"), make_motion("b")]
    policy, _ = _mode_policy(motions)
    assert [policy.encoder_mode_of(i) for i in range(2)] == [0, 0]


# ---- actions ------------------------------------------------------------------------------------------
def test_action_to_target_mapping():
    np.testing.assert_allclose(actions_to_targets(np.zeros(29)), g1.DEFAULT_JOINT_POS_MUJOCO)
    for il in (0, 13, 23, 28):  # left hip pitch, left ankle pitch, left wrist roll, right wrist yaw
        action = np.zeros(29)
        action[il] = 1.0
        target = actions_to_targets(action)
        mj = g1.JOINT_NAMES_MUJOCO.index(g1.JOINT_NAMES_ISAACLAB[il])
        delta = target - np.array(g1.DEFAULT_JOINT_POS_MUJOCO)
        assert np.count_nonzero(delta) == 1 and delta[mj] == pytest.approx(g1.ACTION_SCALE_MUJOCO[mj])
    # hip pitch: 0.25 * 139 / (0.025101925 * (20 pi)^2); ankle: 0.25 * 25 / (0.003609725 * (20 pi)^2)
    w2 = (2 * math.pi * 10) ** 2
    assert g1.ACTION_SCALE_MUJOCO[0] == pytest.approx(0.25 * 139 / (0.025101925 * w2))
    assert g1.ACTION_SCALE_MUJOCO[4] == pytest.approx(0.25 * 25 / (0.003609725 * w2))
    big = np.full(29, 100.0)  # no clipping
    assert np.all(np.abs(actions_to_targets(big)) > 3)


# ---- states CSV ----------------------------------------------------------------------------------
def test_states_csv_header_and_rows():
    row = ["0", "T", "1", "0", "0", "0", "0.1", "0.2", "0.3"] + ["0.5"] * 29 + ["0.25"] * 29
    rows = parse_states(",".join(STATES_HEADER) + "\n" + ",".join(row) + "\n")
    assert rows[0].keys == "T" and rows[0].state.q[0] == 0.5 and rows[0].state.dq[28] == 0.25
    with pytest.raises(StatesFormatError, match="header"):
        parse_states("tick,keys\n0,T\n")
    with pytest.raises(StatesFormatError, match="expected 67 cells"):
        parse_states(",".join(STATES_HEADER) + "\n0,T,1\n")


# ---- the shared fixture ------------------------------------------------------------------------------
@needs_shared
def test_replayed_states_reproduce_the_fixture(tmp_path):
    out = tmp_path / "log.npz"
    result = runner.invoke(app, ["deploy", str(DATASET), "--policy", str(POLICY / "decoder.onnx"),
                                 "--encoder", str(POLICY / "encoder.onnx"),
                                 "--obs-config", str(POLICY / "observation_config.yaml"),
                                 "--replay-states", str(POLICY / "states.csv"), "--log", str(out)])
    assert result.exit_code == 0, result.output
    assert "tracking summary" in result.output
    got, expected = np.load(out), np.load(POLICY / "expected.npz")
    assert set(got.files) == set(expected.files) | {"encoder_mode"}  # issue 21: the per-tick mode
    np.testing.assert_array_equal(got["encoder_mode"], 0)  # the fixture's config has mode g1 only
    for key in ("motion_index", "frame", "playing"):
        np.testing.assert_array_equal(got[key], expected[key])
    for key in ("encoder_input", "policy_input", "action", "q_target"):
        assert got[key].shape == expected[key].shape
        np.testing.assert_allclose(got[key], expected[key], atol=1e-5, rtol=0)


@needs_shared
def test_deploy_sim_runs_the_fixture_models_10_s_headless(tmp_path):
    out = tmp_path / "sim.npz"
    result = runner.invoke(app, ["deploy", str(DATASET), "--policy", str(POLICY / "decoder.onnx"),
                                 "--encoder", str(POLICY / "encoder.onnx"),
                                 "--obs-config", str(POLICY / "observation_config.yaml"),
                                 "--sim", "--seconds", "10", "--autoplay", "--log", str(out),
                                 "--record", "--record-dir", str(tmp_path / "ref")])
    assert result.exit_code == 0, result.output
    assert "tracking summary:" in result.output and "mean joint error" in result.output
    assert "max root drift" in result.output and "falls" in result.output
    log = np.load(out)
    if "safety stop" not in result.output:
        assert len(log["frame"]) == 500
    assert log["policy_input"].shape[1] == 994 and log["encoder_input"].shape[1] == 654
    assert log["playing"].any()


@needs_shared
def test_deploy_sim_band_hangs_and_stops_on_fast_joints(tmp_path):
    from motionref.io import load_dataset
    from motionref.sim.deploy import DeployRuntime, SimDeploy
    from motionref.sim.simulator import Simulator

    motions = load_dataset(DATASET)
    policy = TrackingPolicy(motions, POLICY / "observation_config.yaml", POLICY / "decoder.onnx",
                            POLICY / "encoder.onnx")
    runtime = DeployRuntime(motions, policy, autoplay=True)
    sim = Simulator(harness="band", feedforward="none")
    driver = SimDeploy(runtime, sim)
    for _ in range(driver.ramp_ticks):
        driver.tick()
    # after the ramp the robot hangs in the band, in the default pose
    assert sim.base_pos[2] > 0.9
    legs = slice(0, 12)  # (PD alone cannot hold the torso up: the waist pitch sags)
    np.testing.assert_allclose(sim.q[legs], np.array(g1.DEFAULT_JOINT_POS_MUJOCO)[legs], atol=0.05)
    driver.tick("9")  # the band key drops the robot
    assert sim.harness == "none"
    driver.tick("9")  # and catches it again
    assert sim.harness == "band"
    sim.data.qvel[6] = 50.0  # a joint far above 35 rad/s
    driver.tick()
    assert driver.stopped and "rad/s" in runtime.summary.safety_stop
    ticks = driver.control_ticks
    driver.tick()
    assert driver.control_ticks == ticks  # the policy no longer runs


def test_deploy_needs_states_or_sim(tmp_path):
    (tmp_path / "ds").mkdir()
    (tmp_path / "p.onnx").write_text("x")
    (tmp_path / "c.yaml").write_text("observations: []\n")
    result = runner.invoke(app, ["deploy", str(tmp_path / "ds"), "--policy", str(tmp_path / "p.onnx"),
                                 "--obs-config", str(tmp_path / "c.yaml")])
    assert result.exit_code == 2
    assert "--replay-states" in result.output


@needs_shared
def test_deploy_sim_headless_needs_seconds_or_autoplay():
    result = runner.invoke(app, ["deploy", str(DATASET), "--policy", str(POLICY / "decoder.onnx"),
                                 "--encoder", str(POLICY / "encoder.onnx"),
                                 "--obs-config", str(POLICY / "observation_config.yaml"), "--sim"])
    assert result.exit_code == 2
    assert "--seconds" in result.output
