"""The three systems trained end to end and written as bundles `gesture-cli generate` runs:

- Aud2Pose: speech windows → pose (and velocity), z-scored.
- Aud2Motion: chunks of 100 frames through a forward GRU, one pose per step.
- Aud2Repr2Pose: a denoising autoencoder on the motion (scaled into tanh's range), then SpeechE
  from speech windows to the autoencoder's codes; MotionD decodes at run time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gesture_train.dataset import Normalisation, Take, context_windows
from gesture_train.models import MotionAutoencoder, MotionDecoder, SpeechNetConfig, SpeechNetwork
from gesture_train.torch_export import export_motion_decoder, export_speech_network, speech_bundle
from gesture_train.training import FitConfig, FitResult, fit, is_main_process

SYSTEMS = ("aud2pose", "aud2motion", "aud2repr2pose")
#: Aud2Motion's training sequences (SPEC.md §4).
CHUNK = 100


@dataclass(frozen=True)
class SystemConfig:
    """What to train; the network sizes default to the paper's."""

    system: str
    context: int = 30
    width: int = 256
    hidden: int = 256
    code_size: int = 118
    fit: FitConfig = FitConfig()
    #: Epochs of the autoencoder (Aud2Repr2Pose); the paper used 20.
    dae_epochs: int = 20
    #: "paper" (bidirectional `nn.GRU` for the window systems) or "released" (the authors'
    #: released code: one direction, hard-sigmoid gates, reset before the recurrent product).
    gru: str = "paper"

    @classmethod
    def from_settings(cls, system: str, settings: dict, **fit_overrides: object) -> SystemConfig:
        """A configuration from one flat dict of settings (a `--config` JSON file): the keys of
        `FitConfig` go to `fit` (then `fit_overrides` replace theirs), the others to the system.
        Unknown keys raise ValueError naming them."""
        fit_keys = {f.name for f in fields(FitConfig)}
        sys_keys = {f.name for f in fields(cls)} - {"system", "fit"}
        unknown = set(settings) - fit_keys - sys_keys
        if unknown:
            raise ValueError(f"unknown settings {', '.join(sorted(unknown))}")
        fit = FitConfig(**{k: v for k, v in settings.items() if k in fit_keys})
        fit = replace(fit, **fit_overrides)
        return cls(system=system, fit=fit, **{k: v for k, v in settings.items() if k in sys_keys})


@dataclass
class Trained:
    """What `train_system` made: each network's losses and the networks (in eval mode)."""

    results: dict[str, FitResult]
    speech: SpeechNetwork
    decoder: MotionDecoder | None


@dataclass
class Frames:
    """The target frames of one split: `(take, start, stop)` spans."""

    spans: list[tuple[Take, int, int]]


def _windows(frames: Frames, norm_in: Normalisation, padding: list[float], c: int) -> np.ndarray:
    parts = []
    for take, a, b in frames.spans:
        feats = norm_in.apply(take.features)
        pad = norm_in.apply(np.asarray(padding, dtype=np.float32)[None])[0]
        parts.append(context_windows(feats, pad.tolist(), c)[a:b])
    return np.concatenate(parts)


def _targets(frames: Frames, norm_out: Normalisation) -> np.ndarray:
    return np.concatenate([norm_out.apply(t.motion[a:b]) for t, a, b in frames.spans])


def _chunks(frames: Frames, norm_in: Normalisation, norm_out: Normalisation
            ) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = [], []
    for take, a, b in frames.spans:
        f, m = norm_in.apply(take.features[a:b]), norm_out.apply(take.motion[a:b])
        for s in range(0, len(f) - CHUNK + 1, CHUNK // 2):
            xs.append(f[s : s + CHUNK])
            ys.append(m[s : s + CHUNK])
    if not xs:
        raise ValueError(f"Aud2Motion needs spans of at least {CHUNK} frames")
    return np.stack(xs), np.stack(ys)


def train_system(
    config: SystemConfig,
    train: Frames,
    dev: Frames | None,
    *,
    features: dict[str, Any],
    padding: list[float],
    out: Path,
    log: Callable[[str], None] | None = None,
) -> Trained:
    """Trains `config.system` on the `train` frames (early stopping on `dev`) and writes the
    bundle directory `out`."""
    if config.system not in SYSTEMS:
        raise ValueError(f"unknown system {config.system}; one of {', '.join(SYSTEMS)}")
    first = train.spans[0][0]
    c = config.context
    all_feats = np.concatenate([t.features[a:b] for t, a, b in train.spans])
    all_motion = np.concatenate([t.motion[a:b] for t, a, b in train.spans])
    norm_in = Normalisation.fit(all_feats)
    peak = config.system == "aud2repr2pose"
    norm_out = Normalisation.fit_peak(all_motion) if peak else Normalisation.fit(all_motion)
    dims_in, dims_out = all_feats.shape[1], all_motion.shape[1]
    main = is_main_process()
    if main:
        out.mkdir(parents=True, exist_ok=True)
    results: dict[str, FitResult] = {}

    def checkpoint(name: str) -> FitConfig:
        ck = config.fit.checkpoint
        return replace(config.fit, checkpoint=None if ck is None else ck.parent / f"{name}.pt")

    # What each network's checkpoint records beside FitConfig's settings; a rerun whose
    # settings differ is refused rather than resumed (training.RESUMABLE_CHANGES may differ).
    system_settings = {f.name: getattr(config, f.name) for f in fields(config) if f.name != "fit"}

    def run(name: str) -> dict[str, object]:
        return {**system_settings, "network": name, "features": features, "padding": padding,
                "inputs": dims_in, "outputs": dims_out, "velocities": first.velocities,
                "train": [[t.name, a, b] for t, a, b in train.spans],
                "dev": None if dev is None else [[t.name, a, b] for t, a, b in dev.spans]}

    decoder: tuple[str, int] | None = None
    motion_decoder: MotionDecoder | None = None
    if config.system == "aud2motion":
        net = SpeechNetwork(SpeechNetConfig(dims_in, dims_out, width=config.width,
                                            hidden=config.hidden, bidirectional=False,
                                            gru=config.gru),
                            per_step=True)
        x, y = _chunks(train, norm_in, norm_out)
        dev_xy = _chunks(dev, norm_in, norm_out) if dev is not None else None
        results["speech"] = fit(net, (x, y), dev_xy, checkpoint("speech"), log=log,
                                run=run("speech"))
        if main:
            export_speech_network(net, out / "speech.onnx", window=None, dynamo=False)
    else:
        x = _windows(train, norm_in, padding, c)
        dev_x = _windows(dev, norm_in, padding, c) if dev is not None else None
        y = _targets(train, norm_out)
        dev_y = _targets(dev, norm_out) if dev is not None else None
        if config.system == "aud2repr2pose":
            dae = MotionAutoencoder(dims_out, config.code_size,
                                    noise_std=torch.from_numpy(y.std(axis=0)))
            dae_fit = replace(checkpoint("dae"), epochs=config.dae_epochs)
            results["dae"] = fit(dae, (y, y), (dev_y, dev_y) if dev_y is not None else None,
                                 dae_fit, log=log, run=run("dae"))
            with torch.no_grad():
                y = dae.encode(torch.from_numpy(y)).numpy()
                if dev_y is not None:
                    dev_y = dae.encode(torch.from_numpy(dev_y)).numpy()
            motion_decoder = MotionDecoder(dae).eval()
            if main:
                export_motion_decoder(motion_decoder, config.code_size,
                                      out / "motion_decoder.onnx")
            decoder = ("motion_decoder.onnx", config.code_size)
        net = SpeechNetwork(SpeechNetConfig(dims_in, y.shape[1], width=config.width,
                                            hidden=config.hidden, gru=config.gru,
                                            bidirectional=config.gru == "paper"))
        dev_xy = (dev_x, dev_y) if dev_x is not None and dev_y is not None else None
        results["speech"] = fit(net, (x, y), dev_xy, checkpoint("speech"), log=log,
                                run=run("speech"))
        if main:
            export_speech_network(net, out / "speech.onnx", window=2 * c + 1, dynamo=False)

    if not main:  # under torchrun only the first process writes the bundle
        return Trained(results, net, motion_decoder)
    speech_bundle(out, system=config.system, features=features, padding=padding, context=c,
                  output_dims=dims_out, joints=first.joints,
                  output_mean=norm_out.mean.tolist(), output_scale=norm_out.scale.tolist(),
                  fps=first.fps, velocities=first.velocities,
                  input_norm=norm_in.to_json(), decoder=decoder,
                  name=f"{config.system}-{first.name}",
                  provenance={"source": "gesture_train", "system": config.system,
                              "takes": sorted({t.name for t, _, _ in train.spans}),
                              "seed": config.fit.seed,
                              "best_epochs": {k: r.best_epoch for k, r in results.items()}})
    return Trained(results, net, motion_decoder)
