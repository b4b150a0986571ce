"""Times the Python references (python_speech_features + parselmouth) and
`gesture-cli features --preset mfcc+prosody` on the same 60 s of real speech, both pinned to one
CPU, and prints the ratio and the real-time factor.

Praat's pitch analysis runs on several threads of its own (OMP_NUM_THREADS does not reach it), so
"one thread" is enforced with the process's CPU affinity, which the CLI's process inherits.

Run from the repository root after `cargo build --release -p gesture-cli`:
    .venv/bin/python benches/reference_timing.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import parselmouth
import soundfile
from python_speech_features import mfcc

REPO = Path(__file__).resolve().parents[1]
WAV = REPO.parent / "shared/data/paired/zeggs/067_Speech_2_x_1_0.wav"
CLI = Path(os.environ.get("GESTURE_CLI", REPO / "target/release/gesture-cli"))


def reference(x: np.ndarray, fs: int) -> None:
    """What the original pipeline computed for MFCC+Pros (SPEC.md §3)."""
    m = mfcc(x * 32768, samplerate=fs, winlen=0.02, winstep=0.01, numcep=26, nfft=512)
    _ = m[: len(m) // 5 * 5].reshape(-1, 5, 26).mean(axis=1)
    snd = parselmouth.Sound(x, sampling_frequency=fs)
    pitch = snd.to_pitch(time_step=0.005)
    intensity = snd.to_intensity(time_step=0.005)
    times = np.arange(0, snd.get_total_duration() - 0.005, 0.005)
    _ = [pitch.get_value_at_time(t) for t in times]
    _ = [intensity.get_value(t) for t in times]


def best_of(n: int, f) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    x, fs = soundfile.read(str(WAV), dtype="float64")
    x = x[: 60 * fs]
    with tempfile.TemporaryDirectory() as tmp:
        clip = Path(tmp) / "minute.wav"
        soundfile.write(str(clip), x, fs, subtype="PCM_16")
        out = Path(tmp) / "f.npy"
        cmd = [str(CLI), "features", str(clip), "--preset", "mfcc+prosody", "-o", str(out),
               "--force"]
        subprocess.run(cmd, check=True)  # warm the file cache
        ours = best_of(5, lambda: subprocess.run(cmd, check=True))
    ref = best_of(3, lambda: reference(x, fs))
    print(f"audio: 60 s at {fs} Hz ({WAV.name})")
    print(f"python_speech_features + parselmouth: {ref * 1000:.1f} ms")
    print(f"gesture-cli features mfcc+prosody (whole process, decode included): {ours * 1000:.1f} ms")
    print(f"speed-up: {ref / ours:.1f}x; real-time factor: {60 / ours:.0f}x faster than real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
