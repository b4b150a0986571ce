"""Interrupting a batch: `gesture-cli generate DIR` stopped with SIGINT (Ctrl-C) and SIGTERM
mid-run leaves every finished output complete and no partial file; eval refuses to overwrite
its --json / --plot without --force."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
from harness import cli_path, data_dir, run_cli

INPUTS = 48


def complete_bvh(path: Path) -> bool:
    """A BVH whose frame lines are all there, as many as its `Frames:` line says."""
    lines = path.read_text().splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("Frames:"))
    frames = int(lines[at].split()[1])
    body = [ln for ln in lines[at + 2 :] if ln.strip()]
    return len(body) == frames and all(
        len(ln.split()) == len(body[0].split()) for ln in body
    )


@pytest.mark.parametrize(
    "sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"]
)
def test_interrupted_batch_leaves_only_complete_files(
    tmp_path: Path, sig: signal.Signals
) -> None:
    src = data_dir() / "speech" / "arctic" / "arctic_a0007.wav"
    inputs = tmp_path / "in"
    inputs.mkdir()
    for i in range(INPUTS):
        (inputs / f"clip{i:02d}.wav").symlink_to(src)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [str(cli_path()), "generate", str(inputs), "-o", str(out), "-j", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300
    while not (out.is_dir() and any(out.glob("*.bvh"))):
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, "no output after 300 s"
        time.sleep(0.02)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr
    names = sorted(p.name for p in out.iterdir())
    finished = [n for n in names if n.endswith(".bvh")]
    assert names == finished, f"left behind: {set(names) - set(finished)}"
    assert 1 <= len(finished) < INPUTS, (
        f"{len(finished)} of {INPUTS}: not stopped mid-batch"
    )
    assert all(complete_bvh(out / n) for n in finished)
    print(
        f"{sig.name} after the first output: {len(finished)} of {INPUTS} complete, "
        "no partial files"
    )


def test_eval_outputs_are_not_overwritten_without_force(tmp_path: Path) -> None:
    bvh = data_dir() / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
    report = tmp_path / "r.json"
    plot = tmp_path / "p.svg"
    args = [
        "eval",
        "--reference",
        bvh,
        "--predicted",
        bvh,
        "--json",
        report,
        "--plot",
        plot,
    ]
    run_cli(*args)
    first = report.read_text()
    again = run_cli(*args, check=False)
    assert again.returncode == 2 and "--force" in again.stderr
    assert report.read_text() == first
    run_cli(*args, "--force")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.svg", "r.json"]
