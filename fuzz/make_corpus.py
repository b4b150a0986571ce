"""Writes the seed corpora under fuzz/corpus/ from the real files in ../shared/data: BVH files
cut to a few frames, a tenth of a second of speech in several encodings, the shipped manifest.

    .venv/bin/python fuzz/make_corpus.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import soundfile as sf

ROOT = Path(__file__).resolve().parent
DATA = ROOT.parent.parent / "shared" / "data"


def cut_bvh(src: Path, frames: int) -> str:
    text = src.read_text()
    newline = "\r\n" if "\r\n" in text else "\n"
    lines = text.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.strip().startswith("Frames:"))
    lines[at] = f"Frames: {frames}"
    return newline.join(lines[: at + 2 + frames]) + newline


def main() -> None:
    bvh = ROOT / "corpus" / "bvh"
    bvh.mkdir(parents=True, exist_ok=True)
    for name, src in [("mixamo", DATA / "bvh/misc/mixamo_rig.bvh"),
                      ("crlf", DATA / "bvh/misc/mocapbank_crlf.bvh"),
                      ("bandai", DATA / "bvh/bandai/dataset-1_bow_normal_001.bvh"),
                      ("zeggs", DATA / "paired/zeggs/067_Speech_2_x_1_0.bvh")]:
        (bvh / f"{name}.bvh").write_bytes(cut_bvh(src, 2).encode())

    audio = ROOT / "corpus" / "audio"
    audio.mkdir(parents=True, exist_ok=True)
    x, sr = sf.read(str(DATA / "speech/arctic/arctic_a0007.wav"), dtype="float32")
    clip = x[int(0.5 * sr) : int(0.5 * sr) + 400]
    stereo = np.stack([clip, -clip], axis=1)
    for name, data, fmt, subtype in [
        ("pcm16.wav", clip, "WAV", "PCM_16"), ("pcm24.wav", clip, "WAV", "PCM_24"),
        ("float.wav", clip, "WAV", "FLOAT"), ("double.wav", clip, "WAV", "DOUBLE"),
        ("stereo.wav", stereo, "WAV", "PCM_16"), ("u8.wav", clip, "WAV", "PCM_U8"),
        ("clip.flac", clip, "FLAC", "PCM_16"), ("clip.ogg", clip, "OGG", "VORBIS"),
    ]:
        sf.write(str(audio / name), data, sr, format=fmt, subtype=subtype)

    manifest = ROOT / "corpus" / "manifest"
    manifest.mkdir(parents=True, exist_ok=True)
    shipped = json.loads((ROOT.parent / "models/default/bundle.json").read_text())
    (manifest / "default.json").write_text(json.dumps(shipped))
    for key in ("padding", "output_norm", "input_norm"):  # small variants, same structure
        small = dict(shipped)
        small.pop(key, None)
        (manifest / f"without-{key}.json").write_text(json.dumps(small))


if __name__ == "__main__":
    main()
