"""`motionref serve`: the browser viewer served on loopback and driven in headless Chromium.

Browser tests skip when viser, Playwright or a Chromium binary is missing. Screenshots go to the
test's tmp folder, and also to ``$MOTIONREF_SCREENSHOT_DIR`` when that is set (to look at them).
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from motionref import quat
from motionref.cli import app
from motionref.findings import Finding
from motionref.io.folder import motion_files
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints
from tests.conftest import shared_path

viser = pytest.importorskip("viser")
web = pytest.importorskip("motionref.viz.web")
web_scene = pytest.importorskip("motionref.viz.web_scene")

# one worker runs every browser test (one Chromium, fixtures shared), started first (tests/conftest.py)
pytestmark = pytest.mark.xdist_group("browser")

CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
COUNTER = re.compile(r"frame (\d+) / (\d+)")
ELBOW = g1.JOINT_NAMES_ISAACLAB.index("right_elbow")  # on the side the initial camera sees


# ---- datasets -----------------------------------------------------------------------------------
def walking(name: str, frames: int, elbow_over: bool = False):
    """A G1 motion walking slowly along x, swinging a knee; optionally an elbow beyond its limit."""
    t = np.arange(frames) / 50.0
    root = np.column_stack([0.4 * t, 0.2 * np.sin(t), np.full(frames, g1.STANDING_PELVIS_HEIGHT)])
    joints = np.zeros((frames, 29))
    joints[:, g1.JOINT_NAMES_ISAACLAB.index("left_knee")] = 0.3 + 0.3 * np.sin(3 * t)
    joints[:, g1.JOINT_NAMES_ISAACLAB.index("right_shoulder_pitch")] = -0.6 * np.sin(3 * t)
    if elbow_over:
        joints[:, ELBOW] = 2.4  # beyond the 2.0944 rad limit
        joints[:, g1.JOINT_NAMES_ISAACLAB.index("right_shoulder_roll")] = -0.8  # the arm out, visible
    return motion_from_root_and_joints(name, root, quat.from_z_angle(0.2 * np.sin(t)), joints)


def write_motion(folder: Path, files: dict[str, bytes]) -> None:
    folder.mkdir(parents=True)
    for filename, data in files.items():
        (folder / filename).write_bytes(data)


def break_joint_file(folder: Path) -> None:
    """Put a NaN in the first cell of frame 3 (line 4) of joint_pos.csv."""
    path = folder / "joint_pos.csv"
    lines = path.read_text().splitlines()
    lines[3] = "nan" + lines[3][lines[3].index(","):]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory) -> Path:
    """Three playable motions, one with a NaN, one without joints."""
    root = tmp_path_factory.mktemp("small")
    write_motion(root / "walk_a", motion_files(walking("walk_a", 250)))
    write_motion(root / "walk_b_limits", motion_files(walking("walk_b_limits", 120, elbow_over=True)))
    write_motion(root / "walk_c", motion_files(walking("walk_c", 80)))
    write_motion(root / "bad_nan", motion_files(walking("bad_nan", 60)))
    break_joint_file(root / "bad_nan")
    (root / "no_joints").mkdir()
    (root / "no_joints" / "info.txt").write_text("nothing here\n")
    return root


@pytest.fixture(scope="module")
def big_dataset(tmp_path_factory) -> Path:
    """1,000 small motions (written from one template's bytes), two of them invalid."""
    root = tmp_path_factory.mktemp("big")
    files = motion_files(walking("template", 40))
    for i in range(1000):
        write_motion(root / f"motion_{i:04d}", files)
    for i in (17, 503):
        break_joint_file(root / f"motion_{i:04d}")
    return root


def tree_digest(root: Path) -> str:
    """SHA-256 over every path (files, folders, symlinks) and every file's bytes under ``root``."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        digest.update(str(path.relative_to(root)).encode() + b"\0")
        if path.is_file():
            digest.update(path.read_bytes())
    return digest.hexdigest()


# ---- browser ------------------------------------------------------------------------------------
def chromium_path() -> str | None:
    for candidate in (shutil.which("chromium"), "/usr/bin/chromium", shutil.which("chromium-browser")):
        if candidate and Path(candidate).exists():
            return candidate
    return None


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium (Debian's binary; Playwright cannot download browsers here)."""
    sync_api = pytest.importorskip("playwright.sync_api")
    executable = chromium_path()
    if executable is None:
        pytest.skip("no chromium binary")
    profile = tempfile.mkdtemp(prefix="motionref-chromium-")
    with sync_api.sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            profile, executable_path=executable, args=CHROMIUM_ARGS, headless=True,
            viewport={"width": 1400, "height": 900},
        )
        context.set_default_timeout(guard(30))  # every locator read and click (a guard, as below)
        yield context
        context.close()
    shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture
def serve_viewer():
    """Start `WebViewer` s on a free loopback port; all stopped at the end of the test."""
    viewers = []

    def start(dataset: Path, **options):
        viewer = web.WebViewer(dataset, host="127.0.0.1", port=0, **options).start()
        viewers.append(viewer)
        return viewer

    yield start
    for viewer in viewers:
        viewer.stop()


GUARD_SCALE = float(os.environ.get("MOTIONREF_WEB_TIMEOUT_SCALE", "8"))
"""Every wait below is for a condition; its timeout only guards against a hang. On a busy machine
(both cores taken by other jobs) a page load takes many times longer, so the guards are generous."""


def guard(seconds: float) -> float:
    """A wait's guard in milliseconds (playwright's unit): ``seconds`` on a quiet machine, scaled."""
    return seconds * 1000 * GUARD_SCALE


def open_page(browser, viewer):
    page = browser.new_page()
    page.goto(viewer.url)
    page.wait_for_selector("canvas", timeout=guard(30))
    page.wait_for_selector("text=/frame \\d+ \\/ \\d+/", timeout=guard(30))
    return page


def counter(page) -> tuple[str, int, int]:
    """(motion name, frame, last frame) from the frame counter of the page."""
    text = page.locator("text=/frame \\d+ \\/ \\d+/").first.inner_text()
    match = COUNTER.search(text)
    assert match, text
    return text.split(" · ")[0].strip(), int(match.group(1)), int(match.group(2))


def wait_for_counter(page, predicate, timeout: float = 10.0 * GUARD_SCALE) -> tuple[str, int, int]:
    deadline = time.monotonic() + timeout
    while True:
        value = counter(page)
        if predicate(value) or time.monotonic() > deadline:
            return value
        time.sleep(0.05)


def eventually(read, predicate, seconds: float = 10.0):
    """Poll ``read()`` until ``predicate`` holds of it (the page or the server catches up), at most
    ``seconds`` (scaled: a guard against a hang, never a speed bound); the last value read."""
    deadline = time.monotonic() + seconds * GUARD_SCALE
    while True:
        value = read()
        if predicate(value) or time.monotonic() > deadline:
            return value
        time.sleep(0.05)


def screenshot(page, tmp_path: Path, name: str) -> Path:
    for close in page.locator(".mantine-Notification-root button.mantine-Notification-closeButton").all():
        close.click()  # the "software WebGL" notice of headless Chromium
    page.wait_for_timeout(400)
    path = tmp_path / name
    page.screenshot(path=str(path))
    assert path.stat().st_size > 10_000
    keep = os.environ.get("MOTIONREF_SCREENSHOT_DIR")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(keep) / name)
    return path


def dark_pixels(page) -> int:
    """Pixels of the 3D view darker than the floor and its grid: the robot's dark links (the
    bundled model's pelvis, head, hands; a mesh model's dark parts) and their shadow."""
    from PIL import Image

    box = page.locator("canvas").first.bounding_box()
    assert box and box["width"] > 300 and box["height"] > 300
    png = page.screenshot(clip={"x": box["x"], "y": box["y"], "width": box["width"] * 0.65, "height": box["height"]})
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int32)
    return int((pixels.max(axis=2) < 100).sum())


def canvas_has_robot(page) -> None:
    """The robot is drawn: hundreds of dark pixels (an empty floor has none)."""
    assert dark_pixels(page) > 300


# ---- tests --------------------------------------------------------------------------------------
def test_page_plays_lists_every_motion_and_never_writes(browser, serve_viewer, small_dataset, tmp_path):
    before = tree_digest(small_dataset)
    viewer = serve_viewer(small_dataset)
    assert viewer.url.startswith("http://127.0.0.1:")
    page = open_page(browser, viewer)
    name, frame, last = counter(page)
    assert name == "walk_a" and last == 249  # the first playable motion; bad_nan is skipped
    canvas_has_robot(page)
    screenshot(page, tmp_path, "web_paused.png")

    rows = page.locator(".motionref-row")
    assert sorted(rows.evaluate_all("rows => rows.map(r => r.dataset.name)")) == sorted(
        p.name for p in small_dataset.iterdir())
    page.wait_for_selector(".motionref-row[data-name=bad_nan][data-status=invalid]", timeout=guard(10))
    errors = page.locator(".motionref-error").all_inner_texts()
    assert any("joint_pos.csv, line 4, column 1" in e and "nan" in e for e in errors), errors
    assert any("no joint_pos.csv" in e for e in errors), errors

    # playing: the counter keeps moving (its direction and 50 Hz pacing are PlaybackState's, tested
    # without a clock in test_viz_units: how far it moves between two readings here depends on
    # how busy the machine is, so the readings' order is not asserted)
    page.get_by_role("button", name="Play", exact=True).click()
    assert viewer.state.playing
    _, advanced, _ = wait_for_counter(page, lambda c: c[1] >= 25)
    assert advanced >= 25
    seen = [advanced]
    for _ in range(2):  # (a page playing at 50 Hz answers slowly: few readings, then pause)
        seen.append(wait_for_counter(page, lambda c, last=seen[-1]: c[1] != last)[1])
    assert all(a != b for a, b in zip(seen, seen[1:], strict=False)), seen

    # pause stops the frames: page and server agree, and the frame stays put
    page.get_by_role("button", name="Pause", exact=True).click()
    assert not viewer.state.playing
    paused = viewer.state.frame
    _, shown, _ = wait_for_counter(page, lambda c: c[1] == paused)
    assert shown == paused
    page.wait_for_selector("text=/· paused/", timeout=guard(10))
    page.wait_for_timeout(500)
    assert viewer.state.frame == paused and counter(page)[1] == paused
    # play resumes from the paused frame (no restart); pause again
    page.get_by_role("button", name="Play", exact=True).click()
    _, resumed, last = wait_for_counter(page, lambda c: c[1] != paused)
    assert resumed != paused and viewer.state.playing
    page.get_by_role("button", name="Pause", exact=True).click()
    assert not viewer.state.playing

    # an invalid motion is listed with its error, and cannot be played
    page.locator(".motionref-row[data-name=bad_nan]").click()
    page.wait_for_selector("text=bad_nan · invalid, cannot be played", timeout=guard(10))
    assert viewer.prepared is None and viewer.state.frames == 0
    page.get_by_role("button", name="Play", exact=True).click()
    time.sleep(0.3)
    assert not viewer.state.playing
    assert "line 4" in page.locator("text=cannot be played:").first.locator("xpath=..").inner_text()
    assert eventually(lambda: dark_pixels(page), lambda n: n < 50) < 50  # the robot is hidden

    # search narrows the list
    search = page.locator("//label[text()='Search']/ancestor::div[contains(@class,'mantine-Flex-root')][1]//input")
    search.fill("walk_")
    page.wait_for_function("document.querySelectorAll('.motionref-row').length === 3", timeout=guard(10))
    page.close()
    assert tree_digest(small_dataset) == before  # serving wrote nothing


def test_keys_slider_and_joint_limit_links(browser, serve_viewer, small_dataset, tmp_path):
    viewer = serve_viewer(small_dataset)
    page = open_page(browser, viewer)
    page.locator(".motionref-row[data-name=walk_b_limits]").click()
    wait_for_counter(page, lambda c: c[0] == "walk_b_limits")
    assert viewer.prepared.violating_bodies(0) == {ELBOW + 1}
    red = [h for body, h, _ in viewer.scene.robot.meshes if body == ELBOW + 1]
    assert red and all(tuple(h.color) == web_scene.LIMIT_RGB for h in red)
    screenshot(page, tmp_path, "web_joint_limits.png")

    page.mouse.click(300, 500)  # focus the scene, not a text field
    page.keyboard.press(".")
    page.keyboard.press(".")
    assert wait_for_counter(page, lambda c: c[1] == 2)[1] == 2
    page.keyboard.press(",")
    assert wait_for_counter(page, lambda c: c[1] == 1)[1] == 1
    page.keyboard.press("]")
    page.wait_for_selector("text=/1\\.25x/", timeout=guard(5))
    page.keyboard.press("[")
    page.keyboard.press("[")
    page.wait_for_selector("text=/0\\.75x/", timeout=guard(5))
    page.keyboard.press("=")  # next motion, as in the desktop viewer
    assert wait_for_counter(page, lambda c: c[0] == "walk_c")[0] == "walk_c"
    page.keyboard.press("-")
    assert wait_for_counter(page, lambda c: c[0] == "walk_b_limits")[0] == "walk_b_limits"
    page.keyboard.press("Space")
    page.wait_for_selector("text=/frame \\d+ .* playing/", timeout=guard(5))
    page.keyboard.press("Space")
    page.wait_for_selector("text=/frame \\d+ .* paused/", timeout=guard(5))
    page.keyboard.press("r")
    assert wait_for_counter(page, lambda c: c[1] == 0)[1] == 0
    viewer.seek(77)
    assert wait_for_counter(page, lambda c: c[1] == 77)[1] == 77
    assert viewer._slider.value == 77
    page.close()


def test_check_findings_timeline_jumps_to_the_first_frame(browser, serve_viewer, small_dataset, tmp_path):
    def checker(motion):
        if motion.name != "walk_a":
            return []
        return [Finding(code="joint_limit", severity="error", frames=(40, 60), message="left_elbow beyond its range"),
                Finding(code="tilt", severity="warning", frames=(180, 200), message="pelvis tilted"),
                Finding(code="fps_mismatch", severity="warning", message="no frames")]

    viewer = serve_viewer(small_dataset, check=checker)
    page = open_page(browser, viewer)
    page.wait_for_selector(".motionref-span", timeout=guard(15))
    spans = page.locator(".motionref-span")
    assert spans.count() == 2  # the finding without frames is listed, not on the timeline
    assert page.get_by_role("button", name=re.compile(r"#3 no frames · fps_mismatch")).is_disabled()
    screenshot(page, tmp_path, "web_check_timeline.png")
    page.locator(".motionref-span[data-code=tilt]").click()
    assert wait_for_counter(page, lambda c: c[1] == 180)[1] == 180
    page.get_by_role("button", name="#1 frames 40-60 · joint_limit").click()
    assert wait_for_counter(page, lambda c: c[1] == 40)[1] == 40
    page.wait_for_selector(".motionref-row[data-name=walk_a] >> text=1 error, 2 warnings", timeout=guard(5))
    page.close()


def test_compare_shows_a_second_robot(browser, serve_viewer, small_dataset, tmp_path):
    other = tmp_path / "other"
    write_motion(other / "walk_a", motion_files(walking("walk_a", 200, elbow_over=True)))
    viewer = serve_viewer(small_dataset, compare=other)
    page = open_page(browser, viewer)
    page.wait_for_selector("text=Compare: other/walk_a, 200 frames (orange)", timeout=guard(10))
    assert viewer.compare_prepared is not None
    assert all(frame.visible for frame in viewer.scene.compare_robot.frames)
    viewer.seek(230)  # past the compare motion's end: it holds its last frame
    np.testing.assert_allclose(viewer.scene.compare_robot.frames[0].position,
                               viewer.compare_prepared.body_pos[199, 0], atol=1e-6)
    viewer.seek(120)
    np.testing.assert_allclose(viewer.scene.compare_robot.frames[0].position,
                               viewer.compare_prepared.body_pos[120, 0], atol=1e-6)
    wait_for_counter(page, lambda c: c[1] == 120)
    camera = next(iter(viewer.server.get_clients().values())).camera  # follows the robot
    target = viewer.prepared.body_pos[120, 0, :2]
    look_at = eventually(lambda: np.array(camera.look_at[:2]), lambda a: np.allclose(a, target, atol=1e-3))
    np.testing.assert_allclose(look_at, target, atol=1e-3)
    screenshot(page, tmp_path, "web_compare.png")
    page.locator(".motionref-row[data-name=walk_c]").click()
    page.wait_for_selector("text=Compare: no walk_c in other", timeout=guard(10))
    assert viewer.compare_prepared is None
    page.close()


def test_user_mesh_model(browser, serve_viewer, small_dataset, tmp_path):
    model = shared_path("reference", "g1_rev_1_0_meshes", "g1_29dof_rev_1_0.xml")
    viewer = serve_viewer(small_dataset, model=model)
    assert sum(len(m.faces) for m in viewer.link_meshes) > 100_000
    page = open_page(browser, viewer)
    viewer.seek(100)
    wait_for_counter(page, lambda c: c[1] == 100)
    # the meshes are large: the client draws them once uploaded
    assert eventually(lambda: dark_pixels(page), lambda n: n > 300, seconds=30) > 300
    screenshot(page, tmp_path, "web_mesh_model.png")
    page.close()


def click_and_wait_for_text(page, selector: str, text: str, timeout: float = 10.0 * GUARD_SCALE) -> None:
    """Click ``selector`` and wait until ``text`` is in the page (a mutation observer in the page)."""
    page.evaluate(
        """([selector, text, timeout]) => new Promise((resolve, reject) => {
            const done = () => document.body.textContent.includes(text);
            const observer = new MutationObserver(() => {
                if (done()) { observer.disconnect(); resolve(true); }
            });
            observer.observe(document.body, {subtree: true, childList: true, characterData: true});
            setTimeout(() => { observer.disconnect(); reject(new Error("timeout: " + text)); }, timeout);
            document.querySelector(selector).click();
        })""",
        [selector, text, timeout * 1000],
    )


def test_thousand_motions_are_listed_and_switch(browser, serve_viewer, big_dataset, tmp_path):
    """Every motion is listed (rows and dropdown, in name order), a switch shows the motion asked
    for (right after start, when the catalog may still be validating in the background, and once it
    is done), the two invalid motions end up marked invalid, and nothing is written. How fast it
    lists and switches: ``python benchmarks/bench_web.py`` (timings are not asserted in tests)."""
    before = tree_digest(big_dataset)
    viewer = serve_viewer(big_dataset)
    page = browser.new_page()
    page.goto(viewer.url)
    page.wait_for_function("document.querySelectorAll('.motionref-row').length === 1000", timeout=guard(60), polling=50)
    names = page.locator(".motionref-row").evaluate_all("rows => rows.map(r => r.dataset.name)")
    assert names == [f"motion_{i:04d}" for i in range(1000)]
    page.locator(f"[id=\"{viewer._dropdown_uuid}\"]").click()  # the dropdown holds every motion too
    options = page.locator("[role=option]").evaluate_all("os => os.map(o => o.textContent)")
    assert sorted(o.split(" · ")[0] for o in options if o.startswith("motion_")) == names
    page.keyboard.press("Escape")

    def switch(i: int) -> None:
        name = f"motion_{i:04d}"
        text = f"{name} · invalid, cannot be played" if i in (17, 503) else f"{name} · frame 0 / 39"
        click_and_wait_for_text(page, f".motionref-row[data-name={name}]", text, timeout=30.0 * GUARD_SCALE)
        assert viewer.current == name
        assert viewer.last_switch_seconds is not None  # the server recorded the switch

    for i in (250, 17):  # the catalog validates in the background meanwhile
        switch(i)
    # a wait for the background validation, not a speed bound
    assert eventually(viewer.catalog.counts, lambda c: not c["pending"], seconds=120) == {
        "pending": 0, "ok": 998, "invalid": 2}
    page.wait_for_function("document.querySelectorAll('.motionref-row.pending').length === 0", timeout=guard(30))
    assert page.locator(".motionref-row.invalid").evaluate_all("rs => rs.map(r => r.dataset.name)") == [
        "motion_0017", "motion_0503"]
    for i in (500, 999, 503, 3):
        switch(i)
    screenshot(page, tmp_path, "web_thousand.png")
    page.close()
    assert tree_digest(big_dataset) == before


def test_a_large_library_is_listed_a_page_at_a_time_and_loaded_when_shown(serve_viewer, tmp_path, monkeypatch):
    """Past `MAX_LISTED` matches the table and the dropdown list a page (the current motion always
    in it) and say how many match; the search pages through the rest. Only the motions shown stay
    loaded (the background validation reads the others and keeps none). No browser needed."""
    files = motion_files(walking("template", 30))
    for i in range(7):
        write_motion(tmp_path / f"motion_{i}", files)
    monkeypatch.setattr(web, "MAX_LISTED", 3)
    viewer = serve_viewer(tmp_path)

    def rows() -> list[str]:
        return re.findall(r'class="motionref-row [^"]*" data-name="([^"]+)"', viewer._table.content)

    assert viewer.current == "motion_0"
    assert rows() == ["motion_0", "motion_1", "motion_2"]
    assert len(viewer._dropdown.options) == 3 and "3 of 7 matches listed" in viewer._counts.content
    viewer.select("motion_5")  # beyond the page: shown in it, in place of its last row
    assert rows() == ["motion_0", "motion_1", "motion_5"] and viewer._dropdown.value.startswith("motion_5 ·")
    viewer._set_query("motion_6")
    assert rows() == ["motion_6"]
    viewer._set_query("")
    assert eventually(viewer.catalog.counts, lambda c: not c["pending"], seconds=60)["ok"] == 7
    assert viewer.catalog.loaded() == ["motion_0", "motion_5"]  # the motions shown, nothing else


# ---- command line -------------------------------------------------------------------------------
class FakeViewer:
    """Stands in for `WebViewer` in CLI tests (nothing is bound)."""

    made: list[dict] = []

    def __init__(self, dataset, **options):
        FakeViewer.made.append({"dataset": dataset, **options})
        self.catalog = type("C", (), {"dataset": dataset, "__len__": lambda self: 3})()
        self.port = options["port"]
        self.url = f"http://{options['host']}:{self.port}"

    def start(self):
        return self

    def wait(self):
        pass

    def stop(self):
        pass


def test_cli_serve_binds_loopback_and_warns_otherwise(monkeypatch, small_dataset, tmp_path):
    monkeypatch.setattr(web, "WebViewer", FakeViewer)
    FakeViewer.made.clear()
    runner = CliRunner()
    result = runner.invoke(app, ["serve", str(small_dataset), "--port", "8123"])
    assert result.exit_code == 0, result.output
    assert FakeViewer.made[-1]["host"] == "127.0.0.1" and FakeViewer.made[-1]["port"] == 8123
    assert "warning" not in result.output and "http://127.0.0.1:8123" in result.output
    result = runner.invoke(app, ["serve", str(small_dataset), "--host", "0.0.0.0", "--check",
                                 "--compare", str(small_dataset)])
    assert result.exit_code == 0, result.output
    assert "warning" in result.output and "0.0.0.0" in result.output
    assert FakeViewer.made[-1]["check"] is True and FakeViewer.made[-1]["compare"] == small_dataset
    result = runner.invoke(app, ["serve", str(tmp_path / "missing")])
    assert result.exit_code == 2 and "no such file or directory" in result.output  # a folder or a file
    result = runner.invoke(app, ["serve", str(small_dataset), "--compare", str(tmp_path / "missing")])
    assert result.exit_code == 2


def test_follow_offset_keeps_the_users_orbit():
    target = np.array([1.0, 0.0, 0.75])
    remembered = (np.array([2.0, -2.0, 0.5]), target)
    # the page caught up with the last target and the user orbited: take the new offset
    np.testing.assert_allclose(web_scene.follow_offset(np.array([1.0, 3.0, 1.75]), target, remembered), [0, 3, 1])
    # a report from before the last move (still looking at the old target): keep the offset
    np.testing.assert_allclose(web_scene.follow_offset(np.array([9.0, 9.0, 9.0]), np.zeros(3), remembered), [2, -2, 0.5])
    np.testing.assert_allclose(web_scene.follow_offset(np.array([1.0, 1.0, 1.0]), np.zeros(3), None), [1, 1, 1])


def test_is_loopback():
    assert web.is_loopback("127.0.0.1") and web.is_loopback("localhost") and web.is_loopback("::1")
    assert web.is_loopback("127.5.0.1")
    assert not web.is_loopback("0.0.0.0") and not web.is_loopback("192.168.1.4") and not web.is_loopback("example.org")
