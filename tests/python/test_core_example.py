"""`crates/gesture-core/examples/generate.rs`, the public API's own documentation: built and run
as a user would, its BVH parses with the frame count of the speech (python_speech_features +
parselmouth give the feature frames independently) and is byte for byte what `gesture-cli
generate` writes, since both are the same library call."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from gesture_train.trinity_features import trinity_demo_features
from harness import REPO, data_dir, example_exe, run_cli

TRINITY = "speech/trinity/audio3_20sec.wav"  # 44.1 kHz, the model's rate
ARCTIC = REPO / "examples" / "audio" / "arctic_a0007.wav"  # 16 kHz: resampled, band filled


@pytest.fixture(scope="module")
def example() -> Path:
    """The example built (debug profile here), with the workspace's features."""
    exe = example_exe("generate")
    assert exe.is_file(), f"cargo did not produce {exe}"
    return exe


def parse_bvh(path: Path) -> tuple[int, float, np.ndarray]:
    """Frames, frame time and the motion table of a BVH, checked against its own hierarchy."""
    lines = path.read_text().splitlines()
    assert lines[0] == "HIERARCHY", lines[0]
    start = lines.index("MOTION")
    channels = sum(
        int(line.split()[1]) for line in lines[:start] if line.strip().startswith("CHANNELS")
    )
    frames_line, time_line = lines[start + 1], lines[start + 2]
    assert frames_line.startswith("Frames:") and time_line.startswith("Frame Time:")
    frames = int(frames_line.split(":")[1])
    frame_time = float(time_line.split(":")[1])
    rows = [line.split() for line in lines[start + 3 :] if line.strip()]
    table = np.array(rows, dtype=np.float64)
    assert table.shape == (frames, channels), (table.shape, frames, channels)
    return frames, frame_time, table


def run_example(exe: Path, audio: Path, out: Path) -> str:
    proc = subprocess.run(
        [str(exe), str(audio), str(out)], check=False, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_example_writes_the_speech_as_a_bvh_like_the_cli(example: Path, tmp_path: Path) -> None:
    audio = data_dir() / TRINITY
    out = tmp_path / "example.bvh"
    printed = run_example(example, audio, out)
    frames, frame_time, table = parse_bvh(out)
    # The reference drops a trailing partial prosody block that gesture keeps: at most one more.
    reference = len(trinity_demo_features(audio))
    assert frames in (reference, reference + 1), (frames, reference)
    assert frame_time == pytest.approx(0.05)
    assert np.isfinite(table).all()
    assert f"{frames} frames of 46 joints at 20 fps" in printed, printed
    cli = tmp_path / "cli.bvh"
    run_cli("generate", audio, "-o", cli)
    assert out.read_bytes() == cli.read_bytes()
    print(f"example on {audio.name}: {frames} frames (reference features: {reference})")


def test_example_on_band_limited_speech_and_its_errors(example: Path, tmp_path: Path) -> None:
    out = tmp_path / "arctic.bvh"
    run_example(example, ARCTIC, out)
    frames, _, _ = parse_bvh(out)
    assert frames == 79, "README: 79 frames at 20 fps"
    cli = tmp_path / "cli.bvh"
    run_cli("generate", ARCTIC, "-o", cli)
    assert out.read_bytes() == cli.read_bytes()
    # It refuses to overwrite, and says why, like the CLI.
    again = subprocess.run(
        [str(example), str(ARCTIC), str(out)],
        check=False,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert again.returncode == 1, again.stderr
    assert again.stderr.startswith("error: ") and "arctic.bvh already exists" in again.stderr
    usage = subprocess.run(
        [str(example)], check=False, capture_output=True, text=True, timeout=60
    )
    assert usage.returncode == 2 and "usage: generate IN.wav OUT.bvh" in usage.stderr
