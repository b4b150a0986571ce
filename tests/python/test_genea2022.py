"""`gesture-cli eval --preset genea2022` against a NumPy transcription of the GENEA 2022 scripts.

The formulas below follow `genea-workshop/genea_numerical_evaluations` (calk_jerk_or_acceleration,
calc_histogram, hellinger_distance, calc_cca with scikit-learn's CCA) and are written here from
those scripts, without scikit-learn. The data is the ZEGGS take at its own 30 fps, turned into
joint positions by `gesture-cli motion` and cut into three sequences; two systems are made from
it (a copy six frames late, and a smoothed copy), with lengths that differ from the reference's
so that the scripts' (lack of) cutting shows.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("GESTURE_SHARED", REPO.parent / "shared"))
CLI = os.environ.get("GESTURE_CLI", str(REPO / "target" / "debug" / "gesture-cli"))
BVH = SHARED / "data" / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
REL = 1e-6
PIECE = 680
KEYS = ("seq0", "seq1", "seq2")
EPS = np.finfo(np.float64).eps


# ---------------------------------------------------------------------------------------------
# The scripts' formulas, on flattened [frames, joints * 3] arrays


def average_derivative(flat: np.ndarray, order: int) -> float:
    """calk_jerk_or_acceleration.py: per-joint mean norm of the order-th difference x 30^order,
    averaged over joints."""
    d = np.diff(flat, n=order, axis=0)
    norms = np.linalg.norm(d.reshape(len(d), -1, 3), axis=2)
    return float(np.mean(np.mean(norms, axis=0) * 30.0**order))


def velocities(flat: np.ndarray, drop: int = 8) -> np.ndarray:
    """calc_histogram.py: `[:, 8:]`, consecutive triplets, first-difference norms x 30."""
    x = flat[:, drop:]
    k = x.shape[1] // 3
    v = np.diff(x[:, : 3 * k], axis=0)
    return np.linalg.norm(v.reshape(len(v), k, 3), axis=2) * 30.0


BINS = np.arange(0, 49 + 0.05, 0.05)


def histogram(seqs: list[np.ndarray], drop: int = 8) -> np.ndarray:
    """Velocities of all sequences concatenated, one np.histogram per triplet, summed."""
    v = np.concatenate([velocities(s, drop) for s in seqs])
    return np.sum(
        [np.histogram(v[:, j], bins=BINS)[0] for j in range(v.shape[1])], axis=0
    )


def hellinger(h1: np.ndarray, h2: np.ndarray) -> float:
    p, q = h1 / np.sum(h1), h2 / np.sum(h2)
    return float(np.sqrt(1.0 - np.sum(np.sqrt(p * q))))


def _pinv_cut(a: np.ndarray) -> np.ndarray:
    """Pseudo-inverse keeping singular values above max * 1e6 * eps."""
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    r = int(np.sum(s > s.max() * 1e6 * EPS))
    return (vt[:r].T / s[:r]) @ u[:, :r].T


def _standardise(a: np.ndarray) -> np.ndarray:
    a = a[:, np.std(a, axis=0) > 1e-8]
    a = a - a.mean(axis=0)
    return a / a.std(axis=0, ddof=1)


def cca_score(a: np.ndarray, b: np.ndarray) -> float:
    """cca.calculate_CCA_score: CCA(n_components=1, max_iter=1500) refitted on (a, b) by mode-B
    NIPALS, then the Pearson correlation of the two scores."""
    x, y = _standardise(a), _standardise(b)
    xp, yp = _pinv_cut(x), _pinv_cut(y)
    y_score = next(c for c in y.T if np.any(np.abs(c) > EPS))
    old = None
    for _ in range(1500):
        xw = xp @ y_score
        xw = xw / (np.sqrt(xw @ xw) + EPS)
        yw = yp @ (x @ xw)
        yw = yw / (np.sqrt(yw @ yw) + EPS)
        y_score = (y @ yw) / (yw @ yw + EPS)
        if old is not None and (xw - old) @ (xw - old) < 1e-6:
            break
        old = xw
    u, v = x @ xw, y @ yw
    u, v = u - u.mean(), v - v.mean()
    return float((u / np.linalg.norm(u)) @ (v / np.linalg.norm(v)))


def closed_form_cca(a: np.ndarray, b: np.ndarray) -> float:
    """The first canonical correlation NIPALS converges to (for the test's own check only)."""

    def basis(m: np.ndarray) -> np.ndarray:
        u, s, _ = np.linalg.svd(_standardise(m), full_matrices=False)
        return u[:, s > s.max() * 1e6 * EPS]

    return float(np.linalg.svd(basis(a).T @ basis(b), compute_uv=False).max())


def cca_figures(gt: dict, pred: dict) -> tuple[list[float], float]:
    """calc_cca.py: each pair shortened to its common length, scored on its own; and all the
    shortened pairs concatenated (predicted first) for the global value."""
    per, all_p, all_g = [], [], []
    for k in KEYS:
        t = min(len(gt[k]), len(pred[k]))
        per.append(cca_score(gt[k][:t], pred[k][:t]))
        all_p.append(pred[k][:t])
        all_g.append(gt[k][:t])
    return per, cca_score(np.concatenate(all_p), np.concatenate(all_g))


# ---------------------------------------------------------------------------------------------
# Data


def close(a: float, b: float, what: str, rel: float = REL) -> None:
    assert abs(a - b) <= rel * abs(b), f"{what}: CLI {a!r} vs NumPy {b!r}"


def write_set(root: Path, seqs: dict, sidecar: dict, dtype: type) -> dict:
    """Writes .npy + sidecar per sequence; returns what the CLI will read back (as float64)."""
    root.mkdir(parents=True)
    for k, flat in seqs.items():
        np.save(root / f"{k}.npy", flat.astype(dtype))
        (root / f"{k}.json").write_text(json.dumps(sidecar))
    return {k: np.load(root / f"{k}.npy").astype(np.float64) for k in seqs}


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> dict:
    if not BVH.is_file():
        pytest.fail(f"missing test data {BVH}: the tests need ../shared/data")
    tmp = tmp_path_factory.mktemp("genea")
    take = tmp / "take.npy"
    subprocess.run(
        [CLI, "motion", str(BVH), "-o", str(take), "--no-resample"],
        check=True,
        capture_output=True,
    )
    sidecar = json.loads(take.with_suffix(".json").read_text())
    flat = np.load(take).astype(np.float64)
    assert flat.shape == (2065, 225), flat.shape
    sidecar["fps"] = 30
    ref = {k: flat[i * PIECE : (i + 1) * PIECE] for i, k in enumerate(KEYS)}
    late = np.concatenate([np.repeat(flat[:1], 6, axis=0), flat[:-6]])
    # six frames late; seq1 five frames longer than the reference's
    delayed = {
        k: late[i * PIECE : (i + 1) * PIECE + (5 if k == "seq1" else 0)]
        for i, k in enumerate(KEYS)
    }
    kernel = np.ones(9) / 9.0
    padded = np.pad(flat, ((4, 4), (0, 0)), mode="edge")
    smooth = np.stack(
        [np.convolve(padded[:, c], kernel, "valid") for c in range(flat.shape[1])],
        axis=1,
    )
    # nine-frame moving average; seq2 twelve frames shorter
    smoothed = {
        k: smooth[i * PIECE : (i + 1) * PIECE - (12 if k == "seq2" else 0)]
        for i, k in enumerate(KEYS)
    }
    sets = {
        "reference": write_set(tmp / "reference", ref, sidecar, np.float64),
        "delayed": write_set(tmp / "delayed", delayed, sidecar, np.float64),
        "smoothed": write_set(tmp / "smoothed", smoothed, sidecar, np.float32),
    }
    return {"tmp": tmp, "sets": sets, "sidecar": sidecar}


def run_eval(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [CLI, "eval", *map(str, args)],
        check=False,
        capture_output=True,
        text=True,
        timeout=600,
    )


def genea_report(root: Path, out: Path) -> dict:
    res = run_eval(
        "--preset", "genea2022",
        "--reference", root / "reference",
        "--predicted", root / "delayed",
        "--predicted", root / "smoothed",
        "--json", out,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    print(res.stdout)
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def report(data) -> dict:
    return genea_report(data["tmp"], data["tmp"] / "genea.json")


def rows(report: dict) -> dict:
    return {s["name"]: s for s in [report["reference"], *report["systems"]]}


# ---------------------------------------------------------------------------------------------
# Tests


def test_conventions_are_reported(report) -> None:
    assert report["preset"] == "genea2022"
    assert report["assumed_fps"] == 30 and report["data_fps"] == 30
    h = report["histogram"]
    assert h["dropped_columns"] == 8 and h["triplets"] == (225 - 8) // 3 == 72
    assert h["count"] == len(BINS) - 1 == 980
    np.testing.assert_array_equal(np.array(h["edges"]), BINS)
    assert report["sequences"] == list(KEYS)


def test_acceleration_and_jerk_on_whole_sequences(report, data) -> None:
    by_name = rows(report)
    for name, seqs in [("ground truth", data["sets"]["reference"])] + [
        (s, data["sets"][s]) for s in ("delayed", "smoothed")
    ]:
        row = by_name[name]
        for field, order in (("acceleration", 2), ("jerk", 3)):
            per = [average_derivative(seqs[k], order) for k in KEYS]
            for got, want, k in zip(row["per_sequence"], per, KEYS):
                assert got["frames"] == len(seqs[k]), "no cutting for AA / AJ"
                close(got[field], want, f"{name} {k} {field}")
            close(row[field]["mean"], float(np.mean(per)), f"{name} {field} mean")
            close(row[field]["std"], float(np.std(per)), f"{name} {field} std")
    # the smoothed copy is slower than the reference, the late copy (nearly) as fast
    assert (
        by_name["smoothed"]["jerk"]["mean"]
        < 0.5 * by_name["ground truth"]["jerk"]["mean"]
    )
    close(
        by_name["delayed"]["jerk"]["mean"],
        by_name["ground truth"]["jerk"]["mean"],
        "",
        rel=0.05,
    )


def test_velocity_histograms_and_hellinger(report, data) -> None:
    by_name = rows(report)
    sets = data["sets"]
    hists = {
        name: histogram([sets[s][k] for k in KEYS])
        for name, s in (
            ("ground truth", "reference"),
            ("delayed", "delayed"),
            ("smoothed", "smoothed"),
        )
    }
    for name, h in hists.items():
        np.testing.assert_array_equal(np.array(by_name[name]["velocity_histogram"]), h)
        values = sum(
            velocities(sets["reference" if name == "ground truth" else name][k]).size
            for k in KEYS
        )
        assert by_name[name]["velocity_values"] == values
        assert by_name[name]["velocity_outside"] == values - h.sum()
    for name in ("delayed", "smoothed"):
        want = hellinger(hists["ground truth"], hists[name])
        close(by_name[name]["hellinger"], want, f"{name} hellinger")
        # the 8-column drop matters: real joints give another distance
        real = hellinger(
            histogram([sets["reference"][k] for k in KEYS], drop=0),
            histogram([sets[name][k] for k in KEYS], drop=0),
        )
        assert abs(real - want) > 1e-3 * want, (name, real, want)
    assert by_name["smoothed"]["hellinger"] > 2 * by_name["delayed"]["hellinger"]


def test_cca_refitted_per_pair_and_globally(report, data) -> None:
    by_name = rows(report)
    gt = data["sets"]["reference"]
    closed_gap = 0.0
    for name in ("delayed", "smoothed"):
        row = by_name[name]
        per, glob = cca_figures(gt, data["sets"][name])
        for got, want, k in zip(row["per_sequence"], per, KEYS):
            close(got["cca"], want, f"{name} {k} cca")
            t = min(len(gt[k]), len(data["sets"][name][k]))
            assert got["cca_frames"] == t
            closed_gap = max(
                closed_gap,
                abs(closed_form_cca(gt[k][:t], data["sets"][name][k][:t]) - want),
            )
        close(row["cca"]["mean"], float(np.mean(per)), f"{name} cca mean")
        # a spread of values near 1: compared to the size of the values, not its own
        assert abs(row["cca"]["std"] - np.std(per)) <= REL * np.mean(per), (
            name,
            row["cca"],
        )
        close(row["cca_global"], glob, f"{name} global cca")
        assert row["cca_undefined"] == 0
    # scikit-learn's early stop shows: the converged value is further off than the tolerance
    assert closed_gap > 2e-6, closed_gap
    # each pair is cut on its own: delayed seq2 keeps all 680 frames although smoothed has 668
    d2 = by_name["delayed"]["per_sequence"][2]
    assert d2["cca_frames"] == PIECE
    pairwise = cca_figures(gt, data["sets"]["delayed"])[0][2]
    common = cca_score(gt["seq2"][:668], data["sets"]["delayed"]["seq2"][:668])
    assert abs(d2["cca"] - pairwise) < 0.01 * abs(common - pairwise), (
        d2,
        pairwise,
        common,
    )
    assert by_name["delayed"]["cca"]["mean"] != by_name["smoothed"]["cca"]["mean"]


def test_thirty_fps_is_assumed_at_any_data_rate(report, data, tmp_path: Path) -> None:
    """The scripts multiply by 30 whatever the rate: the same arrays declared at 20 fps give the
    same figures (the paper preset would scale by 20)."""
    side = dict(data["sidecar"], fps=20)
    for s, seqs in data["sets"].items():
        write_set(tmp_path / s, seqs, side, np.float64)
    at20 = genea_report(tmp_path, tmp_path / "r.json")
    assert at20["data_fps"] == 20
    for a, b in zip(
        [at20["reference"], *at20["systems"]], [report["reference"], *report["systems"]]
    ):
        for field in ("acceleration", "jerk"):
            close(a[field]["mean"], b[field]["mean"], field, rel=1e-12)
        assert a["velocity_histogram"] == b["velocity_histogram"]


def test_paper_only_flags_are_usage_errors(data) -> None:
    root = data["tmp"]
    res = run_eval(
        "--preset", "genea2022", "--bins", "paper", "--units", "per-frame",
        "--reference", root / "reference", "--predicted", root / "delayed",
    )  # fmt: skip
    assert res.returncode == 2, res.stderr
    assert "--units" in res.stderr and "--bins" in res.stderr, res.stderr
    res = run_eval(
        "--preset",
        "genea2020",
        "--reference",
        root / "reference",
        "--predicted",
        root / "delayed",
    )
    assert res.returncode == 2 and "paper, genea2022" in res.stderr, res.stderr


def test_paper_preset_is_the_default(data) -> None:
    root = data["tmp"]
    out = root / "paper.json"
    res = run_eval(
        "--reference",
        root / "reference",
        "--predicted",
        root / "delayed",
        "--json",
        out,
    )
    assert res.returncode == 0, res.stderr
    rep = json.loads(out.read_text())
    assert "preset" not in rep and "ape" in rep["systems"][0]
