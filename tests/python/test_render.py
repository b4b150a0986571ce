"""`gesture-cli render`: the MP4 (decoded by ffprobe/ffmpeg), GIF (decoded by Pillow) and PNG
contact sheet it writes have the frames, sizes and audio they should, the skeleton's pixels move
where the motion moves and stay put where it does not; missing ffmpeg and bad inputs are clear
errors."""

from __future__ import annotations

import itertools
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from harness import cli_path, data_dir, run_cli
from PIL import Image, ImageSequence

# The bottom rows hold the time label, which changes every frame: compare pixels above it.
LABEL_ROWS = 32
VIEW = 160  # --size of one view in these tests (a frame is 2 views wide per motion)


def zeggs() -> tuple[Path, Path]:
    d = data_dir() / "paired" / "zeggs"
    return d / "067_Speech_2_x_1_0.bvh", d / "067_Speech_2_x_1_0.wav"


def ffprobe_streams(path: Path) -> list[dict]:
    """Every stream of `path`, with the video frames counted by decoding them."""
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-count_frames", "-show_entries",
         "stream=codec_type,codec_name,width,height,nb_read_frames,duration",
         "-of", "json", str(path)],
        check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out)["streams"]


def mp4_frames(path: Path, width: int, height: int) -> np.ndarray:
    """The video decoded to grey frames `[frames, height, width]`."""
    raw = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(path), "-f", "rawvideo", "-pix_fmt", "gray", "-"],
        check=True, capture_output=True,
    ).stdout
    return np.frombuffer(raw, np.uint8).reshape(-1, height, width)


def gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB"), dtype=np.int16) for f in ImageSequence.Iterator(im)]


def moved(a: np.ndarray, b: np.ndarray) -> int:
    """Pixels that differ between two frames, above the time label."""
    d = np.abs(a[:-LABEL_ROWS].astype(np.int16) - b[:-LABEL_ROWS].astype(np.int16))
    return int((d.reshape(d.shape[0], d.shape[1], -1).max(axis=2) > 40).sum())


def static_motion(tmp: Path) -> Path:
    """The ZEGGS take's first pose held for 40 frames, as `.npy` + sidecar (from `motion`)."""
    bvh, _ = zeggs()
    take = tmp / "take.npy"
    run_cli("motion", bvh, "-o", take, "--force")
    pos = np.load(take)
    still = tmp / "still.npy"
    np.save(still, np.repeat(pos[:1], 40, axis=0))
    sidecar = json.loads(take.with_suffix(".json").read_text())
    sidecar["frames"] = 40
    still.with_suffix(".json").write_text(json.dumps(sidecar))
    return still


def test_mp4_has_the_frames_size_and_speech(tmp_path: Path) -> None:
    bvh, wav = zeggs()
    out = tmp_path / "take.mp4"
    run_cli("render", bvh, "--audio", wav, "--start", "10", "--duration", "2",
            "--size", f"{VIEW}x{VIEW}", "-o", out)
    streams = ffprobe_streams(out)
    video = [s for s in streams if s["codec_type"] == "video"]
    audio = [s for s in streams if s["codec_type"] == "audio"]
    assert len(video) == 1 and video[0]["codec_name"] == "h264", streams
    assert (video[0]["width"], video[0]["height"]) == (2 * VIEW, VIEW)
    assert int(video[0]["nb_read_frames"]) == 60  # 2 s of the 30 fps take
    assert len(audio) == 1 and audio[0]["codec_name"] == "aac", streams
    assert abs(float(audio[0]["duration"]) - 2.0) < 0.1, audio
    frames = mp4_frames(out, 2 * VIEW, VIEW)
    assert len(frames) == 60
    # The speaker gestures over these 2 s: the skeleton is elsewhere at the end.
    assert moved(frames[0], frames[-1]) > 50
    print(f"{out.name}: 60 frames {2 * VIEW}x{VIEW}, aac {float(audio[0]['duration']):.2f} s")


def test_gif_frames_move_with_the_motion_and_not_without(tmp_path: Path) -> None:
    bvh, _ = zeggs()
    out = tmp_path / "take.gif"
    run_cli("render", bvh, "--start", "20", "--duration", "1.5", "--size", f"{VIEW}x{VIEW}",
            "-o", out)
    frames = gif_frames(out)
    assert len(frames) == 45
    assert frames[0].shape == (VIEW, 2 * VIEW, 3)
    changes = [moved(a, b) for a, b in itertools.pairwise(frames)]
    assert sum(c > 0 for c in changes) > 30, changes
    with Image.open(out) as im:
        im.seek(1)
        assert im.info["duration"] in (30, 40)  # 30 fps in centiseconds: 3 or 4

    still = static_motion(tmp_path)
    out = tmp_path / "still.gif"
    run_cli("render", still, "--size", f"{VIEW}x{VIEW}", "-o", out)
    frames = gif_frames(out)
    assert len(frames) == 40
    assert moved(frames[0], frames[0]) == 0
    assert all(moved(frames[0], f) == 0 for f in frames[1:])
    assert (frames[0] != 255).any(), "the still skeleton is drawn"


def test_png_contact_sheet_size(tmp_path: Path) -> None:
    bvh, _ = zeggs()
    out = tmp_path / "sheet.png"
    run_cli("render", bvh, "--duration", "10", "--sheet-frames", "4", "--size", "200x150",
            "-o", out)
    with Image.open(out) as im:
        assert im.size == (400, 4 * 150)
        rows = np.asarray(im.convert("L")).reshape(4, 150, 400)
    assert all(moved(rows[0], r) > 0 for r in rows[1:]), "frames over time differ"


def test_side_by_side_comparison_shares_one_time_axis(tmp_path: Path) -> None:
    bvh, _ = zeggs()
    npy = tmp_path / "twenty.npy"
    run_cli("motion", bvh, "-o", npy, "--hip-center")  # 20 fps, resampled to the first's 30
    out = tmp_path / "compare.gif"
    proc = run_cli("render", bvh, npy, bvh, "--label", "GT", "--label", "Aud2Pose",
                   "--label", "Aud2Repr2Pose", "--duration", "1", "--size", f"{VIEW}x{VIEW}",
                   "-o", out)
    frames = gif_frames(out)
    assert len(frames) == 30
    assert frames[0].shape == (VIEW, 3 * 2 * VIEW, 3)
    # The first and third panels are the same motion: the same pixels but for the label.
    panel = 2 * VIEW  # the divider lines between panels are left out
    a = frames[10][40:-LABEL_ROWS, 4 : panel - 4]
    c = frames[10][40:-LABEL_ROWS, 2 * panel + 4 : 3 * panel - 4]
    assert (np.abs(a - c).max(axis=2) > 40).sum() == 0
    assert "30 frames at 30 fps" in proc.stderr


def test_missing_ffmpeg_is_explained(tmp_path: Path) -> None:
    bvh, wav = zeggs()
    out = tmp_path / "take.mp4"
    env = {k: v for k, v in os.environ.items() if k != "GESTURE_FFMPEG"}
    env["PATH"] = str(tmp_path / "empty")
    proc = subprocess.run(
        [str(cli_path()), "render", str(bvh), "--audio", str(wav), "-o", str(out)],
        capture_output=True, text=True, env=env, timeout=120, check=False,
    )
    assert proc.returncode == 2, proc.stderr
    assert "apt install ffmpeg" in proc.stderr and ".gif" in proc.stderr, proc.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []
    assert shutil.which("ffmpeg"), "the other MP4 tests need ffmpeg (scripts/test.sh installs it)"


@pytest.mark.parametrize(
    ("case", "code", "message"),
    [
        ("missing", 2, "no such file"),
        ("garbage", 1, "garbage.bvh"),
        ("extension", 2, "must end in .mp4, .gif or .png"),
        ("exists", 2, "--force"),
        ("start", 2, "past the end"),
        ("odd", 2, "even"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path: Path, case: str, code: int, message: str) -> None:
    bvh, _ = zeggs()
    garbage = tmp_path / "garbage.bvh"
    garbage.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    args: list[str | Path] = {
        "missing": [tmp_path / "nope.bvh", "-o", tmp_path / "a.gif"],
        "garbage": [garbage, "-o", tmp_path / "a.gif"],
        "extension": [bvh, "-o", tmp_path / "a.avi"],
        "exists": [bvh, "-o", garbage.with_suffix(".png")],
        "start": [bvh, "--start", "500", "-o", tmp_path / "a.gif"],
        "odd": [bvh, "--size", "161x160", "-o", tmp_path / "a.mp4"],
    }[case]
    if case == "exists":
        garbage.with_suffix(".png").write_bytes(b"keep")
    proc = run_cli("render", *args, check=False)
    assert proc.returncode == code, proc.stderr
    assert message in proc.stderr, proc.stderr
    if case == "exists":
        assert garbage.with_suffix(".png").read_bytes() == b"keep"
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".gesture-partial")]
    assert leftovers == []


def test_generate_preview_writes_an_mp4_next_to_the_output(tmp_path: Path) -> None:
    wav = data_dir() / "speech" / "arctic" / "arctic_a0007.wav"
    out = tmp_path / "a.bvh"
    run_cli("generate", wav, "-o", out, "--preview")
    video = out.with_suffix(".mp4")
    streams = ffprobe_streams(video)
    kinds = sorted(s["codec_type"] for s in streams)
    assert kinds == ["audio", "video"], streams
    v = next(s for s in streams if s["codec_type"] == "video")
    # 79 frames at 20 fps, cut to the 3.9 s of speech by -shortest.
    assert 70 <= int(v["nb_read_frames"]) <= 79, v
    run_cli("generate", wav, "-o", out, "--preview=html", "--force")
    html = out.with_suffix(".html").read_text()
    assert "data:audio/wav;base64," in html and "https://" not in html


def test_generated_npy_carries_a_sidecar_that_render_and_eval_read(tmp_path: Path) -> None:
    """`generate --format npy` writes `X.json` beside `X.npy` (joints, parents, rate, units), so
    `render` draws bones and `eval` knows the joints; an existing sidecar is never overwritten
    without --force."""
    wav = data_dir() / "speech" / "arctic" / "arctic_a0007.wav"
    npy = tmp_path / "a.npy"
    run_cli("generate", wav, "-o", npy, "--format", "npy")
    x = np.load(npy)
    side = json.loads(npy.with_suffix(".json").read_text())
    assert side["shape"] == list(x.shape) and side["frames"] == x.shape[0]
    assert 3 * len(side["joints"]) == x.shape[1]
    assert side["fps"] == 20.0 and side["units"] == "cm"
    parents = side["parents"]
    assert parents[0] is None and sum(p is None for p in parents) == 1
    assert all(p is None or 0 <= p < len(parents) for p in parents)
    proc = run_cli("render", npy, "-o", tmp_path / "a.png")
    assert "dots only" not in proc.stderr, proc.stderr
    # eval reads the pair with the sidecar's joints: a motion against itself has zero error.
    report = tmp_path / "r.json"
    run_cli("eval", "--reference", npy, "--predicted", npy, "--json", report)
    (system,) = json.loads(report.read_text())["systems"]
    assert system["ape"]["mean"] == 0.0 and system["speed"]["mean"] > 1.0
    assert json.loads(report.read_text())["joint_count"] == len(side["joints"])
    (tmp_path / "b.json").write_text("{}")
    proc = run_cli("generate", wav, "-o", tmp_path / "b.npy", "--format", "npy", check=False)
    assert proc.returncode == 1 and "b.json already exists" in proc.stderr, proc.stderr
    assert not (tmp_path / "b.npy").exists()
    assert (tmp_path / "b.json").read_text() == "{}"
