//! Speed, acceleration and jerk: norms of the 1st/2nd/3rd finite differences of each joint.

use super::unit::{Derivative, TimeBase, Unit};
use super::{MetricsError, Result};
use ndarray::{s, Array2, ArrayView2};

/// Number of joints in a `[frames, joints * 3]` array.
pub(crate) fn joint_count(positions: ArrayView2<'_, f64>) -> Result<usize> {
    let columns = positions.ncols();
    if !columns.is_multiple_of(3) {
        return Err(MetricsError::NotXyz { columns });
    }
    Ok(columns / 3)
}

/// Euclidean norms of the `order`-th finite difference per joint: `[frames - order, joints]`,
/// in cm per frameᵒʳᵈᵉʳ (no fps scaling).
pub(crate) fn difference_norms(
    positions: ArrayView2<'_, f64>,
    order: usize,
) -> Result<Array2<f64>> {
    let joints = joint_count(positions)?;
    let frames = positions.nrows();
    if frames <= order {
        return Err(MetricsError::TooFewFrames {
            what: "a finite difference of this order",
            needed: order + 1,
            got: frames,
        });
    }
    let mut diff = positions.to_owned();
    for _ in 0..order {
        let n = diff.nrows();
        diff = &diff.slice(s![1..n, ..]) - &diff.slice(s![0..n - 1, ..]);
    }
    let mut norms = Array2::zeros((diff.nrows(), joints));
    for (row, mut out) in diff.rows().into_iter().zip(norms.rows_mut()) {
        for (j, o) in out.iter_mut().enumerate() {
            let (x, y, z) = (row[3 * j], row[3 * j + 1], row[3 * j + 2]);
            *o = (x * x + y * y + z * z).sqrt();
        }
    }
    Ok(norms)
}

/// Mean over joints and frames of the norm of `derivative`, in `time_base` units at `fps`.
pub fn mean_derivative_norm(
    positions: ArrayView2<'_, f64>,
    derivative: Derivative,
    time_base: TimeBase,
    fps: f64,
) -> Result<(f64, Unit)> {
    let norms = difference_norms(positions, derivative.order())?;
    let mean = norms.mean().unwrap_or(0.0);
    Ok((
        mean * time_base.scale(derivative, fps),
        time_base.unit(derivative),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One joint moving along `dir` (cm per frame) with position `p(t) = dir * f(t)`.
    fn trajectory(frames: usize, f: impl Fn(f64) -> f64, dir: [f64; 3]) -> Array2<f64> {
        Array2::from_shape_fn((frames, 3), |(t, c)| dir[c] * f(t as f64))
    }

    #[test]
    fn constant_velocity_has_known_speed_and_no_acceleration() {
        // 3-4-0 direction: 5 cm per frame; at 20 fps that is 100 cm/s.
        let p = trajectory(50, |t| t, [3.0, 4.0, 0.0]);
        let (speed, unit) =
            mean_derivative_norm(p.view(), Derivative::Speed, TimeBase::PerSecond, 20.0)
                .expect("speed");
        assert_eq!(unit, Unit::CmPerSecond);
        assert!((speed - 100.0).abs() < 1e-12, "speed {speed}");
        let (speed, unit) =
            mean_derivative_norm(p.view(), Derivative::Speed, TimeBase::PerFrame, 20.0)
                .expect("speed");
        assert_eq!(unit, Unit::CmPerFrame);
        assert!((speed - 5.0).abs() < 1e-12);
        for d in [Derivative::Acceleration, Derivative::Jerk] {
            let (v, _) = mean_derivative_norm(p.view(), d, TimeBase::PerSecond, 20.0).expect("d");
            assert!(v.abs() < 1e-9, "{d:?} {v}");
        }
    }

    #[test]
    fn constant_acceleration_and_cubic_jerk() {
        // p = a t²/2 along x with a = 2 cm/frame²: second difference is exactly a.
        let p = trajectory(30, |t| t * t, [1.0, 0.0, 0.0]);
        let (acc, unit) = mean_derivative_norm(
            p.view(),
            Derivative::Acceleration,
            TimeBase::PerSecond,
            10.0,
        )
        .expect("acc");
        assert_eq!(unit, Unit::CmPerSecond2);
        assert!((acc - 2.0 * 100.0).abs() < 1e-9, "acc {acc}");
        let (jerk, _) = mean_derivative_norm(p.view(), Derivative::Jerk, TimeBase::PerFrame, 10.0)
            .expect("jerk");
        assert!(jerk.abs() < 1e-9);
        // p = t³ along z: third difference is 6.
        let p = trajectory(30, |t| t * t * t, [0.0, 0.0, 1.0]);
        let (jerk, unit) =
            mean_derivative_norm(p.view(), Derivative::Jerk, TimeBase::PerSecond, 2.0)
                .expect("jerk");
        assert_eq!(unit, Unit::CmPerSecond3);
        assert!((jerk - 6.0 * 8.0).abs() < 1e-9, "jerk {jerk}");
    }

    #[test]
    fn averages_over_joints() {
        // joint 0 still, joint 1 at 2 cm/frame: mean 1 cm/frame.
        let p = Array2::from_shape_fn((10, 6), |(t, c)| if c == 4 { 2.0 * t as f64 } else { 1.0 });
        let norms = difference_norms(p.view(), 1).expect("norms");
        assert_eq!(norms.dim(), (9, 2));
        let (speed, _) =
            mean_derivative_norm(p.view(), Derivative::Speed, TimeBase::PerFrame, 20.0)
                .expect("speed");
        assert!((speed - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_shapes() {
        let p = Array2::<f64>::zeros((10, 4));
        assert!(matches!(
            difference_norms(p.view(), 1),
            Err(MetricsError::NotXyz { columns: 4 })
        ));
        let p = Array2::<f64>::zeros((3, 3));
        assert!(matches!(
            difference_norms(p.view(), 3),
            Err(MetricsError::TooFewFrames {
                needed: 4,
                got: 3,
                ..
            })
        ));
    }
}
