"""Dataset build time before and after the `gesture` package, side by side in one run.

Before: `gesture_train`'s builder ran `gesture-cli features` and `gesture-cli motion` as two
subprocesses per recording. After: it calls `gesture.features` and `gesture.load_motion` in its
own process. Both compute the same arrays (checked here, bit for bit); the figure is the wall time
of building the dataset of the real paired recordings (no cache), best of --repeat runs.

    python benches/dataset_build.py [--cli target/release/gesture-cli] [--repeat 3]

Needs the wheel installed in the running Python (release build: `pip install ./python/gesture`).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import gesture
import numpy as np

REPO = Path(__file__).resolve().parents[1]


def pairs(data: Path) -> list[tuple[Path, Path]]:
    """The paired recordings: the ZEGGS take, and the Bandai captures with ARCTIC speech."""
    zeggs = data / "paired" / "zeggs"
    out = [(zeggs / "067_Speech_2_x_1_0.wav", zeggs / "067_Speech_2_x_1_0.bvh")]
    arctic = sorted((data / "speech" / "arctic").glob("*.wav"))
    bandai = sorted((data / "bvh" / "bandai").glob("*.bvh"))
    out += [(arctic[i % len(arctic)], b) for i, b in enumerate(bandai)]
    return out


def with_cli(cli: Path, config: dict, recordings: list[tuple[Path, Path]], work: Path) -> list:
    (work / "config.json").write_text(json.dumps(config))
    arrays = []
    for i, (audio, bvh) in enumerate(recordings):
        f, m = work / f"{i}.features.npy", work / f"{i}.motion.npy"
        for args in (["features", audio, "--config", work / "config.json", "-o", f, "--force"],
                     ["motion", bvh, "-o", m, "--fps", repr(float(config["fps"])),
                      "--resample", "rotations", "--velocities", "--force"]):
            subprocess.run([str(cli), *map(str, args)], check=True, capture_output=True)
        arrays.append((np.load(f), np.load(m)))
    return arrays


def with_package(config: dict, recordings: list[tuple[Path, Path]]) -> list:
    return [(gesture.features(audio, config=config),
             gesture.load_motion(bvh, fps=float(config["fps"]), velocities=True).table())
            for audio, bvh in recordings]


def best(repeat: int, run) -> tuple[float, list]:  # type: ignore[no-untyped-def]
    times, result = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - t)
    return min(times), result


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cli", type=Path, default=REPO / "target" / "release" / "gesture-cli")
    p.add_argument("--data", type=Path, default=Path(os.environ.get(
        "GESTURE_SHARED", REPO.parent / "shared")) / "data")
    p.add_argument("--preset", default="mfcc")
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    config = gesture.feature_config(args.preset)
    recordings = pairs(args.data)
    with tempfile.TemporaryDirectory() as tmp:
        t_cli, a = best(args.repeat, lambda: with_cli(args.cli, config, recordings, Path(tmp)))
    t_pkg, b = best(args.repeat, lambda: with_package(config, recordings))
    for (fa, ma), (fb, mb) in zip(a, b):
        np.testing.assert_array_equal(fa, fb)
        np.testing.assert_array_equal(ma, mb)
    seconds = sum(len(f) for f, _ in b) / float(config["fps"])
    print(f"{len(recordings)} recordings, {seconds:.1f} s of speech, preset {args.preset}; "
          f"arrays identical")
    print(f"gesture-cli subprocesses: {t_cli:.3f} s")
    print(f"gesture package:          {t_pkg:.3f} s  ({t_cli / t_pkg:.2f}x)")


if __name__ == "__main__":
    main()
