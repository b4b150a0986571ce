"""Exported ONNX graphs (run by onnxruntime) vs the float64 NumPy reference, on real speech.

The speech windows come from `audio3_20sec.wav` (the Trinity actor, 44.1 kHz) with trinity-demo
features computed right here with python_speech_features 0.6 and parselmouth (SPEC.md §8).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import parselmouth
import pytest
import soundfile
from python_speech_features import mfcc

from gesture_train import bundle
from gesture_train.import_original import CONTEXT, OriginalModel, load_original
from gesture_train.onnx_export import export_motion_decoder, export_speech_encoder
from gesture_train.reference import sigmoid, speech_forward
from gesture_train.trinity_features import trinity_demo_features

TOLERANCE = 1e-4  # max |ONNX − reference| accepted on codes and normalised poses


def spec_features(wav: Path) -> np.ndarray:
    """SPEC.md §8 features [T, 30]: 26 MFCCs (int16 scale, 1/15 s window, 1/60 s hop, nfft 512,
    every 3rd frame) then [intensity, Δintensity, log-F0, ΔF0] at 5.56 ms, mean of 9 frames."""
    samples, rate = soundfile.read(wav, dtype="int16", always_2d=True)
    mono = samples.astype(np.float64).mean(axis=1)
    mfccs = mfcc(
        mono,
        samplerate=rate,
        winlen=0.0666666667,
        winstep=0.0166666667,
        numcep=26,
        nfilt=26,
        nfft=512,
        preemph=0.97,
        ceplifter=22,
        appendEnergy=True,
    )[::3]

    step = 0.0055555556
    sound = parselmouth.Sound(str(wav)).convert_to_mono()
    pitch = sound.to_pitch(time_step=step, pitch_floor=75.0, pitch_ceiling=600.0)
    intensity = sound.to_intensity(minimum_pitch=100.0, time_step=step)
    times = np.arange(0, sound.get_total_duration() - step, step)
    f0 = np.nan_to_num([pitch.get_value_at_time(t) for t in times])
    db = np.clip(np.nan_to_num([intensity.get_value(t) for t in times]), np.finfo(float).eps, None)
    p = np.clip(np.log(f0 + 1) - 4, 0, None)
    i = np.clip(np.log(db) - 3, 0, None)
    dp = np.concatenate([[0.0], np.diff(p)]) / (step * 1000)
    di = np.concatenate([[0.0], np.diff(i)]) / (step * 1000)
    pros = np.stack([i, di, p, dp], axis=1)
    n = len(pros) // 9
    pros = pros[: n * 9].reshape(n, 9, 4).mean(axis=1)
    t = min(len(mfccs), len(pros))
    return np.concatenate([mfccs[:t], pros[:t]], axis=1)


def windows_of(features: np.ndarray, padding: np.ndarray) -> np.ndarray:
    """[T, 61, 30]: frame i with 30 frames of context each side, silence outside the clip."""
    padded = np.vstack([np.tile(padding, (CONTEXT, 1)), features, np.tile(padding, (CONTEXT, 1))])
    return np.stack([padded[k : k + 2 * CONTEXT + 1] for k in range(len(features))])


@dataclass
class Setup:
    """Everything the parity tests share."""

    original: OriginalModel
    speech: onnx.ModelProto
    decoder: onnx.ModelProto
    features: np.ndarray
    windows: np.ndarray
    speech_ort: ort.InferenceSession
    decoder_ort: ort.InferenceSession


@pytest.fixture(scope="module")
def setup(src_dir: Path, trinity_wav: Path) -> Setup:
    original = load_original(src_dir)
    speech = export_speech_encoder(original.speech)
    decoder = export_motion_decoder(original.decoder)
    features = spec_features(trinity_wav)
    windows = windows_of(features, np.array(bundle.silence_padding()))
    return Setup(
        original,
        speech,
        decoder,
        features,
        windows,
        ort.InferenceSession(speech.SerializeToString(), providers=["CPUExecutionProvider"]),
        ort.InferenceSession(decoder.SerializeToString(), providers=["CPUExecutionProvider"]),
    )


def test_real_features_are_speech_like(setup: Setup) -> None:
    f = setup.features
    print(
        f"features {f.shape}; c0 mean {f[:, 0].mean():.2f}; voiced frames"
        f" {np.mean(f[:, 28] > 0):.2f}; intensity mean {f[:, 26].mean():.2f}"
    )
    assert f.shape == (399, 30) and np.all(np.isfinite(f))
    assert np.mean(f[:, 28] > 0) > 0.3  # log-F0 present in a good part of 20 s of speech
    assert np.median(f[:, 26]) > 0.5  # ln(dB) − 3 of speech at normal level


def test_importer_features_equal_the_spec_features(setup: Setup, trinity_wav: Path) -> None:
    """The importer's own feature code (package) gives the same windows as this test's."""
    got = trinity_demo_features(trinity_wav)
    diff = np.max(np.abs(got - setup.features))
    print(f"package vs test features: max diff {diff:.3g}")
    assert got.shape == setup.features.shape
    assert diff < 1e-9


def test_padding_is_the_mfcc_of_silence() -> None:
    """python_speech_features on an all-zero signal gives c0 = ln(eps) and zeros elsewhere, and
    Praat finds neither pitch nor intensity above the floors in silence."""
    padding = np.array(bundle.silence_padding())
    assert padding.shape == (30,)
    silent = mfcc(
        np.zeros(44100),
        samplerate=44100,
        winlen=0.0666666667,
        winstep=0.0166666667,
        numcep=26,
        nfilt=26,
        nfft=512,
    )
    assert np.max(np.abs(silent - padding[:26])) < 1e-9
    print(f"silence c0 {silent[0, 0]:.4f} (ln eps {np.log(np.finfo(float).eps):.4f})")
    sound = parselmouth.Sound(np.zeros(44100), sampling_frequency=44100)
    pitch = sound.to_pitch(time_step=0.0055555556)
    f0 = np.nan_to_num([pitch.get_value_at_time(t) for t in np.arange(0.05, 0.9, 0.05)])
    assert np.all(np.clip(np.log(f0 + 1) - 4, 0, None) == 0) and np.all(padding[26:] == 0)


def test_speech_encoder_matches_reference(setup: Setup) -> None:
    x = setup.windows.astype(np.float32)
    got = setup.speech_ort.run(["code"], {"features": x})[0]
    want = speech_forward(setup.original.speech, setup.windows)
    diff = np.max(np.abs(got - want))
    print(
        f"SpeechE on {len(x)} real windows: max |onnx - ref| = {diff:.3g}"
        f" (codes span {want.min():.3f}..{want.max():.3f})"
    )
    assert got.shape == (len(x), 112)
    assert diff < TOLERANCE


def test_decoder_and_chain_match_reference(setup: Setup) -> None:
    dec = setup.original.decoder
    codes = speech_forward(setup.original.speech, setup.windows)
    motion = setup.decoder_ort.run(["motion"], {"code": codes.astype(np.float32)})[0]
    diff = np.max(np.abs(motion - dec.decode_normalised(codes)))
    chain_codes = setup.speech_ort.run(["code"], {"features": setup.windows.astype(np.float32)})[0]
    chain = setup.decoder_ort.run(["motion"], {"code": chain_codes})[0]
    chain_diff = np.max(np.abs(chain - dec.decode_normalised(codes)))
    cm = np.max(np.abs(dec.denormalise(chain.astype(np.float64)) - dec.decode(codes)))
    print(f"MotionD max diff {diff:.3g}; SpeechE→MotionD {chain_diff:.3g} normalised, {cm:.3g} cm")
    assert motion.shape == (len(codes), 138)
    assert diff < TOLERANCE and chain_diff < TOLERANCE


def test_gates_are_hard_sigmoid(setup: Setup) -> None:
    """Fails if the GRU ran sigmoid gates: the ONNX codes must sit on the hard-sigmoid reference
    and far from a sigmoid-gated one."""
    got = setup.speech_ort.run(["code"], {"features": setup.windows.astype(np.float32)})[0]
    hard = speech_forward(setup.original.speech, setup.windows)
    soft = speech_forward(setup.original.speech, setup.windows, gate=sigmoid)
    d_hard, d_soft = np.max(np.abs(got - hard)), np.max(np.abs(got - soft))
    print(f"onnx vs hard-sigmoid ref {d_hard:.3g}; vs sigmoid ref {d_soft:.3g}")
    assert d_hard < TOLERANCE
    assert d_soft > 1000 * TOLERANCE


def test_graph_structure_follows_bundle_format(setup: Setup) -> None:
    """One GRU node; frame-wise ops before it, ops on Y_h only after it (docs/bundle-format.md)."""
    nodes = list(setup.speech.graph.node)
    ops = [n.op_type for n in nodes]
    assert ops.count("GRU") == 1
    k = ops.index("GRU")
    assert set(ops[:k]) <= {"MatMul", "Add", "Relu", "Transpose"}
    assert ops[k - 1] == "Transpose"
    assert set(ops[k + 1 :]) <= {"Squeeze", "Mul", "Add", "Relu", "MatMul", "Identity"}
    gru = nodes[k]
    attrs = {a.name: onnx.helper.get_attribute_value(a) for a in gru.attribute}
    assert attrs["activations"] == [b"HardSigmoid", b"Tanh"]
    assert attrs["activation_alpha"] == pytest.approx([0.2])
    assert attrs["activation_beta"] == pytest.approx([0.5])
    assert attrs["linear_before_reset"] == 0 and attrs["hidden_size"] == 128
    assert attrs["direction"] == b"forward"
    # Only Y_h (output 1) feeds the head; the full sequence Y (output 0) is unused.
    consumers = {i for n in nodes[k + 1 :] for i in n.input}
    assert gru.output[1] in consumers and gru.output[0] not in consumers
    assert setup.speech.opset_import[0].version == 17


def test_decoded_poses_are_human(setup: Setup) -> None:
    """Real speech decodes to finite, hip-centred poses with human proportions."""
    dec = setup.original.decoder
    out = setup.decoder_ort.run(
        ["motion"],
        {"code": setup.speech_ort.run(["code"], {"features": setup.windows.astype(np.float32)})[0]},
    )[0]
    assert np.all(np.isfinite(out))
    poses = dec.denormalise(out.astype(np.float64)).reshape(len(out), 46, 3)
    names = bundle.TRINITY_JOINTS
    j = {n: i for i, n in enumerate(names)}
    mean = dec.mean_pose.reshape(46, 3)

    def bone(p: np.ndarray, a: str, b: str) -> np.ndarray:
        return np.linalg.norm(p[..., j[a], :] - p[..., j[b], :], axis=-1)

    head_height = poses[:, j["Head"], 1] - poses[:, j["Hips"], 1]
    print(f"head above hips: {head_height.min():.1f}..{head_height.max():.1f} cm")
    assert np.all(np.abs(poses[:, j["Hips"]]) < 1.0)  # hip-centred
    assert np.all((head_height > 50) & (head_height < 80))
    # The spine is nearly rigid: its bones keep the mean pose's lengths within 5 %.
    for a, b in zip(bundle.SPINE[:-3], bundle.SPINE[1:-2], strict=True):
        ratio = bone(poses, a, b) / bone(mean, a, b)
        assert np.all(np.abs(ratio - 1) < 0.05), (a, b, ratio.min(), ratio.max())
    for side in ("Right", "Left"):
        upper = bone(poses, f"{side}Arm", f"{side}ForeArm")
        lower = bone(poses, f"{side}ForeArm", f"{side}Hand")
        print(f"{side} upper arm {upper.mean():.1f} cm, forearm {lower.mean():.1f} cm")
        assert np.all((upper > 18) & (upper < 40)) and np.all((lower > 12) & (lower < 35))
        # Hands stay below the head.
        assert np.all(poses[:, j[f"{side}Hand"], 1] < poses[:, j["Head"], 1])
    # Left and right arms are about equally long.
    r = (
        bone(poses, "RightArm", "RightForeArm").mean()
        / bone(poses, "LeftArm", "LeftForeArm").mean()
    )
    assert abs(r - 1) < 0.1
