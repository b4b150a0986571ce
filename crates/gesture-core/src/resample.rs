//! Uniform resampling in time (e.g. 30, 60, 120 or 120.005 fps to 20 fps).
//!
//! Output frame `k` lies at time `k / fps_out`, between the two input frames around
//! `k·fps_in/fps_out`. Two ways to fill it:
//! - [`resample_take`] (the default of `gesture-cli motion`) interpolates a BVH take in its
//!   channels: each joint's rotation by spherical linear interpolation (slerp) of its
//!   quaternion, translations linearly. FK of the result keeps every bone at its rest length.
//! - [`resample`] interpolates global positions linearly. Cheaper, but a bone that turns
//!   between two capture frames is shortened (the chord of its arc).
//!
//! The output holds every `k` with `k/fps_out ≤ (n_in − 1)/fps_in`, tested with a tolerance of
//! 1e-6 output frames so that rounding in frame times (0.0333333 s) does not drop the last frame.

use crate::bvh::Bvh;
use crate::rotation::{self, Mat3};
use crate::skeleton::Channel;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use ndarray::{Array2, ArrayView2};
use thiserror::Error;

/// Tolerance, in output frames, of the last-frame test.
pub const FRAME_EPSILON: f64 = 1e-6;

/// Errors of resampling.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ResampleError {
    /// A frame rate is not a positive finite number.
    #[error("frame rate must be positive and finite, got {0}")]
    BadRate(f64),
    /// There is nothing to resample.
    #[error("no input frames to resample")]
    Empty,
}

/// Number of output frames for `n_in` input frames: all `k` with `k/fps_out ≤ (n_in−1)/fps_in`.
pub fn output_frames(n_in: usize, fps_in: f64, fps_out: f64) -> Result<usize, ResampleError> {
    check_rate(fps_in)?;
    check_rate(fps_out)?;
    if n_in == 0 {
        return Err(ResampleError::Empty);
    }
    let last = (n_in - 1) as f64 * fps_out / fps_in;
    Ok((last + FRAME_EPSILON).floor() as usize + 1)
}

fn check_rate(r: f64) -> Result<(), ResampleError> {
    if r.is_finite() && r > 0.0 {
        Ok(())
    } else {
        Err(ResampleError::BadRate(r))
    }
}

/// Where output frame `k` falls: the input frame before it and the fraction towards the next
/// (`None` for the fraction when the output frame coincides with an input frame or the end).
fn position(k: usize, n_in: usize, fps_in: f64, fps_out: f64) -> (usize, Option<f64>) {
    let s = k as f64 * fps_in / fps_out;
    let i0 = (s.floor() as usize).min(n_in - 1);
    let frac = (s - i0 as f64).clamp(0.0, 1.0);
    if i0 + 1 >= n_in || frac == 0.0 {
        (i0, None)
    } else {
        (i0, Some(frac))
    }
}

/// Resamples the rows (frames) of `data` from `fps_in` to `fps_out` by linear interpolation.
pub fn resample_rows(
    data: ArrayView2<f64>,
    fps_in: f64,
    fps_out: f64,
) -> Result<Array2<f64>, ResampleError> {
    let n_in = data.nrows();
    let n_out = output_frames(n_in, fps_in, fps_out)?;
    let mut out = Array2::<f64>::zeros((n_out, data.ncols()));
    for (k, mut row) in out.rows_mut().into_iter().enumerate() {
        match position(k, n_in, fps_in, fps_out) {
            (i0, None) => row.assign(&data.row(i0)),
            (i0, Some(frac)) => {
                let a = data.row(i0);
                let b = data.row(i0 + 1);
                for ((o, &x), &y) in row.iter_mut().zip(a).zip(b) {
                    *o = x + frac * (y - x);
                }
            }
        }
    }
    Ok(out)
}

/// A joint's three rotation channels: their columns and axes, in file order.
struct RotationChannels {
    columns: [usize; 3],
    order: [usize; 3],
}

/// The joints whose rotation is three channels about three different axes (every real file);
/// the channels of any other layout are interpolated linearly.
fn rotation_channels(bvh: &Bvh) -> Vec<RotationChannels> {
    let offsets = bvh.skeleton.channel_offsets();
    let mut found = Vec::new();
    for (joint, &first) in bvh.skeleton.joints().iter().zip(&offsets) {
        let rot: Vec<(usize, Channel)> = joint
            .channels
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_rotation())
            .map(|(i, &c)| (first + i, c))
            .collect();
        if let [(c0, a), (c1, b), (c2, c)] = rot[..] {
            let order = [a.axis(), b.axis(), c.axis()];
            if order[0] != order[1] && order[1] != order[2] && order[0] != order[2] {
                found.push(RotationChannels {
                    columns: [c0, c1, c2],
                    order,
                });
            }
        }
    }
    found
}

fn quaternion(m: &Mat3) -> UnitQuaternion<f64> {
    let m = Matrix3::from_fn(|r, c| m[r][c]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

fn matrix(q: &UnitQuaternion<f64>) -> Mat3 {
    let m = q.to_rotation_matrix();
    let m = m.matrix();
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// Slerp between two joint rotations given as Euler angles, on the shorter arc.
fn slerp_euler(order: [usize; 3], a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    let qa = quaternion(&rotation::from_euler(order, a));
    let mut qb = quaternion(&rotation::from_euler(order, b));
    if qa.coords.dot(&qb.coords) < 0.0 {
        qb = UnitQuaternion::new_unchecked(-qb.into_inner());
    }
    // Antipodal quaternions (the only case without a slerp) cannot follow the sign flip.
    let q = qa.try_slerp(&qb, t, 1e-12).unwrap_or(qa);
    rotation::to_euler(order, &matrix(&q))
}

/// Resamples a BVH take to `fps_out` in its channels: rotations by slerp, the rest linearly.
/// Rotation angles of interpolated frames come back in (−180°, 180°]; frames that coincide with
/// input frames are copied unchanged.
pub fn resample_take(bvh: &Bvh, fps_out: f64) -> Result<Bvh, ResampleError> {
    let fps_in = bvh.fps();
    let mut motion = resample_rows(bvh.motion.view(), fps_in, fps_out)?;
    let joints = rotation_channels(bvh);
    let n_in = bvh.motion.nrows();
    for (k, mut row) in motion.rows_mut().into_iter().enumerate() {
        let (i0, Some(frac)) = position(k, n_in, fps_in, fps_out) else {
            continue;
        };
        let (a, b) = (bvh.motion.row(i0), bvh.motion.row(i0 + 1));
        for j in &joints {
            let [c0, c1, c2] = j.columns;
            let angles = slerp_euler(j.order, [a[c0], a[c1], a[c2]], [b[c0], b[c1], b[c2]], frac);
            for (&c, v) in j.columns.iter().zip(angles) {
                row[c] = v;
            }
        }
    }
    Ok(Bvh {
        skeleton: bvh.skeleton.clone(),
        frame_time: 1.0 / fps_out,
        motion,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn integer_ratio_keeps_every_third_frame() {
        let data = Array2::from_shape_fn((10, 2), |(i, j)| (i * 10 + j) as f64);
        let out = resample_rows(data.view(), 60.0, 20.0).unwrap();
        assert_eq!(out.nrows(), 4);
        for k in 0..4 {
            assert_eq!(out.row(k), data.row(3 * k));
        }
    }

    #[test]
    fn slerp_takes_the_short_way_across_the_wrap() {
        // 170° and −170° about z are 20° apart: halfway is 180°, not the 0° of linear angles.
        let mid = slerp_euler([2, 0, 1], [170.0, 0.0, 0.0], [-170.0, 0.0, 0.0], 0.5);
        assert!((mid[0].abs() - 180.0).abs() < 1e-9, "{mid:?}");
        assert!(mid[1].abs() < 1e-9 && mid[2].abs() < 1e-9, "{mid:?}");
        let quarter = slerp_euler([0, 1, 2], [0.0, 0.0, 0.0], [0.0, 90.0, 0.0], 0.25);
        assert!((quarter[1] - 22.5).abs() < 1e-9, "{quarter:?}");
    }

    #[test]
    fn slerp_of_a_general_rotation_lies_on_its_geodesic() {
        // Halfway of identity and R is the rotation whose square is R.
        let (order, b) = ([1, 0, 2], [37.0, -64.0, 121.0]);
        let half = slerp_euler(order, [0.0; 3], b, 0.5);
        let h = rotation::from_euler(order, half);
        let full = rotation::from_euler(order, b);
        let sq = rotation::mul(&h, &h);
        for r in 0..3 {
            for c in 0..3 {
                assert!((sq[r][c] - full[r][c]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn odd_ratio_interpolates() {
        let data = array![[0.0], [1.0], [2.0], [3.0]];
        let out = resample_rows(data.view(), 24.0, 20.0).unwrap();
        // (4-1)/24 s = 0.125 s -> k = 0, 1, 2 (0.1 s).
        assert_eq!(out.nrows(), 3);
        assert!((out[[1, 0]] - 1.2).abs() < 1e-12);
        assert!((out[[2, 0]] - 2.4).abs() < 1e-12);
    }
}
