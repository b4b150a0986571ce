//! The GENEA 2022 scripts' kinematic measures on a flattened `[frames, joints * 3]` array:
//! average acceleration / jerk (`calk_jerk_or_acceleration.py`), the velocity values and their
//! histogram (`calc_histogram.py`) and the Hellinger distance between two histograms
//! (`hellinger_distance.py`).

use crate::metrics::{difference_norms, MetricsError};
use ndarray::{s, Array2, ArrayView2, Axis};

/// The frame rate the scripts multiply by, whatever the data's rate.
pub const ASSUMED_FPS: f64 = 30.0;
/// Columns `calc_histogram.py` drops from the flattened array before taking x, y, z triplets.
pub const DROPPED_COLUMNS: usize = 8;
/// Width of the velocity-histogram bins (the `-w 0.05` whose `hmd_vel_0.05.csv` the Hellinger
/// script reads).
pub const BIN_WIDTH: f64 = 0.05;
/// The bins are `np.arange(0, BIN_TOP + BIN_WIDTH, BIN_WIDTH)`.
pub const BIN_TOP: f64 = 49.0;

/// `calk_jerk_or_acceleration.py`: the norm of each joint's `order`-th difference, averaged
/// over frames per joint, times `30^order`, then averaged over joints (the per-sequence value
/// whose mean ± std over sequences the script prints).
pub(super) fn average_derivative(
    positions: ArrayView2<'_, f64>,
    order: usize,
) -> Result<f64, MetricsError> {
    let norms = difference_norms(positions, order)?;
    let scale = ASSUMED_FPS.powi(order as i32);
    let per_joint = norms.mean_axis(Axis(0)).map(|m| m * scale);
    Ok(per_joint.and_then(|m| m.mean()).unwrap_or(0.0))
}

/// `calc_histogram.py`'s velocities: the first [`DROPPED_COLUMNS`] columns are dropped, the rest
/// read as consecutive triplets (so each "joint" straddles two real ones, and a trailing column
/// that completes no triplet is left out), and each triplet's first-difference norm is
/// multiplied by 30: `[frames - 1, (columns - 8) / 3]`.
pub(super) fn velocities(positions: ArrayView2<'_, f64>) -> Result<Array2<f64>, MetricsError> {
    let triplets = positions.ncols().saturating_sub(DROPPED_COLUMNS) / 3;
    let start = DROPPED_COLUMNS.min(positions.ncols());
    let kept = positions.slice(s![.., start..start + 3 * triplets]);
    Ok(difference_norms(kept, 1)? * ASSUMED_FPS)
}

/// The velocity histogram's bin edges, as NumPy's `arange` makes them: `ceil((49 + w) / w)`
/// edges `i * w` (981 edges, 0 to 49.0, for w = 0.05).
pub(super) fn bin_edges() -> Vec<f64> {
    let count = ((BIN_TOP + BIN_WIDTH) / BIN_WIDTH).ceil() as usize;
    (0..count).map(|i| i as f64 * BIN_WIDTH).collect()
}

/// Counts per bin, as `np.histogram(values, bins=edges)` counts them: bin `i` holds
/// `edges[i] <= v < edges[i + 1]`, the last bin also its right edge; values outside are counted
/// apart (the script silently drops them).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Counts {
    /// Values per bin.
    pub bins: Vec<u64>,
    /// Values outside the edges (or NaN).
    pub outside: u64,
}

impl Counts {
    /// Empty counts for `edges`.
    pub(super) fn new(edges: &[f64]) -> Self {
        Counts {
            bins: vec![0; edges.len().saturating_sub(1)],
            outside: 0,
        }
    }

    /// Adds every value of `values`.
    pub(super) fn add<'a>(&mut self, edges: &[f64], values: impl IntoIterator<Item = &'a f64>) {
        let last = self.bins.len();
        for &v in values {
            let inside = last > 0 && v >= edges[0] && v <= edges[last];
            if !inside {
                self.outside += 1;
                continue;
            }
            let above = edges.partition_point(|&e| e <= v);
            self.bins[(above - 1).min(last - 1)] += 1;
        }
    }

    /// Adds another histogram's counts (same edges).
    pub(super) fn merge(&mut self, other: &Counts) {
        for (a, b) in self.bins.iter_mut().zip(&other.bins) {
            *a += b;
        }
        self.outside += other.outside;
    }
}

/// `hellinger_distance.py`: `sqrt(1 - Σ sqrt(p_i q_i))` of the two histograms normalised to sum
/// 1; `None` where one is empty (the script's NaN). Rounding can put the sum a hair above 1 for
/// near-identical histograms, where the script's `np.sqrt` gives NaN: this gives 0.
pub(super) fn hellinger(a: &[u64], b: &[u64]) -> Option<f64> {
    let (sa, sb) = (a.iter().sum::<u64>(), b.iter().sum::<u64>());
    if sa == 0 || sb == 0 || a.len() != b.len() {
        return None;
    }
    let (sa, sb) = (sa as f64, sb as f64);
    let overlap: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 / sa * (y as f64 / sb)).sqrt())
        .sum();
    Some((1.0 - overlap).max(0.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    #[test]
    fn edges_are_numpys_arange() {
        let e = bin_edges();
        assert_eq!(e.len(), 981);
        assert_eq!(e[980], 49.0);
        assert_eq!(e[1], 0.05);
        assert_eq!(e[3], 3.0 * 0.05);
    }

    #[test]
    fn counts_follow_np_histogram_edges() {
        let e = bin_edges();
        let mut c = Counts::new(&e);
        // 0.1 is edge 2 exactly (2 * 0.05): it opens bin 2; 49.0 closes the last bin.
        c.add(&e, &[0.0, 0.1, 0.0999, 49.0, 49.01, -1.0, f64::NAN]);
        assert_eq!((c.bins[0], c.bins[1], c.bins[2], c.bins[979]), (1, 1, 1, 1));
        assert_eq!(c.bins.iter().sum::<u64>(), 4);
        assert_eq!(c.outside, 3);
    }

    #[test]
    fn velocities_drop_eight_columns_and_shift_the_triplets() {
        // 4 joints = 12 columns; only columns 8..11 (one triplet) are read.
        let mut p = Array2::<f64>::zeros((2, 12));
        p[[1, 7]] = 100.0; // dropped
        p[[1, 8]] = 3.0; // z of joint 2 becomes x of the first triplet
        p[[1, 10]] = 4.0;
        let v = velocities(p.view()).expect("velocities");
        assert_eq!(v.dim(), (1, 1));
        assert!((v[[0, 0]] - 5.0 * 30.0).abs() < 1e-12);
        // 5 joints = 15 columns: (15 - 8) / 3 = 2 triplets, the last column unused.
        let mut q = Array2::<f64>::zeros((2, 15));
        q[[1, 14]] = 1.0;
        assert_eq!(velocities(q.view()).expect("v").sum(), 0.0);
        // 3 joints leave no triplet at all.
        assert_eq!(
            velocities(Array2::zeros((5, 9)).view()).expect("v").ncols(),
            0
        );
    }

    #[test]
    fn averages_scale_by_thirty_per_order() {
        // x = t^3 / 6: third difference 1 everywhere, second difference t + 1.
        let p = Array2::from_shape_fn((6, 3), |(t, c)| {
            if c == 0 {
                (t as f64).powi(3) / 6.0
            } else {
                0.0
            }
        });
        let jerk = average_derivative(p.view(), 3).expect("jerk");
        assert!((jerk - 27_000.0).abs() < 1e-9, "{jerk}");
        let acc = average_derivative(p.view(), 2).expect("acc");
        assert!((acc - 2.5 * 900.0).abs() < 1e-9, "{acc}");
    }

    #[test]
    fn hellinger_of_counts() {
        assert_eq!(hellinger(&[1, 2, 3], &[2, 4, 6]), Some(0.0));
        let h = hellinger(&[1, 0], &[0, 1]).expect("disjoint");
        assert!((h - 1.0).abs() < 1e-15);
        assert_eq!(hellinger(&[0, 0], &[1, 1]), None);
    }
}
