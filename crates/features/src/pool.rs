//! Reduction of native-rate frames to the motion frame rate: block means or decimation.

use crate::config::{PoolMode, Pooling};
use ndarray::{s, Array2, Axis};

/// Number of output frames for `n` native frames: `ceil(n / factor)` — a trailing partial block
/// still yields a frame (its mean over the frames it has, or its first frame when decimating), so
/// that a recording of `d` seconds gives a frame for every motion frame time `k/fps ≤ d`.
pub fn pooled_len(n: usize, pooling: Pooling) -> usize {
    n.div_ceil(pooling.factor.max(1))
}

/// Pools `frames` (`[n, dims]`) by `pooling`.
pub fn pool(frames: &Array2<f64>, pooling: Pooling) -> Array2<f64> {
    let f = pooling.factor.max(1);
    if f == 1 {
        return frames.clone();
    }
    let (n, d) = frames.dim();
    let m = pooled_len(n, pooling);
    let mut out = Array2::<f64>::zeros((m, d));
    for (k, mut row) in out.axis_iter_mut(Axis(0)).enumerate() {
        let lo = k * f;
        let hi = (lo + f).min(n);
        match pooling.mode {
            PoolMode::Decimate => row.assign(&frames.row(lo)),
            PoolMode::Mean => {
                let block = frames.slice(s![lo..hi, ..]);
                row.assign(&block.sum_axis(Axis(0)));
                row /= (hi - lo) as f64;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn means_and_decimation_keep_the_partial_tail() {
        let x = array![[1.0], [2.0], [3.0], [4.0], [5.0], [6.0], [7.0]];
        assert_eq!(pool(&x, Pooling::mean(3)), array![[2.0], [5.0], [7.0]]);
        assert_eq!(pool(&x, Pooling::decimate(3)), array![[1.0], [4.0], [7.0]]);
        assert_eq!(pool(&x, Pooling::mean(1)), x);
        assert_eq!(pooled_len(6883, Pooling::mean(5)), 1377);
    }
}
