"""The paper's speech network in PyTorch (SPEC.md §4), shaped so that its ONNX export runs on the
gesture runtime: frame-wise layers, one `nn.GRU`, and a head on the GRU's final state (window
systems) or on every step (Aud2Motion).

    3 × [Linear(width) → BatchNorm → ReLU → Dropout] per frame → GRU(hidden)
      → BatchNorm → ReLU → Dropout → Linear(output)
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from gesture_train.released_gru import ReleasedGru


@dataclass(frozen=True)
class SpeechNetConfig:
    """Sizes of the speech network. The defaults are the paper's."""

    input_dims: int
    output_dims: int
    width: int = 256
    hidden: int = 256
    layers: int = 3
    dropout: float = 0.1
    #: The paper's bidirectional GRU; Aud2Motion needs a forward one (it runs causally).
    bidirectional: bool = True
    #: "paper": `nn.GRU` (sigmoid gates, reset after the recurrent product). "released": the
    #: authors' released code's Keras GRU (hard-sigmoid gates, reset before; one direction).
    gru: str = "paper"


class _FrameNorm(nn.Module):
    """BatchNorm over the feature axis of `[batch, time, features]`."""

    def __init__(self, dims: int) -> None:
        super().__init__()
        self.norm = nn.BatchNorm1d(dims)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(x.transpose(1, 2)).transpose(1, 2)


class SpeechNetwork(nn.Module):
    """Speech features → pose (Aud2Pose), motion code (SpeechE) or per-step pose (Aud2Motion).

    `per_step=False`: input `[batch, 2C+1, D]` windows, output `[batch, output_dims]` from the
    GRU's final state (both directions concatenated). `per_step=True`: input `[batch, T, D]`,
    output `[batch, T, output_dims]`, one per step of a forward GRU.
    """

    def __init__(self, config: SpeechNetConfig, *, per_step: bool = False) -> None:
        super().__init__()
        if per_step and config.bidirectional:
            raise ValueError("a per-step (Aud2Motion) network must use a forward GRU")
        self.config = config
        self.per_step = per_step
        frame: list[nn.Module] = []
        dims = config.input_dims
        for _ in range(config.layers):
            frame += [
                nn.Linear(dims, config.width),
                _FrameNorm(config.width),
                nn.ReLU(),
                nn.Dropout(config.dropout),
            ]
            dims = config.width
        self.frame = nn.Sequential(*frame)
        self.gru: nn.Module
        if config.gru == "released":
            if config.bidirectional:
                raise ValueError("the released code's GRU runs in one direction")
            self.gru = ReleasedGru(dims, config.hidden)
        elif config.gru == "paper":
            self.gru = nn.GRU(dims, config.hidden, batch_first=True,
                              bidirectional=config.bidirectional)
        else:
            raise ValueError(f"unknown GRU variant {config.gru!r}; paper or released")
        state = config.hidden * (2 if config.bidirectional else 1)
        self.state_dims = state
        self.head_norm = _FrameNorm(state) if per_step else nn.BatchNorm1d(state)
        self.head = nn.Sequential(nn.ReLU(), nn.Dropout(config.dropout),
                                  nn.Linear(state, config.output_dims))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.frame(x)
        steps, last = self.gru(h)
        if self.per_step:
            return self.head(self.head_norm(steps))
        # [directions, batch, hidden] → [batch, directions·hidden], forward direction first.
        # A constant target shape keeps the exported head independent of the input's shape.
        state = last.transpose(0, 1).reshape(-1, self.state_dims)
        return self.head(self.head_norm(state))


class MotionAutoencoder(nn.Module):
    """The denoising autoencoder of Aud2Repr2Pose (SPEC.md §4): one tanh bottleneck layer and a
    tanh output, trained on motion with Gaussian input noise of `noise` × each dimension's
    standard deviation and dropout on the layer inputs. MotionD is `decode`."""

    def __init__(self, dims: int, bottleneck: int, *, noise_std: torch.Tensor | None = None,
                 noise: float = 0.05, dropout: float = 0.1) -> None:
        super().__init__()
        self.encoder = nn.Linear(dims, bottleneck)
        self.decoder = nn.Linear(bottleneck, dims)
        self.drop = nn.Dropout(dropout)
        std = torch.ones(dims) if noise_std is None else noise_std.float()
        self.register_buffer("noise_scale", noise * std)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.encoder(self.drop(x)))

    def decode(self, code: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.decoder(self.drop(code)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training:
            x = x + torch.randn_like(x) * self.noise_scale
        return self.decode(self.encode(x))


class MotionDecoder(nn.Module):
    """MotionD alone, for export: code → normalised motion."""

    def __init__(self, autoencoder: MotionAutoencoder) -> None:
        super().__init__()
        self.autoencoder = autoencoder

    def forward(self, code: torch.Tensor) -> torch.Tensor:
        return self.autoencoder.decode(code)
