"""Imports the authors' published English model into a gesture bundle (SPEC.md §8).

    python -m gesture_train.import_original SRC DST [--force] [--check-audio WAV]

SRC is `kucherenko2021-trinity-demo/` (Keras HDF5 speech network, TF1 checkpoint of the motion
autoencoder, `max_val.npy`, `mean_pose.npy`, LICENSE). The importer reads them without Keras or
TensorFlow, exports SpeechE and MotionD as ONNX, runs both graphs with onnxruntime on context
windows of real speech and compares them with the float64 NumPy reference; it refuses to write when
any difference exceeds `TOLERANCE`. The bundle is written to a temporary directory beside DST,
validated, then renamed into place.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import onnx

from gesture_train import bundle
from gesture_train.keras_h5 import GRU, Dense, KerasModel, read_keras_h5
from gesture_train.onnx_export import OPSET, export_motion_decoder, export_speech_encoder
from gesture_train.reference import MotionDecoder, sigmoid, speech_forward
from gesture_train.tf_checkpoint import read_checkpoint

#: Largest accepted |ONNX − reference| on codes and on normalised decoded poses.
TOLERANCE = 1e-4
#: Context C of the original model: windows of 2C+1 = 61 frames.
CONTEXT = 30
SPEECH_FILE = "Model_MFCC_Pros_Best.hdf5"
CHECKPOINT = Path("DAE_checkpoints") / "chkpt-final"
#: Checkpoint tensors of the decoder half ([code → 138], the DAE's second layer); matrix1/bias1
#: are the encoder, `Var/*_pretr` and `Var/bias1_out` leftovers of layer-wise pretraining.
DECODER_TENSORS = ("AE_Variables/Variables/matrix2", "AE_Variables/Variables/bias2")
ENCODER_TENSORS = ("AE_Variables/Variables/matrix1", "AE_Variables/Variables/bias1")
SOURCE_REPO = (
    "https://github.com/GestureGeneration/Speech_driven_gesture_generation_with_autoencoder"
)


class ImportFailure(RuntimeError):
    """The source files do not match the expected model, or the export failed its checks."""


@dataclass(frozen=True)
class OriginalModel:
    """The authors' networks as read from SRC."""

    speech: KerasModel
    decoder: MotionDecoder


def _load_vector(path: Path, length: int) -> np.ndarray:
    """A float64 vector of `length` from an .npy file (no pickles)."""
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise ImportFailure(f"{path}: cannot read as .npy: {err}") from err
    if array.shape != (length,) or not np.issubdtype(array.dtype, np.floating):
        raise ImportFailure(f"{path}: expected {length} floats, got {array.dtype} {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ImportFailure(f"{path}: holds non-finite values")
    return array.astype(np.float64)


def load_original(src: Path) -> OriginalModel:
    """Reads the speech network, the decoder weights and the normalisation vectors from SRC.

    Checks what SPEC.md §8 claims about them: one forward last-state GRU with hard-sigmoid gates
    and reset_after=False, (61, 30) input, and a decoder whose code width is the speech output.
    """
    speech = read_keras_h5(src / SPEECH_FILE)
    grus = [layer for layer in speech.layers if isinstance(layer, GRU)]
    if len(grus) != 1:
        raise ImportFailure(f"{src / SPEECH_FILE}: expected one GRU layer, found {len(grus)}")
    gru = grus[0]
    if (gru.recurrent_activation, gru.activation, gru.reset_after) != (
        "hard_sigmoid",
        "tanh",
        False,
    ):
        raise ImportFailure(
            f"{src / SPEECH_FILE}: GRU {gru.name} is {gru.recurrent_activation}/{gru.activation}"
            f" reset_after={gru.reset_after}, expected hard_sigmoid/tanh reset_after=False"
        )
    if speech.input_shape != (2 * CONTEXT + 1, 30):
        raise ImportFailure(f"{src / SPEECH_FILE}: input shape {speech.input_shape} != (61, 30)")

    prefix = src / CHECKPOINT
    tensors = read_checkpoint(prefix)
    missing = [n for n in DECODER_TENSORS + ENCODER_TENSORS if n not in tensors]
    if missing:
        raise ImportFailure(f"{prefix}.index: missing tensors {missing}")
    w2, b2 = (tensors[n] for n in DECODER_TENSORS)
    w1, b1 = (tensors[n] for n in ENCODER_TENSORS)
    pose_dim, code = w1.shape
    if w2.shape != (code, pose_dim) or b2.shape != (pose_dim,) or b1.shape != (code,):
        raise ImportFailure(
            f"{prefix}.index: decoder {w2.shape}/{b2.shape} does not mirror encoder {w1.shape}"
        )
    dense = [layer for layer in speech.layers if isinstance(layer, Dense)]
    if not dense or dense[-1].kernel.shape[1] != code:
        width = dense[-1].kernel.shape[1] if dense else None
        raise ImportFailure(f"{src / SPEECH_FILE}: output width {width} != decoder code {code}")
    max_val = _load_vector(src / "max_val.npy", pose_dim)
    mean_pose = _load_vector(src / "mean_pose.npy", pose_dim)
    if pose_dim != 3 * len(bundle.TRINITY_JOINTS):
        raise ImportFailure(f"{prefix}: {pose_dim} pose columns, expected 46 joints × 3")
    return OriginalModel(speech, MotionDecoder([(w2, b2)], max_val, mean_pose))


def check_parity(
    original: OriginalModel,
    speech_onnx: onnx.ModelProto,
    decoder_onnx: onnx.ModelProto,
    windows: np.ndarray,
) -> dict[str, float]:
    """Runs both graphs with onnxruntime on `windows` and measures them against the reference.

    Returns max absolute differences: `code` (SpeechE), `motion_normalised` (MotionD on the
    reference codes), `chain_normalised` and `chain_cm` (SpeechE→MotionD vs the float64 chain,
    before/after de-normalisation), and `code_vs_sigmoid_gates` (how far the ONNX codes are from
    a reference run with sigmoid gates; large means the hard-sigmoid really matters).
    """
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    providers = ["CPUExecutionProvider"]
    speech = ort.InferenceSession(speech_onnx.SerializeToString(), opts, providers=providers)
    decoder = ort.InferenceSession(decoder_onnx.SerializeToString(), opts, providers=providers)
    x = np.asarray(windows, dtype=np.float32)
    code_onnx = speech.run(["code"], {"features": x})[0].astype(np.float64)
    code_ref = speech_forward(original.speech, x)
    code_sig = speech_forward(original.speech, x, gate=sigmoid)
    dec = original.decoder
    motion_ref = dec.decode_normalised(code_ref)
    motion_onnx = decoder.run(["motion"], {"code": code_ref.astype(np.float32)})[0]
    chain_onnx = decoder.run(["motion"], {"code": code_onnx.astype(np.float32)})[0]
    return {
        "windows": float(len(x)),
        "code": float(np.max(np.abs(code_onnx - code_ref))),
        "motion_normalised": float(np.max(np.abs(motion_onnx - motion_ref))),
        "chain_normalised": float(np.max(np.abs(chain_onnx - motion_ref))),
        "chain_cm": float(
            np.max(np.abs(dec.denormalise(chain_onnx.astype(np.float64)) - dec.decode(code_ref)))
        ),
        "code_vs_sigmoid_gates": float(np.max(np.abs(code_onnx - code_sig))),
    }


def _sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _provenance(src: Path, audio: Path, metrics: dict[str, float]) -> dict[str, Any]:
    """The manifest's provenance block: sources with hashes, data, conversion and checks."""
    files = [SPEECH_FILE, f"{CHECKPOINT}.index", f"{CHECKPOINT}.data-00000-of-00001"]
    files += ["max_val.npy", "mean_pose.npy"]
    return {
        "source": f"the paper authors' published English model ({SOURCE_REPO}, Apache-2.0)",
        "paper": "Kucherenko, Hasegawa, Kaneko, Henter & Kjellström, 'Moving fast and slow',"
        " IJHCI 37(14), 2021",
        "data": "Trinity Speech-Gesture dataset (Ferstl & McDonnell 2018); non-commercial use",
        "epochs": None,
        "converted_by": "gesture_train.import_original (h5py + own TF tensor-bundle reader,"
        f" onnx.helper export, opset {OPSET})",
        "source_files": {name: _sha256(src / name) for name in files},
        "checked_on": f"{audio.name}: {int(metrics['windows'])} windows, onnxruntime vs float64"
        f" NumPy reference, tolerance {TOLERANCE}",
        "metrics": {k: v for k, v in metrics.items() if k != "windows"},
    }


def _model_card(manifest: dict[str, Any], metrics: dict[str, float], audio: Path) -> str:
    """MODEL_CARD.md text: origin, licences, conversion, checks with measured figures, inputs."""
    m = metrics
    return f"""# kucherenko2021-trinity-demo

Aud2Repr2Pose model of Kucherenko et al. (2021), "Moving fast and slow: Analysis of
representations and post-processing in speech-driven automatic gesture generation" (IJHCI 37(14)),
as published by the authors for their English (Trinity) demo, converted to this project's bundle
format (docs/bundle-format.md).

## Where the weights come from
- Published by the paper's authors with their code, {SOURCE_REPO},
  under the Apache License 2.0 (copied here as `LICENSE`).
- Trained on the Trinity Speech-Gesture dataset (Ferstl & McDonnell 2018, ~3 h of one actor),
  whose terms allow non-commercial research use only. Using this model's output commercially is
  not covered by those terms.

## What it is
- `speech_encoder.onnx` (SpeechE): `features` [batch, 61, 30] → `code` [batch, 112]. 2 ×
  [frame-wise Dense 256 → BatchNorm → ReLU] → GRU 128 (one ONNX `GRU` node: hard-sigmoid gates
  α = 0.2, β = 0.5, tanh, linear_before_reset = 0; last state) → BatchNorm → ReLU → Dense 112.
  Inference BatchNorms (Keras ε = 1e-3, moving statistics) are folded into the preceding Dense or
  written as Mul/Add after the GRU; dropout is dropped. float32.
- `motion_decoder.onnx` (MotionD): `code` [batch, 112] → `motion` [batch, 138] =
  tanh(code · W + b), normalised units; `output_norm` turns it into cm:
  `y · (max_val + 1e-15) + mean_pose` (the original's de-normalisation). The decoder is run
  deterministically (no dropout).
- Output: 46 upper-body joints × (x, y, z), hip-centred, cm (joint order and parents in
  `bundle.json`; rest offsets are mean-pose differences). BVH and glTF outputs are written on
  `motion.rest`: the typical bones of the model's own output for `{audio.name}` (median lengths,
  rigid layouts of the chest and hands), measured at import. Default post-processing:
  hip-centring, Savitzky–Golay (window 9, order 3).

## Input conditions
- Speech at **44.1 kHz** (the training rate; other rates are resampled by the runtime), mono
  (channels averaged), 16-bit scale samples for the MFCCs.
- Features `trinity-demo` (30 dims at 20 fps): 26 MFCCs (python_speech_features 0.6 semantics,
  window 66.7 ms, hop 16.7 ms, nfft 512 so frames are truncated, every 3rd frame) then
  [intensity, Δintensity, log-F0, ΔF0] from Praat at 5.56 ms averaged over 9 frames. No input
  normalisation. Windows of 61 frames, padded with the features of silence (c0 = ln(eps) ≈
  −36.04, other MFCCs and prosody 0).

## How it was converted
`python -m gesture_train.import_original ../shared/data/pretrained/kucherenko2021-trinity-demo
models/default --force`: the Keras HDF5 file is read with h5py (architecture from
`model_config`, weights by name), the TF1 checkpoint with the project's own tensor-bundle reader
(checksums verified; decoder = `AE_Variables/Variables/matrix2`, `bias2`), and the graphs are
built with `onnx.helper` at opset {OPSET}. No Keras, TensorFlow or torch involved.

## What it was checked against
onnxruntime running the exported graphs on {int(m["windows"])} real speech windows
(`{audio.name}`, Trinity actor, trinity-demo features computed with python_speech_features and
parselmouth) against a float64 NumPy implementation of the Keras layers (Keras GRU semantics:
hard_sigmoid(x) = clip(0.2x + 0.5, 0, 1), gate order z, r, h, reset_after = False). Maximum
absolute differences (the import refuses to write above {TOLERANCE}):

| quantity | max abs difference |
|---|---|
| code (SpeechE) | {m["code"]:.3g} |
| normalised pose (MotionD on reference codes) | {m["motion_normalised"]:.3g} |
| normalised pose (SpeechE → MotionD chain) | {m["chain_normalised"]:.3g} |
| pose in cm (chain, after de-normalisation) | {m["chain_cm"]:.3g} cm |

For contrast, the same reference with sigmoid instead of hard-sigmoid gates is
{m["code_vs_sigmoid_gates"]:.3g} away from the exported codes: the gate function matters.

## Notes
- The hip joint's columns have `max_val = 0` (the training data was hip-centred), so their
  scale is 1e-15 and they decode to exactly 0.
- The authors' `predict.py` (as published) applied the Savitzky–Golay filter (9, 3) to the
  predicted *codes* before decoding; this bundle's default applies it to the decoded poses
  (SPEC.md §8). The two differ slightly because the decoder is non-linear.
- The authors padded with the MFCCs of a `silence.wav` file; this bundle uses the MFCCs of an
  all-zero signal (SPEC.md §3.4).

## On the gesture runtime
- `gesture-cli` runs this bundle with its own GRU kernel (tract alone would run sigmoid gates,
  sonos/tract issue 2751). Checked by `tests/python/test_default_model.py`: a NumPy forward pass
  written from the stored weights matches `gesture-cli generate` within 2.4e-6 (normalised
  units; 2.7e-4 cm) on 399 windows of Trinity speech, and the `trinity-demo` features of the Rust
  crate match python_speech_features 0.6 + parselmouth within 1.9e-6 (MFCC) and 1.2e-6
  (prosody).
- **Input that is not like the training audio.** The MFCCs see the whole band up to 22 kHz;
  most recordings people have are 16 kHz. `gesture-cli generate` resamples such input to
  44.1 kHz, adds a stationary noise floor above the old Nyquist frequency (white noise through
  an 8th-order Butterworth high-pass, −33 dB re the recording's RMS; `--no-band-fill` turns it
  off) and warns. Measured on the Trinity clip after a 16 kHz round trip, against the motion of
  the full-band original (`tests/python/test_default_model.py`):

  | input | wrist mean speed | Hellinger (wrist speeds) | APE |
  |---|---|---|---|
  | 44.1 kHz original | 25.4 cm/s | 0 | 0 |
  | 16 kHz, resampled only | 29.4 cm/s | 0.148 | 33.8 cm |
  | 16 kHz, resampled + noise floor (default) | 29.5 cm/s | 0.112 | 10.6 cm |

  Floors of −36 … −22 dB all beat plain resampling (APE 12–18 cm); −33 dB sat in the best
  range. The floor cannot restore the missing band's content: use full-band recordings where
  you can.
"""


def import_original(src: Path, dst: Path, force: bool, audio: Path) -> dict[str, float]:
    """Converts SRC into the bundle DST (atomically); returns the parity metrics.

    Raises ImportFailure when DST exists without `force`, or the parity check fails.
    """
    from gesture_train.trinity_features import context_windows, trinity_demo_features

    if dst.exists() and not force:
        raise ImportFailure(f"{dst}: already exists (use --force to replace it)")
    original = load_original(src)
    speech_onnx = export_speech_encoder(original.speech)
    decoder_onnx = export_motion_decoder(original.decoder)

    padding = np.array(bundle.silence_padding())
    windows = context_windows(trinity_demo_features(audio), padding, CONTEXT)
    metrics = check_parity(original, speech_onnx, decoder_onnx, windows)
    worst = max(metrics["code"], metrics["motion_normalised"], metrics["chain_normalised"])
    if not worst <= TOLERANCE:
        raise ImportFailure(
            f"ONNX differs from the reference by {worst:.3g} > {TOLERANCE}; nothing written"
        )

    manifest = bundle.trinity_demo_manifest(
        mean_pose=original.decoder.mean_pose,
        max_val=original.decoder.max_val,
        code_size=original.decoder.code_size,
        context=CONTEXT,
        provenance=_provenance(src, audio, metrics),
    )
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dst.name}.tmp-", dir=dst.parent))
    try:
        onnx.save(speech_onnx, str(tmp / "speech_encoder.onnx"))
        onnx.save(decoder_onnx, str(tmp / "motion_decoder.onnx"))
        bundle.write_manifest(tmp, manifest)
        # The skeleton BVH and glTF outputs are written on: the typical bones of the model's
        # output, measured on the parity clip with the bundle just written.
        manifest["motion"]["rest"] = bundle.measure_rest(tmp, audio)
        bundle.write_manifest(tmp, manifest)
        shutil.copyfile(src / "LICENSE", tmp / "LICENSE")
        (tmp / "MODEL_CARD.md").write_text(_model_card(manifest, metrics, audio), encoding="utf-8")
        bundle.validate_bundle(tmp)
        os.chmod(tmp, 0o755)
        if dst.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{dst.name}.old-", dir=dst.parent))
            os.rename(dst, old / dst.name)
            os.rename(tmp, dst)
            shutil.rmtree(old)
        else:
            os.rename(tmp, dst)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return metrics


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; exit 0 on success, 1 on a failed import."""
    parser = argparse.ArgumentParser(
        prog="python -m gesture_train.import_original",
        description="Convert the authors' trinity-demo model into a gesture bundle.",
    )
    parser.add_argument("src", type=Path, help="kucherenko2021-trinity-demo directory")
    parser.add_argument("dst", type=Path, help="bundle directory to write")
    parser.add_argument("--force", action="store_true", help="replace DST if it exists")
    parser.add_argument(
        "--check-audio",
        type=Path,
        default=None,
        help="44.1 kHz speech WAV for the parity check (default: the Trinity clip in"
        " ../../speech/trinity/ relative to SRC)",
    )
    args = parser.parse_args(argv)
    audio = args.check_audio or args.src / ".." / ".." / "speech" / "trinity" / "audio3_20sec.wav"
    if not audio.is_file():
        parser.error(f"{audio}: no such file (give --check-audio)")
    try:
        metrics = import_original(args.src, args.dst, args.force, audio.resolve())
    except (ImportFailure, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    for key, value in metrics.items():
        print(f"{key}: {value:.3g}")
    print(f"wrote {args.dst}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
