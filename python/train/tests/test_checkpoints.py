"""Checkpoints of `fit`: they store the run's settings beside the weights, read back with
`torch.load(weights_only=True)`; a rerun resumes from one of the same settings (as if never
interrupted) and refuses one of other settings, or an older one without settings, naming the file.
No gesture-cli needed: small synthetic data."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from gesture_train.dataset import Take
from gesture_train.systems import Frames, SystemConfig, train_system
from gesture_train.training import (
    FitConfig,
    FitResult,
    ResumeError,
    fit,
    run_settings,
    settings_differences,
)

FEATURES = {"preset": "mfcc", "n_mfcc": 26, "hop": 0.05}


def data(seed: int = 0) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Train and dev pairs of a noisy linear map, 4 → 2."""
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(4, 2))
    x = rng.normal(size=(120, 4)).astype(np.float32)
    y = (x @ w + 0.1 * rng.normal(size=(120, 2))).astype(np.float32)
    return (x[:96], y[:96]), (x[96:], y[96:])


def network(init_seed: int = 0, width: int = 8) -> nn.Module:
    torch.manual_seed(init_seed)
    return nn.Sequential(nn.Linear(4, width), nn.Tanh(), nn.Linear(width, 2))


def fit_config(checkpoint: Path | None, **changes: object) -> FitConfig:
    config = FitConfig(epochs=3, batch=16, patience=0, seed=2, device="cpu", progress=False,
                       checkpoint=checkpoint)
    return replace(config, **changes)


def run(**changes: object) -> dict[str, object]:
    return {"system": "aud2pose", "width": 8, "features": dict(FEATURES), **changes}


def test_a_resumed_run_continues_as_if_never_interrupted(tmp_path: Path) -> None:
    train, dev = data()
    whole = network()
    unbroken = fit(whole, train, dev, fit_config(None), run=run(), log=lambda s: None)

    ck = tmp_path / "ck" / "speech.pt"
    fit(network(), train, dev, fit_config(ck, epochs=1), run=run(), log=lambda s: None)
    assert ck.is_file()
    lines: list[str] = []
    # Other initial weights, more epochs, another patience: still resumed.
    resumed_net = network(init_seed=5)
    resumed = fit(resumed_net, train, dev, fit_config(ck, patience=7), run=run(),
                  log=lines.append)
    assert any(line.startswith(f"resumed from {ck} after epoch 1") for line in lines), lines
    assert not any(line.startswith("epoch 1/3") for line in lines), lines
    assert isinstance(resumed, FitResult)
    assert resumed.train_loss == unbroken.train_loss
    assert resumed.dev_loss == unbroken.dev_loss
    assert resumed.best_epoch == unbroken.best_epoch
    for a, b in zip(whole.state_dict().values(), resumed_net.state_dict().values(), strict=True):
        assert torch.equal(a, b)


def test_checkpoint_loads_with_weights_only_and_holds_the_settings(tmp_path: Path) -> None:
    @dataclass(frozen=True)
    class Sizes:
        width: int
        scale: tuple[float, float]

    train, dev = data()
    ck = tmp_path / "speech.pt"
    # Values torch.load(weights_only=True) would refuse as they are: converted when saved.
    extra = run(inputs=np.int64(4), mean=np.array([0.5, 1.5], dtype=np.float32),
                sizes=Sizes(8, (0.25, 4.0)), source=Path("data/zeggs"))
    fit(network(), train, dev, fit_config(ck, epochs=2), run=extra, log=lambda s: None)
    saved = torch.load(ck, weights_only=True)
    assert saved["epoch"] == 1
    config = saved["config"]
    assert config["seed"] == 2 and config["batch"] == 16 and config["lr"] == 1e-3
    assert config["checkpoint"] == str(ck)
    assert config["system"] == "aud2pose" and config["features"] == FEATURES
    assert config["inputs"] == 4 and type(config["inputs"]) is int
    assert config["mean"] == [0.5, 1.5]
    assert config["sizes"] == {"width": 8, "scale": [0.25, 4.0]}
    assert config["source"] == "data/zeggs"
    assert config == run_settings(fit_config(ck, epochs=2), extra)
    assert len(saved["result"]["train_loss"]) == 2 and saved["result"]["best_epoch"] in (0, 1)
    assert set(saved["model"]) == set(network().state_dict())


@pytest.mark.parametrize(("fit_changes", "run_changes", "keys"), [
    ({}, {"width": 16}, ["width"]),
    ({"seed": 3}, {}, ["seed"]),
    ({}, {"system": "aud2motion"}, ["system"]),
    ({}, {"features": {**FEATURES, "n_mfcc": 13}}, ["features.n_mfcc"]),
    ({"lr": 1e-2}, {"code_size": 16}, ["code_size", "lr"]),
])
def test_a_checkpoint_of_other_settings_is_refused_naming_them(
        tmp_path: Path, fit_changes: dict[str, object], run_changes: dict[str, object],
        keys: list[str]) -> None:
    train, dev = data()
    ck = tmp_path / "speech.pt"
    fit(network(), train, dev, fit_config(ck, epochs=1), run=run(), log=lambda s: None)
    before = ck.read_bytes()
    net = network(init_seed=5)
    weights = {k: v.clone() for k, v in net.state_dict().items()}
    with pytest.raises(ResumeError) as refused:
        fit(net, train, dev, fit_config(ck, **fit_changes), run=run(**run_changes),
            log=lambda s: None)
    message = str(refused.value)
    print(message)
    assert message.startswith(f"{ck}: written by a run with other settings: ")
    named = message.split(": written by a run with other settings: ")[1].split(". This run")[0]
    assert [part.split(" (")[0] for part in named.split("; ")] == keys, message
    assert "epochs" not in named  # epochs may change on resume (3 here, 1 in the checkpoint)
    assert f"delete it (and the run's other checkpoints in {tmp_path})" in message
    # Nothing was loaded or overwritten.
    assert all(torch.equal(v, weights[k]) for k, v in net.state_dict().items())
    assert ck.read_bytes() == before


def test_the_refusal_shows_both_values(tmp_path: Path) -> None:
    train, dev = data()
    ck = tmp_path / "speech.pt"
    fit(network(), train, dev, fit_config(ck, epochs=1), run=run(), log=lambda s: None)
    with pytest.raises(ResumeError, match=r"width \(checkpoint 8, this run 16\)"):
        fit(network(width=16), train, dev, fit_config(ck), run=run(width=16),
            log=lambda s: None)
    with pytest.raises(ResumeError, match=r"gru \(checkpoint unset, this run 'paper'\)"):
        fit(network(), train, dev, fit_config(ck), run=run(gru="paper"), log=lambda s: None)


def older_checkpoint(path: Path, *, with_objects: bool) -> None:
    """A checkpoint as gesture_train wrote them before they held settings: a pickled FitResult
    (which weights_only loading refuses), or only plain values but no settings."""
    net = network()
    opt = torch.optim.Adam(net.parameters())
    result = FitResult([1.0], [1.0], 0)
    torch.save({"model": net.state_dict(), "optimizer": opt.state_dict(),
                "result": result if with_objects else {"train_loss": [1.0], "dev_loss": [1.0],
                                                       "best_epoch": 0},
                "best": 1.0, "best_state": net.state_dict(), "epoch": 0,
                "rng": torch.get_rng_state()}, path)


@pytest.mark.parametrize("with_objects", [True, False])
def test_an_older_checkpoint_without_settings_is_refused(tmp_path: Path,
                                                         with_objects: bool) -> None:
    train, dev = data()
    ck = tmp_path / "speech.pt"
    older_checkpoint(ck, with_objects=with_objects)
    with pytest.raises(ResumeError) as refused:
        fit(network(), train, dev, fit_config(ck), run=run(), log=lambda s: None)
    message = str(refused.value)
    print(message)
    assert message.startswith(f"{ck}: an older checkpoint, without the settings")
    assert f"delete it (and the run's other checkpoints in {tmp_path}) to start afresh" in message
    assert "or resume with the version of gesture_train that wrote it" in message


def test_how_long_where_and_how_shown_may_change_on_resume() -> None:
    saved = run_settings(fit_config(Path("a/speech.pt"), epochs=10), run(dae_epochs=5))
    now = run_settings(fit_config(Path("b/speech.pt"), patience=3, device="cuda:1",
                                  progress=True), run(dae_epochs=20))
    assert settings_differences(saved, now) == []
    assert settings_differences(saved, {**now, "batch": 64}) == [
        "batch (checkpoint 16, this run 64)"]


def test_run_settings_may_not_repeat_fit_settings() -> None:
    with pytest.raises(ValueError, match="repeat FitConfig's seed"):
        run_settings(FitConfig(), {"seed": 1})
    with pytest.raises(TypeError, match="a set cannot go into a checkpoint"):
        run_settings(FitConfig(), {"takes": {"a", "b"}})


def synthetic_take(frames: int = 200) -> Take:
    """Features [T, 3] and motion [T, 6] (two joints' positions) with the motion a function of
    the features, enough for `train_system` (which needs no gesture-cli)."""
    rng = np.random.default_rng(1)
    feats = rng.normal(size=(frames, 3)).astype(np.float32)
    motion = np.tanh(feats @ rng.normal(size=(3, 6))).astype(np.float32) * 10.0
    joints = [{"name": "Hips", "parent": None}, {"name": "Head", "parent": 0}]
    return Take("synthetic", feats, motion, joints, velocities=False, fps=20.0)


def test_train_system_checkpoints_hold_the_system_and_refuse_other_runs(tmp_path: Path) -> None:
    torch.set_num_threads(2)
    take = synthetic_take()
    train, dev = Frames([(take, 0, 150)]), Frames([(take, 160, 200)])
    ck = tmp_path / "ck"

    def train_with(features: dict[str, object], epochs: int, **sizes: int) -> list[str]:
        config = SystemConfig.from_settings(
            "aud2pose", {"context": 2, "width": 8, "hidden": 8, "batch": 32, "patience": 0,
                         **sizes}, epochs=epochs, seed=4, device="cpu", progress=False,
            checkpoint=ck / "checkpoint.pt")
        lines: list[str] = []
        train_system(config, train, dev, features=features, padding=[0.0, 0.0, 0.0],
                     out=tmp_path / "bundle", log=lines.append)
        return lines

    train_with(FEATURES, epochs=1)
    saved = torch.load(ck / "speech.pt", weights_only=True)
    config = saved["config"]
    assert config["system"] == "aud2pose" and config["network"] == "speech"
    assert config["width"] == 8 and config["hidden"] == 8 and config["context"] == 2
    assert config["features"] == FEATURES and config["seed"] == 4
    assert config["inputs"] == 3 and config["outputs"] == 6
    assert config["train"] == [["synthetic", 0, 150]] and config["dev"] == [["synthetic", 160, 200]]

    lines = train_with(FEATURES, epochs=2)
    assert any(line.startswith(f"resumed from {ck / 'speech.pt'} after epoch 1") for line in lines)

    with pytest.raises(ResumeError, match=r"speech\.pt: written by a run with other settings: "
                                          r"hidden \(checkpoint 8, this run 16\); "
                                          r"width \(checkpoint 8, this run 16\)\."):
        train_with(FEATURES, epochs=3, width=16, hidden=16)
    with pytest.raises(ResumeError, match=r"other settings: features\.preset \(checkpoint "
                                          r"'mfcc', this run 'prosody'\)\."):
        train_with({**FEATURES, "preset": "prosody"}, epochs=3)
