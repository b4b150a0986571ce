"""`python -m gesture.ray_generate` on a local Ray instance (loopback, 2 workers): a directory of
4 recordings gives the 4 files `gesture-cli generate` writes, byte for byte; a rerun skips them;
`--reference` evaluates the outputs as `gesture-cli eval --json` does."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from harness import REPO, run_cli, speech_files


def run_module(*args: str | Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_DEDUP_LOGS="0")
    proc = subprocess.run([sys.executable, "-m", "gesture.ray_generate", *map(str, args),
                           "--workers", "2"],
                          check=False, capture_output=True, text=True, timeout=600, env=env,
                          cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc


def test_a_corpus_on_ray_equals_the_cli_and_restarts(tmp_path: Path) -> None:
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    chosen = [p for p in speech_files() if "beat" not in str(p)][:4]
    for p in chosen:
        (corpus / p.name).symlink_to(p)
    out, cli_out = tmp_path / "out", tmp_path / "cli"
    proc = run_module(corpus, out, "--format", "npy")
    assert "4 written, 0 skipped" in proc.stderr, proc.stderr[-2000:]
    run_cli("generate", corpus, "-o", cli_out, "--format", "npy")
    names = sorted(f.name for f in cli_out.iterdir())
    assert len(names) == 8 and sorted(f.name for f in out.iterdir()) == names
    for name in names:
        assert (out / name).read_bytes() == (cli_out / name).read_bytes(), name

    # A rerun finds every output done; one removed output is made again, the same bytes.
    stamps = {f.name: f.stat().st_mtime_ns for f in out.iterdir()}
    proc = run_module(corpus, out, "--format", "npy")
    assert "0 written, 4 skipped" in proc.stderr, proc.stderr[-2000:]
    assert {f.name: f.stat().st_mtime_ns for f in out.iterdir()} == stamps
    first = chosen[0].stem
    (out / f"{first}.npy").unlink()
    proc = run_module(corpus, out, "--format", "npy")
    assert "1 written, 3 skipped" in proc.stderr, proc.stderr[-2000:]
    assert (out / f"{first}.npy").read_bytes() == (cli_out / f"{first}.npy").read_bytes()


def test_evaluation_on_ray_equals_eval_json(tmp_path: Path) -> None:
    """Generation and its evaluation in one run, against a reference of the same recordings
    generated without smoothing (the model's skeleton on both sides)."""
    corpus, ref, out = tmp_path / "corpus", tmp_path / "ref", tmp_path / "smoothed"
    corpus.mkdir()
    for p in speech_files()[:2]:
        (corpus / p.name).symlink_to(p)
    run_cli("generate", corpus, "-o", ref, "--format", "npy", "--smooth", "none")
    report = tmp_path / "report.json"
    run_module(corpus, out, "--format", "npy", "--reference", ref, "--report", report)
    run_cli("eval", "--reference", ref, "--predicted", out, "--json", tmp_path / "cli.json")
    got = json.loads(report.read_text())
    assert got == json.loads((tmp_path / "cli.json").read_text())
    assert [s["name"] for s in got["systems"]] == ["smoothed"]
