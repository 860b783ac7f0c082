"""The PD simulation of the G1 (issue 7): physics setup, harnesses, tracking report, findings,
recording and determinism, ``play --sim``."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from motionref.datasets import BatchOptions
from motionref.io import load_dataset, load_motion, save_motion
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints
from motionref.robot.model import load_model
from motionref.runtime.play import PlayOptions
from motionref.runtime.session import SessionRow, write_session
from motionref.sim.play import play_sim
from motionref.sim.report import runs
from motionref.sim.simulate import SimOptions, record_trace, run_one, simulate_dataset
from motionref.sim.simulator import (
    PHYSICS_DT,
    SUBSTEPS,
    Simulator,
    prepare_model,
    rotation_vector,
    tilt_angle,
)
from motionref.validate import validate
from tests.conftest import shared_path

IL = g1.JOINT_NAMES_ISAACLAB.index


# ---- test motions ----------------------------------------------------------------------------------
def _still(seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    frames = int(round(seconds * 50))
    t = np.arange(frames) / 50.0
    root_pos = np.tile([0.0, 0.0, g1.STANDING_PELVIS_HEIGHT], (frames, 1))
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    joints = np.tile(g1.DEFAULT_JOINT_POS_ISAACLAB, (frames, 1))
    return t, root_pos, root_quat, joints


def _smooth_ramp(t: np.ndarray, duration: float) -> np.ndarray:
    u = np.clip(t / duration, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * u)


def stand_motion(seconds: float = 5.0) -> Motion:
    _, p, r, q = _still(seconds)
    return motion_from_root_and_joints("stand", p, r, q)


def wave_motion(seconds: float = 6.0) -> Motion:
    """Standing; the right arm rises (1.5 s) and the forearm waves at 1 Hz, ±0.3 rad."""
    t, p, r, q = _still(seconds)
    ramp = _smooth_ramp(t, 1.5)
    q[:, IL("right_shoulder_roll")] -= 1.0 * ramp
    q[:, IL("right_shoulder_pitch")] -= 0.6 * ramp
    q[:, IL("right_elbow")] += ramp * (0.3 * np.sin(2 * np.pi * t) - 0.3)
    return motion_from_root_and_joints("wave", p, r, q)


def hip_swing_motion(seconds: float = 3.0) -> Motion:
    """The left hip pitch swings ±1.2 rad at 3 Hz about its default angle."""
    t, p, r, q = _still(seconds)
    q[:, IL("left_hip_pitch")] += 1.2 * np.sin(2 * np.pi * 3.0 * t)
    return motion_from_root_and_joints("hip_swing", p, r, q)


def arm_through_torso_motion(seconds: float = 3.0) -> Motion:
    """The left arm swings inwards (shoulder roll to -1.5 rad) through the torso."""
    t, p, r, q = _still(seconds)
    q[:, IL("left_shoulder_roll")] += (-1.5 - 0.2) * _smooth_ramp(t, 1.5)
    return motion_from_root_and_joints("arm_in", p, r, q)


def _codes(report) -> set[str]:
    return {f.code for f in report.findings}


# ---- physics setup -----------------------------------------------------------------------------
def test_armature_is_set_on_a_model_without_it():
    model = load_model()
    model.dof_armature[:] = 0.0
    model, notes = prepare_model(model)
    sim = Simulator(model)
    for k, name in enumerate(g1.MJCF_JOINT_NAMES_MUJOCO):
        jid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert sim.model.dof_armature[sim.model.jnt_dofadr[jid]] == pytest.approx(g1.ARMATURE_MUJOCO[k])
    assert any("armature" in n for n in notes)
    assert sim.model.opt.timestep == PHYSICS_DT and SUBSTEPS == 4
    # doubled gains carry the doubled armature
    ankle = g1.JOINT_NAMES_MUJOCO.index("left_ankle_pitch")
    assert g1.ARMATURE_MUJOCO[ankle] == pytest.approx(2 * g1.MOTOR_ARMATURE["5020"])


def test_sonic_reference_model_lacks_armature_and_gets_it():
    path = shared_path("reference", "g1", "g1_29dof.xml")
    sim = Simulator(model_path=path)
    assert sim.notes and "29 joint" in sim.notes[0]
    np.testing.assert_allclose(sim.gains.effort_limit, g1.EFFORT_LIMIT_MUJOCO)
    report, _ = run_one(stand_motion(1.0), SimOptions(model_path=str(path)))
    assert not report.fell


def test_effort_limits_and_gains_come_from_the_stack_and_the_model():
    sim = Simulator()
    np.testing.assert_allclose(sim.gains.effort_limit, g1.EFFORT_LIMIT_MUJOCO)
    np.testing.assert_allclose(sim.gains.kp, g1.STIFFNESS_MUJOCO)
    np.testing.assert_allclose(sim.gains.kd, g1.DAMPING_MUJOCO)
    assert sim.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ACTUATION


def test_torque_is_pd_plus_bias_clipped_to_the_limit():
    sim = Simulator(harness="band", feedforward="bias")
    q0 = np.array(g1.DEFAULT_JOINT_POS_MUJOCO)
    sim.reset([0, 0, 1.0], [1, 0, 0, 0], q0)
    target = q0.copy()
    target[0] += 0.05  # small error: inside the limit
    target[3] += 3.0  # knee: far beyond what 139 N·m allows
    sim.command(target)
    mujoco.mj_step1(sim.model, sim.data)  # state and bias the first physics step sees
    bias = np.array(sim.data.qfrc_bias[6:])
    result = sim.tick()
    expected0 = g1.STIFFNESS_MUJOCO[0] * 0.05 + bias[0]
    assert result.max_abs_torque[0] >= abs(expected0) * 0.999
    assert result.max_abs_torque[3] == pytest.approx(g1.EFFORT_LIMIT_MUJOCO[3])
    assert result.saturated[3] and not result.saturated[0]
    assert np.all(result.max_abs_torque <= sim.gains.effort_limit + 1e-9)


def test_feedforward_none_is_pd_alone():
    motion = stand_motion(2.0)
    with_bias, _ = run_one(motion, SimOptions(harness="band", feedforward="bias"))
    without, _ = run_one(motion, SimOptions(harness="band", feedforward="none"))
    # hanging in the band, gravity on the arms and waist is only compensated by the feedforward
    assert with_bias.tracking_rmse_rad < 0.5 * without.tracking_rmse_rad


def test_rotation_helpers():
    half = math.sin(0.25)
    np.testing.assert_allclose(rotation_vector(np.array([math.cos(0.25), 0, 0, half])), [0, 0, 0.5], atol=1e-12)
    np.testing.assert_allclose(rotation_vector(np.array([-math.cos(0.25), 0, 0, -half])), [0, 0, 0.5], atol=1e-12)
    assert tilt_angle([math.cos(0.3), math.sin(0.3), 0, 0]) == pytest.approx(0.6)
    assert tilt_angle([math.cos(0.3), 0, 0, math.sin(0.3)]) == pytest.approx(0.0)


def test_runs_helper():
    assert runs(np.array([0, 1, 1, 0, 1], dtype=bool)) == [(1, 2), (4, 4)]
    assert runs(np.zeros(3, dtype=bool)) == []


# ---- acceptance: tracking, saturation, standing -----------------------------------------------------
def test_gentle_wave_tracks_with_the_reference_harness():
    report, _ = run_one(wave_motion(), SimOptions(harness="reference"))
    assert report.frames == 300
    assert report.tracking_rmse_rad < 0.05, report.tracking_rmse_rad
    assert report.findings == []
    assert not report.fell
    assert report.foot_contact_fraction == (1.0, 1.0)


def test_generated_wave_tracks_with_the_reference_harness():
    generate = pytest.importorskip("motionref.generate").generate
    report, _ = run_one(generate("wave"), SimOptions(harness="reference"))
    assert report.tracking_rmse_rad < 0.05
    assert report.findings == []


def test_fast_hip_swing_saturates_the_hip_pitch():
    report, _ = run_one(hip_swing_motion(), SimOptions(harness="reference"))
    saturation = [f for f in report.findings if f.code == "torque_saturation"]
    assert saturation and {f.subject for f in saturation} == {"left_hip_pitch"}
    for f in saturation:
        assert f.frames[1] - f.frames[0] + 1 > 5
    joint = {j.name: j for j in report.joints}["left_hip_pitch"]
    assert joint.max_torque == pytest.approx(88.0)
    assert joint.saturated_fraction > 0.2


def _height_and_tilt(trace) -> list[tuple[float, float, float]]:
    a = trace.arrays()
    rows = []
    for k in range(0, len(trace), 25):
        rows.append((k / 50.0, float(a["base_pos"][k, 2]), math.degrees(tilt_angle(a["base_quat"][k]))))
    return rows


def test_standing_on_pd_alone_without_harness(capsys):
    report, trace = run_one(stand_motion(5.0), SimOptions(harness="none"))
    rows = _height_and_tilt(trace)
    with capsys.disabled():
        print("\nPD alone, no harness, default pose (t s, pelvis z m, tilt deg):")
        print("  " + "  ".join(f"{t:.1f}:{z:.3f}/{tilt:.1f}" for t, z, tilt in rows))
    heights = trace.arrays()["base_pos"][:, 2]
    assert report.fell == bool(heights.min() < 0.4)
    assert ("fell" in _codes(report)) == report.fell
    if report.fell:
        fell = next(f for f in report.findings if f.code == "fell")
        assert fell.frames[0] == int(np.argmax(heights < 0.4)) and fell.frames[1] == 249
    # the first 0.5 s it still stands: the PD holds the pose while it starts to tip
    assert heights[:25].min() > 0.7


def test_standing_with_the_reference_harness_stays_upright():
    report, trace = run_one(stand_motion(5.0), SimOptions(harness="reference"))
    assert not report.fell and report.findings == []
    assert report.max_tilt_deg < 2.0
    assert report.min_pelvis_height > 0.72


def test_band_harness_hangs_the_robot():
    report, trace = run_one(stand_motion(2.0), SimOptions(harness="band"))
    heights = trace.arrays()["base_pos"][:, 2]
    assert heights[-1] == pytest.approx(1.0 - 35.0 * 9.81 / 10000.0, abs=0.03)
    assert report.foot_contact_fraction == (0.0, 0.0)


def test_arm_through_the_torso_is_a_self_collision():
    report, _ = run_one(arm_through_torso_motion(), SimOptions(harness="band"))
    collisions = [f for f in report.findings if f.code == "self_collision"]
    assert collisions
    assert any("torso_link" in f.message for f in collisions)
    assert all(f.subject is None for f in collisions)


def test_simulate_check_and_retarget_share_one_self_collision_threshold():
    # one threshold (1 cm of link overlap) and one pair rule: on the same poses the simulation's
    # probe and check's SelfCollisionChecker find the same pairs in every frame; what differs is
    # that simulate measures the simulated robot's poses (check and retarget the reference's)
    from motionref.retarget.quality import RetargetQuality
    from motionref.sim.contacts import PENETRATION
    from motionref.validate.physical import CheckLimits
    from motionref.validate.self_collision import SELF_COLLISION_DEPTH, SelfCollisionChecker

    assert PENETRATION == CheckLimits().self_collision_depth == SelfCollisionChecker().min_depth == SELF_COLLISION_DEPTH
    quality = RetargetQuality(**{name: 0 for name in RetargetQuality.__dataclass_fields__})
    assert "more than 1 cm" in quality.info()["quality_self_collision"]  # retarget's line names it
    motion = arm_through_torso_motion()
    report, trace = run_one(motion, SimOptions(harness="band"))
    a = trace.arrays()
    simulated = SelfCollisionChecker().run(g1.mujoco_to_isaaclab(a["q"]), a["base_pos"], a["base_quat"])
    by_checker = [{pair for pair, depth in simulated.depth.items() if depth[i] > 0} for i in range(len(a["q"]))]
    by_probe = [set(c.self_pairs) for c in trace.contacts]
    assert any(by_probe) and by_checker == by_probe
    reference = SelfCollisionChecker().run(motion.joint_pos, motion.root_pos, motion.root_quat)
    assert set(reference.depth) == set().union(*by_probe)
    assert all("more than 1 cm" in f.message for f in report.findings if f.code == "self_collision")


def test_json_has_exactly_the_documented_keys():
    report, _ = run_one(hip_swing_motion(1.0), SimOptions())
    data = report.to_json()
    assert set(data) == {"name", "frames", "tracking_rmse_rad", "joints", "findings", "fell"}
    assert len(data["joints"]) == 29
    assert set(data["joints"][0]) == {"name", "rmse_rad", "max_error_rad", "max_torque", "effort_limit",
                                      "saturated_fraction"}
    assert data["findings"] and set(data["findings"][0]) == {"code", "joint", "frames", "message"}
    assert len(data["findings"][0]["frames"]) == 2


# ---- recording and determinism -----------------------------------------------------------------------
def test_recorded_simulation_validates_and_replays_deterministically(tmp_path):
    motion = wave_motion(3.0)
    [(report, trace)] = simulate_dataset([motion], keep_traces=True)
    folder = record_trace(trace, motion, tmp_path)
    assert folder.parent.parent.name == "recorded_motion"
    [verdict] = validate(folder)
    assert verdict.ok, [str(f) for f in verdict.errors + verdict.warnings]
    recorded = load_motion(folder)
    assert recorded.frames == motion.frames
    assert recorded.body_indexes == g1.TRACKING_BODIES
    np.testing.assert_allclose(recorded.joint_pos, g1.mujoco_to_isaaclab(trace.arrays()["q"]), atol=1e-8)
    # a second run of the same motion reproduces the recorded joint trajectory
    [(_, again)] = simulate_dataset([motion], keep_traces=True)
    np.testing.assert_allclose(g1.mujoco_to_isaaclab(again.arrays()["q"]), recorded.joint_pos, atol=1e-6, rtol=0)


def test_parallel_jobs_give_the_same_reports():
    motions = [stand_motion(0.6), wave_motion(0.8), hip_swing_motion(0.6)]
    serial = [r.to_json() for r, _ in simulate_dataset(motions, batch=BatchOptions(jobs=1))]
    parallel = [r.to_json() for r, _ in simulate_dataset(motions, batch=BatchOptions(jobs=2))]
    assert serial == parallel


# ---- play --sim ------------------------------------------------------------------------------------------
def test_play_sim_session_replays_reproducibly(tmp_path):
    motions = [stand_motion(1.0), wave_motion(1.2)]
    rows = [SessionRow(i, {1: "T", 60: "N", 62: "T"}.get(i, ""), (1.0, 0.0, 0.0, 0.0)) for i in range(130)]
    write_session(tmp_path / "keys.csv", rows)
    runs_ = []
    for k in range(2):
        options = PlayOptions(playback_input=tmp_path / "keys.csv", record=True, record_dir=tmp_path / f"rec{k}",
                              record_input=tmp_path / f"in{k}.csv")
        result = play_sim("unused", options, motions=motions)
        assert result.ticks == 130 and not result.interrupted and len(result.recorded) == 2
        runs_.append(sorted((tmp_path / f"rec{k}").rglob("metadata.txt")))
    assert [p.parent.name.split("_")[0] for p in runs_[0]] == ["stand", "wave"]
    for a, b in zip(*runs_, strict=True):
        ma, mb = load_motion(a.parent), load_motion(b.parent)
        np.testing.assert_allclose(ma.joint_pos, mb.joint_pos, atol=1e-6, rtol=0)
        assert validate(a.parent)[0].ok
    # the recorded input carries the simulated base orientation, not the file's
    text = (tmp_path / "in0.csv").read_text().splitlines()
    assert text[0] == "tick,keys,base_qw,base_qx,base_qy,base_qz" and len(text) == 131
    assert text[2].split(",")[1] == "T"


def test_play_sim_publishes_measured_state():
    zmq = pytest.importorskip("zmq")
    import threading
    import time

    from motionref.runtime.stream import DebugPublisher, decode_message
    from motionref.sim.play import SimPlayback

    sub = zmq.Context.instance().socket(zmq.SUB)
    port = sub.bind_to_random_port("tcp://127.0.0.1")
    sub.setsockopt(zmq.SUBSCRIBE, b"g1_debug")
    got: list[dict] = []

    def listen() -> None:
        poller = zmq.Poller()
        poller.register(sub, zmq.POLLIN)
        deadline = time.time() + 5
        while time.time() < deadline and len(got) < 5:
            if poller.poll(100):
                got.append(decode_message(sub.recv()))

    thread = threading.Thread(target=listen)
    thread.start()
    publisher = DebugPublisher(f"tcp://127.0.0.1:{port}", bind=False)
    runtime = SimPlayback([wave_motion(1.0)], Simulator(), publisher=publisher)
    for tick in range(40):
        time.sleep(0.01)  # let the subscription reach the publisher
        runtime.step("T" if tick == 0 else "")
    publisher.close()
    thread.join()
    sub.close()
    assert got
    message = got[-1]
    assert len(message["body_q_measured"]) == 29 and len(message["body_q_target"]) == 29
    assert message["body_q_measured"] != message["body_q_target"]  # the simulated robot, not the reference
    assert 0.6 < message["base_trans_measured"][2] < 0.8


def test_simulated_dataset_roundtrip_through_disk(tmp_path):
    save_motion(wave_motion(1.0), tmp_path / "ds" / "wave")
    motions = load_dataset(tmp_path / "ds")
    [(report, _)] = simulate_dataset(motions)
    assert report.name == "wave" and report.frames == 50


def test_a_low_reference_is_followed_not_a_fall():
    """A pelvis below 0.4 m is a fall only when the reference's pelvis is well above it (a dancer
    sitting on the floor, LAFAN1 fallAndGetUp): the same trace judged against two references."""
    from motionref.sim.report import analyze

    _, trace = run_one(stand_motion(5.0), SimOptions(harness="none"))
    heights = trace.arrays()["base_pos"][:, 2]
    assert heights.min() < 0.4  # PD alone cannot keep it up: it ends on the floor
    frames = len(heights)
    assert analyze(trace, reference_pelvis_height=np.full(frames, 0.79)).fell
    lying = analyze(trace, reference_pelvis_height=heights + 0.05)  # the reference goes down too
    assert not lying.fell and "fell" not in _codes(lying)
    assert analyze(trace).fell  # no reference given: the absolute rule
