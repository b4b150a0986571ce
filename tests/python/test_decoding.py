"""Decoding: every common PCM layout, compressed formats detected from the content, mixing to
mono in floating point, and clear errors for bad files. Checked through `gesture-cli features`
against the features of the original 16-bit recording."""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
import soundfile
from harness import data_dir, read_mono, run_cli
from python_speech_features import mfcc as psf_mfcc

# MFCC at the file's rate on [-1, 1] samples: sensitive to every sample, cheap to compute.
CONFIG = {
    "sample_rate": None,
    "fps": 100.0,
    "blocks": [{"kind": "mfcc", "winlen": 0.02, "winstep": 0.01, "numcep": 13, "nfilt": 26,
                "pool": {"mode": "decimate", "factor": 1}}],
}


def source() -> Path:
    return data_dir() / "speech" / "arctic" / "arctic_a0007.wav"


def features(path: Path, tmp: Path, check: bool = True) -> np.ndarray:
    cfg = tmp / "cfg.json"
    cfg.write_text(json.dumps(CONFIG))
    out = tmp / f"{path.name}.npy"
    run_cli("features", path, "--config", cfg, "-o", out, "--force", check=check)
    return np.load(out)


def voiced(reference: np.ndarray) -> np.ndarray:
    """Frames well above the silence floor (quantisation noise dominates the rest)."""
    return reference[:, 0] > np.percentile(reference[:, 0], 30)


def reference_mfcc(path: Path) -> np.ndarray:
    """python_speech_features on the samples libsndfile (an independent decoder) reads."""
    x, fs = read_mono(path)
    return psf_mfcc(x, samplerate=fs, winlen=0.02, winstep=0.01, numcep=13, nfilt=26, nfft=512)


@pytest.mark.parametrize(
    ("fmt", "subtype"),
    [
        ("WAV", "PCM_U8"),
        ("WAV", "PCM_16"),
        ("WAV", "PCM_24"),
        ("WAV", "PCM_32"),
        ("WAV", "FLOAT"),
        ("WAV", "DOUBLE"),
        ("WAVEX", "PCM_16"),
        ("WAVEX", "PCM_24"),
        ("FLAC", "PCM_16"),
        ("FLAC", "PCM_24"),
    ],
)
def test_lossless_layouts_decode_like_libsndfile(fmt: str, subtype: str, tmp_path: Path) -> None:
    x, fs = read_mono(source())
    path = tmp_path / f"a.{fmt.lower()}"
    soundfile.write(str(path), x * 0.9, fs, format=fmt, subtype=subtype)
    got, ref = features(path, tmp_path), reference_mfcc(path)
    assert got.shape == ref.shape
    diff = np.abs(got - ref).max()
    print(f"{fmt}/{subtype}: max |ΔMFCC| vs libsndfile + python_speech_features {diff:.2e}")
    assert diff <= 1e-3


@pytest.mark.parametrize("channels", [2, 6])
def test_channels_are_averaged_in_floating_point(channels: int, tmp_path: Path) -> None:
    x, fs = read_mono(source())
    # Channel k carries x·(k+1)/channels at full 16-bit scale: an int16 sum would wrap around.
    gains = np.arange(1, channels + 1) / channels
    multi = np.clip(x[:, None] * gains[None, :] * 1.9, -1, 1 - 2**-15)
    path = tmp_path / "multi.wav"
    soundfile.write(str(path), multi, fs, subtype="PCM_16")
    got, ref = features(path, tmp_path), reference_mfcc(path)
    diff = np.abs(got - ref).max()
    print(f"{channels} channels: max |ΔMFCC| vs the float mean {diff:.2e}")
    assert diff <= 1e-3


@pytest.mark.parametrize(("fmt", "subtype"), [("OGG", "VORBIS"), ("MP3", "MPEG_LAYER_III")])
def test_lossy_formats_decode_and_are_detected_from_content(
    fmt: str, subtype: str, tmp_path: Path
) -> None:
    x, fs = read_mono(source())
    ref = features(source(), tmp_path)
    path = tmp_path / f"a.{fmt.lower()}"
    soundfile.write(str(path), x, fs, format=fmt, subtype=subtype)
    got = features(path, tmp_path)
    assert abs(len(got) - len(ref)) <= 2, (len(got), len(ref))
    n = min(len(got), len(ref))
    mask = voiced(ref[:n])
    corr = np.corrcoef(got[:n][mask][:, 1:].ravel(), ref[:n][mask][:, 1:].ravel())[0, 1]
    print(f"{fmt}: {len(got)} frames (original {len(ref)}), cepstral correlation {corr:.4f}")
    assert corr > 0.95
    # The same bytes under a misleading name decode identically: the content decides.
    disguised = tmp_path / "really_compressed.wav"
    shutil.copy(path, disguised)
    np.testing.assert_array_equal(features(disguised, tmp_path), got)


def wav_header(channels: int, rate: int, bits: int, tag: int, data_bytes: int) -> bytes:
    block = channels * bits // 8
    fmt = struct.pack("<HHIIHH", tag, channels, rate, rate * block, block, bits)
    return (b"RIFF" + struct.pack("<I", 36 + data_bytes) + b"WAVE" + b"fmt "
            + struct.pack("<I", 16) + fmt + b"data" + struct.pack("<I", data_bytes))


def bad_files(tmp: Path) -> dict[str, tuple[Path, str]]:
    """Each bad file with a fragment its error message must contain."""
    good = source().read_bytes()
    files: dict[str, tuple[bytes, str]] = {
        "empty.wav": (b"", "the file is empty"),
        "truncated_header.wav": (good[:20], "truncated wav header"),
        "text.wav": (b"this is not audio at all, just some text\n" * 20, "not a supported audio"),
        "zero_channels.wav": (wav_header(0, 16000, 16, 1, 4) + b"\0" * 4, "channel count"),
        "unsupported_codec.wav": (wav_header(1, 16000, 16, 0x0161, 64) + b"\1" * 64,
                                  "unsupported codec: wav format tag 0x0161"),
        "truncated_data.wav": (wav_header(1, 16000, 16, 1, 32000) + b"\1\2" * 100,
                               "declares 16000 frames, the file ends after 100"),
        "nan.wav": (wav_header(1, 16000, 32, 3, 4000)
                    + np.full(1000, np.nan, dtype="<f4").tobytes(), "non-finite"),
    }
    out = {}
    for name, (content, fragment) in files.items():
        p = tmp / name
        p.write_bytes(content)
        out[name] = (p, fragment)
    return out


def test_bad_files_give_clear_errors_naming_the_file(tmp_path: Path) -> None:
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps(CONFIG))
    cases = bad_files(tmp_path)
    for name, (path, fragment) in cases.items():
        out = tmp_path / f"{name}.npy"
        proc = run_cli("features", path, "--config", cfg, "-o", out, check=False)
        msg = proc.stderr.lower()
        problem = msg.replace(str(path).lower(), "")
        print(f"{name}: exit {proc.returncode}: {proc.stderr.strip().splitlines()[0]}")
        assert proc.returncode == 1, (name, proc.stderr)
        assert "panicked" not in msg, (name, proc.stderr)
        assert str(path).lower() in msg and fragment in problem, (name, fragment, proc.stderr)
        assert not out.exists(), f"{name}: an output was written for a bad file"
    print(f"{len(cases)} malformed inputs, each with its own error")


def test_a_batch_goes_on_past_bad_files_and_names_them(tmp_path: Path) -> None:
    cases = bad_files(tmp_path)
    outdir = tmp_path / "out"
    outdir.mkdir()
    inputs = [source(), cases["text.wav"][0], data_dir() / "speech" / "arctic" / "arctic_a0009.wav"]
    proc = run_cli("features", *inputs, "--preset", "mfcc", "-o", outdir, check=False)
    assert proc.returncode == 1, proc.stderr
    assert "1 of 3 inputs failed" in proc.stderr and "text.wav" in proc.stderr
    written = sorted(p.name for p in outdir.iterdir())
    assert written == ["arctic_a0007.npy", "arctic_a0009.npy"], written
