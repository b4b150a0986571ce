"""three.js plays our GLB: in headless Chromium, three.js's own `GLTFLoader` loads the GLB of
generated speech (`gesture-cli generate speech.wav -o x.glb`, the procedural skinned body) and
of a take on the Mixamo rig (`gesture-cli motion take.bvh --rig mixamo_rig.bvh -o y.glb`), an
`AnimationMixer` plays its animation and a `WebGLRenderer` draws it:

- the skinned mesh's bones (read back from the page) stand, at keyframes, where NumPy forward
  kinematics of the tool's BVH of the same motion puts the joints, within 0.05 cm;
- screenshots at two times differ, and the console shows no error.

Screenshots are kept under target/test-artifacts/.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import glb
import numpy as np
import pytest
import webpage
from harness import data_dir, run_cli
from selenium.webdriver.common.by import By
from selenium.webdriver.remote.webdriver import WebDriver
from test_motion_reference import numpy_fk

TRINITY = data_dir() / "speech" / "trinity" / "audio3_20sec.wav"
ZEGGS = data_dir() / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
MIXAMO = data_dir() / "bvh" / "misc" / "mixamo_rig.bvh"
TOL_CM = 0.05

PAGE = """<!doctype html><html><head><meta charset="utf-8"><link rel="icon" href="data:,">
""" + webpage.IMPORT_MAP + """</head>
<body style="margin:0;background:#fff"><canvas id="view" width="480" height="480"></canvas>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
try {
  const q = new URLSearchParams(location.search);
  const gltf = await new GLTFLoader().loadAsync(q.get("glb"));
  let mesh = null;
  gltf.scene.traverse((o) => { if (o.isSkinnedMesh) mesh = o; });
  if (!mesh) throw new Error("no skinned mesh in " + q.get("glb"));
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xffffff);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
  const sun = new THREE.DirectionalLight(0xffffff, 2.0);
  sun.position.set(1, 2, -3);
  scene.add(sun);
  scene.add(gltf.scene);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  const clip = gltf.animations[0];
  mixer.clipAction(clip).play();
  // Frame the body at the first frame from the side it faces (the model's motion faces -Z).
  mixer.setTime(0);
  gltf.scene.updateMatrixWorld(true);
  const box = new THREE.Box3().setFromObject(mesh, true);
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length();
  const camera = new THREE.PerspectiveCamera(35, 1, size / 100, size * 10);
  const side = Number(q.get("side") || "1");
  camera.position.set(centre.x + 0.3 * size, centre.y + 0.1 * size, centre.z + side * 1.6 * size);
  camera.lookAt(centre);
  const canvas = document.getElementById("view");
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  window.pose = (t) => {
    mixer.setTime(t);
    gltf.scene.updateMatrixWorld(true);
    renderer.render(scene, camera);
    const v = new THREE.Vector3();
    return mesh.skeleton.bones.map((b) => [b.name, b.getWorldPosition(v).toArray()]);
  };
  window.ready = { duration: clip.duration, tracks: clip.tracks.length,
                   bones: mesh.skeleton.bones.length };
} catch (e) {
  console.error(e);
  window.failed = String((e && e.stack) || e);
}
</script></body></html>
"""


def sanitized(name: str) -> str:
    """A node name as three.js's PropertyBinding.sanitizeNodeName gives it."""
    return re.sub(r"[\[\]\.:/]", "", re.sub(r"\s", "_", name))


@pytest.fixture(scope="module")
def browser() -> Iterator[WebDriver]:
    yield from webpage.chromium()


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, str]]:
    root = tmp_path_factory.mktemp("three")
    (root / "three.html").write_text(PAGE)
    for url in webpage.serve(root):
        yield root, url


CASES = {
    "generate": (["generate", TRINITY], -1, "RightHand"),
    "rig": (["motion", ZEGGS, "--rig", MIXAMO], 1, "mixamorig:RightHand"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_threejs_plays_our_glb(
    case: str, browser: WebDriver, site: tuple[Path, str], tmp_path: Path
) -> None:
    args, side, wrist = CASES[case]
    for p in args[1:]:
        assert not isinstance(p, Path) or p.is_file(), f"{p} is missing"
    root, url = site
    out = root / f"{case}.glb"
    bvh = tmp_path / f"{case}.bvh"
    run_cli(*args, "-o", out, "--force")
    run_cli(*args, "-o", bvh)
    names, _, pos = numpy_fk(bvh)
    pos = pos.reshape(pos.shape[0], -1, 3)
    state = webpage.wait_for(browser, f"{url}/three.html?glb={case}.glb&side={side}")
    print(f"{case}: three.js loaded {state}")
    doc, bin_ = glb.read(out)
    times = glb.accessor(doc, bin_, doc["animations"][0]["samplers"][0]["input"])[:, 0]
    assert len(times) == pos.shape[0]
    assert state["bones"] == len(names), (state, len(names))
    index = {sanitized(n): j for j, n in enumerate(names)}
    frames = [len(times) // 4, len(times) // 2, 3 * len(times) // 4]
    shots, worst, wrist_err = [], 0.0, 0.0
    for k in frames:
        bones = browser.execute_script("return window.pose(arguments[0])", float(times[k]))
        assert [b for b, _ in bones] == [sanitized(n) for n in names]
        got_cm = np.array([p for _, p in bones]) * 100.0
        err = np.linalg.norm(got_cm - pos[k], axis=1)
        worst = max(worst, float(err.max()))
        wrist_err = max(wrist_err, float(err[index[sanitized(wrist)]]))
        png = browser.find_element(By.ID, "view").screenshot_as_png
        shots.append(png)
        webpage.save(f"threejs-{case}-{k}.png", png)
    print(f"{case}: {len(names)} bones at frames {frames}: worst {worst:.5f} cm from NumPy FK "
          f"of the BVH, {wrist}: {wrist_err:.5f} cm")
    assert wrist_err < TOL_CM and worst < TOL_CM
    changed = webpage.differing(shots[0], shots[1])
    print(f"{case}: {changed} pixels differ between frames {frames[0]} and {frames[1]}")
    assert changed > 300
    logs = webpage.severe(browser)
    assert not logs, logs
