//! Leading eigenpairs of a symmetric positive semi-definite matrix (the CCA's PCA).
//!
//! The CCA keeps ten principal components of 225 coordinates; a full eigendecomposition of the
//! 225×225 covariance spends most of its time on the 215 components that are thrown away. Block
//! subspace iteration with Rayleigh–Ritz extraction finds the leading ones instead, and stops only
//! when every kept pair's residual `‖C v − θ v‖` is below [`RESIDUAL_TOLERANCE`] × the largest
//! eigenvalue, which bounds each eigenvalue error by the same amount; when that does not happen
//! within [`MAX_ITERATIONS`] (eigenvalues too close together), it falls back to the full
//! decomposition, so the answer never depends on an unconverged iteration.

use nalgebra::{DMatrix, DVector};

/// Relative residual below which a Ritz pair counts as converged.
pub const RESIDUAL_TOLERANCE: f64 = 1e-12;
/// Subspace iterations before falling back to the full decomposition.
pub const MAX_ITERATIONS: usize = 400;
/// Rayleigh–Ritz (and the convergence test) runs every this many iterations.
const CHECK_EVERY: usize = 4;

/// Eigenvalues in descending order and their unit eigenvectors as columns.
#[derive(Debug, Clone)]
pub struct Eigenpairs {
    /// Eigenvalues, largest first.
    pub values: Vec<f64>,
    /// `[n, values.len()]`, column `i` belongs to `values[i]`.
    pub vectors: DMatrix<f64>,
}

/// The `k` largest eigenpairs of the symmetric matrix `c` (all of them when `k` is 0 or not much
/// smaller than the matrix, where iterating would not pay).
pub fn leading_eigenpairs(c: &DMatrix<f64>, k: usize) -> Eigenpairs {
    let n = c.nrows();
    if n == 0 {
        return Eigenpairs {
            values: Vec::new(),
            vectors: DMatrix::zeros(0, 0),
        };
    }
    let block = k + k.max(8);
    if k == 0 || 3 * block > n {
        return full(c, if k == 0 { n } else { k.min(n) });
    }
    subspace_iteration(c, k, block).unwrap_or_else(|| full(c, k))
}

/// The full decomposition, sorted, cut to the `k` largest pairs.
fn full(c: &DMatrix<f64>, k: usize) -> Eigenpairs {
    let eig = c.clone().symmetric_eigen();
    sorted_pairs(&eig.eigenvalues, &eig.eigenvectors, k)
}

fn sorted_pairs(values: &DVector<f64>, vectors: &DMatrix<f64>, k: usize) -> Eigenpairs {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
    order.truncate(k);
    Eigenpairs {
        values: order.iter().map(|&i| values[i]).collect(),
        vectors: DMatrix::from_fn(vectors.nrows(), order.len(), |r, j| vectors[(r, order[j])]),
    }
}

/// Block subspace iteration on `block` vectors; `None` when the leading `k` pairs do not converge.
fn subspace_iteration(c: &DMatrix<f64>, k: usize, block: usize) -> Option<Eigenpairs> {
    let n = c.nrows();
    let mut q = orthonormal(start_block(n, block));
    for iteration in 1..=MAX_ITERATIONS {
        let z = c * &q;
        if iteration % CHECK_EVERY == 0 {
            // Rayleigh–Ritz on the current basis: T = Qᵀ C Q, Ritz vectors Q U.
            let t = q.transpose() * &z;
            let t = (&t + t.transpose()) * 0.5;
            let small = t.symmetric_eigen();
            let ritz = sorted_pairs(&small.eigenvalues, &small.eigenvectors, k);
            let largest = ritz.values.first().copied().unwrap_or(0.0).abs();
            let vectors = &q * &ritz.vectors;
            let theta = DMatrix::from_diagonal(&DVector::from_column_slice(&ritz.values));
            let residual = c * &vectors - &vectors * theta;
            let worst = residual
                .column_iter()
                .map(|col| col.norm())
                .fold(0.0f64, f64::max);
            if largest == 0.0 || worst <= RESIDUAL_TOLERANCE * largest {
                return Some(Eigenpairs {
                    values: ritz.values,
                    vectors,
                });
            }
        }
        q = orthonormal(z);
    }
    None
}

/// Orthonormal columns spanning (at least) the columns of `z`; Householder QR, so columns that
/// are zero or dependent still come back orthonormal.
fn orthonormal(z: DMatrix<f64>) -> DMatrix<f64> {
    z.qr().q()
}

/// A fixed pseudo-random start (SplitMix64), so results are reproducible run to run.
fn start_block(n: usize, block: usize) -> DMatrix<f64> {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    DMatrix::from_fn(n, block, |_, _| {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut x = state;
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^= x >> 31;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `V diag(λ) Vᵀ` with a fixed orthonormal `V` and the given spectrum.
    fn with_spectrum(spectrum: &[f64]) -> DMatrix<f64> {
        let n = spectrum.len();
        let v = orthonormal(start_block(n, n));
        &v * DMatrix::from_diagonal(&DVector::from_column_slice(spectrum)) * v.transpose()
    }

    fn projector(vectors: &DMatrix<f64>) -> DMatrix<f64> {
        vectors * vectors.transpose()
    }

    #[test]
    fn matches_the_full_decomposition_on_a_decaying_spectrum() {
        let spectrum: Vec<f64> = (0..120).map(|i| 1e4 * 0.8f64.powi(i)).collect();
        let c = with_spectrum(&spectrum);
        let fast = subspace_iteration(&c, 10, 20).expect("converges");
        let slow = full(&c, 10);
        for (a, b) in fast.values.iter().zip(&slow.values) {
            assert!((a - b).abs() <= 1e-9 * slow.values[0], "{a} vs {b}");
        }
        let diff = projector(&fast.vectors) - projector(&slow.vectors);
        assert!(diff.amax() < 1e-9, "subspaces differ by {}", diff.amax());
    }

    #[test]
    fn low_rank_matrices_converge_with_zero_trailing_values() {
        let mut spectrum = vec![0.0; 100];
        spectrum[..3].copy_from_slice(&[5.0, 2.0, 1.0]);
        let c = with_spectrum(&spectrum);
        let pairs = leading_eigenpairs(&c, 10);
        assert_eq!(pairs.values.len(), 10);
        assert!((pairs.values[0] - 5.0).abs() < 1e-10);
        assert!((pairs.values[2] - 1.0).abs() < 1e-10);
        assert!(pairs.values[3].abs() < 1e-10);
    }

    #[test]
    fn equal_eigenvalues_across_the_cut_fall_back_or_converge_correctly() {
        // λ10 = λ11: the leading-10 subspace is not unique, but the values are.
        let mut spectrum: Vec<f64> = (0..90).map(|i| 100.0 / (1.0 + i as f64)).collect();
        spectrum[10] = spectrum[9];
        let c = with_spectrum(&spectrum);
        let pairs = leading_eigenpairs(&c, 10);
        for (i, v) in pairs.values.iter().enumerate() {
            assert!(
                (v - spectrum[i]).abs() < 1e-9,
                "value {i}: {v} vs {}",
                spectrum[i]
            );
        }
        // Every returned vector is an eigenvector of its value.
        let theta = DMatrix::from_diagonal(&DVector::from_column_slice(&pairs.values));
        let r = &c * &pairs.vectors - &pairs.vectors * theta;
        assert!(r.amax() < 1e-9);
    }

    #[test]
    fn small_matrices_use_the_full_decomposition() {
        let c = with_spectrum(&[3.0, 2.0, 1.0]);
        let pairs = leading_eigenpairs(&c, 10);
        assert_eq!(pairs.values.len(), 3);
        assert!((pairs.values[0] - 3.0).abs() < 1e-12);
    }
}
