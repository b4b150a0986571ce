//! Evaluation benchmark: 45 one-minute sequences (75 joints, 20 fps) of synthetic smooth motion,
//! one predicted system, every figure (APE, MAE, kinematics, histograms + Hellinger, CCA).
//!
//! `cargo bench --bench eval` — 2026-12-13, 2 shared vCPUs (a CI build beside it), release
//! profile: 1.58 s per evaluation; 2.97 s before the CCA's PCA kept only its leading
//! eigenpairs (subspace iteration instead of nalgebra's full 225×225 decomposition) and computed
//! half of the symmetric covariance product.
//! Sequences run in parallel on `available_parallelism` threads.

use criterion::{criterion_group, criterion_main, Criterion};
use gesture_core::eval::{evaluate, EvalOptions, SystemInput};
use gesture_core::Motion;
use ndarray::Array2;

const SEQUENCES: usize = 45;
const FRAMES: usize = 60 * 20;
const JOINTS: usize = 75;

/// Sums of a few sinusoids per coordinate, different per joint and sequence.
fn smooth_motion(seq: usize, phase: f64) -> Array2<f64> {
    Array2::from_shape_fn((FRAMES, JOINTS * 3), |(t, c)| {
        let t = t as f64 / 20.0;
        let k = (c + 7 * seq) as f64;
        10.0 * (0.9 * t + 0.37 * k + phase).sin()
            + 4.0 * (2.3 * t + 0.11 * k).cos()
            + 1.5 * (5.1 * t + 0.05 * k * k).sin()
    })
}

fn sequences(phase: f64) -> Vec<Motion> {
    let names: Vec<String> = (0..JOINTS)
        .map(|j| match j {
            10 => "LeftForeArm".into(),
            11 => "RightForeArm".into(),
            12 => "LeftHand".into(),
            13 => "RightHand".into(),
            _ => format!("Joint{j}"),
        })
        .collect();
    (0..SEQUENCES)
        .map(|i| {
            Motion::new(smooth_motion(i, phase), 20.0)
                .and_then(|m| m.with_names(names.clone()))
                .expect("75 joints, 20 fps")
                .with_name(format!("take{i:02}"))
        })
        .collect()
}

fn bench_eval(c: &mut Criterion) {
    let reference = sequences(0.0);
    let systems = vec![SystemInput {
        name: "model".into(),
        sequences: sequences(0.3),
    }];
    let options = EvalOptions::default();
    let mut group = c.benchmark_group("eval");
    group.sample_size(10);
    group.bench_function("45x1min_75joints_1system", |b| {
        b.iter(|| evaluate(&reference, &systems, &options).map(|r| r.systems.len()))
    });
    group.finish();
}

criterion_group!(benches, bench_eval);
criterion_main!(benches);
