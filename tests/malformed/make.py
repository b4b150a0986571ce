"""Writes the committed malformed-input suite: damaged audio, BVH and model bundles, each small.

Run from the repository root with the test venv (`.venv/bin/python tests/malformed/make.py`);
the files it writes are committed, so the suite does not depend on this script's environment.
Audio is cut from CMU ARCTIC (free for any use, see examples/audio/COPYING.arctic); BVH files are
variants of a small hand-written hierarchy; bundles hold tiny random graphs. What each file must
be refused with is in cases.json, checked by tests/python/test_malformed.py.
"""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import onnx
import soundfile
from onnx import TensorProto, helper, numpy_helper

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SOURCE = REPO / "examples" / "audio" / "arctic_a0007.wav"


def clip(seconds: float = 0.5) -> tuple[np.ndarray, int]:
    """The first `seconds` of speech of the ARCTIC example, as float32 mono."""
    x, fs = soundfile.read(str(SOURCE), dtype="float32")
    start = int(0.4 * fs)
    return x[start : start + int(seconds * fs)], int(fs)


def wav_bytes(samples: np.ndarray, fs: int, *, channels: int = 1) -> bytes:
    """A canonical 44-byte-header 16-bit PCM WAV of `samples` (interleaved already)."""
    data = (np.clip(samples, -1, 1) * 32767).astype("<i2").tobytes()
    return riff(1, channels, fs, 16, data)


def riff(tag: int, channels: int, fs: int, bits: int, data: bytes) -> bytes:
    """RIFF/WAVE with a `fmt ` chunk and a `data` chunk."""
    block = channels * bits // 8
    fmt = struct.pack("<HHIIHH", tag, channels, fs, fs * block, block, bits)
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"data" + struct.pack("<I", len(data)) + data
    return b"RIFF" + struct.pack("<I", len(body)) + body


def audio(d: Path) -> None:
    d.mkdir(parents=True, exist_ok=True)
    x, fs = clip()
    good = wav_bytes(x, fs)
    (d / "zero-length.wav").write_bytes(b"")
    (d / "truncated-header.wav").write_bytes(good[:30])
    (d / "truncated-data.wav").write_bytes(good[: 44 + 2000])
    # Float WAVs holding NaN / infinity in the middle of speech.
    for name, bad in (("nan-samples.wav", np.nan), ("inf-samples.wav", np.inf)):
        y = x.copy()
        y[1234] = bad
        (d / name).write_bytes(riff(3, 1, fs, 32, y.astype("<f4").tobytes()))
    (d / "zero-channels.wav").write_bytes(riff(1, 0, fs, 16, good[44:]))
    (d / "zero-rate.wav").write_bytes(riff(1, 1, 0, 16, good[44:]))
    (d / "too-many-channels.wav").write_bytes(riff(1, 100, fs, 16, good[44 : 44 + 200 * 40]))
    (d / "rate-too-high.wav").write_bytes(riff(1, 1, 768_000, 16, good[44:]))
    (d / "unknown-codec.wav").write_bytes(riff(0x1234, 1, fs, 16, good[44:]))
    (d / "not-audio.wav").write_text("this is a text file with a .wav name\n")
    # A whole recording (4.0 s) for the duration limit (the test lowers it to 1 s).
    # (The duration limit is checked on examples/audio/arctic_a0007.wav, 4.0 s, with a 1 s limit.)
    # MP3: random bytes, a file cut inside its first frame, and frames whose payload is garbage.
    rng = np.random.default_rng(7)
    (d / "random-bytes.mp3").write_bytes(rng.integers(0, 256, 4000, dtype=np.uint8).tobytes())
    mp3 = d / "_speech.mp3"
    soundfile.write(str(mp3), x, fs, format="MP3", subtype="MPEG_LAYER_III")
    raw = mp3.read_bytes()
    mp3.unlink()
    frame = raw.find(b"\xff\xfb")
    if frame < 0:
        frame = raw.find(b"\xff\xf3")
    assert frame >= 0, "no MPEG frame sync in the encoded clip"
    (d / "truncated-in-header.mp3").write_bytes(raw[: frame + 2])
    garbled = bytearray(raw)
    # Keep every frame header (sync + 2 bytes) but scramble everything between them.
    syncs = [i for i in range(frame, len(raw) - 1) if raw[i] == 0xFF and raw[i + 1] & 0xE0 == 0xE0]
    for a, b in zip(syncs, syncs[1:] + [len(raw)]):
        for i in range(a + 4, b):
            garbled[i] = rng.integers(0, 256)
    (d / "garbled-frames.mp3").write_bytes(bytes(garbled))


HIERARCHY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT RightArm
    {
      OFFSET -15 30 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET -25 0 0
      }
    }
  }
}
"""


def frames(n: int) -> str:
    rows = [" ".join(f"{v:.2f}" for v in [0, 90, 0, 0, 0, 0, 0, 5 * k, 0, 10 * k, 0, 0]) for k in range(n)]
    return "\n".join(rows) + "\n"


def motion(n: int, declared: int | None = None, ft: str = "0.05") -> str:
    return f"MOTION\nFrames: {n if declared is None else declared}\nFrame Time: {ft}\n" + frames(n)


def bvh(d: Path) -> None:
    d.mkdir(parents=True, exist_ok=True)
    good = HIERARCHY + motion(4)
    cases = {
        "empty.bvh": "",
        "binary-garbage.bvh": None,
        "no-motion.bvh": HIERARCHY,
        "unclosed-joint.bvh": HIERARCHY[: HIERARCHY.rindex("}")],
        "too-few-frames.bvh": HIERARCHY + motion(3, declared=10),
        "too-many-frames.bvh": HIERARCHY + motion(5, declared=4),
        "bad-frame-count.bvh": HIERARCHY + "MOTION\nFrames: many\nFrame Time: 0.05\n" + frames(2),
        "negative-frame-time.bvh": HIERARCHY + motion(2, ft="-0.05"),
        "nan-value.bvh": good.replace("0.00 90.00 0.00 0.00 0.00 0.00 0.00 5.00",
                                      "0.00 nan 0.00 0.00 0.00 0.00 0.00 5.00", 1),
        "not-a-number.bvh": good.replace("5.00", "5.0.0", 1),
        "short-frame-line.bvh": HIERARCHY + motion(4).replace(" 10.00 0.00 0.00\n", " 10.00 0.00\n", 1),
        "unknown-channel.bvh": good.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Wrotation Yrotation", 1),
        "repeated-channel.bvh": good.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Zrotation Yrotation", 1),
        "seven-channels.bvh": good.replace("CHANNELS 6 Xposition", "CHANNELS 7 Xposition", 1),
        "duplicate-joint.bvh": good.replace("JOINT RightArm", "JOINT Spine", 1),
        "too-many-joints.bvh": good,
        "frames-over-limit.bvh": HIERARCHY + motion(2, declared=1_728_001),
        "deep-nesting.bvh": deep(600),
    }
    for name, text in cases.items():
        if text is None:
            rng = np.random.default_rng(3)
            (d / name).write_bytes(rng.integers(0, 256, 3000, dtype=np.uint8).tobytes())
        else:
            (d / name).write_text(text)


def deep(n: int) -> str:
    """A chain of `n` nested joints: hostile recursion depth."""
    open_ = "".join(f"JOINT J{k}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n" for k in range(n))
    close = "End Site\n{\nOFFSET 0 1 0\n}\n" + "}\n" * n
    head = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    return head + open_ + close + "}\nMOTION\nFrames: 1\nFrame Time: 0.05\n" + " ".join(["0"] * (6 + n)) + "\n"


def bundles(d: Path) -> None:
    """Tiny Aud2Pose bundles (a Dense → GRU → Dense speech net) broken one way each."""
    sys.path.insert(0, str(REPO / "tests" / "python"))
    from small_bundles import write_bundle

    cli = str(REPO / "target" / "debug" / "gesture-cli")
    features = json.loads(subprocess.run(
        [cli, "features", "--preset", "mfcc", "--print-config"], check=True, capture_output=True, text=True
    ).stdout)
    padding = json.loads(subprocess.run(
        [cli, "features", "--preset", "mfcc", "--print-padding"], check=True, capture_output=True, text=True
    ).stdout)
    base = d / "_base"
    write_bundle(
        base, features, padding, system="aud2pose", joints=3, direction="forward",
        activations=["Sigmoid", "Tanh"], linear_before_reset=1, seed=5,
    )
    manifest = json.loads((base / "bundle.json").read_text())
    model = onnx.load(str(base / "speech.onnx"))

    def variant(
        name: str,
        edit_manifest: Callable[[dict], object] | None = None,
        edit_graph: Callable[[onnx.ModelProto], None] | None = None,
    ) -> Path:
        out = d / name
        if out.exists():
            shutil.rmtree(out)
        out.mkdir(parents=True)
        m = json.loads(json.dumps(manifest))
        if edit_manifest:
            edit_manifest(m)
        g = onnx.ModelProto()
        g.CopyFrom(model)
        if edit_graph:
            edit_graph(g)
        onnx.save(g, str(out / "speech.onnx"))
        (out / "bundle.json").write_text(json.dumps(m, indent=1))
        return out

    def net(m: dict) -> dict:
        return m["networks"]["speech"]

    variant("escaping-path", lambda m: net(m).update(file="../escaping-path-target.onnx"))
    variant("absolute-path", lambda m: net(m).update(file="/etc/passwd"))
    link = variant("symlink-escape")
    (link / "speech.onnx").unlink()
    (link / "speech.onnx").symlink_to("../absolute-path/speech.onnx")
    variant("wrong-window", lambda m: net(m)["input_shape"].__setitem__(1, 62))
    variant("wrong-feature-dims", lambda m: net(m)["input_shape"].__setitem__(2, 27))
    variant("output-vs-layout", lambda m: (net(m)["output_shape"].__setitem__(1, 12),
                                           m["output_norm"].update(mean=[0.0] * 12, scale=[1.0] * 12)))
    variant("unknown-version", lambda m: m.update(version=2))
    variant("unknown-field", lambda m: m.update(extra=1))
    missing = variant("missing-graph")
    (missing / "speech.onnx").unlink()
    notonnx = variant("not-onnx")
    (notonnx / "speech.onnx").write_text("not a graph\n")
    badjson = variant("invalid-json")
    (badjson / "bundle.json").write_text('{"format": "gesture-bundle", "version": 1,\n')

    def giant_initializer(g: onnx.ModelProto) -> None:
        w = g.graph.initializer[0]
        w.ClearField("raw_data")
        w.ClearField("float_data")
        del w.dims[:]
        w.dims.extend([1 << 40, 1 << 40])

    def overdeclared_initializer(g: onnx.ModelProto) -> None:
        w = g.graph.initializer[0]
        data = numpy_helper.to_array(w).ravel()[:10]
        w.ClearField("raw_data")
        w.ClearField("float_data")
        w.float_data.extend(data.tolist())

    def giant_constant_of_shape(g: onnx.ModelProto) -> None:
        shape = numpy_helper.from_array(np.array([100_000, 100_000, 100], dtype=np.int64), "giant_shape")
        g.graph.initializer.append(shape)
        node = helper.make_node("ConstantOfShape", ["giant_shape"], ["giant_zeros"], name="giant",
                                value=helper.make_tensor("v", TensorProto.FLOAT, [1], [0.0]))
        g.graph.node.insert(0, node)

    def giant_input(g: onnx.ModelProto) -> None:
        dims = g.graph.input[0].type.tensor_type.shape.dim
        dims[0].ClearField("dim_param")
        dims[0].dim_value = 1 << 30

    variant("giant-initializer", edit_graph=giant_initializer)
    variant("initializer-holds-less", edit_graph=overdeclared_initializer)
    variant("giant-constant-of-shape", edit_graph=giant_constant_of_shape)
    variant("giant-input", edit_graph=giant_input)
    variant("over-size-limit")
    shutil.rmtree(base)


def main() -> None:
    audio(HERE / "audio")
    bvh(HERE / "bvh")
    bundles(HERE / "bundles")


if __name__ == "__main__":
    main()
