"""`check --json` lists every finding with its frames; the verify commands read any input file
`convert` reads (converted in memory, said on stderr)."""

from __future__ import annotations

import json
import shutil

import numpy as np
from typer.testing import CliRunner

import motionref
from motionref.cli import app
from motionref.demo import demo_dataset
from motionref.io import load_dataset

runner = CliRunner()


def _jumpy(tmp_path, jumps: int = 40):
    (m,) = [x for x in load_dataset(demo_dataset()) if x.name == "demo_stand"]
    frames = 5 * jumps + 10
    reps = int(np.ceil(frames / m.frames))
    joints = np.tile(m.joint_pos, (reps, 1))[:frames].copy()
    for k in range(jumps):  # 40 separate one-frame spikes of one joint (0.5 rad), 5 frames apart
        joints[5 + 5 * k, 17] += 0.5
    root_pos = np.tile(m.root_pos[:1], (frames, 1))
    root_quat = np.tile(m.root_quat[:1], (frames, 1))
    motion = motionref.robot.kinematics.motion_from_root_and_joints("jumpy", root_pos, root_quat, joints)
    motionref.save_dataset([motion], tmp_path / "ds", precision=17)
    return tmp_path / "ds"


def test_check_json_lists_every_joint_jump(tmp_path):
    ds = _jumpy(tmp_path)
    res = runner.invoke(app, ["check", str(ds), "--json", "--no-self-collision"])
    assert res.exit_code == 1, res.output
    (motion,) = json.loads(res.stdout)["motions"]
    jumps = [f for f in motion["findings"] if f["code"] == "joint_jump"]
    assert len(jumps) == 40, len(jumps)  # each spike's up and down steps are one finding
    assert all(f.get("frames") for f in jumps)
    assert not any("more" in f["message"] for f in motion["findings"])
    table = runner.invoke(app, ["check", str(ds), "--no-self-collision"])
    assert "more joint jumps" in table.output  # the table may summarise


def test_check_and_info_read_an_npz(tmp_path):
    demo = tmp_path / "demo"
    shutil.copytree(demo_dataset(), demo)
    assert runner.invoke(app, ["export", str(demo / "demo_squat"), str(tmp_path / "npz")]).exit_code == 0
    npz = tmp_path / "npz" / "demo_squat.npz"
    info = runner.invoke(app, ["info", str(npz), "--json"])
    assert info.exit_code == 0, info.output
    (row,) = json.loads(info.stdout)["motions"]
    assert row["name"] == "demo_squat" and row["frames"] == 200
    assert "converted in memory" in info.stderr
    check = runner.invoke(app, ["check", str(npz), "--no-self-collision"])
    assert check.exit_code == 0, check.output
    assert "not a directory" not in check.output


def _helps(app_, prefix=()):
    import typer.main

    group = typer.main.get_command(app_)
    stack = [(list(prefix), group)]
    while stack:
        path, cmd = stack.pop()
        yield path
        for name, sub in getattr(cmd, "commands", {}).items():
            stack.append((path + [name], sub))


def test_help_examples_name_demo_motions_that_exist_and_edit_has_examples():
    import re

    demo = {p.name for p in demo_dataset().iterdir() if p.is_dir()}
    seen = 0
    for path in _helps(app):
        res = runner.invoke(app, [*path, "--help"], terminal_width=200)
        assert res.exit_code == 0, (path, res.output)
        for name in re.findall(r"motionref_demo/(\w+)", res.output):
            assert name in demo, (path, name)
            seen += 1
        if path == ["edit"]:
            assert "Examples:" in res.output and "motionref edit trim motionref_demo/demo_squat" in res.output
    assert seen >= 5
