"""Acceptance tests of ``motionref check``: one realistic fault per motion, found with its frames.

Every faulty motion starts from a clean generated motion (`motionref.generate`) and gets
one mistake the way it happens in practice (a converter writing MuJoCo-ordered joints, data made
at 30 Hz with its own velocities and labelled 50 Hz, a root height offset, ...). Each must get its
code with a frame range covering the faulty frames; the clean motions get no finding at all.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import motionref
from motionref.cli import app
from motionref.generate import generate
from motionref.motion import Motion
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints, resample
from motionref.validate.physical import CheckLimits, check_motion, check_path

runner = CliRunner()
MOVING = [("squat", 3), ("wave", 1), ("step-in-place", 2)]


def clean(kind: str, seed: int = 0) -> Motion:
    return generate(kind, seed=seed)


# ---- the faults -------------------------------------------------------------------------------
def mujoco_ordered(m: Motion) -> Motion:
    """A converter wrote q_mj (MuJoCo order) into joint_pos.csv / joint_vel.csv; bodies are right."""
    return m.copy(joint_pos=m.joint_pos[:, g1.ISAACLAB_TO_MUJOCO], joint_vel=m.joint_vel[:, g1.ISAACLAB_TO_MUJOCO])


def made_at_30hz(m: Motion) -> Motion:
    """The same motion sampled at 30 Hz with velocities of its own (at 30 Hz), labelled 50 Hz."""
    return resample(m, 30.0).copy(fps=50.0)


def pelvis_lowered(m: Motion, metres: float = 0.10) -> Motion:
    """The whole motion 10 cm too low (a root height offset), bodies consistent."""
    body_pos = m.body_pos.copy()
    body_pos[..., 2] -= metres
    return m.copy(body_pos=body_pos)


def past_limit(m: Motion, joint: str, excess: float = 0.3) -> tuple[Motion, tuple[int, int]]:
    """``joint`` driven ``excess`` rad past its upper limit (a smooth excursion); FK recomputed.

    Returns the motion and the frames beyond the limit.
    """
    j = g1.JOINT_NAMES_ISAACLAB.index(joint)
    upper = g1.JOINT_LIMITS_ISAACLAB[j, 1]
    q = m.joint_pos.copy()
    t = np.arange(m.frames)
    centre = m.frames // 2
    bump = np.exp(-0.5 * ((t - centre) / 12.0) ** 2)
    q[:, j] += bump * (upper + excess - q[centre, j])
    out = motion_from_root_and_joints(m.name, m.root_pos, m.root_quat, q, bodies=m.body_indexes)
    beyond = np.flatnonzero(q[:, j] > upper)
    return out, (int(beyond[0]), int(beyond[-1]))


def single_frame_jump(m: Motion, joint: str, frame: int, size: float = 0.5) -> Motion:
    """One corrupted row: ``joint`` off by ``size`` rad at ``frame`` only (joint_pos.csv alone)."""
    q = m.joint_pos.copy()
    q[frame, g1.JOINT_NAMES_ISAACLAB.index(joint)] += size
    return m.copy(joint_pos=q)


def swapped_index_labels(m: Motion) -> Motion:
    """metadata.txt lists the right leg's bodies where the left leg's columns are (and vice versa)."""
    idx = list(m.body_indexes)
    order = [0, 4, 5, 6, 1, 2, 3, 7, 11, 12, 13, 8, 9, 10]  # tracking set: swap L/R leg and arm groups
    return m.copy(body_indexes=[idx[k] for k in order])


def shuffled_columns(m: Motion, seed: int = 0) -> Motion:
    """The body columns were written in another order than metadata.txt lists (root kept first)."""
    rng = np.random.default_rng(seed)
    order = np.r_[0, 1 + rng.permutation(m.num_bodies - 1)]
    return m.copy(body_pos=m.body_pos[:, order], body_quat=m.body_quat[:, order],
                  body_lin_vel=m.body_lin_vel[:, order], body_ang_vel=m.body_ang_vel[:, order])


# ---- helpers ----------------------------------------------------------------------------------
def codes(findings) -> set[str]:
    return {f.code for f in findings}


def covering(findings, code: str, start: int, end: int) -> list:
    """Findings of ``code`` whose frame range covers [start, end]."""
    return [f for f in findings if f.code == code and f.frames is not None
            and f.frames[0] <= start and f.frames[1] >= end]


def roundtrip(m: Motion, folder: Path) -> Motion:
    """Through the files, as the CLI sees it (6 decimals)."""
    motionref.save_motion(m, folder)
    return motionref.load_motion(folder)


# ---- clean --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind,seed", [("stand", 0), *MOVING, ("squat", 11), ("step-in-place", 7)])
def test_clean_generated_motions_have_no_findings(kind, seed, tmp_path):
    motion = roundtrip(clean(kind, seed), tmp_path / kind)
    assert check_motion(motion) == []


# ---- one fault each -------------------------------------------------------------------------------
@pytest.mark.parametrize("kind,seed", MOVING + [("stand", 0)])
def test_mujoco_ordered_joints_give_fk_mismatch_naming_the_order(kind, seed, tmp_path):
    m = roundtrip(mujoco_ordered(clean(kind, seed)), tmp_path / "m")
    found = covering(check_motion(m), "fk_mismatch", 0, m.frames - 1)
    assert found, check_motion(m)
    assert "MuJoCo order" in found[0].message
    assert found[0].severity == "error" and found[0].value > 0.02


@pytest.mark.parametrize("kind,seed", MOVING)
def test_30hz_data_labelled_50hz_gives_fps_mismatch_of_about_30hz(kind, seed, tmp_path):
    m = roundtrip(made_at_30hz(clean(kind, seed)), tmp_path / "m")
    findings = check_motion(m)
    found = covering(findings, "fps_mismatch", 0, m.frames - 1)
    assert found, findings
    assert abs(found[0].value - 30.0) < 1.5
    assert found[0].limit == 50.0
    assert "about 30 Hz" in found[0].message
    assert codes(findings) == {"fps_mismatch"}  # the velocities are consistent at 30 Hz: no other noise


def test_fps_estimate_works_for_other_rates_and_unfiltered_velocities(tmp_path):
    base = clean("squat", 5)
    for rate, method in ((60.0, "filtered"), (25.0, "central"), (100.0, "filtered")):
        m = roundtrip(resample(base, rate, velocities=method).copy(fps=50.0), tmp_path / f"r{rate:g}")
        found = [f for f in check_motion(m) if f.code == "fps_mismatch"]
        assert found and abs(found[0].value - rate) < 0.05 * rate, (rate, check_motion(m))
        assert f"about {rate:g} Hz" in found[0].message


@pytest.mark.parametrize("kind,seed", MOVING)
def test_pelvis_lowered_10cm_gives_floor_penetration_over_the_motion(kind, seed, tmp_path):
    m = roundtrip(pelvis_lowered(clean(kind, seed)), tmp_path / "m")
    findings = check_motion(m)
    found = covering(findings, "floor_penetration", 0, m.frames - 1)
    assert found, findings
    assert found[0].value == pytest.approx(0.10, abs=0.005)
    assert codes(findings) == {"floor_penetration"}


def test_root_column_lowered_alone_gives_floor_penetration_and_fk_mismatch(tmp_path):
    m = clean("step-in-place", 4)
    body_pos = m.body_pos.copy()
    body_pos[:, 0, 2] -= 0.10
    m = roundtrip(m.copy(body_pos=body_pos), tmp_path / "m")
    findings = check_motion(m)
    assert covering(findings, "floor_penetration", 0, m.frames - 1)
    assert covering(findings, "fk_mismatch", 0, m.frames - 1)


@pytest.mark.parametrize("kind,seed,joint", [("squat", 3, "left_elbow"), ("wave", 1, "right_knee"),
                                             ("step-in-place", 2, "left_wrist_pitch")])
def test_joint_past_its_limit_gives_joint_limit_naming_joint_and_excess(kind, seed, joint, tmp_path):
    faulty, (start, end) = past_limit(clean(kind, seed), joint, 0.3)
    m = roundtrip(faulty, tmp_path / "m")
    findings = check_motion(m)
    found = covering(findings, "joint_limit", start, end)
    assert found, findings
    assert joint in found[0].message
    assert found[0].value == pytest.approx(0.3, abs=0.01)
    assert found[0].limit == pytest.approx(g1.JOINT_LIMITS_ISAACLAB[g1.JOINT_NAMES_ISAACLAB.index(joint), 1])


@pytest.mark.parametrize("kind,seed,joint,frame", [("squat", 3, "left_knee", 150), ("wave", 1, "right_elbow", 140),
                                                   ("stand", 0, "waist_yaw", 70)])
def test_single_frame_jump_gives_joint_jump_around_that_frame(kind, seed, joint, frame, tmp_path):
    m = roundtrip(single_frame_jump(clean(kind, seed), joint, frame, 0.5), tmp_path / "m")
    findings = check_motion(m)
    found = covering(findings, "joint_jump", frame - 1, frame + 1)
    assert found, findings
    assert joint in found[0].message
    assert found[0].value == pytest.approx(0.5, abs=0.1)  # plus the motion of that frame
    # the rest of the motion is not blamed
    assert all(f.frames is not None and f.frames[0] >= frame - 10 and f.frames[1] <= frame + 10 for f in findings)


def test_step_jump_gives_joint_jump(tmp_path):
    m = clean("squat", 2)
    q = m.joint_pos.copy()
    q[200:, g1.JOINT_NAMES_ISAACLAB.index("waist_yaw")] += 0.5
    found = covering(check_motion(roundtrip(m.copy(joint_pos=q), tmp_path / "m")), "joint_jump", 199, 200)
    assert found


@pytest.mark.parametrize("kind,seed", MOVING + [("stand", 0)])
def test_wrong_body_index_labels_give_fk_mismatch_naming_the_columns(kind, seed, tmp_path):
    m = roundtrip(swapped_index_labels(clean(kind, seed)), tmp_path / "m")
    found = covering(check_motion(m), "fk_mismatch", 0, m.frames - 1)
    assert found
    message = found[0].message
    assert "wrong IsaacLab body indexes" in message
    assert "column group 1 is labelled 5 right_hip_roll_link but follows body 4 left_hip_roll_link" in message


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_body_columns_in_another_order_give_fk_mismatch(seed, tmp_path):
    m = roundtrip(shuffled_columns(clean("step-in-place", seed), seed), tmp_path / "m")
    found = covering(check_motion(m), "fk_mismatch", 0, m.frames - 1)
    assert found and "wrong IsaacLab body indexes" in found[0].message


def test_root_not_in_column_zero_is_diagnosed(tmp_path):
    m = clean("wave", 2)
    order = [7, 1, 2, 3, 4, 5, 6, 0, 8, 9, 10, 11, 12, 13]  # pelvis and torso columns swapped
    m = roundtrip(m.copy(body_pos=m.body_pos[:, order], body_quat=m.body_quat[:, order],
                         body_lin_vel=m.body_lin_vel[:, order], body_ang_vel=m.body_ang_vel[:, order]),
                  tmp_path / "m")
    found = covering(check_motion(m), "fk_mismatch", 0, m.frames - 1)
    assert found and "Column group 7 holds the pelvis" in found[0].message


# ---- the command line ---------------------------------------------------------------------------
def test_check_cli_json_contract_and_exit_codes(tmp_path):
    dataset = tmp_path / "ds"
    base = clean("squat", 3)
    motionref.save_motion(base, dataset / "a_clean")
    motionref.save_motion(mujoco_ordered(base), dataset / "b_mujoco_order")
    motionref.save_motion(made_at_30hz(base), dataset / "c_30hz")
    motionref.save_motion(pelvis_lowered(base), dataset / "d_lowered")
    motionref.save_motion(past_limit(base, "left_elbow")[0], dataset / "e_limit")
    motionref.save_motion(single_frame_jump(base, "left_knee", 150), dataset / "f_jump")
    motionref.save_motion(swapped_index_labels(base), dataset / "g_indexes")
    broken = dataset / "h_broken"
    broken.mkdir()
    (broken / "joint_pos.csv").write_text("a,b\n1,abc\n")

    result = runner.invoke(app, ["check", str(dataset), "--json"])
    assert result.exit_code == 1, result.output
    data = json.loads(result.stdout)
    assert set(data) == {"motions"}
    by_name = {m["name"]: m for m in data["motions"]}
    assert list(by_name) == sorted(by_name)
    for motion in data["motions"]:
        assert set(motion) == {"name", "findings"}
        for f in motion["findings"]:
            assert set(f) == {"code", "severity", "frames", "message", "value", "limit"}
            assert f["severity"] in ("error", "warning")
            assert f["frames"] is None or (len(f["frames"]) == 2 and 0 <= f["frames"][0] <= f["frames"][1])
    assert by_name["a_clean"]["findings"] == []
    expected = {"b_mujoco_order": "fk_mismatch", "c_30hz": "fps_mismatch", "d_lowered": "floor_penetration",
                "e_limit": "joint_limit", "f_jump": "joint_jump", "g_indexes": "fk_mismatch"}
    for name, code in expected.items():
        assert code in {f["code"] for f in by_name[name]["findings"]}, (name, by_name[name])
    broken_findings = by_name["h_broken"]["findings"]
    assert [f["code"] for f in broken_findings] == ["load_error"] and "cannot load" in broken_findings[0]["message"]

    clean_only = runner.invoke(app, ["check", str(dataset / "a_clean")])
    assert clean_only.exit_code == 0 and "no findings" in clean_only.stdout


def test_check_cli_usage_errors(tmp_path):
    missing = runner.invoke(app, ["check", str(tmp_path / "nope")])
    assert missing.exit_code == 2 and "no such directory" in missing.output
    assert "Traceback" not in missing.output
    empty = tmp_path / "empty"
    empty.mkdir()
    assert runner.invoke(app, ["check", str(empty)]).exit_code == 2
    motionref.save_motion(clean("stand"), tmp_path / "ds" / "m")
    bad_model = runner.invoke(app, ["check", str(tmp_path / "ds"), "--model", str(tmp_path / "no.xml")])
    assert bad_model.exit_code == 2 and "Traceback" not in bad_model.output
    bad_report = runner.invoke(app, ["check", str(tmp_path / "ds"), "--report", str(tmp_path / "x" / "r.html")])
    assert bad_report.exit_code == 2


def test_check_with_a_user_mesh_model(tmp_path):
    from tests.conftest import shared_path

    model = shared_path("reference", "g1_rev_1_0_meshes", "g1_29dof_rev_1_0.xml")
    motionref.save_motion(clean("wave", 0), tmp_path / "ds" / "wave")
    result = runner.invoke(app, ["check", str(tmp_path / "ds"), "--model", str(model), "--json"])
    # the rev 1.0 kinematics differ from the SONIC numbers by < 1.4 cm: below the 2 cm FK limit
    assert result.exit_code == 0, result.stdout
    assert json.loads(result.stdout)["motions"][0]["findings"] == []


def test_check_path_one_motion_folder_and_limits(tmp_path):
    motionref.save_motion(pelvis_lowered(clean("squat", 1), 0.005), tmp_path / "m")
    assert check_path(tmp_path / "m")[0].clean  # 5 mm is below the 1 cm limit
    strict = CheckLimits(floor_penetration=0.002)
    assert not check_path(tmp_path / "m", limits=strict)[0].clean
