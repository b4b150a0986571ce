"""Paired speech + motion recordings → aligned features, joint positions and context windows.

Features and positions are computed by the `gesture` package (`gesture.features`,
`gesture.load_motion`): the code `gesture-cli features` / `gesture-cli motion` and the runtime
run, in this process, so training and inference cannot disagree; results are cached as `.npy`
beside a JSON record of how they were made. Alignment follows SPEC.md §3.4: both cut to the
common length from the start, windows of `2C + 1` frames padded with the features of silence.
"""

from __future__ import annotations

import csv
import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import gesture
import numpy as np

AUDIO_SUFFIXES = (".wav", ".flac", ".mp3", ".ogg")
#: A take whose motion ends more than this many seconds before its audio is refused.
MAX_MOTION_SHORTFALL_S = 1.0
MOTION_SUFFIXES = (".bvh",)


class DatasetError(ValueError):
    """A dataset problem, naming the file or folder concerned."""


@dataclass(frozen=True)
class Pair:
    """One recording: speech and its motion capture."""

    name: str
    audio: Path
    motion: Path


def find_pairs(root: Path, listing: Path | None = None) -> list[Pair]:
    """The recordings under `root`: audio and BVH files with the same base name anywhere below
    it (the Trinity/GENEA, ZEGGS and BEAT layouts), or the rows of `listing`, a CSV with columns
    `audio,motion` (and optionally `name`), paths relative to `root`. Sorted by name."""
    if listing is not None:
        pairs = []
        with listing.open(newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                if "audio" not in row or "motion" not in row:
                    raise DatasetError(f"{listing}: needs the columns audio and motion")
                audio, motion = root / row["audio"], root / row["motion"]
                for p in (audio, motion):
                    if not p.is_file():
                        raise DatasetError(f"{listing}: {p} does not exist")
                pairs.append(Pair(row.get("name") or audio.stem, audio, motion))
    else:
        audio_files: dict[str, Path] = {}
        motion_files: dict[str, Path] = {}
        for p in sorted(root.rglob("*")):
            suffix = p.suffix.lower()
            if suffix in AUDIO_SUFFIXES:
                audio_files.setdefault(p.stem, p)
            elif suffix in MOTION_SUFFIXES:
                motion_files.setdefault(p.stem, p)
        pairs = [Pair(n, audio_files[n], motion_files[n])
                 for n in sorted(audio_files.keys() & motion_files.keys())]
        lonely = sorted([*(audio_files[n] for n in audio_files.keys() - motion_files.keys()),
                         *(motion_files[n] for n in motion_files.keys() - audio_files.keys())])
        if pairs and lonely:
            listed = ", ".join(str(p) for p in lonely[:10])
            more = f" and {len(lonely) - 10} more" if len(lonely) > 10 else ""
            raise DatasetError(f"{root}: {len(lonely)} file(s) without a partner of the same "
                               f"base name (audio needs its BVH and BVH its audio): "
                               f"{listed}{more}")
    names = [p.name for p in pairs]
    if len(set(names)) != len(names):
        raise DatasetError(f"{listing or root}: two recordings share a name")
    if not pairs:
        raise DatasetError(f"{listing or root}: no audio with a BVH of the same base name")
    return sorted(pairs, key=lambda p: p.name)


@dataclass
class Take:
    """One recording's aligned frames: `features` `[T, D]` and `motion` `[T, K]` (cm), float32."""

    name: str
    features: np.ndarray
    motion: np.ndarray
    #: The skeleton of the motion's joints, as a bundle's `motion.joints` lists them.
    joints: list[dict]
    #: Whether `motion` holds velocities after the positions.
    velocities: bool
    fps: float


def load_take(
    pair: Pair,
    feature_config: dict,
    cache: Path,
    *,
    velocities: bool = False,
    hip_center: bool = False,
    joints: Sequence[str] | None = None,
) -> Take:
    """Features and positions of `pair` at the configuration's frame rate, cut to their common
    length, computed by the `gesture` package once and then read from `cache`."""
    fps = float(feature_config["fps"])
    # Every choice spelt out (not left to the package's defaults), so the cache key below
    # changes when one does. The key keeps the names of gesture-cli's flags.
    motion_args = ["--fps", repr(fps), "--resample", "rotations"]
    if velocities:
        motion_args.append("--velocities")
    if hip_center:
        motion_args.append("--hip-center")
    if joints:
        motion_args += ["--joints", ",".join(joints)]
    # Size and modification time in the key: a recording replaced under the same name is redone.
    stamp = [(p.stat().st_size, p.stat().st_mtime_ns) for p in (pair.audio, pair.motion)]
    recipe = {"features": feature_config, "motion": motion_args,
              "audio": str(pair.audio.resolve()), "bvh": str(pair.motion.resolve()),
              "files": stamp}
    key = hashlib.sha256(json.dumps(recipe, sort_keys=True).encode()).hexdigest()[:16]
    cache.mkdir(parents=True, exist_ok=True)
    feats_path = cache / f"{pair.name}.{key}.features.npy"
    motion_path = cache / f"{pair.name}.{key}.motion.npy"
    if not (feats_path.exists() and motion_path.exists()):
        try:
            feats = gesture.features(pair.audio, config=feature_config)
            capture = gesture.load_motion(pair.motion, fps=fps, resample="rotations",
                                          velocities=velocities, hip_center=hip_center,
                                          joints=list(joints) if joints else None)
        except gesture.GestureError as e:
            raise DatasetError(str(e)) from e
        np.save(feats_path, feats)
        np.save(motion_path, capture.table())
        motion_path.with_suffix(".json").write_text(json.dumps(capture.sidecar(), indent=1))
        (cache / f"{pair.name}.{key}.recipe.json").write_text(json.dumps(recipe, indent=1))
    features = np.load(feats_path)
    motion = np.load(motion_path)
    sidecar = json.loads(motion_path.with_suffix(".json").read_text())
    t = min(len(features), len(motion))
    if t == 0:
        raise DatasetError(f"{pair.audio} / {pair.motion}: no common frames")
    if (len(features) - len(motion)) / fps > MAX_MOTION_SHORTFALL_S:
        raise DatasetError(
            f"{pair.motion} is {len(motion) / fps:.2f} s long but {pair.audio} is "
            f"{len(features) / fps:.2f} s: the motion is more than "
            f"{MAX_MOTION_SHORTFALL_S:g} s shorter than its speech (wrong pair, or a cut take?)")
    joints = [{"name": n, "parent": p, "offset": o}
              for n, p, o in zip(sidecar["joints"], sidecar["parents"], sidecar["offsets"],
                                 strict=True)]
    return Take(pair.name, features[:t].astype(np.float32), motion[:t].astype(np.float32),
                joints, velocities, fps)


def feature_setup(
    preset: str | None = None, config: Path | None = None
) -> tuple[dict, list[float]]:
    """The feature configuration of `preset` (or of the FeatureConfig JSON `config`) and the
    features of silence that pad windows at the edges, as the `gesture` package states them
    (what `gesture-cli features --print-config` / `--print-padding` print)."""
    try:
        if config is not None:
            cfg = gesture.feature_config(config=json.loads(config.read_text()))
        else:
            cfg = gesture.feature_config(preset or "mfcc")
        return cfg, gesture.silence_features(config=cfg)
    except (OSError, ValueError, gesture.GestureError) as e:
        raise DatasetError(f"{config or preset}: {e}") from e


def check_skeletons(takes: Sequence[Take], pairs: Sequence[Pair]) -> None:
    """All takes of one dataset must share a skeleton (joint names, parents, rest offsets within
    1e-4 of the first take's); otherwise their positions cannot be one network's output."""
    first = takes[0]
    for take, pair in zip(takes[1:], pairs[1:], strict=True):
        a = [(j["name"], j["parent"]) for j in first.joints]
        b = [(j["name"], j["parent"]) for j in take.joints]
        reason = None
        if a != b:
            only = sorted({n for n, _ in a} ^ {n for n, _ in b})[:6]
            reason = (f"{len(b)} joints vs {len(a)}" + (f"; not in both: {', '.join(only)}"
                                                         if only else "; different hierarchy"))
        else:
            off_a = np.array([j["offset"] for j in first.joints], dtype=np.float64)
            off_b = np.array([j["offset"] for j in take.joints], dtype=np.float64)
            worst = int(np.argmax(np.abs(off_a - off_b).max(axis=1)))
            if np.abs(off_a[worst] - off_b[worst]).max() > 1e-4:
                reason = f"rest offsets of {a[worst][0]} differ"
        if reason:
            raise DatasetError(f"{pair.motion} has another skeleton than {pairs[0].motion} "
                               f"({reason}): one dataset needs one skeleton")


def context_windows(features: np.ndarray, padding: Sequence[float], context: int) -> np.ndarray:
    """`[T, D]` → `[T, 2C+1, D]`: window i covers frames i−C … i+C, with the features of
    silence where that runs past either end (SPEC.md §3.4). A view: no copy of the windows."""
    pad = np.repeat(np.asarray(padding, dtype=np.float32)[None, :], context, axis=0)
    padded = np.concatenate([pad, features.astype(np.float32), pad])
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * context + 1, axis=0).transpose(
        0, 2, 1)


@dataclass
class Normalisation:
    """Per-dimension `(x − mean) / scale`; constant dimensions get scale 1."""

    mean: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray) -> Normalisation:
        flat = x.reshape(-1, x.shape[-1]).astype(np.float64)
        mean = flat.mean(axis=0)
        std = flat.std(axis=0)
        return cls(mean, np.where(std > 1e-8, std, 1.0))

    @classmethod
    def fit_peak(cls, x: np.ndarray) -> Normalisation:
        """Scaled by each dimension's largest deviation from its mean, so values lie in [−1, 1]
        (what a tanh output can reach; the authors' code normalised motion this way)."""
        flat = x.reshape(-1, x.shape[-1]).astype(np.float64)
        mean = flat.mean(axis=0)
        peak = np.abs(flat - mean).max(axis=0)
        return cls(mean, np.where(peak > 1e-8, peak, 1.0))

    def apply(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.mean) / self.scale).astype(np.float32)

    def invert(self, y: np.ndarray) -> np.ndarray:
        return (y * self.scale + self.mean).astype(np.float32)

    def to_json(self) -> dict[str, list[float]]:
        return {"mean": self.mean.tolist(), "scale": self.scale.tolist()}


@dataclass(frozen=True)
class Spans:
    """Target frames `[start, stop)` of each split of one take."""

    train: tuple[int, int]
    dev: tuple[int, int]
    test: tuple[int, int]


def split_take(frames: int, *, test: int, dev: int, context: int) -> Spans:
    """Contiguous spans of one long take: train first, then dev, then the last `test` frames,
    with a gap of one whole window (2C + 1 target frames left out) between neighbours, so no
    window of one split shares a frame with a window of another."""
    gap = 2 * context + 1
    train_stop = frames - test - gap - dev - gap
    if test <= 0 or dev < 0 or train_stop <= 0:
        raise DatasetError(
            f"{frames} frames cannot hold {test} test and {dev} dev frames with gaps of {gap}")
    dev_start = train_stop + gap
    test_start = frames - test
    return Spans((0, train_stop), (dev_start, dev_start + dev), (test_start, frames))


def split_files(pairs: Sequence[Pair], *, dev: int, test: int) -> tuple[list[Pair], ...]:
    """Whole recordings per split: the last `test` names for testing, the `dev` before them for
    early stopping, the rest for training (sorted order, so the split is reproducible)."""
    if dev + test >= len(pairs):
        raise DatasetError(f"{len(pairs)} recordings cannot give {dev} dev and {test} test")
    ordered = sorted(pairs, key=lambda p: p.name)
    n = len(ordered)
    return ordered[: n - dev - test], ordered[n - dev - test : n - test], ordered[n - test :]
