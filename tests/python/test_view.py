"""`gesture-cli view`: the self-contained HTML viewer, opened in real headless Chromium (Debian's
`chromium` + `chromium-driver`, driven by Selenium): it loads without console errors, plays,
scrubs and orbits, and canvas screenshots at two times differ. Screenshots are kept under
`target/test-artifacts/`."""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from harness import data_dir, run_cli
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.remote.webdriver import WebDriver
from webpage import chromium, differing, save, severe


@pytest.fixture(scope="module")
def browser() -> Iterator[WebDriver]:
    """Headless Chromium (webpage.chromium) that may play audio without a click."""
    yield from chromium("1000,700", ("--autoplay-policy=no-user-gesture-required",))


def canvas_png(driver: WebDriver) -> bytes:
    return driver.find_element(By.ID, "view").screenshot_as_png


def open_page(driver: WebDriver, page: Path) -> None:
    driver.get(page.as_uri())
    deadline = time.monotonic() + 30
    while not driver.execute_script("return !!window.gestureViewer"):
        assert time.monotonic() < deadline, f"viewer did not start: {severe(driver)}"
        time.sleep(0.1)


def test_viewer_plays_the_take_with_its_speech(tmp_path: Path, browser: WebDriver) -> None:
    d = data_dir() / "paired" / "zeggs"
    page = tmp_path / "take.html"
    run_cli("view", d / "067_Speech_2_x_1_0.bvh", "--audio", d / "067_Speech_2_x_1_0.wav",
            "--start", "10", "--duration", "8", "-o", page)
    html = page.read_text()
    assert "data:audio/wav;base64," in html
    assert not re.search(r"""(src|href)\s*=\s*["']?https?:""", html), "no network access"
    open_page(browser, page)
    assert severe(browser) == []
    assert abs(browser.execute_script("return gestureViewer.duration") - 8.0) < 1e-6

    browser.find_element(By.ID, "play").click()
    time.sleep(1.5)
    assert browser.execute_script("return gestureViewer.playing()")
    t1 = browser.execute_script("return gestureViewer.time()")
    assert 0.5 < t1 < 4.0, t1
    clock = "audio" if browser.execute_script("return gestureViewer.audioClock()") else "fallback"
    print(f"played {t1:.2f} s in 1.5 s on the {clock} clock")
    browser.find_element(By.ID, "play").click()  # pause
    paused_at = browser.execute_script("return gestureViewer.time()")
    time.sleep(0.3)
    assert browser.execute_script("return gestureViewer.time()") == paused_at
    first = canvas_png(browser)
    save("view_playing.png", first)

    # Scrub: the slider moves the clock; the skeleton is elsewhere 5 s later.
    browser.execute_script(
        "const s = document.getElementById('scrub'); s.value = '6.5';"
        "s.dispatchEvent(new Event('input'));"
    )
    assert abs(browser.execute_script("return gestureViewer.time()") - 6.5) < 1e-6
    time.sleep(0.2)
    later = canvas_png(browser)
    save("view_scrubbed.png", later)
    assert differing(first, later) > 100

    # Orbit: dragging the canvas turns the camera while time stands still.
    canvas = browser.find_element(By.ID, "view")
    ActionChains(browser).click_and_hold(canvas).move_by_offset(150, 0).release().perform()
    time.sleep(0.2)
    turned = canvas_png(browser)
    save("view_orbited.png", turned)
    assert differing(later, turned) > 100
    assert abs(browser.execute_script("return gestureViewer.time()") - 6.5) < 1e-6

    # Speed: at 2x the clock runs about twice as fast.
    browser.execute_script("gestureViewer.seek(0)")
    browser.execute_script(
        "const s = document.getElementById('speed'); s.value = '2';"
        "s.dispatchEvent(new Event('change'));"
    )
    browser.execute_script("gestureViewer.play()")
    time.sleep(1.0)
    t2 = browser.execute_script("return gestureViewer.time()")
    browser.execute_script("gestureViewer.pause()")
    assert 1.4 < t2 < 3.5, t2
    assert severe(browser) == [], "no console errors while playing"


def test_viewer_of_a_still_pose_does_not_move(tmp_path: Path, browser: WebDriver) -> None:
    bvh = data_dir() / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
    take = tmp_path / "take.npy"
    run_cli("motion", bvh, "-o", take)
    still = tmp_path / "still.npy"
    np.save(still, np.repeat(np.load(take)[:1], 30, axis=0))
    still.with_suffix(".json").write_text(take.with_suffix(".json").read_text())
    page = tmp_path / "still.html"
    run_cli("view", still, "-o", page)  # no audio: the performance clock drives it
    open_page(browser, page)
    a = canvas_png(browser)
    browser.execute_script("gestureViewer.seek(1.2)")
    time.sleep(0.2)
    b = canvas_png(browser)
    assert differing(a, b) == 0
    assert severe(browser) == []


@pytest.mark.parametrize(
    ("case", "message"),
    [("extension", "must end in .html"), ("audio", "no such file"), ("not-audio", "not a WAV")],
)
def test_view_bad_input_is_a_usage_error(tmp_path: Path, case: str, message: str) -> None:
    bvh = data_dir() / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
    text = tmp_path / "notes.txt"
    text.write_text("not audio")
    args: list[str | Path] = {
        "extension": [bvh, "-o", tmp_path / "a.htm5"],
        "audio": [bvh, "--audio", tmp_path / "none.wav", "-o", tmp_path / "a.html"],
        "not-audio": [bvh, "--audio", text, "-o", tmp_path / "a.html"],
    }[case]
    proc = run_cli("view", *args, check=False)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
