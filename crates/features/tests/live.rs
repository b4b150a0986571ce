//! Live extraction on real speech: features of bounded support equal offline extraction bit for
//! bit (at the recording's rate and downsampled), deltas included; every configuration gives the
//! offline frame count; the rows do not depend on how the audio is cut; Praat's prosody, which
//! depends on the whole recording offline, stays close to it; short and bad input fail as
//! offline.

use gesture_features::config::{DeltaConfig, FeatureBlock};
use gesture_features::{
    decode_file, extract, preset, Audio, FeatureConfig, FeatureError, LiveExtractor, LiveOptions,
};
use std::path::PathBuf;

fn speech(rel: &str) -> Audio {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/speech")
        .join(rel);
    assert!(p.exists(), "{} is missing", p.display());
    decode_file(&p).unwrap()
}

/// All rows of a live extraction of `audio` fed in pieces of `piece` samples.
fn live(audio: &Audio, config: &FeatureConfig, piece: usize, options: &LiveOptions) -> Vec<f32> {
    let mut x = LiveExtractor::new(config, audio.sample_rate, options).unwrap();
    let mut rows = Vec::new();
    let mut before_end = 0;
    for p in audio.samples.chunks(piece) {
        before_end += x.push(p, &mut rows).unwrap();
    }
    assert_eq!(before_end, rows.len() / config.dims());
    x.finish(&mut rows).unwrap();
    rows
}

fn with_deltas(mut config: FeatureConfig) -> FeatureConfig {
    for b in &mut config.blocks {
        match b {
            FeatureBlock::Mfcc(c) => c.deltas = Some(DeltaConfig { order: 2, width: 2 }),
            FeatureBlock::MelSpectrogram(c) => c.deltas = Some(DeltaConfig { order: 1, width: 3 }),
            _ => {}
        }
    }
    config
}

#[test]
fn bounded_features_equal_offline_bit_for_bit() {
    // 16 kHz speech at its own rate, 44.1 kHz speech downsampled to the presets' 16 kHz.
    for file in ["arctic/arctic_a0007.wav", "trinity/audio3_20sec.wav"] {
        let audio = speech(file);
        for name in ["mfcc", "spectrogram", "mfcc+spectrogram"] {
            for config in [preset(name).unwrap(), with_deltas(preset(name).unwrap())] {
                let offline = extract(&audio, &config).unwrap();
                let want: Vec<f32> = offline.data.iter().copied().collect();
                for piece in [1_601, 37_000] {
                    let got = live(&audio, &config, piece, &LiveOptions::default());
                    assert_eq!(got.len(), want.len(), "{file}, {name}, pieces of {piece}");
                    assert!(
                        got == want,
                        "{file}, {name}, pieces of {piece}: rows differ"
                    );
                }
            }
        }
        println!("{file}: MFCC and mel, with and without deltas, bit-identical live");
    }
}

#[test]
fn rows_do_not_depend_on_the_pieces() {
    let audio = speech("trinity/audio3_20sec.wav");
    let short = Audio::new(audio.samples[..44_100 * 6].to_vec(), audio.sample_rate);
    for name in ["trinity-demo", "all"] {
        let config = preset(name).unwrap();
        let whole = live(
            &short,
            &config,
            short.samples.len(),
            &LiveOptions::default(),
        );
        for piece in [441, 4_410, 10_007] {
            let got = live(&short, &config, piece, &LiveOptions::default());
            assert!(
                got == whole,
                "{name}: pieces of {piece} differ from one piece"
            );
        }
    }
}

#[test]
fn prosody_has_the_offline_frame_count_and_stays_close_to_it() {
    for (file, name) in [
        ("trinity/audio3_20sec.wav", "trinity-demo"),
        ("arctic/arctic_a0007.wav", "mfcc+prosody"),
        ("alsa/Front_Center.wav", "prosody"),
    ] {
        let audio = speech(file);
        let config = preset(name).unwrap();
        let offline = extract(&audio, &config).unwrap();
        let dims = config.dims();
        let got = live(&audio, &config, 1_600, &LiveOptions::default());
        assert_eq!(
            got.len() / dims,
            offline.frames(),
            "{file}, {name}: frame count"
        );
        let first = dims - 4; // the prosody columns come last
        let mut worst = [0.0f32; 4];
        let mut mean = [0.0f64; 4];
        for (k, row) in got.chunks(dims).enumerate() {
            for c in 0..4 {
                let d = (row[first + c] - offline.data[[k, first + c]]).abs();
                worst[c] = worst[c].max(d);
                mean[c] += f64::from(d) / offline.frames() as f64;
            }
        }
        println!(
            "{file} {name}: live vs offline prosody, mean |Δ| {mean:.4?}, max {worst:.3?} \
             ([intensity, Δintensity, pitch, Δpitch])"
        );
        // Normalised log-intensity and log-F0 are about 0.5–2 in speech: the live track
        // agrees on average to a few hundredths.
        assert!(mean[0] < 0.02 && mean[2] < 0.05, "{file}: {mean:?}");
        // The MFCC part is exact.
        if first > 0 {
            for (k, row) in got.chunks(dims).enumerate() {
                for (c, v) in row[..first].iter().enumerate() {
                    assert_eq!(*v, offline.data[[k, c]], "{file}: MFCC {c} of frame {k}");
                }
            }
        }
    }
}

#[test]
fn upsampled_and_band_filled_audio_keeps_the_frame_count() {
    let audio = speech("arctic/arctic_a0007.wav");
    let config = preset("trinity-demo").unwrap(); // 44.1 kHz
    let offline = extract(&audio, &config).unwrap();
    for band_fill in [false, true] {
        let options = LiveOptions {
            band_fill,
            ..LiveOptions::default()
        };
        let got = live(&audio, &config, 1_600, &options);
        assert_eq!(got.len() / config.dims(), offline.frames());
        assert!(got.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn short_and_bad_input_fail_as_offline() {
    let config = preset("mfcc+prosody").unwrap();
    // 10 ms: shorter than a pitch window, offline and live.
    let short = Audio::new(vec![0.1; 160], 16_000);
    assert!(matches!(
        extract(&short, &config),
        Err(FeatureError::TooShort { .. })
    ));
    let mut x = LiveExtractor::new(&config, 16_000, &LiveOptions::default()).unwrap();
    let mut rows = Vec::new();
    assert_eq!(x.push(&short.samples, &mut rows).unwrap(), 0);
    assert!(matches!(
        x.finish(&mut rows),
        Err(FeatureError::TooShort { .. })
    ));
    // After the end.
    assert!(matches!(
        x.push(&[0.0], &mut rows),
        Err(FeatureError::Ended)
    ));
    // Nothing at all.
    let mut x = LiveExtractor::new(&config, 16_000, &LiveOptions::default()).unwrap();
    assert!(matches!(
        x.finish(&mut rows),
        Err(FeatureError::TooShort { .. })
    ));
    // A NaN, counted from the first sample of the stream.
    let mut x = LiveExtractor::new(&config, 16_000, &LiveOptions::default()).unwrap();
    x.push(&[0.0; 100], &mut rows).unwrap();
    let err = x.push(&[0.0, f32::NAN], &mut rows).unwrap_err();
    assert!(
        matches!(err, FeatureError::NonFiniteSamples { index: 101 }),
        "{err}"
    );
    // Timings that are not durations.
    let bad = LiveOptions {
        margin_s: f64::NAN,
        ..LiveOptions::default()
    };
    assert!(matches!(
        LiveExtractor::new(&config, 16_000, &bad),
        Err(FeatureError::Config(_))
    ));
    assert!(matches!(
        LiveExtractor::new(&config, 0, &LiveOptions::default()),
        Err(FeatureError::BadSampleRate { .. })
    ));
}
