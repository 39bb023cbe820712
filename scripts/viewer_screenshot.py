"""A screenshot of rerun's web viewer showing a served `activenav run` (docs/viewer.png).

    python scripts/viewer_screenshot.py [--out docs/viewer.png] [--max-steps 110]

Starts `activenav run --episode 0 --planner fbe --camera heuristic --max-steps N --serve`, opens the
viewer URL it prints in headless Chromium (Debian's `chromium` package; software WebGL through
SwiftShader) driven over the DevTools protocol (`websocket-client`, in the test extra), waits until
the map layers are on screen and the picture has stopped changing (the viewer follows the
recording to its last step), writes the PNG atomically and stops both processes. Needs a
`chromium` (or `chromium-browser`, `google-chrome`) on PATH and ports 9876 / 9090 free.
"""

from __future__ import annotations

import argparse
import base64
import json
import queue
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import cv2
import numpy as np

from activenav.io.atomic import write_bytes

ROOT = Path(__file__).resolve().parents[1]
BROWSERS = ("chromium", "chromium-browser", "google-chrome")
WINDOW = (1600, 1000)
"""Browser window size, pixels (width, height)."""


def find_browser() -> str | None:
    """The first Chromium-like browser on PATH, or None."""
    return next((path for path in map(shutil.which, BROWSERS) if path), None)


def map_pixels(png: bytes) -> dict[str, int]:
    """Pixels of each global-map cell colour (activenav.app.viz_frame.MAP_COLOURS) in a screenshot: the
    viewer draws images with nearest-neighbour sampling, so the exact colours survive."""
    from activenav.app.viz_frame import MAP_COLOURS

    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
    return {name: int(np.all(image == np.array(rgb, np.uint8), axis=-1).sum()) for name, rgb in MAP_COLOURS.items()}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class HeadlessChromium:
    """A headless Chromium with one page, driven over the DevTools protocol."""

    def __init__(self, browser: str, window=WINDOW):
        import websocket  # websocket-client

        port = _free_port()
        self._profile = tempfile.TemporaryDirectory(prefix="activenav-chromium-")
        self._proc = subprocess.Popen(
            [browser, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--no-first-run", f"--user-data-dir={self._profile.name}", f"--window-size={window[0]},{window[1]}",
             f"--remote-debugging-port={port}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 30
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=2) as reply:
                    pages = [t for t in json.load(reply) if t.get("type") == "page"]
                if pages:
                    break
            except OSError:
                pass
            if time.monotonic() > deadline or self._proc.poll() is not None:
                self.close()
                raise RuntimeError(f"{browser} did not open its DevTools port")
            time.sleep(0.2)
        self._ws = websocket.create_connection(pages[0]["webSocketDebuggerUrl"], timeout=60, suppress_origin=True)
        self._id = 0

    def call(self, method: str, **params) -> dict:
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = json.loads(self._ws.recv())
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})

    def navigate(self, url: str) -> None:
        self.call("Page.enable")
        self.call("Page.navigate", url=url)

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        ws = getattr(self, "_ws", None)
        if ws is not None:
            ws.close()
        self._proc.terminate()
        try:
            self._proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
        self._profile.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _pump(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line)


def serve_episode(max_steps: int, timeout_s: float = 300) -> tuple[subprocess.Popen, str]:
    """`activenav run ... --serve` started; (the process, the viewer URL it printed) once the
    episode is over and the whole recording is served."""
    command = [sys.executable, "-m", "activenav.app.cli", "run", "--episode", "0", "--planner", "fbe", "--camera",
               "heuristic", "--max-steps", str(max_steps), "--serve"]
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_pump, args=(proc.stdout, lines), daemon=True).start()
    deadline = time.monotonic() + timeout_s
    line = ""
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            line = lines.get(timeout=1.0)
        except queue.Empty:
            continue
        if line.startswith("serving the recording at "):
            return proc, line.split()[4]
    proc.kill()
    proc.wait()
    raise RuntimeError(f"`{' '.join(command[2:])}` did not serve a recording (last output: {line.strip()!r})")


def capture(browser: HeadlessChromium, url: str, timeout_s: float = 240, poll_s: float = 5) -> bytes:
    """The viewer at `url` once the map is on screen and two screenshots `poll_s` apart are equal."""
    browser.navigate(url)
    last = None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(poll_s)
        shot = browser.screenshot()
        if shot == last and map_pixels(shot)["explored"] > 0:
            return shot
        last = shot
    raise RuntimeError(f"the viewer at {url} did not settle within {timeout_s:.0f} s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "viewer.png")
    parser.add_argument("--max-steps", type=int, default=110)
    args = parser.parse_args(argv)
    browser_path = find_browser()
    if browser_path is None:
        print(f"viewer_screenshot: no browser on PATH (one of {', '.join(BROWSERS)})", file=sys.stderr)
        return 1
    proc, url = serve_episode(args.max_steps)
    try:
        with HeadlessChromium(browser_path) as browser:
            png = capture(browser, url)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    write_bytes(args.out, png)
    print(f"{args.out}: {map_pixels(png)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
