"""Parity of the MFCC and log-mel features with the references the original models used.

python_speech_features 0.6 and librosa run inside the test on the same real recordings; the
figures are printed (pytest -s shows them) and asserted against the issue's tolerances.
"""

from __future__ import annotations

import json
from pathlib import Path

import librosa
import numpy as np
import pytest
from harness import cli_features, read_mono, run_cli, speech_files
from python_speech_features import mfcc as psf_mfcc

TOL = 1e-3

NATIVE = {"mode": "decimate", "factor": 1}


def mfcc_config(winlen: float, winstep: float) -> dict:
    return {
        "sample_rate": None,
        "fps": 1.0 / winstep,
        "blocks": [
            {
                "kind": "mfcc",
                "winlen": winlen,
                "winstep": winstep,
                "numcep": 26,
                "nfilt": 26,
                "nfft": 512,
                "sample_scale": "int16",
                "pool": NATIVE,
            }
        ],
    }


SETTINGS = {
    "paper": (0.02, 0.01),
    "trinity-demo": (0.0666666667, 0.0166666667),
}


@pytest.mark.parametrize("setting", sorted(SETTINGS))
@pytest.mark.parametrize("path", speech_files(), ids=lambda p: p.name)
def test_mfcc_matches_python_speech_features(path: Path, setting: str, tmp_path: Path) -> None:
    winlen, winstep = SETTINGS[setting]
    x, fs = read_mono(path)
    step = winstep * fs
    if abs(step - round(step)) > 1e-6 * step:
        # gesture refuses steps that are not whole samples (frames would drift); check that.
        cfg = tmp_path / "c.json"
        cfg.write_text(json.dumps(mfcc_config(winlen, winstep)))
        proc = run_cli("features", path, "--config", cfg, "-o", tmp_path / "o.npy", check=False)
        assert proc.returncode == 1 and "not a whole" in proc.stderr, proc.stderr
        print(f"{path.name} {setting}: step {step} samples refused as expected")
        return
    ours = cli_features(path, mfcc_config(winlen, winstep), tmp_path)
    # The original code fed python_speech_features int16-scale samples (scipy.io.wavfile).
    ref = psf_mfcc(x * 32768.0, samplerate=fs, winlen=winlen, winstep=winstep, numcep=26,
                   nfilt=26, nfft=512)
    assert ours.shape == ref.shape, (ours.shape, ref.shape)
    diff = np.abs(ours.astype(np.float64) - ref)
    print(f"{path.name} {setting} @ {fs} Hz: {ref.shape[0]} frames, max |diff| {diff.max():.2e}")
    # float32 storage: allow its rounding on large values (c0 reaches ~40) within the tolerance.
    assert diff.max() <= TOL, (path.name, setting, diff.max())


def mel_config(n_fft: int, hop: int, fs: int, pad_mode: str) -> dict:
    return {
        "sample_rate": None,
        "fps": fs / hop,
        "blocks": [
            {
                "kind": "mel_spectrogram",
                "n_fft_s": n_fft / fs,
                "hop_s": hop / fs,
                "n_mels": 64,
                "fmin": 20.0,
                "fmax": min(8000.0, fs / 2),
                "pad_mode": pad_mode,
                "pool": NATIVE,
            }
        ],
    }


@pytest.mark.parametrize("pad_mode", ["reflect", "constant"])
@pytest.mark.parametrize("path", speech_files(), ids=lambda p: p.name)
def test_log_mel_matches_librosa(path: Path, pad_mode: str, tmp_path: Path) -> None:
    x, fs = read_mono(path)
    n_fft = round(2048 / 44100 * fs)  # the paper's ~46 ms window at this rate
    hop = round(0.005 * fs)
    ours = cli_features(path, mel_config(n_fft, hop, fs, pad_mode), tmp_path)
    s = librosa.feature.melspectrogram(
        y=x, sr=fs, n_fft=n_fft, hop_length=hop, center=True, pad_mode=pad_mode, power=2.0,
        n_mels=64, fmin=20.0, fmax=min(8000.0, fs / 2), dtype=np.float64,
    )
    ref = np.log(s + 1e-10).T
    assert ours.shape == ref.shape, (ours.shape, ref.shape)
    diff = np.abs(ours.astype(np.float64) - ref)
    print(f"{path.name} mel {pad_mode} @ {fs} Hz n_fft {n_fft} hop {hop}: "
          f"{ref.shape[0]} frames, max |diff| {diff.max():.2e}")
    assert diff.max() <= TOL, (path.name, diff.max())


def test_silence_padding_is_the_mfcc_of_zeros(tmp_path: Path) -> None:
    """The padding vector is what python_speech_features gives for an all-zero signal."""
    proc = run_cli("features", "--preset", "mfcc", "--print-padding")
    pad = np.array(json.loads(proc.stdout))
    assert pad.shape == (26,)
    ref = psf_mfcc(np.zeros(16000), samplerate=16000, winlen=0.02, winstep=0.01, numcep=26,
                   nfilt=26, nfft=512)
    print(f"padding c0 {pad[0]:.4f} (reference {ref[0, 0]:.4f})")
    np.testing.assert_allclose(pad, ref[len(ref) // 2], atol=1e-5)
    assert np.all(np.isfinite(pad))
