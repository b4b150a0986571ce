"""A GLB reader and writer in NumPy for the tests, independent of the tool's writer: the
container, float accessors, and forward kinematics of a glTF node tree under its animation at
its keyframes (local = T · R, rest from the nodes, channels replacing what they animate)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
DTYPES = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}


def read(path: Path) -> tuple[dict, bytes]:
    """The JSON document and BIN chunk of a GLB."""
    data = path.read_bytes()
    magic, version, total = struct.unpack_from("<III", data, 0)
    assert magic == 0x46546C67 and version == 2 and total == len(data), (magic, version, total)
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == 0x4E4F534A
    doc = json.loads(data[20 : 20 + jlen])
    off = 20 + jlen
    bin_ = b""
    if off < len(data):
        blen, btype = struct.unpack_from("<II", data, off)
        assert btype == 0x004E4942
        bin_ = data[off + 8 : off + 8 + blen]
    return doc, bin_


def write(path: Path, doc: dict, bin_: bytes) -> None:
    """A GLB of `doc` (buffer 0 = `bin_`)."""
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    bin_ = bin_ + b"\0" * (-len(bin_) % 4)
    total = 12 + 8 + len(js) + 8 + len(bin_)
    out = struct.pack("<III", 0x46546C67, 2, total)
    out += struct.pack("<II", len(js), 0x4E4F534A) + js
    out += struct.pack("<II", len(bin_), 0x004E4942) + bin_
    path.write_bytes(out)


def accessor(doc: dict, bin_: bytes, index: int) -> np.ndarray:
    """Accessor `index` as an array [count, components] (tightly packed views only)."""
    a = doc["accessors"][index]
    view = doc["bufferViews"][a["bufferView"]]
    assert "byteStride" not in view
    n = COMPONENTS[a["type"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    arr = np.frombuffer(bin_, dtype=DTYPES[a["componentType"]], count=a["count"] * n, offset=start)
    return arr.reshape(a["count"], n).astype(np.float64)


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions [..., (x, y, z, w)]."""
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def parents(doc: dict) -> list[int | None]:
    out: list[int | None] = [None] * len(doc["nodes"])
    for i, node in enumerate(doc["nodes"]):
        for c in node.get("children", []):
            assert out[c] is None, f"node {c} has two parents"
            out[c] = i
    return out


def fk(doc: dict, bin_: bytes, animation: int | None = 0) -> tuple[np.ndarray, np.ndarray]:
    """World positions [frames, nodes, 3] and rotations [frames, nodes, 3, 3] at every keyframe
    of `animation` (one frame, the rest pose, when `animation` is None)."""
    nodes = doc["nodes"]
    n = len(nodes)
    frames = 1
    t = np.array([n_.get("translation", [0.0, 0.0, 0.0]) for n_ in nodes], dtype=np.float64)
    r = np.array([n_.get("rotation", [0.0, 0.0, 0.0, 1.0]) for n_ in nodes], dtype=np.float64)
    trans = np.broadcast_to(t, (1, n, 3)).copy()
    rots = np.broadcast_to(r, (1, n, 4)).copy()
    if animation is not None:
        anim = doc["animations"][animation]
        inputs = {anim["samplers"][c["sampler"]]["input"] for c in anim["channels"]}
        assert len(inputs) == 1, "the tests expect one keyframe time accessor"
        frames = doc["accessors"][next(iter(inputs))]["count"]
        trans = np.repeat(trans, frames, axis=0)
        rots = np.repeat(rots, frames, axis=0)
        for c in anim["channels"]:
            s = anim["samplers"][c["sampler"]]
            assert s.get("interpolation", "LINEAR") == "LINEAR"
            values = accessor(doc, bin_, s["output"])
            node, path = c["target"]["node"], c["target"]["path"]
            if path == "translation":
                trans[:, node] = values
            elif path == "rotation":
                rots[:, node] = values
            else:
                raise AssertionError(f"unexpected channel path {path}")
    local_r = quat_matrix(rots)
    par = parents(doc)
    order: list[int] = []
    roots = [i for i in range(n) if par[i] is None]
    stack = list(reversed(roots))
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(nodes[i].get("children", [])))
    pos = np.zeros((frames, n, 3))
    rot = np.zeros((frames, n, 3, 3))
    for i in order:
        p = par[i]
        if p is None:
            pos[:, i] = trans[:, i]
            rot[:, i] = local_r[:, i]
        else:
            pos[:, i] = pos[:, p] + np.einsum("fab,fb->fa", rot[:, p], trans[:, i])
            rot[:, i] = rot[:, p] @ local_r[:, i]
    return pos, rot
