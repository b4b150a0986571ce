//! [`EvalOptions`], the options of an evaluation, and [`BinSpec`], how its speed-histogram bins
//! are chosen.

use super::EvalError;
use crate::metrics::{Bins, CcaOptions, JointSet, TimeBase};

/// How speed-histogram bins are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum BinSpec {
    /// From 0 to the `percentile`-th percentile of the reference's speeds (per joint set, pooled
    /// over sequences), in `count` bins. The default: 99.5 and 40.
    Auto {
        /// Upper percentile of the reference's speeds.
        percentile: f64,
        /// Number of bins.
        count: usize,
    },
    /// The paper's 0–20 cm/s in 1 cm/s bins (0–1 cm/frame, step 0.05, at 20 fps per frame).
    Paper,
    /// Fixed bins, in the report's speed unit.
    Fixed(Bins),
}

impl Default for BinSpec {
    fn default() -> Self {
        BinSpec::Auto {
            percentile: 99.5,
            count: 40,
        }
    }
}

impl BinSpec {
    /// Parses `auto`, `paper` or `MIN:MAX:N`.
    pub fn parse(text: &str) -> Result<Self, EvalError> {
        let invalid = |reason: String| EvalError::InvalidOption {
            option: "--bins",
            value: text.to_string(),
            reason,
        };
        match text.trim() {
            "auto" => Ok(BinSpec::default()),
            "paper" => Ok(BinSpec::Paper),
            other => {
                let parts: Vec<&str> = other.split(':').collect();
                let [lo, hi, n] = parts.as_slice() else {
                    return Err(invalid("expected auto, paper or MIN:MAX:N".into()));
                };
                let lo: f64 = lo
                    .parse()
                    .map_err(|_| invalid(format!("MIN '{lo}' is not a number")))?;
                let hi: f64 = hi
                    .parse()
                    .map_err(|_| invalid(format!("MAX '{hi}' is not a number")))?;
                let n: usize = n
                    .parse()
                    .map_err(|_| invalid(format!("N '{n}' is not a whole number")))?;
                Bins::new(lo, hi, n)
                    .map(BinSpec::Fixed)
                    .map_err(|e| invalid(e.to_string()))
            }
        }
    }

    /// How the bins are chosen, in words (the report's `bins_mode`).
    pub(super) fn mode(&self) -> String {
        match self {
            BinSpec::Auto { percentile, count } => {
                format!("auto: 0 to the reference's {percentile}th percentile, {count} bins")
            }
            BinSpec::Paper => "paper: 0-20 cm/s, 1 cm/s bins".into(),
            BinSpec::Fixed(b) => format!("fixed: {}..{}, {} bins", b.min, b.max, b.count),
        }
    }
}

/// Options of an evaluation.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Joints APE, MAE, kinematics and CCA are computed over. Default: all.
    pub joints: JointSet,
    /// cm/s (default) or per-frame units for speed, acceleration, jerk and histogram bins.
    pub time_base: TimeBase,
    /// Histogram bins. Default: auto (99.5th percentile of the reference, 40 bins).
    pub bins: BinSpec,
    /// Joint sets whose speed histograms are compared. Default: all, elbows, wrists.
    pub histogram_sets: Vec<JointSet>,
    /// CCA reduction. Default: 10 principal components.
    pub cca: CcaOptions,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            joints: JointSet::All,
            time_base: TimeBase::PerSecond,
            bins: BinSpec::default(),
            histogram_sets: vec![JointSet::All, JointSet::Elbows, JointSet::Wrists],
            cca: CcaOptions::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_parse() {
        assert_eq!(BinSpec::parse("paper").expect("paper"), BinSpec::Paper);
        assert_eq!(BinSpec::parse("auto").expect("auto"), BinSpec::default());
        let BinSpec::Fixed(b) = BinSpec::parse("0:50:25").expect("fixed") else {
            panic!("not fixed")
        };
        assert_eq!((b.min, b.max, b.count), (0.0, 50.0, 25));
        assert!(BinSpec::parse("5:1:3").is_err());
        assert!(BinSpec::parse("0:x:3").is_err());
    }
}
