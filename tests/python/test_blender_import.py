"""A real client opens our BVH: Blender's own importer reads a BVH that `gesture-cli motion
--bvh-out` wrote from joint positions, and its pose bones' world heads and tails must match the
positions we wrote within 1 cm (no axis conversion, scale 1)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_motion_reference import BANDAI, CLI, ZEGGS, data_file, numpy_fk

SCRIPT = Path(__file__).resolve().parents[1] / "blender" / "import_bvh.py"
TOL_CM = 1.0


def blender_pose(bvh: Path, out: Path, frames: list[int]) -> dict:
    blender = shutil.which("blender")
    assert blender, "blender is not installed (scripts/test.sh installs Debian's blender)"
    proc = subprocess.run(
        [blender, "-b", "--factory-startup", "-noaudio", "--python", str(SCRIPT), "--"]
        + [str(bvh), str(out), ",".join(map(str, frames))],
        check=False,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0 and out.is_file(), proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(out.read_text())


def compare(
    pose: dict,
    names: list[str],
    parents: list,
    offsets,
    pos: np.ndarray,
    translated: frozenset[str] = frozenset(),
) -> float:
    """Worst head/tail distance; tail = mean of the children (Blender's rest tail moves rigidly
    with the bone, so it is only a joint position when no child has its own translation)."""
    children: dict[int, list[int]] = {}
    for j, p in enumerate(parents):
        if p is not None:
            children.setdefault(p, []).append(j)
    worst = 0.0
    for f, bones in pose["frames"].items():
        row = pos[int(f)].reshape(-1, 3)
        for j, name in enumerate(names):
            if name not in bones:
                continue  # end sites are tails, not bones
            worst = max(worst, float(np.linalg.norm(np.array(bones[name]["head"]) - row[j])))
            kids = children.get(j, [])
            rest_tail = np.mean([offsets[c] for c in kids], axis=0) if kids else None
            if rest_tail is None or np.linalg.norm(rest_tail) <= 0.001:
                continue  # Blender invents a 0.1 tail for zero-length bones
            if any(names[c] in translated for c in kids):
                continue
            tail = row[kids].mean(axis=0)
            worst = max(worst, float(np.linalg.norm(np.array(bones[name]["tail"]) - tail)))
    return worst


@pytest.mark.parametrize(("source", "bones"), [(ZEGGS, 75), (BANDAI, 22)], ids=["zeggs", "bandai"])
def test_blender_reads_our_bvh(tmp_path: Path, source: Path, bones: int) -> None:
    # Positions at the capture rate (bone lengths hold), every node, written back as BVH. Bandai
    # keeps position channels on every joint (its hips move below a fixed dummy root).
    npy, bvh = tmp_path / "pos.npy", tmp_path / "ours.bvh"
    cmd = [CLI, "motion", str(data_file(source)), "-o", str(npy), "--no-resample"]
    cmd += ["--end-sites", "--bvh-out", str(bvh)]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    pos = np.load(npy).astype(np.float64)
    meta = json.loads(npy.with_suffix(".json").read_text())
    frames = sorted({min(f, pos.shape[0] - 1) for f in (0, 1, 100, 517, 1000, 1500, 2064)})
    pose = blender_pose(bvh, tmp_path / "pose.json", frames)
    assert abs(pose["fps"] - 30.0) < 1e-3
    bone_count = len(pose["frames"]["0"])
    assert bone_count == sum(not e for e in meta["end_sites"]) == bones
    translated = frozenset(
        j["name"]
        for j in meta["skeleton"]["joints"]
        if j["parent"] is not None and any(c.endswith("position") for c in j["channels"])
    )
    offsets = np.array(meta["offsets"])
    err = compare(pose, meta["joints"], meta["parents"], offsets, pos, translated)
    print(
        f"Blender vs our positions, {source.name} {bones} bones, frames {frames}: max {err:.2e} cm"
    )
    assert err <= TOL_CM


def test_blender_reads_our_20fps_hip_centred_bvh(tmp_path: Path) -> None:
    # The generated-motion path (20 fps, hip-centred, smoothed): Blender against an independent
    # NumPy FK of the BVH file we wrote.
    npy, bvh = tmp_path / "pos.npy", tmp_path / "ours20.bvh"
    cmd = [CLI, "motion", str(data_file(ZEGGS)), "-o", str(npy), "--hip-center"]
    cmd += ["--smooth", "savgol", "--bvh-out", str(bvh)]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    names, fps, ref = numpy_fk(bvh)
    assert abs(fps - 20.0) < 1e-9 and ref.shape[0] == 1377
    ours = np.load(npy).astype(np.float64)
    meta = json.loads(npy.with_suffix(".json").read_text())
    assert meta["joints"] == names  # no end sites asked for, so the BVH has none
    median = float(np.median(np.linalg.norm((ours - ref).reshape(-1, 3), axis=1)))
    print(f"our 20 fps positions vs NumPy FK of our BVH: median {median:.2e} cm")
    assert median < 0.01
    frames = [0, 400, 1376]
    pose = blender_pose(bvh, tmp_path / "pose.json", frames)
    parents = [names.index(p) if p else None for p in parent_names(bvh, names)]
    offsets = np.array(meta["offsets"])
    err = compare(pose, names, parents, offsets, ref)
    print(f"Blender vs NumPy FK of our 20 fps BVH, frames {frames}: max {err:.2e} cm")
    assert err <= TOL_CM


def parent_names(bvh: Path, names: list[str]) -> list[str | None]:
    """Parent of each joint, from the BVH's brace structure."""
    stack: list[str] = []
    out: dict[str, str | None] = {}
    last = ""
    for line in bvh.read_text().split("MOTION")[0].splitlines():
        t = line.split()
        if t and t[0] in ("ROOT", "JOINT"):
            last = " ".join(t[1:])
            out[last] = stack[-1] if stack else None
        elif t and t[0] == "End":
            last = ""
        elif t and t[0] == "{":
            stack.append(last)
        elif t and t[0] == "}":
            stack.pop()
    return [out[n] for n in names]
