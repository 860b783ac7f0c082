"""The browser viewer's pure parts, without a browser or a server: playback state, catalog,
robot geometry, overlays, findings timeline, panel HTML."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

from motionref import quat
from motionref.findings import Finding
from motionref.io.folder import motion_files
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints
from motionref.robot.model import KinematicTree, default_tree, load_model
from motionref.viz import catalog as catalog_module
from motionref.viz import geometry
from motionref.viz.catalog import OPEN_MOTIONS, MotionCatalog, MotionUnplayable, count_frames
from motionref.viz.checks import timeline_spans
from motionref.viz.overlays import (
    JOINT_LIMIT_TOLERANCE,
    floor_path,
    joint_limit_violations,
    path_segments,
    prepare_motion,
)
from motionref.viz.page import current_row_html, motion_table_html, timeline_html
from motionref.viz.playback import MAX_SPEED, MIN_SPEED, SPEEDS, PlaybackState
from tests.conftest import shared_path


# ---- helpers ------------------------------------------------------------------------------------
def standing(name: str, frames: int = 20, walk: float = 0.0):
    """A G1 motion standing at the default height, walking ``walk`` m/s along x."""
    t = np.arange(frames) / 50.0
    root = np.zeros((frames, 3))
    root[:, 0] = walk * t
    root[:, 2] = g1.STANDING_PELVIS_HEIGHT
    return motion_from_root_and_joints(name, root, np.tile(quat.IDENTITY, (frames, 1)), np.zeros((frames, 29)))


def write_motion(folder, motion) -> None:
    folder.mkdir(parents=True)
    for filename, data in motion_files(motion).items():
        (folder / filename).write_bytes(data)


# ---- playback -----------------------------------------------------------------------------------
def test_playback_runs_at_real_time_and_keeps_the_fraction():
    state = PlaybackState()
    state.load(500)
    state.play()
    for _ in range(50):
        state.advance(0.02)
    assert state.frame == 50  # one second at 50 Hz
    state.set_speed(0.5)
    assert not state.advance(0.01)  # a quarter of a frame: nothing yet
    for _ in range(3):
        state.advance(0.01)
    assert state.frame == 51
    state.set_speed(2.0)
    state.advance(1.0)
    assert state.frame == 151


def test_playback_loops_or_stops_at_the_end():
    state = PlaybackState(loop=True)
    state.load(10)
    state.play()
    state.advance(0.24)  # 12 frames
    assert state.frame == 2 and state.playing
    state.set_loop(False)
    state.advance(1.0)
    assert state.frame == 9 and not state.playing
    state.play()  # at the end of a non-looping motion: start over
    assert state.frame == 0 and state.playing


def test_playback_controls():
    state = PlaybackState()
    state.load(100)
    state.toggle()
    assert state.playing
    state.step(1)
    assert not state.playing and state.frame == 1  # stepping pauses
    state.step(-3)
    assert state.frame == 98  # wraps when looping
    state.set_loop(False)
    state.step(5)
    assert state.frame == 99  # clamps when not
    state.seek(-4)
    assert state.frame == 0
    state.seek(1000)
    assert state.frame == 99
    state.restart()
    assert state.frame == 0
    assert state.time == 0.0 and state.duration == 2.0


def test_playback_speed_steps_and_bounds():
    state = PlaybackState()
    seen = [state.speed]
    for _ in range(10):
        state.faster()
        seen.append(state.speed)
    assert seen[-1] == MAX_SPEED == 2.0
    assert [s for s in dict.fromkeys(seen)] == [s for s in SPEEDS if s >= 1.0]
    for _ in range(10):
        state.slower()
    assert state.speed == MIN_SPEED == 0.25
    state.set_speed(7)
    assert state.speed == 2.0
    state.set_speed(0.3)
    state.slower()
    assert state.speed == 0.25


def test_playback_load_keeps_settings_and_empty_motion_does_nothing():
    state = PlaybackState(speed=1.5, loop=False)
    state.load(40)
    state.play()
    state.advance(0.2)
    state.load(80)
    assert (state.frame, state.playing, state.speed, state.loop) == (0, True, 1.5, False)
    state.unload()
    assert not state.playing
    state.play()
    assert not state.playing and not state.advance(1.0) and state.frame == 0
    state.step(1)
    assert state.frame == 0


# ---- catalog ------------------------------------------------------------------------------------
def test_count_frames(tmp_path):
    path = tmp_path / "joint_pos.csv"
    path.write_bytes(b"joint_0\n1\n2\n3\n")
    assert count_frames(path) == 3
    path.write_bytes(b"joint_0\n1\n2\n3")  # no newline at the end
    assert count_frames(path) == 3
    path.write_bytes(b"")
    assert count_frames(path) == 0
    assert count_frames(tmp_path / "missing.csv") is None


def test_catalog_lists_without_parsing(tmp_path, monkeypatch):
    write_motion(tmp_path / "b_walk", standing("b_walk", 30))
    write_motion(tmp_path / "a_stand", standing("a_stand", 20))
    (tmp_path / "c_empty").mkdir()
    (tmp_path / ".hidden").mkdir()
    (tmp_path / "notes.txt").write_text("not a motion")

    def no_parsing(*_args, **_kwargs):
        raise AssertionError("listing must not parse motions")

    monkeypatch.setattr("motionref.viz.catalog.scan_folder", no_parsing)
    catalog = MotionCatalog(tmp_path)
    assert catalog.names == ["a_stand", "b_walk", "c_empty"]
    assert [e.frames for e in catalog.entries()] == [20, 30, None]
    assert [e.status for e in catalog.entries()] == ["pending", "pending", "invalid"]
    assert "no joint_pos.csv" in catalog.get("c_empty").error
    assert catalog.get("b_walk").label() == "b_walk · 30 f · 0.60 s · pending"


def test_catalog_opens_validates_and_searches(tmp_path):
    write_motion(tmp_path / "walk", standing("walk", 25, walk=0.5))
    write_motion(tmp_path / "broken", standing("broken", 25))
    lines = (tmp_path / "broken" / "joint_pos.csv").read_text().splitlines()
    lines[3] = "nan" + lines[3][lines[3].index(","):]
    (tmp_path / "broken" / "joint_pos.csv").write_text("\n".join(lines) + "\n")
    catalog = MotionCatalog(tmp_path)
    version = catalog.version
    motion = catalog.open("walk")
    assert motion.frames == 25 and catalog.get("walk").status == "ok"
    with pytest.raises(MotionUnplayable, match="line 4"):
        catalog.open("broken")
    entry = catalog.get("broken")
    assert entry.status == "invalid" and "joint_pos.csv, line 4, column 1" in entry.error
    assert catalog.version > version
    with pytest.raises(MotionUnplayable):
        catalog.open("broken")  # stays invalid without reading again
    assert [e.name for e in catalog.search("INVALID")] == ["broken"]
    assert [e.name for e in catalog.search("wa ok")] == ["walk"]
    assert len(catalog.search("")) == 2
    assert catalog.counts() == {"pending": 0, "ok": 1, "invalid": 1}


def test_catalog_counts_frames_only_when_asked(tmp_path, monkeypatch):
    """A library lists without reading its files: a frame count is read when a list shows it."""
    for i in range(5):
        write_motion(tmp_path / f"m{i}", standing(f"m{i}", 10 + i))
    counted = []
    real = catalog_module.count_frames
    monkeypatch.setattr(catalog_module, "count_frames", lambda path: counted.append(path.parent.name) or real(path))
    catalog = MotionCatalog(tmp_path)
    assert counted == [] and len(catalog) == 5
    assert catalog.get("m3").frames == 13 and catalog.get("m3").label().startswith("m3 · 13 f")
    assert counted == ["m3"]  # once: the count is kept
    catalog.open("m1")
    assert catalog.get("m1").frames == 11 and counted == ["m3"]  # validated: exact, nothing counted


def test_catalog_keeps_the_last_opened_motions_and_reads_only_what_is_shown(tmp_path, monkeypatch):
    for i in range(OPEN_MOTIONS + 3):
        write_motion(tmp_path / f"m{i}", standing(f"m{i}", 10 + i))
    scans = []
    real = catalog_module.scan_folder
    monkeypatch.setattr(catalog_module, "scan_folder", lambda folder: scans.append(folder.name) or real(folder))
    catalog = MotionCatalog(tmp_path)
    assert scans == [] and catalog.loaded() == []
    first = catalog.open("m0")
    assert catalog.open("m0") is first and scans == ["m0"]  # shown again: not read again
    for i in range(1, OPEN_MOTIONS + 2):
        catalog.open(f"m{i}")
    assert catalog.loaded() == [f"m{i}" for i in range(2, OPEN_MOTIONS + 2)]  # the last few, m0 and m1 dropped
    catalog.open("m0")
    assert scans.count("m0") == 2 and catalog.loaded()[-1] == "m0" and len(catalog.loaded()) == OPEN_MOTIONS
    catalog.refresh(f"m{OPEN_MOTIONS + 2}")  # the background validation keeps nothing loaded
    assert f"m{OPEN_MOTIONS + 2}" not in catalog.loaded() and catalog.get(f"m{OPEN_MOTIONS + 2}").status == "ok"
    weak = weakref.ref(catalog.open("m0").joint_pos)
    del first
    gc.collect()
    assert weak() is not None  # m0 is among the last opened: held
    for i in range(1, OPEN_MOTIONS + 1):
        catalog.open(f"m{i}")
    gc.collect()
    assert weak() is None  # dropped from the last opened: nothing holds it


def test_catalog_refresh_runs_the_checker_once(tmp_path):
    write_motion(tmp_path / "walk", standing("walk", 25))
    calls = []
    finding = Finding(code="joint_limit", severity="error", frames=(3, 9), message="elbow beyond its range")

    def checker(motion):
        calls.append(motion.name)
        return [finding]

    catalog = MotionCatalog(tmp_path, checker)
    assert catalog.pending() == ["walk"]
    catalog.open("walk")  # opening does not wait for the check
    assert calls == [] and catalog.pending() == ["walk"]
    assert catalog.refresh("walk").findings == [finding]
    catalog.refresh("walk")
    assert calls == ["walk"] and catalog.pending() == []
    assert catalog.get("walk").status_text() == "1 error" and catalog.get("walk").severity == "error"
    assert catalog.search("error")[0].name == "walk"


def test_physical_checker_runs_the_check(tmp_path):
    pytest.importorskip("motionref.validate.physical")
    from motionref.viz.checks import physical_checker

    motion = standing("walk", 30)
    elbow = g1.JOINT_NAMES_ISAACLAB.index("left_elbow")
    motion.joint_pos[10:20, elbow] = 2.5  # beyond 2.0944 rad
    findings = physical_checker(self_collision=False)(motion)
    limit = [f for f in findings if f.code == "joint_limit"]
    assert limit and limit[0].frames == (10, 19) and limit[0].severity == "error"


def test_catalog_reports_a_failing_checker(tmp_path):
    write_motion(tmp_path / "walk", standing("walk", 10))

    def checker(_motion):
        raise RuntimeError("boom")

    entry = MotionCatalog(tmp_path, checker).refresh("walk")
    assert entry.findings[0].code == "check_error" and "boom" in entry.findings[0].message


# ---- geometry -----------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [
    geometry.sphere(0.1), geometry.capsule(0.05, 0.2), geometry.cylinder(0.04, 0.1),
    geometry.box(np.array([0.1, 0.2, 0.3])),
])
def test_primitives_are_closed_and_face_outward(shape):
    vertices, faces = shape
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    centres = (a + b + c) / 3.0
    area = np.linalg.norm(normals, axis=1)
    real = area > 1e-12  # pole triangles of a lathe are degenerate
    assert np.all(np.einsum("ij,ij->i", normals[real], centres[real]) > 0)
    # closed surface: the signed volume equals the enclosed volume (positive)
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    assert volume > 0


def test_bundled_model_meshes_cover_every_body():
    model = load_model()
    meshes = geometry.robot_meshes(model, default_tree())
    assert sorted({m.body for m in meshes}) == list(range(30))
    for m in meshes:
        assert m.vertices.dtype == np.float32 and m.faces.dtype == np.uint32
        assert m.faces.max() < len(m.vertices)
    # the pelvis geoms sit around the pelvis origin, the feet far below it
    pelvis = np.concatenate([m.vertices for m in meshes if m.body == 0])
    assert np.abs(pelvis).max() < 0.2


def test_user_mesh_model_meshes():
    path = shared_path("reference", "g1_rev_1_0_meshes", "g1_29dof_rev_1_0.xml")
    model = load_model(path)
    meshes = geometry.robot_meshes(model, KinematicTree.from_model(model))
    assert sorted({m.body for m in meshes}) == list(range(30))
    total = sum(len(m.faces) for m in meshes)
    visual = sum(int(model.mesh_facenum[int(model.geom_dataid[g])]) for g in range(model.ngeom)
                 if model.geom_type[g] == 7 and model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0)
    assert total == visual  # the visual meshes, not their collision copies


# ---- overlays -----------------------------------------------------------------------------------
def test_joint_limit_violations_use_the_tolerance():
    joints = np.zeros((3, 29))
    elbow = g1.JOINT_NAMES_ISAACLAB.index("left_elbow")
    upper = g1.JOINT_LIMITS_ISAACLAB[elbow, 1]
    joints[1, elbow] = upper + JOINT_LIMIT_TOLERANCE / 2
    joints[2, elbow] = upper + 2 * JOINT_LIMIT_TOLERANCE
    bad = joint_limit_violations(joints)
    assert bad.sum() == 1 and bad[2, elbow]


def test_floor_path_is_thinned_and_on_the_floor():
    root = np.column_stack([np.linspace(0, 5, 5001), np.zeros(5001), np.full(5001, 0.8)])
    path = floor_path(root, max_points=100)
    assert len(path) <= 100 and path[0, 0] == 0.0 and path[-1, 0] == 5.0
    assert np.all(path[:, 2] < 0.01)
    assert path_segments(path).shape == (len(path) - 1, 2, 3)
    assert path_segments(path[:1]).shape == (0, 2, 3)


def test_prepare_motion_poses_all_bodies_and_finds_contacts():
    motion = standing("stand", 10, walk=0.2)
    elbow = g1.JOINT_NAMES_ISAACLAB.index("left_elbow")
    motion.joint_pos[5:, elbow] = 2.5  # beyond 2.0944
    prepared = prepare_motion(motion)
    assert prepared.body_pos.shape == (10, 30, 3) and prepared.body_quat.shape == (10, 30, 4)
    np.testing.assert_allclose(prepared.body_pos[:, 0], motion.root_pos)
    assert prepared.contacts.all()  # standing at the default height: both feet down
    assert prepared.violating_bodies(4) == frozenset()
    assert prepared.violating_bodies(6) == {elbow + 1}
    assert g1.BODY_NAMES[elbow + 1] == "left_elbow_link"
    assert prepared.foot_positions(0).shape == (2, 3)
    assert prepared.path[-1, 0] == pytest.approx(motion.root_pos[-1, 0])


# ---- findings timeline and panel HTML ----------------------------------------------------------
def test_timeline_spans():
    findings = [
        Finding(code="joint_limit", severity="error", frames=(0, 49), message="a"),
        Finding(code="load_error", severity="error", message="no frames"),
        Finding(code="tilt", severity="warning", frames=(99, 99), message="b"),
        Finding(code="joint_limit", severity="error", frames=(60, 70), message="c"),
    ]
    spans = timeline_spans(findings, 100)
    assert [s.index for s in spans] == [0, 2, 3]
    assert spans[0].left == 0 and spans[0].width == 50
    assert spans[1].width >= 0.6 and spans[1].left + spans[1].width <= 100  # one frame, clickable
    assert [s.lane for s in spans] == [0, 1, 0]
    assert spans[1].colour != spans[0].colour
    assert timeline_spans(findings, 0) == []


def test_table_and_timeline_html(tmp_path):
    write_motion(tmp_path / "a<b>", standing("a<b>", 5))
    (tmp_path / "empty").mkdir()
    catalog = MotionCatalog(tmp_path)
    html = motion_table_html(catalog.entries(), "open-uuid")
    assert html.count('class="motionref-row ') == 2
    assert "a&lt;b&gt;" in html and "a<b>" not in html  # names are escaped
    assert 'class="motionref-row invalid" data-name="empty"' in html
    assert "no joint_pos.csv" in html and 'label[for=&quot;open-uuid&quot;]' in html
    highlight = current_row_html('a<b>"')
    assert '[data-name="a\\3c b\\3e \\22 "]' in highlight and "<b>" not in highlight
    assert current_row_html(None) == ""
    finding = Finding(code="tilt", severity="warning", frames=(2, 3), message='pelvis "tilted"')
    spans = timeline_spans([finding], 10)
    timeline = timeline_html(spans, {0: "#1 frames 2-3 · tilt"}, 10, 4)
    assert 'data-button="#1 frames 2-3 · tilt"' in timeline and 'data-frame="2"' in timeline
    assert "&quot;tilted&quot;" in timeline
    assert "motionref-playhead" in timeline


# ---- without viser ------------------------------------------------------------------------------
def test_serve_without_viser_says_how_to_install(monkeypatch, tmp_path):
    import sys

    from typer.testing import CliRunner

    import motionref.viz
    from motionref.cli import app

    monkeypatch.setitem(sys.modules, "viser", None)  # as if not installed
    monkeypatch.delitem(sys.modules, "motionref.viz.web", raising=False)
    monkeypatch.delitem(sys.modules, "motionref.viz.web_scene", raising=False)
    monkeypatch.delattr(motionref.viz, "web", raising=False)
    result = CliRunner().invoke(app, ["serve", str(tmp_path)])
    assert result.exit_code == 2
    assert "pip install viser" in result.output and "Traceback" not in result.output
