//! First canonical correlation between a predicted and a real position sequence (GENEA's CCA).
//!
//! What is computed, exactly: each sequence (`[frames, dims]`) is centred per column and reduced
//! to its leading `components` principal components (eigenvectors of `XᵀX` with the largest
//! eigenvalues; components with eigenvalue ≤ `rank_tolerance` × the largest are dropped). The
//! scores are whitened (`W = X V Λ^{-1/2}`, orthonormal columns), and the first canonical
//! correlation is the largest singular value of `W_xᵀ W_y`. With all components kept this is the
//! exact first canonical correlation of the two sequences; reducing to a few components keeps it
//! from saturating at 1 when dims (225 for 75 joints) approach the frame count. GENEA's scripts
//! fit scikit-learn's iterative `CCA(n_components=1)` instead; this is the closed form.

use super::eigen::leading_eigenpairs;
use super::{MetricsError, Result};
use ndarray::linalg::general_mat_mul;
use ndarray::{s, Array2, ArrayView2, Axis};

/// How the sequences are reduced before CCA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CcaOptions {
    /// Principal components kept per sequence; 0 keeps all. Default 10.
    pub components: usize,
    /// Components whose eigenvalue is at most this fraction of the largest are dropped as
    /// numerically absent. Default 1e-10.
    pub rank_tolerance: f64,
}

impl Default for CcaOptions {
    fn default() -> Self {
        CcaOptions {
            components: 10,
            rank_tolerance: 1e-10,
        }
    }
}

/// A sequence reduced to whitened principal-component scores, ready to be correlated with
/// another; build it once per reference sequence and reuse it for every system.
#[derive(Debug, Clone)]
pub(crate) struct PrincipalBasis {
    scores: Array2<f64>,
}

impl PrincipalBasis {
    /// Centres `x` (`[frames, dims]`), keeps its leading principal components and whitens them.
    pub(crate) fn new(x: ArrayView2<'_, f64>, options: &CcaOptions) -> Result<Self> {
        let (frames, dims) = x.dim();
        if dims == 0 {
            return Err(MetricsError::Degenerate(
                "the sequence has no coordinates".into(),
            ));
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(MetricsError::Degenerate(
                "the sequence holds non-finite values (NaN or infinity)".into(),
            ));
        }
        if frames < 2 {
            return Err(MetricsError::TooFewFrames {
                what: "canonical correlation",
                needed: 2,
                got: frames,
            });
        }
        let mean = x
            .mean_axis(Axis(0))
            .unwrap_or_else(|| ndarray::Array1::zeros(dims));
        let centred = &x - &mean;
        let cov = gram(centred.view());
        let limit = if options.components == 0 {
            dims
        } else {
            options.components.min(dims)
        };
        let cov = nalgebra::DMatrix::from_fn(dims, dims, |i, j| cov[(i, j)]);
        let eig = leading_eigenpairs(&cov, limit);
        let largest = eig.values.first().copied().unwrap_or(0.0);
        // Per-column variance below (1e-8 cm)^2 everywhere: the sequence does not move.
        if largest / frames as f64 <= 1e-16 {
            return Err(MetricsError::Degenerate(
                "the sequence does not move (all coordinates constant)".into(),
            ));
        }
        let kept = eig
            .values
            .iter()
            .take_while(|&&v| v > options.rank_tolerance * largest)
            .count();
        if kept == 0 {
            return Err(MetricsError::Degenerate(
                "the sequence has no principal component to correlate".into(),
            ));
        }
        let basis = Array2::from_shape_fn((dims, kept), |(r, c)| {
            eig.vectors[(r, c)] / eig.values[c].sqrt()
        });
        Ok(PrincipalBasis {
            scores: centred.dot(&basis),
        })
    }

    /// First canonical correlation with `other` (same frame count), in [0, 1].
    pub(crate) fn canonical_correlation(&self, other: &PrincipalBasis) -> Result<f64> {
        if self.scores.nrows() != other.scores.nrows() {
            return Err(MetricsError::ShapeMismatch {
                left: self.scores.dim(),
                right: other.scores.dim(),
            });
        }
        let m = self.scores.t().dot(&other.scores);
        let (r, c) = m.dim();
        if r == 0 || c == 0 {
            return Err(MetricsError::Degenerate(
                "a sequence has no principal component to correlate".into(),
            ));
        }
        let sv = nalgebra::DMatrix::from_fn(r, c, |i, j| m[(i, j)]).singular_values();
        let top = sv.iter().copied().fold(0.0f64, f64::max);
        Ok(top.min(1.0))
    }
}

/// `XᵀX`, computing only the blocks on and above the diagonal (two thirds of the products for
/// 75 joints) and mirroring the rest.
fn gram(x: ArrayView2<'_, f64>) -> Array2<f64> {
    const BLOCK: usize = 80;
    let dims = x.ncols();
    let mut out = Array2::<f64>::zeros((dims, dims));
    for i in (0..dims).step_by(BLOCK) {
        let ie = (i + BLOCK).min(dims);
        let xi = x.slice(s![.., i..ie]);
        let mut row = out.slice_mut(s![i..ie, i..]);
        general_mat_mul(1.0, &xi.t(), &x.slice(s![.., i..]), 0.0, &mut row);
    }
    for r in 0..dims {
        for c in 0..r {
            out[(r, c)] = out[(c, r)];
        }
    }
    out
}

/// First canonical correlation of `x` and `y` (`[frames, dims]` each, same frames).
pub fn first_canonical_correlation(
    x: ArrayView2<'_, f64>,
    y: ArrayView2<'_, f64>,
    options: &CcaOptions,
) -> Result<f64> {
    PrincipalBasis::new(x, options)?.canonical_correlation(&PrincipalBasis::new(y, options)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signals(frames: usize) -> Array2<f64> {
        // Three smooth, independent-looking channels.
        Array2::from_shape_fn((frames, 3), |(t, c)| {
            let t = t as f64 * 0.05;
            match c {
                0 => (1.3 * t).sin(),
                1 => (0.7 * t + 0.4).cos() * 2.0,
                _ => (2.9 * t).sin() * (0.3 * t).cos(),
            }
        })
    }

    #[test]
    fn linear_transform_of_a_sequence_correlates_perfectly() {
        let x = signals(400);
        // y = x A + b with an invertible A: same column space, correlation 1.
        let a = ndarray::arr2(&[[2.0, 0.5, 0.0], [0.0, -1.0, 0.3], [0.1, 0.0, 4.0]]);
        let y = x.dot(&a) + 7.0;
        let opts = CcaOptions::default();
        let r = first_canonical_correlation(x.view(), y.view(), &opts).expect("cca");
        assert!((r - 1.0).abs() < 1e-9, "r {r}");
    }

    #[test]
    fn single_channels_give_the_absolute_pearson_correlation() {
        let x = signals(500);
        let a = x.column(0).to_owned().insert_axis(Axis(1));
        let b = x.column(2).to_owned().insert_axis(Axis(1));
        let r =
            first_canonical_correlation(a.view(), b.view(), &CcaOptions::default()).expect("cca");
        let (ma, mb) = (a.mean().unwrap_or(0.0), b.mean().unwrap_or(0.0));
        let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
        for (u, v) in a.iter().zip(b.iter()) {
            sab += (u - ma) * (v - mb);
            saa += (u - ma) * (u - ma);
            sbb += (v - mb) * (v - mb);
        }
        let pearson = (sab / (saa * sbb).sqrt()).abs();
        assert!((r - pearson).abs() < 1e-10, "{r} vs {pearson}");
    }

    #[test]
    fn gram_matches_the_full_product() {
        let x = Array2::from_shape_fn((97, 203), |(t, c)| ((t * 31 + c * 17) % 23) as f64 - 11.0);
        let diff = gram(x.view()) - x.t().dot(&x);
        assert_eq!(diff.iter().fold(0.0f64, |m, v| m.max(v.abs())), 0.0);
    }

    #[test]
    fn sequences_without_coordinates_are_degenerate() {
        // Found by the eval fuzz target: nalgebra panics on a 0×0 eigendecomposition.
        let empty = Array2::<f64>::zeros((30, 0));
        assert!(matches!(
            first_canonical_correlation(empty.view(), empty.view(), &CcaOptions::default()),
            Err(MetricsError::Degenerate(_))
        ));
    }

    #[test]
    fn static_sequence_is_degenerate() {
        let x = signals(50);
        let still = Array2::from_elem((50, 3), 4.0);
        assert!(matches!(
            first_canonical_correlation(x.view(), still.view(), &CcaOptions::default()),
            Err(MetricsError::Degenerate(_))
        ));
    }

    #[test]
    fn non_finite_sequences_are_degenerate_not_a_panic() {
        // Found by the eval fuzz target: NaN eigenvalues kept no component and nalgebra
        // panicked on the SVD of an empty matrix.
        let x = signals(50);
        for bad in [f64::NAN, f64::INFINITY] {
            let mut y = signals(50);
            y[[7, 1]] = bad;
            assert!(matches!(
                first_canonical_correlation(x.view(), y.view(), &CcaOptions::default()),
                Err(MetricsError::Degenerate(_))
            ));
        }
    }
}
