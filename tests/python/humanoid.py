"""A skinned glTF humanoid built with NumPy for the glTF-rig tests (test_rig_gltf.py), and a
small glTF reader that evaluates its animations.

The humanoid stands in an A-pose (arms 45° down) with proportions of its own, every joint node
with a rest rotation of its own (the bone along the node's +Y, turned by a random roll about
it), under an "Armature" node with a rotation (Z-up to Y-up) and scale 0.01 as Mixamo's exports
have, so the joints' local translations are in centimetres. It has a mesh (a box per bone, each
skinned to the bone's parent joint), a textured material, and an animation of its own ("wave").
Joint names are Mixamo's, or, for the VRM 1.0 variant, `bone_NN` with the humanoid map in
`extensions.VRMC_vrm`.
"""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

# (VRM 1.0 bone, Mixamo name, parent VRM bone, offset from the parent in cm, Y-up, facing +Z,
# the character's left at +X). Eyes and legs are there for the motion to leave alone.
_A = np.array([np.cos(np.radians(45)), -np.sin(np.radians(45)), 0.0])
_BODY = [
    ("hips", "Hips", None, (0, 95, 0)),
    ("spine", "Spine", "hips", (0, 10, 0.5)),
    ("chest", "Spine1", "spine", (0, 12, 1)),
    ("upperChest", "Spine2", "chest", (0, 12, -0.5)),
    ("neck", "Neck", "upperChest", (0, 14, -1)),
    ("head", "Head", "neck", (0, 9, 1)),
]
_EYES = [("leftEye", "LeftEye", "head", (3, 6, 8)), ("rightEye", "RightEye", "head", (-3, 6, 8))]


def _side(vrm: str, mix: str, x: float) -> list[tuple]:
    def m(v: np.ndarray | tuple) -> tuple:
        v = np.asarray(v, float)
        return (x * v[0], v[1], v[2])

    arm = [
        (f"{vrm}Shoulder", f"{mix}Shoulder", "upperChest", m((3, 10, 0))),
        (f"{vrm}UpperArm", f"{mix}Arm", f"{vrm}Shoulder", m((13, 0, -1))),
        (f"{vrm}LowerArm", f"{mix}ForeArm", f"{vrm}UpperArm", m(31 * _A)),
        (f"{vrm}Hand", f"{mix}Hand", f"{vrm}LowerArm", m(27 * _A + (0, 0, 1.5))),
        (f"{vrm}ThumbMetacarpal", f"{mix}HandThumb1", f"{vrm}Hand", m((2, -2, 3))),
        (f"{vrm}ThumbProximal", f"{mix}HandThumb2", f"{vrm}ThumbMetacarpal", m((2, -2.5, 2))),
        (f"{vrm}ThumbDistal", f"{mix}HandThumb3", f"{vrm}ThumbProximal", m((1.5, -2, 1.5))),
    ]
    for finger, mf, z in (("Index", "Index", 2.0), ("Middle", "Middle", 0.0)):
        arm += [
            (f"{vrm}{finger}Proximal", f"{mix}Hand{mf}1", f"{vrm}Hand", m((7, -7, z))),
            (f"{vrm}{finger}Intermediate", f"{mix}Hand{mf}2", f"{vrm}{finger}Proximal", m((3, -3.2, 0.3))),
            (f"{vrm}{finger}Distal", f"{mix}Hand{mf}3", f"{vrm}{finger}Intermediate", m((2, -2.1, 0.2))),
        ]
    leg = [
        (f"{vrm}UpperLeg", f"{mix}UpLeg", "hips", m((9, -5, 0))),
        (f"{vrm}LowerLeg", f"{mix}Leg", f"{vrm}UpperLeg", m((0, -42, 1))),
        (f"{vrm}Foot", f"{mix}Foot", f"{vrm}LowerLeg", m((0, -42, -2))),
        (f"{vrm}Toes", f"{mix}ToeBase", f"{vrm}Foot", m((0, -6, 12))),
    ]
    return arm + leg


JOINTS = _BODY + _EYES + _side("left", "Left", 1.0) + _side("right", "Right", -1.0)
VRM_NAMES = [j[0] for j in JOINTS]
MIXAMO_NAMES = [f"mixamorig:{j[1]}" for j in JOINTS]
PARENTS = [-1 if j[2] is None else VRM_NAMES.index(j[2]) for j in JOINTS]
# The motion joint each rig joint pairs with (the model's skeleton): same names, the rig's last
# spine joint with the model's last (Spine3); the middle spine joint is a chain joint.
MOTION_OF = {j[0]: j[1] for j in JOINTS if j[1] not in ("Spine1", "Spine2", "LeftEye", "RightEye")
             and "UpLeg" not in j[1] and not j[1].endswith(("Leg", "Foot", "ToeBase"))}
MOTION_OF["upperChest"] = "Spine3"
UNPAIRED = [j[0] for j in JOINTS if j[1].endswith(("Eye", "UpLeg", "Leg", "Foot", "ToeBase"))]

ARMATURE_ROTATION = Rotation.from_euler("x", -90, degrees=True)  # Z-up inside, Y-up outside
ARMATURE_SCALE = 0.01


def rest_world() -> np.ndarray:
    """Rest world positions of the joints, metres."""
    pos = np.zeros((len(JOINTS), 3))
    for k, (_, _, _, off) in enumerate(JOINTS):
        p = PARENTS[k]
        pos[k] = (pos[p] if p >= 0 else 0.0) + np.asarray(off, float) / 100.0
    return pos


def _rest_rotations(pos: np.ndarray, seed: int = 7) -> list[Rotation]:
    """Each joint's rest world rotation: +Y along its (first) bone, then a random roll."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(len(JOINTS)):
        kids = [c for c, p in enumerate(PARENTS) if p == k]
        d = pos[kids[0]] - pos[k] if kids else pos[k] - pos[PARENTS[k]]
        d = d / np.linalg.norm(d)
        align, _ = Rotation.align_vectors([d], [[0.0, 1.0, 0.0]])
        roll = Rotation.from_rotvec([0.0, rng.uniform(-np.pi, np.pi), 0.0])
        out.append(align * roll)
    return out


class _Bin:
    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, raw: bytes, target: int | None = None) -> int:
        while len(self.data) % 4:
            self.data.append(0)
        v = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target:
            v["target"] = target
        self.data += raw
        self.views.append(v)
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, kind: str, target: int | None = None,
                 bounds: bool = False) -> int:
        comp = {np.dtype("float32"): 5126, np.dtype("uint16"): 5123, np.dtype("uint32"): 5125}[array.dtype]
        a = {"bufferView": self.view(array.tobytes(), target), "componentType": comp,
             "count": len(array), "type": kind}
        if bounds:
            flat = array.reshape(len(array), -1)
            a["min"] = flat.min(0).tolist()
            a["max"] = flat.max(0).tolist()
        self.accessors.append(a)
        return len(self.accessors) - 1


def _png() -> bytes:
    """A 2×2 RGB PNG."""
    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    rows = b"\x00\xc8\x96\x64\xff\xff\xff" + b"\x00\xff\xff\xff\xc8\x96\x64"
    ihdr = struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def _quat(r: Rotation) -> list[float]:
    return [float(c) for c in r.as_quat()]  # [x, y, z, w]


def vrm0_name(bone: str) -> str:
    """VRM 0.x's name of a VRM 1.0 bone (its thumbs are Proximal, Intermediate, Distal)."""
    return bone.replace("ThumbProximal", "ThumbIntermediate").replace("ThumbMetacarpal", "ThumbProximal")


def build(vrm: bool = False, skin: bool = True, vrm0: bool = False) -> tuple[dict, bytes]:
    """The humanoid's glTF JSON and binary buffer (`vrm`: `bone_NN` names and a VRM 1.0
    humanoid map; `vrm0`: the same with a VRM 0.x map)."""
    vrm = vrm or vrm0
    pos = rest_world()
    rot = _rest_rotations(pos)
    names = [f"bone_{k:02d}" for k in range(len(JOINTS))] if vrm else MIXAMO_NAMES
    b = _Bin()
    arm_node = len(JOINTS)
    nodes: list[dict] = []
    for k in range(len(JOINTS)):
        p = PARENTS[k]
        if p < 0:
            p_rot, p_pos, p_scale = ARMATURE_ROTATION, np.zeros(3), ARMATURE_SCALE
        else:
            p_rot, p_pos, p_scale = rot[p], pos[p], ARMATURE_SCALE
        local_t = p_rot.inv().apply(pos[k] - p_pos) / p_scale
        node = {"name": names[k], "translation": local_t.tolist(),
                "rotation": _quat(p_rot.inv() * rot[k])}
        kids = [c for c, q in enumerate(PARENTS) if q == k]
        if kids:
            node["children"] = kids
        nodes.append(node)
    nodes.append({"name": "Armature", "rotation": _quat(ARMATURE_ROTATION),
                  "scale": [ARMATURE_SCALE] * 3, "children": [0]})
    # The body: a box per bone, rigid on the bone's parent joint; vertices at rest, world.
    verts, normals, uvs, jts, idx = [], [], [], [], []
    for c, p in enumerate(PARENTS):
        if p < 0:
            continue
        a, d = pos[p], pos[c] - pos[p]
        length = np.linalg.norm(d)
        u = np.cross(d, [0.3, 0.5, 0.7])
        u = u / np.linalg.norm(u)
        v = np.cross(d / length, u)
        w = max(0.15 * length, 0.004)
        base = len(verts)
        centre = a + d / 2
        for t in (0.0, 1.0):
            for su in (-1, 1):
                for sv in (-1, 1):
                    q = a + t * d + su * w * u + sv * w * v
                    verts.append(q)
                    n = q - centre
                    normals.append(n / np.linalg.norm(n))
                    uvs.append([t, 0.5 + 0.5 * su])
                    jts.append([p, 0, 0, 0])
        for f in ((0, 1, 3), (0, 3, 2), (4, 7, 5), (4, 6, 7), (0, 4, 5), (0, 5, 1),
                  (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)):
            idx.extend(base + i for i in f)
    n_v = len(verts)
    attributes = {
        "POSITION": b.accessor(np.array(verts, np.float32), "VEC3", 34962, bounds=True),
        "NORMAL": b.accessor(np.array(normals, np.float32), "VEC3", 34962),
        "TEXCOORD_0": b.accessor(np.array(uvs, np.float32), "VEC2", 34962),
    }
    if skin:
        attributes["JOINTS_0"] = b.accessor(np.array(jts, np.uint16), "VEC4", 34962)
        weights = np.zeros((n_v, 4), np.float32)
        weights[:, 0] = 1.0
        attributes["WEIGHTS_0"] = b.accessor(weights, "VEC4", 34962)
    indices = b.accessor(np.array(idx, np.uint16), "SCALAR", 34963)
    image_view = b.view(_png())
    doc: dict = {
        "asset": {"version": "2.0", "generator": "tests/python/humanoid.py"},
        "scene": 0,
        "scenes": [{"name": "Scene", "nodes": [arm_node, arm_node + 1]}],
        "nodes": nodes,
        "meshes": [{"name": "BodyMesh", "primitives": [
            {"attributes": attributes, "indices": indices, "material": 0}]}],
        "materials": [{"name": "Skin", "pbrMetallicRoughness": {
            "baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 0.9}}],
        "textures": [{"sampler": 0, "source": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9729}],
        "images": [{"name": "skin.png", "bufferView": image_view, "mimeType": "image/png"}],
    }
    body = {"name": "Body", "mesh": 0}
    if skin:
        ibm = []
        for k in range(len(JOINTS)):
            m = np.eye(4)
            m[:3, :3] = rot[k].as_matrix() * ARMATURE_SCALE
            m[:3, 3] = pos[k]
            ibm.append(np.linalg.inv(m).T.reshape(16))  # column-major
        doc["skins"] = [{"name": "Skeleton", "joints": list(range(len(JOINTS))), "skeleton": 0,
                         "inverseBindMatrices": b.accessor(np.array(ibm, np.float32), "MAT4")}]
        body["skin"] = 0
    nodes.append(body)
    # Its own animation: the left forearm waves.
    fore = VRM_NAMES.index("leftLowerArm")
    r0 = Rotation.from_quat(nodes[fore]["rotation"])
    wave = np.array([_quat(r0), _quat(r0 * Rotation.from_euler("z", 30, degrees=True))], np.float32)
    times = b.accessor(np.array([0.0, 1.0], np.float32), "SCALAR", bounds=True)
    out = b.accessor(wave, "VEC4")
    doc["animations"] = [{"name": "wave", "channels": [{"sampler": 0, "target": {"node": fore, "path": "rotation"}}],
                          "samplers": [{"input": times, "output": out, "interpolation": "LINEAR"}]}]
    if vrm0:
        doc["extensionsUsed"] = ["VRM"]
        doc["extensions"] = {"VRM": {"specVersion": "0.0", "humanoid": {"humanBones": [
            {"bone": vrm0_name(n), "node": k, "useDefaultValues": True} for k, n in enumerate(VRM_NAMES)]}}}
    elif vrm:
        doc["extensionsUsed"] = ["VRMC_vrm"]
        doc["extensions"] = {"VRMC_vrm": {
            "specVersion": "1.0",
            "meta": {"name": "test humanoid", "version": "1", "authors": ["tests"],
                     "licenseUrl": "https://vrm.dev/licenses/1.0/"},
            "humanoid": {"humanBones": {n: {"node": k} for k, n in enumerate(VRM_NAMES)}}}}
    doc["bufferViews"] = b.views
    doc["accessors"] = b.accessors
    doc["buffers"] = [{"byteLength": len(b.data)}]
    return doc, bytes(b.data)


def write_glb(path: Path, doc: dict, binary: bytes) -> Path:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary = binary + b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    with open(path, "wb") as f:
        f.write(struct.pack("<III", 0x46546C67, 2, total))
        f.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
        f.write(struct.pack("<II", len(binary), 0x004E4942) + binary)
    return path


def read_gltf(path: Path) -> tuple[dict, bytes]:
    """A .glb's (or an embedded .gltf's) JSON and buffer 0."""
    raw = Path(path).read_bytes()
    if raw[:4] == b"glTF":
        n = struct.unpack_from("<I", raw, 12)[0]
        doc = json.loads(raw[20:20 + n])
        at = 20 + n
        m = struct.unpack_from("<I", raw, at)[0]
        return doc, raw[at + 8:at + 8 + m]
    import base64

    doc = json.loads(raw)
    uri = doc["buffers"][0]["uri"]
    return doc, base64.b64decode(uri.split(",", 1)[1])


def accessor(doc: dict, binary: bytes, i: int) -> np.ndarray:
    a = doc["accessors"][i]
    v = doc["bufferViews"][a["bufferView"]]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[a["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a["type"]]
    start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    arr = np.frombuffer(binary, dtype, a["count"] * width, start)
    return arr.reshape(a["count"], width)


def _trs(node: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if "matrix" in node:
        m = np.array(node["matrix"], float).reshape(4, 4).T
        s = np.linalg.norm(m[:3, :3], axis=0)
        return m[:3, 3], Rotation.from_matrix(m[:3, :3] / s).as_quat(), s
    return (np.array(node.get("translation", [0, 0, 0]), float),
            np.array(node.get("rotation", [0, 0, 0, 1]), float),
            np.array(node.get("scale", [1, 1, 1]), float))


def evaluate(doc: dict, binary: bytes, animation: str) -> dict:
    """Per keyframe of the named animation: every node's local rotation (quaternions
    `[frames, nodes, 4]`) and world matrices (`[frames, nodes, 4, 4]`)."""
    anim = next(a for a in doc["animations"] if a.get("name") == animation)
    frames = None
    nodes = doc["nodes"]
    n = len(nodes)
    rest = [_trs(nd) for nd in nodes]
    t = np.array([r[0] for r in rest])
    q = np.array([r[1] for r in rest])
    s = np.array([r[2] for r in rest])
    curves = []
    for ch in anim["channels"]:
        sam = anim["samplers"][ch["sampler"]]
        values = accessor(doc, binary, sam["output"]).astype(float)
        frames = len(values)
        curves.append((ch["target"]["node"], ch["target"]["path"], values))
    T = np.repeat(t[None], frames, 0)
    Q = np.repeat(q[None], frames, 0)
    S = np.repeat(s[None], frames, 0)
    for node, path, values in curves:
        {"translation": T, "rotation": Q, "scale": S}[path][:, node] = values
    parent = [-1] * n
    for i, nd in enumerate(nodes):
        for c in nd.get("children", []):
            parent[c] = i
    local = np.zeros((frames, n, 4, 4))
    local[:, :, :3, :3] = Rotation.from_quat(Q.reshape(-1, 4)).as_matrix().reshape(frames, n, 3, 3) * S[:, :, None, :]
    local[:, :, :3, 3] = T
    local[:, :, 3, 3] = 1.0
    world = np.zeros_like(local)
    done = [False] * n

    def visit(i: int) -> None:
        if done[i]:
            return
        if parent[i] >= 0:
            visit(parent[i])
            world[:, i] = world[:, parent[i]] @ local[:, i]
        else:
            world[:, i] = local[:, i]
        done[i] = True

    for i in range(n):
        visit(i)
    return {"rotation": Q, "world": world, "times": accessor(
        doc, binary, anim["samplers"][0]["input"])[:, 0]}
