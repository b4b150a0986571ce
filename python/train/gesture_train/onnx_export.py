"""ONNX export of SpeechE (the Keras speech network) and MotionD (the DAE decoder), float32.

Graphs are built with `onnx.helper`, no framework needed. SpeechE follows docs/bundle-format.md:
frame-wise MatMul/Add/Relu layers (inference BatchNorm folded into the preceding Dense), a
Transpose to [time, batch, feature], ONE standard `GRU` node (HardSigmoid/Tanh,
linear_before_reset=0), then BatchNorm (as Mul/Add), Relu and Dense on its final state `Y_h` only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from gesture_train.keras_h5 import GRU, Activation, BatchNorm, Dense, Dropout, KerasModel
from gesture_train.reference import MotionDecoder

#: Opset of the exported graphs: accepted by onnxruntime and by tract 0.23.
OPSET = 17

#: ONNX names of Keras activations the export supports (applied as separate nodes).
_ONNX_ACTIVATION = {"relu": "Relu", "tanh": "Tanh", "sigmoid": "Sigmoid"}

#: ONNX GRU gate activations for Keras recurrent activations: (name, alpha, beta).
_GATE = {"hard_sigmoid": ("HardSigmoid", 0.2, 0.5), "sigmoid": ("Sigmoid", None, None)}


class ExportError(ValueError):
    """The Keras model has a layer order or option this exporter cannot express."""


class _Graph:
    """Accumulates nodes and float32 initializers under unique names."""

    def __init__(self) -> None:
        self.nodes: list[onnx.NodeProto] = []
        self.inits: list[onnx.TensorProto] = []
        self._count = 0

    def fresh(self, stem: str) -> str:
        """A new unique value name."""
        self._count += 1
        return f"{stem}_{self._count}"

    def const(self, stem: str, array: np.ndarray, dtype: type = np.float32) -> str:
        """Adds an initializer and returns its name."""
        name = self.fresh(stem)
        self.inits.append(numpy_helper.from_array(np.ascontiguousarray(array, dtype=dtype), name))
        return name

    def op(self, op_type: str, inputs: list[str], stem: str, **attrs: object) -> str:
        """Adds a one-output node and returns its output name."""
        out = self.fresh(stem)
        self.nodes.append(helper.make_node(op_type, inputs, [out], name=out, **attrs))
        return out


def _bn_affine(layer: BatchNorm) -> tuple[np.ndarray, np.ndarray]:
    """Inference BatchNorm as y = x·scale + shift (computed in float64)."""
    scale = layer.gamma.astype(np.float64) / np.sqrt(
        layer.moving_variance.astype(np.float64) + layer.epsilon
    )
    shift = layer.beta.astype(np.float64) - layer.moving_mean.astype(np.float64) * scale
    return scale, shift


@dataclass
class _Affine:
    """y = x @ w + b, or y = x * scale + b when `w` is None (a BatchNorm with no Dense before)."""

    w: np.ndarray | None
    b: np.ndarray
    scale: np.ndarray | None = None


def _steps(layers: list) -> list[_Affine | str]:
    """Turns layers into affine steps (BatchNorm folded into a preceding Dense) and activations.

    Activations are given by Keras name; "linear" ones and Dropout (inference) are dropped.
    """
    steps: list[_Affine | str] = []
    for layer in layers:
        if isinstance(layer, Dropout):
            continue
        if isinstance(layer, Dense):
            steps.append(_Affine(layer.kernel.astype(np.float64), layer.bias.astype(np.float64)))
            if layer.activation != "linear":
                steps.append(layer.activation)
        elif isinstance(layer, BatchNorm):
            scale, shift = _bn_affine(layer)
            last = steps[-1] if steps else None
            if isinstance(last, _Affine) and last.w is not None:
                steps[-1] = _Affine(last.w * scale, last.b * scale + shift)
            else:
                steps.append(_Affine(None, shift, scale))
        elif isinstance(layer, Activation):
            if layer.activation != "linear":
                steps.append(layer.activation)
        else:
            raise ExportError(f"layer {layer.name!r} cannot be exported here")
    return steps


def _emit(graph: _Graph, x: str, steps: list[_Affine | str], stem: str) -> str:
    """Emits MatMul/Add (Mul/Add for a lone BatchNorm) and activation nodes for `steps`."""
    for step in steps:
        if isinstance(step, _Affine):
            if step.w is None:
                scale = graph.const(f"{stem}_bn_scale", step.scale)
                x = graph.op("Mul", [x, scale], f"{stem}_bn_mul")
                x = graph.op("Add", [x, graph.const(f"{stem}_bn_shift", step.b)], f"{stem}_bn")
            else:
                x = graph.op("MatMul", [x, graph.const(f"{stem}_w", step.w)], f"{stem}_matmul")
                x = graph.op("Add", [x, graph.const(f"{stem}_b", step.b)], f"{stem}_dense")
        else:
            op = _ONNX_ACTIVATION.get(step)
            if op is None:
                raise ExportError(f"activation {step!r} cannot be exported")
            x = graph.op(op, [x], f"{stem}_{op.lower()}")
    return x


def _model(graph: _Graph, name: str, inputs: list, outputs: list, doc: str) -> onnx.ModelProto:
    """Wraps nodes into a checked ModelProto at OPSET."""
    g = helper.make_graph(graph.nodes, name, inputs, outputs, initializer=graph.inits)
    model = helper.make_model(
        g,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="gesture_train",
        doc_string=doc,
    )
    model.ir_version = 8  # ONNX 1.10+ readers (onnxruntime, tract) accept IR 8 with opset 17
    onnx.checker.check_model(model, full_check=True)
    return model


def export_speech_encoder(
    model: KerasModel, input_name: str = "features", output_name: str = "code"
) -> onnx.ModelProto:
    """SpeechE as ONNX: `features` [batch, T, D] → `code` [batch, K] (T, D from the Keras input).

    Layers before the GRU must be frame-wise (Dense/BatchNorm/Activation/Dropout); after it only
    layers acting on its last state. The Keras gate order z, r, h equals ONNX's, so W = kernelᵀ,
    R = recurrent_kernelᵀ, Wb = bias and Rb = 0 (reset_after=False has a single bias).
    """
    grus = [i for i, layer in enumerate(model.layers) if isinstance(layer, GRU)]
    if len(grus) != 1:
        raise ExportError(f"expected exactly one GRU layer, found {len(grus)}")
    gru = model.layers[grus[0]]
    assert isinstance(gru, GRU)
    if gru.reset_after or gru.go_backwards or gru.return_sequences:
        raise ExportError(f"GRU {gru.name!r}: only reset_after=False forward last-state GRUs")
    if gru.activation != "tanh" or gru.recurrent_activation not in _GATE:
        raise ExportError(
            f"GRU {gru.name!r}: activations {gru.recurrent_activation}/{gru.activation}"
        )
    time, dim = model.input_shape
    if time is None or dim is None:
        raise ExportError("the Keras input shape must be fixed (time, features)")

    graph = _Graph()
    pre = _emit(graph, input_name, _steps(model.layers[: grus[0]]), "frame")
    x_t = graph.op("Transpose", [pre], "gru_input", perm=[1, 0, 2])  # [T, batch, H]

    n = gru.units
    w = gru.kernel.T[np.newaxis]  # [1, 3n, input], rows z | r | h
    r = gru.recurrent_kernel.T[np.newaxis]  # [1, 3n, n]
    bias = np.concatenate([gru.bias, np.zeros(3 * n)])[np.newaxis]  # [1, 6n]: Wb | Rb
    gate, alpha, beta = _GATE[gru.recurrent_activation]
    attrs: dict[str, object] = {
        "hidden_size": n,
        "direction": "forward",
        "activations": [gate, "Tanh"],
        "linear_before_reset": 0,
    }
    if alpha is not None:
        attrs["activation_alpha"] = [alpha]
        attrs["activation_beta"] = [beta]
    y_all = graph.fresh("gru_y")
    y_h = graph.fresh("gru_y_h")
    graph.nodes.append(
        helper.make_node(
            "GRU",
            [x_t, graph.const("gru_W", w), graph.const("gru_R", r), graph.const("gru_B", bias)],
            [y_all, y_h],
            name="gru",
            **attrs,
        )
    )
    axes = graph.const("squeeze_axes", np.array([0]), dtype=np.int64)
    last = graph.op("Squeeze", [y_h, axes], "gru_last")  # [batch, n]
    out = _emit(graph, last, _steps(model.layers[grus[0] + 1 :]), "head")
    graph.nodes.append(helper.make_node("Identity", [out], [output_name], name="output"))
    k = _output_width(model)
    return _model(
        graph,
        "speech_encoder",
        [helper.make_tensor_value_info(input_name, TensorProto.FLOAT, ["batch", time, dim])],
        [helper.make_tensor_value_info(output_name, TensorProto.FLOAT, ["batch", k])],
        f"SpeechE of {model.name}: windows [batch, {time}, {dim}] -> code [batch, {k}]",
    )


def _output_width(model: KerasModel) -> int:
    """Width of the last Dense layer (the network's output)."""
    for layer in reversed(model.layers):
        if isinstance(layer, Dense):
            return int(layer.kernel.shape[1])
    raise ExportError("the model has no Dense output layer")


def export_motion_decoder(
    decoder: MotionDecoder, input_name: str = "code", output_name: str = "motion"
) -> onnx.ModelProto:
    """MotionD as ONNX: `code` [batch, code] → `motion` [batch, K] in normalised units (tanh)."""
    graph = _Graph()
    x = input_name
    for i, (w, b) in enumerate(decoder.layers):
        x = graph.op("MatMul", [x, graph.const(f"dec{i}_w", w)], f"dec{i}_matmul")
        x = graph.op("Add", [x, graph.const(f"dec{i}_b", b)], f"dec{i}_dense")
        x = graph.op("Tanh", [x], f"dec{i}_tanh")
    graph.nodes.append(helper.make_node("Identity", [x], [output_name], name="output"))
    return _model(
        graph,
        "motion_decoder",
        [
            helper.make_tensor_value_info(
                input_name, TensorProto.FLOAT, ["batch", decoder.code_size]
            )
        ],
        [
            helper.make_tensor_value_info(
                output_name, TensorProto.FLOAT, ["batch", decoder.output_size]
            )
        ],
        f"MotionD: code [batch, {decoder.code_size}] -> motion [batch, {decoder.output_size}]"
        " (normalised; de-normalise with the bundle's output_norm)",
    )
