"""The `gesture` Python package (python/gesture, crates/gesture-py) against `gesture-cli` on the
real recordings: the same library calls behind both, so the same numbers and the same bytes.

scripts/test.sh builds the wheel with maturin on the workspace's target/ and installs it into the
venv; these tests fail (never skip) without it.
"""

from __future__ import annotations

import json
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import gesture
import numpy as np
import pytest
import soundfile
from harness import data_dir, run_cli, speech_files

SPEECH = speech_files()
BEAT = data_dir() / "speech" / "beat" / "2_scott_0_103_103.wav"
ZEGGS_BVH = data_dir() / "paired" / "zeggs" / "067_Speech_2_x_1_0.bvh"
BVHS = [
    ZEGGS_BVH,
    data_dir() / "bvh" / "bandai" / "dataset-1_bow_normal_001.bvh",
    data_dir() / "bvh" / "misc" / "mixamo_rig.bvh",
]


@pytest.fixture(scope="module")
def generator() -> gesture.Generator:
    return gesture.Generator()


def samples_of(path: Path) -> tuple[np.ndarray, int]:
    x, fs = soundfile.read(str(path), dtype="float32")
    return x, int(fs)


def cli_generate(audio: Path, out: Path, *flags: str) -> np.ndarray:
    run_cli("generate", audio, "-o", out, "--format", "npy", *flags)
    return np.load(out)


def cli_error(*args: str | Path) -> str:
    proc = run_cli(*args, check=False)
    assert proc.returncode != 0, proc.stdout
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert lines, proc.stderr
    return lines[0].removeprefix("error: ")


@pytest.mark.parametrize("audio", SPEECH, ids=lambda p: p.stem)
def test_generate_equals_the_cli(generator: gesture.Generator, audio: Path,
                                 tmp_path: Path) -> None:
    want = cli_generate(audio, tmp_path / "cli.npy")
    m = generator.generate(audio)
    assert m.name == audio.stem
    assert m.positions.dtype == np.float32
    assert m.positions.shape == (len(want), len(generator.joint_names), 3)
    assert m.fps == generator.fps == 20.0
    assert m.joint_names == generator.joint_names and m.parents == generator.parents
    np.testing.assert_array_equal(m.table(), want)
    # Saved by extension: the CLI's very bytes, sidecar included.
    m.save(tmp_path / "py.npy")
    for ext in ("npy", "json"):
        assert (tmp_path / f"py.{ext}").read_bytes() == (tmp_path / f"cli.{ext}").read_bytes()
    # From samples decoded in Python: the same motion within 1e-6 cm.
    x, fs = samples_of(audio)
    from_samples = generator.generate(x, sample_rate=fs)
    assert from_samples.name is None
    np.testing.assert_allclose(from_samples.positions.reshape(len(want), -1), want, rtol=0,
                               atol=1e-6)


@pytest.mark.parametrize("audio", [SPEECH[0], BEAT], ids=lambda p: p.stem)
def test_streaming_equals_generate_stream(generator: gesture.Generator, audio: Path,
                                          tmp_path: Path) -> None:
    want = cli_generate(audio, tmp_path / "cli.npy", "--stream", "100")
    x, fs = samples_of(audio)
    s = generator.stream(sample_rate=fs)
    assert s.sample_rate == fs and s.lookahead_s > 0
    pieces = [s.push(x[i:i + fs // 7]) for i in range(0, len(x), fs // 7)]
    pieces.append(s.finish())
    assert any(len(p) == 0 for p in pieces[:3]), "the first pieces wait for their look-ahead"
    got = np.concatenate(pieces)
    assert got.dtype == np.float32 and got.shape[1:] == (len(generator.joint_names), 3)
    np.testing.assert_allclose(got.reshape(len(got), -1), want, rtol=0, atol=1e-6)
    with pytest.raises(gesture.StreamError, match="finished"):
        s.push(x[:100])


@pytest.mark.parametrize("preset", ["mfcc+prosody", "trinity-demo"])
def test_features_equal_the_cli_bit_for_bit(preset: str, tmp_path: Path) -> None:
    files = SPEECH if preset == "mfcc+prosody" else SPEECH[:2]
    for audio in files:
        run_cli("features", audio, "--preset", preset, "-o", tmp_path / "f.npy", "--force")
        want = np.load(tmp_path / "f.npy")
        got = gesture.features(audio, preset=preset)
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got, want, err_msg=str(audio))
    # A configuration as a dict, as --print-config gives it; the padding as --print-padding.
    printed = json.loads(run_cli("features", "--preset", preset, "--print-config").stdout)
    assert gesture.feature_config(preset) == printed
    np.testing.assert_array_equal(gesture.features(files[-1], config=printed), want)
    padding = json.loads(run_cli("features", "--preset", preset, "--print-padding").stdout)
    np.testing.assert_array_equal(np.float32(gesture.silence_features(preset)),
                                  np.float32(padding))
    assert preset in gesture.presets()


def test_features_from_samples(tmp_path: Path) -> None:
    audio = SPEECH[0]
    x, fs = samples_of(audio)
    got = gesture.features(x, sample_rate=fs, preset="mfcc")
    np.testing.assert_array_equal(got, gesture.features(audio, preset="mfcc"))


@pytest.mark.parametrize("bvh", BVHS, ids=lambda p: p.stem)
def test_load_motion_equals_the_cli(bvh: Path, tmp_path: Path) -> None:
    hip = ["--hip-joint", "Hips"] if "bandai" in str(bvh) else []
    run_cli("motion", bvh, "-o", tmp_path / "cli.npy", "--velocities", "--hip-center", *hip)
    m = gesture.load_motion(bvh, fps=20.0, velocities=True, hip_center=True,
                            hip_joint="Hips" if hip else None)
    np.testing.assert_array_equal(m.table(), np.load(tmp_path / "cli.npy"))
    sidecar = json.loads((tmp_path / "cli.json").read_text())
    assert m.sidecar() == sidecar
    assert m.joint_names == [j if isinstance(j, str) else j["name"] for j in sidecar["joints"]]
    assert m.name == bvh.stem
    m.save(tmp_path / "py.npy")
    for ext in ("npy", "json"):
        assert (tmp_path / f"py.{ext}").read_bytes() == (tmp_path / f"cli.{ext}").read_bytes()
    # Positions are the table's first joints·3 columns.
    k = len(m.joint_names)
    np.testing.assert_array_equal(m.positions.reshape(len(m), -1), m.table()[:, :3 * k])


def test_save_round_trips(generator: gesture.Generator, tmp_path: Path) -> None:
    m = generator.generate(SPEECH[0])
    for ext in ("bvh", "npy", "csv", "json"):
        (tmp_path / ext).mkdir()
        m.save(tmp_path / ext / f"m.{ext}")
        assert (tmp_path / ext / f"m.{ext}").stat().st_size > 0
    back = gesture.load_motion(tmp_path / "npy" / "m.npy")
    np.testing.assert_array_equal(back.positions, m.positions)
    assert back.joint_names == m.joint_names and back.parents == m.parents
    assert back.fps == m.fps
    # The BVH is the motion on the model's skeleton: it reads back with every joint and frame.
    bvh = gesture.load_motion(tmp_path / "bvh" / "m.bvh", fps=m.fps)
    assert len(bvh) == len(m) and set(m.joint_names) <= set(bvh.joint_names or [])
    # The CSV and JSON carry the same numbers.
    table = np.loadtxt(tmp_path / "csv" / "m.csv", delimiter=",", skiprows=1, dtype=np.float64)
    cols = table[:, -m.positions.shape[1] * 3:]
    np.testing.assert_allclose(cols, m.table(), rtol=0, atol=1e-4)
    # A motion made in Python saves as well.
    own = gesture.Motion(m.positions.astype(np.float64), 20.0, m.joint_names, m.parents)
    own.save(tmp_path / "own.npy")
    np.testing.assert_array_equal(np.load(tmp_path / "own.npy"), m.table())
    with pytest.raises(gesture.OutputError, match="exists.*force=True"):
        own.save(tmp_path / "own.npy")
    own.save(tmp_path / "own.npy", force=True)


def test_evaluate_equals_eval_json(tmp_path: Path) -> None:
    ref, sys_a, sys_b = (tmp_path / n for n in ("ref", "a", "b"))
    for d in (ref, sys_a, sys_b):
        d.mkdir()
    for bvh in BVHS[:1]:
        run_cli("motion", bvh, "-o", ref / "take.npy")
        run_cli("motion", bvh, "-o", sys_a / "take.npy", "--smooth", "ma9")
        run_cli("motion", bvh, "-o", sys_b / "take.npy", "--smooth", "savgol")
    run_cli("eval", "--reference", ref, "--predicted", sys_a, "--predicted", sys_b,
            "--json", tmp_path / "cli.json", "--bins", "paper")
    want = json.loads((tmp_path / "cli.json").read_text())
    got = gesture.evaluate(reference=[ref], predicted={"a": [sys_a], "b": [sys_b]},
                           bins="paper")
    assert got == want
    # One system, named after its directory; and motions in memory pair by their names.
    run_cli("eval", "--reference", ref, "--predicted", sys_a, "--json", tmp_path / "one.json")
    one = json.loads((tmp_path / "one.json").read_text())
    assert gesture.evaluate(reference=[ref], predicted=[sys_a]) == one
    mem = gesture.load_motion(sys_a / "take.npy")
    assert gesture.evaluate(reference=ref, predicted={"a": [mem]}) == one
    # The GENEA 2022 scripts' conventions, as `eval --preset genea2022`.
    run_cli("eval", "--preset", "genea2022", "--reference", ref, "--predicted", sys_a,
            "--predicted", sys_b, "--json", tmp_path / "genea.json")
    genea = json.loads((tmp_path / "genea.json").read_text())
    assert genea["preset"] == "genea2022"
    assert gesture.evaluate(ref, {"a": sys_a, "b": sys_b}, preset="genea2022") == genea
    with pytest.raises(gesture.ArgumentError, match="genea2022 preset does not take bins"):
        gesture.evaluate(ref, sys_a, preset="genea2022", bins="paper")
    with pytest.raises(gesture.ArgumentError, match="preset"):
        gesture.evaluate(ref, sys_a, preset="genea2099")


def test_threads_give_the_single_thread_results(generator: gesture.Generator) -> None:
    files = SPEECH[:4]
    alone = [generator.generate(f).table() for f in files]
    with ThreadPoolExecutor(max_workers=4) as pool:
        runs = [pool.submit(lambda f=f: generator.generate(f).table()) for f in files * 4]
        got = [r.result() for r in runs]
    for i, table in enumerate(got):
        np.testing.assert_array_equal(table, alone[i % 4])


def test_the_gil_is_released_while_rust_works(generator: gesture.Generator) -> None:
    """Python keeps running in another thread while a generation runs: with the GIL held for
    the whole call the counting loop below could not advance until it returned."""
    started = threading.Event()
    counts: list[int] = []

    def work() -> None:
        started.set()
        generator.generate(BEAT)

    t = threading.Thread(target=work)
    t.start()
    started.wait()
    n = 0
    while t.is_alive():
        n += 1
        if n % 1000 == 0:
            counts.append(n)
    t.join()
    assert n > 100_000, f"the main thread ran {n} loop steps while the generator worked"


def test_errors_are_classes_with_the_cli_messages(generator: gesture.Generator,
                                                  tmp_path: Path) -> None:
    # Audio: not audio at all, and a WAV cut in its header.
    junk = tmp_path / "junk.wav"
    junk.write_bytes(b"this is not audio" * 10)
    with pytest.raises(gesture.AudioError) as e:
        generator.generate(junk)
    assert str(e.value) == cli_error("generate", junk, "-o", tmp_path / "x.npy")
    cut = tmp_path / "cut.wav"
    cut.write_bytes(SPEECH[0].read_bytes()[:30])
    with pytest.raises(gesture.AudioError) as e:
        gesture.features(cut, preset="mfcc")
    assert str(e.value) == cli_error("features", cut, "--preset", "mfcc", "-o", tmp_path / "f.npy")
    # NaN samples are refused (not resampled into a panic, nor analysed into NaN features).
    nan = np.zeros(16000, dtype=np.float32)
    nan[321] = np.nan
    with pytest.raises(gesture.AudioError, match="non-finite samples .* at sample 321"):
        generator.generate(nan, sample_rate=16000)
    with pytest.raises(gesture.AudioError, match="non-finite samples .* at sample 321"):
        gesture.features(nan, sample_rate=16000, preset="mfcc")
    # A model directory that is no bundle.
    with pytest.raises(gesture.ModelError) as e:
        gesture.Generator(tmp_path)
    assert str(e.value) == cli_error("generate", SPEECH[0], "--model", tmp_path, "-o",
                                     tmp_path / "y.npy")
    # Motion: a BVH that is not one.
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    with pytest.raises(gesture.MotionError) as e:
        gesture.load_motion(bad)
    assert str(e.value) == cli_error("motion", bad, "-o", tmp_path / "m.npy")
    # Evaluation of sets that do not pair.
    a, b = tmp_path / "ea", tmp_path / "eb"
    a.mkdir()
    b.mkdir()
    run_cli("motion", ZEGGS_BVH, "-o", a / "one.npy")
    run_cli("motion", ZEGGS_BVH, "-o", b / "two.npy")
    with pytest.raises(gesture.EvaluationError) as e:
        gesture.evaluate(reference=[a], predicted=[b])
    assert cli_error("eval", "--reference", a, "--predicted", b) in str(e.value)
    # Arguments: an unknown preset, samples without a rate, a bad smoothing.
    with pytest.raises(gesture.ArgumentError) as e:
        gesture.features(SPEECH[0], preset="nonsense")
    assert cli_error("features", SPEECH[0], "--preset", "nonsense", "-o",
                     tmp_path / "n.npy") in str(e.value)
    with pytest.raises(gesture.ArgumentError, match="sample_rate"):
        generator.generate(np.zeros(1000, dtype=np.float32))
    with pytest.raises(gesture.ArgumentError, match="smooth"):
        generator.generate(SPEECH[0], smooth="wobble")
    # Every class is a GestureError.
    for cls in (gesture.AudioError, gesture.ModelError, gesture.MotionError,
                gesture.OutputError, gesture.EvaluationError, gesture.StreamError,
                gesture.ArgumentError):
        assert issubclass(cls, gesture.GestureError)


def test_low_rate_audio_warns_as_the_cli(generator: gesture.Generator, tmp_path: Path) -> None:
    audio = data_dir() / "speech" / "arctic" / "arctic_a0007.wav"
    proc = run_cli("generate", audio, "-o", tmp_path / "a.npy")
    warning = [ln for ln in proc.stderr.splitlines() if ln.startswith("warning: ")]
    assert warning, proc.stderr
    with pytest.warns(UserWarning) as record:
        generator.generate(audio)
    assert [str(w.message) for w in record] == [ln.removeprefix("warning: ") for ln in warning]
