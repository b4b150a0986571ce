"""`--threads N` spreads one recording over N threads (frames, feature blocks, GRU directions,
network windows, BVH text) and `-j` shares the same pool: the outputs are the same bytes for
every N, for one file and for a directory run several at a time."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from harness import data_dir, run_cli

BEAT = "speech/beat/2_scott_0_103_103.wav"  # 62 s of 16 kHz speech: resampled and band filled
TRINITY = "speech/trinity/audio3_20sec.wav"  # 44.1 kHz stereo: the model's own rate


@pytest.mark.parametrize("speech", [BEAT, TRINITY], ids=["beat", "trinity"])
def test_generate_writes_the_same_bytes_on_any_number_of_threads(
    tmp_path: Path, speech: str
) -> None:
    wav = data_dir() / speech
    outputs = {}
    for threads in (1, 2, 5):
        out = tmp_path / f"t{threads}.bvh"
        run_cli("generate", wav, "-o", out, "--threads", threads)
        outputs[threads] = out.read_bytes()
    assert len(outputs[1]) > 100_000
    assert outputs[2] == outputs[1]
    assert outputs[5] == outputs[1]


def test_features_are_the_same_bytes_on_any_number_of_threads(tmp_path: Path) -> None:
    wav = data_dir() / BEAT
    got = {}
    for preset in ("trinity-demo", "all"):
        for threads in (1, 3):
            out = tmp_path / f"{preset}-{threads}.npy"
            run_cli("features", wav, "--preset", preset, "-o", out, "--threads", threads)
            got[preset, threads] = out.read_bytes()
        assert got[preset, 3] == got[preset, 1], preset


def test_jobs_and_threads_share_one_pool_and_give_each_file_its_one_thread_bytes(
    tmp_path: Path,
) -> None:
    speech = tmp_path / "speech"
    speech.mkdir()
    for rel in (BEAT, TRINITY, "speech/arctic/arctic_a0007.wav"):
        shutil.copy(data_dir() / rel, speech)
    alone = tmp_path / "alone"
    alone.mkdir()
    for wav in sorted(speech.iterdir()):
        run_cli("generate", wav, "-o", alone / f"{wav.stem}.bvh", "--threads", 1)
    together = tmp_path / "together"
    run_cli("generate", speech, "-o", together, "-j", 3, "--threads", 2)
    names = sorted(p.name for p in alone.iterdir())
    assert sorted(p.name for p in together.iterdir()) == names
    for name in names:
        assert (together / name).read_bytes() == (alone / name).read_bytes(), name


def test_a_thread_count_of_zero_is_refused_by_name(tmp_path: Path) -> None:
    proc = run_cli("generate", data_dir() / TRINITY, "-o", tmp_path / "x.bvh", "--threads", 0,
                   check=False)
    assert proc.returncode == 2, proc.stderr
    assert "--threads" in proc.stderr
    assert not (tmp_path / "x.bvh").exists()
