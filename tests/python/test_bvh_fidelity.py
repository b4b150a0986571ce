"""The BVH `generate` writes follows the model (issue 16): its skeleton's bones have the typical
lengths of the positions the network gave, and its joints (forward kinematics by NumPy, not by
the tool) land where the network put them. Figures on the default model's output for the Trinity
clip; the positions' own bone lengths vary by several centimetres over time, so no fixed skeleton
follows them exactly."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from harness import REPO
from test_motion_reference import CLI, DATA, numpy_fk, read_bvh

TRINITY = DATA / "speech" / "trinity" / "audio3_20sec.wav"


CLIPS = {
    "trinity": TRINITY,
    "arctic": DATA / "speech" / "arctic" / "arctic_a0007.wav",
    "beat": DATA / "speech" / "beat" / "2_scott_0_103_103.wav",
}


@pytest.mark.parametrize("clip", list(CLIPS))
def test_generated_bvh_follows_the_positions(tmp_path: Path, clip: str) -> None:
    """Every clip is written on the model's one skeleton, measured on the Trinity clip at import.
    The network's bone lengths depend on the speech (its forearm's median is 27.5 cm on the
    Trinity clip, 24.2 cm on the BEAT one), so on other clips the fixed skeleton follows the
    positions less closely: the figures are printed for each clip."""
    for out in ("speech.bvh", "speech.npy"):
        subprocess.run([CLI, "generate", str(CLIPS[clip]), "-o", str(tmp_path / out)],
                       check=True)
    sidecar = json.loads((tmp_path / "speech.json").read_text())
    names, parents = sidecar["joints"], sidecar["parents"]
    model = np.load(tmp_path / "speech.npy").astype(np.float64)
    model = model.reshape(len(model), len(names), 3)

    bvh_names, fps, flat = numpy_fk(tmp_path / "speech.bvh")
    assert fps == sidecar["fps"]
    fk = flat.reshape(len(flat), len(bvh_names), 3)[:, [bvh_names.index(n) for n in names]]
    assert fk.shape == model.shape

    # Bone lengths: the written skeleton's (rigid) against the positions' median lengths.
    worst_ratio = 0.0
    for j, p in enumerate(parents):
        if p is None:
            continue
        typical = np.median(np.linalg.norm(model[:, j] - model[:, p], axis=1))
        written = np.linalg.norm(fk[0, j] - fk[0, p])
        assert typical > 0.1, names[j]
        worst_ratio = max(worst_ratio, abs(written / typical - 1.0))

    err = np.linalg.norm(fk - model, axis=2)
    wrists = [names.index("LeftHand"), names.index("RightHand")]
    wrist_p99 = float(np.percentile(err[:, wrists], 99))
    worst_joint = names[int(np.argmax(err.mean(axis=0)))]
    print(
        f"\n{clip}: bone lengths within {100 * worst_ratio:.3f} % of the median; joints "
        f"{err.mean():.3f} cm off on average (worst joint {worst_joint} "
        f"{err.mean(axis=0).max():.3f} cm, max {err.max():.2f} cm); wrists "
        f"{wrist_p99:.3f} cm at the 99th percentile"
    )
    if clip == "trinity":  # the clip the skeleton was measured on: the bounds
        assert worst_ratio <= 0.03
        assert err.mean() <= 1.0
        assert wrist_p99 <= 3.0
    else:  # other speech: the network's bones are shorter or longer (forearm 23.6-27.5 cm)
        assert err.mean() <= 1.5

    # The skeleton is the bundle's measured rest skeleton, whatever the speech.
    rest = json.loads((REPO / "models" / "default" / "bundle.json").read_text())["motion"]["rest"]
    assert rest["measured_on"] == TRINITY.name
    offsets = {n.name: n.offset for n in read_bvh(tmp_path / "speech.bvh")[0]}
    for name, offset in zip(names, rest["offsets"]):
        assert np.allclose(offsets[name], offset, atol=1e-4), name

