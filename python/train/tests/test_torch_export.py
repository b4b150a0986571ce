"""PyTorch speech networks exported by both of PyTorch's ONNX exporters (TorchScript-based and
dynamo) load in the Rust runtime, and `gesture-cli generate` gives PyTorch's output on real speech
features within 1e-4, for Aud2Pose (bidirectional GRU on 61-frame windows) and Aud2Motion
(forward GRU over the whole sequence)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

from gesture_train.models import SpeechNetConfig, SpeechNetwork
from gesture_train.torch_export import export_speech_network, speech_bundle

REPO = Path(__file__).resolve().parents[3]
C = 30
JOINTS = 4


def cli(*args: str | Path) -> str:
    exe = Path(os.environ.get("GESTURE_CLI", REPO / "target" / "debug" / "gesture-cli"))
    assert exe.exists(), f"{exe} is not built (scripts/test.sh builds it)"
    proc = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True,
                          timeout=600, check=False)
    if proc.returncode != 0:
        pytest.fail(f"gesture-cli {' '.join(map(str, args))} failed:\n{proc.stderr}")
    return proc.stdout


def randomised(model: SpeechNetwork, seed: int) -> SpeechNetwork:
    """Non-trivial BatchNorm statistics and affine terms, so the export must carry them."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                n = m.num_features
                m.running_mean.copy_(torch.rand(n, generator=g) - 0.5)
                m.running_var.copy_(0.5 + torch.rand(n, generator=g))
                m.weight.copy_(0.5 + torch.rand(n, generator=g))
                m.bias.copy_(0.2 * torch.randn(n, generator=g))
    return model.eval()


@pytest.mark.parametrize("dynamo", [False, True], ids=["legacy", "dynamo"])
@pytest.mark.parametrize("system", ["aud2pose", "aud2motion"])
def test_exported_network_runs_in_gesture_cli(
    system: str, dynamo: bool, data_dir: Path, tmp_path: Path
) -> None:
    audio = data_dir / "speech" / "arctic" / "arctic_a0007.wav"
    config = json.loads(cli("features", "--preset", "mfcc", "--print-config"))
    padding = json.loads(cli("features", "--preset", "mfcc", "--print-padding"))
    feats_path = tmp_path / "feats.npy"
    cli("features", audio, "--preset", "mfcc", "-o", feats_path, "--force")
    feats = np.load(feats_path)

    per_step = system == "aud2motion"
    torch.manual_seed(7)
    net_cfg = SpeechNetConfig(input_dims=feats.shape[1], output_dims=3 * JOINTS, width=64,
                              hidden=48, bidirectional=not per_step)
    model = randomised(SpeechNetwork(net_cfg, per_step=per_step), seed=11)

    bundle = tmp_path / "bundle"
    bundle.mkdir()
    export_speech_network(model, bundle / "speech.onnx", window=None if per_step else 2 * C + 1,
                          dynamo=dynamo)
    joints = [{"name": f"j{i}", "parent": None if i == 0 else i - 1, "offset": [0.0, 10.0, 0.0]}
              for i in range(JOINTS)]
    speech_bundle(bundle, system=system, features=config, padding=padding, context=C,
                  output_dims=3 * JOINTS, joints=joints, output_mean=[0.0] * (3 * JOINTS),
                  output_scale=[1.0] * (3 * JOINTS))

    out = tmp_path / "ours.npy"
    cli("generate", feats_path, "--from-features", "--raw", "--model", bundle, "-o", out,
        "--format", "npy", "--force")
    ours = np.load(out)

    with torch.no_grad():
        x = torch.from_numpy(feats.astype(np.float32))
        if per_step:
            ref = model(x[None])[0].numpy()
        else:
            pad = torch.tensor(padding, dtype=torch.float32).expand(C, -1)
            p = torch.cat([pad, x, pad])
            windows = torch.stack([p[i : i + 2 * C + 1] for i in range(len(x))])
            ref = model(windows).numpy()
    assert ours.shape == ref.shape, (ours.shape, ref.shape)
    diff = float(np.abs(ours - ref).max())
    kind = "dynamo" if dynamo else "legacy"
    print(f"{system} ({kind} export): {len(ref)} frames, max |gesture-cli − PyTorch| {diff:.2e} "
          f"(outputs up to {np.abs(ref).max():.2f})")
    assert diff <= 1e-4


def test_weights_in_an_external_file_are_refused(tmp_path: Path) -> None:
    """A bundle's graphs must carry their weights: the runtime reads nothing but the graph files
    and bundle.json, and says how to re-save a graph that points elsewhere."""
    import onnx

    model = randomised(SpeechNetwork(SpeechNetConfig(input_dims=26, output_dims=3 * JOINTS,
                                                     width=16, hidden=8)), seed=1)
    bundle = tmp_path / "bundle"
    bundle.mkdir()
    path = export_speech_network(model, bundle / "speech.onnx", window=2 * C + 1, dynamo=False)
    proto = onnx.load(str(path))
    onnx.save(proto, str(path), save_as_external_data=True, location="weights.bin",
              size_threshold=0)
    assert (bundle / "weights.bin").exists()
    config = json.loads(cli("features", "--preset", "mfcc", "--print-config"))
    padding = json.loads(cli("features", "--preset", "mfcc", "--print-padding"))
    joints = [{"name": f"j{i}", "parent": None if i == 0 else i - 1, "offset": [0.0, 10.0, 0.0]}
              for i in range(JOINTS)]
    speech_bundle(bundle, system="aud2pose", features=config, padding=padding, context=C,
                  output_dims=3 * JOINTS, joints=joints, output_mean=[0.0] * (3 * JOINTS),
                  output_scale=[1.0] * (3 * JOINTS))
    feats = tmp_path / "f.npy"
    np.save(feats, np.zeros((10, 26), dtype=np.float32))
    exe = Path(os.environ.get("GESTURE_CLI", REPO / "target" / "debug" / "gesture-cli"))
    proc = subprocess.run([str(exe), "generate", str(feats), "--from-features", "--model",
                           str(bundle), "-o", str(tmp_path / "o.npy"), "--format", "npy"],
                          capture_output=True, text=True, timeout=120, check=False)
    print(proc.stderr.strip())
    assert proc.returncode != 0
    assert "speech.onnx" in proc.stderr and "weights.bin" in proc.stderr
    assert "save_as_external_data=False" in proc.stderr
    assert not (tmp_path / "o.npy").exists()
