//! The runtime on the shipped bundle (the authors' imported model) and on broken copies of it:
//! shared-window inference equals naive window-by-window inference, generation on real speech
//! gives one finite frame per 50 ms and a BVH that parses back, and every broken bundle is
//! refused with an error naming the file.

use gesture_core::bundle::BundleError;
use gesture_core::{bvh, Bundle, Generator};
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
    let feats = gen.features(&audio).unwrap();
    let shared = gen.network_output(&feats.data, false).unwrap();
    let naive = gen.network_output(&feats.data, true).unwrap();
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
        let positions = gen.positions(&audio).unwrap();
        let expect = audio.duration() * 20.0;
        let n = positions.nrows() as f64;
        println!("{rel}: {:.2} s → {n} frames", audio.duration());
        assert!(
            (n - expect).abs() <= 1.0,
            "{rel}: {n} frames for {:.3} s",
            audio.duration()
        );
        assert!(positions.iter().all(|v| v.is_finite()), "{rel}");
        let post = gen
            .postprocess(&positions, &gen.bundle().manifest().postprocess)
            .unwrap();
        let text = bvh::to_string(&gen.to_bvh(&post).unwrap()).unwrap();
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
        let whole = gen.features(&audio).unwrap();
        let mut file = FileSource::new(shared(rel), &AudioLimits::DEFAULT).with_memory(0);
        let (passes, info) = gen.features_from(&mut file).unwrap();
        println!(
            "{rel}: {} Hz, {} frames, {} decodes",
            info.source_rate,
            passes.frames(),
            file.decodes()
        );
        assert_eq!(info.source_rate, audio.sample_rate);
        assert_eq!(whole, passes, "{rel}");
        let (positions, _) = gen.positions_from(&mut file).unwrap();
        assert_eq!(positions, gen.positions(&audio).unwrap(), "{rel}");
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
