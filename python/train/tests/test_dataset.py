"""The dataset builder on the real ZEGGS take: features and positions from the `gesture` package
(bit for bit what gesture-cli writes), aligned frame for frame; context windows at the edges;
normalisation round trip; split gaps."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import gesture
import numpy as np
import pytest

from gesture_train.dataset import (
    DatasetError,
    Normalisation,
    Pair,
    check_skeletons,
    context_windows,
    feature_setup,
    find_pairs,
    load_take,
    split_files,
    split_take,
)

REPO = Path(__file__).resolve().parents[3]
C = 30


def cli_path() -> Path:
    return Path(os.environ.get("GESTURE_CLI", REPO / "target" / "debug" / "gesture-cli"))


def preset(name: str) -> tuple[dict, list[float]]:
    def out(*args: str) -> str:
        return subprocess.run([str(cli_path()), "features", "--preset", name, *args],
                              check=True, capture_output=True, text=True).stdout
    return json.loads(out("--print-config")), json.loads(out("--print-padding"))


@pytest.fixture(scope="module")
def zeggs(tmp_path_factory: pytest.TempPathFactory, data_dir: Path):  # type: ignore[no-untyped-def]
    pairs = find_pairs(data_dir / "paired" / "zeggs")
    config, padding = preset("mfcc")
    cache = tmp_path_factory.mktemp("cache")
    take = load_take(pairs[0], config, cache, velocities=True)
    return pairs, take, padding, cache, config


def test_pairs_and_alignment(zeggs, data_dir: Path) -> None:  # type: ignore[no-untyped-def]
    pairs, take, _, _, _ = zeggs
    assert [p.name for p in pairs] == ["067_Speech_2_x_1_0"]
    # 68.83 s of audio and a 2065-frame 30 fps capture both give 1377 frames at 20 fps.
    assert take.features.shape == (1377, 26), take.features.shape
    assert take.motion.shape[0] == 1377
    joints = take.motion.shape[1] // 6  # positions then velocities
    assert take.motion.shape[1] == 6 * joints == 6 * 75
    # Velocities are the positions' first differences (v_0 = 0).
    pos, vel = take.motion[:, : 3 * joints], take.motion[:, 3 * joints :]
    np.testing.assert_allclose(vel[1:], np.diff(pos, axis=0), atol=1e-3)
    assert np.all(vel[0] == 0)
    print(f"ZEGGS take: {len(take.features)} aligned frames, {joints} joints")


def test_the_package_gives_the_cli_arrays(zeggs, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """What the builder computes in-process equals `gesture-cli features` / `motion` bit for bit
    (the builder ran them as subprocesses before)."""
    pairs, take, _, _, config = zeggs
    (tmp_path / "config.json").write_text(json.dumps(config))
    for args in (["features", pairs[0].audio, "--config", tmp_path / "config.json", "-o",
                  tmp_path / "f.npy"],
                 ["motion", pairs[0].motion, "-o", tmp_path / "m.npy", "--fps", "20.0",
                  "--resample", "rotations", "--velocities"]):
        subprocess.run([str(cli_path()), *map(str, args)], check=True, capture_output=True)
    feats, motion = np.load(tmp_path / "f.npy"), np.load(tmp_path / "m.npy")
    t = len(take.features)
    np.testing.assert_array_equal(take.features, feats[:t])
    np.testing.assert_array_equal(take.motion, motion[:t])
    sidecar = json.loads((tmp_path / "m.json").read_text())
    assert [j["name"] for j in take.joints] == sidecar["joints"]
    assert [j["parent"] for j in take.joints] == sidecar["parents"]
    # And the set-up: configuration and padding as --print-config / --print-padding state them.
    (cfg, pad), (cli_cfg, cli_pad) = feature_setup("mfcc"), preset("mfcc")
    assert cfg == cli_cfg
    np.testing.assert_array_equal(np.float32(pad), np.float32(cli_pad))


def test_cache_is_reused(zeggs, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    pairs, take, _, cache, config = zeggs
    before = sorted(p.name for p in cache.iterdir())

    def fail(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("computed again instead of read from the cache")

    monkeypatch.setattr(gesture, "features", fail)
    monkeypatch.setattr(gesture, "load_motion", fail)
    again = load_take(pairs[0], config, cache, velocities=True)
    assert sorted(p.name for p in cache.iterdir()) == before
    np.testing.assert_array_equal(again.features, take.features)


def test_windows_at_the_edges(zeggs) -> None:  # type: ignore[no-untyped-def]
    _, take, padding, _, _ = zeggs
    w = context_windows(take.features, padding, C)
    assert w.shape == (1377, 2 * C + 1, 26)
    pad = np.asarray(padding, dtype=np.float32)
    # Window 0: C frames of silence, then frames 0 … C.
    np.testing.assert_array_equal(w[0, :C], np.broadcast_to(pad, (C, 26)))
    np.testing.assert_array_equal(w[0, C:], take.features[: C + 1])
    # The last window: frames T−1−C … T−1, then C frames of silence.
    np.testing.assert_array_equal(w[-1, : C + 1], take.features[-C - 1 :])
    np.testing.assert_array_equal(w[-1, C + 1 :], np.broadcast_to(pad, (C, 26)))
    # Every window's centre is its target frame.
    np.testing.assert_array_equal(w[:, C], take.features)


def test_normalisation_round_trip(zeggs) -> None:  # type: ignore[no-untyped-def]
    _, take, _, _, _ = zeggs
    norm = Normalisation.fit(take.motion)
    y = norm.apply(take.motion)
    moving = norm.scale != 1.0
    np.testing.assert_allclose(y.mean(axis=0), 0, atol=1e-4)
    np.testing.assert_allclose(y.std(axis=0)[moving], 1, atol=1e-3)
    np.testing.assert_allclose(norm.invert(y), take.motion, atol=1e-3)
    # Constant columns (the velocities' first row aside, none here) keep scale 1.
    const = Normalisation.fit(np.ones((10, 3), dtype=np.float32))
    np.testing.assert_array_equal(const.scale, 1.0)


def test_split_leaves_a_window_between_splits() -> None:
    spans = split_take(1377, test=280, dev=100, context=C)
    assert spans.test == (1377 - 280, 1377)
    covered = {
        name: set(range(a - C, b + C))  # the frames the split's windows read
        for name, (a, b) in (("train", spans.train), ("dev", spans.dev), ("test", spans.test))
    }
    assert not covered["train"] & covered["dev"]
    assert not covered["dev"] & covered["test"]
    assert not covered["train"] & covered["test"]
    assert spans.dev[0] - spans.train[1] == 2 * C + 1
    with pytest.raises(DatasetError):
        split_take(300, test=280, dev=100, context=C)


def test_split_by_file_and_bad_folders(tmp_path: Path) -> None:
    pairs = [Pair(f"take{i}", tmp_path / f"{i}.wav", tmp_path / f"{i}.bvh") for i in range(5)]
    train, dev, test = split_files(pairs, dev=1, test=1)
    assert [p.name for p in test] == ["take4"] and [p.name for p in dev] == ["take3"]
    assert len(train) == 3
    with pytest.raises(DatasetError, match="no audio"):
        find_pairs(tmp_path)
    listing = tmp_path / "pairs.csv"
    listing.write_text("audio,motion\nmissing.wav,missing.bvh\n")
    with pytest.raises(DatasetError, match="does not exist"):
        find_pairs(tmp_path, listing)


def _link(src: Path, dst: Path) -> Path:
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.symlink_to(src)
    return dst


def test_audio_without_its_bvh_is_named(data_dir: Path, tmp_path: Path) -> None:
    zeggs = data_dir / "paired" / "zeggs"
    _link(zeggs / "067_Speech_2_x_1_0.wav", tmp_path / "take.wav")
    _link(zeggs / "067_Speech_2_x_1_0.bvh", tmp_path / "take.bvh")
    _link(data_dir / "speech" / "arctic" / "arctic_a0007.wav", tmp_path / "sub" / "extra.wav")
    with pytest.raises(DatasetError, match=r"without a partner.*sub/extra\.wav"):
        find_pairs(tmp_path)


def test_bvh_much_shorter_than_its_audio_is_refused(data_dir: Path, tmp_path: Path) -> None:
    zeggs = data_dir / "paired" / "zeggs"
    _link(zeggs / "067_Speech_2_x_1_0.wav", tmp_path / "take.wav")
    lines = (zeggs / "067_Speech_2_x_1_0.bvh").read_text().splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("Frames:"))
    keep = 1500  # 50 s of the 68.8 s take at 30 fps
    lines[at] = f"Frames: {keep}"
    (tmp_path / "take.bvh").write_text("\n".join(lines[: at + 2 + keep]) + "\n")
    config, _ = preset("mfcc")
    with pytest.raises(DatasetError, match=r"take\.bvh is 50\.00 s long but .*take\.wav is "
                                           r"68\.85 s.*more than 1 s shorter"):
        load_take(find_pairs(tmp_path)[0], config, tmp_path / "cache")


def test_two_skeletons_in_one_dataset_are_refused(zeggs, data_dir: Path,  # type: ignore[no-untyped-def]
                                                 tmp_path: Path) -> None:
    pairs, take, _, cache, config = zeggs
    bandai = data_dir / "bvh" / "bandai" / "dataset-2_wave-both-hands_normal_001.bvh"  # 6.7 s
    _link(data_dir / "speech" / "arctic" / "arctic_a0007.wav", tmp_path / "wave.wav")  # 4.0 s
    _link(bandai, tmp_path / "wave.bvh")
    other = find_pairs(tmp_path)[0]
    second = load_take(other, config, cache, velocities=True)
    check_skeletons([take, take], [pairs[0], pairs[0]])  # one skeleton: fine
    with pytest.raises(DatasetError, match=r"wave\.bvh has another skeleton than .*"
                                           r"067_Speech_2_x_1_0\.bvh"):
        check_skeletons([take, second], [pairs[0], other])
