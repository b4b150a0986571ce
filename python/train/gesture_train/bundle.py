"""Writing and validating model bundles (`bundle.json` + ONNX graphs), per docs/bundle-format.md.

`trinity_demo_manifest` assembles the manifest of the authors' English model; `write_manifest`
writes it; `validate_bundle` checks a bundle directory the way the runtime will (file names inside
the directory, ONNX input/output names and shapes, vector lengths), so the importer never ships a
bundle the runtime would refuse.
"""

from __future__ import annotations

import json
import math
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

FORMAT = "gesture-bundle"
VERSION = 1
SYSTEMS = ("aud2pose", "aud2motion", "aud2repr2pose")
SMOOTHERS = ("none", "savgol", "moving_average", "one_euro")

#: The `trinity-demo` FeatureConfig exactly as `FeatureConfig::to_json` writes it, except that
#: `sample_rate` is the 44.1 kHz the model was trained on (the runtime resamples other rates).
TRINITY_DEMO_FEATURES: dict[str, Any] = json.loads(
    '{"sample_rate":44100,"fps":20.0,"blocks":[{"kind":"mfcc","winlen":0.0666666667,'
    '"winstep":0.0166666667,"numcep":26,"nfilt":26,"nfft":512,"lowfreq":0.0,"highfreq":null,'
    '"preemph":0.97,"ceplifter":22,"append_energy":true,"sample_scale":"int16","deltas":null,'
    '"pool":{"mode":"decimate","factor":3}},{"kind":"prosody","time_step":0.0055555556,'
    '"pitch":{"floor":75.0,"ceiling":600.0,"max_candidates":15,"silence_threshold":0.03,'
    '"voicing_threshold":0.45,"octave_cost":0.01,"octave_jump_cost":0.35,'
    '"voiced_unvoiced_cost":0.14},"intensity":{"min_pitch":100.0,"subtract_mean":true},'
    '"pool":{"mode":"mean","factor":9}}]}'
)

#: Output joint order of the authors' English model (SPEC.md §8): 46 upper-body joints.
FINGERS = ("Thumb", "Index", "Middle", "Ring", "Pinky")
SPINE = ("Hips", "Spine", "Spine1", "Spine2", "Spine3", "Neck", "Neck1", "Head")


def _side(side: str) -> list[str]:
    """Shoulder, arm chain and three joints per finger of one side."""
    names = [f"{side}Shoulder", f"{side}Arm", f"{side}ForeArm", f"{side}Hand"]
    names += [f"{side}Hand{finger}{k}" for finger in FINGERS for k in (1, 2, 3)]
    return names


TRINITY_JOINTS: tuple[str, ...] = (*SPINE, *_side("Right"), *_side("Left"))


class BundleError(ValueError):
    """A bundle (or a manifest about to be written) breaks docs/bundle-format.md."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


def parent_name(name: str) -> str | None:
    """The parent of a joint of the Trinity skeleton, from its name (None for the root).

    Spine chain Hips→…→Head; shoulders hang from Spine3; Shoulder→Arm→ForeArm→Hand; each finger
    is a chain whose first joint hangs from the hand.
    """
    if name in SPINE:
        i = SPINE.index(name)
        return SPINE[i - 1] if i > 0 else None
    for side in ("Right", "Left"):
        chain = [f"{side}Shoulder", f"{side}Arm", f"{side}ForeArm", f"{side}Hand"]
        if name in chain:
            i = chain.index(name)
            return chain[i - 1] if i > 0 else "Spine3"
        for finger in FINGERS:
            stem = f"{side}Hand{finger}"
            if name.startswith(stem) and name[len(stem) :] in ("1", "2", "3"):
                k = int(name[len(stem) :])
                return f"{stem}{k - 1}" if k > 1 else f"{side}Hand"
    raise ValueError(f"joint {name!r} is not part of the Trinity skeleton")


def skeleton(names: tuple[str, ...], mean_pose: np.ndarray) -> list[dict[str, Any]]:
    """Joint records (name, parent index, rest offset in cm) with offsets from the mean pose.

    offset(child) = mean_pose[child] − mean_pose[parent]; the root's offset is zero.
    """
    pose = np.asarray(mean_pose, dtype=np.float64).reshape(len(names), 3)
    index = {n: i for i, n in enumerate(names)}
    joints = []
    for i, name in enumerate(names):
        parent = parent_name(name)
        p = None if parent is None else index[parent]
        offset = [0.0, 0.0, 0.0] if p is None else (pose[i] - pose[p]).tolist()
        joints.append({"name": name, "parent": p, "offset": offset})
    return joints


def silence_padding() -> list[float]:
    """The trinity-demo feature vector of silence: MFCC of an all-zero signal, prosody zeros.

    python_speech_features floors a zero frame's energy and filterbank energies at float64 eps,
    so c0 (replaced by ln E) is ln(eps) ≈ −36.0437 and the DCT of the constant log-filterbank
    leaves the other 25 coefficients at 0.
    """
    return [math.log(float(np.finfo(np.float64).eps))] + [0.0] * 25 + [0.0] * 4


def trinity_demo_manifest(
    *,
    mean_pose: np.ndarray,
    max_val: np.ndarray,
    code_size: int,
    context: int,
    provenance: dict[str, Any],
) -> dict[str, Any]:
    """The manifest of the authors' English model (aud2repr2pose, 46 joints × xyz, cm)."""
    k = len(TRINITY_JOINTS) * 3
    dim = 30
    return {
        "format": FORMAT,
        "version": VERSION,
        "name": "kucherenko2021-trinity-demo",
        "system": "aud2repr2pose",
        "fps": 20.0,
        "features": TRINITY_DEMO_FEATURES,
        "context": context,
        "padding": silence_padding(),
        "input_norm": None,
        "networks": {
            "speech": {
                "file": "speech_encoder.onnx",
                "input": "features",
                "input_shape": ["batch", 2 * context + 1, dim],
                "output": "code",
                "output_shape": ["batch", code_size],
            },
            "motion_decoder": {
                "file": "motion_decoder.onnx",
                "input": "code",
                "input_shape": ["batch", code_size],
                "output": "motion",
                "output_shape": ["batch", k],
            },
        },
        "output_norm": {
            "mean": np.asarray(mean_pose, dtype=np.float64).tolist(),
            "scale": (np.asarray(max_val, dtype=np.float64) + 1e-15).tolist(),
        },
        "motion": {
            "units": "cm",
            "columns": "positions",
            "layout": "joint-xyz",
            "hip_centred": True,
            "joints": skeleton(TRINITY_JOINTS, mean_pose),
        },
        "postprocess": {"hip_center": True, "smooth": {"kind": "savgol", "window": 9, "order": 3}},
        "provenance": provenance,
        "license": "Apache-2.0",
    }


def write_manifest(directory: Path, manifest: dict[str, Any]) -> Path:
    """Writes `bundle.json` (indented, UTF-8, trailing newline) and returns its path."""
    path = directory / "bundle.json"
    path.write_text(json.dumps(manifest, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    return path


def _floats(path: Path, what: str, value: Any, length: int | None) -> list[float]:
    """Checks a list of finite numbers (of `length`, when given)."""
    if not isinstance(value, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        raise BundleError(path, f"{what} must be a list of numbers")
    if length is not None and len(value) != length:
        raise BundleError(path, f"{what} has {len(value)} values, expected {length}")
    if not all(math.isfinite(v) for v in value):
        raise BundleError(path, f"{what} holds a non-finite value")
    return [float(v) for v in value]


def _dims(path: Path, what: str, shape: Any) -> list[int | str]:
    """Checks a manifest shape: a list of positive ints and "batch"/"time"."""
    if not isinstance(shape, list) or not shape:
        raise BundleError(path, f"{what} must be a non-empty list")
    for d in shape:
        if not (d in ("batch", "time") or (isinstance(d, int) and d > 0)):
            raise BundleError(path, f"{what}: bad dimension {d!r}")
    return shape


def _check_onnx(path: Path, directory: Path, key: str, net: dict[str, Any]) -> None:
    """Checks one network entry against its ONNX file: name inside the bundle, names, shapes."""
    import onnx

    file = net.get("file")
    if not isinstance(file, str) or not file:
        raise BundleError(path, f"networks.{key}.file must be a file name")
    rel = PurePosixPath(file)
    if rel.is_absolute() or ".." in rel.parts or "\\" in file:
        raise BundleError(path, f"networks.{key}.file {file!r} leaves the bundle directory")
    onnx_path = directory / rel
    try:
        model = onnx.load(str(onnx_path))
    except Exception as err:  # onnx.load raises OSError, DecodeError and others
        raise BundleError(onnx_path, f"cannot load ONNX: {err}") from err
    graph = model.graph
    initialisers = {i.name for i in graph.initializer}
    for side, values in (("input", graph.input), ("output", graph.output)):
        name = net.get(side)
        shape = _dims(path, f"networks.{key}.{side}_shape", net.get(f"{side}_shape"))
        real = [v for v in values if v.name not in initialisers]
        match = [v for v in real if v.name == name]
        if not match:
            found = [v.name for v in real]
            raise BundleError(onnx_path, f"no graph {side} named {name!r} (has {found})")
        dims = match[0].type.tensor_type.shape.dim
        got: list[int | str] = [d.dim_param if d.dim_param else d.dim_value for d in dims]
        if len(got) != len(shape) or any(
            isinstance(want, int) and want != g for want, g in zip(shape, got, strict=True)
        ):
            raise BundleError(onnx_path, f"{side} {name!r} has shape {got}, manifest says {shape}")
        if match[0].type.tensor_type.elem_type != onnx.TensorProto.FLOAT:
            raise BundleError(onnx_path, f"{side} {name!r} is not float32")


def validate_bundle(directory: Path) -> dict[str, Any]:
    """Loads and checks `directory/bundle.json` and its ONNX graphs; returns the manifest.

    Raises BundleError naming the offending file and the problem.
    """
    path = directory / "bundle.json"
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise BundleError(path, f"cannot read: {err.strerror or err}") from err
    except json.JSONDecodeError as err:
        raise BundleError(path, f"invalid JSON at line {err.lineno}: {err.msg}") from err
    if not isinstance(manifest, dict):
        raise BundleError(path, "the manifest must be a JSON object")
    if manifest.get("format") != FORMAT or manifest.get("version") != VERSION:
        raise BundleError(path, f"not a {FORMAT} version {VERSION} manifest")
    system = manifest.get("system")
    if system not in SYSTEMS:
        raise BundleError(path, f"unknown system {system!r}")
    features = manifest.get("features")
    if not isinstance(features, dict) or not isinstance(features.get("blocks"), list):
        raise BundleError(path, "features must be a FeatureConfig object with blocks")
    if features.get("fps") != manifest.get("fps"):
        raise BundleError(path, "features.fps differs from fps")
    context = manifest.get("context")
    if not isinstance(context, int) or context < 0:
        raise BundleError(path, "context must be a non-negative integer")

    networks = manifest.get("networks")
    if not isinstance(networks, dict) or "speech" not in networks:
        raise BundleError(path, "networks.speech is missing")
    speech = networks["speech"]
    in_shape = _dims(path, "networks.speech.input_shape", speech.get("input_shape"))
    out_shape = _dims(path, "networks.speech.output_shape", speech.get("output_shape"))
    dim = in_shape[-1]
    if not isinstance(dim, int):
        raise BundleError(path, "networks.speech.input_shape must end in the feature width")
    if system != "aud2motion" and in_shape[1] != 2 * context + 1:
        raise BundleError(path, f"speech input window {in_shape[1]} != 2·context+1")
    _floats(path, "padding", manifest.get("padding"), dim)
    norm = manifest.get("input_norm")
    if norm is not None:
        _floats(path, "input_norm.mean", norm.get("mean"), dim)
        _floats(path, "input_norm.scale", norm.get("scale"), dim)
    _check_onnx(path, directory, "speech", speech)

    k = out_shape[-1]
    if system == "aud2repr2pose":
        decoder = networks.get("motion_decoder")
        if not isinstance(decoder, dict):
            raise BundleError(path, "aud2repr2pose needs networks.motion_decoder")
        if decoder.get("input_shape") != out_shape:
            raise BundleError(path, "motion_decoder.input_shape differs from the speech output")
        if decoder.get("input") != speech.get("output"):
            raise BundleError(path, "motion_decoder.input is not the speech network's output")
        k = _dims(path, "motion_decoder.output_shape", decoder.get("output_shape"))[-1]
        _check_onnx(path, directory, "motion_decoder", decoder)
    if not isinstance(k, int):
        raise BundleError(path, "the output width must be an integer")
    out_norm = manifest.get("output_norm")
    if not isinstance(out_norm, dict):
        raise BundleError(path, "output_norm is missing")
    _floats(path, "output_norm.mean", out_norm.get("mean"), k)
    scale = _floats(path, "output_norm.scale", out_norm.get("scale"), k)
    if any(s <= 0 for s in scale):
        raise BundleError(path, "output_norm.scale must be positive")

    _check_motion(path, manifest.get("motion"), k)
    _check_postprocess(path, manifest.get("postprocess"))
    if not isinstance(manifest.get("license"), str):
        raise BundleError(path, "license must be a string")
    return manifest


def _check_motion(path: Path, motion: Any, k: int) -> None:
    """Checks the motion layout: joints × 3 (× 2 with velocities) = K, parents before children."""
    if not isinstance(motion, dict):
        raise BundleError(path, "motion is missing")
    columns = motion.get("columns")
    per_joint = {"positions": 3, "positions+velocities": 6}.get(str(columns))
    if per_joint is None:
        raise BundleError(path, f"motion.columns {columns!r} unknown")
    if motion.get("layout") != "joint-xyz" or motion.get("units") != "cm":
        raise BundleError(path, "motion.layout must be joint-xyz and units cm")
    joints = motion.get("joints")
    if not isinstance(joints, list) or len(joints) * per_joint != k:
        count = len(joints) if isinstance(joints, list) else 0
        raise BundleError(path, f"{count} joints × {per_joint} columns != output width {k}")
    names = set()
    for i, joint in enumerate(joints):
        name = joint.get("name")
        if not isinstance(name, str) or name in names:
            raise BundleError(path, f"motion.joints[{i}]: missing or duplicate name")
        names.add(name)
        parent = joint.get("parent")
        if (parent is None) != (i == 0) or (parent is not None and not 0 <= parent < i):
            raise BundleError(path, f"motion.joints[{i}] ({name}): bad parent {parent!r}")
        _floats(path, f"motion.joints[{i}].offset", joint.get("offset"), 3)
    rest = motion.get("rest")
    if rest is not None:
        if not isinstance(rest, dict) or set(rest) != {"offsets", "measured_on"}:
            raise BundleError(path, "motion.rest must hold offsets and measured_on")
        offsets = rest["offsets"]
        if not isinstance(offsets, list) or len(offsets) != len(joints):
            raise BundleError(path, f"motion.rest.offsets: one offset per joint ({len(joints)})")
        for i, offset in enumerate(offsets):
            _floats(path, f"motion.rest.offsets[{i}]", offset, 3)
        if not isinstance(rest["measured_on"], str):
            raise BundleError(path, "motion.rest.measured_on must be a string")


def measure_rest(directory: Path, audio: Path) -> dict[str, Any]:
    """The rest skeleton of the bundle in `directory` measured on its own output for `audio`:
    the offsets `gesture` writes that motion's BVH with (median bone lengths, rigid layouts of the
    joints with several children; `gesture_core::fit`), for `motion.rest` in the manifest, so that
    every BVH and glTF of the model shares one skeleton."""
    import gesture

    motion = gesture.Generator(directory).generate(str(audio))
    offsets = motion.rest_offsets()
    return {"offsets": [[float(v) for v in row] for row in offsets], "measured_on": audio.name}


def _check_postprocess(path: Path, post: Any) -> None:
    """Checks the default post-processing block."""
    if not isinstance(post, dict) or not isinstance(post.get("hip_center"), bool):
        raise BundleError(path, "postprocess.hip_center must be a boolean")
    smooth = post.get("smooth")
    if not isinstance(smooth, dict) or smooth.get("kind") not in SMOOTHERS:
        raise BundleError(path, "postprocess.smooth.kind unknown")
    if smooth["kind"] == "savgol":
        window, order = smooth.get("window"), smooth.get("order")
        if not (isinstance(window, int) and window % 2 == 1 and isinstance(order, int)):
            raise BundleError(path, "savgol needs an odd integer window and an integer order")
        if not 0 <= order < window:
            raise BundleError(path, "savgol order must be below the window")
