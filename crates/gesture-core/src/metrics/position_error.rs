//! Position errors between a reference and a predicted sequence of the same shape.

use super::kinematics::joint_count;
use super::{MetricsError, Result};
use ndarray::ArrayView2;

fn check_pair(reference: ArrayView2<'_, f64>, predicted: ArrayView2<'_, f64>) -> Result<usize> {
    if reference.dim() != predicted.dim() {
        return Err(MetricsError::ShapeMismatch {
            left: reference.dim(),
            right: predicted.dim(),
        });
    }
    if reference.nrows() == 0 {
        return Err(MetricsError::TooFewFrames {
            what: "a position error",
            needed: 1,
            got: 0,
        });
    }
    joint_count(reference)
}

/// APE: mean over frames and joints of the Euclidean distance `‖g_kt − ĝ_kt‖₂` (cm).
pub(crate) fn average_position_error(
    reference: ArrayView2<'_, f64>,
    predicted: ArrayView2<'_, f64>,
) -> Result<f64> {
    let joints = check_pair(reference, predicted)?;
    let mut sum = 0.0;
    for (r, p) in reference.rows().into_iter().zip(predicted.rows()) {
        for j in 0..joints {
            let dx = r[3 * j] - p[3 * j];
            let dy = r[3 * j + 1] - p[3 * j + 1];
            let dz = r[3 * j + 2] - p[3 * j + 2];
            sum += (dx * dx + dy * dy + dz * dz).sqrt();
        }
    }
    Ok(sum / (reference.nrows() * joints) as f64)
}

/// MAE per coordinate `[x, y, z]`: mean over frames and joints of `|g − ĝ|` of that coordinate (cm).
/// Their mean is the GENEA tools' single MAE figure.
pub(crate) fn mean_absolute_error(
    reference: ArrayView2<'_, f64>,
    predicted: ArrayView2<'_, f64>,
) -> Result<[f64; 3]> {
    let joints = check_pair(reference, predicted)?;
    let mut sum = [0.0; 3];
    for (r, p) in reference.rows().into_iter().zip(predicted.rows()) {
        for (c, (a, b)) in r.iter().zip(p.iter()).enumerate() {
            sum[c % 3] += (a - b).abs();
        }
    }
    let n = (reference.nrows() * joints) as f64;
    Ok(sum.map(|s| s / n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    #[test]
    fn constant_offset_gives_its_length() {
        let r = Array2::from_shape_fn((20, 6), |(t, c)| (t * c) as f64 * 0.1);
        // shift every joint by (1, 2, 2): distance 3 cm.
        let p = Array2::from_shape_fn((20, 6), |(t, c)| {
            r[(t, c)] + [1.0, 2.0, 2.0][c % 3] * if c >= 3 { -1.0 } else { 1.0 }
        });
        let ape = average_position_error(r.view(), p.view()).expect("ape");
        assert!((ape - 3.0).abs() < 1e-12, "ape {ape}");
        let mae = mean_absolute_error(r.view(), p.view()).expect("mae");
        for (m, e) in mae.iter().zip([1.0, 2.0, 2.0]) {
            assert!((m - e).abs() < 1e-12);
        }
        assert_eq!(
            average_position_error(r.view(), r.view()).expect("ape"),
            0.0
        );
    }

    #[test]
    fn shape_mismatch_is_an_error() {
        let r = Array2::<f64>::zeros((5, 6));
        let p = Array2::<f64>::zeros((4, 6));
        assert!(matches!(
            average_position_error(r.view(), p.view()),
            Err(MetricsError::ShapeMismatch { .. })
        ));
    }
}
