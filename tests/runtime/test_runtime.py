"""Playback runtime: state machine, observation terms, sessions, g1_debug stream, recorder, play."""

from __future__ import annotations

import contextlib
import math
import time
import warnings
from dataclasses import replace
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionref import Motion
from motionref.io import load_dataset
from motionref.runtime import (
    HEADING_STEP,
    ObservationComputer,
    ObservationDataError,
    Player,
    Recorder,
    SessionFormatError,
    SessionRow,
    UnknownKeyWarning,
    UnknownObservationError,
    compute_observation,
    parse_observation,
    read_session,
    registered_observations,
    run_session,
    window_frames,
    write_session,
)
from motionref.runtime.observations import LOWERBODY_COLUMNS, WRIST_COLUMNS
from motionref.runtime.session import SESSION_HEADER, parse_session

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
FIXTURE_DATASET = SHARED / "fixtures" / "sonic_pkl" / "expected_output"
RUNTIME_FIXTURE = SHARED / "fixtures" / "runtime"
STATE_KEYS = ("motion_index", "frame", "playing")

needs_shared = pytest.mark.skipif(
    not (RUNTIME_FIXTURE / "expected.npz").exists(), reason="shared fixtures absent"
)


# ---- helpers -------------------------------------------------------------------------------------
def make_motion(name: str, frames: int, *, seed: int = 0, quats: bool = True, bodies: int = 2) -> Motion:
    rng = np.random.default_rng(seed)
    body_quat = None
    if quats:
        body_quat = Rotation.random(frames * bodies, random_state=seed).as_quat()[:, [3, 0, 1, 2]]
        body_quat = body_quat.reshape(frames, bodies, 4)
    return Motion(
        name=name,
        joint_pos=rng.normal(size=(frames, 29)),
        joint_vel=rng.normal(size=(frames, 29)),
        body_pos=rng.normal(size=(frames, bodies, 3)) + np.array([0.0, 0.0, 0.8]),
        body_quat=body_quat,
        body_lin_vel=rng.normal(size=(frames, bodies, 3)),
        body_ang_vel=rng.normal(size=(frames, bodies, 3)),
        body_indexes=list(range(bodies)),
    )


def random_quat(rng: np.random.Generator) -> tuple[float, float, float, float]:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q)  # type: ignore[return-value]


IDENT = (1.0, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def fixture_motions() -> list[Motion]:
    if not FIXTURE_DATASET.exists():
        pytest.skip("shared fixtures absent")
    return load_dataset(FIXTURE_DATASET)


@pytest.fixture
def motions() -> list[Motion]:
    return [make_motion("a", 12, seed=1), make_motion("b", 7, seed=2), make_motion("c", 9, seed=3)]


# ---- fixture reproduction -----------------------------------------------------------------------
@needs_shared
def test_fixture_session_reproduced(fixture_motions):
    expected = np.load(RUNTIME_FIXTURE / "expected.npz")
    names = [k for k in expected.files if k not in STATE_KEYS]
    assert len(names) == 13
    rows = read_session(RUNTIME_FIXTURE / "session.csv")
    got = run_session(fixture_motions, rows, names)
    assert set(got) == set(expected.files)
    for key in STATE_KEYS:
        assert got[key].dtype == expected[key].dtype
        np.testing.assert_array_equal(got[key], expected[key], err_msg=key)
    for name in names:
        assert got[name].shape == expected[name].shape, name
        assert parse_observation(name).dimension == expected[name].shape[1]
        np.testing.assert_allclose(got[name], expected[name], rtol=0, atol=1e-6, err_msg=name)


@needs_shared
def test_fixture_session_is_upper_case_and_single_key():
    rows = read_session(RUNTIME_FIXTURE / "session.csv")
    keys = [r.keys for r in rows if r.keys]
    assert keys and all(len(k) == 1 and k.isupper() for k in keys)


@needs_shared
def test_fixture_observations_derive_per_motion_arrays_once(fixture_motions):
    """The hot path's behaviour: per-motion arrays are derived on first use and reused by every
    later tick (the per-tick time is measured by ``benchmarks/bench_runtime.py``, not here)."""
    expected = np.load(RUNTIME_FIXTURE / "expected.npz")
    names = [k for k in expected.files if k not in STATE_KEYS]
    rows = read_session(RUNTIME_FIXTURE / "session.csv")
    computer = ObservationComputer(fixture_motions, names)

    def run() -> list[np.ndarray]:
        player = Player(fixture_motions)
        out = []
        for row in rows:
            player.press(row.keys)
            out.append(computer.compute_vector(player.tick(row.base_quat)).copy())
        return out

    def derived() -> dict[tuple[int, object], int]:
        cache = {}
        for index, arrays in enumerate(computer._arrays):
            cache.update({(index, key): id(a) for key, a in arrays._joint.items()})
            cache.update({(index, attr): id(getattr(arrays, attr)) for attr in ("_root_z", "_root_mats")
                          if getattr(arrays, attr) is not None})
        return cache

    first = run()
    cached = derived()
    assert cached  # the session used derived arrays
    second = run()
    assert derived() == cached  # the same array objects: nothing derived again
    assert all(v.shape == (computer.total_dimension,) and np.isfinite(v).all() for v in first)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


# ---- keys ---------------------------------------------------------------------------------------
def test_initial_state(motions):
    p = Player(motions)
    assert (p.motion_index, p.frame, p.playing, p.reinit_heading) == (0, 0, False, True)


def test_key_t_starts_from_current_frame(motions):
    p = Player(motions)
    s = p.tick(IDENT)
    assert (s.frame, s.playing) == (0, False)
    assert p.frame == 0  # not playing: no advance
    p.press("T")
    s = p.tick(IDENT)
    assert (s.frame, s.playing) == (0, True)
    assert p.frame == 1
    p.press("T")  # already playing: no effect
    s = p.tick(IDENT)
    assert (s.frame, s.playing) == (1, True)


def test_key_r_stops_rewinds_and_reinits(motions):
    rng = np.random.default_rng(5)
    p = Player(motions)
    p.press("T")
    for _ in range(4):
        p.tick(IDENT)
    p.press("R")
    assert (p.frame, p.playing, p.reinit_heading) == (0, False, True)
    q = random_quat(rng)
    s = p.tick(q)
    assert s.init_base_quat == q
    assert (s.frame, s.playing) == (0, False)


@pytest.mark.parametrize("key,step", [("N", 1), ("P", -1)])
def test_keys_n_p_cycle_motions(motions, key, step):
    p = Player(motions)
    p.press("T")
    p.tick(IDENT)
    seen = []
    for _ in range(len(motions) + 1):
        p.press(key)
        assert (p.frame, p.playing, p.reinit_heading) == (0, False, True)
        seen.append(p.motion_index)
    assert seen == [(step * (i + 1)) % len(motions) for i in range(len(motions) + 1)]
    s = p.tick(IDENT)
    assert s.motion_name == motions[s.motion_index].name
    assert s.num_frames == motions[s.motion_index].frames


def test_keys_q_e_nudge_delta_heading(motions):
    p = Player(motions)
    p.tick(IDENT)  # consumes the initial reinit
    p.press("Q")
    p.press("Q")
    p.press("E")
    s = p.tick(IDENT)
    assert s.delta_heading == pytest.approx(HEADING_STEP)
    assert HEADING_STEP == pytest.approx(math.pi / 12)
    p.press("E")
    p.press("E")
    assert p.tick(IDENT).delta_heading == pytest.approx(-HEADING_STEP)


def test_key_i_reinitialises_heading_at_current_frame(motions):
    rng = np.random.default_rng(7)
    p = Player(motions)
    p.press("Q")  # reset to 0 by the initial reinit
    first = p.tick(random_quat(rng))
    assert first.delta_heading == 0.0
    p.press("T")
    for _ in range(3):
        p.tick(random_quat(rng))
    p.press("Q")
    assert p.tick(random_quat(rng)).delta_heading == pytest.approx(HEADING_STEP)
    p.press("I")
    q = random_quat(rng)
    s = p.tick(q)
    assert s.frame == 4
    assert s.init_base_quat == q
    assert s.delta_heading == 0.0
    np.testing.assert_array_equal(s.init_ref_root_quat, motions[0].root_quat[4])


def test_frame_zero_always_refreshes_reference_root(motions):
    p = Player(motions)
    s = p.tick(IDENT)
    np.testing.assert_array_equal(s.init_ref_root_quat, motions[0].root_quat[0])


def test_key_o_requests_exit_and_session_stops(motions):
    p = Player(motions)
    p.press("O")
    assert p.exit_requested
    rows = [SessionRow(i, "T" if i == 1 else ("O" if i == 4 else ""), IDENT) for i in range(8)]
    out = run_session(motions, rows, ["motion_joint_positions"])
    assert len(out["frame"]) == 4


def test_keys_case_insensitive(motions):
    upper, lower = Player(motions), Player(motions)
    script = "TQNTEPIR"
    for ch in script:
        assert upper.press(ch) and lower.press(ch.lower())
        a, b = upper.tick(IDENT), lower.tick(IDENT)
        assert (a.motion_index, a.frame, a.playing, a.delta_heading) == (
            b.motion_index,
            b.frame,
            b.playing,
            b.delta_heading,
        )


def test_unknown_key_ignored_with_one_warning(motions):
    p = Player(motions)
    with pytest.warns(UnknownKeyWarning, match="'x'"):
        assert p.press("x") is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert p.press("x") is False  # same character: no second warning
        assert p.press("t") is True
    assert p.playing
    with pytest.warns(UnknownKeyWarning):
        p.press("?")


def test_multiple_keys_in_one_press(motions):
    p = Player(motions)
    p.press("NT")
    s = p.tick(IDENT)
    assert (s.motion_index, s.playing) == (1, True)


# ---- completion and rewind ----------------------------------------------------------------------
def test_completion_rewinds_and_reinitialises(motions):
    rng = np.random.default_rng(3)
    p = Player(motions)
    p.press("N")  # motion b, 7 frames
    T = motions[1].frames
    p.press("T")
    states = [p.tick(random_quat(rng)) for _ in range(T)]
    assert [s.frame for s in states] == list(range(T))
    assert all(s.playing for s in states)
    assert [s.completed for s in states] == [False] * (T - 1) + [True]
    assert (p.frame, p.playing, p.reinit_heading) == (0, False, True)
    q = random_quat(rng)
    s = p.tick(q)
    assert (s.frame, s.playing, s.init_base_quat, s.motion_index) == (0, False, q, 1)


# ---- observation names ----------------------------------------------------------------------------
def test_parse_names_and_dimensions():
    cases = {
        "motion_joint_positions": ("joint_positions", 1, 1, 29),
        "motion_joint_velocities_3frame_step1": ("joint_velocities", 3, 1, 87),
        "motion_joint_positions_5frame_step5": ("joint_positions", 5, 5, 145),
        "motion_joint_positions_lowerbody_10frame_step5": ("joint_positions", 10, 5, 120),
        "motion_joint_positions_wrists_2frame_step1": ("joint_positions", 2, 1, 12),
        "motion_joint_positions_wrists_4frame_step1": ("joint_positions", 4, 1, 24),
        "motion_root_z_position_10frame_step1": ("root_z_position", 10, 1, 10),
        "motion_anchor_orientation": ("anchor_orientation", 1, 1, 6),
        "motion_anchor_orientation_heading_10frame_step5": ("anchor_orientation", 10, 5, 60),
        "motion_anchor_orientation_refheading_10frame_step1": ("anchor_orientation", 10, 1, 60),
    }
    for name, (quantity, n, k, dim) in cases.items():
        spec = parse_observation(name)
        assert (spec.quantity, spec.frames, spec.step, spec.dimension) == (quantity, n, k, dim), name
    assert parse_observation("motion_joint_velocities_lowerbody_10frame_step1").columns == LOWERBODY_COLUMNS
    assert parse_observation("motion_joint_positions_wrists_10frame_step1").columns == WRIST_COLUMNS
    assert parse_observation("motion_anchor_orientation_heading").anchor_mode == "heading"
    assert parse_observation("motion_anchor_orientation_10frame_step5").anchor_mode == "plain"
    assert parse_observation("motion_root_z_position").anchor_mode is None


def test_every_registered_name_parses():
    names = registered_observations()
    assert len(names) == len(set(names)) > 30
    for name in names:
        spec = parse_observation(name)
        assert spec.name == name and spec.dimension == spec.frames * spec.per_frame


@pytest.mark.parametrize(
    "name",
    [
        "motion_joint_positions_7frame_step3",
        "motion_joint_positions_1frame_step1",
        "motion_root_z_position_lowerbody_10frame_step1",
        "motion_anchor_orientation_wrists",
        "base_angular_velocity",
        "motion_joint_positions ",
        "",
    ],
)
def test_unknown_observation_lists_known_names(name):
    with pytest.raises(UnknownObservationError) as info:
        parse_observation(name)
    assert isinstance(info.value, ValueError)
    message = str(info.value)
    assert repr(name) in message
    assert "motion_joint_positions_10frame_step5" in message
    assert "motion_anchor_orientation_refheading_10frame_step5" in message


def test_computer_rejects_unknown_and_duplicate_names(motions):
    with pytest.raises(UnknownObservationError):
        ObservationComputer(motions, ["motion_joint_positions", "nope"])
    with pytest.raises(ValueError, match="repeated"):
        ObservationComputer(motions, ["motion_joint_positions", "motion_joint_positions"])


# ---- windows --------------------------------------------------------------------------------------
def test_window_frames():
    assert window_frames(3, True, 50, 4, 5).tolist() == [3, 8, 13, 18]
    assert window_frames(3, False, 50, 4, 5).tolist() == [3, 3, 3, 3]
    assert window_frames(45, True, 50, 4, 2).tolist() == [45, 47, 49, 49]


def test_window_clamps_at_end_of_motion(motions):
    m = motions[0]
    T = m.frames
    p = Player(motions)
    p.press("T")
    for _ in range(T - 2):
        p.tick(IDENT)
    state = p.tick(IDENT)
    assert state.frame == T - 2 and state.playing
    pos = compute_observation("motion_joint_positions_10frame_step5", m, state).reshape(10, 29)
    np.testing.assert_array_equal(pos[0], m.joint_pos[T - 2])
    np.testing.assert_array_equal(pos[1:], np.repeat(m.joint_pos[T - 1][None], 9, axis=0))
    z = compute_observation("motion_root_z_position_3frame_step1", m, state)
    np.testing.assert_array_equal(z, m.body_pos[[T - 2, T - 1, T - 1], 0, 2])
    wrists = compute_observation("motion_joint_positions_wrists_2frame_step1", m, state).reshape(2, 6)
    np.testing.assert_array_equal(wrists, m.joint_pos[[T - 2, T - 1]][:, list(WRIST_COLUMNS)])


def test_not_playing_window_holds_frame_and_zero_velocities(motions):
    m = motions[0]
    p = Player(motions)
    p.press("T")
    for _ in range(3):
        p.tick(IDENT)
    p.press("R")
    paused = p.tick(IDENT)
    assert not paused.playing
    for name in ("motion_joint_velocities", "motion_joint_velocities_10frame_step5",
                 "motion_joint_velocities_lowerbody_10frame_step1"):
        value = compute_observation(name, m, paused)
        assert value.shape == (parse_observation(name).dimension,)
        assert not value.any(), name
    pos = compute_observation("motion_joint_positions_3frame_step1", m, paused).reshape(3, 29)
    np.testing.assert_array_equal(pos, np.repeat(m.joint_pos[paused.frame][None], 3, axis=0))
    p.press("T")
    playing = p.tick(IDENT)
    vel = compute_observation("motion_joint_velocities_lowerbody_10frame_step1", m, playing).reshape(10, 12)
    np.testing.assert_array_equal(vel, m.joint_vel[:10][:, list(LOWERBODY_COLUMNS)])


# ---- anchor orientation vs an independent computation ----------------------------------------------
def _rot(q) -> Rotation:
    q = np.asarray(q, dtype=np.float64)
    return Rotation.from_quat(q[[1, 2, 3, 0]])


def _yaw(r: Rotation) -> Rotation:
    fwd = r.apply([1.0, 0.0, 0.0])
    return Rotation.from_euler("z", math.atan2(fwd[1], fwd[0]))


def _expected_anchor(motion: Motion, state, mode: str, frames: int, step: int) -> np.ndarray:
    apply = _yaw(_rot(state.init_base_quat)) * _yaw(_rot(state.init_ref_root_quat)).inv()
    apply = Rotation.from_euler("z", state.delta_heading) * apply
    T = motion.frames
    if state.playing:
        idx = [min(state.frame + i * step, T - 1) for i in range(frames)]
    else:
        idx = [state.frame] * frames
    if mode == "plain":
        left = _rot(state.base_quat)
    elif mode == "heading":
        left = _yaw(_rot(state.base_quat))
    else:
        left = _yaw(apply * _rot(motion.root_quat[min(state.frame, T - 1)]))
    out = []
    for f in idx:
        m = (left.inv() * apply * _rot(motion.root_quat[f])).as_matrix()
        out.append(m[:, :2].reshape(-1))
    return np.concatenate(out)


@pytest.mark.parametrize("mode", ["plain", "heading", "refheading"])
def test_anchor_modes_match_scipy(motions, mode):
    rng = np.random.default_rng(11)
    infix = "" if mode == "plain" else f"_{mode}"
    names = [f"motion_anchor_orientation{infix}", f"motion_anchor_orientation{infix}_10frame_step1",
             f"motion_anchor_orientation{infix}_10frame_step5"]
    computer = ObservationComputer(motions, names)
    p = Player(motions)
    script = ["", "T", "", "Q", "", "E", "E", "", "I", "", "N", "T", "", "Q", "", "", "R", "", "T"]
    checked = 0
    for keys in script * 2:
        p.press(keys)
        state = p.tick(random_quat(rng))
        values = computer.compute(state)
        motion = motions[state.motion_index]
        for name in names:
            spec = parse_observation(name)
            want = _expected_anchor(motion, state, mode, spec.frames, spec.step)
            np.testing.assert_allclose(values[name], want, atol=1e-12, err_msg=f"{name} tick {state.tick}")
            checked += 1
    assert checked == len(script) * 2 * 3


def test_plain_anchor_is_identity_when_robot_matches_reference(motions):
    """With the base exactly at the aligned reference root, the plain term is the identity."""
    rng = np.random.default_rng(8)
    m = motions[0]
    p = Player(motions)
    p.press("T")
    for _ in range(3):
        state = p.tick(random_quat(rng))
    aligned = _rot(state.apply_quat) * _rot(m.root_quat[state.frame])
    x, y, z, w = aligned.as_quat()
    value = compute_observation("motion_anchor_orientation", m, replace(state, base_quat=(w, x, y, z)))
    np.testing.assert_allclose(value, [1, 0, 0, 1, 0, 0], atol=1e-12)


# ---- motions without data ----------------------------------------------------------------------------
def test_anchor_without_body_quat_names_the_motion():
    motions = [make_motion("has_quat", 5, seed=1), make_motion("no_quat_motion", 5, seed=2, quats=False)]
    p = Player(motions)
    p.press("N")
    state = p.tick(IDENT)  # the player itself runs without body_quat
    assert state.apply_quat is None and state.init_ref_root_quat is None
    computer = ObservationComputer(motions, ["motion_joint_positions", "motion_anchor_orientation_10frame_step5"])
    with pytest.raises(ObservationDataError, match="no_quat_motion") as info:
        computer.compute(state)
    assert "body_quat" in str(info.value)
    with pytest.raises(ObservationDataError, match="no_quat_motion"):
        computer.check()
    only_joints = ObservationComputer(motions, ["motion_joint_positions"])
    only_joints.check()
    np.testing.assert_array_equal(only_joints.compute(state)["motion_joint_positions"], motions[1].joint_pos[0])


# ---- sessions ------------------------------------------------------------------------------------
def test_session_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    rows = [SessionRow(i, k, random_quat(rng)) for i, k in enumerate(["", "T", "", "Q", "N", ""])]
    path = tmp_path / "s.csv"
    write_session(path, rows)
    text = path.read_text()
    assert text.splitlines()[0] == ",".join(SESSION_HEADER)
    back = read_session(path)
    assert [(r.tick, r.keys) for r in back] == [(r.tick, r.keys) for r in rows]
    np.testing.assert_allclose([r.base_quat for r in back], [r.base_quat for r in rows], atol=5e-10)


@pytest.mark.parametrize(
    "text",
    [
        "",
        "tick,key,base_qw,base_qx,base_qy,base_qz\n0,,1,0,0,0\n",
        "tick,keys,qw,qx,qy,qz\n",
        "0,,1,0,0,0\n",
        "tick, keys, base_qw, base_qx, base_qy, base_qz\n",
        "tick,keys,base_qw,base_qx,base_qy,base_qz,extra\n",
    ],
)
def test_session_wrong_header_states_expected(tmp_path, text):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(SessionFormatError) as info:
        read_session(path)
    assert "tick,keys,base_qw,base_qx,base_qy,base_qz" in str(info.value)
    assert str(path) in str(info.value)


def test_session_bad_rows():
    header = ",".join(SESSION_HEADER) + "\n"
    with pytest.raises(SessionFormatError, match=":2:"):
        parse_session(header + "0,,1,0,0\n")
    with pytest.raises(SessionFormatError, match=":3:"):
        parse_session(header + "0,,1,0,0,0\nx,,1,0,0,0\n")
    with pytest.raises(SessionFormatError, match="non-finite"):
        parse_session(header + "0,,nan,0,0,0\n")
    assert parse_session(header + "0,T,1,0,0,0\n\n")[0].keys == "T"


# ---- g1_debug stream ------------------------------------------------------------------------------
def test_zmq_loopback_50_messages(motions):
    zmq = pytest.importorskip("zmq")
    from motionref.robot.g1 import JOINT_NAMES_ISAACLAB, JOINT_NAMES_MUJOCO
    from motionref.runtime.stream import DebugPublisher, decode_message

    il_index = {name: i for i, name in enumerate(JOINT_NAMES_ISAACLAB)}
    ctx = zmq.Context()
    pub = DebugPublisher("tcp://127.0.0.1:*", context=ctx)
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"g1_debug")
    sub.setsockopt(zmq.LINGER, 0)
    sub.connect(pub.endpoint)
    try:
        player = Player(motions)
        player.press("T")
        # PUB/SUB joins asynchronously: publish until the subscriber is connected
        warm = player.tick(IDENT)
        deadline = time.monotonic() + 5.0
        while not sub.poll(20):
            pub.publish(motions[warm.motion_index], warm)
            assert time.monotonic() < deadline, "subscriber never connected"
        while sub.poll(50):
            sub.recv()
        rng = np.random.default_rng(4)
        received = []
        for i in range(50):
            if i == 20:
                player.press("N")
                player.press("T")
            if i == 35:
                player.press("Q")
            state = player.tick(random_quat(rng))
            time.sleep(0.005)  # paced like the loop (20 ms), a bit faster; the stack's HWM is 10
            assert pub.publish(motions[state.motion_index], state)
            assert sub.poll(2000), f"message {i} not received"
            frame = sub.recv()
            assert frame.startswith(b"g1_debug")
            assert not sub.getsockopt(zmq.RCVMORE)  # single-part: topic + payload
            received.append((state, decode_message(frame)))
    finally:
        sub.close()
        pub.close()
        ctx.term()
    assert [msg["index"] for _, msg in received] == [s.tick for s, _ in received]
    sizes = {"base_trans_target": 3, "base_quat_target": 4, "body_q_target": 29,
             "base_trans_measured": 3, "base_quat_measured": 4, "body_q_measured": 29}
    for state, msg in received:
        for key, size in sizes.items():
            assert len(msg[key]) == size and all(isinstance(v, float) for v in msg[key]), key
        motion = motions[state.motion_index]
        q_il = motion.joint_pos[state.frame]
        np.testing.assert_array_equal(msg["body_q_target"], [q_il[il_index[n]] for n in JOINT_NAMES_MUJOCO])
        np.testing.assert_array_equal(msg["base_quat_measured"], state.base_quat)
        apply = _rot(state.apply_quat)
        want_q = (apply * _rot(motion.root_quat[state.frame])).as_quat()
        got_q = np.asarray(msg["base_quat_target"])
        assert abs(abs(np.dot(got_q[[1, 2, 3, 0]], want_q)) - 1.0) < 1e-12
        np.testing.assert_allclose(msg["base_trans_target"], apply.apply(motion.body_pos[state.frame, 0]), atol=1e-12)
        assert msg["frame"] == state.frame and msg["playing"] == state.playing


def test_stream_address_forms():
    from motionref.runtime.stream import normalize_address

    assert normalize_address("5557") == "tcp://*:5557"
    assert normalize_address(":5557") == "tcp://*:5557"
    assert normalize_address("localhost:5557") == "tcp://localhost:5557"
    assert normalize_address("ipc:///tmp/x") == "ipc:///tmp/x"
    with pytest.raises(ValueError):
        normalize_address("nonsense")


# ---- recorder ------------------------------------------------------------------------------------
def _numbers(path: Path) -> np.ndarray:
    return np.loadtxt(path, skiprows=1, delimiter=",", ndmin=2)


def test_recorder_writes_takes_in_stack_layout(tmp_path, motions):
    clock = iter([datetime(2025, 3, 4, 10, 11, 12), datetime(2025, 3, 4, 10, 11, 12)])
    rec = Recorder(tmp_path, clock=lambda: next(clock))
    p = Player(motions)
    played = []

    def run(keys: str = "") -> None:
        p.press(keys)
        state = p.tick(IDENT)
        rec.record(motions[state.motion_index], state)
        if state.playing:
            played.append((state.motion_index, state.frame))

    run()
    run("T")
    for _ in range(4):
        run()
    run("R")  # ends take 1 (frames 0..4 of motion a)
    run("N")
    run("T")
    for _ in range(motions[1].frames + 2):
        run()  # take 2 runs to completion
    saved = rec.close()
    assert len(saved) == 2
    day = tmp_path / "recorded_motion" / "20250304"
    assert saved == [day / "a_101112", day / "b_101112"]
    assert sorted(p.name for p in day.iterdir()) == ["a_101112", "b_101112"]  # no temp folders left
    first = saved[0]
    for name in ("joint_pos", "joint_vel", "body_pos", "body_quat", "body_lin_vel", "body_ang_vel"):
        assert (first / f"{name}.csv").exists(), name
    lines = (first / "joint_pos.csv").read_text().splitlines()
    assert lines[0].split(",")[:2] == ["joint_0", "joint_1"]
    assert all(len(cell.split(".")[1]) == 9 for cell in lines[1].split(","))
    np.testing.assert_allclose(_numbers(first / "joint_pos.csv"), motions[0].joint_pos[:5], atol=5e-10)
    quat = _numbers(first / "body_quat.csv").reshape(5, -1, 4)
    np.testing.assert_allclose(quat, motions[0].body_quat[:5], atol=5e-10)
    meta = (first / "metadata.txt").read_text().splitlines()
    assert meta[meta.index("Body part indexes:") + 1] == "[0]"
    assert any(line.strip() == "Total timesteps: 5" for line in meta)
    second = _numbers(saved[1] / "joint_pos.csv")
    assert len(second) == motions[1].frames
    assert [f for i, f in played if i == 1] == list(range(motions[1].frames))


def test_recorder_unique_names_and_root_only(tmp_path, motions):
    stamp = datetime(2025, 1, 2, 3, 4, 5)
    rec = Recorder(tmp_path, bodies="root", clock=lambda: stamp)
    p = Player(motions)
    for keys in ["T", "", "R", "T", "", "R"]:
        p.press(keys)
        state = p.tick(IDENT)
        rec.record(motions[0], state)
    saved = rec.close()
    assert [s.name for s in saved] == ["a_030405", "a_030405_2"]
    assert _numbers(saved[0] / "body_pos.csv").shape == (2, 3)


# ---- play (headless) ----------------------------------------------------------------------------------
@needs_shared
def test_play_headless_logs_and_records_input(tmp_path, fixture_motions):
    from motionref.runtime.play import PlayOptions, play

    expected = np.load(RUNTIME_FIXTURE / "expected.npz")
    names = [k for k in expected.files if k not in STATE_KEYS]
    log = tmp_path / "obs.npz"
    recorded = tmp_path / "input.csv"
    options = PlayOptions(
        playback_input=RUNTIME_FIXTURE / "session.csv",
        observations=",".join(names),
        log_observations=log,
        record_input=recorded,
        record=True,
        record_dir=tmp_path / "ref",
    )
    messages = MessageLog()
    result = play(FIXTURE_DATASET, options, motions=fixture_motions, reporter=messages)
    assert not result.interrupted and result.jitter is None
    assert result.ticks == len(read_session(RUNTIME_FIXTURE / "session.csv"))
    assert messages.lines[0].startswith(f"replayed {result.ticks} ticks in ")
    assert messages.lines[1:] == [f"observations logged to {log}", *(f"recorded {f}" for f in result.recorded),
                                  f"input recorded to {recorded}"]
    got = np.load(log)
    assert set(got.files) == set(expected.files)
    for key in expected.files:
        np.testing.assert_allclose(got[key], expected[key], atol=1e-6, err_msg=key)
    original = read_session(RUNTIME_FIXTURE / "session.csv")
    again = read_session(recorded)
    assert [(r.tick, r.keys) for r in again] == [(r.tick, r.keys) for r in original]
    np.testing.assert_allclose([r.base_quat for r in again], [r.base_quat for r in original], atol=1e-12)
    takes = sorted((tmp_path / "ref" / "recorded_motion").glob("*/*"))
    assert takes and all((t / "metadata.txt").exists() for t in takes)


def test_play_usage_errors(tmp_path, motions):
    from motionref.errors import InputError, UsageError
    from motionref.runtime.play import PlayOptions, play

    bad = tmp_path / "bad.csv"
    bad.write_text("t,k\n")
    with pytest.raises(InputError, match="tick,keys,base_qw,base_qx,base_qy,base_qz"):
        play(tmp_path, PlayOptions(playback_input=bad), motions=motions)
    good = tmp_path / "good.csv"
    write_session(good, [SessionRow(0, "T", IDENT)])
    with pytest.raises(UsageError, match="unknown observation 'nope'"):
        play(tmp_path, PlayOptions(playback_input=good, observations="nope"), motions=motions)
    with pytest.raises(UsageError, match="--base-quat must be 4 numbers"):
        play(tmp_path, PlayOptions(playback_input=good, base_quat="1,0,0"), motions=motions)
    no_quat = [make_motion("a", 5), make_motion("flat_motion", 5, quats=False)]
    options = PlayOptions(playback_input=good, observations="motion_anchor_orientation", record_input=tmp_path / "in.csv")
    with pytest.raises(InputError, match="flat_motion"):
        play(tmp_path, options, motions=no_quat)
    assert not (tmp_path / "in.csv").exists()


def test_play_stream_headless(tmp_path, motions):
    zmq = pytest.importorskip("zmq")
    from motionref.errors import UsageError
    from motionref.runtime.play import PlayOptions, play

    session = tmp_path / "s.csv"
    write_session(session, [SessionRow(i, "T" if i == 0 else "", IDENT) for i in range(5)])
    messages = MessageLog()
    result = play(tmp_path, PlayOptions(playback_input=session, zmq_out="tcp://127.0.0.1:*"), motions=motions,
                  reporter=messages)
    assert result.ticks == 5 and not result.interrupted
    assert messages.lines[0].startswith("publishing g1_debug on tcp://127.0.0.1:")
    assert messages.lines[1].startswith("replayed 5 ticks")
    # a port already bound is a usage error, not a crash
    ctx = zmq.Context.instance()
    taken = ctx.socket(zmq.PUB)
    taken.bind("tcp://127.0.0.1:*")
    try:
        address = taken.getsockopt(zmq.LAST_ENDPOINT).decode()
        with pytest.raises(UsageError, match=f"--zmq-out {address}: "):
            play(tmp_path, PlayOptions(playback_input=session, zmq_out=address), motions=motions)
    finally:
        taken.close()


class MessageLog:
    """A `motionref.runtime.play.Reporter` that keeps the messages (as plain text)."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def message(self, line) -> None:
        self.lines.append(str(line))

    @contextlib.contextmanager
    def status_line(self, first):
        yield lambda status: None


_PTY_CHILD = """
import sys, termios
import numpy as np
from motionref import Motion
from motionref.io import load_dataset
from motionref.cli.playback import ConsoleReporter
from motionref.runtime.play import PlayOptions, play
rng = np.random.default_rng(0)
q = np.tile([1.0, 0.0, 0.0, 0.0], (30, 1, 1))
motions = [Motion(name=n, joint_pos=rng.normal(size=(30, 29)), joint_vel=rng.normal(size=(30, 29)),
                  body_pos=rng.normal(size=(30, 1, 3)), body_quat=q) for n in ("m0", "m1")]
before = termios.tcgetattr(0)
print("READY", flush=True)
options = PlayOptions(log_observations=sys.argv[1], observations="motion_joint_positions")
result = play("unused", options, motions=motions, reporter=ConsoleReporter())
code = 130 if result.interrupted else 0
print("RESTORED" if termios.tcgetattr(0) == before else "NOT-RESTORED", "CODE", code, flush=True)
"""


@pytest.mark.parametrize("ending,code", [(b"o", 0), (b"\x03", 130)])
def test_play_interactive_in_a_pty(tmp_path, ending, code):
    """Keys reach the loop, O exits (0), Ctrl-C interrupts (130); the terminal is restored."""
    pty = pytest.importorskip("pty")
    import fcntl
    import os
    import select
    import subprocess
    import sys
    import termios

    master, slave = pty.openpty()
    log = tmp_path / "log.npz"

    def controlling_tty() -> None:  # so that Ctrl-C on the pty signals the child
        os.setsid()
        fcntl.ioctl(0, termios.TIOCSCTTY, 0)

    child = subprocess.Popen([sys.executable, "-c", _PTY_CHILD, str(log)], stdin=slave, stdout=slave,
                             stderr=slave, preexec_fn=controlling_tty)
    os.close(slave)
    output = b""

    def pump(until: bytes | None = None, seconds: float = 20.0) -> None:
        nonlocal output
        deadline = time.monotonic() + seconds
        while (until is None or until not in output) and time.monotonic() < deadline:
            if select.select([master], [], [], 0.05)[0]:
                try:
                    output += os.read(master, 65536)
                except OSError:  # the child closed the pty
                    break
        if until is not None:
            assert until in output, output.decode(errors="replace")[-2000:]

    try:
        pump(b"stopped")  # the live status line is up: the keyboard is in raw mode
        for key in (b"t", b"n"):
            os.write(master, key)
            pump(seconds=0.3)
        os.write(master, ending)
        pump(b"CODE")
        assert child.wait(timeout=20) == 0
        pump(seconds=0.5)  # the rest of the last line
    finally:
        if child.poll() is None:
            child.kill()
        os.close(master)
    text = output.decode(errors="replace")
    assert f"RESTORED CODE {code}" in text
    if code == 0:
        assert "tick jitter" in text
        got = np.load(log)
        assert got["playing"].any() and (got["motion_index"] == 1).any()


def test_pacer_realtime_is_best_effort_and_restored():
    import os

    from motionref.runtime.play import Pacer

    if not hasattr(os, "sched_getscheduler"):
        pytest.skip("no POSIX scheduling API")
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    pacer = Pacer(500.0, realtime=True)
    pacer.start()
    for _ in range(5):
        pacer.wait()
    pacer.stop()
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert not pacer.realtime_active and pacer.stats().ticks == 5


def test_scalar_quaternion_helpers_match_quat_module():
    from motionref import quat
    from motionref.runtime import _fastquat as fq

    rng = np.random.default_rng(21)
    for _ in range(50):
        a, b = random_quat(rng), random_quat(rng)
        np.testing.assert_allclose(fq.mul(a, b), quat.mul(np.array(a), np.array(b)), atol=1e-15)
        assert fq.heading(a) == pytest.approx(float(quat.heading(np.array(a))), abs=1e-12)
        assert fq.heading(tuple(3.0 * v for v in a)) == pytest.approx(fq.heading(a), abs=1e-12)
        np.testing.assert_allclose(fq.heading_quat(a), quat.heading_quat(np.array(a)), atol=1e-12)
        np.testing.assert_allclose(fq.to_matrix(a), quat.to_matrix(np.array(a)), atol=1e-15)
        v = rng.normal(size=3)
        np.testing.assert_allclose(fq.rotate(a, v), quat.rotate(np.array(a), v), atol=1e-12)
