"""`python -m gesture_train fit` under torchrun: two CPU processes (Gloo) train one Aud2Pose
together; the first writes the bundle and logs, gesture-cli runs the result."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]


def test_two_processes_train_one_bundle(data_dir: Path, tmp_path: Path) -> None:
    cli = Path(os.environ.get("GESTURE_CLI", REPO / "target" / "debug" / "gesture-cli"))
    env = dict(os.environ, GESTURE_CLI=str(cli), OMP_NUM_THREADS="1")
    settings = tmp_path / "small.json"
    settings.write_text(json.dumps({"width": 16, "hidden": 16, "batch": 64, "patience": 0}))
    out = tmp_path / "bundle"
    proc = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
         "-m", "gesture_train", "fit", "--data", str(data_dir / "paired" / "zeggs"),
         "--system", "aud2pose", "--out", str(out), "--config", str(settings), "--epochs", "3"],
        capture_output=True, text=True, env=env, timeout=900, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "torchrun: 2 processes (gloo)" in proc.stderr
    # Only the first process logs: each epoch once.
    epochs = re.findall(r"epoch (\d)/3: train ([0-9.]+)", proc.stderr)
    assert [e for e, _ in epochs] == ["1", "2", "3"], proc.stderr
    losses = [float(v) for _, v in epochs]
    assert losses[-1] < losses[0]
    manifest = json.loads((out / "bundle.json").read_text())
    assert manifest["system"] == "aud2pose"
    wav = data_dir / "speech" / "arctic" / "arctic_a0007.wav"
    npy = tmp_path / "a.npy"
    gen = subprocess.run([str(cli), "generate", str(wav), "--model", str(out), "-o", str(npy),
                          "--format", "npy"], capture_output=True, text=True, timeout=600,
                         check=False)
    assert gen.returncode == 0, gen.stderr
    assert npy.stat().st_size > 0
