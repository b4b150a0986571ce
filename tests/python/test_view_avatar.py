"""`gesture-cli view --avatar`: the page draws the user's skinned avatar (humanoid.py's A-pose
test humanoid, GLB and VRM 1.0) with the motion retargeted onto it, with its own WebGL2 code.

In headless Chromium: no console errors, a WebGL2 context, the avatar covers a plausible part of
the canvas and moves between two times; and the skinning is checked for real: the page's
`gestureViewer.skinned(frame, vertex)` (linear blend skinning of the embedded mesh and
matrices) matches NumPy's linear blend skinning of the GLB that `generate --rig` writes (its
"gesture" animation evaluated, world matrices × inverse bind matrices, weights) within 1e-3 cm.
Screenshots are kept under `target/test-artifacts/`."""

from __future__ import annotations

import io
import time
from pathlib import Path

import humanoid as hum
import numpy as np
import pytest
from harness import data_dir, run_cli
from PIL import Image
from selenium.webdriver.remote.webdriver import WebDriver
from test_view import browser, canvas_png, differing, open_page, save, severe  # noqa: F401

BACKGROUND = np.array([0.91, 0.93, 0.95]) * 255


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("view_avatar")
    wav = data_dir() / "speech" / "trinity" / "audio3_20sec.wav"
    run_cli("generate", wav, "-o", d / "src.npy")
    out = {"dir": d, "wav": wav, "src": d / "src.npy"}
    for name, kw in (("glb", {}), ("vrm", {"vrm": True})):
        rig = hum.write_glb(d / f"humanoid.{name}", *hum.build(**kw))
        run_cli("generate", wav, "--rig", rig, "-o", d / f"{name}_out.glb")
        page = d / f"{name}.html"
        run_cli("view", d / "src.npy", "--audio", wav, "--avatar", rig, "-o", page)
        out[name] = {"rig": rig, "glb": d / f"{name}_out.glb", "page": page}
    return out


def numpy_skinning(glb: Path) -> tuple[np.ndarray, int]:
    """Skinned positions `[frames, vertices, 3]` (metres) of the written GLB's "gesture"
    animation, and the number of frames."""
    doc, binary = hum.read_gltf(glb)
    ev = hum.evaluate(doc, binary, "gesture")
    world = ev["world"]
    skin = doc["skins"][0]
    ibm = hum.accessor(doc, binary, skin["inverseBindMatrices"]).astype(float)
    ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major
    joint_nodes = skin["joints"]
    mats = np.einsum("fjab,jbc->fjac", world[:, joint_nodes], ibm)
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    pos = hum.accessor(doc, binary, attrs["POSITION"]).astype(float)
    jts = hum.accessor(doc, binary, attrs["JOINTS_0"]).astype(int)
    wts = hum.accessor(doc, binary, attrs["WEIGHTS_0"]).astype(float)
    p = np.concatenate([pos, np.ones((len(pos), 1))], 1)
    out = np.zeros((len(world), len(pos), 3))
    for i in range(4):
        m = mats[:, jts[:, i]]  # [frames, vertices, 4, 4]
        out += wts[None, :, i, None] * np.einsum("fvab,vb->fva", m, p)[..., :3]
    return out, len(world)


def avatar_pixels(png: bytes) -> int:
    x = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    return int((np.abs(x - BACKGROUND).max(axis=2) > 30).sum())


@pytest.mark.parametrize("name", ["glb", "vrm"])
def test_page_draws_the_skinned_avatar(work: dict, name: str, browser: WebDriver) -> None:  # noqa: F811
    page = work[name]["page"]
    html = page.read_text()
    assert "data:audio/wav;base64," in html
    assert "https://" not in html and "http://" not in html, "no network access"
    open_page(browser, page)
    assert severe(browser) == []
    assert browser.execute_script("return gestureViewer.webgl")
    assert browser.execute_script(
        "return document.getElementById('view').getContext('webgl2') !== null")
    frames = browser.execute_script("return gestureViewer.frames")
    assert frames == 399, frames

    browser.execute_script("gestureViewer.seek(2.0)")
    time.sleep(0.3)
    first = canvas_png(browser)
    browser.execute_script("gestureViewer.seek(8.0)")
    time.sleep(0.3)
    later = canvas_png(browser)
    save(f"view_avatar_{name}_2s.png", first)
    save(f"view_avatar_{name}_8s.png", later)
    w, h = Image.open(io.BytesIO(first)).size
    covered = avatar_pixels(first)
    moved = differing(first, later)
    print(f"{name}: avatar covers {covered} of {w * h} pixels ({covered / (w * h):.1%}); "
          f"{moved} pixels differ between 2 s and 8 s")
    assert 0.01 * w * h < covered < 0.6 * w * h
    assert moved > 200

    # Playing moves the clock as the stick figure's page does.
    browser.execute_script("gestureViewer.seek(0); gestureViewer.play()")
    time.sleep(1.0)
    t = browser.execute_script("return gestureViewer.time()")
    browser.execute_script("gestureViewer.pause()")
    assert 0.4 < t < 3.0, t
    assert severe(browser) == [], "no console errors while playing"


@pytest.mark.parametrize("name", ["glb", "vrm"])
def test_page_skinning_is_the_written_glbs(work: dict, name: str, browser: WebDriver) -> None:  # noqa: F811
    expected, frames = numpy_skinning(work[name]["glb"])
    open_page(browser, work[name]["page"])
    assert browser.execute_script("return gestureViewer.frames") == frames
    n_v = browser.execute_script("return gestureViewer.vertexCount")
    assert n_v == expected.shape[1]
    rng = np.random.default_rng(3)
    picks = [(f, v) for f in (0, 1, frames // 3, frames // 2, frames - 1)
             for v in rng.choice(n_v, 25, replace=False)]
    got = np.array(browser.execute_script(
        "return arguments[0].map(p => gestureViewer.skinned(p[0], p[1]))",
        [[int(f), int(v)] for f, v in picks]))
    want = np.array([expected[f, v] for f, v in picks])
    err_cm = np.linalg.norm(got - want, axis=1) * 100
    moved_cm = np.linalg.norm(expected[frames // 2] - expected[0], axis=1).max() * 100
    print(f"{name}: page vs NumPy skinning of the GLB, {len(picks)} vertices: max "
          f"{err_cm.max():.2e} cm (vertices move up to {moved_cm:.1f} cm)")
    assert err_cm.max() < 1e-3
    assert moved_cm > 1.0, "the avatar moves"


def test_refusals_name_the_file(work: dict, tmp_path: Path) -> None:
    bad = tmp_path / "broken.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    page = tmp_path / "p.html"
    proc = run_cli("view", work["src"], "--avatar", bad, "-o", page, check=False)
    assert proc.returncode != 0 and "broken.glb" in proc.stderr, proc.stderr
    assert not page.exists()
    proc = run_cli("view", work["src"], work["src"], "--avatar", work["glb"]["rig"], "-o", page,
                   check=False)
    assert proc.returncode != 0 and "one motion" in proc.stderr, proc.stderr
    assert not page.exists()
    # A skeleton without a body (BVH rig) cannot be drawn.
    bvh = tmp_path / "rig.bvh"
    run_cli("generate", work["wav"], "--rig", work["glb"]["rig"], "-o", bvh)
    proc = run_cli("view", work["src"], "--avatar", bvh, "-o", page, check=False)
    assert proc.returncode != 0 and "rig.bvh" in proc.stderr, proc.stderr
    assert not page.exists()


def test_render_draws_the_avatar_in_software(work: dict, tmp_path: Path) -> None:
    """`render --avatar`: CPU skinning and z-buffered triangles, a front and a side view."""
    from PIL import ImageSequence

    gif = tmp_path / "avatar.gif"
    run_cli("render", work["src"], "--avatar", work["glb"]["rig"], "--duration", "6", "-o", gif)
    with Image.open(gif) as im:
        frames = [np.asarray(f.convert("RGB"), dtype=np.int16) for f in ImageSequence.Iterator(im)]
    assert len(frames) == 120 and frames[0].shape == (320, 640, 3)
    bg = frames[0][2, 2]
    covered = [int((np.abs(f - bg).max(axis=2) > 30).sum()) for f in (frames[0], frames[100])]
    moved = int((np.abs(frames[20] - frames[100]).max(axis=2) > 40).sum())
    ARTIFACTS = Path(__file__).resolve().parents[2] / "target" / "test-artifacts"
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    Image.fromarray(frames[100].astype(np.uint8)).save(ARTIFACTS / "render_avatar_5s.png")
    print(f"render --avatar: avatar covers {covered} of {320 * 640} pixels; {moved} pixels "
          f"differ between 1 s and 5 s")
    for c in covered:
        assert 0.02 * 320 * 640 < c < 0.5 * 320 * 640
    assert moved > 200
    # Both views hold the body.
    for half in (frames[0][:, :320], frames[0][:, 320:]):
        assert (np.abs(half - bg).max(axis=2) > 30).sum() > 1000
    png = tmp_path / "avatar.png"
    run_cli("render", work["src"], "--avatar", work["vrm"]["rig"], "-o", png, "--sheet-frames", "3")
    with Image.open(png) as im:
        assert im.size == (640, 960)
    proc = run_cli("render", work["src"], work["src"], "--avatar", work["glb"]["rig"], "-o",
                   tmp_path / "two.gif", check=False)
    assert proc.returncode != 0 and "one motion" in proc.stderr
