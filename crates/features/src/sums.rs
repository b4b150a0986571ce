//! Sums written for speed: independent accumulators let the additions pipeline, where a plain
//! left-to-right sum waits on every addition before the next.

/// Sum of `x` (f32 or f64, summed in f64) with four independent accumulators.
pub(crate) fn lanes_sum<T: Copy + Into<f64>>(x: &[T]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest: f64 = chunks.remainder().iter().map(|&v| v.into()).sum();
    for c in chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += v.into();
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + rest
}

/// `Σ w (s − mean)²` over `span` and `w` (of equal length), in f64 with four independent
/// accumulators.
pub(crate) fn weighted_power<T: Copy + Into<f64>>(span: &[T], w: &[f64], mean: f64) -> f64 {
    let mut acc = [0.0f64; 4];
    let (spans, weights) = (span.chunks_exact(4), w.chunks_exact(4));
    let rest: f64 = spans
        .remainder()
        .iter()
        .zip(weights.remainder())
        .map(|(&s, w)| (s.into() - mean) * (s.into() - mean) * w)
        .sum();
    for (s, w) in spans.zip(weights) {
        for j in 0..4 {
            let d = s[j].into() - mean;
            acc[j] += d * d * w[j];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + rest
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_equal_plain_sums() {
        for n in [0, 1, 3, 4, 5, 513, 640] {
            let x: Vec<f64> = (0..n)
                .map(|i| ((i * 37 % 101) as f64 - 50.0) / 7.0)
                .collect();
            let w: Vec<f64> = (0..n).map(|i| 1.0 + (i % 5) as f64).collect();
            let plain: f64 = x.iter().sum();
            assert!(
                (lanes_sum(&x) - plain).abs() <= 1e-12 * (1.0 + plain.abs()),
                "n = {n}"
            );
            let mean = 0.25;
            let power: f64 = x.iter().zip(&w).map(|(s, w)| (s - mean).powi(2) * w).sum();
            assert!((weighted_power(&x, &w, mean) - power).abs() <= 1e-12 * (1.0 + power));
        }
    }
}
