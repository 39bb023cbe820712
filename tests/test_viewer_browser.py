"""`activenav run --serve` in a real browser: rerun's web viewer, loaded in headless Chromium,
receives the recording's entities (the global map's cell colours appear on screen; before the
viewer connects to the recording they do not). Skipped where no Chromium is installed (Debian:
`apt install chromium`)."""

import importlib.util
import time
from pathlib import Path

import pytest

pytest.importorskip("websocket", reason="websocket-client (the test extra) drives the browser")

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "viewer_screenshot.py"
spec = importlib.util.spec_from_file_location("viewer_screenshot", SCRIPT)
viewer_screenshot = importlib.util.module_from_spec(spec)
spec.loader.exec_module(viewer_screenshot)

BROWSER = viewer_screenshot.find_browser()
pytestmark = pytest.mark.skipif(BROWSER is None, reason="no Chromium on PATH (Debian: apt install chromium)")


def test_the_served_viewer_shows_the_recording_in_chromium():
    proc, url = viewer_screenshot.serve_episode(max_steps=15)
    try:
        assert url.startswith("http://localhost:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy")
        with viewer_screenshot.HeadlessChromium(BROWSER) as browser:
            browser.navigate(url.split("?")[0])  # the viewer alone, not connected to the recording
            empty = None
            for _ in range(6):  # until its page has drawn
                time.sleep(3)
                empty = browser.screenshot()
                if len(empty) > 20_000:
                    break
            before = viewer_screenshot.map_pixels(empty)
            after = viewer_screenshot.map_pixels(viewer_screenshot.capture(browser, url, timeout_s=180, poll_s=3))
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    # the viewer's own page has a few pixels of these greys / blues in its text and icons
    assert before["explored"] < 500 and before["obstacle"] < 50, before
    # the map, crop and their cells arrived: thousands of pixels of explored floor, hundreds of walls
    assert after["explored"] > 2000 and after["obstacle"] > 200, after
