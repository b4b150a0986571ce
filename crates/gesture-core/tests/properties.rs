//! Property tests (proptest): invariants for any input of a kind, beyond the real files —
//! positions → BVH → FK reproduces rigid motion, resampling keeps the duration and linear
//! signals, smoothing leaves constant signals alone.

use gesture_core::bvh::Bvh;
use gesture_core::fk::forward_kinematics;
use gesture_core::postprocess::{OneEuroParams, Smoothing};
use gesture_core::resample::{output_frames, resample_rows, resample_take, FRAME_EPSILON};
use gesture_core::retarget::positions_to_bvh;
use gesture_core::skeleton::{Channel, Joint, Skeleton};
use gesture_core::Motion;
use ndarray::{Array2, ArrayView2};
use proptest::collection::vec;
use proptest::prelude::*;

/// Parents of a small skeleton with a chain and a branch (joint 1 has two children).
const PARENTS: [Option<usize>; 7] = [None, Some(0), Some(1), Some(2), Some(1), Some(4), Some(5)];
const ROTATIONS: [Channel; 3] = [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];

fn skeleton(offsets: &[[f64; 3]]) -> Skeleton {
    let joints = PARENTS
        .iter()
        .zip(offsets)
        .enumerate()
        .map(|(i, (&parent, &offset))| {
            let mut channels = Vec::new();
            if parent.is_none() {
                channels.extend([Channel::Xposition, Channel::Yposition, Channel::Zposition]);
            }
            channels.extend(ROTATIONS);
            Joint {
                name: format!("j{i}"),
                parent,
                offset: if parent.is_none() { [0.0; 3] } else { offset },
                channels,
                end_site: false,
            }
        })
        .collect();
    Skeleton::new(joints).expect("valid skeleton")
}

/// A bone offset of length 5–20 in a random direction.
fn offset() -> impl Strategy<Value = [f64; 3]> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, 5.0..20.0f64).prop_filter_map(
        "direction too short",
        |(x, y, z, len)| {
            let n = (x * x + y * y + z * z).sqrt();
            (n > 0.1).then(|| [x / n * len, y / n * len, z / n * len])
        },
    )
}

/// Channel values of `frames` frames: root translation and every joint's three angles.
fn motion(frames: std::ops::Range<usize>) -> impl Strategy<Value = Vec<Vec<f64>>> {
    vec(vec(-170.0..170.0f64, 3 + 3 * PARENTS.len()), frames)
}

fn take(offsets: &[[f64; 3]], rows: &[Vec<f64>], fps: f64) -> Bvh {
    let skeleton = skeleton(offsets);
    let channels = skeleton.channel_count();
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Bvh {
        skeleton,
        frame_time: 1.0 / fps,
        motion: Array2::from_shape_vec((rows.len(), channels), flat).expect("shape"),
    }
}

fn max_abs_diff(a: &ArrayView2<f64>, b: &ArrayView2<f64>) -> f64 {
    (a - b).iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn positions_to_bvh_then_fk_reproduces_rigid_motion(
        offsets in vec(offset(), PARENTS.len()),
        rows in motion(1..6),
    ) {
        let b = take(&offsets, &rows, 30.0);
        let p = forward_kinematics(&b).expect("fk");
        let written = positions_to_bvh(&b.skeleton, &p).expect("positions -> bvh");
        let back = forward_kinematics(&written).expect("fk of the written take");
        let err = max_abs_diff(&p.rows(), &back.rows());
        prop_assert!(err < 1e-6, "round trip error {err} cm");
    }

    #[test]
    fn slerp_resampling_keeps_bones_rigid(
        offsets in vec(offset(), PARENTS.len()),
        rows in motion(2..8),
        fps in prop_oneof![Just(24.0), Just(30.0), Just(60.0), Just(120.005), 10.0..240.0f64],
    ) {
        let b = take(&offsets, &rows, fps);
        let p = forward_kinematics(&resample_take(&b, 20.0).expect("resample")).expect("fk");
        for (j, parent) in PARENTS.iter().enumerate() {
            let Some(parent) = *parent else { continue };
            let rest = offsets[j].iter().map(|v| v * v).sum::<f64>().sqrt();
            for row in p.rows().rows() {
                let len = (0..3)
                    .map(|a| (row[3 * j + a] - row[3 * parent + a]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                prop_assert!((len - rest).abs() < 1e-9 * rest, "bone {j}: {len} vs {rest}");
            }
        }
    }

    #[test]
    fn resampling_keeps_the_duration(
        n_in in 1usize..5000,
        fps_in in prop_oneof![Just(24.0), Just(30.0), Just(60.0), Just(120.005), 1.0..500.0f64],
        fps_out in prop_oneof![Just(20.0), 1.0..200.0f64],
    ) {
        let n_out = output_frames(n_in, fps_in, fps_out).expect("frames");
        let span_in = (n_in - 1) as f64 / fps_in;
        // The last output frame lies within the input, and one more would not.
        prop_assert!((n_out - 1) as f64 / fps_out <= span_in + FRAME_EPSILON / fps_out);
        prop_assert!(n_out as f64 / fps_out > span_in - FRAME_EPSILON / fps_out);
    }

    #[test]
    fn resampling_reproduces_linear_signals(
        n_in in 2usize..400,
        fps_in in 5.0..240.0f64,
        slope in -50.0..50.0f64,
        start in -100.0..100.0f64,
    ) {
        let data = Array2::from_shape_fn((n_in, 1), |(i, _)| start + slope * i as f64 / fps_in);
        let out = resample_rows(data.view(), fps_in, 20.0).expect("resample");
        for (k, v) in out.column(0).iter().enumerate() {
            let want = start + slope * k as f64 / 20.0;
            prop_assert!((v - want).abs() < 1e-9 * (1.0 + want.abs()), "frame {k}: {v} vs {want}");
        }
    }

    #[test]
    fn smoothing_leaves_constant_signals_alone(
        frames in 1usize..80,
        cols in 1usize..5,
        value in -1000.0..1000.0f64,
        half in 0usize..8,
        order in 0usize..6,
        euro in (1.0..120.0f64, 0.01..5.0f64, 0.0..2.0f64, 0.1..5.0f64),
    ) {
        let window = 2 * half + 1;
        let filters = [
            Smoothing::None,
            Smoothing::MovingAverage { window },
            Smoothing::Savgol { window: window.max(order + 1) | 1, order },
            Smoothing::OneEuro(OneEuroParams {
                freq: euro.0,
                min_cutoff: euro.1,
                beta: euro.2,
                d_cutoff: euro.3,
            }),
        ];
        for filter in filters {
            let mut data = Array2::from_elem((frames, cols), value);
            match filter.apply(&mut data) {
                Ok(()) => {
                    let worst = data.iter().fold(0.0f64, |m, v| m.max((v - value).abs()));
                    prop_assert!(worst <= 1e-9 * (1.0 + value.abs()), "{filter:?}: off by {worst}");
                }
                // Refusals must be errors about the parameters (e.g. a window longer than the
                // sequence), never a panic or a changed signal.
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
        }
    }
}

#[test]
fn positions_need_their_joints() {
    // Not a property, but the round trip above relies on matching names: a missing one is
    // an error, not a silent zero.
    let offsets = [[0.0, 10.0, 0.0]; 7];
    let b = take(&offsets, &[vec![0.0; 24]], 30.0);
    let p: Motion = forward_kinematics(&b).expect("fk");
    let mut names = p.names().expect("named").to_vec();
    names[3] = "elsewhere".into();
    let p = p.with_names(names).expect("as many names");
    assert!(positions_to_bvh(&b.skeleton, &p).is_err());
}
