"""Headless rendering: MP4 / GIF / PNG outputs, the qpos mapping, the ``render`` command."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

import motionref  # noqa: E402
from motionref.cli import app  # noqa: E402
from motionref.generate import generate  # noqa: E402
from motionref.robot import g1  # noqa: E402
from motionref.robot.kinematics import forward_kinematics  # noqa: E402
from motionref.robot.model import load_model  # noqa: E402
from motionref.viz.scene import PoseWriter  # noqa: E402
from tests.conftest import shared_path  # noqa: E402
from tests.viz.spiky import save_spiky_motion

runner = CliRunner()


def _renderer_available() -> bool:
    try:
        from motionref.viz.render import MotionRenderer

        with MotionRenderer(None, 64, 48):
            return True
    except Exception:
        return False


needs_gl = pytest.mark.skipif(not _renderer_available(), reason="no offscreen OpenGL (MUJOCO_GL) backend")


@pytest.fixture(scope="module")
def short_motion():
    return generate("step-in-place", seconds=3.0, seed=1)


def mp4_frames(path) -> tuple[int, dict]:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    count = sum(1 for _ in reader)
    return count, meta


def test_pose_writer_maps_isaaclab_joints_to_qpos_by_name(short_motion):
    """MuJoCo's own kinematics on the written qpos must equal motionref's FK of the motion."""
    model = load_model()
    data = mujoco.MjData(model)
    writer = PoseWriter(model)
    frame = 90
    writer.write_frame(data, short_motion, frame)
    mujoco.mj_kinematics(model, data)
    expected, _ = forward_kinematics(short_motion.root_pos[frame:frame + 1], short_motion.root_quat[frame:frame + 1],
                                     short_motion.joint_pos[frame:frame + 1])
    for b, name in enumerate(g1.BODY_NAMES):
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        # motionref's FK uses the MJCF's rest quaternions as written (the stack's way), MuJoCo
        # normalises them: up to a few 1e-6 m apart; a wrong joint mapping is centimetres off
        np.testing.assert_allclose(data.xpos[body], expected[0, b], atol=5e-6)


def test_pose_writer_on_the_mesh_model_uses_its_joint_addresses():
    path = shared_path("reference", "g1_rev_1_0_meshes", "g1_29dof_rev_1_0.xml")
    model = load_model(path)
    writer = PoseWriter(model)
    for column, name in enumerate(g1.MJCF_JOINT_NAMES_ISAACLAB):
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert writer.joint_qpos[column] == model.jnt_qposadr[joint]


@needs_gl
def test_mp4_has_every_frame_at_50_fps(short_motion, tmp_path):
    from motionref.viz.render import RenderOptions, render_motions

    out = tmp_path / "m.mp4"
    result = render_motions([short_motion], out, RenderOptions(width=320, height=240))
    assert result.frames == short_motion.frames
    count, meta = mp4_frames(out)
    assert count == short_motion.frames
    assert meta["fps"] == pytest.approx(50.0)
    assert meta["codec"] == "h264"
    assert tuple(meta["size"]) == (320, 240)
    assert meta["duration"] == pytest.approx(short_motion.frames / 50.0, abs=0.05)


@needs_gl
def test_png_contact_sheet_is_not_blank(short_motion, tmp_path):
    from PIL import Image

    from motionref.viz.render import RenderOptions, render_motions, sheet_frames

    out = tmp_path / "sheet.png"
    result = render_motions([short_motion], out, RenderOptions(width=320, height=240))
    assert result.frames == len(sheet_frames(short_motion.frames)) == 12
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (3 * 240 + 2 * 4, 4 * 320 + 3 * 4, 3)
    tile = image[:240, :320].astype(float)
    assert tile.std() > 10  # not one flat colour
    # the robot (light grey links) stands out from the dark floor in the middle of the tile
    middle = tile[60:200, 120:200]
    assert middle.max() - np.percentile(tile, 10) > 80
    # the overlay prints name, frame and time in the top-left corner (white text)
    assert (tile[:40, :150] > 180).all(axis=-1).sum() > 50


@needs_gl
def test_gif_and_camera_modes(short_motion, tmp_path):
    from PIL import Image

    from motionref.viz.render import RenderOptions, render_motions

    part = short_motion.copy(**{n: getattr(short_motion, n)[:20] for n in short_motion.arrays()})
    out = tmp_path / "m.gif"
    render_motions([part], out, RenderOptions(width=160, height=120, camera="fixed"))
    with Image.open(out) as gif:
        assert gif.n_frames == 20
        assert gif.info["duration"] == 20  # ms per frame: 50 fps


@needs_gl
def test_follow_camera_keeps_a_walking_root_centred(tmp_path):
    from motionref.viz.render import camera_track

    m = generate("stand", seconds=2.0)
    root = m.body_pos.copy()
    root[:, :, 0] += np.linspace(0, 3.0, m.frames)[:, None]  # slides 3 m forward
    moved = m.copy(body_pos=root)
    follow = camera_track(moved, "follow")
    fixed = camera_track(moved, "fixed")
    assert follow.lookat[-1, 0] - follow.lookat[0, 0] > 2.5
    assert np.ptp(fixed.lookat[:, 0]) == 0 and fixed.distance > follow.distance


@needs_gl
def test_render_command(tmp_path, short_motion):
    dataset = tmp_path / "ds"
    motionref.save_motion(short_motion, dataset / "step")
    motionref.save_motion(generate("wave", seconds=3.0, seed=2), dataset / "wave")
    out = tmp_path / "all.png"
    result = runner.invoke(app, ["render", str(dataset), "--out", str(out), "--width", "320", "--height", "240"])
    assert result.exit_code == 0, result.output
    assert out.stat().st_size > 10_000
    mp4 = tmp_path / "one.mp4"
    result = runner.invoke(app, ["render", str(dataset / "wave"), "--out", str(mp4), "--width", "160",
                                 "--height", "120", "--camera", "fixed", "--findings"])
    assert result.exit_code == 0, result.output
    assert mp4_frames(mp4)[0] == 150
    for bad in (["--out", str(tmp_path / "x.avi")], ["--out", str(tmp_path / "no" / "x.mp4")],
                ["--out", str(out), "--camera", "orbit"], ["--out", str(out), "--model", str(tmp_path / "none.xml")]):
        bad_result = runner.invoke(app, ["render", str(dataset), *bad])
        assert bad_result.exit_code == 2, bad
        assert "Traceback" not in bad_result.output
    assert runner.invoke(app, ["render", str(tmp_path / "missing"), "--out", str(out)]).exit_code == 2


@needs_gl
def test_render_with_the_mesh_model(tmp_path, short_motion):
    from PIL import Image

    from motionref.viz.render import RenderOptions, render_motions

    model = shared_path("reference", "g1_rev_1_0_meshes", "g1_29dof_rev_1_0.xml")
    out = tmp_path / "mesh.png"
    render_motions([short_motion], out, RenderOptions(width=320, height=240, model=model))
    image = np.asarray(Image.open(out).convert("RGB")).astype(float)
    assert image[:240, :320].std() > 10


@needs_gl
def test_render_check_marks_only_the_frames_a_finding_covers(tmp_path, monkeypatch):
    # 40 one-frame joint spikes 5 frames apart: more than the table keeps per code, so a summary
    # finding would span frames 4..206 and stamp every tile between; each tile is marked only
    # when a finding (of the full list) covers its frame
    import motionref.viz.render as render_module
    from motionref.validate.physical import EVERY_FINDING, check_motion

    save_spiky_motion(tmp_path / "ds")
    marked: dict[int, list[str]] = {}
    real = render_module.flagged_codes

    def spy(findings, frame):
        marked[frame] = real(findings, frame)
        return marked[frame]

    monkeypatch.setattr(render_module, "flagged_codes", spy)
    result = runner.invoke(app, ["render", str(tmp_path / "ds"), "--out", str(tmp_path / "s.png"), "--width", "96",
                                 "--height", "72", "--check", "--camera", "fixed"])
    assert result.exit_code == 0, result.output
    every = check_motion(motionref.load_motion(tmp_path / "ds" / "jumpy"), limits=EVERY_FINDING)
    assert len(marked) >= 8
    for frame, codes in marked.items():
        covering = {f.code for f in every if f.frames and f.frames[0] <= frame <= f.frames[1]}
        assert set(codes) == covering, (frame, codes)
    assert any(codes for codes in marked.values()) and any(not codes for codes in marked.values())
    assert not any(codes for frame, codes in marked.items() if frame > 5 and (frame - 5) % 5 == 2)
