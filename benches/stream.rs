//! The CPU cost of a live stream against offline generation of the same speech, on one core:
//! the Trinity clip (20 s, 44.1 kHz) through the shipped model, fed to a [`Stream`] in 100 ms
//! pieces as a WebSocket client sends it, beside `Generator::generate` of the whole clip and
//! beside the stream's live features alone. Divide a figure by 20 s for the share of a core
//! one real-time stream takes.

use criterion::{criterion_group, criterion_main, Criterion};
use gesture::core::{Bundle, GenerateOptions, Generator, Stream};
use gesture::features::{decode_file, LiveExtractor, LiveOptions};
use std::path::PathBuf;

fn bench(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let generator =
        Generator::new(Bundle::load(root.join("models/default")).expect("models/default"));
    let audio = decode_file(root.join("../shared/data/speech/trinity/audio3_20sec.wav"))
        .expect("the Trinity clip in ../shared/data");
    let piece = audio.sample_rate as usize / 10;
    let raw = GenerateOptions {
        raw: true,
        ..GenerateOptions::default()
    };

    let mut g = c.benchmark_group("trinity_20s");
    g.sample_size(10);
    g.bench_function("offline_generate", |b| {
        b.iter(|| generator.generate(&audio, &raw).expect("runs"))
    });
    g.bench_function("stream_100ms_pieces", |b| {
        b.iter(|| {
            let mut s = Stream::new(&generator, audio.sample_rate).expect("stream");
            let mut frames = 0;
            for p in audio.samples.chunks(piece) {
                frames += s.push(p).expect("push").nrows();
            }
            frames + s.finish().expect("finish").nrows()
        })
    });
    g.bench_function("stream_features_only", |b| {
        let config = &generator.bundle().manifest().features;
        b.iter(|| {
            let mut x = LiveExtractor::new(config, audio.sample_rate, &LiveOptions::default())
                .expect("plans");
            let mut rows = Vec::new();
            for p in audio.samples.chunks(piece) {
                x.push(p, &mut rows).expect("push");
            }
            x.finish(&mut rows).expect("finish");
            rows.len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
