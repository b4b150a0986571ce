//! Speed histograms per joint set: each set resolved on the reference, its bins chosen, and the
//! reference binned once ([`SetPlan`]).

use super::kinematics::{speed_values, Kinematics};
use super::{BinSpec, HellingerReport, Motion};
use crate::metrics::{Bins, Histogram, JointSet, TimeBase};

/// A histogram set resolved on the reference.
pub(super) struct SetPlan {
    pub(super) label: String,
    /// Per reference sequence: joint indices.
    pub(super) ref_idx: Vec<Vec<usize>>,
    pub(super) bins: Option<Bins>,
    pub(super) note: Option<String>,
    /// Per reference sequence histograms (when available).
    pub(super) ref_hists: Vec<Histogram>,
    pub(super) ref_pooled: Option<Histogram>,
}

/// Resolves joint set `set` on every reference sequence, chooses its bins by `spec` and bins
/// the reference's speeds; a set that does not resolve or has no bins carries a note instead.
pub(super) fn plan_set(
    set: &JointSet,
    refs: &[&Motion],
    ref_kin: &[Kinematics],
    spec: &BinSpec,
    tb: TimeBase,
    fps: f64,
) -> SetPlan {
    let mut plan = SetPlan {
        label: set.label(),
        ref_idx: Vec::new(),
        bins: None,
        note: None,
        ref_hists: Vec::new(),
        ref_pooled: None,
    };
    for r in refs {
        match set.resolve(r.names(), r.joint_count()) {
            Ok(idx) => plan.ref_idx.push(idx),
            Err(e) => {
                plan.note = Some(format!("{}: {e}", r.describe()));
                plan.ref_idx.clear();
                return plan;
            }
        }
    }
    let bins = match spec {
        BinSpec::Auto { percentile, count } => {
            let values: Vec<f64> = ref_kin
                .iter()
                .zip(&plan.ref_idx)
                .flat_map(|(k, idx)| speed_values(k, idx))
                .collect();
            Bins::covering(&values, *percentile, *count)
        }
        BinSpec::Paper => Ok(Bins::paper(match tb {
            TimeBase::PerFrame => Some(fps),
            TimeBase::PerSecond => None,
        })),
        BinSpec::Fixed(b) => Ok(*b),
    };
    let bins = match bins {
        Ok(b) => b,
        Err(e) => {
            plan.note = Some(format!("no bins for the reference's speeds: {e}"));
            return plan;
        }
    };
    let mut pooled = Histogram::new(bins);
    for (k, idx) in ref_kin.iter().zip(&plan.ref_idx) {
        let h = Histogram::of(bins, speed_values(k, idx));
        // Same bins by construction: merging cannot fail.
        let _ = pooled.merge(&h);
        plan.ref_hists.push(h);
    }
    plan.bins = Some(bins);
    plan.ref_pooled = Some(pooled);
    plan
}

/// The report of a histogram set that could not be compared, with why (`note`).
pub(super) fn unavailable(label: &str, note: Option<String>) -> HellingerReport {
    HellingerReport {
        set: label.to_string(),
        available: false,
        note,
        per_sequence: None,
        undefined: 0,
        pooled: None,
        outside_fraction: None,
        histogram: Vec::new(),
    }
}
