"""Browser viewer (``motionref serve``) timings on 1,000 motions, in headless Chromium.

    python benchmarks/bench_web.py [--motions 1000] [--chromium /usr/bin/chromium]

Prints, with the targets the tests used to assert (tests now assert behaviour only):
- listing the dataset (`WebViewer.list_seconds`) and starting the viewer: target < 2 s each;
- the page showing every row after ``goto``, against a bare viser page (viser's own start):
  target < baseline + 2 s;
- switching motions while the catalog validates and after: server side (`last_switch_seconds`)
  target < 0.2 s; seen in the page (the switch plus software-WebGL frames) target < 2 s;
- playback rate in the page: frames per second of wall-clock time while playing (about 50).
Needs viser, Playwright and a Chromium binary (Debian's ``chromium``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from motionref import quat
from motionref.io.folder import motion_files
from motionref.robot import g1
from motionref.robot.kinematics import motion_from_root_and_joints

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def write_dataset(root: Path, count: int, frames: int = 40) -> None:
    t = np.arange(frames) / 50.0
    base = np.column_stack([0.4 * t, 0.2 * np.sin(t), np.full(frames, g1.STANDING_PELVIS_HEIGHT)])
    joints = np.zeros((frames, 29))
    joints[:, g1.JOINT_NAMES_ISAACLAB.index("left_knee")] = 0.3 + 0.3 * np.sin(3 * t)
    files = motion_files(motion_from_root_and_joints("template", base, quat.from_z_angle(0.2 * np.sin(t)), joints))
    for i in range(count):
        folder = root / f"motion_{i:04d}"
        folder.mkdir(parents=True)
        for name, data in files.items():
            (folder / name).write_bytes(data)


def timed_click(page, selector: str, text: str, timeout: float = 10.0) -> float:
    """Click ``selector``; seconds until ``text`` is in the page (a mutation observer in the page)."""
    t0, t1 = page.evaluate(
        """([selector, text, timeout]) => new Promise((resolve, reject) => {
            const t0 = performance.now();
            const done = () => document.body.textContent.includes(text);
            const observer = new MutationObserver(() => {
                if (done()) { observer.disconnect(); resolve([t0, performance.now()]); }
            });
            observer.observe(document.body, {subtree: true, childList: true, characterData: true});
            setTimeout(() => { observer.disconnect(); reject(new Error("timeout: " + text)); }, timeout);
            document.querySelector(selector).click();
        })""",
        [selector, text, timeout * 1000],
    )
    return (t1 - t0) / 1000.0


def bare_viser_seconds(browser) -> float:
    import viser

    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        server.gui.add_html('<div class="baseline">ready</div>')
        page = browser.new_page()
        started = time.perf_counter()
        page.goto(f"http://127.0.0.1:{server.get_port()}")
        page.wait_for_selector(".baseline", timeout=30_000)
        seconds = time.perf_counter() - started
        page.close()
        return seconds
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def ms(values) -> str:
    return ", ".join(f"{v * 1000:.0f}" for v in values)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motions", type=int, default=1000)
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = parser.parse_args(argv)
    from playwright.sync_api import sync_playwright

    from motionref.viz.web import WebViewer

    work = Path(tempfile.mkdtemp(prefix="bench-web-"))
    try:
        write_dataset(work / "ds", args.motions)
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch_persistent_context(
                str(work / "profile"), executable_path=args.chromium, args=CHROMIUM_ARGS, headless=True,
                viewport={"width": 1400, "height": 900})
            baseline = bare_viser_seconds(browser)
            started = time.perf_counter()
            viewer = WebViewer(work / "ds", host="127.0.0.1", port=0).start()
            startup = time.perf_counter() - started
            try:
                page = browser.new_page()
                loaded = time.perf_counter()
                page.goto(viewer.url)
                page.wait_for_function(f"document.querySelectorAll('.motionref-row').length === {args.motions}",
                                       timeout=120_000, polling=20)
                page_list = time.perf_counter() - loaded

                def switch(i: int) -> tuple[float, float]:
                    time.sleep(1.0)  # let the page finish drawing the previous switch (software WebGL)
                    name = f"motion_{i:04d}"
                    seen = timed_click(page, f".motionref-row[data-name={name}]", f"{name} · frame 0 / 39", 30.0)
                    return viewer.last_switch_seconds or 0.0, seen

                last = args.motions - 1
                while_validating = [switch(i) for i in (last // 4, last // 2)]
                deadline = time.monotonic() + 300
                while viewer.catalog.counts()["pending"] and time.monotonic() < deadline:
                    time.sleep(0.2)
                settled = [switch(i) for i in (last, 0, last // 3, 3)]

                page.get_by_role("button", name="Play", exact=True).click()
                time.sleep(0.5)
                # sample the server's frame often enough to count the loops of the 40-frame motion
                played, previous, t0 = 0, viewer.state.frame, time.monotonic()
                while time.monotonic() - t0 < 3.0:
                    time.sleep(0.05)
                    now = viewer.state.frame
                    played += (now - previous) % viewer.state.frames
                    previous = now
                rate_window = time.monotonic() - t0
                page.close()
            finally:
                viewer.stop()
            browser.close()
    finally:
        shutil.rmtree(work, ignore_errors=True)

    print(f"{args.motions} motions:")
    print(f"  listing           {viewer.list_seconds * 1000:7.0f} ms   (target < 2000)")
    print(f"  viewer start      {startup * 1000:7.0f} ms   (target < 2000)")
    print(f"  page shows rows   {page_list * 1000:7.0f} ms   (bare viser page {baseline * 1000:.0f} ms; "
          f"target < baseline + 2000)")
    print(f"  switch, validating: server {ms(s for s, _ in while_validating)} ms, page {ms(p for _, p in while_validating)} ms")
    print(f"  switch, settled:    server {ms(s for s, _ in settled)} ms, page {ms(p for _, p in settled)} ms "
          "(targets: server < 200, page < 2000)")
    print(f"  playback          about {played / rate_window:.0f} frames/s of wall-clock time (target 50)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
