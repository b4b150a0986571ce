"""`python -m gesture_train fit` end to end on the ZEGGS take: a bundle gesture-cli runs, and an
interrupted run (fewer epochs) resumed from its checkpoints."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]


def test_fit_command_writes_a_bundle_and_resumes(data_dir: Path, tmp_path: Path) -> None:
    cli = Path(os.environ.get("GESTURE_CLI", REPO / "target" / "debug" / "gesture-cli"))
    env = dict(os.environ, GESTURE_CLI=str(cli), OMP_NUM_THREADS="2")
    settings = tmp_path / "small.json"
    settings.write_text(json.dumps({"width": 16, "hidden": 16, "batch": 64, "patience": 0}))
    out, ck = tmp_path / "bundle", tmp_path / "ck"
    base = [sys.executable, "-m", "gesture_train", "fit", "--data",
            str(data_dir / "paired" / "zeggs"), "--system", "aud2pose", "--out", str(out),
            "--config", str(settings), "--checkpoint-dir", str(ck), "--seed", "3"]
    first = subprocess.run([*base, "--epochs", "1"], capture_output=True, text=True, env=env,
                           timeout=600, check=False)
    assert first.returncode == 0, first.stderr
    # 14 s of test (280 frames), 6 s of dev (120), a 61-frame gap before each.
    assert "train frames (0, 855), dev (916, 1036), test (1097, 1377)" in first.stderr
    second = subprocess.run([*base, "--epochs", "2"], capture_output=True, text=True, env=env,
                            timeout=600, check=False)
    assert second.returncode == 0, second.stderr
    assert "resumed" in second.stderr and "epoch 2/2" in second.stderr, second.stderr
    assert "epoch 1/2" not in second.stderr
    manifest = json.loads((out / "bundle.json").read_text())
    assert manifest["system"] == "aud2pose" and manifest["provenance"]["seed"] == 3
    bvh = tmp_path / "take.bvh"
    gen = subprocess.run([str(cli), "generate", str(data_dir / "speech/arctic/arctic_a0007.wav"),
                          "--model", str(out), "-o", str(bvh)], capture_output=True, text=True,
                         timeout=600, check=False)
    assert gen.returncode == 0, gen.stderr
    assert bvh.read_text().startswith("HIERARCHY")


def test_fit_command_names_a_bad_folder(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "gesture_train", "fit", "--data", str(tmp_path),
                           "--system", "aud2pose", "--out", str(tmp_path / "b")],
                          capture_output=True, text=True, timeout=120, check=False,
                          env=dict(os.environ, GESTURE_CLI=str(
                              Path(os.environ.get("GESTURE_CLI",
                                                  REPO / "target/debug/gesture-cli")))))
    assert proc.returncode == 1
    assert str(tmp_path) in proc.stderr and "no audio" in proc.stderr
