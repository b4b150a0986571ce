"""NumPy reference forward passes of the authors' networks, in float64, with Keras semantics.

These are the oracles the exported ONNX graphs are checked against: the Keras speech network
(TimeDistributed Dense, inference BatchNorm, Keras GRU with `reset_after=False`) and the DAE's
decoder half (tanh layers) with the original de-normalisation `y * (max_val + 1e-15) + mean_pose`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gesture_train.keras_h5 import GRU, Activation, BatchNorm, Dense, Dropout, KerasModel

# Added to max_val when de-normalising, as the original `convert_back_to_3d_coords` did.
DENORM_EPS = 1e-15


class UnsupportedLayerError(ValueError):
    """The model uses a layer activation or option the reference does not implement (named in
    the message). Not Python's builtin `ReferenceError`, which is about weak references."""


def hard_sigmoid(x: np.ndarray) -> np.ndarray:
    """Keras 2's hard sigmoid: clip(0.2·x + 0.5, 0, 1)."""
    return np.clip(0.2 * x + 0.5, 0.0, 1.0)


def sigmoid(x: np.ndarray) -> np.ndarray:
    """The logistic sigmoid 1 / (1 + exp(−x))."""
    return 1.0 / (1.0 + np.exp(-x))


_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "linear": lambda x: x,
    "relu": lambda x: np.maximum(x, 0.0),
    "tanh": np.tanh,
    "sigmoid": sigmoid,
    "hard_sigmoid": hard_sigmoid,
}


def activation(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """The NumPy function of a Keras activation name."""
    try:
        return _ACTIVATIONS[name]
    except KeyError:
        raise UnsupportedLayerError(f"activation {name!r} is not implemented") from None


def _matmul_last(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """x [..., in] @ w [in, out] in float64, as one 2-D product (batched matmul is slow)."""
    flat = x.reshape(-1, x.shape[-1]) @ w.astype(np.float64)
    return flat.reshape(*x.shape[:-1], w.shape[1])


def batch_norm(layer: BatchNorm, x: np.ndarray) -> np.ndarray:
    """Inference-mode Keras BatchNormalization over the last axis."""
    inv = layer.gamma.astype(np.float64) / np.sqrt(
        layer.moving_variance.astype(np.float64) + layer.epsilon
    )
    return (x - layer.moving_mean) * inv + layer.beta


def gru_last_state(
    layer: GRU, x: np.ndarray, gate: Callable[[np.ndarray], np.ndarray] | None = None
) -> np.ndarray:
    """Runs a Keras GRU (reset_after=False) over x [batch, time, input]; returns h_T [batch, units].

    z = f(x W_z + h U_z + b_z), r = f(x W_r + h U_r + b_r), h̃ = g(x W_h + (r ⊙ h) U_h + b_h),
    h ← z ⊙ h + (1 − z) ⊙ h̃, with f the recurrent activation (or `gate` to override it, which the
    tests use to show that sigmoid gates give a different answer) and g the activation.
    """
    if layer.reset_after:
        raise UnsupportedLayerError(f"GRU {layer.name!r}: reset_after=True is not implemented")
    if layer.go_backwards or layer.return_sequences:
        raise UnsupportedLayerError(
            f"GRU {layer.name!r}: only forward, last-state GRUs are implemented")
    f = gate if gate is not None else activation(layer.recurrent_activation)
    g = activation(layer.activation)
    n = layer.units
    w = layer.kernel.astype(np.float64)
    u = layer.recurrent_kernel.astype(np.float64)
    b = layer.bias.astype(np.float64)
    xw = _matmul_last(x, w) + b  # [batch, time, 3n], gates z | r | h
    xw = np.ascontiguousarray(xw.transpose(1, 0, 2))  # [time, batch, 3n]
    u_zr = np.ascontiguousarray(u[:, : 2 * n])  # [n, 2n]
    u_h = np.ascontiguousarray(u[:, 2 * n :])  # [n, n]
    h = np.zeros((x.shape[0], n))
    for xw_t in xw:
        zr = f(xw_t[:, : 2 * n] + h @ u_zr)
        z, r = zr[:, :n], zr[:, n:]
        cand = g(xw_t[:, 2 * n :] + (r * h) @ u_h)
        h = z * h + (1.0 - z) * cand
    return h


def speech_forward(
    model: KerasModel,
    windows: np.ndarray,
    gate: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """The speech network on windows [batch, 2C+1, D] → codes [batch, K], in float64.

    `gate` overrides the GRU's recurrent activation (for tests); dropout is the identity.
    """
    x = np.asarray(windows, dtype=np.float64)
    for layer in model.layers:
        if isinstance(layer, Dense):
            x = activation(layer.activation)(_matmul_last(x, layer.kernel) + layer.bias)
        elif isinstance(layer, BatchNorm):
            x = batch_norm(layer, x)
        elif isinstance(layer, Activation):
            x = activation(layer.activation)(x)
        elif isinstance(layer, Dropout):
            pass
        elif isinstance(layer, GRU):
            x = gru_last_state(layer, x, gate)
    return x


@dataclass(frozen=True)
class MotionDecoder:
    """The DAE's decoder half: tanh(z W + b) per layer, then de-normalisation."""

    layers: list[tuple[np.ndarray, np.ndarray]]  # (W [in, out], b [out]) per layer
    max_val: np.ndarray  # [K], float64
    mean_pose: np.ndarray  # [K], float64

    @property
    def code_size(self) -> int:
        """Width of the code the decoder takes."""
        return int(self.layers[0][0].shape[0])

    @property
    def output_size(self) -> int:
        """Width of the pose the decoder produces."""
        return int(self.layers[-1][0].shape[1])

    def decode_normalised(self, codes: np.ndarray) -> np.ndarray:
        """Codes [batch, code] → poses in normalised units [batch, K] (what MotionD outputs)."""
        y = np.asarray(codes, dtype=np.float64)
        for w, b in self.layers:
            y = np.tanh(y @ w.astype(np.float64) + b.astype(np.float64))
        return y

    def denormalise(self, y: np.ndarray) -> np.ndarray:
        """Normalised poses → cm: y · (max_val + 1e-15) + mean_pose (the original's inverse)."""
        return y * (self.max_val + DENORM_EPS) + self.mean_pose

    def decode(self, codes: np.ndarray) -> np.ndarray:
        """Codes [batch, code] → hip-centred joint positions in cm [batch, K]."""
        return self.denormalise(self.decode_normalised(codes))
