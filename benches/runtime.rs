//! Runtime benchmarks on the shipped model (the authors' Aud2Repr2Pose, GRU 128, 61-frame
//! windows): per-output-frame cost of shared-window vs naive window-by-window inference, and
//! end-to-end generation (decode excluded) on one minute of real speech.
//! `benches/runtime_vs_onnxruntime.py` compares the paper-size network with onnxruntime.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use gesture::core::{Bundle, Generator};
use gesture::features::decode_file;
use std::path::PathBuf;

fn bench(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let generator =
        Generator::new(Bundle::load(root.join("models/default")).expect("models/default"));
    let mut audio = decode_file(root.join("../shared/data/paired/zeggs/067_Speech_2_x_1_0.wav"))
        .expect("the ZEGGS take in ../shared/data");
    audio.samples.truncate(60 * audio.sample_rate as usize);
    let feats = generator.features(&audio).expect("features").data;
    let frames = feats.nrows() as u64;

    let mut g = c.benchmark_group("speech_network_per_output_frame");
    g.sample_size(10);
    g.throughput(Throughput::Elements(frames));
    for naive in [false, true] {
        let name = if naive { "naive" } else { "shared" };
        g.bench_with_input(BenchmarkId::new(name, frames), &naive, |b, &naive| {
            b.iter(|| generator.network_output(&feats, naive).expect("runs"))
        });
    }
    g.finish();

    let mut g = c.benchmark_group("generate_60s_speech");
    g.sample_size(10);
    g.bench_function("features+networks+postprocess", |b| {
        b.iter(|| {
            let p = generator.positions(&audio).expect("runs");
            generator
                .postprocess(&p, &generator.bundle().manifest().postprocess)
                .expect("post")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
