"""`gesture-cli motion` against independent references: a NumPy BVH reader and forward
kinematics written here, SciPy's quaternion `Slerp` and NumPy interpolation for resampling,
`scipy.signal.savgol_filter`, a NumPy moving average and a plain-Python One-Euro filter (Casiez
et al. 2012)."""

from __future__ import annotations

import json
import math
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import scipy.signal
from scipy.spatial.transform import Rotation, Slerp

REPO = Path(__file__).resolve().parents[2]
CLI = os.environ.get("GESTURE_CLI", str(REPO / "target" / "debug" / "gesture-cli"))
DATA = Path(os.environ.get("GESTURE_SHARED", str(REPO.parent / "shared"))) / "data"

ZEGGS = DATA / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
BANDAI = DATA / "bvh" / "bandai" / "dataset-2_wave-both-hands_normal_001.bvh"
MIXAMO = DATA / "bvh" / "misc" / "mixamo_rig.bvh"
CRLF = DATA / "bvh" / "misc" / "mocapbank_crlf.bvh"

# Largest allowed |ours - reference| in cm (our .npy is float32: ~1e-5 cm at 100 cm).
FK_TOL_CM = 1e-3


def data_file(path: Path) -> Path:
    assert path.is_file(), f"{path} is missing: the motion tests need ../shared/data"
    return path


@dataclass
class Node:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)


def read_bvh(path: Path) -> tuple[list[Node], float, np.ndarray]:
    """Minimal BVH reader: nodes (End Sites named <Parent>_End), frame time, motion."""
    text = path.read_text()
    head, motion = text.split("MOTION", 1)
    tokens = head.split()
    nodes: list[Node] = []
    stack: list[int] = []
    i = 0
    while i < len(tokens):
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            nodes.append(Node(tokens[i + 1], stack[-1] if stack else -1, np.zeros(3)))
            i += 2
        elif t == "End":
            parent = stack[-1]
            nodes.append(Node(nodes[parent].name + "_End", parent, np.zeros(3)))
            i += 2
        elif t == "{":
            stack.append(len(nodes) - 1)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            nodes[stack[-1]].offset = np.array(
                [float(v) for v in tokens[i + 1 : i + 4]]
            )
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            nodes[stack[-1]].channels = tokens[i + 2 : i + 2 + n]
            i += 2 + n
        else:
            i += 1
    lines = [ln for ln in motion.splitlines() if ln.strip()]
    frames = int(lines[0].split(":")[1])
    frame_time = float(lines[1].split(":")[1])
    values = np.array([[float(v) for v in ln.split()] for ln in lines[2 : 2 + frames]])
    return nodes, frame_time, values


def rot(axis: str, deg: np.ndarray) -> np.ndarray:
    """[F, 3, 3] rotations about one axis."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    if axis == "X":
        m = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == "Y":
        m = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        m = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.moveaxis(np.array(m), [0, 1], [1, 2])


def local_transforms(
    path: Path,
) -> tuple[list[Node], float, np.ndarray, list[np.ndarray]]:
    """Per node its local translation [F, 3] (offset, or position channels) and the rotation
    [F, 3, 3] of its rotation channels (intrinsic, in channel order)."""
    nodes, frame_time, values = read_bvh(path)
    frames = values.shape[0]
    col = 0
    translations = []
    rotations = []
    for node in nodes:
        local = np.tile(node.offset, (frames, 1))
        r = np.tile(np.eye(3), (frames, 1, 1))
        for ch in node.channels:
            v = values[:, col]
            col += 1
            if ch.endswith("position"):
                local[:, "XYZ".index(ch[0])] = v
            else:
                r = r @ rot(ch[0], v)
        translations.append(local)
        rotations.append(r)
    assert col == values.shape[1]
    return nodes, frame_time, np.stack(translations, axis=1), rotations


def chain(
    nodes: list[Node], translations: np.ndarray, rotations: list[np.ndarray]
) -> np.ndarray:
    """Global positions [F, nodes*3] from local translations [F, nodes, 3] and rotations."""
    glob: list[np.ndarray] = []
    pos: list[np.ndarray] = []
    for i, node in enumerate(nodes):
        local, r = translations[:, i], rotations[i]
        if node.parent < 0:
            glob.append(r)
            pos.append(local)
        else:
            g = glob[node.parent]
            pos.append(pos[node.parent] + np.einsum("fij,fj->fi", g, local))
            glob.append(g @ r)
    return np.concatenate(pos, axis=1)


def numpy_fk(path: Path) -> tuple[list[str], float, np.ndarray]:
    """Global positions [F, nodes*3] of every node (intrinsic rotations in channel order)."""
    nodes, frame_time, translations, rotations = local_transforms(path)
    return (
        [n.name for n in nodes],
        1.0 / frame_time,
        chain(nodes, translations, rotations),
    )


def scipy_slerp_fk(path: Path, fps_out: float) -> tuple[list[str], np.ndarray]:
    """Positions at `fps_out`: each node's local rotation interpolated by SciPy's `Slerp`, its
    translation by `np.interp`, then FK."""
    nodes, frame_time, translations, rotations = local_transforms(path)
    n_in = translations.shape[0]
    t_in = np.arange(n_in) * frame_time
    t_out = np.arange(0, t_in[-1] + 1e-6 / fps_out, 1.0 / fps_out)
    t_out = np.minimum(t_out, t_in[-1])
    moved = np.stack(
        [
            np.stack(
                [np.interp(t_out, t_in, translations[:, i, a]) for a in range(3)],
                axis=1,
            )
            for i in range(len(nodes))
        ],
        axis=1,
    )
    turned = [
        Slerp(t_in, Rotation.from_matrix(r))(t_out).as_matrix() for r in rotations
    ]
    return [n.name for n in nodes], chain(nodes, moved, turned)


def linear_20fps(path: Path) -> tuple[list[str], np.ndarray]:
    """Positions at 20 fps by `np.interp` of the FK positions (`--resample positions`)."""
    names, fps_in, ref = numpy_fk(path)
    t_in = np.arange(ref.shape[0]) / fps_in
    t_out = np.arange(0, t_in[-1] + 1e-9, 1.0 / 20.0)
    return names, np.stack(
        [np.interp(t_out, t_in, ref[:, c]) for c in range(ref.shape[1])], 1
    )


def run_motion(
    tmp: Path, bvh: Path, *flags: str, name: str = "out"
) -> tuple[np.ndarray, dict]:
    out = tmp / f"{name}.npy"
    proc = subprocess.run(
        [CLI, "motion", str(data_file(bvh)), "-o", str(out), *flags],
        check=False,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    arr = np.load(out)
    assert arr.dtype == np.float32
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["shape"] == list(arr.shape)
    return arr.astype(np.float64), meta


@pytest.mark.parametrize("bvh", [ZEGGS, BANDAI, MIXAMO, CRLF], ids=lambda p: p.stem)
def test_fk_matches_numpy(tmp_path: Path, bvh: Path) -> None:
    ours, meta = run_motion(tmp_path, bvh, "--no-resample", "--end-sites")
    names, fps, ref = numpy_fk(bvh)
    assert meta["joints"] == names
    assert abs(meta["fps"] - fps) < 1e-9
    assert ours.shape == ref.shape
    err = np.abs(ours - ref).max()
    print(
        f"{bvh.name}: {ref.shape[0]} frames x {len(names)} nodes, FK max |diff| {err:.2e} cm"
    )
    assert err <= FK_TOL_CM


def test_rotation_resampling_matches_scipy_slerp(tmp_path: Path) -> None:
    ours, meta = run_motion(tmp_path, ZEGGS, "--fps", "20", "--end-sites")
    assert meta["resampling"] == "rotations"
    names, expect = scipy_slerp_fk(ZEGGS, 20.0)
    assert meta["joints"] == names
    assert expect.shape[0] == 1377 == ours.shape[0] == meta["frames"]
    err = np.abs(ours - expect).max()
    print(
        f"ZEGGS 30 -> 20 fps by slerp: max |diff| vs SciPy Slerp + NumPy FK {err:.2e} cm"
    )
    assert err <= FK_TOL_CM
    # Bones keep their rest lengths (linear interpolation of positions would shorten them).
    nodes = read_bvh(ZEGGS)[0]
    p = expect.reshape(expect.shape[0], -1, 3)
    o = ours.reshape(ours.shape[0], -1, 3)
    worst = 0.0
    for i, node in enumerate(nodes):
        rest = float(np.linalg.norm(node.offset))
        if node.parent < 0 or rest < 1e-9:
            continue
        length = np.linalg.norm(o[:, i] - o[:, node.parent], axis=1)
        worst = max(worst, float(np.ptp(length) / rest))
        assert np.allclose(
            np.linalg.norm(p[:, i] - p[:, node.parent], axis=1), rest, rtol=1e-9
        )
    print(f"ZEGGS @20 fps: worst relative bone-length spread {worst:.2e}")
    assert worst <= 1e-4


def test_position_resampling_matches_numpy_interp(tmp_path: Path) -> None:
    ours, meta = run_motion(
        tmp_path, ZEGGS, "--fps", "20", "--end-sites", "--resample", "positions"
    )
    assert meta["resampling"] == "positions"
    _, expect = linear_20fps(ZEGGS)
    assert expect.shape[0] == 1377 == ours.shape[0] == meta["frames"]
    err = np.abs(ours - expect).max()
    print(
        f"ZEGGS 30 -> 20 fps: {expect.shape[0]} frames, max |diff| vs np.interp {err:.2e} cm"
    )
    assert err <= FK_TOL_CM


def test_savgol_matches_scipy(tmp_path: Path) -> None:
    ours, meta = run_motion(tmp_path, BANDAI, "--no-resample", "--smooth", "savgol:9:3")
    assert meta["postprocess"]["smooth"] == {"kind": "savgol", "window": 9, "order": 3}
    names, _, ref = numpy_fk(BANDAI)
    keep = [
        3 * i + a for i, n in enumerate(names) if n in meta["joints"] for a in range(3)
    ]
    expect = scipy.signal.savgol_filter(ref[:, keep], 9, 3, axis=0, mode="interp")
    err = np.abs(ours - expect).max()
    print(f"Savitzky-Golay (9, 3) vs scipy on {BANDAI.name}: max |diff| {err:.2e} cm")
    assert err <= FK_TOL_CM
    # Also at 20 fps and with another shape of window.
    ours, _ = run_motion(tmp_path, ZEGGS, "--smooth", "savgol:15:4", name="z")
    names, zres = scipy_slerp_fk(ZEGGS, 20.0)
    keep = [
        3 * i + a
        for i, n in enumerate(names)
        if not n.endswith("_End")
        for a in range(3)
    ]
    expect = scipy.signal.savgol_filter(zres[:, keep], 15, 4, axis=0, mode="interp")
    err = np.abs(ours - expect).max()
    print(f"Savitzky-Golay (15, 4) vs scipy on ZEGGS @20 fps: max |diff| {err:.2e} cm")
    assert err <= FK_TOL_CM


def centred_moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Mean over [i-h, i+h] with h = min(window//2, i, n-1-i) (window shrinks symmetrically)."""
    n = x.shape[0]
    out = np.empty_like(x)
    for i in range(n):
        h = min(window // 2, i, n - 1 - i)
        out[i] = x[i - h : i + h + 1].mean(axis=0)
    return out


def test_moving_average_matches_numpy(tmp_path: Path) -> None:
    ours, meta = run_motion(
        tmp_path, CRLF, "--no-resample", "--smooth", "ma5", "--end-sites"
    )
    assert meta["postprocess"]["smooth"] == {"kind": "moving_average", "window": 5}
    _, _, ref = numpy_fk(CRLF)
    expect = centred_moving_average(ref, 5)
    err = np.abs(ours - expect).max()
    print(f"moving average 5 vs NumPy on {CRLF.name}: max |diff| {err:.2e} cm")
    assert err <= FK_TOL_CM
    assert np.abs(expect[0] - ref[0]).max() == 0.0  # the end frames stay as they are


def one_euro(
    x: np.ndarray, freq: float, min_cutoff: float, beta: float, d_cutoff: float
):
    """Casiez et al. 2012, one filter state per column."""

    def alpha(cutoff: float) -> float:
        tau = 1.0 / (2.0 * math.pi * cutoff)
        return 1.0 / (1.0 + tau * freq)

    out = np.empty_like(x)
    for c in range(x.shape[1]):
        x_hat, dx_hat = x[0, c], 0.0
        out[0, c] = x_hat
        for t in range(1, x.shape[0]):
            dx = (x[t, c] - x_hat) * freq
            dx_hat = alpha(d_cutoff) * dx + (1 - alpha(d_cutoff)) * dx_hat
            a = alpha(min_cutoff + beta * abs(dx_hat))
            x_hat = a * x[t, c] + (1 - a) * x_hat
            out[t, c] = x_hat
    return out


def test_one_euro_matches_python(tmp_path: Path) -> None:
    ours, meta = run_motion(
        tmp_path, BANDAI, "--smooth", "euro", "--hip-center", "--hip-joint", "Hips"
    )
    assert meta["hip_joint"] == "Hips"
    smooth = meta["postprocess"]["smooth"]
    assert smooth["kind"] == "one_euro" and smooth["freq"] == 20.0
    names, res = scipy_slerp_fk(BANDAI, 20.0)
    assert res.shape[0] == ours.shape[0]
    hips = 3 * names.index("Hips")
    res -= np.tile(res[:, hips : hips + 3], len(names))
    keep = [
        3 * i + a
        for i, n in enumerate(names)
        if not n.endswith("_End")
        for a in range(3)
    ]
    expect = one_euro(res[:, keep], 20.0, 0.1, 0.08, 1.0)
    err = np.abs(ours - expect).max()
    print(
        f"One-Euro (20, 0.1, 0.08, 1.0) vs Python on {BANDAI.name}: max |diff| {err:.2e} cm"
    )
    assert err <= FK_TOL_CM


def test_velocities_subset_and_sidecar(tmp_path: Path) -> None:
    joints = ["LeftHand", "Hips", "LeftForeArm", "Spine"]
    ours, meta = run_motion(
        tmp_path,
        ZEGGS,
        *("--joints", ",".join(joints), "--velocities", "--hip-center"),
        *("--resample", "positions"),
    )
    names, res = linear_20fps(ZEGGS)
    res -= np.tile(res[:, :3], len(names))
    cols = [3 * names.index(n) + a for n in joints for a in range(3)]
    pos = res[:, cols]
    vel = np.vstack([np.zeros((1, pos.shape[1])), np.diff(pos, axis=0)])
    assert ours.shape == (1377, 24)
    assert np.abs(ours - np.hstack([pos, vel])).max() <= FK_TOL_CM
    assert meta["joints"] == joints
    # Parents index into the joints list (nearest kept ancestor); Hips is the root.
    assert meta["parents"] == [2, None, 3, 1]
    blocks = meta["layout"]["blocks"]
    assert blocks == [
        {"quantity": "position", "start": 0, "columns": 12},
        {"quantity": "velocity", "start": 12, "columns": 12},
    ]
    assert (
        meta["units"] == "cm"
        and meta["fps"] == 20.0
        and meta["source_fps"] == pytest.approx(30)
    )


def test_exit_codes_and_no_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "x.npy"
    args = [CLI, "motion", str(data_file(CRLF)), "-o", str(out)]
    assert subprocess.run(args, check=False, capture_output=True).returncode == 0
    again = subprocess.run(args, check=False, capture_output=True, text=True)
    assert again.returncode == 2 and "--force" in again.stderr
    assert (
        subprocess.run([*args, "--force"], check=False, capture_output=True).returncode
        == 0
    )
    bad_joint = subprocess.run(
        [*args, "--force", "--joints", "Nope"],
        check=False,
        capture_output=True,
        text=True,
    )
    assert bad_joint.returncode == 2 and "Nope" in bad_joint.stderr
    broken = tmp_path / "broken.bvh"
    lines = CRLF.read_text().splitlines()
    lines[-3] = lines[-3] + " 1.0"
    broken.write_text("\n".join(lines) + "\n")
    failed = subprocess.run(
        [CLI, "motion", str(broken), "-o", str(tmp_path / "y.npy")],
        check=False,
        capture_output=True,
        text=True,
    )
    assert failed.returncode == 1
    assert f"broken.bvh:{len(lines) - 2}:" in failed.stderr, failed.stderr
    assert not (tmp_path / "y.npy").exists()
    leftovers = [
        p.name for p in tmp_path.iterdir() if p.name.startswith(".gesture-tmp")
    ]
    assert leftovers == []
    # The table is only ever .npy: another name is refused before any work, not written as npy.
    misnamed = subprocess.run(
        [CLI, "motion", str(data_file(CRLF)), "-o", str(tmp_path / "z.bvh")],
        check=False,
        capture_output=True,
        text=True,
    )
    assert misnamed.returncode == 2 and "z.bvh: a capture's table is written as .npy" in (
        misnamed.stderr
    ), misnamed.stderr
    assert not (tmp_path / "z.bvh").exists() and not (tmp_path / "z.json").exists()
