//! Delta (regression) features as python_speech_features' `delta(feat, N)`:
//! `d_t = Σ_{n=1..N} n·(c_{t+n} − c_{t−n}) / (2·Σ n²)` with the edge frames repeated.

use ndarray::Array2;

/// Deltas of `feat` (`[frames, dims]`) with half-width `n`.
pub fn delta(feat: &Array2<f64>, n: usize) -> Array2<f64> {
    let (t, d) = feat.dim();
    let mut out = Array2::<f64>::zeros((t, d));
    if t == 0 || n == 0 {
        return out;
    }
    let denom = 2.0 * (1..=n).map(|i| (i * i) as f64).sum::<f64>();
    for ti in 0..t {
        for k in 1..=n {
            let hi = (ti + k).min(t - 1);
            let lo = ti.saturating_sub(k);
            for j in 0..d {
                out[[ti, j]] += k as f64 * (feat[[hi, j]] - feat[[lo, j]]);
            }
        }
    }
    out /= denom;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn a_linear_ramp_has_unit_delta_inside() {
        let x = array![[0.0], [1.0], [2.0], [3.0], [4.0], [5.0]];
        let d = delta(&x, 2);
        for t in 2..4 {
            assert!((d[[t, 0]] - 1.0).abs() < 1e-12);
        }
        // At the edges the repeated frame lowers the slope: (1·(1−0) + 2·(2−0)) / 10.
        assert!((d[[0, 0]] - 0.5).abs() < 1e-12);
    }
}
