//! `calc_cca.py`'s canonical correlation (`cca.calculate_CCA_score`), computed as scikit-learn
//! computes it.
//!
//! The script keeps the columns whose population standard deviation exceeds 1e-8 and refits
//! `CCA(n_components=1, max_iter=1500)` on the pair it scores: columns centred and divided by their
//! sample standard deviation, then mode-B NIPALS: pseudo-inverses cut at singular values
//! ≤ `max · 1e6 · ε` (`_pinv2_old`), `y_score` started at the first column of `Y`, and the power
//! iteration stopped once the squared change of the normalised `x_weights` is below 1e-6. The
//! value is the Pearson correlation of `X · x_weights` and `Y · y_weights` (the scores
//! `transform` gives, up to positive factors). The iteration is reproduced step for step because
//! it stops early: on 225 columns of motion its answer sits 1e-5 to 1e-4 (relative) below the
//! first canonical correlation it converges to.

use nalgebra::{DMatrix, DVector};
use ndarray::ArrayView2;

/// Columns with a population standard deviation at most this are dropped, as the script does.
pub const CONSTANT_STD: f64 = 1e-8;
/// scikit-learn's iteration limit as `find_CCA_scaling_vectors` sets it.
pub const MAX_ITER: usize = 1500;
/// scikit-learn's tolerance on the squared change of `x_weights`.
pub const TOL: f64 = 1e-6;

/// The script's CCA value of `x` and `y` (`[frames, dims]` each, same frames); `None` where it
/// is NaN or undefined (fewer than 2 frames, a side with no moving column), which the script
/// leaves out of its mean.
pub(super) fn cca_score(x: ArrayView2<'_, f64>, y: ArrayView2<'_, f64>) -> Option<f64> {
    if x.nrows() != y.nrows() {
        return None;
    }
    let sx = Side::new(x)?;
    let sy = Side::new(y)?;
    let eps = f64::EPSILON;
    let mut y_score = (0..sy.a.ncols())
        .map(|c| sy.a.column(c).into_owned())
        .find(|col| col.iter().any(|v| v.abs() > eps))?;
    let mut old: Option<DVector<f64>> = None;
    let (mut x_weights, mut y_weights) = (DVector::zeros(0), DVector::zeros(0));
    for _ in 0..MAX_ITER {
        x_weights = sx.pinv_times(&y_score);
        x_weights /= x_weights.norm() + eps;
        let x_score = &sx.a * &x_weights;
        y_weights = sy.pinv_times(&x_score);
        y_weights /= y_weights.norm() + eps;
        y_score = (&sy.a * &y_weights) / (y_weights.dot(&y_weights) + eps);
        let converged = old
            .as_ref()
            .is_some_and(|o| (&x_weights - o).norm_squared() < TOL);
        if converged || sy.a.ncols() == 1 {
            break;
        }
        old = Some(x_weights.clone());
    }
    pearson(&(&sx.a * &x_weights), &(&sy.a * &y_weights))
}

/// Pearson's r, as `scipy.stats.pearsonr` gives it; `None` for a constant side.
fn pearson(a: &DVector<f64>, b: &DVector<f64>) -> Option<f64> {
    let n = a.len() as f64;
    let (ma, mb) = (a.sum() / n, b.sum() / n);
    let da = a.add_scalar(-ma);
    let db = b.add_scalar(-mb);
    let (na, nb) = (da.norm(), db.norm());
    let r = (da / na).dot(&(db / nb));
    r.is_finite().then_some(r.clamp(-1.0, 1.0))
}

/// One side of the fit: the standardised moving columns and their pseudo-inverse's factors.
struct Side {
    /// `[frames, kept]`, centred, divided by the sample standard deviation.
    a: DMatrix<f64>,
    /// `U_r · diag(1 / s_r)`, `[frames, rank]`.
    us: DMatrix<f64>,
    /// `V_r`, `[kept, rank]`.
    v: DMatrix<f64>,
}

impl Side {
    fn new(x: ArrayView2<'_, f64>) -> Option<Side> {
        let frames = x.nrows();
        if frames < 2 {
            return None;
        }
        let n = frames as f64;
        let mut kept: Vec<(usize, f64, f64)> = Vec::new();
        for (c, col) in x.columns().into_iter().enumerate() {
            let mean = col.sum() / n;
            let ss: f64 = col.iter().map(|v| (v - mean) * (v - mean)).sum();
            // np.std (ddof 0) > 1e-8 keeps the column; NaN compares false and drops it too.
            if (ss / n).sqrt() > CONSTANT_STD {
                kept.push((c, mean, (ss / (n - 1.0)).sqrt()));
            }
        }
        if kept.is_empty() {
            return None;
        }
        let a = DMatrix::from_fn(frames, kept.len(), |r, j| {
            let (c, mean, sd) = kept[j];
            (x[[r, c]] - mean) / sd
        });
        let svd = a.clone().svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let s = &svd.singular_values;
        let largest = s.iter().copied().fold(0.0f64, f64::max);
        let cut = largest * 1e6 * f64::EPSILON;
        let rank: Vec<usize> = (0..s.len()).filter(|&i| s[i] > cut).collect();
        if rank.is_empty() {
            return None;
        }
        let mut us = u.select_columns(rank.iter());
        for (j, &i) in rank.iter().enumerate() {
            us.column_mut(j).scale_mut(1.0 / s[i]);
        }
        let v = v_t.select_rows(rank.iter()).transpose();
        Some(Side { a, us, v })
    }

    /// `pinv(a) · y`.
    fn pinv_times(&self, y: &DVector<f64>) -> DVector<f64> {
        &self.v * (self.us.transpose() * y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn channels(frames: usize, phase: f64) -> Array2<f64> {
        Array2::from_shape_fn((frames, 4), |(t, c)| {
            let t = t as f64 * 0.07 + phase;
            match c {
                0 => (1.1 * t).sin(),
                1 => (0.4 * t).cos() * 3.0,
                2 => 5.0, // constant: dropped
                _ => (2.3 * t).sin() * (0.2 * t).cos(),
            }
        })
    }

    #[test]
    fn invertible_mixing_correlates_perfectly() {
        let x = channels(300, 0.0);
        let a = ndarray::arr2(&[
            [1.0, 0.2, 0.0, 0.0],
            [0.0, -2.0, 0.0, 0.5],
            [0.0, 0.0, 1.0, 0.0],
            [0.3, 0.0, 0.0, 1.0],
        ]);
        let y = x.dot(&a) + 2.0;
        let r = cca_score(x.view(), y.view()).expect("defined");
        assert!((r - 1.0).abs() < 1e-9, "{r}");
    }

    #[test]
    fn single_columns_give_the_absolute_pearson_correlation() {
        let x = channels(200, 0.0);
        let (a, b) = (x.column(0), x.column(3));
        let r = cca_score(
            a.insert_axis(ndarray::Axis(1)),
            b.insert_axis(ndarray::Axis(1)),
        )
        .expect("defined");
        let (ma, mb) = (a.mean().unwrap_or(0.0), b.mean().unwrap_or(0.0));
        let cov: f64 = a.iter().zip(b).map(|(u, v)| (u - ma) * (v - mb)).sum();
        let va: f64 = a.iter().map(|u| (u - ma) * (u - ma)).sum();
        let vb: f64 = b.iter().map(|v| (v - mb) * (v - mb)).sum();
        assert!((r - (cov / (va * vb).sqrt()).abs()).abs() < 1e-12, "{r}");
    }

    #[test]
    fn still_or_tiny_inputs_are_undefined() {
        let x = channels(50, 0.0);
        let still = Array2::from_elem((50, 3), 1.0);
        assert_eq!(cca_score(x.view(), still.view()), None);
        assert_eq!(
            cca_score(x.slice(ndarray::s![..1, ..]), x.slice(ndarray::s![..1, ..])),
            None
        );
        assert_eq!(cca_score(x.view(), x.slice(ndarray::s![..40, ..])), None);
    }

    #[test]
    fn a_phase_shifted_copy_correlates_less_than_one() {
        let x = channels(400, 0.0);
        let y = channels(400, 0.9);
        let r = cca_score(x.view(), y.view()).expect("defined");
        assert!(r > 0.5 && r < 1.0 - 1e-6, "{r}");
    }
}
