"""`motionref play` from the command line: the shared session fixture, bad session files."""

from __future__ import annotations

import numpy as np
from typer.testing import CliRunner

from motionref.cli import app
from tests.conftest import shared_path

runner = CliRunner()


def test_play_reproduces_the_session_fixture(tmp_path):
    dataset = shared_path("fixtures", "sonic_pkl", "expected_output")
    session = shared_path("fixtures", "runtime", "session.csv")
    expected = np.load(shared_path("fixtures", "runtime", "expected.npz"))
    names = [k for k in expected.files if k not in ("motion_index", "frame", "playing")]
    out = tmp_path / "obs.npz"
    result = runner.invoke(app, ["play", str(dataset), "--playback-input", str(session),
                                 "--observations", ",".join(names), "--log-observations", str(out)])
    assert result.exit_code == 0, result.output
    got = np.load(out)
    for key in ("motion_index", "frame", "playing"):
        np.testing.assert_array_equal(got[key], expected[key])
    for key in names:
        np.testing.assert_allclose(got[key], expected[key], atol=1e-6, rtol=0)


def test_play_wrong_session_header_is_exit_2(tmp_path):
    dataset = shared_path("fixtures", "sonic_pkl", "expected_output")
    bad = tmp_path / "s.csv"
    bad.write_text("tick,key,qw,qx,qy,qz\n0,T,1,0,0,0\n")
    result = runner.invoke(app, ["play", str(dataset), "--playback-input", str(bad)])
    assert result.exit_code == 2
    assert "tick,keys,base_qw,base_qx,base_qy,base_qz" in result.output
    assert "Traceback" not in result.output
