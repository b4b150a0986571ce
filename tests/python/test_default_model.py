"""The built-in model (the authors' English model, imported into models/default): its
`trinity-demo` features match python_speech_features 0.6 + parselmouth as SPEC.md §8 computes
them, a NumPy forward pass written from the stored weights matches `gesture-cli generate`, and its
motion on real speech is finite, hip-centred and moves at human speeds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from gesture_train.import_original import load_original
from gesture_train.reference import speech_forward
from gesture_train.trinity_features import context_windows, trinity_demo_features
from harness import REPO, data_dir, run_cli

BUNDLE = REPO / "models" / "default"
TRINITY = "speech/trinity/audio3_20sec.wav"
SRC = "pretrained/kucherenko2021-trinity-demo"


def manifest() -> dict:
    return json.loads((BUNDLE / "bundle.json").read_text())


def bundle_features(audio: Path, tmp: Path) -> np.ndarray:
    cfg = tmp / "features.json"
    cfg.write_text(json.dumps(manifest()["features"]))
    out = tmp / "feats.npy"
    run_cli("features", audio, "--config", cfg, "-o", out, "--force")
    return np.load(out)


def test_trinity_demo_features_match_the_references(tmp_path: Path) -> None:
    audio = data_dir() / TRINITY  # 44.1 kHz: the bundle's rate, so no resampling happens
    ours = bundle_features(audio, tmp_path).astype(np.float64)
    ref = trinity_demo_features(audio)
    # The reference drops a trailing partial prosody block; gesture keeps it (README).
    n = min(len(ours), len(ref))
    assert abs(len(ours) - len(ref)) <= 1, (len(ours), len(ref))
    mfcc = np.abs(ours[:n, :26] - ref[:n, :26]).max()
    pros = np.abs(ours[:n, 26:] - ref[:n, 26:]).max(axis=0)
    print(f"trinity-demo on {audio.name}: {n} frames, MFCC max |diff| {mfcc:.2e}, "
          f"prosody max |diff| per column {np.array2string(pros, precision=2)}")
    assert mfcc <= 1e-3
    assert pros.max() <= 1e-3


def test_numpy_forward_pass_matches_the_runtime(tmp_path: Path) -> None:
    audio = data_dir() / TRINITY
    feats = bundle_features(audio, tmp_path)
    out = tmp_path / "ours.npy"
    run_cli("generate", tmp_path / "feats.npy", "--from-features", "--raw", "-o", out,
            "--format", "npy", "--force")
    ours = np.load(out).astype(np.float64)
    original = load_original(data_dir() / SRC)
    m = manifest()
    windows = context_windows(feats.astype(np.float64), np.array(m["padding"]), m["context"])
    codes = speech_forward(original.speech, windows)
    normalised = original.decoder.decode_normalised(codes)
    scale = original.decoder.max_val + 1e-15
    ours_normalised = (ours - original.decoder.mean_pose) / np.where(scale > 1e-6, scale, 1.0)
    moving = scale > 1e-6  # the hips' max_val is 0: their positions are the mean exactly
    diff = np.abs(ours_normalised[:, moving] - normalised[:, moving]).max()
    cm = np.abs(ours - original.decoder.decode(codes)).max()
    print(f"{len(windows)} windows of real speech: max |runtime − NumPy| {diff:.2e} "
          f"(normalised), {cm:.2e} cm")
    assert diff <= 1e-4
    np.testing.assert_allclose(
        ours[:, ~moving], np.broadcast_to(original.decoder.mean_pose[~moving], ours[:, ~moving].shape),
        atol=1e-6,
    )


def speeds(positions: np.ndarray, joints: list[str], names: list[str], fps: float) -> np.ndarray:
    idx = [names.index(j) for j in joints]
    p = positions.reshape(len(positions), -1, 3)[:, idx]
    return (np.linalg.norm(np.diff(p, axis=0), axis=2) * fps).ravel()


def test_default_model_moves_like_a_person(tmp_path: Path) -> None:
    audio = data_dir() / "speech" / "beat" / "2_scott_0_103_103.wav"
    out = tmp_path / "beat.npy"
    run_cli("generate", audio, "-o", out, "--format", "npy", "--force")  # no --model: built in
    pos = np.load(out)
    names = [j["name"] for j in manifest()["motion"]["joints"]]
    assert np.all(np.isfinite(pos))
    assert abs(len(pos) - 57.0 * 20) <= 1
    np.testing.assert_allclose(pos[:, :3], 0.0, atol=1e-4)  # hip-centred
    # Ground truth: the ZEGGS take's wrists, FK by `gesture-cli motion` at 20 fps, hip-centred.
    gt_path = tmp_path / "zeggs.npy"
    run_cli("motion", data_dir() / "paired/zeggs/067_Speech_2_x_1_0.bvh", "-o", gt_path,
            "--hip-center", "--joints", "Hips,LeftHand,RightHand,LeftForeArm,RightForeArm",
            "--force")
    gt = np.load(gt_path)
    gt_names = ["Hips", "LeftHand", "RightHand", "LeftForeArm", "RightForeArm"]
    rows = []
    for label, joints in [("wrists", ["LeftHand", "RightHand"]),
                          ("elbows", ["LeftForeArm", "RightForeArm"])]:
        ours = speeds(pos, joints, names, 20.0)
        ref = speeds(gt, joints, gt_names, 20.0)
        q = [10, 50, 90, 99]
        rows.append(f"{label}: default model on BEAT speed percentiles {q} = "
                    f"{np.round(np.percentile(ours, q), 1)} cm/s (mean {ours.mean():.1f}); "
                    f"ZEGGS ground truth {np.round(np.percentile(ref, q), 1)} (mean {ref.mean():.1f})")
        assert 0.5 < ours.mean() < 200.0, label  # moves, but not wildly
    print("\n".join(rows))


def test_band_limited_input_is_conditioned_and_warned_about(tmp_path: Path) -> None:
    """The same Trinity speech at 44.1 kHz and after a 16 kHz round trip, run plainly resampled
    (--no-band-fill) and with the default noise floor in the empty band: the floor must bring the
    motion closer to the full-band result. The figures are those of the model card."""
    import soundfile
    from scipy.signal import resample_poly

    src = data_dir() / TRINITY
    x, _ = soundfile.read(str(src), dtype="float64", always_2d=True)
    wav16 = tmp_path / "trinity16k.wav"
    soundfile.write(str(wav16), resample_poly(x.mean(axis=1), 160, 441), 16000, subtype="PCM_16")
    names = [j["name"] for j in manifest()["motion"]["joints"]]
    runs = {"44.1 kHz": (src, []), "16 kHz plain": (wav16, ["--no-band-fill"]),
            "16 kHz + floor": (wav16, [])}
    out = {}
    for label, (audio, flags) in runs.items():
        path = tmp_path / f"{label.replace(' ', '_')}.npy"
        proc = run_cli("generate", audio, "-o", path, "--format", "npy", "--force", *flags)
        out[label] = (np.load(path), proc.stderr)
    assert "warning" not in out["44.1 kHz"][1]
    assert "16000 Hz but the model was trained on 44100 Hz" in out["16 kHz + floor"][1]
    ref = out["44.1 kHz"][0]
    wrists = ["LeftHand", "RightHand"]
    r = speeds(ref, wrists, names, 20.0)
    edges = np.linspace(0, np.percentile(r, 99.5), 41)
    h_ref = np.histogram(r, edges)[0] / np.histogram(r, edges)[0].sum()
    figures = {}
    for label, (pos, _) in out.items():
        s = speeds(pos, wrists, names, 20.0)
        h = np.histogram(s, edges)[0]
        h = h / h.sum()
        hellinger = float(np.sqrt(max(0.0, 1 - np.sum(np.sqrt(h_ref * h)))))
        n = min(len(pos), len(ref))
        ape = float(np.linalg.norm((pos[:n] - ref[:n]).reshape(n, -1, 3), axis=2).mean())
        figures[label] = (hellinger, ape)
        print(f"{label:15s} wrist mean {s.mean():5.1f} cm/s, Hellinger vs 44.1 kHz "
              f"{hellinger:.3f}, APE vs 44.1 kHz {ape:5.2f} cm")
        assert np.all(np.isfinite(pos))
    assert figures["16 kHz + floor"][1] < figures["16 kHz plain"][1]
    assert figures["16 kHz + floor"][0] < figures["16 kHz plain"][0]
