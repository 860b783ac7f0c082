"""`motionref fk` on the shared FK fixture: the C++ stack's own FK and velocity filter."""

from __future__ import annotations

import numpy as np
from typer.testing import CliRunner

import motionref
from motionref.cli import app
from tests.conftest import shared_path

runner = CliRunner()


def test_fk_command_matches_the_stack(tmp_path):
    src = shared_path("fixtures", "fk", "in")
    expected = np.load(shared_path("fixtures", "fk", "expected.npz"))
    result = runner.invoke(app, ["fk", str(src), str(tmp_path / "out"), "--precision", "9"])
    assert result.exit_code == 0, result.output
    (motion,) = motionref.load_dataset(tmp_path / "out")
    assert motion.body_indexes == [0, 4, 10, 18, 5, 11, 19, 9, 16, 22, 28, 17, 23, 29]
    # the stack's FK exactly (its rest quaternions as written): 1e-8, the 9 decimals written
    np.testing.assert_allclose(motion.body_pos, expected["body_pos"], atol=1e-8, rtol=0)
    # quaternions up to sign (not unit length: the stack's products of 6-digit rest quaternions)
    sign = np.sign(np.sum(motion.body_quat * expected["body_quat"], axis=-1, keepdims=True))
    np.testing.assert_allclose(motion.body_quat * sign, expected["body_quat"], atol=1e-8, rtol=0)
    np.testing.assert_allclose(motion.body_lin_vel, expected["body_lin_vel"], atol=1e-8, rtol=0)
    np.testing.assert_allclose(motion.body_ang_vel, expected["body_ang_vel"], atol=1e-8, rtol=0)
    (report,) = motionref.validate(tmp_path / "out")
    assert report.ok, report.to_json()


def test_fk_bad_inputs_are_clear(tmp_path):
    assert runner.invoke(app, ["fk", str(tmp_path / "missing"), str(tmp_path / "o")]).exit_code == 2
    res = runner.invoke(app, ["fk", str(tmp_path), str(tmp_path / "o"), "--bodies", "0,99"])
    assert res.exit_code == 2 and "99" in res.output
    # a motion without a root pose fails cleanly (exit 1, named), others still convert
    ds = tmp_path / "ds"
    motionref.save_motion(motionref.Motion("no_root", joint_pos=np.zeros((5, 29))), ds / "no_root")
    res = runner.invoke(app, ["fk", str(ds), str(tmp_path / "o2")])
    assert res.exit_code == 1 and "no_root" in res.output and "Traceback" not in res.output
    bad_model = tmp_path / "m.xml"
    bad_model.write_text("<mujoco><worldbody><body><joint name='j'/><geom size='0.1'/></body></worldbody></mujoco>")
    res = runner.invoke(app, ["fk", str(ds), str(tmp_path / "o3"), "--model", str(bad_model)])
    assert res.exit_code == 2 and "joint" in res.output
