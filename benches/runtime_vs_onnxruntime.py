"""Per-output-frame latency of the paper-size speech network (3 × dense 256, bidirectional GRU
256, 61-frame windows, 26 MFCC inputs), random weights: onnxruntime running the ONNX graph
window by window (the issue's baseline) and on batches of 64 windows, one thread, against `gesture-cli generate --from-features --raw` (shared
frame-wise work + our batched GRU kernel, one thread), on one minute of features. Prints the ratio.
In the same run it measures this core's f32 FMA peak (`examples/fma_peak`, built here with
`cargo build --release`, or the cargo profile in $GESTURE_PROFILE) and prints our time per frame against the floor that peak sets for the
recurrence's 48 MFLOP per output frame.

Run from the repository root after `cargo build --release -p gesture-cli`, on an otherwise idle
machine:
    .venv/bin/python benches/runtime_vs_onnxruntime.py
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))
from small_bundles import windows

CLI = Path(os.environ.get("GESTURE_CLI", REPO / "target/release/gesture-cli"))
D, H, C, K, FRAMES = 26, 256, 30, 384, 1200  # one minute at 20 fps
# The recurrence's work per output frame: each frame's window runs both directions over its
# 2C + 1 frames, each step a [3H, H] matrix times the state (the dense layers and the input
# projections are computed once per frame, shared by the windows, and are 2 % of it).
RECURRENT_FLOP = 2 * (2 * C + 1) * 3 * H * H * 2
# Runs of each timed command, the best kept: other work on a shared host only ever adds time,
# and three runs of ours left 1.32-1.44x for one build within two minutes.
RUNS = 7


def fma_peak() -> float:
    """This core's f32 FMA peak in FLOP/s, from `examples/fma_peak` (an optimised build)."""
    profile = os.environ.get("GESTURE_PROFILE", "release")
    subprocess.run(["cargo", "build", "-q", "--profile", profile, "-p", "gesture-core",
                    "--example", "fma_peak"], cwd=REPO, check=True)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / profile
    best = 0.0
    for _ in range(RUNS):
        out = subprocess.run([str(target / "examples/fma_peak")], check=True,
                             capture_output=True, text=True).stdout
        match = re.search(r"peak: ([0-9.]+) GFLOP/s", out)
        if match is None:
            raise SystemExit(f"fma_peak printed no peak: {out!r}")
        best = max(best, float(match.group(1)) * 1e9)
    return best


def paper_network(path: Path) -> None:
    rng = np.random.default_rng(0)

    def init(name: str, shape: tuple[int, ...], scale: float) -> TensorProto:
        return numpy_helper.from_array(rng.normal(0, scale, shape).astype(np.float32), name)

    inits = [init("w1", (D, 256), 0.2), init("b1", (256,), 0.1),
             init("w2", (256, 256), 0.06), init("b2", (256,), 0.1),
             init("w3", (256, 256), 0.06), init("b3", (256,), 0.1),
             init("W", (2, 3 * H, 256), 0.06), init("R", (2, 3 * H, H), 0.06),
             init("B", (2, 6 * H), 0.1), init("wo", (2 * H, K), 0.05), init("bo", (K,), 0.1),
             numpy_helper.from_array(np.array([0, -1], dtype=np.int64), "shape")]
    nodes = []
    x = "features"
    for i in (1, 2, 3):
        nodes += [helper.make_node("MatMul", [x, f"w{i}"], [f"m{i}"]),
                  helper.make_node("Add", [f"m{i}", f"b{i}"], [f"a{i}"]),
                  helper.make_node("Relu", [f"a{i}"], [f"r{i}"])]
        x = f"r{i}"
    nodes += [helper.make_node("Transpose", [x], ["xt"], perm=[1, 0, 2]),
              helper.make_node("GRU", ["xt", "W", "R", "B"], ["y", "y_h"], hidden_size=H,
                               direction="bidirectional"),
              helper.make_node("Transpose", ["y_h"], ["ht"], perm=[1, 0, 2]),
              helper.make_node("Reshape", ["ht", "shape"], ["flat"]),
              helper.make_node("MatMul", ["flat", "wo"], ["mo"]),
              helper.make_node("Add", ["mo", "bo"], ["out"])]
    graph = helper.make_graph(
        nodes, "paper", [helper.make_tensor_value_info("features", 1, ["batch", 2 * C + 1, D])],
        [helper.make_tensor_value_info("out", 1, ["batch", K])], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, str(path))


def bundle(root: Path) -> None:
    cfg = json.loads(subprocess.run([str(CLI), "features", "--preset", "mfcc", "--print-config"],
                                    check=True, capture_output=True, text=True).stdout)
    joints = K // 3
    manifest = {
        "format": "gesture-bundle", "version": 1, "name": "paper-size-random",
        "system": "aud2pose", "fps": 20.0, "features": cfg, "context": C,
        "padding": [0.0] * D, "input_norm": None,
        "networks": {"speech": {"file": "speech.onnx", "input": "features",
                                "input_shape": ["batch", 2 * C + 1, D], "output": "out",
                                "output_shape": ["batch", K]}},
        "output_norm": {"mean": [0.0] * K, "scale": [1.0] * K},
        "motion": {"units": "cm", "columns": "positions", "layout": "joint-xyz",
                   "hip_centred": False,
                   "joints": [{"name": f"j{i}", "parent": None if i == 0 else 0,
                               "offset": [0.0, 1.0, 0.0]} for i in range(joints)]},
        "postprocess": {"hip_center": False, "smooth": {"kind": "none"}},
    }
    (root / "bundle.json").write_text(json.dumps(manifest))
    paper_network(root / "speech.onnx")


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        bundle(root)
        feats = np.random.default_rng(1).normal(0, 1, (FRAMES, D)).astype(np.float32)
        np.save(root / "feats.npy", feats)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        sess = ort.InferenceSession(str(root / "speech.onnx"), opts,
                                    providers=["CPUExecutionProvider"])
        win = windows(feats, np.zeros(D, dtype=np.float32))
        sess.run(None, {"features": win[:8]})
        t0 = time.perf_counter()
        ref = np.concatenate([sess.run(None, {"features": win[i:i + 64]})[0]
                              for i in range(0, len(win), 64)])
        t_ort = time.perf_counter() - t0
        # The baseline: the same ONNX window by window (one inference run per window).
        t0 = time.perf_counter()
        one = np.concatenate([sess.run(None, {"features": win[i:i + 1]})[0]
                              for i in range(len(win))])
        t_ort1 = time.perf_counter() - t0
        cmd = [str(CLI), "generate", str(root / "feats.npy"), "--from-features", "--raw",
               "--model", str(root), "-o", str(root / "ours.npy"), "--format", "npy", "--force"]
        cmd.append("--threads=1")
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        subprocess.run(cmd, check=True, env=env)
        best = float("inf")
        for _ in range(RUNS):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, env=env)
            best = min(best, time.perf_counter() - t0)
        ours = np.load(root / "ours.npy")
        # The process's fixed cost (start, bundle load, tract's graph optimisation), which the
        # onnxruntime figures leave out (its session is made before timing): the same command
        # on one frame of features.
        np.save(root / "one.npy", feats[:1])
        one_cmd = [str(CLI), "generate", str(root / "one.npy"), "--from-features", "--raw",
                   "--model", str(root), "-o", str(root / "one-out.npy"), "--format", "npy",
                   "--force", "--threads=1"]
        load = float("inf")
        for _ in range(RUNS):
            t0 = time.perf_counter()
            subprocess.run(one_cmd, check=True, env=env)
            load = min(load, time.perf_counter() - t0)
    diff = float(max(np.abs(ours - ref).max(), np.abs(ours - one).max()))
    print(f"paper-size network, {FRAMES} output frames (1 min at 20 fps), one thread; "
          f"gesture-cli and the FMA peak best of {RUNS} runs")
    print(f"onnxruntime, window by window: {t_ort1 / FRAMES * 1e3:.3f} ms per frame")
    print(f"onnxruntime, all windows in batches of 64: {t_ort / FRAMES * 1e3:.3f} ms per frame")
    print(f"gesture-cli (whole process, load included): {best / FRAMES * 1e3:.3f} ms per frame")
    compute = best - load
    print(f"gesture-cli without its fixed {load * 1e3:.0f} ms (the same run on one frame): "
          f"{compute / FRAMES * 1e3:.3f} ms per frame")
    print(f"speed-up over window by window: {t_ort1 / best:.2f}x whole process, "
          f"{t_ort1 / compute:.2f}x without the load")
    print(f"speed-up over batches of 64: {t_ort / best:.2f}x whole process, "
          f"{t_ort / compute:.2f}x without the load")
    print(f"max |ours - onnxruntime| = {diff:.2e}")
    peak = fma_peak()
    floor = RECURRENT_FLOP / peak
    print(f"single-core f32 FMA peak (examples/fma_peak, same run): {peak / 1e9:.1f} GFLOP/s; "
          f"floor for the recurrence's {RECURRENT_FLOP / 1e6:.1f} MFLOP per frame: "
          f"{floor * 1e3:.3f} ms")
    print(f"gesture-cli without the load against that floor: {compute / FRAMES / floor:.2f}x "
          f"(target 1.25x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
