//! Feature extraction on the real recordings in ../shared/data: alignment with the motion frame
//! rate, finiteness on silence and very short audio, and a planned `Extractor` reused on
//! stretch after stretch giving what `extract` gives.

use gesture_features::{decode_file, extract, preset, silence_vector, Audio, FeatureError};
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    assert!(
        p.exists(),
        "{} is missing: tests run on the real data in ../shared/data",
        p.display()
    );
    p
}

#[test]
fn zeggs_features_have_one_frame_per_motion_frame() {
    // 1 101 333 samples at 16 kHz = 68.833 s; its BVH has 2065 frames at 30 fps, i.e. motion
    // frames at k/20 s for k = 0..=1376 (1377 frames) once resampled to 20 fps. Feature frame k
    // starts at k/20 s; the trailing partial block (68.80..68.83 s) still gives frame 1376.
    let audio = decode_file(data("paired/zeggs/067_Speech_2_x_1_0.wav")).unwrap();
    assert_eq!(audio.samples.len(), 1_101_333);
    for name in ["mfcc", "spectrogram", "mfcc+spectrogram"] {
        let f = extract(&audio, &preset(name).unwrap()).unwrap();
        println!("{name}: {} frames × {} dims", f.frames(), f.data.ncols());
        assert_eq!(f.frames(), 1377, "{name}");
        assert!(f.data.iter().all(|v| v.is_finite()), "{name}");
    }
}

#[test]
fn silence_gives_finite_features_equal_to_the_padding() {
    let cfg = preset("mfcc+spectrogram").unwrap();
    let silent = Audio::new(vec![0.0; 32_000], 16_000);
    let f = extract(&silent, &cfg).unwrap();
    assert!(f.data.iter().all(|v| v.is_finite()));
    let pad = silence_vector(&cfg).unwrap();
    assert!(
        (pad[0] as f64 - f64::EPSILON.ln()).abs() < 1e-4,
        "c0 of silence {}",
        pad[0]
    );
    assert!(
        (pad[26] as f64 - 1e-10f64.ln()).abs() < 1e-4,
        "log mel of silence {}",
        pad[26]
    );
    for row in f.data.rows() {
        for (a, b) in row.iter().zip(&pad) {
            assert!((a - b).abs() < 1e-4);
        }
    }
}

#[test]
fn audio_shorter_than_one_window_is_one_padded_frame() {
    // 5 ms of real speech at 16 kHz: shorter than the 20 ms MFCC window and the 46 ms mel window.
    let audio = decode_file(data("speech/arctic/arctic_a0007.wav")).unwrap();
    let short = Audio::new(audio.samples[8000..8080].to_vec(), 16_000);
    let f = extract(&short, &preset("mfcc+spectrogram").unwrap()).unwrap();
    assert_eq!(f.frames(), 1);
    assert!(f.data.iter().all(|v| v.is_finite()));
}

#[test]
fn empty_audio_is_a_clear_error() {
    let e = extract(&Audio::new(vec![], 16_000), &preset("mfcc").unwrap()).unwrap_err();
    assert!(matches!(e, FeatureError::TooShort { .. }), "{e}");
}

/// Stretches of `audio` as a streaming generator takes them: `len` seconds ending every `hop`
/// seconds, then a few odd ones (shorter than Praat's window, the whole recording).
fn stretches(audio: &Audio, len: f64, hop: f64, count: usize) -> Vec<Audio> {
    let rate = audio.sample_rate as usize;
    let n = audio.samples.len();
    let mut out: Vec<Audio> = (1..=count)
        .map(|k| {
            let end = ((len + k as f64 * hop) * rate as f64) as usize;
            let end = end.min(n);
            let start = end.saturating_sub((len * rate as f64) as usize);
            Audio::new(audio.samples[start..end].to_vec(), audio.sample_rate)
        })
        .collect();
    // 30 ms: too short for prosody (an error, after which the extractor must still work).
    out.insert(
        1,
        Audio::new(audio.samples[..rate * 3 / 100].to_vec(), audio.sample_rate),
    );
    out.push(Audio::new(
        audio.samples[..n.min(rate * 4)].to_vec(),
        audio.sample_rate,
    ));
    out
}

#[test]
fn a_reused_extractor_equals_extract_on_every_stretch_for_every_preset() {
    use gesture_features::presets::PRESETS;
    use gesture_features::Extractor;
    // 16 kHz (no resampling for the paper's presets), 48 kHz and 44.1 kHz stereo.
    for file in [
        "speech/arctic/arctic_a0007.wav",
        "speech/alsa/Front_Center.wav",
        "speech/trinity/audio3_20sec.wav",
    ] {
        let audio = decode_file(data(file)).unwrap();
        let stretches = stretches(&audio, 2.5, 0.2, 3);
        for &(name, _) in PRESETS {
            let config = preset(name).unwrap();
            let mut extractor = Extractor::new(&config, audio.sample_rate).unwrap();
            for (i, stretch) in stretches.iter().enumerate() {
                let what = format!("{file}, {name}, stretch {i} ({:.3} s)", stretch.duration());
                match (extract(stretch, &config), extractor.extract(stretch)) {
                    (Ok(a), Ok(b)) => assert_eq!(a, b, "{what}"),
                    (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{what}"),
                    (a, b) => panic!("{what}: extract {a:?}, extractor {b:?}"),
                }
            }
        }
        println!(
            "{file}: {} presets × {} stretches bit-identical",
            PRESETS.len(),
            stretches.len()
        );
    }
}

#[test]
fn an_extractor_refuses_audio_at_another_rate() {
    use gesture_features::Extractor;
    let audio = decode_file(data("speech/arctic/arctic_a0007.wav")).unwrap();
    let mut extractor = Extractor::new(&preset("trinity-demo").unwrap(), 44_100).unwrap();
    let e = extractor.extract(&audio).unwrap_err();
    assert!(
        matches!(
            e,
            FeatureError::WrongSampleRate {
                expected: 44_100,
                got: 16_000
            }
        ),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "the extractor was planned for audio at 44100 Hz, got audio at 16000 Hz"
    );
}
