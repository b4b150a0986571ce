"""One training loop for every network: mini-batch Adam on MSE, a seed, early stopping on the
dev split (the best weights are kept), and a checkpoint after every epoch that a later run with
the same checkpoint path resumes from."""

from __future__ import annotations

import random
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn


@dataclass(frozen=True)
class FitConfig:
    """Optimisation settings (SPEC.md §4 gives the paper's per system)."""

    epochs: int = 20
    batch: int = 128
    lr: float = 1e-3
    #: Epochs without a better dev loss before stopping (0: never stop early).
    patience: int = 10
    seed: int = 0
    device: str = "cpu"
    checkpoint: Path | None = None


@dataclass
class FitResult:
    """Mean training and dev loss per epoch, and the epoch whose weights were kept."""

    train_loss: list[float] = field(default_factory=list)
    dev_loss: list[float] = field(default_factory=list)
    best_epoch: int = -1


def seed_everything(seed: int) -> None:
    """Python, NumPy and torch generators."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def fit(
    model: nn.Module,
    train: tuple[np.ndarray, np.ndarray],
    dev: tuple[np.ndarray, np.ndarray] | None,
    config: FitConfig,
    *,
    loss_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
    log: Callable[[str], None] | None = None,
) -> FitResult:
    """Trains `model` to map `train[0]` to `train[1]` (NumPy arrays, first axis = examples)."""
    log = log or (lambda s: print(s, file=sys.stderr))
    loss_fn = loss_fn or nn.functional.mse_loss
    seed_everything(config.seed)
    device = _device(config.device)
    model.to(device)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    x = torch.from_numpy(np.ascontiguousarray(train[0], dtype=np.float32))
    y = torch.from_numpy(np.ascontiguousarray(train[1], dtype=np.float32))
    result = FitResult()
    best_state: dict[str, torch.Tensor] | None = None
    best = float("inf")
    start = 0
    if config.checkpoint is not None and config.checkpoint.exists():
        saved = torch.load(config.checkpoint, map_location=device, weights_only=False)
        model.load_state_dict(saved["model"])
        opt.load_state_dict(saved["optimizer"])
        result = saved["result"]
        best, best_state, start = saved["best"], saved["best_state"], saved["epoch"] + 1
        torch.set_rng_state(saved["rng"])
        log(f"resumed from {config.checkpoint} after epoch {saved['epoch'] + 1}")
    generator = torch.Generator().manual_seed(config.seed)
    for _ in range(start):
        torch.randperm(len(x), generator=generator)  # the same batches as an unbroken run
    for epoch in range(start, config.epochs):
        model.train()
        order = torch.randperm(len(x), generator=generator)
        total = 0.0
        for i in range(0, len(x), config.batch):
            idx = order[i : i + config.batch]
            if len(idx) < 2:
                continue  # BatchNorm needs two examples
            xb, yb = x[idx].to(device), y[idx].to(device)
            opt.zero_grad()
            loss = loss_fn(model(xb), yb)
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        result.train_loss.append(total / len(x))
        if dev is not None:
            current = evaluate(model, dev, device, loss_fn)
        else:
            current = result.train_loss[-1]
        result.dev_loss.append(current)
        if current < best:
            best, result.best_epoch = current, epoch
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        log(f"epoch {epoch + 1}/{config.epochs}: train {result.train_loss[-1]:.5f}, "
            f"dev {current:.5f}{' *' if result.best_epoch == epoch else ''}")
        if config.checkpoint is not None:
            config.checkpoint.parent.mkdir(parents=True, exist_ok=True)
            tmp = config.checkpoint.with_suffix(".tmp")
            torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(),
                        "result": result, "best": best, "best_state": best_state,
                        "epoch": epoch, "rng": torch.get_rng_state()}, tmp)
            tmp.replace(config.checkpoint)
        if config.patience and epoch - result.best_epoch >= config.patience:
            log(f"no better dev loss for {config.patience} epochs: stopping")
            break
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return result


def evaluate(
    model: nn.Module,
    data: tuple[np.ndarray, np.ndarray],
    device: torch.device,
    loss_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    batch: int = 1024,
) -> float:
    """Mean loss of `model` (in eval mode) on `data`."""
    model.eval()
    x, y = data
    total = 0.0
    with torch.no_grad():
        for i in range(0, len(x), batch):
            xb = torch.from_numpy(np.ascontiguousarray(x[i : i + batch], dtype=np.float32))
            yb = torch.from_numpy(np.ascontiguousarray(y[i : i + batch], dtype=np.float32))
            total += float(loss_fn(model(xb.to(device)), yb.to(device))) * len(xb)
    return total / max(len(x), 1)
