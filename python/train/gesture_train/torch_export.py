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
    if dynamo and model.config.gru != "paper":
        raise ValueError("the released code's GRU exports with the legacy exporter only "
                         "(dynamo=False): it writes its ONNX GRU node from a symbolic function")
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


def export_motion_decoder(decoder: torch.nn.Module, code_size: int, path: Path) -> Path:
    """Writes MotionD as ONNX: input `code` `[batch, code_size]` → output `motion`."""
    decoder.eval()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(decoder, (torch.zeros(3, code_size),), str(path),
                          input_names=["code"], output_names=["motion"],
                          dynamic_axes={"code": {0: "batch"}, "motion": {0: "batch"}},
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
    velocities: bool = False,
    input_norm: dict[str, list[float]] | None = None,
    decoder: tuple[str, int] | None = None,
) -> Path:
    """Writes `bundle.json` for networks already saved in `directory`: the speech network
    `onnx_file` and, for Aud2Repr2Pose, `decoder` = (MotionD's file, code size). The motion is
    `joint-xyz` positions in cm (then velocities when `velocities`); `output_mean`/`output_scale`
    undo the normalisation of those `output_dims` columns."""
    if system not in ("aud2pose", "aud2motion", "aud2repr2pose"):
        raise ValueError(f"unknown system {system}")
    if (system == "aud2repr2pose") != (decoder is not None):
        raise ValueError("a motion decoder goes with aud2repr2pose, and only with it")
    per_step = system == "aud2motion"
    d = len(padding)
    speech_out = decoder[1] if decoder is not None else output_dims
    manifest = {
        "format": FORMAT,
        "version": VERSION,
        "name": name,
        "system": system,
        "fps": fps,
        "features": features,
        "context": 0 if per_step else context,
        "padding": padding,
        "input_norm": input_norm,
        "networks": {
            "speech": {
                "file": onnx_file,
                "input": "features",
                "input_shape": ["batch", "time", d] if per_step else ["batch", 2 * context + 1, d],
                "output": "out",
                "output_shape": ["batch", "time", speech_out] if per_step
                else ["batch", speech_out],
            }
        },
        "output_norm": {"mean": output_mean, "scale": output_scale},
        "motion": {
            "units": "cm",
            "columns": "positions+velocities" if velocities else "positions",
            "layout": "joint-xyz",
            "hip_centred": False,
            "joints": joints,
        },
        "postprocess": {"hip_center": False, "smooth": {"kind": "none"}},
        "provenance": provenance or {"source": "gesture_train"},
        "license": "Apache-2.0",
    }
    if decoder is not None:
        manifest["networks"]["motion_decoder"] = {  # type: ignore[index]
            "file": decoder[0],
            "input": "code",
            "input_shape": ["batch", decoder[1]],
            "output": "motion",
            "output_shape": ["batch", output_dims],
        }
    write_manifest(directory, manifest)
    return directory
