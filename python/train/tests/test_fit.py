"""A short training of every system on the real ZEGGS take (train on the start, test on the last
14 s with a window's gap), exported as a bundle and run through `gesture-cli generate`: the loss
goes down, the outputs are finite and have the take's frame count, and gesture-cli reproduces
PyTorch's predictions within 1e-4 (cm)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

from gesture_train.dataset import find_pairs, load_take, split_take
from gesture_train.systems import Frames, SystemConfig, train_system
from gesture_train.training import FitConfig

REPO = Path(__file__).resolve().parents[3]
C = 30


def cli_path() -> Path:
    return Path(os.environ.get("GESTURE_CLI", REPO / "target" / "debug" / "gesture-cli"))


def cli(*args: str | Path) -> str:
    proc = subprocess.run([str(cli_path()), *map(str, args)], capture_output=True, text=True,
                          timeout=600, check=False)
    if proc.returncode != 0:
        pytest.fail(f"gesture-cli {' '.join(map(str, args))} failed:\n{proc.stderr}")
    return proc.stdout


@pytest.fixture(scope="module")
def zeggs(tmp_path_factory: pytest.TempPathFactory, data_dir: Path):  # type: ignore[no-untyped-def]
    torch.set_num_threads(2)
    config = json.loads(cli("features", "--preset", "mfcc", "--print-config"))
    padding = json.loads(cli("features", "--preset", "mfcc", "--print-padding"))
    pair = find_pairs(data_dir / "paired" / "zeggs")[0]
    take = load_take(pair, config, tmp_path_factory.mktemp("cache"), velocities=True)
    spans = split_take(len(take.features), test=280, dev=120, context=C)
    return pair, take, spans, config, padding


@pytest.mark.parametrize(("system", "gru"), [
    ("aud2pose", "paper"), ("aud2motion", "paper"), ("aud2repr2pose", "paper"),
    ("aud2pose", "released"), ("aud2motion", "released"),
])
def test_short_training_exports_a_working_bundle(system: str, gru: str, zeggs,  # type: ignore[no-untyped-def]
                                                 tmp_path: Path) -> None:
    pair, take, spans, config, padding = zeggs
    sc = SystemConfig(system=system, context=C, width=32, hidden=32, code_size=16,
                      fit=FitConfig(epochs=4, batch=64, patience=0, seed=1), dae_epochs=4,
                      gru=gru)
    out = tmp_path / system
    trained = train_system(sc, Frames([(take, *spans.train)]), Frames([(take, *spans.dev)]),
                           features=config, padding=padding, out=out, log=lambda s: None)
    for name, r in trained.results.items():
        print(f"{system} {name}: train loss {r.train_loss[0]:.4f} → {r.train_loss[-1]:.4f}, "
              f"dev {r.dev_loss[0]:.4f} → {min(r.dev_loss):.4f}")
        assert r.train_loss[-1] < r.train_loss[0], (name, r.train_loss)
        assert all(np.isfinite(r.train_loss)) and all(np.isfinite(r.dev_loss))

    # The bundle runs on the recording itself.
    raw = tmp_path / "raw.npy"
    cli("generate", pair.audio, "--model", out, "--raw", "-o", raw, "--format", "npy", "--force")
    got = np.load(raw)
    assert got.shape == (1377, 3 * 75), got.shape
    assert np.isfinite(got).all()
    # PyTorch's prediction from the same features, de-normalised as the bundle says.
    manifest = json.loads((out / "bundle.json").read_text())
    norm_in, norm_out = manifest["input_norm"], manifest["output_norm"]
    feats = (take.features - np.array(norm_in["mean"])) / np.array(norm_in["scale"])
    with torch.no_grad():
        x = torch.from_numpy(feats.astype(np.float32))
        if system == "aud2motion":
            y = trained.speech(x[None])[0]
        else:
            pad = (np.array(padding) - np.array(norm_in["mean"])) / np.array(norm_in["scale"])
            p = torch.cat([torch.tensor(pad, dtype=torch.float32).expand(C, -1), x,
                           torch.tensor(pad, dtype=torch.float32).expand(C, -1)])
            y = trained.speech(torch.stack([p[i : i + 2 * C + 1] for i in range(len(x))]))
            if trained.decoder is not None:
                y = trained.decoder(y)
    ref = y.numpy() * np.array(norm_out["scale"]) + np.array(norm_out["mean"])
    diff = float(np.abs(got - ref[:, : got.shape[1]]).max())
    print(f"{system} ({gru} GRU): max |gesture-cli − PyTorch| {diff:.2e} cm")
    assert diff <= 1e-4

    bvh = tmp_path / "out.bvh"
    cli("generate", pair.audio, "--model", out, "-o", bvh, "--force")
    assert "Frames: 1377" in bvh.read_text()
