//! The runtime on the shipped bundle (the authors' imported model) and on broken copies of it:
//! shared-window inference equals naive window-by-window inference, generation on real speech
//! gives one finite frame per 50 ms and a BVH that parses back, and every broken bundle is
//! refused with an error naming the file.

use gesture_core::bundle::BundleError;
use gesture_core::{bvh, Bundle, GenerateOptions, Generator, Speech};
use gesture_features::decode_file;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn shared(rel: &str) -> PathBuf {
    let p = repo().join("../shared/data").join(rel);
    assert!(
        p.exists(),
        "{} is missing: tests run on the real data in ../shared/data",
        p.display()
    );
    p
}

fn default_bundle() -> Bundle {
    Bundle::load(repo().join("models/default")).expect("models/default loads")
}

#[test]
fn shared_windows_equal_naive_windows_on_real_speech() {
    let gen = Generator::new(default_bundle());
    let audio = decode_file(shared("speech/trinity/audio3_20sec.wav")).unwrap();
    let feats = gen.features(&audio, &GenerateOptions::default()).unwrap();
    let shared = gen.network_output(feats.data.view()).unwrap();
    let naive = gen.network_output_naive(feats.data.view()).unwrap();
    assert_eq!(shared.dim(), naive.dim());
    let diff = shared
        .iter()
        .zip(&naive)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    println!(
        "{} frames: max |shared − naive| = {diff:.2e}",
        shared.nrows()
    );
    assert!(diff <= 1e-5, "{diff}");
}

#[test]
fn generation_on_real_speech_is_one_finite_frame_per_50_ms_and_a_valid_bvh() {
    let gen = Generator::new(default_bundle());
    for rel in [
        "speech/arctic/arctic_a0007.wav",
        "speech/alsa/Front_Center.wav",
        "speech/beat/2_scott_0_103_103.wav",
        "speech/trinity/audio3_20sec.wav",
    ] {
        let audio = decode_file(shared(rel)).unwrap();
        let raw = GenerateOptions {
            raw: true,
            ..GenerateOptions::default()
        };
        let positions = gen.generate(&audio, &raw).unwrap().into_rows();
        let expect = audio.duration() * 20.0;
        let n = positions.nrows() as f64;
        println!("{rel}: {:.2} s → {n} frames", audio.duration());
        assert!(
            (n - expect).abs() <= 1.0,
            "{rel}: {n} frames for {:.3} s",
            audio.duration()
        );
        assert!(positions.iter().all(|v| v.is_finite()), "{rel}");
        let post = gen.generate(&audio, &GenerateOptions::default()).unwrap();
        let text = bvh::to_string(&gesture_core::motion::bvh::to_bvh(&post).unwrap()).unwrap();
        let back = bvh::parse_str(&text).unwrap();
        assert_eq!(back.motion.nrows(), positions.nrows(), "{rel}");
        assert!((back.frame_time - 0.05).abs() < 1e-9);
    }
}

#[test]
fn features_in_passes_over_the_file_equal_features_of_the_decoded_audio() {
    // 16 kHz (resampled up, band filled), 44.1 kHz (as is), 48 kHz (resampled down); each file
    // decoded afresh on every pass, as an hour-long one would be.
    use gesture_features::{AudioLimits, FileSource};
    let gen = Generator::new(default_bundle());
    for rel in [
        "speech/arctic/arctic_a0007.wav",
        "speech/trinity/audio3_20sec.wav",
        "speech/alsa/Front_Center.wav",
    ] {
        let audio = decode_file(shared(rel)).unwrap();
        let options = GenerateOptions::default();
        let whole = gen.features(&audio, &options).unwrap();
        let mut file = FileSource::new(shared(rel), &AudioLimits::DEFAULT).with_memory(0);
        let (passes, info) = gen.features_from(&mut file, &options).unwrap();
        println!(
            "{rel}: {} Hz, {} frames, {} decodes",
            info.source_rate,
            passes.frames(),
            file.decodes()
        );
        assert_eq!(info.source_rate, audio.sample_rate);
        assert_eq!(whole, passes, "{rel}");
        let positions = gen.generate(Speech::Source(&mut file), &options).unwrap();
        assert_eq!(positions, gen.generate(&audio, &options).unwrap(), "{rel}");
    }
}

#[test]
fn generation_does_not_depend_on_the_number_of_threads() {
    // Frames, feature blocks, GRU blocks, network windows, the skeleton's layout fit, the
    // retargeting's limbs and the BVH text are spread over the threads of the pool in scope;
    // the motion and its text are the same for any number.
    let gen = Generator::new(default_bundle());
    let options = GenerateOptions::default();
    for rel in [
        "speech/arctic/arctic_a0007.wav",
        "speech/trinity/audio3_20sec.wav",
    ] {
        let path = shared(rel);
        let run = |threads: usize| {
            let pool = gesture_features::parallel::pool(threads).unwrap();
            pool.install(|| {
                let motion = gen.generate(path.as_path(), &options).unwrap();
                let bvh = gesture_core::motion::bvh::to_bvh(&motion).unwrap();
                (motion, bvh::to_string(&bvh).unwrap())
            })
        };
        let (one, text) = run(1);
        for threads in [2, 4] {
            let (motion, other) = run(threads);
            assert_eq!(motion, one, "{rel}: {threads} threads");
            assert!(
                other == text,
                "{rel}: the BVH text differs on {threads} threads"
            );
        }
        println!(
            "{rel}: {} frames, the same on 1, 2 and 4 threads",
            one.frames()
        );
    }
}

/// A copy of the shipped bundle in a temp dir, with `edit` applied to its manifest.
fn broken(
    edit: impl FnOnce(&mut serde_json::Value, &Path),
) -> (tempfile::TempDir, Result<Bundle, BundleError>) {
    let dir = tempfile::tempdir().unwrap();
    for f in ["bundle.json", "speech_encoder.onnx", "motion_decoder.onnx"] {
        std::fs::copy(repo().join("models/default").join(f), dir.path().join(f)).unwrap();
    }
    let mpath = dir.path().join("bundle.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&mpath).unwrap()).unwrap();
    edit(&mut m, dir.path());
    std::fs::write(&mpath, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
    let r = Bundle::load(dir.path());
    (dir, r)
}

#[test]
fn every_broken_bundle_is_refused_with_the_file_and_the_reason() {
    type Edit = Box<dyn FnOnce(&mut serde_json::Value, &Path)>;
    let cases: Vec<(&str, Edit, &str, &str)> = vec![
        (
            "missing file",
            Box::new(|_, d| std::fs::remove_file(d.join("motion_decoder.onnx")).unwrap()),
            "motion_decoder.onnx",
            "missing",
        ),
        (
            "unknown version",
            Box::new(|m, _| m["version"] = 2.into()),
            "bundle.json",
            "version 2",
        ),
        (
            "other format",
            Box::new(|m, _| m["format"] = "tf-saved-model".into()),
            "bundle.json",
            "format 'tf-saved-model'",
        ),
        (
            "escaping path",
            Box::new(|m, _| m["networks"]["speech"]["file"] = "../../etc/passwd".into()),
            "bundle.json",
            "leaves the bundle directory",
        ),
        (
            "absolute path",
            Box::new(|m, _| m["networks"]["speech"]["file"] = "/etc/passwd".into()),
            "bundle.json",
            "leaves the bundle directory",
        ),
        (
            "wrong window",
            Box::new(|m, _| m["networks"]["speech"]["input_shape"][1] = 62.into()),
            "bundle.json",
            "should be [batch, 61, 30]",
        ),
        (
            "wrong code size",
            Box::new(|m, _| m["networks"]["motion_decoder"]["input_shape"][1] = 100.into()),
            "bundle.json",
            "code size mismatch",
        ),
        (
            "graph disagrees",
            Box::new(|m, _| {
                m["networks"]["speech"]["output_shape"][1] = 100.into();
                m["networks"]["motion_decoder"]["input_shape"][1] = 100.into();
            }),
            "speech_encoder.onnx",
            "axis 1 is 112 in the graph but 100",
        ),
        (
            "wrong input name",
            Box::new(|m, _| m["networks"]["speech"]["input"] = "audio".into()),
            "speech_encoder.onnx",
            "no input named 'audio'",
        ),
        (
            "short output_norm",
            Box::new(|m, _| {
                m["output_norm"]["mean"].as_array_mut().unwrap().pop();
            }),
            "bundle.json",
            "output_norm must have 138",
        ),
        (
            "short padding",
            Box::new(|m, _| {
                m["padding"].as_array_mut().unwrap().pop();
            }),
            "bundle.json",
            "padding has 29 values",
        ),
        (
            "bad parent",
            Box::new(|m, _| m["motion"]["joints"][3]["parent"] = 7.into()),
            "bundle.json",
            "does not come before it",
        ),
        (
            "short rest skeleton",
            Box::new(|m, _| {
                m["motion"]["rest"]["offsets"].as_array_mut().unwrap().pop();
            }),
            "bundle.json",
            "rest.offsets has 45 offsets for 46 joints",
        ),
        (
            "not onnx",
            Box::new(|_, d| std::fs::write(d.join("speech_encoder.onnx"), b"not a graph").unwrap()),
            "speech_encoder.onnx",
            "not an ONNX model",
        ),
        (
            "unknown field",
            Box::new(|m, _| m["extra"] = 1.into()),
            "bundle.json",
            "unknown field `extra`",
        ),
    ];
    let n = cases.len();
    for (what, edit, file, fragment) in cases {
        let (_dir, r) = broken(edit);
        let msg = match r {
            Ok(_) => panic!("{what}: a broken bundle loaded"),
            Err(e) => e.to_string(),
        };
        println!("{what}: {msg}");
        assert!(
            msg.contains(file) && msg.contains(fragment),
            "{what}: {msg}"
        );
    }
    println!("{n} broken bundles refused");
}

/// Every motion of the shipped model is written on its measured rest skeleton (`motion.rest`),
/// whatever the speech; the same rows without it get a skeleton fitted to them.
#[test]
fn generated_motion_is_written_on_the_bundles_rest_skeleton() {
    let bundle = default_bundle();
    let rest = bundle
        .manifest()
        .motion
        .rest
        .clone()
        .expect("the default model has motion.rest");
    let joints = bundle.manifest().motion.joints.clone();
    let gen = Generator::new(bundle);
    let audio = decode_file(shared("speech/arctic/arctic_a0007.wav")).unwrap();
    let motion = gen.generate(&audio, &GenerateOptions::default()).unwrap();
    assert!(motion.has_typical_offsets());
    assert_eq!(motion.rest_offsets().unwrap(), rest.offsets);
    let written = gesture_core::motion::bvh::to_bvh(&motion).unwrap();
    for joint in written.skeleton.joints().iter().filter(|j| !j.end_site) {
        let k = joints.iter().position(|j| j.name == joint.name).unwrap();
        assert_eq!(joint.offset, rest.offsets[k], "{}", joint.name);
    }
    // The same positions on the mean-pose offsets alone are fitted to this clip instead.
    let plain =
        gesture_core::Motion::on_joints(motion.rows().to_owned(), motion.fps(), &joints).unwrap();
    assert!(!plain.has_typical_offsets());
    let fitted = plain.rest_offsets().unwrap();
    assert_ne!(fitted, rest.offsets);
    assert_eq!(
        fitted,
        gesture_core::fit::fit_offsets(&joints, motion.rows()).unwrap()
    );
}
