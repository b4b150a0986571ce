"""The committed malformed-input suite (tests/malformed/): damaged audio, BVH files and model
bundles, each refused by gesture-cli with its own error message naming the file, the documented
exit code, and no output file left behind. Prints how many inputs it checked."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from harness import REPO, run_cli

SUITE = REPO / "tests" / "malformed"
CASES = json.loads((SUITE / "cases.json").read_text())
GROUPS = {k: v for k, v in CASES.items() if k != "about"}
ALL = [(group, name) for group, spec in GROUPS.items() for name in spec["cases"]]


def input_path(group: str, name: str) -> Path:
    if name.startswith("{repo}"):
        return Path(name.replace("{repo}", str(REPO)))
    return SUITE / GROUPS[group]["dir"] / name


def test_the_suite_is_complete(capsys: pytest.CaptureFixture[str]) -> None:
    """Every committed file is a case, every case a committed file, and the kinds the issue
    names are all there."""
    committed = {
        (d.name, p.name)
        for d in SUITE.iterdir()
        if d.is_dir()
        for p in d.iterdir()
    }
    named = {(GROUPS[g]["dir"], n) for g, n in ALL if not n.startswith("{repo}")}
    assert committed == named, (committed - named, named - committed)
    for required in ("zero-length.wav", "truncated-data.wav", "nan-samples.wav",
                     "truncated-in-header.mp3", "garbled-frames.mp3", "escaping-path",
                     "giant-initializer", "giant-constant-of-shape", "wrong-window"):
        assert any(n == required for _, n in ALL), required
    counts = ", ".join(f"{g} {len(s['cases'])}" for g, s in GROUPS.items())
    with capsys.disabled():
        print(f"\nmalformed-input suite: {len(ALL)} inputs ({counts})")


@pytest.mark.parametrize(("group", "name"), ALL, ids=[f"{g}/{n.split('/')[-1]}" for g, n in ALL])
def test_malformed_input_is_refused_with_its_message(group: str, name: str, tmp_path: Path) -> None:
    spec = GROUPS[group]
    path = input_path(group, name)
    assert path.exists() or path.is_symlink(), path
    out = tmp_path / "out"
    out.mkdir()
    args = [
        a.replace("{input}", str(path)).replace("{output}", str(out / "result")).replace(
            "{repo}", str(REPO))
        for a in spec["args"]
    ]
    proc = run_cli(*args, check=False)
    expected = spec["cases"][name]
    print(f"{group}/{path.name}: exit {proc.returncode}: {proc.stderr.strip().splitlines()[0]}")
    assert proc.returncode == spec["exit"], proc.stderr
    assert expected in proc.stderr, proc.stderr
    assert path.name in proc.stderr, f"the message does not name {path.name}: {proc.stderr}"
    assert "panicked" not in proc.stderr
    assert list(out.iterdir()) == [], f"left behind: {list(out.iterdir())}"


def test_a_closed_stdout_is_not_a_panic() -> None:
    """`gesture-cli … | head` closes the pipe early: the write fails with EPIPE, which is not an
    error of the command (it used to panic in println!)."""
    import subprocess

    from harness import cli_path

    for args in (["features", "--preset", "mfcc+prosody", "--print-config"],
                 ["features", "--list"]):
        proc = subprocess.Popen([str(cli_path()), *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
        assert proc.stdout is not None and proc.stderr is not None
        proc.stdout.close()
        stderr = proc.stderr.read().decode()
        assert proc.wait(timeout=60) == 0, stderr
        assert "panicked" not in stderr, stderr
