"""Shared fixtures: the real data directory (tests FAIL without it) and the authors' model files."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


def shared_data() -> Path:
    """`$GESTURE_SHARED/data`, or `<repo>/../shared/data`; fails the test when it is missing."""
    shared = Path(os.environ.get("GESTURE_SHARED", REPO.parent / "shared"))
    data = shared / "data"
    if not data.is_dir():
        pytest.fail(f"{data} is missing: these tests run on the real data in ../shared/data")
    return data


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The real data directory."""
    return shared_data()


@pytest.fixture(scope="session")
def src_dir(data_dir: Path) -> Path:
    """The authors' published English model (SPEC.md §8)."""
    src = data_dir / "pretrained" / "kucherenko2021-trinity-demo"
    if not src.is_dir():
        pytest.fail(f"{src} is missing")
    return src


@pytest.fixture(scope="session")
def trinity_wav(data_dir: Path) -> Path:
    """20 s of the Trinity actor's speech, 44.1 kHz stereo 16-bit."""
    wav = data_dir / "speech" / "trinity" / "audio3_20sec.wav"
    if not wav.is_file():
        pytest.fail(f"{wav} is missing")
    return wav
