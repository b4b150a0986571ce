//! Uniform resampling in time (e.g. 30, 60, 120 or 120.005 fps to 20 fps).
//!
//! Output frame `k` lies at time `k / fps_out` and is the linear interpolation of the two input
//! frames around `k·fps_in/fps_out` (positions interpolate linearly; Euler angles would not, so
//! resample after forward kinematics). The output holds every `k` with
//! `k/fps_out ≤ (n_in − 1)/fps_in`, tested with a tolerance of 1e-6 output frames so that
//! rounding in frame times (0.0333333 s) does not drop the last frame.

use crate::fk::Positions;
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
        let s = k as f64 * fps_in / fps_out;
        let i0 = (s.floor() as usize).min(n_in - 1);
        let frac = (s - i0 as f64).clamp(0.0, 1.0);
        if i0 + 1 >= n_in || frac == 0.0 {
            row.assign(&data.row(i0));
        } else {
            let a = data.row(i0);
            let b = data.row(i0 + 1);
            for ((o, &x), &y) in row.iter_mut().zip(a).zip(b) {
                *o = x + frac * (y - x);
            }
        }
    }
    Ok(out)
}

/// Resamples positions to `fps_out`.
pub fn resample(positions: &Positions, fps_out: f64) -> Result<Positions, ResampleError> {
    Ok(Positions {
        fps: fps_out,
        joint_names: positions.joint_names.clone(),
        data: resample_rows(positions.data.view(), positions.fps, fps_out)?,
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
    fn odd_ratio_interpolates() {
        let data = array![[0.0], [1.0], [2.0], [3.0]];
        let out = resample_rows(data.view(), 24.0, 20.0).unwrap();
        // (4-1)/24 s = 0.125 s -> k = 0, 1, 2 (0.1 s).
        assert_eq!(out.nrows(), 3);
        assert!((out[[1, 0]] - 1.2).abs() < 1e-12);
        assert!((out[[2, 0]] - 2.4).abs() < 1e-12);
    }
}
