"""VRM Animation output (`gesture-cli generate speech.wav -o x.vrma`, `gesture-cli motion
take.bvh -o x.vrma`), checked against the VRMC_vrm_animation 1.0 spec and two real clients:

- the Khronos glTF validator reports no error and no warning (its infos: it does not know the
  VRMC_vrm_animation extension, and the chains' last bones are nodes without children);
- the extension names human bones whose nodes exist, with the hierarchy the VRM spec gives
  (hips the root, every bone under its spec parent), and the rest pose is the VRM T-pose
  facing +Z (NumPy forward kinematics of the nodes);
- the animated bone directions (NumPy FK of the VRMA) are the source motion's (the motion's
  own positions, turned to face +Z by the quarter turn the test finds itself) within 2° mean
  and 5° p99, for the bones whose parent has one child;
- three-vrm (`@pixiv/three-vrm` + `@pixiv/three-vrm-animation` in headless Chromium) loads a
  VRM 1.0 avatar built here in NumPy, with other proportions, and the VRMA through
  `VRMAnimationLoaderPlugin`, makes a clip with `createVRMAnimationClip`, plays it with an
  `AnimationMixer`: the avatar's bones point where the motion's do, screenshots at two times
  differ, and the console shows no error.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import glb
import numpy as np
import pytest
import webpage
from harness import data_dir, run_cli
from selenium.webdriver.common.by import By
from selenium.webdriver.remote.webdriver import WebDriver
from test_gltf import validate

TRINITY = data_dir() / "speech" / "trinity" / "audio3_20sec.wav"
ZEGGS = data_dir() / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"

# VRM 1.0 humanoid: every bone's parent bone (the spec's table).
SPEC_PARENT = {
    "hips": None, "spine": "hips", "chest": "spine", "upperChest": "chest", "neck": "upperChest",
    "head": "neck",
}
for _s in ("left", "right"):
    SPEC_PARENT |= {
        f"{_s}Shoulder": "upperChest", f"{_s}UpperArm": f"{_s}Shoulder",
        f"{_s}LowerArm": f"{_s}UpperArm", f"{_s}Hand": f"{_s}LowerArm",
        f"{_s}UpperLeg": "hips", f"{_s}LowerLeg": f"{_s}UpperLeg", f"{_s}Foot": f"{_s}LowerLeg",
        f"{_s}Toes": f"{_s}Foot",
        f"{_s}ThumbMetacarpal": f"{_s}Hand", f"{_s}ThumbProximal": f"{_s}ThumbMetacarpal",
        f"{_s}ThumbDistal": f"{_s}ThumbProximal",
    }
    for _f in ("Index", "Middle", "Ring", "Little"):
        SPEC_PARENT |= {
            f"{_s}{_f}Proximal": f"{_s}Hand", f"{_s}{_f}Intermediate": f"{_s}{_f}Proximal",
            f"{_s}{_f}Distal": f"{_s}{_f}Intermediate",
        }
REQUIRED = ["hips", "spine", "head"] + [
    f"{s}{p}" for s in ("left", "right")
    for p in ("UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot")
]

# The source skeletons' (Trinity / ZEGGS, CMU style) joint of each VRM bone.
SOURCE = {"hips": "Hips", "spine": "Spine", "upperChest": "Spine3", "neck": "Neck", "head": "Head"}
for _s, _S in (("left", "Left"), ("right", "Right")):
    SOURCE |= {
        f"{_s}Shoulder": f"{_S}Shoulder", f"{_s}UpperArm": f"{_S}Arm",
        f"{_s}LowerArm": f"{_S}ForeArm", f"{_s}Hand": f"{_S}Hand",
        f"{_s}UpperLeg": f"{_S}UpLeg", f"{_s}LowerLeg": f"{_S}Leg", f"{_s}Foot": f"{_S}Foot",
        f"{_s}Toes": f"{_S}ToeBase",
    }
    for _f, _F in (("Thumb", "Thumb"), ("Index", "Index"), ("Middle", "Middle"),
                   ("Ring", "Ring"), ("Little", "Pinky")):
        parts = ("Metacarpal", "Proximal", "Distal") if _f == "Thumb" else (
            "Proximal", "Intermediate", "Distal")
        for k, part in enumerate(parts):
            SOURCE[f"{_s}{_f}{part}"] = f"{_S}Hand{_F}{k + 1}"


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip((unit(a) * unit(b)).sum(-1), -1.0, 1.0)))


def yaw_turn(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The quarter turn about +Y that makes a character whose left/right joints are these
    [frames, 3] face +Z on average (its facing is up × (right − left))."""
    r = (right - left).mean(axis=0)
    facing = np.cross([0.0, 1.0, 0.0], r)
    yaw = np.arctan2(facing[0], facing[2])
    a = -np.round(yaw / (np.pi / 2)) * (np.pi / 2)
    c, s = round(np.cos(a)), round(np.sin(a))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=np.float64)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Path]]:
    """(VRMA, the source motion's positions as .npy) from generated speech and from a take."""
    tmp = tmp_path_factory.mktemp("vrma")
    out = {}
    for name, cmd, src in (("generate", "generate", TRINITY), ("motion", "motion", ZEGGS)):
        assert src.is_file(), f"{src} is missing"
        vrma, npy = tmp / f"{name}.vrma", tmp / f"{name}.npy"
        run_cli(cmd, src, "-o", vrma)
        run_cli(cmd, src, "-o", npy)
        out[name] = (vrma, npy)
    return out


def source_positions(npy: Path) -> tuple[list[str], np.ndarray]:
    meta = json.loads(npy.with_suffix(".json").read_text())
    pos = np.load(npy).astype(np.float64)
    return meta["joints"], pos.reshape(pos.shape[0], -1, 3)


def human_bones(doc: dict) -> dict[str, int]:
    ext = doc["extensions"]["VRMC_vrm_animation"]
    assert ext["specVersion"] == "1.0"
    return {b: v["node"] for b, v in ext["humanoid"]["humanBones"].items()}


@pytest.mark.parametrize("which", ["generate", "motion"])
def test_validator_accepts_vrma(files: dict, which: str, tmp_path: Path) -> None:
    report = validate(files[which][0], tmp_path)
    issues = report["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:10]
    # Its remarks (infos): it does not know the VRM extension, and the last bones of the chains
    # (head, finger tips, toes: animated, but with no child or mesh) are "empty" nodes.
    doc, _ = glb.read(files[which][0])
    leaves = {f"/nodes/{n}" for n in human_bones(doc).values() if not doc["nodes"][n].get("children")}
    codes = [(m["code"], m.get("pointer")) for m in issues["messages"]]
    assert codes[0] == ("UNSUPPORTED_EXTENSION", "/extensionsUsed/0"), codes
    assert {c for c, _ in codes[1:]} <= {"NODE_EMPTY"}, codes
    assert {p for _, p in codes[1:]} == leaves, codes


@pytest.mark.parametrize("which", ["generate", "motion"])
def test_human_bones_hierarchy_and_t_pose(files: dict, which: str) -> None:
    doc, bin_ = glb.read(files[which][0])
    assert "VRMC_vrm_animation" in doc["extensionsUsed"]
    bones = human_bones(doc)
    assert set(bones) <= set(SPEC_PARENT), set(bones) - set(SPEC_PARENT)
    assert set(REQUIRED) <= set(bones), set(REQUIRED) - set(bones)
    nodes = doc["nodes"]
    par = glb.parents(doc)
    scene_roots = doc["scenes"][doc.get("scene", 0)]["nodes"]
    assert bones["hips"] in scene_roots and par[bones["hips"]] is None
    by_node = {n: b for b, n in bones.items()}
    for bone, node in bones.items():
        assert 0 <= node < len(nodes) and nodes[node].get("name") == bone, (bone, node)
        if bone == "hips":
            continue
        # The nearest human bone above the node is the spec's parent (or the nearest of its
        # ancestors the file has).
        up = par[node]
        while up is not None and up not in by_node:
            up = par[up]
        want = SPEC_PARENT[bone]
        while want not in bones:
            want = SPEC_PARENT[want]
        assert up is not None and by_node[up] == want, (bone, by_node.get(up), want)
    # One animation: a rotation channel for every human bone, a translation for the hips only.
    (anim,) = doc["animations"]
    paths = {(c["target"]["node"], c["target"]["path"]) for c in anim["channels"]}
    for bone, node in bones.items():
        assert (node, "rotation") in paths, bone
        assert ((node, "translation") in paths) == (bone == "hips"), bone

    pos, rot = glb.fk(doc, bin_, animation=None)
    p = {b: pos[0, n] for b, n in bones.items()}
    assert np.allclose(rot[0, list(bones.values())], np.eye(3), atol=1e-6), "rest rotations"
    directions = {
        "+X": [("leftShoulder", "leftUpperArm"), ("leftUpperArm", "leftLowerArm"),
               ("leftLowerArm", "leftHand"), ("leftIndexProximal", "leftIndexIntermediate"),
               ("leftLittleIntermediate", "leftLittleDistal")],
        "-X": [("rightShoulder", "rightUpperArm"), ("rightUpperArm", "rightLowerArm"),
               ("rightLowerArm", "rightHand"), ("rightMiddleProximal", "rightMiddleIntermediate")],
        "+Y": [("hips", "spine"), ("spine", "chest"), ("chest", "upperChest"),
               ("upperChest", "neck"), ("neck", "head")],
        "-Y": [("leftUpperLeg", "leftLowerLeg"), ("leftLowerLeg", "leftFoot"),
               ("rightUpperLeg", "rightLowerLeg"), ("rightLowerLeg", "rightFoot")],
    }
    axes = {"+X": [1, 0, 0], "-X": [-1, 0, 0], "+Y": [0, 1, 0], "-Y": [0, -1, 0]}
    worst = 0.0
    for axis, pairs in directions.items():
        for a, b in pairs:
            err = float(angle_deg(p[b] - p[a], np.array(axes[axis], dtype=float)))
            worst = max(worst, err)
            assert err < 1.0, (a, b, axis, err)
    # Facing +Z: the toes and the thumbs point forward, the feet stand on the ground.
    for s in ("left", "right"):
        assert (p[f"{s}Toes"] - p[f"{s}Foot"])[2] > 0.02
        assert (p[f"{s}ThumbDistal"] - p[f"{s}ThumbMetacarpal"])[2] > 0.01
    assert abs(pos[0, :, 1].min()) < 1e-4, pos[0, :, 1].min()
    height = p["head"][1] - pos[0, :, 1].min()
    print(f"{which}: rest pose T-pose within {worst:.3f}°, head at {height:.3f} m, "
          f"hips at {p['hips'][1]:.3f} m")
    assert 1.0 < height < 2.2


def vrma_and_motion_directions(files: dict, which: str) -> tuple[dict, dict, list[str]]:
    """Bone directions [frames, 3] of the VRMA (FK) and of the source motion (turned to +Z),
    for the bones whose parent node has one child, both ends named in the source."""
    vrma, npy = files[which]
    doc, bin_ = glb.read(vrma)
    bones = human_bones(doc)
    pos, _ = glb.fk(doc, bin_)
    names, src = source_positions(npy)
    assert pos.shape[0] == src.shape[0], (pos.shape, src.shape)
    turn = yaw_turn(src[:, names.index("LeftArm")], src[:, names.index("RightArm")])
    src = src @ turn.T
    ours, theirs, compared = {}, {}, []
    for bone, node in bones.items():
        parent = SPEC_PARENT[bone]
        if parent not in bones or len(doc["nodes"][bones[parent]].get("children", [])) != 1:
            continue
        if SOURCE.get(bone) not in names or SOURCE.get(parent) not in names:
            continue
        ours[bone] = pos[:, node] - pos[:, bones[parent]]
        theirs[bone] = src[:, names.index(SOURCE[bone])] - src[:, names.index(SOURCE[parent])]
        compared.append(bone)
    return ours, theirs, compared


@pytest.mark.parametrize("which", ["generate", "motion"])
def test_bone_directions_follow_the_motion(files: dict, which: str) -> None:
    ours, theirs, compared = vrma_and_motion_directions(files, which)
    assert len(compared) >= (20 if which == "generate" else 28), compared
    err = np.stack([angle_deg(ours[b], theirs[b]) for b in compared])
    mean, p99 = float(err.mean()), float(np.percentile(err, 99))
    worst = compared[int(np.argmax(err.max(axis=1)))]
    print(f"{which}: {len(compared)} bones over {err.shape[1]} frames: mean {mean:.4f}°, "
          f"p99 {p99:.4f}°, max {err.max():.4f}° ({worst})")
    assert mean < 2.0 and p99 < 5.0
    # The character faces +Z: its left upper arm is at +X of its right one when seen from +Z.
    doc, bin_ = glb.read(files[which][0])
    bones = human_bones(doc)
    pos, _ = glb.fk(doc, bin_)
    r = (pos[:, bones["rightUpperArm"]] - pos[:, bones["leftUpperArm"]]).mean(axis=0)
    facing = unit(np.cross([0.0, 1.0, 0.0], r))
    print(f"{which}: mean facing {np.round(facing, 3)}")
    assert facing[2] > np.cos(np.radians(45))


# ---- three-vrm ----

def avatar_skeleton() -> tuple[list[str], list[int | None], np.ndarray]:
    """A VRM 1.0 humanoid in the T-pose facing +Z (metres), proportions unlike the VRMA's."""
    bones: list[tuple[str, str | None, tuple[float, float, float]]] = [
        ("hips", None, (0.0, 0.82, 0.0)), ("spine", "hips", (0, 0.08, 0)),
        ("chest", "spine", (0, 0.10, 0)), ("upperChest", "chest", (0, 0.10, 0)),
        ("neck", "upperChest", (0, 0.12, 0)), ("head", "neck", (0, 0.08, 0)),
    ]
    for s, x in (("left", 1.0), ("right", -1.0)):
        bones += [
            (f"{s}Shoulder", "upperChest", (0.02 * x, 0.09, 0)),
            (f"{s}UpperArm", f"{s}Shoulder", (0.10 * x, 0, 0)),
            (f"{s}LowerArm", f"{s}UpperArm", (0.24 * x, 0, 0)),
            (f"{s}Hand", f"{s}LowerArm", (0.22 * x, 0, 0)),
            (f"{s}ThumbMetacarpal", f"{s}Hand", (0.02 * x, 0, 0.02)),
            (f"{s}ThumbProximal", f"{s}ThumbMetacarpal", (0.02 * x, 0, 0.02)),
            (f"{s}ThumbDistal", f"{s}ThumbProximal", (0.015 * x, 0, 0.015)),
        ]
        for f, z in (("Index", 0.02), ("Middle", 0.005), ("Ring", -0.01), ("Little", -0.025)):
            bones += [
                (f"{s}{f}Proximal", f"{s}Hand", (0.08 * x, 0, z)),
                (f"{s}{f}Intermediate", f"{s}{f}Proximal", (0.03 * x, 0, 0)),
                (f"{s}{f}Distal", f"{s}{f}Intermediate", (0.02 * x, 0, 0)),
            ]
        bones += [
            (f"{s}UpperLeg", "hips", (0.08 * x, -0.05, 0)),
            (f"{s}LowerLeg", f"{s}UpperLeg", (0, -0.36, 0)),
            (f"{s}Foot", f"{s}LowerLeg", (0, -0.36, 0)),
            (f"{s}Toes", f"{s}Foot", (0, -0.05, 0.10)),
        ]
    names = [b[0] for b in bones]
    parents = [None if b[1] is None else names.index(b[1]) for b in bones]
    world = np.zeros((len(bones), 3))
    for i, (_, _, off) in enumerate(bones):
        world[i] = np.array(off) + (world[parents[i]] if parents[i] is not None else 0.0)
    return names, parents, world


def box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An axis-aligned box: 24 vertices (4 per face), their normals, 12 triangles."""
    pos, nor, idx = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            base = len(pos)
            for cu, cv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = np.empty(3)
                p[axis] = hi[axis] if sign > 0 else lo[axis]
                p[u] = hi[u] if cu else lo[u]
                p[v] = hi[v] if cv else lo[v]
                pos.append(p)
                n = np.zeros(3)
                n[axis] = sign
                nor.append(n)
            # Either winding: the material is double-sided.
            idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return np.array(pos), np.array(nor), np.array(idx)


def write_avatar(path: Path) -> list[str]:
    """A VRM 1.0 (GLB with VRMC_vrm): the skeleton above, a box per bone skinned to it."""
    names, parents, world = avatar_skeleton()
    positions, normals, joints, indices = [], [], [], []
    for j, name in enumerate(names):
        kids = [c for c, p in enumerate(parents) if p == j]
        ends = [world[c] for c in kids] or [world[j] + np.array([0, 0.15, 0])
                                            if name == "head" else world[j]]
        thick = 0.012 if ("Thumb" in name or "Index" in name or "Middle" in name
                          or "Ring" in name or "Little" in name) else 0.035
        for end in ends:
            lo, hi = np.minimum(world[j], end) - thick, np.maximum(world[j], end) + thick
            p, n, i = box(lo, hi)
            indices.append(i + sum(len(x) for x in positions))
            positions.append(p)
            normals.append(n)
            joints.append(np.full(len(p), j))
    pos = np.concatenate(positions).astype("<f4")
    nor = np.concatenate(normals).astype("<f4")
    jnt = np.zeros((len(pos), 4), dtype="<u2")
    jnt[:, 0] = np.concatenate(joints)
    wgt = np.zeros((len(pos), 4), dtype="<f4")
    wgt[:, 0] = 1.0
    idx = np.concatenate(indices).astype("<u4")
    ibm = np.tile(np.eye(4), (len(names), 1, 1))
    ibm[:, 3, :3] = -world  # column-major: the translation is the last column
    ibm = ibm.astype("<f4")
    blobs = [pos, nor, jnt, wgt, idx, ibm]
    views, accessors, bin_ = [], [], b""
    layout = [("VEC3", 5126, 34962), ("VEC3", 5126, 34962), ("VEC4", 5123, 34962),
              ("VEC4", 5126, 34962), ("SCALAR", 5125, 34963), ("MAT4", 5126, None)]
    for blob, (kind, comp, target) in zip(blobs, layout, strict=True):
        view = {"buffer": 0, "byteOffset": len(bin_), "byteLength": blob.nbytes}
        if target:
            view["target"] = target
        views.append(view)
        acc = {"bufferView": len(views) - 1, "componentType": comp, "count": len(blob), "type": kind}
        accessors.append(acc)
        bin_ += blob.tobytes() + b"\0" * (-blob.nbytes % 4)
    accessors[0]["min"] = pos.min(axis=0).tolist()
    accessors[0]["max"] = pos.max(axis=0).tolist()
    nodes = []
    for j, name in enumerate(names):
        off = world[j] - (world[parents[j]] if parents[j] is not None else 0.0)
        node = {"name": name, "translation": off.tolist()}
        kids = [c for c, p in enumerate(parents) if p == j]
        if kids:
            node["children"] = kids
        nodes.append(node)
    nodes.append({"name": "body", "mesh": 0, "skin": 0})
    doc = {
        "asset": {"version": "2.0", "generator": "gesture tests"},
        "extensionsUsed": ["VRMC_vrm"],
        "extensions": {"VRMC_vrm": {
            "specVersion": "1.0",
            "meta": {
                "name": "gesture test avatar", "version": "1", "authors": ["gesture tests"],
                "licenseUrl": "https://vrm.dev/licenses/1.0/", "avatarPermission": "onlyAuthor",
                "commercialUsage": "personalNonProfit", "creditNotation": "required",
                "allowRedistribution": False, "modification": "prohibited",
                "allowExcessivelyViolentUsage": False, "allowExcessivelySexualUsage": False,
                "allowPoliticalOrReligiousUsage": False, "allowAntisocialOrHateUsage": False,
            },
            "humanoid": {"humanBones": {n: {"node": j} for j, n in enumerate(names)}},
        }},
        "scene": 0,
        "scenes": [{"nodes": [0, len(names)]}],
        "nodes": nodes,
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": 0, "NORMAL": 1, "JOINTS_0": 2, "WEIGHTS_0": 3},
            "indices": 4, "material": 0}]}],
        "materials": [{"doubleSided": True, "pbrMetallicRoughness": {"baseColorFactor": [0.85, 0.6, 0.45, 1.0],
                                                "metallicFactor": 0.0, "roughnessFactor": 0.7}}],
        "skins": [{"joints": list(range(len(names))), "inverseBindMatrices": 5, "skeleton": 0}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(bin_)}],
    }
    glb.write(path, doc, bin_)
    return names


PAGE = """<!doctype html><html><head><meta charset="utf-8"><link rel="icon" href="data:,">
""" + webpage.IMPORT_MAP + """</head>
<body style="margin:0;background:#fff"><canvas id="view" width="480" height="480"></canvas>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { VRMLoaderPlugin } from "@pixiv/three-vrm";
import { VRMAnimationLoaderPlugin, createVRMAnimationClip } from "@pixiv/three-vrm-animation";
try {
  const q = new URLSearchParams(location.search);
  const loader = new GLTFLoader();
  loader.register((parser) => new VRMLoaderPlugin(parser));
  loader.register((parser) => new VRMAnimationLoaderPlugin(parser));
  const vrm = (await loader.loadAsync(q.get("vrm"))).userData.vrm;
  const vrmAnimation = (await loader.loadAsync(q.get("vrma"))).userData.vrmAnimations[0];
  const clip = createVRMAnimationClip(vrmAnimation, vrm);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xffffff);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
  const sun = new THREE.DirectionalLight(0xffffff, 2.0);
  sun.position.set(1, 2, 3);
  scene.add(sun);
  scene.add(vrm.scene);
  const camera = new THREE.PerspectiveCamera(35, 1, 0.05, 20);
  camera.position.set(0, 0.95, 3.9);
  camera.lookAt(0, 0.9, 0);
  const canvas = document.getElementById("view");
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  const mixer = new THREE.AnimationMixer(vrm.scene);
  mixer.clipAction(clip).play();
  window.pose = (t, names) => {
    mixer.setTime(t);
    vrm.update(0);
    vrm.scene.updateMatrixWorld(true);
    renderer.render(scene, camera);
    const v = new THREE.Vector3();
    return names.map((n) => {
      const bone = vrm.humanoid.getRawBoneNode(n);
      return bone ? bone.getWorldPosition(v).toArray() : null;
    });
  };
  window.ready = { duration: clip.duration, tracks: clip.tracks.length,
                   metaVersion: vrm.meta.metaVersion,
                   bones: Object.keys(vrm.humanoid.humanBones).length };
} catch (e) {
  console.error(e);
  window.failed = String((e && e.stack) || e);
}
</script></body></html>
"""


@pytest.fixture(scope="module")
def browser() -> Iterator[WebDriver]:
    yield from webpage.chromium()


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, str]]:
    root = tmp_path_factory.mktemp("site")
    (root / "vrma.html").write_text(PAGE)
    for url in webpage.serve(root):
        yield root, url


@pytest.mark.parametrize("which", ["generate", "motion"])
def test_three_vrm_plays_the_vrma_on_an_avatar(
    files: dict, which: str, browser: WebDriver, site: tuple[Path, str]
) -> None:
    root, url = site
    names = write_avatar(root / "avatar.vrm")
    (root / f"{which}.vrma").write_bytes(files[which][0].read_bytes())
    state = webpage.wait_for(browser, f"{url}/vrma.html?vrm=avatar.vrm&vrma={which}.vrma")
    print(f"{which}: three-vrm loaded {state}")
    assert state["metaVersion"] == "1" and state["bones"] == len(names)
    doc, bin_ = glb.read(files[which][0])
    bones = human_bones(doc)
    # Every human bone's rotation and the hips' translation became tracks.
    assert state["tracks"] == len(bones) + 1, state
    times = glb.accessor(doc, bin_, doc["animations"][0]["samplers"][0]["input"])[:, 0]
    _, theirs, compared = vrma_and_motion_directions(files, which)
    compared = [b for b in compared if b in names]
    errors = []
    shots = []
    frames = [len(times) // 3, 2 * len(times) // 3]
    for k in frames:
        got = browser.execute_script("return window.pose(arguments[0], arguments[1])",
                                     float(times[k]), names)
        world = {n: np.array(p) for n, p in zip(names, got, strict=True) if p is not None}
        for b in compared:
            d = world[b] - world[SPEC_PARENT[b]]
            errors.append((float(angle_deg(d, theirs[b][k])), b))
        png = browser.find_element(By.ID, "view").screenshot_as_png
        shots.append(png)
        webpage.save(f"vrma-{which}-{k}.png", png)
    err = np.array([e for e, _ in errors])
    print(f"{which}: avatar bones vs the motion at frames {frames}: {len(compared)} bones, "
          f"mean {err.mean():.4f}°, max {err.max():.4f}° ({max(errors)[1]})")
    assert err.mean() < 2.0 and err.max() < 5.0
    changed = webpage.differing(*shots)
    print(f"{which}: {changed} pixels differ between the two frames")
    assert changed > 300
    logs = webpage.severe(browser)
    assert not logs, logs


def test_what_a_vrma_cannot_hold_is_refused_before_any_work(tmp_path: Path) -> None:
    out = tmp_path / "x.vrma"
    for args, says in (
        (["motion", ZEGGS, "-o", out, "--bvh-out", tmp_path / "x.bvh"], "do not apply to a .vrma"),
        (["generate", TRINITY, "--rig", data_dir() / "bvh" / "misc" / "mixamo_rig.bvh", "-o", out],
         "motion on a rig is written as .bvh, .glb or .gltf"),
    ):
        proc = run_cli(*args, check=False)
        assert proc.returncode == 2 and says in proc.stderr, proc.stderr
        assert not out.exists() and not (tmp_path / "x.bvh").exists()
    # An existing output is kept unless --force; --format vrma names the format.
    out.write_bytes(b"keep")
    proc = run_cli("motion", ZEGGS, "-o", out, check=False)
    assert proc.returncode == 2 and "already exists" in proc.stderr and out.read_bytes() == b"keep"
    other = tmp_path / "speech.anim"
    run_cli("generate", TRINITY, "--format", "vrma", "-o", other)
    doc, _ = glb.read(other)
    assert "VRMC_vrm_animation" in doc["extensions"]


def test_the_package_writes_the_vrma_the_cli_writes(files: dict, tmp_path: Path) -> None:
    """`gesture.Motion.save("x.vrma")` is the same library call as `generate -o x.vrma`, and
    `load_motion(take).save` the same as `motion take -o x.vrma`."""
    import gesture

    py = tmp_path / "py.vrma"
    gesture.Generator().generate(str(TRINITY)).save(py)
    assert py.read_bytes() == files["generate"][0].read_bytes()
    take = tmp_path / "take.vrma"
    gesture.load_motion(str(ZEGGS)).save(take)
    assert take.read_bytes() == files["motion"][0].read_bytes()
