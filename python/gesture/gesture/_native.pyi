"""Type stubs of gesture's native module (crates/gesture-py)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

PathLike = str | os.PathLike[str]
Speech = PathLike | npt.ArrayLike

class GestureError(Exception):
    """Base class of every error the gesture package raises."""

class AudioError(GestureError):
    """Audio that cannot be read or analysed."""

class ModelError(GestureError):
    """A model bundle that cannot be loaded or run."""

class MotionError(GestureError):
    """A motion file that cannot be read, or motion that does not fit."""

class OutputError(GestureError):
    """An output that cannot be written."""

class EvaluationError(GestureError):
    """An evaluation that cannot be made."""

class StreamError(GestureError):
    """A stream used after finish(), or fed samples it refuses."""

class ArgumentError(GestureError):
    """An argument with a value the package does not take."""

class Motion:
    """Joint positions in cm over frames at a frame rate, on a skeleton."""

    def __init__(
        self,
        positions: npt.NDArray[np.float64],
        fps: float,
        joint_names: Sequence[str] | None = None,
        parents: Sequence[int | None] | None = None,
        name: str | None = None,
    ) -> None: ...
    @property
    def positions(self) -> npt.NDArray[np.float32]:
        """float32 [frames, joints, 3]."""
    @property
    def fps(self) -> float: ...
    @property
    def joint_names(self) -> list[str] | None: ...
    @property
    def parents(self) -> list[int | None] | None: ...
    @property
    def offsets(self) -> npt.NDArray[np.float64] | None: ...
    def rest_offsets(self) -> npt.NDArray[np.float64]:
        """The rest offsets [joints, 3] BVH and glTF outputs of this motion are written with."""
    @property
    def name(self) -> str | None: ...
    @property
    def units(self) -> str: ...
    @property
    def frames(self) -> int: ...
    @property
    def duration_s(self) -> float: ...
    def __len__(self) -> int: ...
    def table(self) -> npt.NDArray[np.float32]:
        """The float32 [frames, columns] table a .npy of this motion holds."""
    def sidecar(self) -> dict[str, Any]:
        """The JSON sidecar a .npy of this motion gets."""
    def save(
        self,
        path: PathLike,
        format: str | None = None,
        force: bool = False,
        rig: PathLike | None = None,
        rig_map: PathLike | None = None,
        in_place: bool = False,
    ) -> None:
        """Writes BVH, .npy (+ sidecar), CSV, JSON, GLB or .gltf, by extension unless format is
        given; with rig= (a BVH skeleton), the motion retargeted onto it (.bvh, .glb, .gltf)."""

MotionSet = PathLike | Motion | Sequence[PathLike | Motion]

class Stream:
    """Live generation: push samples as they arrive, get final frames out."""

    @property
    def lookahead_s(self) -> float: ...
    @property
    def sample_rate(self) -> int: ...
    def push(self, samples: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """The frames that became final, float32 [k, joints, 3] (k may be 0)."""
    def finish(self) -> npt.NDArray[np.float32]:
        """The remaining frames; the stream cannot be used after it."""

class Generator:
    """A model ready to run: the built-in one, or a bundle directory."""

    def __init__(self, model: PathLike | None = None) -> None: ...
    def generate(
        self,
        speech: Speech,
        sample_rate: int | None = None,
        *,
        hip_center: bool | None = None,
        smooth: str | None = None,
        band_fill: bool = True,
        raw: bool = False,
    ) -> Motion: ...
    def stream(
        self,
        sample_rate: int,
        *,
        hip_center: bool | None = None,
        smooth: str | None = None,
        band_fill: bool = True,
    ) -> Stream: ...
    def features(
        self, speech: Speech, sample_rate: int | None = None, *, band_fill: bool = True
    ) -> npt.NDArray[np.float32]: ...
    @property
    def name(self) -> str: ...
    @property
    def system(self) -> str: ...
    @property
    def fps(self) -> float: ...
    @property
    def sample_rate(self) -> int | None: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def parents(self) -> list[int | None]: ...

def load_motion(
    path: PathLike,
    fps: float = 20.0,
    *,
    resample: str = "rotations",
    joints: Sequence[str] | None = None,
    end_sites: bool = False,
    velocities: bool = False,
    hip_center: bool = False,
    hip_joint: str | None = None,
    smooth: str = "none",
    units: str = "cm",
) -> Motion: ...
def features(
    audio: Speech,
    preset: str | None = None,
    *,
    config: Mapping[str, Any] | None = None,
    sample_rate: int | None = None,
) -> npt.NDArray[np.float32]: ...
def feature_config(
    preset: str | None = None, *, config: Mapping[str, Any] | None = None
) -> dict[str, Any]: ...
def silence_features(
    preset: str | None = None, *, config: Mapping[str, Any] | None = None
) -> list[float]: ...
def presets() -> dict[str, str]: ...
def evaluate(
    reference: MotionSet,
    predicted: MotionSet | Mapping[str, MotionSet],
    preset: str | None = None,
    *,
    joints: str | None = None,
    units: str | None = None,
    bins: str | None = None,
    fps: float | None = None,
    cca_components: int | None = None,
) -> dict[str, Any]:
    """The report of `gesture-cli eval --json`; preset "paper" (default) or "genea2022"."""
