"""One training loop for every network: mini-batch Adam on MSE, a seed, early stopping on the
dev split (the best weights are kept), and a checkpoint after every epoch that a later run with
the same checkpoint path resumes from.

Under `torchrun` (PyTorch DDP; see [`init_distributed`]) every process takes its share of each
batch, gradients are averaged across processes, and only the first process logs and writes
checkpoints; BatchNorm statistics are those of each process's share."""

from __future__ import annotations

import os
import random
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm


@dataclass(frozen=True)
class FitConfig:
    """Optimisation settings (SPEC.md §4 gives the paper's per system)."""

    epochs: int = 20
    batch: int = 128
    lr: float = 1e-3
    #: Epochs without a better dev loss before stopping (0: never stop early).
    patience: int = 10
    seed: int = 0
    #: "auto": the GPU when one is present, else the CPU; or "cpu", "cuda", "cuda:N".
    device: str = "auto"
    checkpoint: Path | None = None
    #: A progress bar over epochs (shown only when stderr is a terminal).
    progress: bool = True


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
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and distributed():
        return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
    return torch.device(name)


def distributed() -> bool:
    """Whether this process is one of several (torchrun) with the process group set up."""
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def is_main_process() -> bool:
    """True for the process that logs and writes files (rank 0, or the only one)."""
    return not distributed() or dist.get_rank() == 0


def init_distributed(device: str) -> bool:
    """Joins the process group when started by `torchrun` (WORLD_SIZE > 1 in the environment):
    NCCL for CUDA devices, Gloo for the CPU. Returns whether it did."""
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1 or not dist.is_available():
        return False
    cuda = device.startswith("cuda") or (device == "auto" and torch.cuda.is_available())
    if cuda:
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    dist.init_process_group("nccl" if cuda else "gloo")
    return True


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
    main = is_main_process()
    bar = tqdm(total=config.epochs, unit="epoch", file=sys.stderr, leave=False,
               disable=not (main and config.progress and sys.stderr.isatty()))
    if log is None:
        log = bar.write if not bar.disable else (lambda s: print(s, file=sys.stderr))
    if not main:
        log = lambda s: None  # noqa: E731
    loss_fn = loss_fn or nn.functional.mse_loss
    seed_everything(config.seed)
    device = _device(config.device)
    model.to(device)
    world, rank = (dist.get_world_size(), dist.get_rank()) if distributed() else (1, 0)
    forward: nn.Module = model
    if world > 1:
        forward = DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None)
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
    bar.update(start)
    for epoch in range(start, config.epochs):
        model.train()
        # Every process draws the same order and takes every world-th example of each batch.
        order = torch.randperm(len(x), generator=generator)
        sums = torch.zeros(2, dtype=torch.float64)  # loss × examples, examples
        for i in range(0, len(x), config.batch):
            batch = order[i : i + config.batch]
            if len(batch) // world < 2:
                continue  # BatchNorm needs two examples (in every process)
            idx = batch[rank::world]
            xb, yb = x[idx].to(device), y[idx].to(device)
            opt.zero_grad()
            loss = loss_fn(forward(xb), yb)
            loss.backward()
            opt.step()
            sums += torch.tensor([loss.item() * len(idx), len(idx)], dtype=torch.float64)
        if world > 1:
            dist.all_reduce(sums)
        result.train_loss.append(float(sums[0] / max(float(sums[1]), 1.0)))
        if world > 1:
            # Each process's last batch moved its own BatchNorm statistics: take the first's.
            for buf in model.buffers():
                dist.broadcast(buf, 0)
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
        bar.set_postfix(train=f"{result.train_loss[-1]:.4f}", dev=f"{current:.4f}")
        bar.update(1)
        if config.checkpoint is not None and main:
            config.checkpoint.parent.mkdir(parents=True, exist_ok=True)
            tmp = config.checkpoint.with_suffix(".tmp")
            torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(),
                        "result": result, "best": best, "best_state": best_state,
                        "epoch": epoch, "rng": torch.get_rng_state()}, tmp)
            tmp.replace(config.checkpoint)
        if config.patience and epoch - result.best_epoch >= config.patience:
            log(f"no better dev loss for {config.patience} epochs: stopping")
            break
    bar.close()
    if best_state is not None:
        model.load_state_dict(best_state)
    # Back on the CPU, where export and the callers' NumPy inputs are.
    model.to("cpu")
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
