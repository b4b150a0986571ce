"""The released code's GRU: its recurrence against the Keras equations written here in NumPy,
and its ONNX export (one GRU node, hard-sigmoid gates, linear_before_reset=0) against
onnxruntime."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from gesture_train.models import SpeechNetConfig, SpeechNetwork
from gesture_train.released_gru import ReleasedGru
from gesture_train.torch_export import export_speech_network


def keras_gru(x: np.ndarray, kernel: np.ndarray, recurrent: np.ndarray, bias: np.ndarray,
              recurrent_bias: np.ndarray) -> np.ndarray:
    """Keras GRU(reset_after=False, recurrent_activation='hard_sigmoid') on `x [T, I]`; the
    kernels are Keras's `[I, 3H]` / `[H, 3H]` with gates z, r, h. Returns every state [T, H]."""
    hidden = recurrent.shape[0]

    def hard_sigmoid(v: np.ndarray) -> np.ndarray:
        return np.clip(0.2 * v + 0.5, 0.0, 1.0)

    h = np.zeros(hidden)
    out = []
    for xt in x:
        xz, xr, xh = np.split(xt @ kernel + bias, 3)
        uz, ur, uh = (recurrent[:, :hidden], recurrent[:, hidden : 2 * hidden],
                      recurrent[:, 2 * hidden :])
        rz, rr, rh = np.split(recurrent_bias, 3)
        z = hard_sigmoid(xz + h @ uz + rz)
        r = hard_sigmoid(xr + h @ ur + rr)
        candidate = np.tanh(xh + (r * h) @ uh + rh)
        h = z * h + (1 - z) * candidate
        out.append(h)
    return np.array(out)


def test_recurrence_follows_the_keras_equations() -> None:
    torch.manual_seed(0)
    gru = ReleasedGru(5, 4)
    with torch.no_grad():
        gru.bias.normal_(0, 0.3)
    x = 4.0 * torch.randn(2, 9, 5)  # large enough that some gates clip at 0 or 1
    steps, last = gru(x)
    w = gru.weight.detach().numpy()[0]
    r = gru.recurrent.detach().numpy()[0]
    b = gru.bias.detach().numpy()[0]
    for n in range(2):
        ref = keras_gru(x[n].double().numpy(), w.T, r.T, b[:12], b[12:])
        assert np.abs(steps[n].detach().numpy() - ref).max() < 1e-6
        assert np.abs(last[0, n].detach().numpy() - ref[-1]).max() < 1e-6
    # The gates saturate (hard sigmoid reaches 0 and 1), so the test covers the clipped range.
    pre = (x @ gru.weight[0, :4].t()).detach()
    assert (0.2 * pre + 0.5 > 1).any() or (0.2 * pre + 0.5 < 0).any()


@pytest.mark.parametrize("per_step", [False, True])
def test_export_is_one_gru_node_that_onnxruntime_reproduces(per_step: bool, tmp_path: Path
                                                            ) -> None:
    torch.manual_seed(1)
    net = SpeechNetwork(SpeechNetConfig(26, 7, width=16, hidden=8, bidirectional=False,
                                        gru="released"), per_step=per_step).eval()
    path = export_speech_network(net, tmp_path / "speech.onnx",
                                 window=None if per_step else 61, dynamo=False)
    graph = onnx.load(str(path)).graph
    grus = [n for n in graph.node if n.op_type == "GRU"]
    assert len(grus) == 1
    attrs = {a.name: onnx.helper.get_attribute_value(a) for a in grus[0].attribute}
    assert attrs["activations"] == [b"HardSigmoid", b"Tanh"]
    assert attrs["linear_before_reset"] == 0 and attrs["hidden_size"] == 8
    x = torch.randn(4, 61 if not per_step else 33, 26)
    with torch.no_grad():
        want = net(x).numpy()
    got = ort.InferenceSession(str(path)).run(None, {"features": x.numpy()})[0]
    assert got.shape == want.shape
    assert np.abs(got - want).max() < 1e-5


def test_dynamo_export_of_the_released_gru_is_refused(tmp_path: Path) -> None:
    net = SpeechNetwork(SpeechNetConfig(26, 7, width=16, hidden=8, bidirectional=False,
                                        gru="released"))
    with pytest.raises(ValueError, match="legacy exporter"):
        export_speech_network(net, tmp_path / "s.onnx", window=61, dynamo=True)
