//! Motion benchmarks: forward kinematics of one minute of 75-joint motion (the ZEGGS take,
//! 1800 frames at 30 fps, 96 nodes with end sites), resampling it to 20 fps (positions
//! linearly, or the take's rotations by slerp), writing it back as BVH from positions, and
//! the take's BVH text (beside the standard formatter's text of its values, the baseline).
//! Needs `../shared/data`.
//!
//! `cargo bench --bench motion -- --warm-up-time 1 --measurement-time 3`, 2026-12-13, shared
//! 2-core VM with a CI build beside it: fk_zeggs_1min_75_joints 12.2 ms,
//! resample_zeggs_1min_30_to_20fps 1.0 ms, resample_take_zeggs_1min_30_to_20fps_slerp 21.6 ms,
//! positions_to_bvh_zeggs_1min 46.6 ms. 2026-12-25 (`--profile profiling`, busy host):
//! bvh_text_zeggs_1min_one_thread 14.5 ms (14.3-14.8), std_format_zeggs_1min_values 40-45 ms.
use criterion::{criterion_group, criterion_main, Criterion};
use gesture::core::{bvh, fk, resample, retarget};
use std::path::Path;

fn zeggs_minute() -> bvh::Bvh {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/paired/zeggs/067_Speech_2_x_1_0.bvh");
    let mut take = bvh::read_file(&path).unwrap_or_else(|e| panic!("{e}"));
    take.motion = take.motion.slice(ndarray::s![..1800, ..]).to_owned();
    take
}

fn bench_motion(c: &mut Criterion) {
    let take = zeggs_minute();
    let plan = fk::Fk::new(&take.skeleton);
    c.bench_function("fk_zeggs_1min_75_joints", |b| {
        b.iter(|| plan.run(take.motion.view()))
    });
    let positions = fk::forward_kinematics(&take).unwrap_or_else(|e| panic!("{e}"));
    c.bench_function("resample_zeggs_1min_30_to_20fps", |b| {
        b.iter(|| positions.resampled(20.0))
    });
    c.bench_function("resample_take_zeggs_1min_30_to_20fps_slerp", |b| {
        b.iter(|| resample::resample_take(&take, 20.0))
    });
    c.bench_function("positions_to_bvh_zeggs_1min", |b| {
        b.iter(|| retarget::positions_to_bvh(&take.skeleton, &positions))
    });
    // The take's BVH text on one thread (410 400 values), beside the same values through the
    // standard formatter as the writer formatted them before it rounded them itself.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    c.bench_function("bvh_text_zeggs_1min_one_thread", |b| {
        b.iter(|| one.install(|| bvh::to_string(&take)))
    });
    c.bench_function("std_format_zeggs_1min_values", |b| {
        b.iter(|| std_formatted(&take.motion))
    });
}

/// The motion's values as `format!("{v:.d$}")` writes them (`d` as the BVH writer sets it),
/// trailing zeros trimmed, a frame a line.
fn std_formatted(motion: &ndarray::Array2<f64>) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    for row in motion.rows() {
        for (k, &v) in row.iter().enumerate() {
            if k > 0 {
                out.push(' ');
            }
            let decimals = (8 - v.abs().log10().floor() as i32).clamp(6, 20) as usize;
            let from = out.len();
            let _ = write!(out, "{v:.decimals$}");
            let kept = out[from..]
                .trim_end_matches('0')
                .trim_end_matches('.')
                .len();
            out.truncate(from + kept);
        }
        out.push('\n');
    }
    out
}

criterion_group!(benches, bench_motion);
criterion_main!(benches);
