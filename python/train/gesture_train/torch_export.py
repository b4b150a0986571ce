"""ONNX export of PyTorch speech networks (`models.SpeechNetwork`) with either of PyTorch's
exporters, and the bundle that `gesture-cli generate` runs them from.

Both exporters write one standard ONNX `GRU` node (PyTorch's gate order converted to ONNX's,
`linear_before_reset=1`) with an initial state computed as zeros of the batch's shape; the
runtime recognises that zero state and splits the graph at the GRU.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import torch

from gesture_train.bundle import FORMAT, VERSION, write_manifest
from gesture_train.models import SpeechNetwork

#: Opset of the legacy exporter's graphs (onnxruntime and tract 0.23 both run it).
LEGACY_OPSET = 17
#: Opset of the dynamo exporter's graphs (its lowest well-supported one).
DYNAMO_OPSET = 18


def export_speech_network(
    model: SpeechNetwork, path: Path, *, window: int | None, dynamo: bool
) -> Path:
    """Writes `model` (put in eval mode) as ONNX with input `features` and output `out`.

    Window systems (`window` frames, `per_step=False`): `[batch, window, D] → [batch, out]`.
    Aud2Motion (`window=None`, `per_step=True`): `[batch, time, D] → [batch, time, out]`.
    `dynamo` picks `torch.onnx.export(dynamo=True)` (torch.export based) over the TorchScript one.
    """
    if (window is None) != model.per_step:
        raise ValueError("give a window length exactly for window (not per-step) networks")
    model.eval()
    d = model.config.input_dims
    # Sizes other than 1 so that neither exporter specialises the dynamic axes.
    example = torch.zeros(3, window if window is not None else 40, d)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if dynamo:
            batch = torch.export.Dim("batch")
            axes: dict[int, Any] = {0: batch}
            if window is None:
                axes[1] = torch.export.Dim("time")
            torch.onnx.export(model, (example,), str(path), input_names=["features"],
                              output_names=["out"], dynamic_shapes=(axes,), dynamo=True,
                              opset_version=DYNAMO_OPSET, external_data=False, verbose=False)
        else:
            in_axes = {0: "batch"} if window is not None else {0: "batch", 1: "time"}
            out_axes = {0: "batch"} if window is not None else {0: "batch", 1: "time"}
            torch.onnx.export(model, (example,), str(path), input_names=["features"],
                              output_names=["out"],
                              dynamic_axes={"features": in_axes, "out": out_axes},
                              dynamo=False, opset_version=LEGACY_OPSET)
    return path


def speech_bundle(
    directory: Path,
    *,
    system: str,
    features: dict[str, Any],
    padding: list[float],
    context: int,
    output_dims: int,
    joints: list[dict[str, Any]],
    output_mean: list[float],
    output_scale: list[float],
    fps: float = 20.0,
    onnx_file: str = "speech.onnx",
    name: str = "trained",
    provenance: dict[str, Any] | None = None,
) -> Path:
    """Writes `bundle.json` for one speech network already saved as `directory/onnx_file`
    (Aud2Pose or Aud2Motion; positions as `joint-xyz` in cm, the first `3·len(joints)` output
    columns)."""
    if system not in ("aud2pose", "aud2motion"):
        raise ValueError(f"speech_bundle writes aud2pose or aud2motion bundles, not {system}")
    per_step = system == "aud2motion"
    d = len(padding)
    manifest = {
        "format": FORMAT,
        "version": VERSION,
        "name": name,
        "system": system,
        "fps": fps,
        "features": features,
        "context": 0 if per_step else context,
        "padding": padding,
        "input_norm": None,
        "networks": {
            "speech": {
                "file": onnx_file,
                "input": "features",
                "input_shape": ["batch", "time", d] if per_step else ["batch", 2 * context + 1, d],
                "output": "out",
                "output_shape": ["batch", "time", output_dims] if per_step
                else ["batch", output_dims],
            }
        },
        "output_norm": {"mean": output_mean, "scale": output_scale},
        "motion": {
            "units": "cm",
            "columns": "positions",
            "layout": "joint-xyz",
            "hip_centred": False,
            "joints": joints,
        },
        "postprocess": {"hip_center": False, "smooth": {"kind": "none"}},
        "provenance": provenance or {"source": "gesture_train"},
        "license": "Apache-2.0",
    }
    write_manifest(directory, manifest)
    return directory
