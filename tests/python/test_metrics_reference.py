"""`gesture-cli eval` against plain NumPy / SciPy computations of every figure.

Real motion: the ZEGGS take's BVH is turned into global joint positions by a small NumPy forward
kinematics written here, resampled to 20 fps by linear interpolation and cut into sequences.
Two predicted systems are derived from it (a delayed, noisy copy and a smoothed copy), written as
.npy with JSON sidecars, and every figure in the CLI's --json report is recomputed here.
"""

from __future__ import annotations

import json
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from PIL import Image

REPO = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("GESTURE_SHARED", REPO.parent / "shared"))
CLI = os.environ.get("GESTURE_CLI", str(REPO / "target" / "debug" / "gesture-cli"))
BVH = SHARED / "data" / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
FPS = 20.0
PIECES = 4
REL = 1e-9  # float64 throughout: the CLI and NumPy differ only by summation order


# ---------------------------------------------------------------------------------------------
# NumPy forward kinematics of a BVH file (test-only reference, independent of the Rust code)


def _rot(axis: str, deg: np.ndarray) -> np.ndarray:
    """Rotation matrices [frames, 3, 3] about one axis by `deg` degrees."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros((len(a), 3, 3))
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    k = 3 - i - j
    m[:, k, k] = 1.0
    m[:, i, i] = c
    m[:, j, j] = c
    m[:, i, j] = -s
    m[:, j, i] = s
    return m


def bvh_positions(path: Path) -> tuple[list[str], np.ndarray, float]:
    """Joint names, global positions [frames, joints, 3] (cm) and frame time of a BVH file."""
    tokens = path.read_text().split()
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    stack: list[int] = []
    i = tokens.index("HIERARCHY") + 1
    end_site = False
    while tokens[i] != "MOTION":
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            names.append(tokens[i + 1])
            parents.append(stack[-1] if stack else -1)
            i += 2
        elif t == "End":
            end_site = True
            i += 2
        elif t == "{":
            stack.append(-2 if end_site else len(names) - 1)
            i += 1
        elif t == "}":
            stack.pop()
            end_site = False
            i += 1
        elif t == "OFFSET":
            if not end_site:
                offsets.append([float(v) for v in tokens[i + 1 : i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            channels.append(tokens[i + 2 : i + 2 + n])
            i += 2 + n
        else:
            i += 1
    frames = int(tokens[i + 2])
    frame_time = float(tokens[i + 5])
    data = np.array(tokens[i + 6 :], dtype=np.float64).reshape(frames, -1)
    pos = np.zeros((frames, len(names), 3))
    glob = np.zeros((frames, len(names), 3, 3))
    col = 0
    for j, chans in enumerate(channels):
        local_pos = np.tile(np.array(offsets[j]), (frames, 1))
        rot = np.tile(np.eye(3), (frames, 1, 1))
        for c in chans:
            if c.endswith("position"):
                local_pos[:, "XYZ".index(c[0])] = data[:, col]
            else:
                rot = rot @ _rot(c[0], data[:, col])
            col += 1
        p = parents[j]
        if p < 0:
            pos[:, j] = local_pos
            glob[:, j] = rot
        else:
            pos[:, j] = pos[:, p] + np.einsum("fab,fb->fa", glob[:, p], local_pos)
            glob[:, j] = glob[:, p] @ rot
    return names, pos, frame_time


def resample(pos: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Linear interpolation of [frames, joints, 3] to a uniform `fps_out` grid."""
    t_in = np.arange(len(pos)) / fps_in
    t_out = np.arange(0.0, t_in[-1] + 1e-9, 1.0 / fps_out)
    flat = pos.reshape(len(pos), -1)
    out = np.stack(
        [np.interp(t_out, t_in, flat[:, c]) for c in range(flat.shape[1])], axis=1
    )
    return out.reshape(len(t_out), *pos.shape[1:])


# ---------------------------------------------------------------------------------------------
# Plain NumPy / SciPy versions of every metric


def diff_norms(pos: np.ndarray, order: int) -> np.ndarray:
    """Norms [frames - order, joints] of the order-th difference of [frames, joints, 3]."""
    return np.linalg.norm(np.diff(pos, n=order, axis=0), axis=2)


def hellinger(h1: np.ndarray, h2: np.ndarray) -> float:
    p, q = h1 / h1.sum(), h2 / h2.sum()
    return float(np.sqrt(max(0.0, 1.0 - np.sum(np.sqrt(p * q)))))


def first_cca(x: np.ndarray, y: np.ndarray, k: int) -> float:
    """First canonical correlation after reducing each side to k principal components, via the
    generalised symmetric eigenproblem Cxy Cyy^-1 Cyx a = rho^2 Cxx a."""

    def pcs(a: np.ndarray) -> np.ndarray:
        a = a - a.mean(axis=0)
        _, s, vt = np.linalg.svd(a, full_matrices=False)
        keep = min(k, int(np.sum(s**2 > 1e-10 * s[0] ** 2)))
        return a @ vt[:keep].T

    sx, sy = pcs(x), pcs(y)
    cxx, cyy, cxy = sx.T @ sx, sy.T @ sy, sx.T @ sy
    m = cxy @ np.linalg.solve(cyy, cxy.T)
    rho2 = scipy.linalg.eigh(m, cxx, eigvals_only=True)
    return float(np.sqrt(min(1.0, rho2.max())))


# ---------------------------------------------------------------------------------------------
# Fixture: reference and two systems on disk


def write_set(
    root: Path, seqs: dict[str, np.ndarray], names: list[str], dtype: type
) -> None:
    root.mkdir(parents=True, exist_ok=True)
    for key, pos in seqs.items():
        np.save(root / f"{key}.npy", pos.reshape(len(pos), -1).astype(dtype))
        sidecar = {"joints": [{"name": n} for n in names], "fps": FPS, "units": "cm"}
        (root / f"{key}.json").write_text(json.dumps(sidecar))


@pytest.fixture(scope="module")
def motion() -> tuple[list[str], np.ndarray]:
    if not BVH.is_file():
        pytest.fail(f"missing test data {BVH}: the tests need ../shared/data")
    names, pos, frame_time = bvh_positions(BVH)
    assert len(names) == 75
    return names, resample(pos, 1.0 / frame_time, FPS)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory, motion) -> dict:
    names, pos = motion
    tmp = tmp_path_factory.mktemp("eval")
    rng = np.random.default_rng(7)
    n = len(pos) // PIECES
    ref = {f"seq{i}": pos[i * n : (i + 1) * n] for i in range(PIECES)}
    # "delayed": 3 frames late plus 0.5 cm noise, 5 frames longer (tests cutting); seq1 shorter.
    delayed = {}
    for i, key in enumerate(ref):
        start = max(0, i * n - 3)
        stop = min(len(pos), (i + 1) * n + 2 if key != "seq1" else (i + 1) * n - 20)
        p = pos[start:stop]
        delayed[key] = p + rng.normal(0.0, 0.5, p.shape)
    # "smoothed": 9-frame moving average per coordinate (slower than the reference).
    kernel = np.ones(9) / 9.0
    smoothed = {}
    for key, p in ref.items():
        flat = p.reshape(len(p), -1)
        sm = np.stack(
            [
                np.convolve(np.pad(flat[:, c], 4, mode="edge"), kernel, "valid")
                for c in range(flat.shape[1])
            ],
            axis=1,
        )
        smoothed[key] = sm.reshape(p.shape)
    write_set(tmp / "reference", ref, names, np.float64)
    write_set(tmp / "delayed", delayed, names, np.float64)
    write_set(tmp / "smoothed", smoothed, names, np.float32)
    # read back what the CLI will read (float32 rounding included)
    loaded = {
        s: {
            k: np.load(tmp / s / f"{k}.npy").astype(np.float64).reshape(-1, 75, 3)
            for k in ref
        }
        for s in ("reference", "delayed", "smoothed")
    }
    return {"tmp": tmp, "names": names, "sets": loaded, "keys": list(ref)}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [CLI, "eval", *args], check=False, capture_output=True, text=True, timeout=300
    )


def cut_sets(
    data: dict, only: tuple[str, ...] = ("reference", "delayed", "smoothed")
) -> dict[str, dict[str, np.ndarray]]:
    """Every set cut, per name, to the common length of the sets compared in one run."""
    sets = {s: data["sets"][s] for s in only}
    out: dict[str, dict[str, np.ndarray]] = {s: {} for s in sets}
    for k in data["keys"]:
        t = min(len(sets[s][k]) for s in sets)
        for s in sets:
            out[s][k] = sets[s][k][:t]
    return out


def close(a: float, b: float, rel: float = REL, what: str = "") -> None:
    assert abs(a - b) <= rel * max(1.0, abs(b)), f"{what}: {a} vs {b}"


# ---------------------------------------------------------------------------------------------
# Tests


@pytest.fixture(scope="module")
def report(dataset) -> dict:
    tmp = dataset["tmp"]
    out = tmp / "report.json"
    res = run_cli(
        "--reference",
        str(tmp / "reference"),
        "--predicted",
        str(tmp / "delayed"),
        "--predicted",
        str(tmp / "smoothed"),
        "--json",
        str(out),
        "--plot",
        str(tmp / "hist.png"),
    )
    assert res.returncode == 0, res.stderr
    print(res.stdout)
    return json.loads(out.read_text())


def test_ground_truth_speed_matches_spec_scale(motion) -> None:
    _, pos = motion
    speed = diff_norms(pos, 1).mean() * FPS
    print(f"ZEGGS take at 20 fps: mean joint speed {speed:.2f} cm/s over 75 joints")
    assert 40.0 < speed < 56.0  # SPEC §6: ~48 cm/s


def test_cutting_and_pairing(report, dataset) -> None:
    cut = cut_sets(dataset)
    assert [s["name"] for s in report["sequences"]] == dataset["keys"]
    for s in report["sequences"]:
        assert s["frames"] == len(cut["reference"][s["name"]])
    assert [s["name"] for s in report["systems"]] == ["delayed", "smoothed"]


def test_position_errors_and_kinematics(report, dataset) -> None:
    cut = cut_sets(dataset)
    ref = cut["reference"]
    for sys in [report["reference"], *report["systems"]]:
        name = "reference" if sys["name"] == "ground truth" else sys["name"]
        per = {p["name"]: p for p in sys["per_sequence"]}
        figs: dict[str, list[float]] = {
            "speed": [],
            "acceleration": [],
            "jerk": [],
            "ape": [],
        }
        for k, pos in cut[name].items():
            for key, order in (("speed", 1), ("acceleration", 2), ("jerk", 3)):
                v = diff_norms(pos, order).mean() * FPS**order
                close(per[k][key], v, what=f"{name} {k} {key}")
                figs[key].append(v)
            if name != "reference":
                d = pos - ref[k]
                ape = np.linalg.norm(d, axis=2).mean()
                close(per[k]["ape"], ape, what=f"{name} {k} ape")
                mae = np.abs(d).mean(axis=(0, 1))
                for c in range(3):
                    close(per[k]["mae_xyz"][c], mae[c], what=f"{name} {k} mae")
                figs["ape"].append(ape)
        units = {
            "speed": "cm/s",
            "acceleration": "cm/s^2",
            "jerk": "cm/s^3",
            "ape": "cm",
        }
        for key, values in figs.items():
            if not values:
                assert sys[key] is None
                continue
            close(sys[key]["mean"], float(np.mean(values)), what=f"{name} {key} mean")
            close(
                sys[key]["std"],
                float(np.std(values)),
                rel=1e-7,
                what=f"{name} {key} std",
            )
            assert sys[key]["unit"] == units[key] == report["units"][key]
            print(
                f"{sys['name']:>12} {key:>12}: {np.mean(values):9.3f} ± {np.std(values):.3f}"
                f" {units[key]}"
            )


def _set_indices(names: list[str]) -> dict[str, list[int]]:
    return {
        "all": list(range(len(names))),
        "elbows": [names.index("LeftForeArm"), names.index("RightForeArm")],
        "wrists": [names.index("LeftHand"), names.index("RightHand")],
    }


def check_histograms(report: dict, dataset: dict, scale: float, edges_for) -> None:
    cut = cut_sets(dataset)
    sets = _set_indices(dataset["names"])
    by_set = {h["set"]: h for h in report["histogram_sets"]}
    for label, idx in sets.items():
        ref_speeds = {
            k: diff_norms(p, 1)[:, idx].ravel() * scale
            for k, p in cut["reference"].items()
        }
        edges = edges_for(np.concatenate(list(ref_speeds.values())))
        info = by_set[label]
        assert info["available"]
        np.testing.assert_allclose(info["edges"], edges, rtol=1e-12, atol=1e-15)
        lo, hi = edges[0], edges[-1]

        def hist(
            v: np.ndarray, lo: float = lo, hi: float = hi, n: int = len(edges) - 1
        ) -> np.ndarray:
            return np.histogram(v, bins=n, range=(lo, hi))[0].astype(float)

        ref_h = {k: hist(v) for k, v in ref_speeds.items()}
        ref_pooled = sum(ref_h.values())
        for sys in report["systems"]:
            entry = next(h for h in sys["hellinger"] if h["set"] == label)
            per = {p["name"]: p for p in sys["per_sequence"]}
            dists, pooled, total, inside = [], 0.0, 0, 0
            for k, p in cut[sys["name"]].items():
                v = diff_norms(p, 1)[:, idx].ravel() * scale
                h = hist(v)
                d = hellinger(ref_h[k], h)
                close(per[k]["hellinger"][label], d, rel=1e-9, what=f"{label} {k}")
                close(
                    per[k]["outside_fraction"][label],
                    1.0 - h.sum() / v.size,
                    what="outside",
                )
                dists.append(d)
                pooled = pooled + h
                total += v.size
                inside += int(h.sum())
            close(
                entry["per_sequence"]["mean"],
                float(np.mean(dists)),
                what=f"{label} mean",
            )
            close(
                entry["per_sequence"]["std"], float(np.std(dists)), rel=1e-7, what="std"
            )
            close(
                entry["pooled"], hellinger(ref_pooled, pooled), what=f"{label} pooled"
            )
            close(
                entry["outside_fraction"], 1.0 - inside / total, what=f"{label} outside"
            )
            np.testing.assert_allclose(
                entry["histogram"], pooled / pooled.sum(), atol=1e-12
            )
            print(
                f"{sys['name']:>10} Hellinger {label:>6}: {np.mean(dists):.3f} ± "
                f"{np.std(dists):.3f} (pooled {hellinger(ref_pooled, pooled):.3f}), "
                f"{100 * (1 - inside / total):.2f}% outside {lo:.2f}..{hi:.2f}"
            )


def test_auto_histograms_and_hellinger(report, dataset) -> None:
    assert report["bins_mode"].startswith("auto")

    def auto_edges(ref_speeds: np.ndarray) -> np.ndarray:
        return np.linspace(0.0, np.percentile(ref_speeds, 99.5), 41)

    check_histograms(report, dataset, FPS, auto_edges)
    ref_all = next(h for h in report["reference"]["hellinger"] if h["set"] == "all")
    # 99.5th percentile of the reference: 0.5% of its own values lie above (up to ties)
    assert 0.004 < ref_all["outside_fraction"] < 0.006


def test_canonical_correlation(report, dataset) -> None:
    cut = cut_sets(dataset)
    k = report["cca_components"]
    assert k == 10
    for sys in report["systems"]:
        per = {p["name"]: p for p in sys["per_sequence"]}
        values = []
        for key, p in cut[sys["name"]].items():
            r = cut["reference"][key]
            rho = first_cca(p.reshape(len(p), -1), r.reshape(len(r), -1), k)
            close(per[key]["cca"], rho, rel=1e-6, what=f"{sys['name']} {key} cca")
            values.append(rho)
        close(sys["cca"]["mean"], float(np.mean(values)), rel=1e-6, what="cca mean")
        print(
            f"{sys['name']:>10} CCA ({k} PCs): {np.mean(values):.4f} ± {np.std(values):.4f}"
        )


def test_per_frame_units_and_paper_bins(dataset) -> None:
    tmp = dataset["tmp"]
    out = tmp / "per_frame.json"
    res = run_cli(
        "--reference",
        str(tmp / "reference"),
        "--predicted",
        str(tmp / "delayed"),
        "--predicted",
        str(tmp / "smoothed"),
        "--units",
        "per-frame",
        "--bins",
        "paper",
        "--json",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    rep = json.loads(out.read_text())
    cut = cut_sets(dataset)
    units = {"speed": "cm/frame", "acceleration": "cm/frame^2", "jerk": "cm/frame^3"}
    for key, order in (("speed", 1), ("acceleration", 2), ("jerk", 3)):
        vals = [diff_norms(p, order).mean() for p in cut["reference"].values()]
        close(rep["reference"][key]["mean"], float(np.mean(vals)), what=key)
        assert rep["reference"][key]["unit"] == units[key] == rep["units"][key]
    # the original's bins: 0..1 cm/frame, step 0.05
    check_histograms(rep, dataset, 1.0, lambda _: np.linspace(0.0, 1.0, 21))
    outside = next(h for h in rep["reference"]["hellinger"] if h["set"] == "all")
    print(
        f"paper bins: {100 * outside['outside_fraction']:.1f}% of the reference's speeds "
        "fall outside 0-20 cm/s"
    )


def test_svg_plot_and_file_list_input(dataset) -> None:
    tmp = dataset["tmp"]
    files = [str(tmp / "delayed" / f"{k}.npy") for k in dataset["keys"]]
    svg = tmp / "hist.svg"
    res = run_cli(
        "--reference",
        str(tmp / "reference"),
        "--predicted",
        *files,
        "--name",
        "from-files",
        "--plot",
        str(svg),
    )
    assert res.returncode == 0, res.stderr
    assert "from-files" in res.stdout
    root = ET.parse(svg).getroot()
    texts = [t.text or "" for t in root.iter() if t.tag.endswith("text")]
    joined = " ".join(texts)
    assert "relative frequency" in joined and "speed (cm/s)" in joined, joined[:300]
    assert "from-files" in joined and "ground truth" in joined


def test_png_plot_decodes(report, dataset) -> None:
    img = Image.open(dataset["tmp"] / "hist.png")
    img.load()
    assert img.size == (3 * 520, 420)
    px = np.asarray(img.convert("L"))
    dark = float((px < 100).mean())
    print(f"PNG {img.size}, {100 * dark:.2f}% dark pixels")
    assert 0.001 < dark < 0.5


def test_unmatched_name_is_a_usage_error(dataset) -> None:
    tmp = dataset["tmp"]
    extra = tmp / "extra"
    write_set(
        extra,
        {k: dataset["sets"]["delayed"][k] for k in dataset["keys"]},
        dataset["names"],
        np.float64,
    )
    write_set(
        extra,
        {"stray_take": dataset["sets"]["delayed"]["seq0"]},
        dataset["names"],
        np.float64,
    )
    res = run_cli("--reference", str(tmp / "reference"), "--predicted", str(extra))
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "stray_take" in res.stderr


def test_bad_input_names_the_file(dataset, tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    for k in dataset["keys"]:
        np.save(bad / f"{k}.npy", np.zeros((50, 76)))
    res = run_cli(
        "--reference", str(dataset["tmp"] / "reference"), "--predicted", str(bad)
    )
    assert res.returncode == 1
    assert "seq0.npy" in res.stderr and "joints x 3" in res.stderr, res.stderr


def test_named_joint_set_and_fixed_bins(dataset) -> None:
    tmp = dataset["tmp"]
    out = tmp / "wrists.json"
    res = run_cli(
        "--reference",
        str(tmp / "reference"),
        "--predicted",
        str(tmp / "smoothed"),
        "--joints",
        "LeftHand,RightHand,Head",
        "--bins",
        "0:150:30",
        "--json",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    rep = json.loads(out.read_text())
    names = dataset["names"]
    idx = [names.index(n) for n in ("LeftHand", "RightHand", "Head")]
    assert rep["joints"] == "LeftHand,RightHand,Head" and rep["joint_count"] == 3
    cut = cut_sets(dataset, ("reference", "smoothed"))
    apes = [
        np.linalg.norm(
            cut["smoothed"][k][:, idx] - cut["reference"][k][:, idx], axis=2
        ).mean()
        for k in dataset["keys"]
    ]
    close(
        rep["systems"][0]["ape"]["mean"], float(np.mean(apes)), what="ape over the set"
    )
    jerks = [diff_norms(p[:, idx], 3).mean() * FPS**3 for p in cut["smoothed"].values()]
    close(
        rep["systems"][0]["jerk"]["mean"],
        float(np.mean(jerks)),
        what="jerk over the set",
    )
    # the named set is histogrammed too, with the fixed bins
    labels = [h["set"] for h in rep["histogram_sets"]]
    assert labels == ["all", "elbows", "wrists", "LeftHand,RightHand,Head"]
    np.testing.assert_allclose(
        rep["histogram_sets"][3]["edges"], np.linspace(0, 150, 31)
    )


def test_unknown_joint_is_a_usage_error(dataset) -> None:
    tmp = dataset["tmp"]
    res = run_cli(
        "--reference",
        str(tmp / "reference"),
        "--predicted",
        str(tmp / "delayed"),
        "--joints",
        "LeftHand,Tail",
    )
    assert res.returncode == 2
    assert "Tail" in res.stderr and "seq0.npy" in res.stderr, res.stderr


def test_bvh_input_equals_its_positions(tmp_path: Path) -> None:
    """A .bvh reference evaluates like the positions `gesture-cli motion` writes of it (resampled
    to 20 fps in its rotations, end sites out)."""
    pred = tmp_path / "pred"
    pred.mkdir()
    made = subprocess.run(
        [CLI, "motion", str(BVH), "-o", str(pred / f"{BVH.stem}.npy")],
        check=False,
        capture_output=True,
        text=True,
    )
    assert made.returncode == 0, made.stderr
    out = tmp_path / "r.json"
    res = run_cli("--reference", str(BVH), "--predicted", str(pred), "--json", str(out))
    assert res.returncode == 0, res.stderr
    rep = json.loads(out.read_text())
    print(f"BVH vs its own positions: APE {rep['systems'][0]['ape']['mean']:.2e} cm")
    assert rep["systems"][0]["ape"]["mean"] < 1e-3
    assert (
        abs(rep["reference"]["speed"]["mean"] - rep["systems"][0]["speed"]["mean"])
        < 1e-3
    )


def test_malformed_bvh_and_sidecar_are_input_errors(dataset, tmp_path: Path) -> None:
    tmp = dataset["tmp"]
    broken = tmp_path / "broken.bvh"
    broken.write_text(BVH.read_text()[:5000])
    res = run_cli("--reference", str(broken), "--predicted", str(broken))
    assert res.returncode == 1
    assert "broken.bvh" in res.stderr, res.stderr
    bad = tmp_path / "sidecar"
    write_set(
        bad,
        {k: dataset["sets"]["delayed"][k] for k in dataset["keys"]},
        dataset["names"],
        np.float64,
    )
    (bad / "seq2.json").write_text('{\n  "joints": [\n    {"name": "Hips"},\n  ]\n}\n')
    res = run_cli("--reference", str(tmp / "reference"), "--predicted", str(bad))
    assert res.returncode == 1
    assert "seq2.json line 4" in res.stderr, res.stderr
