"""gesture: speech in, 3D co-speech gestures out (Aud2Repr2Pose, Kucherenko et al. 2021).

The engine of `gesture-cli`, from Python: the same Rust code, so the same numbers.

>>> import gesture
>>> gen = gesture.Generator()                  # the authors' model, built in
>>> m = gen.generate("speech.wav")             # or gen.generate(samples, sample_rate=16000)
>>> m.positions.shape                          # (frames, joints, 3), float32, cm
>>> m.save("speech.bvh")                       # bvh / npy (+ sidecar) / csv / json

Live input: ``s = gen.stream(sample_rate=16000)``, ``s.push(chunk)`` gives the frames that
became final, ``s.finish()`` the rest. ``features``, ``load_motion`` and ``evaluate`` are
``gesture-cli features``, ``motion`` and ``eval --json``. Errors raise subclasses of
``GestureError`` carrying the CLI's messages. Every call that computes releases the GIL, so
one ``Generator`` serves many threads.

A corpus on a Ray cluster: ``python -m gesture.ray_generate INPUT_DIR OUTPUT_DIR``.
"""

from ._native import (
    ArgumentError,
    AudioError,
    EvaluationError,
    Generator,
    GestureError,
    ModelError,
    Motion,
    MotionError,
    OutputError,
    Stream,
    StreamError,
    __version__,
    evaluate,
    feature_config,
    features,
    load_motion,
    presets,
    silence_features,
)

__all__ = [
    "ArgumentError",
    "AudioError",
    "EvaluationError",
    "Generator",
    "GestureError",
    "ModelError",
    "Motion",
    "MotionError",
    "OutputError",
    "Stream",
    "StreamError",
    "__version__",
    "evaluate",
    "feature_config",
    "features",
    "load_motion",
    "presets",
    "silence_features",
]
