"""The whole pipeline side by side, in one run: `gesture-cli generate` on the held-out 62 s
BEAT recording (16 kHz speech, the built-in model) against the Python pipeline a user would
otherwise run in one process, imports included: python_speech_features + parselmouth features
(gesture_train.trinity_features), the bundle's ONNX graphs in onnxruntime window by window, the
de-normalisation and the model's Savitzky–Golay smoothing (scipy). Prints both, their ratio and
our CPU / wall, then `generate --threads 1`, the `trinity-demo` features on one thread (CPU per
minute of speech) and the 4 s ARCTIC clip end to end (wall).

Run from the repository root after `cargo build --release -p gesture-cli`, on an otherwise idle
machine:
    .venv/bin/python benches/pipeline_vs_python.py [--runs N]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("GESTURE_SHARED", REPO.parent / "shared"))
BEAT = SHARED / "data/speech/beat/2_scott_0_103_103.wav"
ARCTIC = SHARED / "data/speech/arctic/arctic_a0007.wav"
CLI = Path(os.environ.get("GESTURE_CLI", REPO / "target/release/gesture-cli"))

# The Python pipeline, run as its own process (`python -c`) so that its imports are timed too.
PYTHON_PIPELINE = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
import onnxruntime as ort
from scipy.signal import savgol_filter
from gesture_train.trinity_features import context_windows, trinity_demo_features
t1 = time.perf_counter()
bundle, wav = sys.argv[1], sys.argv[2]
m = json.load(open(f"{bundle}/bundle.json"))
opts = ort.SessionOptions()
opts.intra_op_num_threads = 1
opts.inter_op_num_threads = 1
speech = ort.InferenceSession(f"{bundle}/{m['networks']['speech']['file']}", opts)
decoder = ort.InferenceSession(f"{bundle}/{m['networks']['motion_decoder']['file']}", opts)
x = trinity_demo_features(wav).astype(np.float32)
windows = context_windows(x, np.asarray(m["padding"], np.float32), m["context"])
codes = [speech.run(None, {"features": w[None]})[0] for w in windows]
motion = np.concatenate([decoder.run(None, {"code": c})[0] for c in codes])
norm = m["output_norm"]
motion = motion * np.asarray(norm["scale"], np.float32) + np.asarray(norm["mean"], np.float32)
s = m["postprocess"]["smooth"]
motion = savgol_filter(motion, s["window"], s["order"], axis=0)
t2 = time.perf_counter()
print(f"{t1 - t0:.4f} {t2 - t1:.4f} {motion.shape[0]}")
"""


def timed(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, str]:
    """(wall s, CPU s of the child, stdout) of one run of `cmd`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stdout


def best(runs: int, cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, str]:
    """The run with the least wall time of `runs`."""
    return min((timed(cmd, env) for _ in range(runs)), key=lambda r: r[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    for p in (CLI, BEAT, ARCTIC):
        if not p.exists():
            print(f"error: {p} is missing", file=sys.stderr)
            return 2
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"{cores} cores; {CLI}; best of {args.runs} runs")
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.bvh"
        ours = best(args.runs, [str(CLI), "generate", str(BEAT), "-o", str(out), "--force"])
        one = best(args.runs, [str(CLI), "generate", str(BEAT), "-o", str(out), "--force",
                               "--threads", "1"])
        py = best(max(1, args.runs // 2), [sys.executable, "-c", PYTHON_PIPELINE,
                                           str(REPO / "models/default"), str(BEAT)], env)
        imports, work, frames = py[2].split()
        feats = best(args.runs, [str(CLI), "features", str(BEAT), "--preset", "trinity-demo",
                                 "-o", str(Path(tmp) / "f.npy"), "--force", "--threads", "1"])
        short = best(args.runs, [str(CLI), "generate", str(ARCTIC), "-o", str(out), "--force"])
    minutes = 62.0 / 60.0  # the BEAT recording's length, 62 s
    print(f"Python pipeline (one process): {py[0]:.3f} s wall ({float(imports):.3f} s imports, "
          f"{float(work):.3f} s work, {frames} frames)")
    print(f"gesture-cli generate:          {ours[0]:.3f} s wall, CPU/wall {ours[1] / ours[0]:.2f}"
          f"  → {py[0] / ours[0]:.1f}× the Python process, "
          f"{float(work) / ours[0]:.1f}× its work alone")
    print(f"generate --threads 1:          {one[0]:.3f} s wall, CPU/wall {one[1] / one[0]:.2f}"
          f"  → {py[0] / one[0]:.1f}×")
    print(f"features trinity-demo, 1 thread: {feats[1] / minutes:.3f} s CPU per minute of speech")
    print(f"generate, 4 s ARCTIC clip:     {short[0] * 1000:.0f} ms wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
