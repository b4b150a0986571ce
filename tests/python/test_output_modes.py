"""Output files get the usual mode for new files: 0666 less the umask (0644 under umask 022, 0600
under 077), whatever command wrote them; `--force` over an existing file keeps that file's mode.
(The temporary file an output is written to before its rename used to leave every output 0600.)
"""

from __future__ import annotations

import os
import stat
import subprocess
from pathlib import Path

import pytest
from harness import cli_path, data_dir

ARCTIC = "speech/arctic/arctic_a0007.wav"
BVH = "paired/zeggs/067_Speech_2_x_1_0.bvh"


def run_with_umask(umask: int, *args: str | Path) -> None:
    """Runs gesture-cli under `umask`; fails the test with its stderr if it fails."""

    def set_umask() -> None:
        os.umask(umask)

    proc = subprocess.run(
        [str(cli_path()), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
        preexec_fn=set_umask,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_outputs_get_the_mode_of_new_files(tmp_path: Path, umask: int) -> None:
    data = data_dir()
    out = tmp_path / f"u{umask:03o}"
    out.mkdir()
    speech = data / ARCTIC
    expected = 0o666 & ~umask
    written: list[Path] = []
    for fmt in ("bvh", "npy", "csv", "json"):
        target = out / f"gen_{fmt}.{fmt}"
        run_with_umask(umask, "generate", speech, "-o", target)
        written.append(target)
    written.append(out / "gen_npy.json")  # the .npy's sidecar
    run_with_umask(umask, "motion", data / BVH, "-o", out / "take.npy", "--bvh-out", out / "take.bvh")
    written += [out / "take.npy", out / "take.json", out / "take.bvh"]
    run_with_umask(umask, "features", speech, "--preset", "mfcc", "-o", out / "feats.npy")
    written.append(out / "feats.npy")
    for path in written:
        assert path.is_file(), path
        assert mode(path) == expected, f"{path.name}: {mode(path):o}, expected {expected:o}"


def test_force_keeps_the_mode_of_the_file_it_replaces(tmp_path: Path) -> None:
    speech = data_dir() / ARCTIC
    target = tmp_path / "gen.bvh"
    run_with_umask(0o022, "generate", speech, "-o", target)
    assert mode(target) == 0o644
    target.chmod(0o640)
    before = target.stat().st_ino
    run_with_umask(0o022, "generate", speech, "-o", target, "--force", "--smooth", "none")
    assert target.stat().st_ino != before, "the file was not replaced"
    assert mode(target) == 0o640
