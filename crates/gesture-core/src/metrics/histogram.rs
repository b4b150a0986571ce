//! Equal-width histograms of speed values and the Hellinger distance between them.
//!
//! Binning follows `numpy.histogram` with a range: edges `min + i·(max − min)/n` (the last edge is
//! `max` exactly), each bin half-open except the last, which includes `max`; values outside
//! `[min, max]` are not binned but counted, so the fraction outside can be reported.

use super::{MetricsError, Result};
use serde::Serialize;

/// `count` equal-width bins covering `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bins {
    /// Lower edge of the first bin.
    pub min: f64,
    /// Upper edge of the last bin (included in it).
    pub max: f64,
    /// Number of bins.
    pub count: usize,
}

impl Bins {
    /// Bins over `[min, max]`; the range must be finite and non-empty and `count` positive.
    pub fn new(min: f64, max: f64, count: usize) -> Result<Self> {
        if !(min.is_finite() && max.is_finite()) || max <= min || count == 0 {
            return Err(MetricsError::InvalidBins(format!(
                "{count} bins over [{min}, {max}]: need a finite range with max > min and at least one bin"
            )));
        }
        Ok(Bins { min, max, count })
    }

    /// The paper's bins: 0–20 cm/s in 1 cm/s steps (the original's 0–1 cm/frame, step 0.05, at
    /// 20 fps). `per_frame_fps` gives them in cm/frame at that frame rate instead.
    pub(crate) fn paper(per_frame_fps: Option<f64>) -> Self {
        let max = match per_frame_fps {
            Some(fps) if fps > 0.0 => 20.0 / fps,
            _ => 20.0,
        };
        Bins {
            min: 0.0,
            max,
            count: 20,
        }
    }

    /// Bins from 0 to the `q`-th percentile of `values` (the reference's speeds), so the
    /// histogram covers the data rather than a fixed range.
    pub(crate) fn covering(values: &[f64], q: f64, count: usize) -> Result<Self> {
        let mut sorted = values.to_vec();
        let top = percentile(&mut sorted, q)?;
        Bins::new(0.0, top, count)
    }

    /// The `count + 1` bin edges, as `numpy.linspace(min, max, count + 1)` computes them.
    pub(crate) fn edges(&self) -> Vec<f64> {
        let step = (self.max - self.min) / self.count as f64;
        let mut edges: Vec<f64> = (0..=self.count)
            .map(|i| i as f64 * step + self.min)
            .collect();
        edges[self.count] = self.max;
        edges
    }

    /// Bin centres, for plotting.
    pub fn centres(&self) -> Vec<f64> {
        let e = self.edges();
        e.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect()
    }
}

/// Counts of values per bin plus the number of values that fell outside the range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub(crate) struct Histogram {
    /// The bins.
    pub(crate) bins: Bins,
    /// Count per bin.
    pub(crate) counts: Vec<u64>,
    /// Values below `bins.min`, above `bins.max`, or not finite.
    pub(crate) outside: u64,
    #[serde(skip)]
    edges: Vec<f64>,
}

impl Histogram {
    /// An empty histogram over `bins`.
    pub(crate) fn new(bins: Bins) -> Self {
        Histogram {
            bins,
            counts: vec![0; bins.count],
            outside: 0,
            edges: bins.edges(),
        }
    }

    /// An histogram over `bins` of `values`.
    pub(crate) fn of(bins: Bins, values: impl IntoIterator<Item = f64>) -> Self {
        let mut h = Histogram::new(bins);
        h.extend(values);
        h
    }

    /// Adds values, binning as `numpy.histogram` does (index from the scaled value, then
    /// corrected against the edges so a value on an edge goes to the bin it starts).
    pub(crate) fn extend(&mut self, values: impl IntoIterator<Item = f64>) {
        let n = self.bins.count;
        let span = self.bins.max - self.bins.min;
        for v in values {
            if !(v >= self.bins.min && v <= self.bins.max) {
                self.outside += 1;
                continue;
            }
            let mut i = (((v - self.bins.min) / span * n as f64) as usize).min(n - 1);
            if v < self.edges[i] {
                i = i.saturating_sub(1);
            } else if i + 1 < n && v >= self.edges[i + 1] {
                i += 1;
            }
            self.counts[i] += 1;
        }
    }

    /// Adds the counts of `other`, which must share the bins.
    pub(crate) fn merge(&mut self, other: &Histogram) -> Result<()> {
        if other.bins != self.bins {
            return Err(MetricsError::HistogramLength {
                left: self.bins.count,
                right: other.bins.count,
            });
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        self.outside += other.outside;
        Ok(())
    }

    /// Values that fell inside the bins.
    pub(crate) fn inside(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Fraction of all values added that fell outside the bins (0 when none were added).
    pub(crate) fn outside_fraction(&self) -> f64 {
        let total = self.inside() + self.outside;
        if total == 0 {
            0.0
        } else {
            self.outside as f64 / total as f64
        }
    }

    /// Relative frequency per bin (counts over the values inside, summing to 1).
    pub(crate) fn relative_frequencies(&self) -> Result<Vec<f64>> {
        let inside = self.inside();
        if inside == 0 {
            return Err(MetricsError::EmptyHistogram);
        }
        Ok(self
            .counts
            .iter()
            .map(|&c| c as f64 / inside as f64)
            .collect())
    }

    /// Hellinger distance to `other` (same bins), each normalised first.
    pub(crate) fn hellinger(&self, other: &Histogram) -> Result<f64> {
        hellinger(
            &self.relative_frequencies()?,
            &other.relative_frequencies()?,
        )
    }
}

/// Hellinger distance `sqrt(1 − Σ sqrt(p_i q_i))` between two histograms with the same bins,
/// each normalised to sum 1 first: 0 for identical, 1 for disjoint histograms.
pub(crate) fn hellinger(p: &[f64], q: &[f64]) -> Result<f64> {
    if p.len() != q.len() {
        return Err(MetricsError::HistogramLength {
            left: p.len(),
            right: q.len(),
        });
    }
    let sp: f64 = p.iter().sum();
    let sq: f64 = q.iter().sum();
    if !(sp > 0.0 && sq > 0.0) || p.iter().chain(q).any(|v| *v < 0.0 || !v.is_finite()) {
        return Err(MetricsError::EmptyHistogram);
    }
    let bc: f64 = p
        .iter()
        .zip(q)
        .map(|(a, b)| ((a / sp) * (b / sq)).sqrt())
        .sum();
    Ok((1.0 - bc).max(0.0).sqrt())
}

/// The `q`-th percentile (0..=100) with linear interpolation between order statistics, as
/// `numpy.percentile`'s default method; reorders `values` in place (partial selection, O(n)).
pub(crate) fn percentile(values: &mut [f64], q: f64) -> Result<f64> {
    let n = values.len();
    if n == 0 || !(0.0..=100.0).contains(&q) || values.iter().any(|v| v.is_nan()) {
        return Err(MetricsError::Percentile { q, n });
    }
    let index = (q / 100.0) * (n - 1) as f64;
    let lo = (index.floor() as usize).min(n - 1);
    let t = index - lo as f64;
    let (_, &mut a, above) = values.select_nth_unstable_by(lo, f64::total_cmp);
    // The next order statistic is the smallest value above position `lo`.
    let b = above.iter().copied().min_by(f64::total_cmp).unwrap_or(a);
    let d = b - a;
    // NumPy's lerp: from the nearer end, so t = 1 gives b exactly.
    Ok(if t >= 0.5 {
        b - d * (1.0 - t)
    } else {
        a + d * t
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_histograms_are_at_distance_zero_and_disjoint_at_one() {
        let bins = Bins::new(0.0, 10.0, 10).expect("bins");
        let a = Histogram::of(bins, [0.5, 1.5, 1.5, 7.2]);
        let b = Histogram::of(bins, [0.5, 1.5, 1.5, 7.2, 0.5, 1.5, 1.5, 7.2]);
        assert!(a.hellinger(&b).expect("h") < 1e-7);
        let c = Histogram::of(bins, [3.5, 4.5]);
        assert!((a.hellinger(&c).expect("h") - 1.0).abs() < 1e-15);
    }

    #[test]
    fn hellinger_of_known_distributions() {
        // p = (1/2, 1/2), q = (1, 0): BC = sqrt(1/2), H = sqrt(1 − 1/√2).
        let h = hellinger(&[1.0, 1.0], &[3.0, 0.0]).expect("h");
        assert!((h - (1.0 - 0.5f64.sqrt()).sqrt()).abs() < 1e-15);
        assert!(hellinger(&[0.0, 0.0], &[1.0, 0.0]).is_err());
        assert!(hellinger(&[1.0], &[1.0, 0.0]).is_err());
    }

    #[test]
    fn binning_edges_and_outside_values() {
        let bins = Bins::new(0.0, 1.0, 4).expect("bins");
        let h = Histogram::of(bins, [0.0, 0.25, 0.49, 0.5, 1.0, 1.0001, -0.1, f64::NAN]);
        // [0, .25) gets 0; [.25, .5) gets .25 and .49; [.5, .75) gets .5; [.75, 1] gets 1.0.
        assert_eq!(h.counts, vec![1, 2, 1, 1]);
        assert_eq!(h.outside, 3);
        assert!((h.outside_fraction() - 3.0 / 8.0).abs() < 1e-15);
        let f = h.relative_frequencies().expect("freq");
        assert!((f.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert_eq!(bins.edges(), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert!(Bins::new(1.0, 1.0, 3).is_err());
        assert!(Bins::new(0.0, 1.0, 0).is_err());
    }

    #[test]
    fn paper_bins_are_one_cm_per_second() {
        let b = Bins::paper(None);
        assert_eq!((b.min, b.max, b.count), (0.0, 20.0, 20));
        let b = Bins::paper(Some(20.0));
        assert!((b.max - 1.0).abs() < 1e-15);
        assert!(((b.max - b.min) / b.count as f64 - 0.05).abs() < 1e-15);
    }

    #[test]
    fn percentile_interpolates_linearly() {
        let mut v: Vec<f64> = (0..=10).rev().map(f64::from).collect();
        assert_eq!(percentile(&mut v, 50.0).expect("p"), 5.0);
        assert!((percentile(&mut v, 95.0).expect("p") - 9.5).abs() < 1e-12);
        assert_eq!(percentile(&mut v, 100.0).expect("p"), 10.0);
        assert!(percentile(&mut [], 50.0).is_err());
        let b = Bins::covering(&[0.0, 1.0, 2.0, 3.0, 4.0], 50.0, 4).expect("bins");
        assert_eq!((b.min, b.max), (0.0, 2.0));
    }
}
