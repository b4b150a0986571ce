"""A corpus of speech recordings to gesture files on a Ray cluster, and optionally its evaluation.

    python -m gesture.ray_generate INPUT_DIR OUTPUT_DIR [--address ADDR] [--workers N]
        [--model BUNDLE] [--format bvh|npy|csv|json] [--reference DIR --report FILE]

Ray Data reads the list of audio files; each worker (a Ray actor) holds one `gesture.Generator`
and writes `OUTPUT_DIR/<name>.<format>` exactly as `gesture-cli generate INPUT_DIR -o OUTPUT_DIR`
would (the same library call; outputs are written atomically, so a file that exists is whole).
Outputs that exist already are skipped, so a run that stopped half-way is restarted with the same
command. With `--reference`, the outputs are then evaluated against the reference motion in a Ray
task (`gesture.evaluate`, the report of `gesture-cli eval --json`), written to `--report`.

Without `--address` a local Ray instance is started (as `ray.init()` does); `--address auto`
joins the cluster this machine belongs to. Needs `pip install "gesture[ray]"`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Audio files taken from INPUT_DIR, as `gesture-cli generate` takes them from a directory.
AUDIO_SUFFIXES = (".wav", ".flac", ".mp3", ".ogg", ".oga", ".m4a", ".mp4", ".aac", ".mkv",
                  ".webm", ".aif", ".aiff")
FORMATS = ("bvh", "npy", "csv", "json", "glb", "gltf", "vrma")


@dataclass
class Summary:
    """What a run did: outputs written, outputs that existed already, and failures."""

    written: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    report: dict[str, Any] | None = None


def outputs_of(audio: Path, output_dir: Path, fmt: str) -> list[Path]:
    """The files generating `audio` writes: `<stem>.<fmt>`, and the sidecar of a `.npy`."""
    main = output_dir / f"{audio.stem}.{fmt}"
    return [main, main.with_suffix(".json")] if fmt == "npy" else [main]


def audio_files(input_dir: Path) -> list[Path]:
    """The audio files in `input_dir` (not below it), sorted."""
    if not input_dir.is_dir():
        raise SystemExit(f"error: {input_dir} is not a directory")
    files = sorted(p for p in input_dir.iterdir()
                   if p.is_file() and p.suffix.lower() in AUDIO_SUFFIXES)
    if not files:
        raise SystemExit(f"error: {input_dir} holds no audio files")
    stems = [p.stem for p in files]
    twins = sorted({s for s in stems if stems.count(s) > 1})
    if twins:
        raise SystemExit(f"error: {input_dir}: several files would write the same output: "
                         f"{', '.join(twins)}")
    return files


class _Worker:
    """A Ray Data actor: one generator, kept for every batch it is given."""

    def __init__(self, model: str | None, fmt: str, options: dict[str, Any]) -> None:
        import gesture

        self.generator = gesture.Generator(model)
        self.format = fmt
        self.options = options

    def __call__(self, batch: dict[str, Any]) -> dict[str, list[str]]:
        import gesture

        errors: list[str] = []
        for audio, output in zip(batch["audio"], batch["output"]):
            try:
                motion = self.generator.generate(str(audio), **self.options)
                # Only unfinished recordings come here: what an earlier run left of them (a
                # sidecar without its .npy) is replaced.
                motion.save(str(output), format=self.format, force=True)
                errors.append("")
            except gesture.GestureError as e:
                errors.append(str(e) or type(e).__name__)
        return {"audio": [str(a) for a in batch["audio"]], "error": errors}


def _evaluate(reference: str, predicted: str, name: str, fps: float) -> dict[str, Any]:
    import gesture

    return gesture.evaluate(reference, {name: predicted}, fps=fps)


def run(
    input_dir: Path,
    output_dir: Path,
    *,
    address: str | None = None,
    workers: int = 2,
    model: str | None = None,
    fmt: str = "bvh",
    options: dict[str, Any] | None = None,
    reference: Path | None = None,
    report: Path | None = None,
) -> Summary:
    """Generates every recording of `input_dir` into `output_dir` on Ray (skipping outputs that
    exist) and, with `reference`, evaluates the outputs against it (written to `report`)."""
    import ray

    if fmt not in FORMATS:
        raise SystemExit(f"error: --format {fmt}: expected one of {', '.join(FORMATS)}")
    if workers < 1:
        raise SystemExit("error: --workers must be at least 1")
    if (reference is None) != (report is None):
        raise SystemExit("error: --reference and --report go together")
    files = audio_files(input_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    summary = Summary()
    todo = []
    for f in files:
        outs = outputs_of(f, output_dir, fmt)
        if all(o.exists() for o in outs):
            summary.skipped.append(str(f))
        else:
            todo.append({"audio": str(f), "output": str(outs[0])})
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    if todo:
        rows = ray.data.from_items(todo).map_batches(
            _Worker,
            fn_constructor_kwargs={"model": model, "fmt": fmt, "options": options or {}},
            batch_size=1,
            compute=ray.data.ActorPoolStrategy(size=min(workers, len(todo))),
            num_cpus=1,
        ).take_all()
        for row in rows:
            if row["error"]:
                summary.failed[row["audio"]] = row["error"]
            else:
                summary.written.append(row["audio"])
    summary.written.sort()
    if reference is not None and report is not None:
        task = ray.remote(num_cpus=1)(_evaluate)
        summary.report = ray.get(task.remote(str(reference), str(output_dir), output_dir.name,
                                             20.0))
        report.write_text(json.dumps(summary.report, indent=2) + "\n")
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit code (1 when some recordings failed)."""
    p = argparse.ArgumentParser(prog="python -m gesture.ray_generate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input_dir", type=Path, help="directory of audio files")
    p.add_argument("output_dir", type=Path, help="directory for the motion files")
    p.add_argument("--address", help="Ray cluster to join (default: start a local instance; "
                                     "'auto': the cluster of this machine)")
    p.add_argument("--workers", type=int, default=2, help="generator actors (default 2)")
    p.add_argument("--model", help="model bundle directory (default: the built-in model)")
    p.add_argument("--format", default="bvh", choices=FORMATS, help="output format")
    p.add_argument("--smooth", help="smoothing overriding the model's (as gesture-cli)")
    p.add_argument("--no-band-fill", action="store_true",
                   help="no noise floor in the empty band of low-rate audio")
    p.add_argument("--reference", type=Path, help="reference motion to evaluate against")
    p.add_argument("--report", type=Path, help="where the evaluation report (JSON) goes")
    args = p.parse_args(argv)
    options: dict[str, Any] = {"band_fill": not args.no_band_fill}
    if args.smooth:
        options["smooth"] = args.smooth
    summary = run(args.input_dir, args.output_dir, address=args.address, workers=args.workers,
                  model=args.model, fmt=args.format, options=options,
                  reference=args.reference, report=args.report)
    for _, error in sorted(summary.failed.items()):
        print(f"error: {error}", file=sys.stderr)
    print(f"{len(summary.written)} written, {len(summary.skipped)} skipped (done before), "
          f"{len(summary.failed)} failed", file=sys.stderr)
    return 1 if summary.failed else 0


if __name__ == "__main__":
    sys.exit(main())
