"""The `trinity-demo` speech features (SPEC.md §8) computed with the reference libraries.

MFCC+prosody, 30 dims at 20 fps, as the authors' English model was trained on: 26 MFCCs from
python_speech_features 0.6 (int16-scale samples, 66.7 ms window, 16.7 ms hop, nfft 512, every
3rd frame) then Praat prosody via parselmouth at 5.56 ms, averaged over blocks of 9. The importer
uses it to check the exported graphs on real speech windows; python_speech_features,
praat-parselmouth and scipy are needed only here and are imported lazily.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

#: MFCC parameters of the preset (python_speech_features argument names).
MFCC_PARAMS = {
    "winlen": 0.0666666667,
    "winstep": 0.0166666667,
    "numcep": 26,
    "nfilt": 26,
    "nfft": 512,
    "lowfreq": 0,
    "highfreq": None,
    "preemph": 0.97,
    "ceplifter": 22,
    "appendEnergy": True,
}
MFCC_DECIMATE = 3
PROSODY_STEP = 0.0055555556
PROSODY_POOL = 9


class FeatureError(ValueError):
    """The audio file cannot be read or is too short for one feature frame."""


def read_wav_mono(path: Path) -> tuple[int, np.ndarray]:
    """(rate, samples) with channels averaged in float64, at the file's int16 scale."""
    from scipy.io import wavfile

    try:
        rate, data = wavfile.read(path)
    except (OSError, ValueError) as err:
        raise FeatureError(f"{path}: cannot read WAV: {err}") from err
    if data.dtype != np.int16:
        raise FeatureError(f"{path}: expected 16-bit PCM, got {data.dtype}")
    samples = data.astype(np.float64)
    if samples.ndim == 2:
        samples = samples.mean(axis=1)
    return int(rate), samples


def mfcc_frames(rate: int, samples: np.ndarray) -> np.ndarray:
    """26 MFCCs at 60 fps from int16-scale samples, decimated to 20 fps: [T, 26]."""
    from python_speech_features import mfcc

    # python_speech_features logs a warning per call that frames exceed nfft: that truncation is
    # the preset's documented behaviour, so the warning is filtered out while it runs.
    def not_truncation(record: logging.LogRecord) -> bool:
        return "frame will be truncated" not in record.getMessage()

    root = logging.getLogger()
    root.addFilter(not_truncation)
    try:
        return np.asarray(mfcc(samples, samplerate=rate, **MFCC_PARAMS))[::MFCC_DECIMATE]
    finally:
        root.removeFilter(not_truncation)


def prosody_frames(rate: int, samples: np.ndarray) -> np.ndarray:
    """[intensity, Δintensity, pitch, Δpitch] from Praat, pooled to 20 fps: [T, 4]."""
    import parselmouth

    sound = parselmouth.Sound(samples / 32768.0, sampling_frequency=rate)
    step = PROSODY_STEP
    pitch = sound.to_pitch_ac(
        time_step=step,
        pitch_floor=75.0,
        max_number_of_candidates=15,
        silence_threshold=0.03,
        voicing_threshold=0.45,
        octave_cost=0.01,
        octave_jump_cost=0.35,
        voiced_unvoiced_cost=0.14,
        pitch_ceiling=600.0,
    )
    intensity = sound.to_intensity(minimum_pitch=100.0, time_step=step, subtract_mean=True)
    times = np.arange(0.0, sound.get_total_duration() - step, step)
    f0 = np.nan_to_num(np.array([pitch.get_value_at_time(t) for t in times]))
    db = np.nan_to_num(np.array([intensity.get_value(t) for t in times], dtype=np.float64))
    db = np.clip(db, np.finfo(np.float64).eps, None)
    pitch_n = np.maximum(np.log(f0 + 1.0) - 4.0, 0.0)
    int_n = np.maximum(np.log(db) - 3.0, 0.0)

    def backward_diff(x: np.ndarray) -> np.ndarray:
        d = np.zeros_like(x)
        d[1:] = (x[1:] - x[:-1]) / (step * 1000.0)
        return d

    cols = np.stack([int_n, backward_diff(int_n), pitch_n, backward_diff(pitch_n)], axis=1)
    blocks = len(cols) // PROSODY_POOL
    return cols[: blocks * PROSODY_POOL].reshape(blocks, PROSODY_POOL, 4).mean(axis=1)


def trinity_demo_features(path: Path) -> np.ndarray:
    """MFCC then prosody, cut to the shorter of the two: [T, 30] float64."""
    rate, samples = read_wav_mono(path)
    mfccs = mfcc_frames(rate, samples)
    prosody = prosody_frames(rate, samples)
    t = min(len(mfccs), len(prosody))
    if t == 0:
        raise FeatureError(f"{path}: too short for one 20 fps feature frame")
    return np.concatenate([mfccs[:t], prosody[:t]], axis=1)


def context_windows(features: np.ndarray, padding: np.ndarray, context: int) -> np.ndarray:
    """Windows [T, 2C+1, D]: window i covers frames i−C … i+C, padded with `padding` outside."""
    pad = np.repeat(np.asarray(padding, dtype=features.dtype)[np.newaxis], context, axis=0)
    padded = np.concatenate([pad, features, pad], axis=0)
    width = 2 * context + 1
    return np.stack([padded[i : i + width] for i in range(len(features))])
