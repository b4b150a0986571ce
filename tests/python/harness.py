"""Shared helpers of the Python tests: where the CLI and the real data are, how to run it."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import soundfile

REPO = Path(__file__).resolve().parents[2]


def cli_path() -> Path:
    """The gesture-cli binary the tests drive (scripts/test.sh exports GESTURE_CLI)."""
    return Path(os.environ.get("GESTURE_CLI", REPO / "target" / "debug" / "gesture-cli"))


def example_exe(name: str) -> Path:
    """The Rust example `name` as `cargo test --workspace` builds it, built if need be.

    `cargo build -p <crate> --example <name>` would resolve the features of that crate alone and
    build it and its dependencies a second time for them (18 minutes of one CI run); after
    scripts/test.sh's `cargo test --workspace` this finds its build up to date in a second."""
    proc = subprocess.run(
        ["cargo", "test", "-q", "--workspace", "--no-run", "--message-format=json"],
        cwd=REPO,
        check=False,
        capture_output=True,
        text=True,
        timeout=3000,
    )
    assert proc.returncode == 0, f"cargo test --no-run failed:\n{proc.stderr}"
    for line in proc.stdout.splitlines():
        msg = json.loads(line)
        target = msg.get("target", {})
        if (
            msg.get("reason") == "compiler-artifact"
            and target.get("kind") == ["example"]
            and target.get("name") == name
            and msg.get("executable")
        ):
            return Path(msg["executable"])
    raise AssertionError(f"cargo test --workspace --no-run built no example {name!r}")


def shared_dir() -> Path:
    """../shared beside the checkout (scripts/test.sh exports GESTURE_SHARED)."""
    return Path(os.environ.get("GESTURE_SHARED", REPO.parent / "shared"))


def data_dir() -> Path:
    """The real recordings; the tests fail, never skip, when they are missing."""
    d = shared_dir() / "data"
    assert d.is_dir(), f"{d} is missing: the tests run on the real data in ../shared/data"
    return d


def speech_files() -> list[Path]:
    """Every real speech WAV, plus the ZEGGS take (duration off the 5 ms grid)."""
    d = data_dir()
    files = sorted((d / "speech").rglob("*.wav"))
    files.append(d / "paired" / "zeggs" / "067_Speech_2_x_1_0.wav")
    assert len(files) >= 7, files
    return files


def read_mono(path: Path) -> tuple[np.ndarray, int]:
    """Float64 mono samples in [-1, 1]: channels averaged in floating point, as gesture does."""
    x, fs = soundfile.read(str(path), dtype="float64", always_2d=True)
    return x.mean(axis=1), int(fs)


def run_cli(*args: str | Path, check: bool = True) -> subprocess.CompletedProcess[str]:
    """Runs gesture-cli with `args`; fails the test with its stderr when `check` and it fails."""
    exe = cli_path()
    assert exe.exists(), f"{exe} is not built (scripts/test.sh builds it)"
    proc = subprocess.run(
        [str(exe), *map(str, args)], check=False, capture_output=True, text=True, timeout=600
    )
    if check and proc.returncode != 0:
        pytest.fail(f"gesture-cli {' '.join(map(str, args))} failed:\n{proc.stderr}")
    return proc


def cli_features(audio: Path, config: dict, tmp: Path) -> np.ndarray:
    """Runs `gesture-cli features --config` and loads the float32 matrix it writes."""
    cfg = tmp / "config.json"
    cfg.write_text(json.dumps(config))
    out = tmp / "out.npy"
    run_cli("features", audio, "--config", cfg, "-o", out, "--force")
    return np.load(out)
