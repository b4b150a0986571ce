//! Feature-extraction throughput on 60 s of real speech (the ZEGGS take, 16 kHz): MFCC,
//! spectrogram and prosody at the paper's settings, and the `mfcc+prosody` set end to end.
//! `benches/reference_timing.py` times the Python references on the same audio.
//!
//! Then the streaming case: the features of a 2.5 s stretch, as a stream recomputes them every
//! 0.2 s, by `extract()` (planning everything per call) and by one reused `Extractor`, and what
//! planning an `Extractor` costs alone.
//!
//! Last, the noise floor `generate` adds above 8 kHz to upsampled 16 kHz speech: the held-out BEAT
//! recording at the model's 44.1 kHz (2.73 M samples), on one thread and on two.

use criterion::{criterion_group, criterion_main, Criterion};
use gesture::features::bandfill::{fill_empty_band, DEFAULT_LEVEL_DB};
use gesture::features::resample::resample;
use gesture::features::{decode_file, extract, preset, Audio, Extractor};
use std::path::PathBuf;

fn minute_of_speech() -> Audio {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/paired/zeggs/067_Speech_2_x_1_0.wav");
    let mut audio = decode_file(&path).expect("the ZEGGS take in ../shared/data");
    audio.samples.truncate(60 * audio.sample_rate as usize);
    audio
}

fn bench(c: &mut Criterion) {
    let audio = minute_of_speech();
    let mut g = c.benchmark_group("features_60s_speech");
    g.sample_size(10);
    for name in ["mfcc", "spectrogram", "prosody", "mfcc+prosody"] {
        let cfg = preset(name).expect("a known preset");
        g.bench_function(name, |b| {
            b.iter(|| extract(&audio, &cfg).expect("features"))
        });
    }
    g.finish();

    let stretch = Audio::new(
        audio.samples[..5 * audio.sample_rate as usize / 2].to_vec(),
        audio.sample_rate,
    );
    let mut g = c.benchmark_group("features_2.5s_stretch");
    // mfcc+prosody at the recording's rate; trinity-demo resamples to 44.1 kHz first.
    for name in ["mfcc+prosody", "trinity-demo"] {
        let cfg = preset(name).expect("a known preset");
        g.bench_function(format!("{name}/extract"), |b| {
            b.iter(|| extract(&stretch, &cfg).expect("features"))
        });
        g.bench_function(format!("{name}/plan"), |b| {
            b.iter(|| Extractor::new(&cfg, stretch.sample_rate).expect("a plan"))
        });
        let mut extractor = Extractor::new(&cfg, stretch.sample_rate).expect("a plan");
        g.bench_function(format!("{name}/extractor"), |b| {
            b.iter(|| extractor.extract(&stretch).expect("features"))
        });
    }
    g.finish();

    let beat = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/speech/beat/2_scott_0_103_103.wav");
    let beat = decode_file(&beat).expect("the BEAT recording in ../shared/data");
    let cutoff = beat.sample_rate as f64 / 2.0;
    let upsampled = resample(&beat, 44_100).expect("resampled");
    let mut g = c.benchmark_group("band_floor_beat_44k");
    g.sample_size(10);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        g.bench_function(format!("{threads}_threads"), |b| {
            b.iter_batched_ref(
                || upsampled.samples.clone(),
                |x| pool.install(|| fill_empty_band(x, 44_100, cutoff, DEFAULT_LEVEL_DB)),
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
