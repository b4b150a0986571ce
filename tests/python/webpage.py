"""Headless Chromium (Debian's chromium + chromedriver through Selenium) on pages served from
127.0.0.1 with the npm packages of target/node (ES modules do not load from file://), for the
tests that run three.js and three-vrm on our files."""

from __future__ import annotations

import functools
import http.server
import io
import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from harness import REPO
from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.remote.webdriver import WebDriver

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
ARTIFACTS = REPO / "target" / "test-artifacts"
NODE_MODULES = Path(os.environ.get("GESTURE_NODE_MODULES", REPO / "target" / "node" / "node_modules"))
PACKAGES = ("three", "@pixiv/three-vrm", "@pixiv/three-vrm-animation")

IMPORT_MAP = """<script type="importmap">{"imports": {
  "three": "/node_modules/three/build/three.module.js",
  "three/addons/": "/node_modules/three/examples/jsm/",
  "@pixiv/three-vrm": "/node_modules/@pixiv/three-vrm/lib/three-vrm.module.js",
  "@pixiv/three-vrm-animation":
    "/node_modules/@pixiv/three-vrm-animation/lib/three-vrm-animation.module.js"
}}</script>"""


def chromium(window: str = "900,700", extra: tuple[str, ...] = ()) -> Iterator[WebDriver]:
    """Headless Chromium with WebGL (SwiftShader) and a `window` (width,height), with `extra`
    switches; the driver path is given so that selenium-manager downloads nothing. Quits however
    the tests end."""
    assert CHROMIUM.exists() and CHROMEDRIVER.exists(), (
        "these tests need Debian's chromium and chromium-driver (scripts/test.sh installs them)"
    )
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", f"--window-size={window}",
                "--disable-dev-shm-usage", "--enable-unsafe-swiftshader", *extra):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    try:
        yield driver
    finally:
        driver.quit()


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


def serve(root: Path) -> Iterator[str]:
    """Serves `root` (with `node_modules` linked in) on 127.0.0.1; gives the base URL and
    always shuts the server down."""
    for p in PACKAGES:
        assert (NODE_MODULES / p).is_dir(), f"{NODE_MODULES}/{p} is missing: scripts/test.sh installs it"
    link = root / "node_modules"
    if not link.exists():
        link.symlink_to(NODE_MODULES, target_is_directory=True)
    handler = functools.partial(_Quiet, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


def severe(driver: WebDriver) -> list[dict]:
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def wait_for(driver: WebDriver, url: str, timeout: float = 60) -> dict:
    """Opens `url` and waits for the page's `window.ready` (or `window.failed`)."""
    driver.get(url)
    deadline = time.monotonic() + timeout
    while True:
        state = driver.execute_script("return {ready: window.ready || null, failed: window.failed || null}")
        assert not state["failed"], f"page failed: {state['failed']}; console: {severe(driver)}"
        if state["ready"]:
            return state["ready"]
        assert time.monotonic() < deadline, f"page did not load: {severe(driver)}"
        time.sleep(0.2)


def differing(a: bytes, b: bytes) -> int:
    """Pixels whose grey level differs by more than 40."""
    x = np.asarray(Image.open(io.BytesIO(a)).convert("L"), dtype=np.int16)
    y = np.asarray(Image.open(io.BytesIO(b)).convert("L"), dtype=np.int16)
    assert x.shape == y.shape
    return int((np.abs(x - y) > 40).sum())


def save(name: str, png: bytes) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / name
    path.write_bytes(png)
    print(f"screenshot: {path}")
    return path
