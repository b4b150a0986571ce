"""`python -m gesture_train experiment` end to end on the ZEGGS take with tiny networks and one
epoch: every system and seed trained, generated, evaluated in three conditions; figures checked
against NumPy computations on the files it wrote."""

from __future__ import annotations

import json
import math
import os
import wave
from pathlib import Path

import numpy as np
from PIL import Image

from gesture_train.experiment import CONDITIONS, ExperimentConfig, run_experiment
from gesture_train.systems import SYSTEMS

REPO = Path(__file__).resolve().parents[3]
TAKE = "067_Speech_2_x_1_0"


def ape(a: np.ndarray, b: np.ndarray) -> float:
    t = min(len(a), len(b))
    d = (a[:t] - b[:t]).reshape(t, -1, 3)
    return float(np.linalg.norm(d, axis=2).mean())


def test_experiment_runs_every_system_and_condition(data_dir: Path, tmp_path: Path) -> None:
    cli = Path(os.environ.get("GESTURE_CLI", REPO / "target" / "debug" / "gesture-cli"))
    out, work = tmp_path / "out", tmp_path / "work"
    settings = {"width": 16, "hidden": 16, "code_size": 8, "dae_epochs": 1, "epochs": 1}
    config = ExperimentConfig(data=data_dir / "paired" / "zeggs", out=out, work=work,
                              seeds=(1, 2), settings=settings, cli=cli, command="pytest")
    results = run_experiment(config, log=lambda s: None)

    a, b = results["splits_frames"]["test"]
    assert (a, b) == (1097, 1377)
    with wave.open(str(data_dir / "paired" / "zeggs" / f"{TAKE}.wav"), "rb") as w:
        end = w.getnframes() / w.getframerate()  # 68.83 s: the last frame is a partial block
    with wave.open(str(work / "test" / f"{TAKE}.wav"), "rb") as w:
        assert abs(w.getnframes() / w.getframerate() - (min(b / 20.0, end) - a / 20.0)) < 1e-4

    assert set(results["conditions"]) == set(CONDITIONS)
    for condition, c in results["conditions"].items():
        hip = "hip" if CONDITIONS[condition][1] else "raw"
        reference = np.load(work / "reference" / hip / f"{TAKE}.npy").astype(np.float64)
        assert reference.shape == (b - a, 75 * 3)
        capture = np.load(work / "capture" / hip / f"{TAKE}.npy").astype(np.float64)
        mean_pose = capture[:855].mean(axis=0)
        assert math.isclose(c["static mean pose"]["ape"], ape(np.tile(mean_pose, (b - a, 1)),
                                                              reference), rel_tol=1e-4)
        assert c["static mean pose"]["speed"] == 0.0
        assert c["ground truth"]["speed"] > 40.0  # cm/s, all 75 joints of a lively speaker
        slug = condition.replace(" + ", "-").replace(" ", "-")
        for system in SYSTEMS:
            per_seed = c["systems"][system]["per_seed"]
            assert sorted(per_seed) == [1, 2]
            for seed, figures in per_seed.items():
                assert all(v is None or math.isfinite(v) for v in figures.values()), figures
                pred = np.load(work / "predicted" / slug / f"{system}-seed{seed}" / f"{TAKE}.npy")
                assert abs(len(pred) - (b - a)) <= 1
                assert math.isclose(figures["ape"], ape(pred.astype(np.float64), reference),
                                    rel_tol=1e-4)
            mean, std = c["systems"][system]["summary"]["ape"]
            values = [f["ape"] for f in per_seed.values()]
            assert math.isclose(mean, float(np.mean(values)), rel_tol=1e-12)
            assert math.isclose(std, float(np.std(values)), rel_tol=1e-9, abs_tol=1e-12)

    text = (out / "results.md").read_text()
    for condition in CONDITIONS:
        assert f"## {condition}" in text
    assert "| aud2repr2pose |" in text and "7.66 ± 0.2" in text and "0.133 ± 0.062" in text
    saved = json.loads((out / "results.json").read_text())
    assert saved["conditions"].keys() == results["conditions"].keys()
    with Image.open(out / "speed-histograms.png") as img:
        assert img.width > 200 and img.height > 200

    # A second run reuses every trained bundle.
    seen: list[str] = []
    run_experiment(config, log=seen.append)
    assert sum("trained before" in s for s in seen) == len(SYSTEMS) * 2
