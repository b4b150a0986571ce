//! Motion benchmarks: forward kinematics of one minute of 75-joint motion (the ZEGGS take,
//! 1800 frames at 30 fps, 96 nodes with end sites), resampling it to 20 fps (positions
//! linearly, or the take's rotations by slerp), and writing it
//! back as BVH from positions. Needs `../shared/data`.
//!
//! `cargo bench --bench motion -- --warm-up-time 1 --measurement-time 3`, 2026-12-13, shared
//! 2-core VM with a CI build beside it: fk_zeggs_1min_75_joints 12.2 ms,
//! resample_zeggs_1min_30_to_20fps 1.0 ms, resample_take_zeggs_1min_30_to_20fps_slerp 21.6 ms,
//! positions_to_bvh_zeggs_1min 46.6 ms.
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
}

criterion_group!(benches, bench_motion);
criterion_main!(benches);
