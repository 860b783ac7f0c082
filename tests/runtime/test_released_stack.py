"""The released SONIC stack term for term (issue 21): the 76 registered names, the three released
observation configs, encoder modes with the stack's fallback, VR points from the motion, SMPL rows.

Values are checked against `Stack`, a small reference written here from
``../shared/reference/OBSERVATIONS_EXTRA.md``, ``RUNTIME_BEHAVIOR.md`` and ``POLICY_BEHAVIOR.md``
(scipy rotations, its own tick state machine), not against the code under test.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from motionref.cli import app
from motionref.motion import Motion
from motionref.robot import g1
from motionref.runtime.observations import ObservationComputer, ObservationDataError, compute_term
from motionref.runtime.player import Player
from motionref.runtime.policy import PolicyInputError, TrackingPolicy
from motionref.runtime.policy_config import (
    PolicyConfigError,
    known_terms,
    load_observation_config,
    parse_term,
)
from motionref.runtime.robot_state import RobotState
from motionref.runtime.states_csv import STATES_HEADER, StateRow
from motionref.sim.deploy import DeployLog, DeployRuntime, run_replay

CONFIGS = Path(__file__).parent / "released_configs"
RELEASE = CONFIGS / "release_observation_config.yaml"
LOW_LATENCY = CONFIGS / "release_observation_config_low_latency.yaml"
V1_1 = CONFIGS / "sonic_v1_1_observation_config.yaml"
TRAINING = CONFIGS / "release_observation_config_sonic_release.yaml"
runner = CliRunner()

# OBSERVATIONS_EXTRA.md section 1: the new names and their dimensions
NEW_DIMS = {
    "motion_joint_velocities_wrists_10frame_step1": 60, "smpl_joints": 72, "smpl_joints_2frame_step1": 144,
    "smpl_joints_4frame_step1": 288, "smpl_joints_5frame_step5": 360, "smpl_joints_10frame_step1": 720,
    "smpl_joints_10frame_step5": 720, "smpl_joints_lower_10frame_step1": 270, "smpl_pose": 63,
    "smpl_pose_5frame_step5": 315, "smpl_pose_10frame_step1": 630, "smpl_pose_10frame_step5": 630,
    "smpl_elbow_wrist_poses_10frame_step1": 120, "smpl_root_z_10frame_step1": 10,
    "smpl_anchor_orientation_2frame_step1": 12, "smpl_anchor_orientation_4frame_step1": 24,
    "smpl_anchor_orientation_10frame_step1": 60, "smpl_anchor_orientation_heading_2frame_step1": 12,
    "smpl_anchor_orientation_heading_10frame_step1": 60, "smpl_anchor_orientation_refheading_2frame_step1": 12,
    "smpl_anchor_orientation_refheading_10frame_step1": 60, "heading_diff_robot_ref": 6,
    "vr_3point_local_target": 9, "vr_3point_local_target_compliant": 9, "vr_3point_local_orn_target": 12,
    "vr_3point_compliance": 3, "vr_5point_local_target": 15, "vr_5point_local_orn_target": 20,
}


# ---- registry and configs -------------------------------------------------------------------------------
def test_the_registry_has_the_stacks_76_names_with_its_dimensions():
    names = known_terms()
    assert len(names) == len(set(names)) == 76
    for name, dim in NEW_DIMS.items():
        assert parse_term(name, 64).dimension == dim, name
    assert "encoder_index" not in names
    assert "motion_anchor_orientation_3frame_step1" not in names  # the stack has no 3-frame anchor


@pytest.mark.parametrize(("path", "encoder", "modes"), [
    (RELEASE, 1762, [644, 271, 844]), (LOW_LATENCY, 1247, [644, 271, 340]), (V1_1, 1751, [644, 271, 844])])
def test_the_released_configs_parse_with_their_totals(path, encoder, modes):
    cfg = load_observation_config(path)
    assert cfg.input_dimension == 994
    assert cfg.encoder is not None and cfg.encoder.input_dimension == encoder
    dims = {t.name: t.dimension for t in cfg.encoder.observations}
    assert [sum(dims[r] for r in m.required) for m in cfg.encoder.modes] == modes


def test_a_term_the_stack_does_not_register_is_refused_with_its_name():
    with pytest.raises(PolicyConfigError, match="'encoder_index'"):
        load_observation_config(TRAINING)


def test_deploy_exits_2_naming_the_unknown_term(tmp_path):
    dataset = tmp_path / "ds"
    (dataset / "m").mkdir(parents=True)
    (dataset / "m" / "joint_pos.csv").write_text("j0\n0\n")
    for name in ("d.onnx", "e.onnx"):
        (tmp_path / name).write_text("x")
    (tmp_path / "s.csv").write_text(",".join(STATES_HEADER) + "\n")
    result = runner.invoke(app, ["deploy", str(dataset), "--policy", str(tmp_path / "d.onnx"), "--encoder",
                                 str(tmp_path / "e.onnx"), "--obs-config", str(TRAINING),
                                 "--replay-states", str(tmp_path / "s.csv")])
    assert result.exit_code == 2
    assert "encoder_index" in result.output and "Traceback" not in result.output


def test_observations_command_lists_every_term_with_its_dimension():
    result = runner.invoke(app, ["observations"])
    assert result.exit_code == 0
    rows = dict(line.split() for line in result.output.strip().splitlines())
    assert len(rows) == 76
    assert rows["smpl_joints_10frame_step1"] == "720" and rows["vr_5point_local_orn_target"] == "20"


# ---- the reference -------------------------------------------------------------------------------------
def R(q) -> Rotation:  # noqa: N802 - (w, x, y, z) -> scipy rotation (unit quaternions here)
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def wxyz(r: Rotation) -> np.ndarray:
    x, y, z, w = r.as_quat()
    return np.array([w, x, y, z])


def hamilton(a, b) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def yaw_rot(q) -> Rotation:
    m = R(q).as_matrix()
    return Rotation.from_euler("z", math.atan2(m[1, 0], m[0, 0]))


def six(r: Rotation) -> np.ndarray:
    m = r.as_matrix()
    return np.array([m[0, 0], m[0, 1], m[1, 0], m[1, 1], m[2, 0], m[2, 1]])


LOWER = [0, 3, 6, 9, 13, 17, 1, 4, 7, 10, 14, 18]
WRISTS = [23, 24, 25, 26, 27, 28]
VR3_DEFAULT = [.0903, .1615, -.2411, .1280, -.1522, -.2461, .0241, -.0081, .4028]
VR3_ORN_DEFAULT = [.7295, .3145, .5533, -.2506, .7320, -.2639, .5395, .3217, .9991, .011, .0402, -.0002]


class Stack:
    """The stack's keyboard playback, heading, mode choice and the release config's terms."""

    def __init__(self, motions, cfg, start_modes):
        self.m, self.cfg = motions, cfg
        self.index, self.frame, self.playing = 0, 0, False
        self.reinit, self.delta = True, 0.0
        self.init_base = self.init_ref = None
        self.mode = list(start_modes)
        self.hist: list[tuple] = []
        self.last = np.zeros(29)
        self.compliance = (0.5, 0.5, 0.0)

    def keys(self, keys):
        for k in keys:
            n = len(self.m)
            if k == "T":
                self.playing = True
            elif k in "RNP":
                if k == "N":
                    self.index = (self.index + 1) % n
                if k == "P":
                    self.index = (self.index - 1) % n
                self.playing, self.frame, self.reinit = False, 0, True
            elif k == "Q":
                self.delta += math.pi / 12
            elif k == "E":
                self.delta -= math.pi / 12
            elif k == "I":
                self.reinit = True

    def win(self, n, k):
        t = self.m[self.index].frames
        return [min(self.frame + i * k, t - 1) if self.playing else self.frame for i in range(n)]

    def term(self, name, base):
        mo = self.m[self.index]
        t = mo.frames
        parts = name.split("_")
        n, k = 1, 1
        if "frame" in parts[-2]:
            n, k = int(parts[-2][:-5]), int(parts[-1][4:])
        f = self.win(n, k)
        if name.startswith("motion_joint"):
            data = mo.joint_pos if "positions" in name else mo.joint_vel
            cols = LOWER if "lowerbody" in name else WRISTS if "wrists" in name else list(range(29))
            if data is None:
                raise LookupError("no joints")
            if "velocities" in name and not self.playing:
                return np.zeros(n * len(cols))
            return data[f][:, cols].reshape(-1)
        if "root_z" in name:
            return mo.body_pos[f, 0, 2]
        if "anchor" in name:
            if mo.body_quat is None:
                raise LookupError("no body_quat")
            apply = yaw_rot(self.init_base) * yaw_rot(self.init_ref).inv()
            if self.delta != 0:
                apply = Rotation.from_euler("z", self.delta) * apply
            left = R(base) if "heading" not in name else yaw_rot(base)
            if "refheading" in name:
                left = yaw_rot(wxyz(apply * R(mo.body_quat[min(self.frame, t - 1), 0])))
            return np.concatenate([six(left.inv() * apply * R(mo.body_quat[fi, 0])) for fi in f])
        if name.startswith("smpl_joints"):
            if mo.smpl_joint is None or mo.smpl_joint.shape[1] != 24:
                raise LookupError("no SMPL joints")  # motionref refuses rows the stack would misread
            cols = [0, 1, 2, 4, 5, 7, 8, 10, 11] if "lower" in name else list(range(24))
            return mo.smpl_joint[f][:, cols].reshape(-1)
        if name.startswith("smpl_pose") or name.startswith("smpl_elbow"):
            if mo.smpl_pose is None:
                raise LookupError("no SMPL poses")
            cols = [17, 18, 19, 20] if "elbow" in name else list(range(21))
            return mo.smpl_pose[f][:, cols].reshape(-1)
        if name == "heading_diff_robot_ref":
            if mo.body_quat is None:
                raise LookupError("no body_quat")
            apply = yaw_rot(self.init_base) * yaw_rot(self.init_ref).inv()
            if self.delta != 0:
                apply = Rotation.from_euler("z", self.delta) * apply
            ref = yaw_rot(wxyz(apply * R(mo.body_quat[min(self.frame, t - 1), 0])))
            return six(yaw_rot(base).inv() * ref)
        if name == "vr_3point_compliance":
            return np.clip(np.array(self.compliance, dtype=float), 0, 0.5)
        if name.startswith("vr_"):
            five = name.startswith("vr_5")
            want = (28, 29, 0, 18, 19) if five else (28, 29, 9)
            offsets = [(0, 0, 0)] * 5 if five else [(0.18, -0.025, 0), (0.18, 0.025, 0), (0, 0, 0.35)]
            idx = mo.body_indexes or []
            if not all(b in idx for b in want):
                if five:
                    return np.array(VR3_DEFAULT[:6] + [0] * 9 if "orn" not in name else VR3_ORN_DEFAULT + [1, 0, 0, 0] * 2)
                return np.array(VR3_DEFAULT if "orn" not in name else VR3_ORN_DEFAULT)
            fr = self.frame % t
            s = [idx.index(b) for b in want]
            q0, p0 = R(mo.body_quat[fr, 0]), mo.body_pos[fr, 0]
            out = []
            for i, off in zip(s, offsets, strict=True):
                qi = R(mo.body_quat[fr, i])
                if "orn" in name:
                    out.append(hamilton(mo.body_quat[fr, 0] * [1, -1, -1, -1], mo.body_quat[fr, i]))
                else:
                    out.append(q0.inv().apply(mo.body_pos[fr, i] + qi.apply(off) - p0))
            return np.concatenate(out)
        raise AssertionError(name)

    def robot(self, name, state):
        entries = self.hist[-10:]
        pad = 10 - len(entries)
        field = name[4:-len("_10frame_step1")]
        rows = []
        for _ in range(pad):
            rows.append(np.array([0, 0, 1.0]) if field == "gravity_dir" else np.zeros(3 if field == "base_angular_velocity" else 29))
        for e in entries:
            rows.append(e[field])
        return np.concatenate(rows)

    def tick(self, keys, state, encoder, decoder):
        self.keys(keys)
        base = state.imu_quat
        self.hist.append({
            "base_angular_velocity": np.asarray(state.gyro),
            "body_joint_positions": np.asarray(state.q)[g1.MUJOCO_TO_ISAACLAB] - np.array(g1.DEFAULT_JOINT_POS_ISAACLAB),
            "body_joint_velocities": np.asarray(state.dq)[g1.MUJOCO_TO_ISAACLAB],
            "last_actions": self.last.copy(),
            "gravity_dir": R(base).inv().apply([0, 0, -1.0]),
        })
        self.heading(base)
        enc = self.cfg.encoder
        dims = [(t.name, t.dimension) for t in enc.observations]
        ids = [md.mode_id for md in enc.modes]
        cur = self.mode[self.index]
        vec = None
        for mid in [cur] + [i for i in ids if i != cur]:
            self.mode[self.index] = mid
            req = next(md.required for md in enc.modes if md.mode_id == mid)
            try:
                parts = []
                for name, dim in dims:
                    if name not in req:
                        parts.append(np.zeros(dim))
                    elif name == "encoder_mode_4":
                        parts.append(np.array([mid, 0, 0, 0.0]))
                    else:
                        parts.append(self.term(name, base))
                vec = np.concatenate(parts)
                break
            except LookupError:
                continue
        assert vec is not None
        enc_in = vec.astype(np.float32)
        token = encoder @ enc_in.astype(np.float64)
        pol = [token] + [self.robot(t.name, state) for t in self.cfg.observations[1:]]
        pol_in = np.concatenate(pol).astype(np.float32)
        action = decoder @ pol_in.astype(np.float64)
        self.last = action
        target = np.array(g1.DEFAULT_JOINT_POS_MUJOCO) + action[g1.ISAACLAB_TO_MUJOCO] * np.array(g1.ACTION_SCALE_MUJOCO)
        out = (enc_in, pol_in, action, target, self.mode[self.index])
        self.advance()
        return out

    def heading(self, base):
        mo = self.m[self.index]
        if self.reinit:
            self.init_base, self.delta, self.reinit = base, 0.0, False
            self.init_ref = None if mo.body_quat is None else mo.body_quat[self.frame, 0]
        if self.frame == 0 and mo.body_quat is not None:
            self.init_ref = mo.body_quat[0, 0]

    def advance(self):
        if self.playing:
            self.frame += 1
            if self.frame >= self.m[self.index].frames:
                self.playing, self.frame, self.reinit = False, 0, True


class Linear:
    def __init__(self, role, w):
        self.role, self.path, self.w = role, Path(f"<{role}>"), w
        self.output_size, self.input_size = w.shape

    def run(self, values):
        return self.w @ np.asarray(values, dtype=np.float64)


def rand_quats(n, seed):
    return Rotation.random(n, random_state=seed).as_quat()[:, [3, 0, 1, 2]]


def dataset() -> list[Motion]:
    rng = np.random.default_rng(7)
    t1, t2, t3 = 30, 25, 20
    smpl = Motion("a_smpl", joint_pos=rng.normal(size=(t1, 29)), joint_vel=rng.normal(size=(t1, 29)),
                  body_pos=rng.normal(size=(t1, 1, 3)), body_quat=rand_quats(t1, 1).reshape(t1, 1, 4),
                  smpl_joint=rng.normal(size=(t1, 24, 3)), smpl_pose=rng.normal(size=(t1, 21, 3)), body_indexes=[0])
    idx = [0, 3, 6, 9, 13, 16, 18, 19, 20, 22, 24, 26, 28, 29]
    bodies = Motion("b_bodies", joint_pos=rng.normal(size=(t2, 29)), joint_vel=rng.normal(size=(t2, 29)),
                    body_pos=rng.normal(size=(t2, 14, 3)), body_quat=rand_quats(t2 * 14, 2).reshape(t2, 14, 4),
                    body_indexes=idx)
    root = Motion("c_root", joint_pos=rng.normal(size=(t3, 29)), joint_vel=rng.normal(size=(t3, 29)),
                  body_pos=rng.normal(size=(t3, 1, 3)), body_quat=rand_quats(t3, 3).reshape(t3, 1, 4), body_indexes=[0])
    return [smpl, bodies, root]


SESSION = {0: "T", 8: "Q", 14: "E", 20: "R", 22: "T", 40: "N", 41: "T", 50: "I", 55: "Q", 70: "N", 71: "T",
           95: "P", 96: "T", 110: "N", 111: "N", 112: "T", 130: "R", 131: "T"}


@pytest.mark.parametrize("config", [RELEASE, LOW_LATENCY, V1_1], ids=["release", "low_latency", "v1_1"])
@pytest.mark.parametrize(("choice", "start", "expect_modes"), [
    ("stack", [0, 0, 0], {0}), ("smpl", [2, 2, 2], {0, 2}), ("teleop", [1, 1, 1], {1})])
def test_replay_matches_the_reference_tick_for_tick(config, choice, start, expect_modes):
    motions = dataset()
    cfg = load_observation_config(config)
    rng = np.random.default_rng(11)
    w_enc = rng.normal(scale=0.02, size=(64, cfg.encoder.input_dimension))
    w_dec = rng.normal(scale=0.02, size=(29, 994))
    policy = TrackingPolicy(motions, cfg, Linear("decoder", w_dec), Linear("encoder", w_enc), encoder_mode=choice)
    log = DeployLog()
    runtime = DeployRuntime(motions, policy, log=log)
    ticks = 150
    quats = rand_quats(ticks, 9)
    rows = [StateRow(i, SESSION.get(i, ""), RobotState.of(quats[i], rng.normal(size=3), rng.normal(size=29),
                                                          rng.normal(size=29))) for i in range(ticks)]
    assert run_replay(runtime, rows) == ticks
    got = log.arrays()
    ref = Stack(motions, cfg, start)
    seen = set()
    for i, row in enumerate(rows):
        enc_in, pol_in, action, target, mode = ref.tick(row.keys, row.state, w_enc, w_dec)
        assert got["encoder_mode"][i] == mode, i
        seen.add(mode)
        np.testing.assert_allclose(got["encoder_input"][i], enc_in, atol=1e-5, err_msg=f"tick {i}")
        np.testing.assert_allclose(got["policy_input"][i], pol_in, atol=1e-5, err_msg=f"tick {i}")
        np.testing.assert_allclose(got["action"][i], action, atol=1e-5, err_msg=f"tick {i}")
        np.testing.assert_allclose(got["q_target"][i], target, atol=1e-5, err_msg=f"tick {i}")
    assert seen == expect_modes
    assert set(got["motion_index"]) == {0, 1, 2}
    if choice == "teleop":  # the root-only motion gets the defaults, the 14-body one its bodies
        names = [t.name for t in cfg.encoder.observations]
        start_vr = sum(t.dimension for t in cfg.encoder.observations[:names.index("vr_3point_local_target")])
        vr = slice(start_vr, start_vr + 9)
        on_root = got["motion_index"] == 2
        np.testing.assert_allclose(got["encoder_input"][on_root][:, vr], np.tile(VR3_DEFAULT, (on_root.sum(), 1)), atol=1e-6)
        assert not np.allclose(got["encoder_input"][got["motion_index"] == 1][:, vr], VR3_DEFAULT, atol=1e-3)


def test_auto_starts_smpl_motions_in_mode_2_and_a_motion_without_body_quat_stops():
    motions = dataset()
    cfg = load_observation_config(RELEASE)
    w_enc, w_dec = np.zeros((64, 1762)), np.zeros((29, 994))
    policy = TrackingPolicy(motions, cfg, Linear("decoder", w_dec), Linear("encoder", w_enc), encoder_mode="auto")
    assert [policy.encoder_mode_of(i) for i in range(3)] == [2, 0, 0]
    bad = [motions[0].copy(body_quat=None, name="no_quat")]
    policy = TrackingPolicy(bad, cfg, Linear("decoder", w_dec), Linear("encoder", w_enc))
    runtime = DeployRuntime(bad, policy)
    state = RobotState.of([1, 0, 0, 0], np.zeros(3), np.zeros(29), np.zeros(29))
    with pytest.raises(PolicyInputError, match="body_quat"):
        runtime.control_tick("", state)
    assert policy.encoder_mode_of(0) == 2  # keeps the last id tried


def test_smpl_rows_with_other_counts_fail_the_smpl_mode():
    motions = dataset()
    m = motions[0].copy(smpl_joint=np.zeros((30, 22, 3)))
    cfg = load_observation_config(RELEASE)
    policy = TrackingPolicy([m], cfg, Linear("decoder", np.zeros((29, 994))), Linear("encoder", np.zeros((64, 1762))),
                            encoder_mode="smpl")
    runtime = DeployRuntime([m], policy, log=DeployLog())
    runtime.control_tick("", RobotState.of([1, 0, 0, 0], np.zeros(3), np.zeros(29), np.zeros(29)))
    assert runtime.log.arrays()["encoder_mode"][0] == 0  # fell back to g1


def test_every_motion_term_matches_the_reference_over_a_session():
    motions = dataset()
    motions.append(motions[2].copy(name="d_no_quat", body_quat=None, smpl_joint=np.zeros((20, 22, 3))))
    names = [n for n in known_terms() if parse_term(n, 64).kind == "motion"]
    assert len(names) == 58
    computer = ObservationComputer(motions, names, compliance=(0.7, 0.2, -1.0))
    player = Player(motions)
    ref = Stack(motions, None, [0] * len(motions))
    ref.compliance = (0.7, 0.2, -1.0)
    quats = rand_quats(170, 5)
    session = dict(SESSION) | {145: "N", 146: "T"}
    checked = failed = 0
    for i in range(170):
        keys = session.get(i, "")
        player.press(keys)
        ref.keys(keys)
        state = player.tick(quats[i])
        ref.heading(quats[i])
        assert (state.motion_index, state.frame, state.playing) == (ref.index, ref.frame, ref.playing)
        for spec in computer.specs:
            try:
                expected = ref.term(spec.name, quats[i])
            except LookupError:
                expected = None
            arrays = computer._arrays[state.motion_index]
            if expected is None:
                with pytest.raises(ObservationDataError):
                    compute_term(spec, arrays, state, None, computer.compliance)
                failed += 1
                continue
            got = compute_term(spec, arrays, state, None, computer.compliance)
            assert got.shape == (spec.dimension,), spec.name
            np.testing.assert_allclose(got, expected, atol=1e-9, err_msg=f"{spec.name} tick {i}")
            checked += 1
        ref.advance()
    assert checked > 5000 and failed > 100


def test_key_z_toggles_the_motions_mode():
    motions = dataset()
    cfg = load_observation_config(RELEASE)
    policy = TrackingPolicy(motions, cfg, Linear("decoder", np.zeros((29, 994))), Linear("encoder", np.zeros((64, 1762))))
    log = DeployLog()
    runtime = DeployRuntime(motions, policy, log=log)
    state = RobotState.of([1, 0, 0, 0], np.zeros(3), np.zeros(29), np.zeros(29))
    for keys in ("", "Z", "", "z"):
        runtime.control_tick(keys, state)
    assert list(log.arrays()["encoder_mode"]) == [0, 1, 1, 0]
