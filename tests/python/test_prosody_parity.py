"""Parity of the Rust pitch and intensity trackers with Praat (parselmouth, run here).

The Rust side is the `praat_tracks` example of `gesture-features` (built by this test); it writes
both tracks and their `value_at` samples on numpy's `arange(0, duration - dt, dt)` grid as JSON.
The reference is parselmouth's `Sound.to_pitch(time_step=dt)` / `Sound.to_intensity(time_step=dt)`
with Praat's defaults and the getters `Pitch.get_value_at_time` / `Intensity.get_value`, fed the
very same mono signal (channels averaged in float64, rounded once to float32).

Run with `pytest -s` to see the measured figures per file.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import parselmouth
import pytest
import soundfile as sf
from harness import example_exe

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("GESTURE_SHARED", ROOT.parent / "shared"))
DATA = SHARED / "data"

# Tolerances of the parity contract.
MIN_AGREEMENT = 0.995  # fraction of frames / grid points
F0_REL_TOL = 0.01  # relative F0 difference
# The median frame's relative F0 difference: the candidates are refined to Praat's precision
# (Brent's search stops where NUMminimize_brent stops), so the typical frame agrees to rounding
# (~1e-12 measured; a search refined past Praat's stop gave ~2e-9).
F0_MEDIAN_REL_TOL = 1e-10
DB_TOL = 0.05  # dB
TIME_TOL = 1e-9  # s
# Praat's value for a frame whose weighted mean square is zero (digital silence).
SILENCE_DB = -300.0

STEPS = {"5ms": 0.005, "1/180s": 1.0 / 180.0}


def _wav_files() -> list[Path]:
    files = sorted((DATA / "speech").glob("**/*.wav"))
    files.append(DATA / "paired" / "zeggs" / "067_Speech_2_x_1_0.wav")
    return files


@pytest.fixture(scope="session")
def praat_tracks() -> Path:
    """Builds the example once and returns its path."""
    assert DATA.is_dir(), (
        f"{DATA} is missing: the parity tests run on the real recordings in it"
    )
    exe = example_exe("praat_tracks")
    assert exe.is_file(), f"cargo did not produce {exe}"
    return exe


@dataclass
class Case:
    """One file at one time step: parselmouth's objects and the Rust output."""

    name: str
    dt: float
    sound: parselmouth.Sound
    pitch: parselmouth.Pitch
    intensity: parselmouth.Intensity
    rust: dict


def _mono(path: Path) -> tuple[np.ndarray, float]:
    x, fs = sf.read(path, dtype="float64", always_2d=True)
    mono = x.mean(axis=1).astype(np.float32).astype(np.float64)
    return mono, float(fs)


def _run(exe: Path, wav: Path, step: str, dt: float, tmp_path: Path) -> Case:
    assert wav.is_file(), f"{wav} is missing"
    out = tmp_path / "tracks.json"
    subprocess.run([str(exe), str(wav), step, str(out)], check=True)
    rust = json.loads(out.read_text())
    for kind in ("pitch", "intensity"):
        assert "error" not in rust[kind], f"{wav}: {rust[kind].get('error')}"
    mono, fs = _mono(wav)
    assert rust["sample_rate"] == fs
    assert rust["n_samples"] == len(mono)
    sound = parselmouth.Sound(mono, sampling_frequency=fs)
    return Case(
        name=f"{wav.name} dt={step}",
        dt=dt,
        sound=sound,
        pitch=sound.to_pitch(time_step=dt),
        intensity=sound.to_intensity(time_step=dt),
        rust=rust,
    )


def _nan(values: list[float | None]) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in values], dtype=np.float64)


def _frame_times(track: dict, n: int) -> np.ndarray:
    return track["t1"] + np.arange(n) * track["dt"]


def _pitch_agreement(
    ref: np.ndarray, ours: np.ndarray
) -> tuple[float, float, int, float, float]:
    """Voicing agreement, fraction of both-voiced within F0_REL_TOL, count, worst and median
    relative error."""
    ref_voiced = np.isfinite(ref) & (ref > 0)
    our_voiced = np.isfinite(ours) & (ours > 0)
    voicing = float(np.mean(ref_voiced == our_voiced)) if len(ref) else 1.0
    both = ref_voiced & our_voiced
    if not both.any():
        return voicing, 1.0, 0, 0.0, 0.0
    rel = np.abs(ours[both] - ref[both]) / ref[both]
    return (
        voicing,
        float(np.mean(rel <= F0_REL_TOL)),
        int(both.sum()),
        float(rel.max()),
        float(np.median(rel)),
    )


@pytest.mark.parametrize("step", list(STEPS))
@pytest.mark.parametrize("wav", _wav_files(), ids=lambda p: p.stem)
def test_prosody_matches_praat(
    praat_tracks: Path, wav: Path, step: str, tmp_path: Path, record_property
) -> None:
    dt = STEPS[step]
    case = _run(
        praat_tracks, wav, "1/180" if step == "1/180s" else "0.005", dt, tmp_path
    )
    figures: dict[str, float] = {}

    # --- Pitch frames: count, times, voicing, F0.
    ref_f0 = case.pitch.selected_array["frequency"].astype(np.float64)
    ref_f0[ref_f0 >= case.pitch.ceiling] = 0.0
    our_f0 = np.asarray(case.rust["pitch"]["f0"], dtype=np.float64)
    assert len(our_f0) == len(ref_f0), f"{case.name}: pitch frame count"
    times = _frame_times(case.rust["pitch"], len(our_f0))
    np.testing.assert_allclose(times, case.pitch.xs(), rtol=0, atol=TIME_TOL)
    voicing, within, n_both, worst, median = _pitch_agreement(ref_f0, our_f0)
    figures.update(
        pitch_frames=len(ref_f0),
        pitch_voicing_agree=voicing,
        pitch_f0_within_1pct=within,
        pitch_both_voiced=n_both,
        pitch_f0_worst_rel=worst,
        pitch_f0_median_rel=median,
    )

    # --- Intensity frames: count, times, dB above the silence floor, the floor itself.
    ref_db = case.intensity.values[0].astype(np.float64)
    our_db = np.asarray(case.rust["intensity"]["db"], dtype=np.float64)
    assert len(our_db) == len(ref_db), f"{case.name}: intensity frame count"
    times = _frame_times(case.rust["intensity"], len(our_db))
    np.testing.assert_allclose(times, case.intensity.xs(), rtol=0, atol=TIME_TOL)
    sounding = ref_db > SILENCE_DB
    db_err = np.abs(our_db[sounding] - ref_db[sounding])
    worst_db = float(db_err.max()) if sounding.any() else 0.0
    figures.update(
        intensity_frames=len(ref_db),
        intensity_silent_frames=int((~sounding).sum()),
        intensity_worst_db=worst_db,
    )
    assert np.all(np.isfinite(our_db)), f"{case.name}: non-finite intensity"
    assert np.array_equal(our_db <= SILENCE_DB, ~sounding), (
        f"{case.name}: silent frames differ"
    )

    # --- The sampled grids t = arange(0, duration - dt, dt) through the getters.
    grid = np.arange(0.0, case.sound.xmax - dt, dt)
    our_grid = np.asarray(case.rust["grid"]["t"], dtype=np.float64)
    assert len(our_grid) == len(grid), f"{case.name}: grid length"
    np.testing.assert_allclose(our_grid, grid, rtol=0, atol=TIME_TOL)
    ref_pg = np.array([case.pitch.get_value_at_time(t) for t in grid])
    our_pg = _nan(case.rust["grid"]["pitch"])
    g_voicing, g_within, _, g_worst, _ = _pitch_agreement(ref_pg, our_pg)
    ref_ig = np.array([case.intensity.get_value(t) for t in grid])
    our_ig = _nan(case.rust["grid"]["intensity"])
    assert np.array_equal(np.isnan(ref_ig), np.isnan(our_ig)), (
        f"{case.name}: intensity range"
    )
    # Every defined point, those interpolated next to silent (−300 dB) frames included.
    defined = ~np.isnan(ref_ig)
    ig_err = np.abs(our_ig[defined] - ref_ig[defined])
    ig_worst = float(ig_err.max()) if defined.any() else 0.0
    figures.update(
        grid_points=len(grid),
        grid_pitch_defined_agree=g_voicing,
        grid_pitch_within_1pct=g_within,
        grid_pitch_worst_rel=g_worst,
        grid_intensity_worst_db=ig_worst,
    )

    for key, value in figures.items():
        record_property(key, value)
    print(
        f"\n{case.name}: pitch {figures['pitch_frames']} frames, voicing agree "
        f"{100 * voicing:.3f}%, F0 within 1% {100 * within:.3f}% of {n_both} "
        f"(worst {worst:.2e}, median {median:.1e}); intensity {figures['intensity_frames']} frames "
        f"({figures['intensity_silent_frames']} at {SILENCE_DB:g} dB), worst {worst_db:.2e} dB; "
        f"grid {len(grid)} points: pitch defined agree {100 * g_voicing:.3f}%, within 1% "
        f"{100 * g_within:.3f}% (worst {g_worst:.2e}), intensity worst {ig_worst:.2e} dB"
    )

    assert voicing >= MIN_AGREEMENT, f"{case.name}: voicing agrees on {voicing:.4f}"
    assert within >= MIN_AGREEMENT, f"{case.name}: F0 within 1% on {within:.4f}"
    assert median <= F0_MEDIAN_REL_TOL, (
        f"{case.name}: median F0 difference {median:.2e}"
    )
    assert worst_db <= DB_TOL, f"{case.name}: intensity off by {worst_db} dB"
    assert g_voicing >= MIN_AGREEMENT, (
        f"{case.name}: grid voicing agrees on {g_voicing:.4f}"
    )
    assert g_within >= MIN_AGREEMENT, (
        f"{case.name}: grid F0 within 1% on {g_within:.4f}"
    )
    assert ig_worst <= DB_TOL, f"{case.name}: grid intensity off by {ig_worst} dB"


def test_sine_pitch_and_intensity_match_praat(
    praat_tracks: Path, tmp_path: Path
) -> None:
    """A synthetic 16-bit sine: Praat's F0 and dB, and the known mean square."""
    fs = 16000
    t = np.arange(2 * fs) / fs
    x = np.round(0.3 * np.sin(2 * np.pi * 157.0 * t) * 32767).astype(np.int16)
    wav = tmp_path / "sine.wav"
    sf.write(wav, x, fs, subtype="PCM_16")
    case = _run(praat_tracks, wav, "0.005", 0.005, tmp_path)
    ref_f0 = case.pitch.selected_array["frequency"]
    our_f0 = np.asarray(case.rust["pitch"]["f0"])
    assert np.all(ref_f0 > 0) and np.all(our_f0 > 0)
    rel_praat = float(np.max(np.abs(our_f0 - ref_f0) / ref_f0))
    rel_true = float(np.max(np.abs(our_f0 - 157.0) / 157.0))
    ref_db = case.intensity.values[0]
    our_db = np.asarray(case.rust["intensity"]["db"])
    expected_db = 10 * math.log10(np.mean((x / 32768.0) ** 2) / 4e-10)
    print(
        f"\nsine 157 Hz: F0 worst rel vs Praat {rel_praat:.2e}, vs truth {rel_true:.2e}; "
        f"intensity worst vs Praat {np.max(np.abs(our_db - ref_db)):.2e} dB, "
        f"vs mean square {np.max(np.abs(our_db - expected_db)):.2e} dB"
    )
    assert rel_praat < 1e-6
    assert rel_true < 1e-3
    assert np.max(np.abs(our_db - ref_db)) < 1e-4
    assert np.max(np.abs(our_db - expected_db)) < 0.01


@pytest.mark.parametrize("n_samples", [639, 640, 641, 1023, 1024, 1025, 1200])
def test_short_audio_like_praat(
    praat_tracks: Path, tmp_path: Path, n_samples: int
) -> None:
    """Near one analysis window (pitch 640, intensity 1024 samples at 16 kHz): Praat refuses
    exactly where we report "too short", and otherwise gives the same frames."""
    rng = np.random.default_rng(n_samples)
    x = np.round(rng.standard_normal(n_samples) * 3000).astype(np.int16)
    wav = tmp_path / "short.wav"
    sf.write(wav, x, 16000, subtype="PCM_16")
    out = tmp_path / "short.json"
    subprocess.run([str(praat_tracks), str(wav), "0.005", str(out)], check=True)
    rust = json.loads(out.read_text())
    sound = parselmouth.Sound(x / 32768.0, sampling_frequency=16000)
    for kind, key in (("pitch", "f0"), ("intensity", "db")):
        try:
            ref = (
                sound.to_pitch(0.005)
                if kind == "pitch"
                else sound.to_intensity(time_step=0.005)
            )
        except parselmouth.PraatError:
            ref = None
        ours = rust[kind]
        ours_says = ours.get("error", f"{len(ours.get(key, []))} frames")
        praat_says = "refuses" if ref is None else f"{ref.n_frames} frames"
        print(f"\n{n_samples} samples, {kind}: Praat {praat_says}; ours: {ours_says}")
        if ref is None:
            assert "too short" in ours.get("error", ""), (
                f"{kind}: expected a too-short error"
            )
            continue
        assert "error" not in ours, f"{kind}: {ours.get('error')}"
        assert len(ours[key]) == ref.n_frames
        np.testing.assert_allclose(
            _frame_times(ours, ref.n_frames), ref.xs(), atol=TIME_TOL
        )
        if kind == "pitch":
            ref_f0 = ref.selected_array["frequency"]
            voicing, within, _, _, _ = _pitch_agreement(ref_f0, np.asarray(ours[key]))
            assert voicing == 1.0 and within == 1.0
        else:
            np.testing.assert_allclose(ours[key], ref.values[0], rtol=0, atol=DB_TOL)
