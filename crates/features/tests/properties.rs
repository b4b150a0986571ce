//! Property tests (proptest): pooling frame counts and block means, audio resampling keeps the
//! duration, deltas of a linear ramp are its slope.

use gesture_features::config::{PoolMode, Pooling};
use gesture_features::deltas::delta;
use gesture_features::pool::{pool, pooled_len};
use gesture_features::resample::resample;
use gesture_features::Audio;
use ndarray::Array2;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn pooling_gives_a_frame_per_started_block(
        n in 0usize..400,
        factor in 1usize..12,
        dims in 1usize..4,
        decimate in any::<bool>(),
    ) {
        let mode = if decimate { PoolMode::Decimate } else { PoolMode::Mean };
        let pooling = Pooling { mode, factor };
        let frames = Array2::from_shape_fn((n, dims), |(i, d)| (i * 7 + d) as f64);
        let out = pool(&frames, pooling);
        prop_assert_eq!(out.nrows(), n.div_ceil(factor));
        prop_assert_eq!(out.nrows(), pooled_len(n, pooling));
        for (k, row) in out.rows().into_iter().enumerate() {
            let lo = k * factor;
            let hi = (lo + factor).min(n);
            for d in 0..dims {
                let want = if decimate {
                    frames[(lo, d)]
                } else {
                    (lo..hi).map(|i| frames[(i, d)]).sum::<f64>() / (hi - lo) as f64
                };
                prop_assert!((row[d] - want).abs() < 1e-9, "block {k}: {} vs {want}", row[d]);
            }
        }
    }

    #[test]
    fn resampling_audio_keeps_the_duration(
        seconds in 0.05..3.0f64,
        from in prop_oneof![Just(8000u32), Just(16000), Just(22050), Just(44100), Just(48000)],
        to in prop_oneof![Just(16000u32), Just(44100), Just(48000)],
    ) {
        let n = (seconds * from as f64).round() as usize;
        let samples: Vec<f32> = (0..n).map(|i| (i as f32 * 0.01).sin() * 0.3).collect();
        let out = resample(&Audio::new(samples, from), to).expect("resample");
        prop_assert_eq!(out.sample_rate, to);
        let want = n as f64 * to as f64 / from as f64;
        prop_assert!((out.samples.len() as f64 - want).abs() <= 1.0,
                     "{} samples, want {want}", out.samples.len());
        prop_assert!(out.samples.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn deltas_of_a_ramp_are_its_slope_away_from_the_edges(
        n in 5usize..200,
        width in 1usize..4,
        slope in -10.0..10.0f64,
        start in -50.0..50.0f64,
    ) {
        let ramp = Array2::from_shape_fn((n, 1), |(i, _)| start + slope * i as f64);
        let d = delta(&ramp, width);
        prop_assert_eq!(d.dim(), (n, 1));
        for i in width..n.saturating_sub(width) {
            prop_assert!((d[(i, 0)] - slope).abs() < 1e-9, "frame {i}: {}", d[(i, 0)]);
        }
    }
}
