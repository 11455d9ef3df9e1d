"""A real headless Chromium driven through the DevTools protocol, for the viewer's tests, its benchmark
and its screenshots (docs/viewer.md): Debian's `chromium`, started with a free debugging port, and
the `websockets` client the project already depends on, so that no driver binary is downloaded.

WebGL in headless Chromium without a GPU is SwiftShader (software), which Chromium only enables
with `--enable-unsafe-swiftshader`; `SOFTWARE_WEBGL` holds the flags the pages are tested with.
"""

from __future__ import annotations

import base64
import io
import itertools
import json
import os
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

CHROMIUM = "chromium"
SOFTWARE_WEBGL = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader")
"""WebGL through SwiftShader, Chromium's software rasteriser (what a machine without GPU drivers gets)."""
AUTOPLAY = "--autoplay-policy=no-user-gesture-required"
WINDOW = (1200, 700)
START_TIMEOUT_S = 20.0
POLL_S = 0.05


def fake_microphone(wav: Path) -> tuple[str, ...]:
    """Flags that give the page a microphone playing `wav` (looped) instead of a real device."""
    return ("--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream",
            f"--use-file-for-fake-audio-capture={wav}")  # fmt: skip


class Browser:
    """One headless Chromium with one page: `open(url)`, `evaluate(js)`, `wait_for(js)`,
    `screenshot()`; a context manager that ends the browser and removes its profile folder.
    RuntimeError when Chromium does not start within START_TIMEOUT_S."""

    def __init__(self, *flags: str, window: tuple[int, int] = WINDOW) -> None:
        from websockets.sync.client import connect

        self.profile = Path(tempfile.mkdtemp(prefix="gesture-chromium-"))
        sandbox = ("--no-sandbox",) if os.geteuid() == 0 else ()
        self.process = subprocess.Popen(
            [CHROMIUM, "--headless=new", *sandbox, f"--user-data-dir={self.profile}",
             "--remote-debugging-port=0", f"--window-size={window[0]},{window[1]}", "--no-first-run",
             "--hide-scrollbars", *flags, "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        port = self._debugging_port()
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list") as answer:
            page = next(t for t in json.load(answer) if t["type"] == "page")
        self.socket = connect(page["webSocketDebuggerUrl"], max_size=None)
        self.ids = itertools.count(1)

    def _debugging_port(self) -> int:
        active = self.profile / "DevToolsActivePort"
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if active.is_file() and (lines := active.read_text().splitlines()):
                return int(lines[0])
            if self.process.poll() is not None:
                break
            time.sleep(POLL_S)
        self.close()
        raise RuntimeError(f"{CHROMIUM} did not start within {START_TIMEOUT_S:g} s")

    def call(self, method: str, **params) -> dict:
        """The result of DevTools command `method`; RuntimeError with its message when it fails."""
        number = next(self.ids)
        self.socket.send(json.dumps({"id": number, "method": method, "params": params}))
        while (message := json.loads(self.socket.recv()))["id" if "id" in message else "method"] != number:
            pass
        if "error" in message:
            raise RuntimeError(f"{method}: {message['error']}")
        return message["result"]

    def evaluate(self, expression: str):
        """The JSON value of `expression` in the page (a promise is awaited; as a user's gesture, so
        media may play); RuntimeError when it throws."""
        result = self.call(
            "Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True, userGesture=True
        )
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression[:60]}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout_s: float):
        """The first truthy value of `expression`, polled; TimeoutError after `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        while not (value := self.evaluate(expression)):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{expression} stayed false for {timeout_s:g} s")
            time.sleep(POLL_S)
        return value

    def open(self, url: str) -> None:
        self.call("Page.navigate", url=url)

    def screenshot(self) -> np.ndarray:
        """The page's viewport as `(height, width, 3)` uint8 RGB (CSS pixels at device scale 1)."""
        from PIL import Image

        return np.asarray(Image.open(io.BytesIO(self.png())).convert("RGB"))

    def png(self) -> bytes:
        """The viewport as PNG bytes."""
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        if getattr(self, "socket", None) is not None:
            self.socket.close()
        self.process.terminate()
        try:
            self.process.wait(timeout=START_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
