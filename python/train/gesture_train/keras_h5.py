"""Reader of Keras 2 HDF5 model files (`model.save`) into typed layer dataclasses, with h5py only.

The authors' speech network is a Keras 2.2 `Sequential` model. Its architecture lives in the
`model_config` JSON attribute and its weights under `model_weights/<layer>/<layer>/<weight>:0`.
Only the layer kinds that network uses are supported; anything else is a clear error.

    model = read_keras_h5(Path("Model_MFCC_Pros_Best.hdf5"))
    [type(layer).__name__ for layer in model.layers]  # Dense, BatchNorm, Activation, ...
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np


class KerasFormatError(ValueError):
    """The HDF5 file is unreadable, not a Keras model, or uses an unsupported layer or option."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


@dataclass(frozen=True)
class Dense:
    """`y = activation(x @ kernel + bias)`; `time_distributed` when wrapped in TimeDistributed."""

    name: str
    kernel: np.ndarray  # [input, units]
    bias: np.ndarray  # [units]
    activation: str  # Keras activation name ("linear", "relu", "tanh", ...)
    time_distributed: bool


@dataclass(frozen=True)
class BatchNorm:
    """Inference batch norm: `(x - moving_mean) / sqrt(moving_variance + epsilon) · gamma + beta`.

    Keras uses the moving statistics at inference; `epsilon` is 1e-3 by default.
    """

    name: str
    gamma: np.ndarray  # [features]
    beta: np.ndarray  # [features]
    moving_mean: np.ndarray  # [features]
    moving_variance: np.ndarray  # [features]
    epsilon: float


@dataclass(frozen=True)
class Activation:
    """An element-wise activation layer."""

    name: str
    activation: str


@dataclass(frozen=True)
class Dropout:
    """Dropout: the identity at inference."""

    name: str
    rate: float


@dataclass(frozen=True)
class GRU:
    """A Keras GRU layer; kernel columns are the gates z, r, h (Keras order), `units` each."""

    name: str
    kernel: np.ndarray  # [input, 3 * units]
    recurrent_kernel: np.ndarray  # [units, 3 * units]
    bias: np.ndarray  # [3 * units] (reset_after=False: one bias)
    units: int
    activation: str  # candidate activation ("tanh")
    recurrent_activation: str  # gate activation ("hard_sigmoid" in Keras 2.2's default)
    reset_after: bool
    return_sequences: bool
    go_backwards: bool


Layer = Dense | BatchNorm | Activation | Dropout | GRU


@dataclass(frozen=True)
class KerasModel:
    """A Sequential model: its input shape (without batch) and its layers in order."""

    name: str
    keras_version: str
    input_shape: tuple[int | None, ...]
    layers: list[Layer]


def _weights(path: Path, group: h5py.Group, layer_name: str) -> dict[str, np.ndarray]:
    """The weights of one layer keyed by their short name ("kernel", "bias", "gamma", ...)."""
    if layer_name not in group:
        raise KerasFormatError(path, f"no weights group for layer {layer_name!r}")
    layer_group = group[layer_name]
    names = [
        n.decode() if isinstance(n, bytes) else str(n)
        for n in layer_group.attrs.get("weight_names", [])
    ]
    out: dict[str, np.ndarray] = {}
    for full in names:
        if full not in layer_group:
            raise KerasFormatError(path, f"weight {full!r} of layer {layer_name!r} is missing")
        short = full.rsplit("/", 1)[-1].split(":", 1)[0]
        out[short] = np.asarray(layer_group[full][()])
    return out


def _need(path: Path, weights: dict[str, np.ndarray], layer: str, *names: str) -> list[np.ndarray]:
    """The named weights of a layer, or an error naming the first one missing."""
    missing = [n for n in names if n not in weights]
    if missing:
        raise KerasFormatError(path, f"layer {layer!r} lacks weight(s) {missing}")
    return [weights[n] for n in names]


def _shape_check(path: Path, layer: str, what: str, array: np.ndarray, shape: tuple) -> None:
    """Raises when `array` does not have `shape`."""
    if array.shape != shape:
        raise KerasFormatError(
            path, f"layer {layer!r}: {what} has shape {array.shape}, expected {shape}"
        )


def _layer(path: Path, spec: dict[str, Any], weights_group: h5py.Group) -> Layer:
    """Builds one typed layer from its `model_config` entry and its stored weights."""
    kind = spec.get("class_name")
    config = spec.get("config", {})
    name = str(config.get("name", "?"))
    if kind == "TimeDistributed":
        inner = config.get("layer", {})
        if inner.get("class_name") != "Dense":
            raise KerasFormatError(
                path, f"layer {name!r}: TimeDistributed({inner.get('class_name')}) unsupported"
            )
        kernel, bias = _need(path, _weights(path, weights_group, name), name, "kernel", "bias")
        activation = str(inner.get("config", {}).get("activation", "linear"))
        return Dense(name, kernel, bias, activation, time_distributed=True)
    if kind == "Dense":
        if not config.get("use_bias", True):
            raise KerasFormatError(path, f"layer {name!r}: Dense without bias unsupported")
        kernel, bias = _need(path, _weights(path, weights_group, name), name, "kernel", "bias")
        return Dense(name, kernel, bias, str(config.get("activation", "linear")), False)
    if kind == "BatchNormalization":
        if config.get("axis", -1) not in (-1, [-1]):
            raise KerasFormatError(path, f"layer {name!r}: BatchNorm axis {config['axis']}")
        if not (config.get("center", True) and config.get("scale", True)):
            raise KerasFormatError(path, f"layer {name!r}: BatchNorm without center/scale")
        gamma, beta, mean, var = _need(
            path,
            _weights(path, weights_group, name),
            name,
            "gamma",
            "beta",
            "moving_mean",
            "moving_variance",
        )
        return BatchNorm(name, gamma, beta, mean, var, float(config.get("epsilon", 1e-3)))
    if kind == "Activation":
        return Activation(name, str(config.get("activation", "linear")))
    if kind == "Dropout":
        return Dropout(name, float(config.get("rate", 0.0)))
    if kind == "GRU":
        units = int(config["units"])
        if not config.get("use_bias", True):
            raise KerasFormatError(path, f"layer {name!r}: GRU without bias unsupported")
        kernel, recurrent, bias = _need(
            path, _weights(path, weights_group, name), name, "kernel", "recurrent_kernel", "bias"
        )
        reset_after = bool(config.get("reset_after", False))
        _shape_check(path, name, "recurrent_kernel", recurrent, (units, 3 * units))
        _shape_check(path, name, "kernel", kernel, (kernel.shape[0], 3 * units))
        _shape_check(path, name, "bias", bias, (2, 3 * units) if reset_after else (3 * units,))
        return GRU(
            name,
            kernel,
            recurrent,
            bias,
            units,
            str(config.get("activation", "tanh")),
            str(config.get("recurrent_activation", "hard_sigmoid")),
            reset_after,
            bool(config.get("return_sequences", False)),
            bool(config.get("go_backwards", False)),
        )
    raise KerasFormatError(path, f"layer {name!r}: unsupported layer kind {kind!r}")


def read_keras_h5(path: Path) -> KerasModel:
    """Reads a Keras 2 Sequential model saved with `model.save` (architecture and weights).

    Raises KerasFormatError naming the file for an unreadable file, a missing `model_config`,
    a non-Sequential model, an unsupported layer, or weights whose shapes do not chain.
    """
    try:
        handle = h5py.File(path, "r")
    except OSError as err:
        raise KerasFormatError(path, f"cannot open as HDF5: {err}") from err
    with handle as f:
        raw = f.attrs.get("model_config")
        if raw is None:
            raise KerasFormatError(path, "no 'model_config' attribute (not a Keras model file)")
        try:
            config = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
        except json.JSONDecodeError as err:
            raise KerasFormatError(path, f"model_config is not JSON: {err}") from err
        if config.get("class_name") != "Sequential":
            raise KerasFormatError(path, f"model is {config.get('class_name')!r}, not Sequential")
        body = config.get("config", {})
        specs = body.get("layers", []) if isinstance(body, dict) else body
        if not specs:
            raise KerasFormatError(path, "model_config lists no layers")
        weights_group = f["model_weights"] if "model_weights" in f else f
        layers = [_layer(path, spec, weights_group) for spec in specs]
        batch_shape = specs[0].get("config", {}).get("batch_input_shape")
        if not batch_shape:
            raise KerasFormatError(path, "first layer has no batch_input_shape")
        version = f.attrs.get("keras_version", b"?")
        version = version.decode() if isinstance(version, bytes) else str(version)
    model = KerasModel(
        str(body.get("name", "?")) if isinstance(body, dict) else "?",
        version,
        tuple(batch_shape[1:]),
        layers,
    )
    _check_chain(path, model)
    return model


def _check_chain(path: Path, model: KerasModel) -> None:
    """Checks that every layer's weights accept the width the previous layer produces."""
    width = model.input_shape[-1]
    for layer in model.layers:
        if isinstance(layer, (Dense, GRU)):
            if layer.kernel.shape[0] != width:
                raise KerasFormatError(
                    path,
                    f"layer {layer.name!r} expects width {layer.kernel.shape[0]}, gets {width}",
                )
            width = layer.units if isinstance(layer, GRU) else layer.kernel.shape[1]
            if isinstance(layer, Dense):
                _shape_check(path, layer.name, "bias", layer.bias, (width,))
        elif isinstance(layer, BatchNorm):
            for what in ("gamma", "beta", "moving_mean", "moving_variance"):
                _shape_check(path, layer.name, what, getattr(layer, what), (width,))
