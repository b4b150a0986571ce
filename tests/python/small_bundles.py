"""Small random speech networks written as ONNX + bundle.json, to test the Rust runtime against
onnxruntime on graphs whose GRU uses non-default activations and both reset variants."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

D = 26  # the `mfcc` preset
C = 30
HIDDEN = 24
FRAME = 32


def _init(name: str, a: np.ndarray) -> TensorProto:
    return numpy_helper.from_array(a.astype(np.float32), name)


def speech_network(
    path: Path,
    *,
    out_dims: int,
    direction: str,
    activations: list[str],
    linear_before_reset: int,
    sequence: bool,
    seed: int,
    recurrent_scale: float = 0.4,
) -> None:
    """Frame-wise Dense+ReLU → GRU → (final state | every step) → Dense, as one ONNX graph."""
    rng = np.random.default_rng(seed)
    dirs = 2 if direction == "bidirectional" else 1
    inits = [
        _init("w1", rng.normal(0, 0.3, (D, FRAME))),
        _init("b1", rng.normal(0, 0.1, (FRAME,))),
        _init("W", rng.normal(0, 0.4, (dirs, 3 * HIDDEN, FRAME))),
        _init("R", rng.normal(0, recurrent_scale, (dirs, 3 * HIDDEN, HIDDEN))),
        _init("B", rng.normal(0, 0.2, (dirs, 6 * HIDDEN))),
        _init("w2", rng.normal(0, 0.3, (dirs * HIDDEN, out_dims))),
        _init("b2", rng.normal(0, 0.1, (out_dims,))),
    ]
    alpha = [0.2 for a in activations if a == "HardSigmoid"]
    beta = [0.5 for a in activations if a == "HardSigmoid"]
    gru_attrs: dict = {
        "hidden_size": HIDDEN,
        "direction": direction,
        "activations": activations,
        "linear_before_reset": linear_before_reset,
    }
    if alpha:
        gru_attrs["activation_alpha"] = alpha
        gru_attrs["activation_beta"] = beta
    nodes = [
        helper.make_node("MatMul", ["features", "w1"], ["m1"]),
        helper.make_node("Add", ["m1", "b1"], ["a1"]),
        helper.make_node("Relu", ["a1"], ["r1"]),
        helper.make_node("Transpose", ["r1"], ["x"], perm=[1, 0, 2]),
        helper.make_node("GRU", ["x", "W", "R", "B"], ["y", "y_h"], **gru_attrs),
    ]
    if sequence:
        # y: [T, dirs, batch, H] → [batch, T, dirs·H]
        inits.append(numpy_helper.from_array(np.array([0, 0, -1], dtype=np.int64), "shape"))
        nodes += [
            helper.make_node("Transpose", ["y"], ["yt"], perm=[2, 0, 1, 3]),
            helper.make_node("Reshape", ["yt", "shape"], ["flat"]),
        ]
        in_shape = ["batch", "time", D]
        out_shape = ["batch", "time", out_dims]
    else:
        # y_h: [dirs, batch, H] → [batch, dirs·H]
        inits.append(numpy_helper.from_array(np.array([0, -1], dtype=np.int64), "shape"))
        nodes += [
            helper.make_node("Transpose", ["y_h"], ["yt"], perm=[1, 0, 2]),
            helper.make_node("Reshape", ["yt", "shape"], ["flat"]),
        ]
        in_shape = ["batch", 2 * C + 1, D]
        out_shape = ["batch", out_dims]
    nodes += [
        helper.make_node("MatMul", ["flat", "w2"], ["m2"]),
        helper.make_node("Add", ["m2", "b2"], ["out"]),
    ]
    graph = helper.make_graph(
        nodes,
        "speech",
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, in_shape)],
        [helper.make_tensor_value_info("out", TensorProto.FLOAT, out_shape)],
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))


def write_bundle(
    root: Path, features: dict, padding: list[float], *, system: str, joints: int, **net: object
) -> Path:
    """A bundle directory with one speech network producing `joints`·3 position columns."""
    root.mkdir(parents=True, exist_ok=True)
    k = joints * 3
    sequence = system == "aud2motion"
    speech_network(root / "speech.onnx", out_dims=k, sequence=sequence, **net)  # type: ignore[arg-type]
    manifest = {
        "format": "gesture-bundle",
        "version": 1,
        "name": "test",
        "system": system,
        "fps": 20.0,
        "features": features,
        "context": 0 if sequence else C,
        "padding": padding,
        "input_norm": None,
        "networks": {
            "speech": {
                "file": "speech.onnx",
                "input": "features",
                "input_shape": ["batch", "time", D] if sequence else ["batch", 2 * C + 1, D],
                "output": "out",
                "output_shape": ["batch", "time", k] if sequence else ["batch", k],
            }
        },
        "output_norm": {"mean": [0.0] * k, "scale": [1.0] * k},
        "motion": {
            "units": "cm",
            "columns": "positions",
            "layout": "joint-xyz",
            "hip_centred": False,
            "joints": [
                {"name": f"j{i}", "parent": None if i == 0 else i - 1, "offset": [0.0, 10.0, 0.0]}
                for i in range(joints)
            ],
        },
        "postprocess": {"hip_center": False, "smooth": {"kind": "none"}},
        "provenance": {"source": "random weights for tests"},
        "license": "Apache-2.0",
    }
    (root / "bundle.json").write_text(json.dumps(manifest, indent=1))
    return root


def windows(feats: np.ndarray, padding: np.ndarray, c: int = C) -> np.ndarray:
    """[T, D] → [T, 2C+1, D] context windows padded with the silence vector."""
    pad = np.repeat(padding[None, :], c, axis=0)
    p = np.concatenate([pad, feats, pad]).astype(np.float32)
    return np.stack([p[i : i + 2 * c + 1] for i in range(len(feats))])
