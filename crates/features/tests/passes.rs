//! Features computed in two passes over a source, holding only a window of the signal, equal the
//! features of the whole signal in memory bit for bit: for every preset, at 16, 44.1 and 48 kHz,
//! in chunks of awkward sizes, decoded from the file on every pass or replayed from memory.

use gesture_features::bandfill::{fill_empty_band, BandFilled, DEFAULT_LEVEL_DB};
use gesture_features::resample::{resample, Resampled};
use gesture_features::source::{AudioSource, SignalInfo, Sink, Source};
use gesture_features::{
    decode_file, extract, extract_from, preset, Audio, AudioLimits, FeatureConfig, FileSource,
};
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    assert!(p.exists(), "{} is missing", p.display());
    p
}

const PRESETS: [&str; 8] = [
    "mfcc",
    "spectrogram",
    "prosody",
    "mfcc+prosody",
    "spectrogram+prosody",
    "mfcc+spectrogram",
    "all",
    "trinity-demo",
];

/// `config` without its rate: the analysis runs at the recording's own rate.
fn at_own_rate(mut config: FeatureConfig) -> FeatureConfig {
    config.sample_rate = None;
    config
}

#[test]
fn every_preset_in_passes_equals_the_whole_signal() {
    // 4 s at 16 kHz, 1.4 s at 48 kHz, 20 s of stereo at 44.1 kHz.
    for file in [
        "speech/arctic/arctic_a0007.wav",
        "speech/alsa/Front_Center.wav",
        "speech/trinity/audio3_20sec.wav",
    ] {
        let audio = decode_file(data(file)).unwrap();
        for name in PRESETS {
            let config = preset(name).unwrap();
            let whole = extract(&audio, &config).unwrap();
            for chunk in [4093, 1 << 16] {
                let mut src = AudioSource::with_chunk(&audio, chunk);
                let (got, info) = extract_from(&mut src, &config).unwrap();
                assert_eq!(got, whole, "{file}, {name}, chunks of {chunk}");
                assert_eq!(info.source_rate, audio.sample_rate);
                assert_eq!(info.sample_rate, config.sample_rate.unwrap());
            }
        }
        println!("{file}: {} presets bit-identical in passes", PRESETS.len());
    }
}

#[test]
fn passes_at_the_recordings_own_rate_equal_the_whole_signal() {
    // Resampling aside: the mel frames' reflected ends at 48 kHz, and Praat's analyses at 16 kHz
    // on a minute of speech (its peak, grid and path over 11 000 frames).
    for (file, names) in [
        ("speech/alsa/Front_Center.wav", &PRESETS[..]),
        ("speech/beat/2_scott_0_103_103.wav", &["all"][..]),
    ] {
        let audio = decode_file(data(file)).unwrap();
        for name in names {
            let config = at_own_rate(preset(name).unwrap());
            let whole = match extract(&audio, &config) {
                Ok(f) => f,
                // Some presets' hops are not whole samples at this rate: both must say so.
                Err(e) => {
                    let mut src = AudioSource::new(&audio);
                    let streamed = extract_from(&mut src, &config).unwrap_err();
                    assert_eq!(streamed.to_string(), e.to_string());
                    continue;
                }
            };
            let mut src = AudioSource::with_chunk(&audio, 10_007);
            let (got, _) = extract_from(&mut src, &config).unwrap();
            assert_eq!(got, whole, "{file}, {name}");
        }
    }
}

#[test]
fn hops_longer_than_the_window_skip_samples_no_frame_reads() {
    // MFCC windows of 10 ms every 50 ms: most samples are read by no frame, and a frame can
    // start beyond everything a chunk brought.
    use gesture_features::config::{FeatureBlock, Pooling};
    let audio = decode_file(data("speech/alsa/Front_Center.wav")).unwrap();
    let FeatureBlock::Mfcc(mut c) = gesture_features::presets::paper_mfcc() else {
        unreachable!("an MFCC preset")
    };
    (c.winlen, c.winstep, c.pool) = (0.01, 0.05, Pooling::NONE);
    let config = FeatureConfig {
        sample_rate: None,
        fps: 20.0,
        blocks: vec![FeatureBlock::Mfcc(c)],
    };
    let whole = extract(&audio, &config).unwrap();
    for chunk in [1000, 2400, 2401, 4093] {
        let (got, _) = extract_from(&mut AudioSource::with_chunk(&audio, chunk), &config).unwrap();
        assert_eq!(got, whole, "chunks of {chunk}");
    }
}

#[test]
fn a_file_decoded_on_every_pass_gives_the_same_features() {
    let path = data("paired/zeggs/067_Speech_2_x_1_0.wav");
    let audio = decode_file(&path).unwrap();
    let config = preset("trinity-demo").unwrap();
    let whole = extract(&audio, &config).unwrap();
    let mut file = FileSource::new(&path, &AudioLimits::DEFAULT).with_memory(0);
    let (got, info) = extract_from(&mut file, &config).unwrap();
    assert_eq!(got, whole);
    assert_eq!(file.decodes(), 2);
    assert_eq!((info.source_rate, info.sample_rate), (16_000, 44_100));
    // A short file is decoded once and replayed.
    let mut kept = FileSource::new(&path, &AudioLimits::DEFAULT);
    let (again, _) = extract_from(&mut kept, &config).unwrap();
    assert_eq!(again, whole);
    assert_eq!(kept.decodes(), 1);
    println!(
        "69 s at 16 kHz → 44.1 kHz: {} frames equal; decoded twice / once",
        got.frames()
    );
}

#[test]
fn band_filled_passes_equal_filling_the_whole_signal() {
    // The shipped model's path for 16 kHz speech: upsample, add the floor, analyse.
    let path = data("speech/arctic/arctic_a0007.wav");
    let audio = decode_file(&path).unwrap();
    let config = preset("trinity-demo").unwrap();
    let mut up = resample(&audio, 44_100).unwrap();
    fill_empty_band(&mut up.samples, 44_100, 8000.0, DEFAULT_LEVEL_DB);
    let whole = extract(&up, &config).unwrap();
    let file = FileSource::new(&path, &AudioLimits::DEFAULT).with_memory(0);
    let mut filled = BandFilled::new(Resampled::new(file, 44_100), DEFAULT_LEVEL_DB).unwrap();
    assert!(filled.fills());
    let (got, _) = extract_from(&mut filled, &config).unwrap();
    assert_eq!(got, whole);
    // The planning pass counted the signal: the features need one pass more, not two.
    assert_eq!(filled.inner().inner().decodes(), 2);
    // At the model's rate already there is nothing to fill.
    let trinity = FileSource::new(
        data("speech/trinity/audio3_20sec.wav"),
        &AudioLimits::DEFAULT,
    );
    let same = BandFilled::new(Resampled::new(trinity, 44_100), DEFAULT_LEVEL_DB).unwrap();
    assert!(!same.fills());
}

/// A signal already at 44.1 kHz from a 16 kHz recording, handed over in awkward chunks.
struct Upsampled(Vec<f32>);

impl Source for Upsampled {
    fn pass(&mut self, sink: &mut dyn Sink) -> gesture_features::Result<()> {
        sink.begin(SignalInfo {
            sample_rate: 44_100,
            source_rate: 16_000,
            source_channels: 1,
            frames_hint: self.0.len(),
        })?;
        for piece in self.0.chunks(10_007) {
            sink.push(piece)?;
        }
        Ok(())
    }

    fn memory(&self) -> usize {
        0
    }
}

#[test]
fn an_infinity_the_floor_makes_is_found_as_a_survey_would_find_it() {
    // Speech with a stretch at the edge of f32's range: finite as it comes, but the floor added
    // to it overflows to infinities, which the planning pass never saw.
    let audio = decode_file(data("speech/arctic/arctic_a0007.wav")).unwrap();
    let mut x = resample(&audio, 44_100).unwrap().samples;
    for v in &mut x[60_000..60_500] {
        *v = 0.999 * f32::MAX;
    }
    let mut whole = x.clone();
    fill_empty_band(&mut whole, 44_100, 8000.0, DEFAULT_LEVEL_DB);
    let first = whole.iter().position(|v| !v.is_finite());
    assert!(first.is_some_and(|i| i >= 60_000), "{first:?}");
    assert!(x.iter().all(|v| v.is_finite()));
    let whole = Audio::new(whole, 44_100);
    // Every block refuses it, as the whole-signal path does: Praat's, and MFCCs too (here the
    // model's, at 44.1 kHz, and the 16 kHz preset's, whose resampler refuses it).
    let mut mfcc_only = preset("trinity-demo").unwrap();
    mfcc_only
        .blocks
        .retain(|b| matches!(b, gesture_features::config::FeatureBlock::Mfcc(_)));
    let configs = [
        ("trinity-demo", preset("trinity-demo").unwrap()),
        ("prosody", preset("prosody").unwrap()),
        ("mfcc", preset("mfcc").unwrap()),
        ("trinity-demo's MFCCs", mfcc_only),
    ];
    for (name, config) in configs {
        let mut filled = BandFilled::new(Upsampled(x.clone()), DEFAULT_LEVEL_DB).unwrap();
        let expected = extract(&whole, &config).unwrap_err();
        let got = extract_from(&mut filled, &config).unwrap_err();
        assert_eq!(got.to_string(), expected.to_string(), "{name}");
    }
}

#[test]
fn a_non_finite_sample_is_refused_whatever_the_blocks() {
    // A source at the analysis rate, no floor: the survey finds it, for MFCCs as for Praat.
    let audio = decode_file(data("speech/arctic/arctic_a0007.wav")).unwrap();
    let mut x = audio.samples.clone();
    x[12_345] = f32::NAN;
    let bad = Audio::new(x, audio.sample_rate);
    for name in ["mfcc", "prosody", "mfcc+prosody"] {
        let config = at_own_rate(preset(name).unwrap());
        let expected = extract(&bad, &config).unwrap_err();
        let got = extract_from(&mut AudioSource::with_chunk(&bad, 4093), &config).unwrap_err();
        assert_eq!(got.to_string(), expected.to_string(), "{name}");
        assert!(got.to_string().contains("12345"), "{name}: {got}");
    }
}

/// Gives a different signal on its second pass.
struct Shrinking {
    audio: Audio,
    passes: usize,
    /// What the stages reading it may keep ([`Source::memory`]).
    memory: usize,
}

impl Source for Shrinking {
    fn pass(&mut self, sink: &mut dyn Sink) -> gesture_features::Result<()> {
        self.passes += 1;
        let n = self.audio.samples.len() - if self.passes > 1 { 100 } else { 0 };
        sink.begin(SignalInfo {
            sample_rate: self.audio.sample_rate,
            source_rate: self.audio.sample_rate,
            source_channels: 1,
            frames_hint: n,
        })?;
        sink.push(&self.audio.samples[..n])
    }

    fn memory(&self) -> usize {
        self.memory
    }
}

#[test]
fn a_source_that_changes_between_passes_is_an_error() {
    let audio = decode_file(data("speech/arctic/arctic_a0009.wav")).unwrap();
    // Read on every pass, as a recording too long to keep is.
    let mut src = Shrinking {
        audio: audio.clone(),
        passes: 0,
        memory: 0,
    };
    let e = extract_from(&mut src, &preset("mfcc").unwrap()).unwrap_err();
    assert!(e.to_string().contains("changed between passes"), "{e}");
    // A short one is read once and kept for the second pass.
    let mut short = Shrinking {
        audio,
        passes: 0,
        memory: usize::MAX,
    };
    extract_from(&mut short, &preset("mfcc").unwrap()).unwrap();
    assert_eq!(short.passes, 1);
    let nothing = Audio::new(Vec::new(), 16_000);
    let mut empty = AudioSource::new(&nothing);
    let e = extract_from(&mut empty, &preset("mfcc").unwrap()).unwrap_err();
    assert!(e.to_string().contains("no samples"), "{e}");
}
