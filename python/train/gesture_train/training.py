"""One training loop for every network: mini-batch Adam on MSE, a seed, early stopping on the
dev split (the best weights are kept), and a checkpoint after every epoch that a later run with
the same checkpoint path resumes from.

A checkpoint holds the run's settings beside the weights (as nanoGPT's do): `FitConfig`'s and
whatever the caller passes as `run` (the system's network sizes, the features, the data). It is
read with `torch.load(weights_only=True)`, so it holds only tensors and plain values. A run
resumes only from a checkpoint of the same settings, other than those in `RESUMABLE_CHANGES`;
any other checkpoint raises `ResumeError` naming the file and the settings that differ.

Under `torchrun` (PyTorch DDP; see [`init_distributed`]) every process takes its share of each
batch, gradients are averaged across processes, and only the first process logs and writes
checkpoints; BatchNorm statistics are those of each process's share."""

from __future__ import annotations

import os
import pickle
import random
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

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


#: Settings a resumed run may change: how long to train, on which device, and how it is shown.
#: Any other difference from the checkpoint's settings (network sizes, system, seed, features,
#: data, batch, learning rate) refuses the checkpoint.
RESUMABLE_CHANGES = frozenset({"epochs", "dae_epochs", "patience", "device", "checkpoint",
                               "progress"})


class ResumeError(ValueError):
    """A checkpoint this run will not resume from: written with other settings, or in an older
    format without them. The message names the file, the differing settings and what to do."""


@dataclass
class FitResult:
    """Mean training and dev loss per epoch, and the epoch whose weights were kept."""

    train_loss: list[float] = field(default_factory=list)
    dev_loss: list[float] = field(default_factory=list)
    best_epoch: int = -1


def plain(value: object) -> Any:
    """`value` as `torch.load(weights_only=True)` reads it back: dataclasses and mappings as
    dicts with string keys, tuples as lists, paths as strings, NumPy arrays and scalars as Python
    lists and numbers; tensors, numbers, strings and None as they are. Raises TypeError for
    anything else."""
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray | np.generic):  # before float: np.float64 is a float
        return plain(value.tolist())
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, bool | int | float | str | torch.Tensor):
        return value
    raise TypeError(f"a {type(value).__name__} cannot go into a checkpoint: {value!r}")


def run_settings(config: FitConfig, run: Mapping[str, object] | None = None) -> dict[str, Any]:
    """What a checkpoint records as its run's settings: `config`'s fields and `run`'s, as plain
    values (see `plain`). Raises ValueError when `run` repeats a field of `FitConfig`."""
    settings: dict[str, Any] = plain(config)
    extra: dict[str, Any] = plain(run or {})
    clash = settings.keys() & extra.keys()
    if clash:
        raise ValueError(f"run settings repeat FitConfig's {', '.join(sorted(clash))}")
    return {**settings, **extra}


def _flatten(settings: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested settings as one level with dotted keys (`features.n_mfcc`)."""
    flat: dict[str, Any] = {}
    for key, value in settings.items():
        if isinstance(value, Mapping) and value:
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


_ABSENT = object()


def _show(value: object) -> str:
    text = "unset" if value is _ABSENT else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def settings_differences(saved: Mapping[str, Any], current: Mapping[str, Any]) -> list[str]:
    """The settings (dotted keys for nested ones) whose values differ between a checkpoint's
    `saved` settings and the `current` run's, other than `RESUMABLE_CHANGES`; each as
    `key (checkpoint VALUE, this run VALUE)`, sorted by key."""
    old, new = _flatten(saved), _flatten(current)
    out = []
    for key in sorted(old.keys() | new.keys()):
        if key.split(".")[0] in RESUMABLE_CHANGES:
            continue
        a, b = old.get(key, _ABSENT), new.get(key, _ABSENT)
        if a is _ABSENT or b is _ABSENT or a != b:
            out.append(f"{key} (checkpoint {_show(a)}, this run {_show(b)})")
    return out


def load_checkpoint(path: Path, settings: Mapping[str, Any],
                    map_location: torch.device | str = "cpu") -> dict[str, Any]:
    """The checkpoint at `path` (read with `weights_only=True`), when it was written by a run of
    the same `settings` (see `run_settings`) but for `RESUMABLE_CHANGES`; else ResumeError."""
    afresh = f"delete it (and the run's other checkpoints in {path.parent}) to start afresh"
    older = (f"{path}: an older checkpoint, without the settings of the run that wrote it, so "
             f"this run cannot check it is the same one; {afresh}, or resume with the version "
             f"of gesture_train that wrote it")
    try:
        saved = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:  # Python objects other than plain values: older format
        raise ResumeError(older) from e
    if not isinstance(saved, dict) or not isinstance(saved.get("config"), dict):
        raise ResumeError(older)
    differences = settings_differences(saved["config"], settings)
    if differences:
        raise ResumeError(f"{path}: written by a run with other settings: "
                          f"{'; '.join(differences)}. This run will not resume from it: "
                          f"{afresh}, or rerun with the checkpoint's settings")
    return saved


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
    run: Mapping[str, object] | None = None,
) -> FitResult:
    """Trains `model` to map `train[0]` to `train[1]` (NumPy arrays, first axis = examples).

    `run` holds the settings beyond `config` that make this run what it is (network sizes,
    features, data); checkpoints record them with `config`'s, and resuming from a checkpoint
    of other settings raises ResumeError."""
    settings = run_settings(config, run)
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
        saved = load_checkpoint(config.checkpoint, settings, map_location=device)
        model.load_state_dict(saved["model"])
        opt.load_state_dict(saved["optimizer"])
        r = saved["result"]
        result = FitResult(list(r["train_loss"]), list(r["dev_loss"]), int(r["best_epoch"]))
        best, best_state, start = saved["best"], saved["best_state"], saved["epoch"] + 1
        torch.set_rng_state(saved["rng"].cpu())  # map_location moved it; the generator's is CPU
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
                        "config": settings, "result": plain(result), "best": best,
                        "best_state": best_state, "epoch": epoch,
                        "rng": torch.get_rng_state()}, tmp)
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
