"""The Rust runtime (shared-window GRU kernel, tract for the frame-wise layers and the head)
against onnxruntime running the same ONNX graph window by window, on real speech features, for
GRUs with default and non-default gate activations (tract alone ignores them: sonos/tract 2751)
and both `linear_before_reset` variants."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
from harness import data_dir, run_cli
from small_bundles import windows, write_bundle

# name: (direction, activations, linear_before_reset, scale of the recurrent weights); a ReLU
# candidate is unbounded, so its recurrent weights are kept small enough not to explode.
CASES = {
    "hardsigmoid-forward": ("forward", ["HardSigmoid", "Tanh"], 0, 0.4),
    "hardsigmoid-bidirectional": (
        "bidirectional", ["HardSigmoid", "Tanh", "HardSigmoid", "Tanh"], 0, 0.4),
    "sigmoid-lbr1": ("forward", ["Sigmoid", "Tanh"], 1, 0.4),
    "sigmoid-relu-bidirectional-lbr1": (
        "bidirectional", ["Sigmoid", "Relu", "Sigmoid", "Relu"], 1, 0.05),
}


def mfcc_features(tmp: Path) -> tuple[dict, np.ndarray, np.ndarray]:
    audio = data_dir() / "speech" / "arctic" / "arctic_a0007.wav"
    config = json.loads(run_cli("features", "--preset", "mfcc", "--print-config").stdout)
    padding = np.array(json.loads(run_cli("features", "--preset", "mfcc", "--print-padding").stdout))
    out = tmp / "feats.npy"
    run_cli("features", audio, "--preset", "mfcc", "-o", out, "--force")
    return config, padding, np.load(out)


def ours(bundle: Path, feats_path: Path, tmp: Path) -> np.ndarray:
    out = tmp / "ours.npy"
    run_cli("generate", feats_path, "--from-features", "--raw", "--model", bundle,
            "-o", out, "--format", "npy", "--force")
    return np.load(out)


# Aud2Motion is causal, so only unidirectional GRUs are paired with it.
PARAMS = [("aud2pose", c) for c in sorted(CASES)] + [
    ("aud2motion", c) for c in sorted(CASES) if CASES[c][0] == "forward"
]


@pytest.mark.parametrize(("system", "case"), PARAMS)
def test_runtime_matches_onnxruntime(system: str, case: str, tmp_path: Path) -> None:
    direction, activations, lbr, rscale = CASES[case]
    config, padding, feats = mfcc_features(tmp_path)
    bundle = write_bundle(tmp_path / "bundle", config, padding.tolist(), system=system, joints=4,
                          direction=direction, activations=activations,
                          linear_before_reset=lbr, seed=7, recurrent_scale=rscale)
    feats_path = tmp_path / "feats.npy"
    got = ours(bundle, feats_path, tmp_path)
    sess = ort.InferenceSession(str(bundle / "speech.onnx"), providers=["CPUExecutionProvider"])
    if system == "aud2motion":
        ref = sess.run(None, {"features": feats[None].astype(np.float32)})[0][0]
    else:
        ref = sess.run(None, {"features": windows(feats, padding)})[0]
    assert got.shape == ref.shape, (got.shape, ref.shape)
    diff = np.abs(got - ref).max()
    print(f"{system} {case}: {len(ref)} frames, max |ours − onnxruntime| {diff:.2e} "
          f"(outputs up to {np.abs(ref).max():.2f})")
    assert diff <= 1e-5 * max(1.0, float(np.abs(ref).max()))
