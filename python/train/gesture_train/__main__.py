"""`python -m gesture_train fit`: train one system on a folder of paired recordings and write a
bundle that `gesture-cli generate --model` runs.

    python -m gesture_train fit --data ../shared/data/paired/zeggs --system aud2repr2pose \\
        --out bundles/zeggs-a2r2p --epochs 120 --seed 1

Features and positions come from the `gesture` package (the code of `gesture-cli features` /
`gesture-cli motion`). One recording is split in time (the last `--test-seconds` held
out, `--dev-seconds` before them for early stopping, a window's gap between); several are split
by file. `--config FILE.json` sets any of the sizes and optimiser settings; flags override it.
Interrupted runs resume from `--checkpoint-dir` when rerun with the same settings (more epochs,
another patience or device are fine); checkpoints of other settings are refused (exit code 2).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import torch

from gesture_train.dataset import (
    DatasetError,
    check_skeletons,
    feature_setup,
    find_pairs,
    load_take,
    split_files,
    split_take,
)
from gesture_train.experiment import ExperimentConfig, run_experiment
from gesture_train.systems import SYSTEMS, Frames, SystemConfig, train_system
from gesture_train.training import ResumeError, distributed, init_distributed, is_main_process


def _config(args: argparse.Namespace) -> SystemConfig:
    settings: dict = json.loads(args.config.read_text()) if args.config else {}
    if args.gru is not None:
        settings["gru"] = args.gru
    overrides: dict = {flag: getattr(args, flag) for flag in ("epochs", "seed", "device")
                       if getattr(args, flag) is not None}
    if args.checkpoint_dir is not None:
        overrides["checkpoint"] = args.checkpoint_dir / "checkpoint.pt"
    try:
        return SystemConfig.from_settings(args.system, settings, **overrides)
    except ValueError as e:
        raise SystemExit(f"{args.config}: {e}") from None


def fit_command(args: argparse.Namespace) -> int:
    config = _config(args)
    if init_distributed(config.fit.device):
        try:
            return _fit(args, config)
        finally:
            torch.distributed.destroy_process_group()
    return _fit(args, config)


def _fit(args: argparse.Namespace, config: SystemConfig) -> int:
    main = is_main_process()
    features, padding = feature_setup(args.preset, args.features_config)
    if main and torch.distributed.is_initialized():
        print(f"torchrun: {torch.distributed.get_world_size()} processes "
              f"({torch.distributed.get_backend()})", file=sys.stderr)
    pairs = find_pairs(args.data, args.pairs)
    cache = args.cache or (args.out.parent / f".{args.out.name}-cache")
    if distributed() and not main:
        torch.distributed.barrier()  # the first process fills the cache, then the others read it
    takes = [load_take(p, features, cache, velocities=not args.no_velocities,
                       hip_center=args.hip_center) for p in pairs]
    if distributed() and main:
        torch.distributed.barrier()
    check_skeletons(takes, pairs)
    fps = float(features["fps"])
    if len(takes) == 1:
        take = takes[0]
        spans = split_take(len(take.features), test=round(args.test_seconds * fps),
                           dev=round(args.dev_seconds * fps), context=config.context)
        train, dev = Frames([(take, *spans.train)]), Frames([(take, *spans.dev)])
        if main:
            print(f"{take.name}: train frames {spans.train}, dev {spans.dev}, "
                  f"test {spans.test}", file=sys.stderr)
    else:
        n = len(pairs)
        tr, dv, _ = split_files(pairs, dev=max(1, n // 10), test=max(1, n // 10))
        by_name = {t.name: t for t in takes}
        train = Frames([(by_name[p.name], 0, len(by_name[p.name].features)) for p in tr])
        dev = Frames([(by_name[p.name], 0, len(by_name[p.name].features)) for p in dv])
    trained = train_system(config, train, dev, features=features, padding=padding, out=args.out)
    if main:
        for name, r in trained.results.items():
            print(f"{name}: best dev loss {min(r.dev_loss):.5f} at epoch {r.best_epoch + 1}",
                  file=sys.stderr)
        print(args.out)
    return 0


def experiment_command(args: argparse.Namespace, argv: list[str] | None) -> int:
    settings: dict = json.loads(args.config.read_text()) if args.config else {}
    if args.epochs is not None:
        settings["epochs"] = args.epochs
    words = sys.argv[1:] if argv is None else argv
    config = ExperimentConfig(
        data=args.data, out=args.out, work=args.work, systems=args.systems, seeds=args.seeds,
        preset=args.preset, test_seconds=args.test_seconds, dev_seconds=args.dev_seconds,
        settings=settings, command=shlex.join(["python", "-m", "gesture_train", *words]))
    run_experiment(config)
    print(args.out / "results.md")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gesture_train")
    sub = parser.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fit", help="train a system and write its bundle")
    f.add_argument("--data", type=Path, required=True, help="folder of audio + BVH pairs")
    f.add_argument("--pairs", type=Path, help="CSV listing audio,motion pairs under --data")
    f.add_argument("--system", choices=SYSTEMS, required=True)
    f.add_argument("--out", type=Path, required=True, help="bundle directory to write")
    f.add_argument("--preset", help="feature preset (default mfcc)")
    f.add_argument("--features-config", type=Path, help="FeatureConfig JSON instead of a preset")
    f.add_argument("--config", type=Path, help="JSON of SystemConfig/FitConfig settings")
    f.add_argument("--epochs", type=int)
    f.add_argument("--seed", type=int)
    f.add_argument("--device", help="auto (default: the GPU when present), cpu, cuda, cuda:N")
    f.add_argument("--gru", choices=("paper", "released"),
                   help="paper: bidirectional GRU (default); released: the authors' released "
                        "code's one-direction hard-sigmoid GRU")
    f.add_argument("--test-seconds", type=float, default=14.0)
    f.add_argument("--dev-seconds", type=float, default=6.0)
    f.add_argument("--no-velocities", action="store_true",
                   help="positions only (the paper's English setting)")
    f.add_argument("--hip-center", action="store_true", help="train on hip-centred motion")
    f.add_argument("--cache", type=Path, help="where features and positions are cached")
    f.add_argument("--checkpoint-dir", type=Path, help="checkpoints; a rerun resumes from them")
    e = sub.add_parser("experiment", help="the paper's evaluation: 3 systems x seeds on a take")
    e.add_argument("--data", type=Path, required=True, help="folder with one audio + BVH pair")
    e.add_argument("--out", type=Path, required=True, help="results.md, results.json, plot")
    e.add_argument("--work", type=Path, help="bundles, cache, predictions (default OUT/.work)")
    e.add_argument("--systems", nargs="+", choices=SYSTEMS, default=list(SYSTEMS))
    e.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    e.add_argument("--preset", default="mfcc")
    e.add_argument("--config", type=Path, help="JSON of SystemConfig/FitConfig settings")
    e.add_argument("--epochs", type=int)
    e.add_argument("--test-seconds", type=float, default=14.0)
    e.add_argument("--dev-seconds", type=float, default=6.0)
    args = parser.parse_args(argv)
    try:
        if args.command == "experiment":
            return experiment_command(args, argv)
        return fit_command(args)
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except ResumeError as e:  # a setup error: the checkpoint directory is another run's
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
