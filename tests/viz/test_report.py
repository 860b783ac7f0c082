"""``motionref check --report``: one self-contained HTML file that a browser opens without errors."""

from __future__ import annotations

import base64
import os
import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

import motionref
from motionref.cli import app
from motionref.generate import generate
from motionref.robot import g1
from tests.viz.spiky import save_spiky_motion

os.environ.setdefault("MUJOCO_GL", "egl")
runner = CliRunner()
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("report")
    dataset = root / "ds"
    clean = generate("squat", seconds=4.0, seed=2)
    motionref.save_motion(clean, dataset / "a_clean")
    q = clean.joint_pos.copy()
    q[100, g1.JOINT_NAMES_ISAACLAB.index("left_knee")] += 0.5
    motionref.save_motion(clean.copy(joint_pos=q), dataset / "b_jump")
    broken = dataset / "c_broken"
    broken.mkdir()
    (broken / "joint_pos.csv").write_text("a,b\n1,abc\n")
    out = root / "report.html"
    result = runner.invoke(app, ["check", str(dataset), "--report", str(out)])
    assert result.exit_code == 1, result.output
    return out


def test_report_is_one_self_contained_file(report):
    page = report.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>")
    # no external resources: every src / href is inline data or an in-page anchor
    for ref in re.findall(r'(?:src|href)="([^"]*)"', page):
        assert ref.startswith(("data:image/png;base64,", "#")), ref
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    # 2 loadable motions x (timeline, joints, contact sheet) (or 2 plots each without OpenGL)
    assert len(images) >= 4
    for data in images:
        assert base64.b64decode(data)[:8] == b"\x89PNG\r\n\x1a\n"
    # summary table and sections for every motion, with the findings
    for name in ("a_clean", "b_jump", "c_broken"):
        assert f">{name}</a>" in page and f">{name}</h2>" in page
    assert "joint_jump" in page and "load_error" in page and "no findings" in page


def test_report_opens_in_headless_chromium(report, tmp_path):
    playwright = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.skip("chromium is not installed")
    errors: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
            page.goto(report.as_uri())
            page.wait_for_load_state("load")
            loaded = page.evaluate("Array.from(document.images).map(i => i.complete && i.naturalWidth > 0)")
            rows = page.evaluate("document.querySelectorAll('table')[0].rows.length")
            shot = tmp_path / "report.png"
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    assert errors == []
    assert loaded and all(loaded)
    assert rows == 4  # header + 3 motions
    assert shot.stat().st_size > 50_000


def test_report_shades_only_the_frames_a_finding_covers(tmp_path, monkeypatch):
    # 40 one-frame joint spikes 5 frames apart: the table keeps the largest per code and one
    # "N more" row whose span covers frames 4..206; the plots and the sheet get every finding
    import motionref.viz.plots as plots
    from motionref.validate.physical import EVERY_FINDING, check_motion
    from motionref.viz.report import CheckReport

    save_spiky_motion(tmp_path / "ds")
    shaded: list[list] = []
    real = plots.joint_figure

    def spy(motion, findings, *args, **kwargs):
        shaded.append(list(findings))
        return real(motion, findings, *args, **kwargs)

    monkeypatch.setattr(plots, "joint_figure", spy)
    monkeypatch.setattr(CheckReport, "_sheet", lambda self, motion, findings: "")  # plots only: fast
    out = tmp_path / "report.html"
    result = runner.invoke(app, ["check", str(tmp_path / "ds"), "--report", str(out)])
    assert result.exit_code == 1, result.output
    page = out.read_text()
    assert re.search(r"\d+ more joint jumps", page)  # the table still summarizes
    every = check_motion(motionref.load_motion(tmp_path / "ds" / "jumpy"), limits=EVERY_FINDING)
    assert len(shaded) == 1 and sorted(shaded[0], key=str) == sorted(every, key=str)
    assert not any("more" in f.message for f in shaded[0])
    covered = {frame for f in shaded[0] if f.frames for frame in range(f.frames[0], f.frames[1] + 1)}
    assert 7 not in covered and 5 in covered  # between two spikes: not shaded
