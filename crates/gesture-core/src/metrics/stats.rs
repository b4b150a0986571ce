//! Mean ± standard deviation over sequences, the form every figure is reported in.

use super::unit::Unit;
use serde::Serialize;

/// Mean and population standard deviation (NumPy's default, ddof = 0) of per-sequence values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// Arithmetic mean.
    pub mean: f64,
    /// Population standard deviation (divides by `n`, 0 for one value).
    pub std: f64,
    /// Number of values summarised.
    pub n: usize,
    /// Unit of `mean` and `std`.
    pub unit: Unit,
}

impl MeanStd {
    /// Summarises `values`; `None` when there are none.
    pub(crate) fn of(values: &[f64], unit: Unit) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
        Some(MeanStd {
            mean,
            std: var.sqrt(),
            n: values.len(),
            unit,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_population_std() {
        let s = MeanStd::of(&[1.0, 2.0, 3.0, 4.0], Unit::Cm).expect("values");
        assert!((s.mean - 2.5).abs() < 1e-15);
        // population variance of 1..4 = 1.25
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
        assert_eq!(s.n, 4);
        assert!(MeanStd::of(&[], Unit::Cm).is_none());
        assert_eq!(MeanStd::of(&[7.0], Unit::Cm).map(|s| s.std), Some(0.0));
    }
}
