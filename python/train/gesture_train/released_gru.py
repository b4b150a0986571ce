"""The GRU of the authors' released code (Keras `GRU`, `reset_after=False`): hard-sigmoid gates
`clip(0.2·x + 0.5, 0, 1)`, the reset gate applied to the state *before* the recurrent product
(ONNX `linear_before_reset=0`), one direction. `nn.GRU` can do none of these, so this module
runs the recurrence itself and exports as one ONNX `GRU` node with those attributes, which the
gesture runtime's recurrent kernel honours.

Weights are kept in the ONNX layout: `W [1, 3H, I]`, `R [1, 3H, H]`, `B [1, 6H]`, gates in the
order update (z), reset (r), candidate (h).
"""

from __future__ import annotations

import torch
from torch import nn

HARD_SIGMOID_ALPHA = 0.2
HARD_SIGMOID_BETA = 0.5


def hard_sigmoid(x: torch.Tensor) -> torch.Tensor:
    """Keras's (and ONNX's default) hard sigmoid; not torch's `hardsigmoid` (x/6 + 1/2)."""
    return torch.clamp(HARD_SIGMOID_ALPHA * x + HARD_SIGMOID_BETA, 0.0, 1.0)


def recurrence(x: torch.Tensor, w: torch.Tensor, r: torch.Tensor, b: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor]:
    """ONNX GRU semantics on `x [T, B, I]` from a zero state: `(Y [T, 1, B, H], Y_h [1, B, H])`."""
    hidden = r.shape[-1]
    w, r, b = w[0], r[0], b[0]
    wb, rb = b[: 3 * hidden], b[3 * hidden :]
    projected = x @ w.t() + wb  # [T, B, 3H]: the input side of every gate, all steps at once
    r_zr, r_h = r[: 2 * hidden], r[2 * hidden :]
    state = x.new_zeros(x.shape[1], hidden)
    steps = []
    for t in range(x.shape[0]):
        xz, xr, xh = projected[t].split(hidden, dim=-1)
        hz, hr = (state @ r_zr.t() + rb[: 2 * hidden]).split(hidden, dim=-1)
        z = hard_sigmoid(xz + hz)
        reset = hard_sigmoid(xr + hr)
        candidate = torch.tanh(xh + (reset * state) @ r_h.t() + rb[2 * hidden :])
        state = z * state + (1.0 - z) * candidate
        steps.append(state)
    y = torch.stack(steps).unsqueeze(1)
    return y, state.unsqueeze(0)


class _OnnxGru(torch.autograd.Function):
    """Export hook: the legacy (TorchScript) exporter writes `symbolic`'s ONNX node."""

    @staticmethod
    def forward(ctx, x, w, r, b, hidden):  # type: ignore[override]
        return recurrence(x, w, r, b)

    @staticmethod
    def symbolic(g, x, w, r, b, hidden):  # type: ignore[no-untyped-def]
        return g.op("GRU", x, w, r, b, outputs=2, hidden_size_i=hidden,
                    activations_s=["HardSigmoid", "Tanh"],
                    activation_alpha_f=[HARD_SIGMOID_ALPHA],
                    activation_beta_f=[HARD_SIGMOID_BETA], linear_before_reset_i=0)


class ReleasedGru(nn.Module):
    """Drop-in for `nn.GRU(input, hidden, batch_first=True)` (one direction): returns
    `(steps [B, T, H], last [1, B, H])`."""

    def __init__(self, input_size: int, hidden_size: int) -> None:
        super().__init__()
        self.hidden_size = hidden_size
        self.weight = nn.Parameter(torch.empty(1, 3 * hidden_size, input_size))
        self.recurrent = nn.Parameter(torch.empty(1, 3 * hidden_size, hidden_size))
        self.bias = nn.Parameter(torch.zeros(1, 6 * hidden_size))
        # Keras's defaults: Glorot-uniform input kernel, orthogonal recurrent kernel per gate.
        for gate in range(3):
            rows = slice(gate * hidden_size, (gate + 1) * hidden_size)
            nn.init.xavier_uniform_(self.weight.data[0, rows])
            nn.init.orthogonal_(self.recurrent.data[0, rows])

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        xt = x.transpose(0, 1)
        if torch.onnx.is_in_onnx_export():
            y, last = _OnnxGru.apply(xt, self.weight, self.recurrent, self.bias,
                                     self.hidden_size)
        else:
            y, last = recurrence(xt, self.weight, self.recurrent, self.bias)
        return y.squeeze(1).transpose(0, 1), last
