//! Feature-extraction throughput on 60 s of real speech (the ZEGGS take, 16 kHz): MFCC,
//! spectrogram and prosody at the paper's settings, and the `mfcc+prosody` set end to end.
//! `benches/reference_timing.py` times the Python references on the same audio.

use criterion::{criterion_group, criterion_main, Criterion};
use gesture::features::{decode_file, extract, preset, Audio};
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
