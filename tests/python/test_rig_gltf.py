"""Motion on the user's own avatar (issue 16): `--rig avatar.glb|.gltf|.vrm` writes the user's
file back with one added animation, "gesture", that turns its skin's joints.

The rig is built here (humanoid.py): an A-pose humanoid with other proportions than the model's,
a rest rotation of its own on every joint node, an "Armature" parent with a rotation and scale
0.01, a skinned textured mesh and an animation of its own. What the tool wrote is read back with
NumPy: the "gesture" animation's node TRS per keyframe, world matrices, joint positions. Every
paired bone whose parent joint has one child points the way the model's bone between the same
joints points (2° mean, 5° p99); unpaired joints (legs, eyes) keep their rest rotation; the
file's meshes, materials, images, skins, nodes and old animation are all still there; the
Khronos validator reports no error. A VRM 1.0 variant whose node names are `bone_NN` pairs only
through its humanoid map.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import humanoid as hum
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_motion_reference import CLI, DATA, read_bvh
from test_retarget import direction_errors, report

TRINITY = DATA / "speech" / "trinity" / "audio3_20sec.wav"


def run(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run([CLI, *map(str, args)], capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("rig_gltf")
    glb = hum.write_glb(d / "humanoid.glb", *hum.build())
    vrm = hum.write_glb(d / "humanoid.vrm", *hum.build(vrm=True))
    vrm0 = hum.write_glb(d / "humanoid0.vrm", *hum.build(vrm0=True))
    proc = run("generate", TRINITY, "-o", d / "src.npy")
    assert proc.returncode == 0, proc.stderr
    side = json.loads((d / "src.json").read_text())
    src = np.load(d / "src.npy").astype(np.float64)
    out = {"dir": d, "glb": glb, "vrm": vrm, "src_names": side["joints"],
           "src": src.reshape(len(src), len(side["joints"]), 3)}
    for name, rig in (("out.glb", glb), ("out.gltf", glb), ("vrm_out.glb", vrm), ("vrm0_out.glb", vrm0)):
        proc = run("generate", TRINITY, "--rig", rig, "-o", d / name)
        assert proc.returncode == 0, proc.stderr
    return out


def same(a: object, b: object) -> bool:
    """JSON values equal, numbers within 1e-12 relative (the f64 parse of serde_json, without
    its float_roundtrip feature, may be one ulp off; glTF's data is f32)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))
    return a == b


def joint_positions(path: Path) -> tuple[dict, np.ndarray, dict]:
    doc, binary = hum.read_gltf(path)
    ev = hum.evaluate(doc, binary, "gesture")
    pos = ev["world"][:, : len(hum.JOINTS), :3, 3]
    return doc, pos, ev


def check_directions(label: str, path: Path, work: dict) -> None:
    _doc, pos, ev = joint_positions(path)
    assert pos.shape[0] == work["src"].shape[0]
    times = ev["times"]
    assert np.allclose(times, np.arange(len(times)) / 20.0, atol=1e-6)
    one, several = direction_errors(hum.VRM_NAMES, hum.PARENTS, pos, work["src_names"],
                                    work["src"], hum.MOTION_OF)
    report(label, one, several)
    assert len(one) > 0 and one.mean() < 2.0 and np.percentile(one, 99) < 5.0


@pytest.mark.parametrize("name", ["out.glb", "out.gltf", "vrm_out.glb", "vrm0_out.glb"])
def test_bones_point_the_models_way(work: dict, name: str) -> None:
    check_directions(name, work["dir"] / name, work)


@pytest.mark.parametrize("name", ["out.glb", "vrm_out.glb"])
def test_unpaired_joints_stay_at_rest(work: dict, name: str) -> None:
    _doc, _, ev = joint_positions(work["dir"] / name)
    rest, _ = hum.build(vrm=name.startswith("vrm"))
    for bone in hum.UNPAIRED:
        k = hum.VRM_NAMES.index(bone)
        want = Rotation.from_quat(rest["nodes"][k]["rotation"])
        got = Rotation.from_quat(ev["rotation"][:, k])
        err = np.degrees((got * want.inv()).magnitude())
        assert err.max() < 0.01, (bone, err.max())
    # The paired ones do move.
    k = hum.VRM_NAMES.index("leftLowerArm")
    assert np.ptp(ev["rotation"][:, k], axis=0).max() > 0.05


@pytest.mark.parametrize("name", ["out.glb", "out.gltf", "vrm_out.glb", "vrm0_out.glb"])
def test_the_users_file_is_kept(work: dict, name: str) -> None:
    src, src_bin = hum.build(vrm=name.startswith("vrm"), vrm0=name.startswith("vrm0"))
    doc, binary = hum.read_gltf(work["dir"] / name)
    for key in ("meshes", "materials", "textures", "samplers", "images", "skins", "nodes",
                "scenes", "scene"):
        assert same(doc[key], src[key]), key
    assert doc.get("extensions") == src.get("extensions")
    assert doc["asset"] == src["asset"]
    n_acc, n_views = len(src["accessors"]), len(src["bufferViews"])
    assert same(doc["accessors"][:n_acc], src["accessors"])
    assert doc["bufferViews"][:n_views] == src["bufferViews"]
    assert len(doc["buffers"]) == 1 and doc["buffers"][0]["byteLength"] == len(binary)
    assert len(binary) % 4 == 0
    names = [a["name"] for a in doc["animations"]]
    assert names == ["gesture", "wave"]
    assert same(doc["animations"][1], src["animations"][0])
    # The old data reads the same (the image, the mesh, the wave's keys).
    for i in range(n_acc):
        assert np.array_equal(hum.accessor(doc, binary, i), hum.accessor(src, src_bin, i)), i
    view = src["bufferViews"][src["images"][0]["bufferView"]]
    a, b = view["byteOffset"], view["byteOffset"] + view["byteLength"]
    assert binary[a:b] == src_bin[a:b]
    # The gesture animation turns every joint and moves the root.
    gesture = doc["animations"][0]
    rotated = {c["target"]["node"] for c in gesture["channels"] if c["target"]["path"] == "rotation"}
    assert rotated == set(range(len(hum.JOINTS)))
    moved = [c["target"]["node"] for c in gesture["channels"] if c["target"]["path"] == "translation"]
    assert moved == [0]
    assert all(s["interpolation"] == "LINEAR" for s in gesture["samplers"])


@pytest.mark.parametrize("name", ["out.glb", "out.gltf", "vrm_out.glb", "vrm0_out.glb"])
def test_validator_finds_no_error(work: dict, name: str, tmp_path: Path) -> None:
    from test_gltf import validate

    rep = validate(work["dir"] / name, tmp_path)
    assert rep["issues"]["numErrors"] == 0
    assert rep["info"]["animationCount"] == 2 and rep["info"]["hasSkins"]
    assert rep["info"]["hasTextures"] and rep["info"]["materialCount"] == 1


def root_moves(path: Path) -> np.ndarray:
    doc, binary = hum.read_gltf(path)
    gesture = doc["animations"][0]
    ch = next(c for c in gesture["channels"] if c["target"]["path"] == "translation")
    assert ch["target"]["node"] == 0
    return hum.accessor(doc, binary, gesture["samplers"][ch["sampler"]]["output"])


def test_in_place_keeps_the_root(work: dict) -> None:
    """A capture whose root walks: the rig's root walks too (in the Armature's centimetres),
    or stays at its rest translation with --in-place."""
    zeggs = DATA / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
    moving, still = work["dir"] / "moving.glb", work["dir"] / "still.glb"
    assert run("motion", zeggs, "--rig", work["glb"], "-o", moving).returncode == 0
    proc = run("motion", zeggs, "--rig", work["glb"], "--in-place", "-o", still)
    assert proc.returncode == 0, proc.stderr
    rest = np.array(hum.build()[0]["nodes"][0]["translation"], np.float32)
    assert np.allclose(root_moves(still), rest, atol=1e-6)
    moves = root_moves(moving)
    print(f"\nroot travel (Armature cm): {np.ptp(moves, axis=0)}")
    assert np.ptp(moves, axis=0).max() > 1.0
    assert np.allclose(moves[0], rest, atol=1e-3)


def test_bvh_output_has_the_rigs_joints_in_world_offsets(work: dict) -> None:
    out = work["dir"] / "rig.bvh"
    proc = run("generate", TRINITY, "--rig", work["glb"], "-o", out)
    assert proc.returncode == 0, proc.stderr
    nodes, _, values = read_bvh(out)
    assert sorted(n.name for n in nodes) == sorted(hum.MIXAMO_NAMES)
    world = hum.rest_world() * 100.0
    for n in nodes:
        k = hum.MIXAMO_NAMES.index(n.name)
        p = hum.PARENTS[k]
        assert (nodes[n.parent].name if n.parent >= 0 else None) == (hum.MIXAMO_NAMES[p] if p >= 0 else None)
        want = world[k] - (world[p] if p >= 0 else 0.0)
        assert np.allclose(n.offset, want, atol=1e-3), n.name
    assert len(values) == work["src"].shape[0]


def test_vrm_pairs_through_its_humanoid_map_only(work: dict, tmp_path: Path) -> None:
    doc, binary = hum.build(vrm=True)
    del doc["extensions"], doc["extensionsUsed"]
    bare = hum.write_glb(tmp_path / "bare.vrm", doc, binary)
    proc = run("generate", TRINITY, "--rig", bare, "-o", tmp_path / "x.glb")
    assert proc.returncode != 0
    assert "cannot pair the skeletons' joints" in proc.stderr and "bone_00" in proc.stderr, proc.stderr
    assert not (tmp_path / "x.glb").exists()
    # A --rig-map still takes precedence over the humanoid map.
    pairs = {f"bone_{k:02d}": m for k, (v, m) in enumerate((v, hum.MOTION_OF.get(v)) for v in hum.VRM_NAMES) if m}
    (tmp_path / "map.json").write_text(json.dumps(pairs))
    out = tmp_path / "mapped.glb"
    proc = run("generate", TRINITY, "--rig", bare, "--rig-map", tmp_path / "map.json", "-o", out)
    assert proc.returncode == 0, proc.stderr
    check_directions("bone_NN with --rig-map", out, work)


def test_refusals_name_the_file_and_the_reason(tmp_path: Path) -> None:
    doc, binary = hum.build(skin=False)
    noskin = hum.write_glb(tmp_path / "noskin.glb", doc, binary)
    proc = run("generate", TRINITY, "--rig", noskin, "-o", tmp_path / "x.glb")
    assert proc.returncode != 0 and "noskin.glb" in proc.stderr and "no skin" in proc.stderr, proc.stderr
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"glTF\x02\x00\x00\x00\xff\x00\x00\x00")
    proc = run("generate", TRINITY, "--rig", junk, "-o", tmp_path / "x.glb")
    assert proc.returncode != 0 and "junk.glb" in proc.stderr and "malformed GLB" in proc.stderr, proc.stderr
    doc, binary = hum.build()
    doc["buffers"][0]["uri"] = "missing.bin"
    gltf = tmp_path / "missing.gltf"
    gltf.write_text(json.dumps(doc))
    proc = run("generate", TRINITY, "--rig", gltf, "-o", tmp_path / "x.glb")
    assert proc.returncode != 0 and "missing.bin" in proc.stderr, proc.stderr
    assert not (tmp_path / "x.glb").exists()


def test_gltf_rig_with_external_buffer_and_image_gives_one_glb(work: dict, tmp_path: Path) -> None:
    """A `.gltf` rig whose buffer and image are files beside it: the output GLB holds them."""
    doc, binary = hum.build()
    (tmp_path / "body.bin").write_bytes(binary)
    doc["buffers"][0]["uri"] = "body.bin"
    img = doc["images"][0]
    view = doc["bufferViews"][img["bufferView"]]
    png = binary[view["byteOffset"]: view["byteOffset"] + view["byteLength"]]
    (tmp_path / "skin texture.png").write_bytes(png)
    doc["images"][0] = {"name": "skin.png", "uri": "skin%20texture.png"}
    rig = tmp_path / "avatar.gltf"
    rig.write_text(json.dumps(doc))
    out = tmp_path / "out.glb"
    proc = run("generate", TRINITY, "--rig", rig, "-o", out)
    assert proc.returncode == 0, proc.stderr
    got, got_bin = hum.read_gltf(out)
    assert "uri" not in got["images"][0] and got["images"][0]["mimeType"] == "image/png"
    v = got["bufferViews"][got["images"][0]["bufferView"]]
    assert got_bin[v["byteOffset"]: v["byteOffset"] + v["byteLength"]] == png
    assert "uri" not in got["buffers"][0]
    check_directions("external .gltf", out, work)
    from test_gltf import validate

    assert validate(out, tmp_path)["issues"]["numErrors"] == 0


def test_motion_subcommand_takes_a_vrm_rig(work: dict) -> None:
    zeggs = DATA / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
    out = work["dir"] / "take.glb"
    proc = run("motion", zeggs, "--rig", work["vrm"], "-o", out)
    assert proc.returncode == 0, proc.stderr
    doc, _, _ = joint_positions(out)
    assert [a["name"] for a in doc["animations"]] == ["gesture", "wave"]


def test_the_package_writes_the_cli_bytes(work: dict, tmp_path: Path) -> None:
    """`gesture.Motion.save("x.glb", rig="humanoid.vrm")` is the CLI's call."""
    gesture = pytest.importorskip("gesture")
    motion = gesture.Generator().generate(str(TRINITY))
    for rig, cli_out in ((work["vrm"], work["dir"] / "vrm_out.glb"), (work["glb"], work["dir"] / "out.gltf")):
        py_out = tmp_path / f"py{cli_out.suffix}"
        motion.save(py_out, rig=rig)
        assert py_out.read_bytes() == cli_out.read_bytes(), rig
        py_out.unlink()


def test_blender_puts_the_joints_where_numpy_does(work: dict, tmp_path: Path) -> None:
    """Blender's own glTF importer plays the "gesture" animation of the avatar (its first): every
    bone head, at several frames, is where our NumPy evaluation of the file puts the joint."""
    from test_gltf import blender_heads

    out = work["dir"] / "out.glb"
    _, pos, _ = joint_positions(out)
    frames = [0, 57, 200, len(pos) - 1]
    pose = blender_heads(out, tmp_path / "heads.json", 20.0, frames)
    assert pose["keys"] == len(pos) and pose["skinned"] == ["Body"]
    worst = 0.0
    for f, bones in pose["frames"].items():
        assert set(bones) == set(hum.MIXAMO_NAMES)
        for k, name in enumerate(hum.MIXAMO_NAMES):
            x, y, z = bones[name]
            worst = max(worst, float(np.linalg.norm(np.array([x, z, -y]) - pos[int(f), k])) * 100)
    print(f"\nBlender vs NumPy, worst joint: {worst:.5f} cm")
    assert worst < 0.05
