"""glTF 2.0 output (`gesture-cli motion in.bvh -o out.glb`, `gesture-cli generate speech.wav -o
out.glb`) read by two real clients:

- the Khronos glTF validator (npm `gltf-validator`, installed by scripts/test.sh into
  target/node) must report no error on files written from real captures and real speech;
- Blender's own glTF importer must put every joint (pose bone heads, converted back from
  Blender's +Z up to glTF's +Y up, metres to cm) where our forward kinematics of the same BVH
  puts it, within 0.05 cm, at several frames.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from harness import REPO, cli_path, data_dir

CLI = str(cli_path())
NODE_MODULES = Path(os.environ.get("GESTURE_NODE_MODULES", REPO / "target" / "node" / "node_modules"))
BLENDER_SCRIPT = REPO / "tests" / "blender" / "import_gltf.py"
TOL_CM = 0.05

BANDAI = data_dir() / "bvh" / "bandai" / "dataset-1_bow_normal_001.bvh"
MOCAPBANK = data_dir() / "bvh" / "misc" / "mocapbank_crlf.bvh"
MIXAMO = data_dir() / "bvh" / "misc" / "mixamo_rig.bvh"
ZEGGS = data_dir() / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
TRINITY = data_dir() / "speech" / "trinity" / "audio3_20sec.wav"

VALIDATE_JS = r"""
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");
const file = process.argv[2];
validator
  .validateBytes(new Uint8Array(fs.readFileSync(file)), {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) => Promise.reject(new Error("no external resource " + uri)),
  })
  .then((report) => process.stdout.write(JSON.stringify(report)))
  .catch((e) => { console.error("validator failed: " + e); process.exit(1); });
"""


def need(path: Path) -> Path:
    assert path.is_file(), f"{path} is missing: these tests run on the real data in ../shared"
    return path


def cli(*args: str | Path) -> None:
    proc = subprocess.run([CLI, *map(str, args)], check=False, capture_output=True, text=True)
    assert proc.returncode == 0, f"{args}: {proc.stderr}"


def validate(path: Path, tmp: Path) -> dict:
    node = shutil.which("node")
    assert node, "node is not installed (scripts/test.sh needs Node.js for the glTF validator)"
    assert (NODE_MODULES / "gltf-validator").is_dir(), (
        f"{NODE_MODULES}/gltf-validator is missing: scripts/test.sh installs it with npm"
    )
    script = tmp / "validate.js"
    script.write_text(VALIDATE_JS)
    env = dict(os.environ, NODE_PATH=str(NODE_MODULES))
    proc = subprocess.run(
        [node, str(script), str(path)], check=False, capture_output=True, text=True, env=env
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    issues = report["issues"]
    print(
        f"glTF validator on {path.name}: {issues['numErrors']} errors, "
        f"{issues['numWarnings']} warnings, {issues['numInfos']} infos, {issues['numHints']} hints"
    )
    for m in issues["messages"][:10]:
        print(f"  {m['code']}: {m['message']} ({m.get('pointer', '')})")
    return report


def fk_cm(bvh: Path, tmp: Path, *extra: str) -> tuple[list[str], float, np.ndarray]:
    """Our forward kinematics of `bvh` (every node, End Sites included): names, fps and
    positions [frames, joints, 3] in cm, as `gesture-cli motion` computes them."""
    npy = tmp / f"{bvh.stem}-fk.npy"
    cli("motion", bvh, "-o", npy, "--end-sites", "--force", *extra)
    meta = json.loads(npy.with_suffix(".json").read_text())
    pos = np.load(npy).astype(np.float64)
    return meta["joints"], float(meta["fps"]), pos.reshape(pos.shape[0], -1, 3)


def blender_heads(glb: Path, out: Path, fps: float, frames: list[int]) -> dict:
    blender = shutil.which("blender")
    assert blender, "blender is not installed (scripts/test.sh installs Debian's blender)"
    cmd = [blender, "-b", "--factory-startup", "-noaudio", "--python", str(BLENDER_SCRIPT), "--"]
    cmd += [str(glb), str(out), repr(fps), ",".join(map(str, frames))]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and out.is_file(), proc.stdout[-3000:] + proc.stderr[-2000:]
    return json.loads(out.read_text())


def worst_head_cm(pose: dict, names: list[str], pos: np.ndarray) -> float:
    worst = 0.0
    for f, bones in pose["frames"].items():
        assert set(bones) == set(names), sorted(set(bones) ^ set(names))[:10]
        for j, name in enumerate(names):
            x, y, z = bones[name]
            gltf_m = np.array([x, z, -y])  # Blender +Z up back to glTF +Y up
            worst = max(worst, float(np.linalg.norm(gltf_m * 100.0 - pos[int(f), j])))
    return worst


@pytest.mark.parametrize("source", [BANDAI, MOCAPBANK, MIXAMO, ZEGGS], ids=lambda p: p.stem)
def test_validator_accepts_glb_from_real_captures(tmp_path: Path, source: Path) -> None:
    glb = tmp_path / "out.glb"
    cli("motion", need(source), "-o", glb, "--no-resample")
    report = validate(glb, tmp_path)
    assert report["issues"]["numErrors"] == 0
    info = report["info"]
    assert info["animationCount"] == 1 and info["hasSkins"] and info["totalTriangleCount"] > 0


def test_validator_accepts_glb_and_gltf_from_generated_speech(tmp_path: Path) -> None:
    for ext in ("glb", "gltf"):
        out = tmp_path / f"speech.{ext}"
        cli("generate", need(TRINITY), "-o", out)
        report = validate(out, tmp_path)
        assert report["issues"]["numErrors"] == 0
        assert report["info"]["animationCount"] == 1 and report["info"]["hasSkins"]


@pytest.mark.parametrize(
    ("source", "resample"),
    [(BANDAI, False), (MIXAMO, False), (ZEGGS, True)],
    ids=["bandai-30fps", "mixamo-30fps", "zeggs-20fps"],
)
def test_blender_joints_match_our_fk(tmp_path: Path, source: Path, resample: bool) -> None:
    # Without --no-resample both outputs are the capture resampled to 20 fps in its rotations.
    extra = () if resample else ("--no-resample",)
    glb = tmp_path / "out.glb"
    cli("motion", need(source), "-o", glb, *extra)
    names, fps, pos = fk_cm(source, tmp_path, *extra)
    last = pos.shape[0] - 1
    frames = sorted({0, 1, last // 3, last // 2, last})
    pose = blender_heads(glb, tmp_path / "pose.json", fps, frames)
    assert pose["keys"] == pos.shape[0]
    assert pose["skinned"] == ["body"]
    err = worst_head_cm(pose, names, pos)
    print(f"Blender vs our FK, {source.name} at {fps:g} fps, frames {frames}: worst {err:.2e} cm")
    assert err <= TOL_CM


def test_blender_joints_match_our_fk_of_generated_motion(tmp_path: Path) -> None:
    bvh, glb = tmp_path / "speech.bvh", tmp_path / "speech.glb"
    cli("generate", need(TRINITY), "-o", bvh)
    cli("generate", TRINITY, "-o", glb)
    names, fps, pos = fk_cm(bvh, tmp_path, "--no-resample")
    last = pos.shape[0] - 1
    frames = sorted({0, 7, last // 2, last})
    pose = blender_heads(glb, tmp_path / "pose.json", fps, frames)
    err = worst_head_cm(pose, names, pos)
    print(f"Blender vs our FK of generated motion at {fps:g} fps, frames {frames}: {err:.2e} cm")
    assert err <= TOL_CM


def test_unwritable_bvh_is_refused_by_name(tmp_path: Path) -> None:
    text = need(MOCAPBANK).read_text().replace("\r\n", "\n")
    head = text[: text.index("MOTION")]
    empty = tmp_path / "empty.bvh"
    empty.write_text(head + "MOTION\nFrames: 0\nFrame Time: 0.0333333\n")
    out = tmp_path / "empty.glb"
    proc = subprocess.run(
        [CLI, "motion", str(empty), "-o", str(out), "--no-resample"],
        check=False,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1, proc.stderr
    assert "no motion frames" in proc.stderr and "glTF" in proc.stderr, proc.stderr
    assert not out.exists() and not list(tmp_path.glob(".*tmp*"))
    # Flags that make no sense for a glTF output are usage errors.
    proc = subprocess.run(
        [CLI, "motion", str(MOCAPBANK), "-o", str(out), "--velocities"],
        check=False,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "--velocities" in proc.stderr, proc.stderr
