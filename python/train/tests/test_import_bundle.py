"""The importer end to end: the bundle it writes, its validator, and its refusals."""

from __future__ import annotations

import copy
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import onnx
import pytest

from gesture_train import bundle, import_original
from gesture_train.bundle import BundleError, validate_bundle
from gesture_train.import_original import load_original, main
from gesture_train.onnx_export import export_motion_decoder, export_speech_encoder

REPO = Path(__file__).resolve().parents[3]
COMMITTED = REPO / "models" / "default"

# What `FeatureConfig::to_json` writes for preset trinity-demo, with the 44.1 kHz training rate.
TRINITY_DEMO_JSON = (
    '{"sample_rate":44100,"fps":20.0,"blocks":[{"kind":"mfcc","winlen":0.0666666667,'
    '"winstep":0.0166666667,"numcep":26,"nfilt":26,"nfft":512,"lowfreq":0.0,"highfreq":null,'
    '"preemph":0.97,"ceplifter":22,"append_energy":true,"sample_scale":"int16","deltas":null,'
    '"pool":{"mode":"decimate","factor":3}},{"kind":"prosody","time_step":0.0055555556,'
    '"pitch":{"floor":75.0,"ceiling":600.0,"max_candidates":15,"silence_threshold":0.03,'
    '"voicing_threshold":0.45,"octave_cost":0.01,"octave_jump_cost":0.35,'
    '"voiced_unvoiced_cost":0.14},"intensity":{"min_pitch":100.0,"subtract_mean":true},'
    '"pool":{"mode":"mean","factor":9}}]}'
)

_FINGERS = [f"{f}{k}" for f in ("Thumb", "Index", "Middle", "Ring", "Pinky") for k in (1, 2, 3)]
SPEC_JOINTS = (
    "Hips Spine Spine1 Spine2 Spine3 Neck Neck1 Head".split()
    + ["RightShoulder", "RightArm", "RightForeArm", "RightHand"]
    + [f"RightHand{f}" for f in _FINGERS]
    + ["LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"]
    + [f"LeftHand{f}" for f in _FINGERS]
)


@pytest.fixture(scope="module")
def imported(src_dir: Path, trinity_wav: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bundle written by `python -m gesture_train.import_original SRC DST`."""
    dst = tmp_path_factory.mktemp("bundle") / "default"
    assert main([str(src_dir), str(dst), "--check-audio", str(trinity_wav)]) == 0
    return dst


def test_written_bundle_is_valid_and_complete(imported: Path) -> None:
    manifest = validate_bundle(imported)
    assert sorted(p.name for p in imported.iterdir()) == [
        "LICENSE",
        "MODEL_CARD.md",
        "bundle.json",
        "motion_decoder.onnx",
        "speech_encoder.onnx",
    ]
    assert manifest["system"] == "aud2repr2pose" and manifest["context"] == 30
    assert manifest["features"] == json.loads(TRINITY_DEMO_JSON)
    assert manifest["networks"]["speech"]["input_shape"] == ["batch", 61, 30]
    assert manifest["networks"]["motion_decoder"]["output_shape"] == ["batch", 138]
    assert manifest["postprocess"] == {
        "hip_center": True,
        "smooth": {"kind": "savgol", "window": 9, "order": 3},
    }
    assert manifest["license"] == "Apache-2.0"
    metrics = manifest["provenance"]["metrics"]
    print("provenance metrics:", {k: f"{v:.3g}" for k, v in metrics.items()})
    assert metrics["code"] < 1e-4 and metrics["chain_normalised"] < 1e-4
    size = sum(p.stat().st_size for p in imported.iterdir())
    print(f"bundle size {size / 1e6:.2f} MB")
    assert size < 2_000_000


def test_normalisation_and_skeleton_come_from_the_source(imported: Path, src_dir: Path) -> None:
    manifest = json.loads((imported / "bundle.json").read_text())
    max_val = np.load(src_dir / "max_val.npy")
    mean_pose = np.load(src_dir / "mean_pose.npy")
    np.testing.assert_array_equal(manifest["output_norm"]["mean"], mean_pose)
    np.testing.assert_array_equal(manifest["output_norm"]["scale"], max_val + 1e-15)
    joints = manifest["motion"]["joints"]
    assert [j["name"] for j in joints] == SPEC_JOINTS
    names = [j["name"] for j in joints]
    pose = mean_pose.reshape(46, 3)
    for i, joint in enumerate(joints):
        name, parent = joint["name"], joint["parent"]
        if i == 0:
            assert parent is None and joint["offset"] == [0.0, 0.0, 0.0]
            continue
        pname = names[parent]
        if name[-1] in "123" and "Hand" in name:  # finger joints chain from the hand
            k = int(name[-1])
            assert pname == (name[:-1] + str(k - 1) if k > 1 else name[: name.index("Hand") + 4])
        elif name.endswith("Shoulder"):
            assert pname == "Spine3"
        np.testing.assert_allclose(joint["offset"], pose[i] - pose[parent], rtol=0, atol=1e-12)
    chain = ["Hips", "Spine", "Spine1", "Spine2", "Spine3", "Neck", "Neck1", "Head"]
    assert [names[joints[names.index(n)]["parent"]] for n in chain[1:]] == chain[:-1]
    assert names[joints[names.index("LeftHand")]["parent"]] == "LeftForeArm"


def test_rest_skeleton_is_the_typical_bones_of_the_output(
    imported: Path, trinity_wav: Path, tmp_path: Path
) -> None:
    """`motion.rest`: measured on the parity clip, each bone whose parent has one child is as
    long as the median of its lengths in the model's output for that clip (NumPy on what
    `gesture-cli generate --model` writes) and points as its mean-pose offset does."""
    manifest = json.loads((imported / "bundle.json").read_text())
    rest = manifest["motion"]["rest"]
    assert rest["measured_on"] == trinity_wav.name
    joints = manifest["motion"]["joints"]
    cli = os.environ.get("GESTURE_CLI", str(REPO / "target" / "debug" / "gesture-cli"))
    subprocess.run([cli, "generate", str(trinity_wav), "--model", str(imported), "-o",
                    str(tmp_path / "m.npy")], check=True)
    pos = np.load(tmp_path / "m.npy").astype(np.float64).reshape(-1, len(joints), 3)
    kids = [sum(1 for j in joints if j["parent"] == p) for p in range(len(joints))]
    checked = 0
    for i, joint in enumerate(joints):
        p = joint["parent"]
        if p is None or kids[p] != 1:
            continue
        median = np.median(np.linalg.norm(pos[:, i] - pos[:, p], axis=1))
        offset, mean_pose = np.array(rest["offsets"][i]), np.array(joint["offset"])
        assert np.linalg.norm(offset) == pytest.approx(median, rel=1e-9), joint["name"]
        cos = offset @ mean_pose / np.linalg.norm(offset) / np.linalg.norm(mean_pose)
        assert cos > 1 - 1e-12, joint["name"]
        checked += 1
    assert checked >= 30


def test_padding_matches_silence(imported: Path) -> None:
    padding = json.loads((imported / "bundle.json").read_text())["padding"]
    assert len(padding) == 30
    assert padding[0] == pytest.approx(np.log(np.finfo(np.float64).eps), abs=1e-12)
    assert padding[0] == pytest.approx(-36.0437, abs=1e-4) and not any(padding[1:])


def _broken(imported: Path, tmp_path: Path, edit) -> Path:
    """A copy of the bundle with `edit` applied to its manifest."""
    out = tmp_path / "broken"
    out.mkdir()
    for p in imported.iterdir():
        (out / p.name).write_bytes(p.read_bytes())
    manifest = json.loads((imported / "bundle.json").read_text())
    edit(manifest)
    (out / "bundle.json").write_text(json.dumps(manifest, indent=2))
    return out


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m["padding"].pop(), "padding has 29 values"),
        (lambda m: m["networks"]["speech"].update(file="../speech_encoder.onnx"), "leaves"),
        (lambda m: m["networks"]["speech"].update(output_shape=["batch", 100]), "shape"),
        (lambda m: m["networks"]["motion_decoder"].update(output="pose"), "pose"),
        (lambda m: m["output_norm"]["scale"].append(1.0), "139 values"),
        (lambda m: m["motion"]["joints"].pop(), "45 joints"),
        (lambda m: m["motion"]["joints"][3].update(parent=7), "bad parent"),
        (lambda m: m.update(context=20), "2·context+1"),
        (lambda m: m["postprocess"]["smooth"].update(window=8), "odd"),
        (lambda m: m["motion"]["rest"]["offsets"].pop(), "one offset per joint"),
        (lambda m: m["motion"]["rest"].pop("measured_on"), "motion.rest must hold"),
    ],
)
def test_validator_rejects_broken_manifests(imported: Path, tmp_path: Path, edit, message) -> None:
    broken = _broken(imported, tmp_path, edit)
    with pytest.raises(BundleError) as err:
        validate_bundle(broken)
    assert message in str(err.value)
    assert str(broken) in str(err.value)


def test_validator_names_line_of_bad_json_and_missing_onnx(imported: Path, tmp_path: Path) -> None:
    broken = _broken(imported, tmp_path, lambda m: None)
    (broken / "motion_decoder.onnx").unlink()
    with pytest.raises(BundleError) as err:
        validate_bundle(broken)
    assert str(broken / "motion_decoder.onnx") in str(err.value)
    (broken / "bundle.json").write_text('{\n  "format": "gesture-bundle",\n  oops\n}\n')
    with pytest.raises(BundleError) as err:
        validate_bundle(broken)
    assert "line 3" in str(err.value) and str(broken / "bundle.json") in str(err.value)


def test_refuses_to_overwrite_without_force_and_keeps_old_bundle_on_failure(
    imported: Path,
    src_dir: Path,
    trinity_wav: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    before = {p.name: p.read_bytes() for p in imported.iterdir()}
    assert main([str(src_dir), str(imported), "--check-audio", str(trinity_wav)]) == 1
    assert "--force" in capsys.readouterr().err
    # A parity failure (tolerance 0) must write nothing, even with --force.
    monkeypatch.setattr(import_original, "TOLERANCE", 0.0)
    assert main([str(src_dir), str(imported), "--force", "--check-audio", str(trinity_wav)]) == 1
    assert "nothing written" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in imported.iterdir()} == before
    assert [p.name for p in imported.parent.iterdir()] == ["default"]  # no temp dirs left


def test_force_replaces_a_bundle(imported: Path, src_dir: Path, trinity_wav: Path) -> None:
    (imported / "stale.txt").write_text("left over\n")
    assert main([str(src_dir), str(imported), "--force", "--check-audio", str(trinity_wav)]) == 0
    assert not (imported / "stale.txt").exists()
    validate_bundle(imported)
    assert [p.name for p in imported.parent.iterdir()] == ["default"]


def test_committed_bundle_is_current(src_dir: Path, imported: Path) -> None:
    """models/default is valid and holds exactly what the importer produces now."""
    committed = validate_bundle(COMMITTED)
    original = load_original(src_dir)
    for file, fresh in (
        ("speech_encoder.onnx", export_speech_encoder(original.speech)),
        ("motion_decoder.onnx", export_motion_decoder(original.decoder)),
    ):
        stored = onnx.load(str(COMMITTED / file))
        assert stored.SerializeToString() == fresh.SerializeToString(), file
    now = json.loads((imported / "bundle.json").read_text())
    strip = copy.deepcopy
    a, b = strip(committed), strip(now)
    for m in (a, b):  # measured figures depend on the machine's BLAS; the rest must not
        m["provenance"].pop("metrics")
        m["provenance"].pop("checked_on")
    assert a == b
    assert (COMMITTED / "LICENSE").read_bytes() == (src_dir / "LICENSE").read_bytes()
    assert bundle.TRINITY_JOINTS == tuple(SPEC_JOINTS)
