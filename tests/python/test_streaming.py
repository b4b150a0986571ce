"""The streaming API (`gesture-cli generate --stream MS`) against offline generation on real
speech: identical frames for features of bounded support (MFCC), for the window systems and the
causal Aud2Motion, whatever the piece size; and, for the shipped model, whose Praat prosody
depends on the whole recording, the measured difference."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from harness import data_dir, run_cli
from small_bundles import write_bundle


def generate(bundle: Path | None, audio: Path, tmp: Path, stream_ms: int | None) -> np.ndarray:
    out = tmp / f"out-{stream_ms}.npy"
    args: list[str | Path] = [audio, "--raw", "-o", out, "--format", "npy", "--force"]
    if bundle is not None:
        args += ["--model", bundle]
    if stream_ms is not None:
        args += ["--stream", str(stream_ms)]
    run_cli("generate", *args)
    return np.load(out)


def mfcc_bundle(tmp: Path, system: str) -> Path:
    config = json.loads(run_cli("features", "--preset", "mfcc", "--print-config").stdout)
    padding = json.loads(run_cli("features", "--preset", "mfcc", "--print-padding").stdout)
    direction = "forward" if system == "aud2motion" else "bidirectional"
    acts = ["Sigmoid", "Tanh"] * (1 if direction == "forward" else 2)
    return write_bundle(tmp / system, config, padding, system=system, joints=4,
                        direction=direction, activations=acts, linear_before_reset=0, seed=3)


@pytest.mark.parametrize("system", ["aud2pose", "aud2motion"])
@pytest.mark.parametrize("clip", ["arctic/arctic_a0007.wav", "trinity/audio3_20sec.wav"])
def test_stream_equals_offline_for_mfcc(system: str, clip: str, tmp_path: Path) -> None:
    audio = data_dir() / "speech" / clip
    bundle = mfcc_bundle(tmp_path, system)
    offline = generate(bundle, audio, tmp_path, None)
    for ms in (100, 37):
        streamed = generate(bundle, audio, tmp_path, ms)
        assert streamed.shape == offline.shape, (ms, streamed.shape, offline.shape)
        diff = float(np.abs(streamed - offline).max())
        print(f"{system} {clip} in {ms} ms pieces: {len(offline)} frames, "
              f"max |stream − offline| {diff:.2e}")
        assert diff <= 1e-4, (ms, diff)


def joint_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per joint and frame, cm."""
    return np.linalg.norm((a - b).reshape(len(a), -1, 3), axis=2)


def test_stream_of_the_shipped_model_is_close_to_offline(tmp_path: Path) -> None:
    audio = data_dir() / "speech" / "trinity" / "audio3_20sec.wav"
    offline = generate(None, audio, tmp_path, None)
    streamed = generate(None, audio, tmp_path, 100)
    assert streamed.shape == offline.shape
    assert np.isfinite(streamed).all()
    dist = joint_distances(streamed, offline)
    print(f"shipped model, {len(offline)} frames: joint distance stream vs offline "
          f"mean {dist.mean():.3f} cm, 99th percentile {np.percentile(dist, 99):.3f} cm, "
          f"max {dist.max():.3f} cm (Praat prosody depends on the whole recording)")
    # Prosody is the only difference: small next to the motion itself (tens of cm per second).
    assert dist.mean() < 0.2
    assert dist.max() < 5.0


def test_stream_of_band_limited_speech(tmp_path: Path) -> None:
    """16 kHz speech through the 44.1 kHz model: the noise floor that stands in for the empty
    band is scaled to the whole recording's RMS, which a stream cannot know, so only the frame
    count is the same; the difference is printed."""
    audio = data_dir() / "speech" / "arctic" / "arctic_a0007.wav"
    offline = generate(None, audio, tmp_path, None)
    streamed = generate(None, audio, tmp_path, 100)
    assert streamed.shape == offline.shape
    assert np.isfinite(streamed).all()
    dist = joint_distances(streamed, offline)
    print(f"shipped model on 16 kHz speech, {len(offline)} frames: stream vs offline mean "
          f"{dist.mean():.2f} cm, max {dist.max():.2f} cm (a different noise floor)")
