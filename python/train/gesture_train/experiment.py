"""`python -m gesture_train experiment`: the paper's objective evaluation on one recording.

Trains Aud2Pose, Aud2Motion and Aud2Repr2Pose with several seeds on the first part of a take
(early stopping on a dev span, the last `test_seconds` held out, a window's gap between splits),
runs every bundle through `gesture-cli generate` on the held-out speech, and evaluates the
results with `gesture-cli eval` in three conditions — raw, hip-centred, and hip-centred and
smoothed (Savitzky–Golay 9/3) — against the capture. Writes `results.json` (every figure of
every run), `results.md` (tables shaped like the paper's Tables 1 and 3, mean ± std over seeds,
next to the paper's numbers) and `speed-histograms.png` (the paper's Figs. 5/6).

    python -m gesture_train experiment --data ../shared/data/paired/zeggs --out docs/experiment
"""

from __future__ import annotations

import json
import os
import shlex
import statistics
import subprocess
import sys
import wave
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gesture_train.dataset import (
    DatasetError,
    Pair,
    feature_setup,
    find_pairs,
    load_take,
    split_take,
)
from gesture_train.systems import SYSTEMS, Frames, SystemConfig, train_system


def default_cli() -> Path:
    """GESTURE_CLI, or the release build in this checkout (the experiment runs `gesture-cli
    generate` and `eval` as a user would)."""
    repo = Path(__file__).resolve().parents[3]
    return Path(os.environ.get("GESTURE_CLI", repo / "target" / "release" / "gesture-cli"))

#: Paper Table 1 (Japanese data, MFCC; mean, std over five trainings) as printed; SPEC.md §6:
#: the original scripts computed per-frame differences, so these are most likely cm/frame.
PAPER_TABLE1: dict[str, tuple[float, ...]] = {
    "aud2repr2pose": (7.66, 0.2, 4.5, 0.2, 10.6, 0.6, 18.2, 1.0),
    "aud2pose": (8.07, 0.1, 8.3, 0.2, 30.0, 0.6, 52.4, 1.0),
    "aud2motion": (8.01, 0.16, 8.5, 0.1, 27.8, 1.2, 48.6, 2.2),
    "static mean pose": (8.95, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "ground truth": (0.0, 0.0, 3.9, 0.0, 7.2, 0.0, 10.8, 0.0),
}
#: Paper Table 3: Hellinger distance of speed histograms per sequence (all, elbows, wrists).
PAPER_TABLE3: dict[str, tuple[float, ...]] = {
    "aud2repr2pose": (0.133, 0.062, 0.271, 0.147, 0.214, 0.106),
    "aud2pose": (0.325, 0.085, 0.414, 0.091, 0.320, 0.108),
    "aud2motion": (0.382, 0.079, 0.485, 0.121, 0.372, 0.142),
}
#: Condition → (gesture-cli generate flags, whether the reference is hip-centred).
CONDITIONS: dict[str, tuple[tuple[str, ...], bool]] = {
    "raw": (("--smooth", "none", "--no-hip-center"), False),
    "hip-centred": (("--smooth", "none", "--hip-center"), True),
    "hip-centred + smoothed": (("--smooth", "savgol", "--hip-center"), True),
}
MEAN_POSE = "static mean pose"
HELLINGER_SETS = ("all", "elbows", "wrists")


@dataclass
class ExperimentConfig:
    """What to run; the defaults are the committed experiment's."""

    data: Path
    out: Path
    #: Bundles, cache, cut test audio and predictions (kept, so a rerun skips finished trainings).
    work: Path | None = None
    systems: Sequence[str] = SYSTEMS
    seeds: Sequence[int] = (1, 2, 3)
    preset: str = "mfcc"
    test_seconds: float = 14.0
    dev_seconds: float = 6.0
    #: Network sizes and optimiser settings (SystemConfig / FitConfig fields).
    settings: dict = field(default_factory=dict)
    cli: Path | None = None
    #: The command line recorded in results.md.
    command: str = ""


def _run(cmd: Sequence[str | Path]) -> str:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{shlex.join(str(c) for c in cmd)} failed:\n{proc.stderr.strip()}")
    return proc.stdout


def cut_wav(source: Path, start_s: float, stop_s: float, target: Path) -> None:
    """Writes the PCM samples of `source` between two times to `target` (same format)."""
    with wave.open(str(source), "rb") as w:
        params = w.getparams()
        a = round(start_s * params.framerate)
        b = min(round(stop_s * params.framerate), params.nframes)
        w.setpos(a)
        samples = w.readframes(b - a)
    target.parent.mkdir(parents=True, exist_ok=True)
    with wave.open(str(target), "wb") as out:
        out.setparams(params)
        out.writeframes(samples)


def _save_positions(path: Path, positions: np.ndarray, joints: list[str], fps: float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, positions.astype(np.float32))
    path.with_suffix(".json").write_text(json.dumps({"joints": joints, "fps": fps}))


def _system_config(system: str, seed: int, settings: dict) -> SystemConfig:
    return SystemConfig.from_settings(system, settings, seed=seed)


def run_experiment(cfg: ExperimentConfig, log: Callable[[str], None] | None = None) -> dict:
    """Runs the whole experiment and writes its results under `cfg.out`; returns results.json."""
    log = log or (lambda s: print(s, file=sys.stderr))
    cli = cfg.cli or default_cli()
    work = cfg.work or cfg.out / ".work"
    pairs = find_pairs(cfg.data)
    if len(pairs) != 1:
        raise DatasetError(f"{cfg.data}: the experiment splits one take in time; found "
                           f"{len(pairs)} recordings")
    pair: Pair = pairs[0]
    features, padding = feature_setup(cfg.preset)
    fps = float(features["fps"])
    context = _system_config(SYSTEMS[0], 0, cfg.settings).context
    take = load_take(pair, features, work / "cache", velocities=True)
    spans = split_take(len(take.features), test=round(cfg.test_seconds * fps),
                       dev=round(cfg.dev_seconds * fps), context=context)
    a, b = spans.test
    log(f"{take.name}: {len(take.features)} frames; train {spans.train}, dev {spans.dev}, "
        f"test {spans.test}")

    # The held-out speech and its capture (raw and hip-centred), and the static mean pose.
    test_wav = work / "test" / f"{pair.name}.wav"
    cut_wav(pair.audio, a / fps, b / fps, test_wav)
    names = [j["name"] for j in take.joints]
    reference: dict[bool, Path] = {}
    for hip in (False, True):
        full = work / "capture" / ("hip" if hip else "raw") / f"{pair.name}.npy"
        full.parent.mkdir(parents=True, exist_ok=True)
        _run([cli, "motion", pair.motion, "-o", full, "--fps", repr(fps), "--force",
              *(["--hip-center"] if hip else [])])
        positions = np.load(full).astype(np.float64)
        ref_dir = work / "reference" / ("hip" if hip else "raw")
        _save_positions(ref_dir / f"{pair.name}.npy", positions[a:b], names, fps)
        train_mean = positions[spans.train[0] : spans.train[1]].mean(axis=0)
        mean_pose = np.tile(train_mean, (b - a, 1))
        _save_positions(work / "mean-pose" / ("hip" if hip else "raw") / f"{pair.name}.npy",
                        mean_pose, names, fps)
        reference[hip] = ref_dir

    # Training: one bundle per system and seed (finished ones are kept and reused).
    train = Frames([(take, *spans.train)])
    dev = Frames([(take, *spans.dev)])
    runs: list[dict] = []
    for system in cfg.systems:
        for seed in cfg.seeds:
            label = f"{system}-seed{seed}"
            bundle = work / "bundles" / label
            record = bundle / "training.json"
            if record.exists():
                log(f"{label}: trained before, reusing {bundle}")
                info = json.loads(record.read_text())
            else:
                log(f"{label}: training")
                config = _system_config(system, seed, cfg.settings)
                trained = train_system(config, train, dev, features=features, padding=padding,
                                       out=bundle, log=lambda s, lb=label: log(f"  {lb} {s}"))
                info = {name: {"best_epoch": r.best_epoch + 1, "epochs_run": len(r.train_loss),
                               "best_dev_loss": min(r.dev_loss), "train_loss": r.train_loss,
                               "dev_loss": r.dev_loss}
                        for name, r in trained.results.items()}
                record.write_text(json.dumps(info, indent=1))
            runs.append({"system": system, "seed": seed, "label": label, "bundle": bundle,
                         "training": info})

    # Generation and evaluation per condition.
    evaluations: dict[str, dict] = {}
    for condition, (flags, hip) in CONDITIONS.items():
        slug = condition.replace(" + ", "-").replace(" ", "-")
        sets: list[tuple[str, Path]] = []
        for run in runs:
            pred = work / "predicted" / slug / run["label"]
            pred.mkdir(parents=True, exist_ok=True)
            _run([cli, "generate", test_wav, "--model", run["bundle"], "--format", "npy",
                  "-o", pred / f"{pair.name}.npy", "--force", *flags])
            sets.append((run["label"], pred))
        sets.append((MEAN_POSE, work / "mean-pose" / ("hip" if hip else "raw")))
        report = work / "eval" / f"{slug}.json"
        report.parent.mkdir(parents=True, exist_ok=True)
        cmd: list[str | Path] = [cli, "eval", "--reference", reference[hip], "--json", report,
                                 "--force"]
        for name, d in sets:
            cmd += ["--predicted", d, "--name", name]
        printed = _run(cmd)
        (work / "eval" / f"{slug}.txt").write_text(printed)
        evaluations[condition] = json.loads(report.read_text())

    # The speed histograms of the first seed of every system, hip-centred (the paper's Fig. 5).
    cfg.out.mkdir(parents=True, exist_ok=True)
    plot = cfg.out / "speed-histograms.png"
    first = [r for r in runs if r["seed"] == cfg.seeds[0]]
    cmd = [cli, "eval", "--reference", reference[True], "--plot", plot, "--force"]
    for r in first:
        cmd += ["--predicted", work / "predicted" / "hip-centred" / r["label"],
                "--name", r["system"]]
    _run(cmd)

    results = summarise(cfg, take.name, spans, runs, evaluations, fps)
    (cfg.out / "results.json").write_text(json.dumps(results, indent=1))
    (cfg.out / "results.md").write_text(render_markdown(results))
    log(f"wrote {cfg.out / 'results.md'}, results.json and {plot.name}")
    return results


def _figures(system_report: dict) -> dict[str, float | None]:
    """One evaluated set's figures (one test sequence: its values)."""
    out: dict[str, float | None] = {
        k: system_report[k]["mean"] for k in ("ape", "speed", "acceleration", "jerk")
    }
    out["cca"] = system_report["cca"]["mean"] if system_report.get("cca") else None
    for h in system_report["hellinger"]:
        out[f"hellinger_{h['set']}"] = h["per_sequence"]["mean"] if h["available"] else None
    return out


def _mean_std(values: list[float | None]) -> tuple[float, float] | None:
    vals = [v for v in values if v is not None]
    if not vals:
        return None
    return statistics.fmean(vals), statistics.pstdev(vals) if len(vals) > 1 else 0.0


def summarise(cfg: ExperimentConfig, take: str, spans, runs: list[dict],
              evaluations: dict[str, dict], fps: float) -> dict:
    """Per condition and system: every seed's figures and their mean ± std over seeds."""
    conditions = {}
    for condition, report in evaluations.items():
        by_name = {s["name"]: _figures(s) for s in report["systems"]}
        ref = report["reference"]
        systems = {}
        for system in cfg.systems:
            seeds = {r["seed"]: by_name[r["label"]] for r in runs if r["system"] == system}
            keys = next(iter(seeds.values())).keys()
            systems[system] = {
                "per_seed": seeds,
                "summary": {k: _mean_std([f[k] for f in seeds.values()]) for k in keys},
            }
        conditions[condition] = {
            "systems": systems,
            "static mean pose": by_name[MEAN_POSE],
            "ground truth": {k: ref[k]["mean"] for k in ("speed", "acceleration", "jerk")},
            "bins": {h["set"]: h["bins"] for h in report["histogram_sets"] if h["available"]},
            "units": report["units"],
        }
    return {
        "take": take,
        "fps": fps,
        "splits_frames": {"train": spans.train, "dev": spans.dev, "test": spans.test},
        "seeds": list(cfg.seeds),
        "settings": cfg.settings,
        "preset": cfg.preset,
        "command": cfg.command,
        "training": {r["label"]: r["training"] for r in runs},
        "conditions": conditions,
    }


def _fmt(ms: tuple[float, float] | None, digits: int, scale: float = 1.0) -> str:
    if ms is None:
        return "–"
    return f"{ms[0] * scale:.{digits}f} ± {ms[1] * scale:.{digits}f}"


def render_markdown(results: dict) -> str:
    """Tables shaped like the paper's Tables 1 and 3, ours next to the paper's."""
    fps = results["fps"]
    lines = [
        "# The paper's objective evaluation on the ZEGGS take",
        "",
        f"Made by `{results['command']}`." if results["command"] else "",
        "",
        f"Take `{results['take']}` at {fps:g} fps, feature preset `{results['preset']}`. Frames: "
        f"train {tuple(results['splits_frames']['train'])}, dev "
        f"{tuple(results['splits_frames']['dev'])}, test {tuple(results['splits_frames']['test'])}"
        f" (a window's gap between splits). Seeds {', '.join(map(str, results['seeds']))}; "
        "mean ± std over seeds (population std) of the one test sequence's figures. "
        "Speed, acceleration and jerk: per frame (cm/frame, cm/frame², cm/frame³), the units the "
        "paper's Table 1 most likely shows (SPEC.md §6), and in cm/s units below it.",
        "",
    ]
    for condition, c in results["conditions"].items():
        lines += [f"## {condition}", "", "Table 1 shape (ours | paper):", "",
                  "| system | APE cm | speed /frame | acc /frame² | jerk /frame³ | CCA | "
                  "paper APE | paper speed | paper acc | paper jerk |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        rows = [(s, v["summary"]) for s, v in c["systems"].items()]
        mp = {k: (v, 0.0) if v is not None else None for k, v in c[MEAN_POSE].items()}
        rows.append((MEAN_POSE, mp))
        gt = {k: (v, 0.0) for k, v in c["ground truth"].items()}
        gt["ape"] = (0.0, 0.0)
        rows.append(("ground truth", gt))
        for name, s in rows:
            p = PAPER_TABLE1.get(name)
            paper = (" | ".join(f"{p[i]:g} ± {p[i + 1]:g}" for i in range(0, 8, 2))
                     if p else "– | – | – | –")
            lines.append(
                f"| {name} | {_fmt(s.get('ape'), 2)} | {_fmt(s.get('speed'), 3, 1 / fps)} | "
                f"{_fmt(s.get('acceleration'), 3, 1 / fps**2)} | "
                f"{_fmt(s.get('jerk'), 3, 1 / fps**3)} | {_fmt(s.get('cca'), 3)} | {paper} |")
        lines += ["", "The same in cm/s units:", "",
                  "| system | speed cm/s | acc cm/s² | jerk cm/s³ |", "|---|---|---|---|"]
        for name, s in rows:
            lines.append(f"| {name} | {_fmt(s.get('speed'), 1)} | "
                         f"{_fmt(s.get('acceleration'), 0)} | {_fmt(s.get('jerk'), 0)} |")
        lines += ["", "Table 3 shape: Hellinger distance of speed histograms to the capture "
                  "(ours | paper):", "",
                  "| system | all | elbows | wrists | paper all | paper elbows | paper wrists |",
                  "|---|---|---|---|---|---|---|"]
        for name, s in rows[:-1]:
            p = PAPER_TABLE3.get(name)
            paper = (" | ".join(f"{p[i]:g} ± {p[i + 1]:g}" for i in range(0, 6, 2))
                     if p else "– | – | –")
            ours = " | ".join(_fmt(s.get(f"hellinger_{h}"), 3) for h in HELLINGER_SETS)
            lines.append(f"| {name} | {ours} | {paper} |")
        bins = "; ".join(f"{name} {b['min']:.1f}–{b['max']:.1f} cm/s in {b['count']} bins"
                         for name, b in c["bins"].items())
        lines += ["", f"Histogram bins (0 to the capture's 99.5th percentile): {bins}."]
        lines.append("")
    lines += ["## Training", "", "| run | network | epochs run | best epoch | best dev loss |",
              "|---|---|---|---|---|"]
    for label, nets in results["training"].items():
        for net, r in nets.items():
            lines.append(f"| {label} | {net} | {r['epochs_run']} | {r['best_epoch']} | "
                         f"{r['best_dev_loss']:.4f} |")
    lines += ["", "![speed histograms](speed-histograms.png)", ""]
    return "\n".join(lines)
