//! Scoring each set against the reference: per-sequence figures (APE, MAE, kinematics, CCA,
//! Hellinger distances), pooled histograms, and their summary as a [`SystemReport`].

use super::histograms::{unavailable, SetPlan};
use super::kinematics::{kinematics, speed_values, Kinematics};
use super::pairing::{key, map_joints, source};
use super::pool::par_map;
use super::{EvalError, HellingerReport, Motion, SequenceFigures, SystemReport};
use crate::metrics::{
    average_position_error, mean_absolute_error, select_joints, CcaOptions, Derivative, Histogram,
    MeanStd, MetricsError, PrincipalBasis, TimeBase, Unit,
};
use ndarray::{s, Array2};
use std::collections::BTreeMap;

/// What every set is compared with: the reference, paired, cut and analysed once.
pub(super) struct Context<'a> {
    pub(super) refs: &'a [&'a Motion],
    pub(super) frames: &'a [usize],
    pub(super) ref_pos: &'a [Array2<f64>],
    pub(super) ref_main: &'a [Vec<usize>],
    pub(super) ref_kin: &'a [Kinematics],
    pub(super) ref_bases: &'a [Result<PrincipalBasis, MetricsError>],
    pub(super) plans: &'a [SetPlan],
    pub(super) tb: TimeBase,
    pub(super) fps: f64,
    pub(super) cca: CcaOptions,
}

/// Per-sequence figures of one system before summarising.
struct Collected {
    per_sequence: Vec<SequenceFigures>,
    hellinger: Vec<HellingerReport>,
}

impl Context<'_> {
    /// The unit of derivative `d` in this evaluation's time base.
    fn unit(&self, d: Derivative) -> Unit {
        self.tb.unit(d)
    }

    /// Mean ± std over the sequences of one set.
    fn summarise(&self, name: &str, c: Collected, paired: bool) -> SystemReport {
        let seqs = &c.per_sequence;
        let col = |f: &dyn Fn(&SequenceFigures) -> Option<f64>| -> Vec<f64> {
            seqs.iter().filter_map(f).collect()
        };
        let speed = col(&|s| Some(s.speed));
        let acc = col(&|s| Some(s.acceleration));
        let jerk = col(&|s| Some(s.jerk));
        let ape = col(&|s| s.ape);
        let cca = col(&|s| s.cca);
        let mae_c = |c: usize| col(&|s| s.mae_xyz.map(|m| m[c]));
        let mae_all = col(&|s| s.mae_xyz.map(|m| (m[0] + m[1] + m[2]) / 3.0));
        let summary = |v: &[f64], u| {
            MeanStd::of(v, u).unwrap_or(MeanStd {
                mean: f64::NAN,
                std: f64::NAN,
                n: 0,
                unit: u,
            })
        };
        let mae_xyz = if paired {
            match (
                MeanStd::of(&mae_c(0), Unit::Cm),
                MeanStd::of(&mae_c(1), Unit::Cm),
                MeanStd::of(&mae_c(2), Unit::Cm),
            ) {
                (Some(x), Some(y), Some(z)) => Some([x, y, z]),
                _ => None,
            }
        } else {
            None
        };
        SystemReport {
            name: name.to_string(),
            ape: MeanStd::of(&ape, Unit::Cm),
            mae: MeanStd::of(&mae_all, Unit::Cm),
            mae_xyz,
            speed: summary(&speed, self.unit(Derivative::Speed)),
            acceleration: summary(&acc, self.unit(Derivative::Acceleration)),
            jerk: summary(&jerk, self.unit(Derivative::Jerk)),
            cca: MeanStd::of(&cca, Unit::Dimensionless),
            cca_undefined: if paired { seqs.len() - cca.len() } else { 0 },
            hellinger: c.hellinger,
            per_sequence: c.per_sequence,
        }
    }

    /// The reference's own row: its kinematics, and its histograms against themselves.
    pub(super) fn reference_report(&self) -> SystemReport {
        let mut per_sequence = Vec::with_capacity(self.refs.len());
        for (i, r) in self.refs.iter().enumerate() {
            let k = &self.ref_kin[i];
            let mut hellinger = BTreeMap::new();
            let mut outside = BTreeMap::new();
            for p in self.plans.iter().filter(|p| p.bins.is_some()) {
                let h = &p.ref_hists[i];
                hellinger.insert(p.label.clone(), h.hellinger(h).ok());
                outside.insert(p.label.clone(), h.outside_fraction());
            }
            per_sequence.push(SequenceFigures {
                name: key(r).to_string(),
                frames: self.frames[i],
                ape: None,
                mae_xyz: None,
                speed: k.speed,
                acceleration: k.acceleration,
                jerk: k.jerk,
                cca: None,
                hellinger,
                outside_fraction: outside,
            });
        }
        let hellinger = self
            .plans
            .iter()
            .map(|p| match &p.ref_pooled {
                Some(pooled) => {
                    let per: Vec<f64> = p
                        .ref_hists
                        .iter()
                        .filter_map(|h| h.hellinger(h).ok())
                        .collect();
                    HellingerReport {
                        set: p.label.clone(),
                        available: true,
                        note: None,
                        undefined: p.ref_hists.len() - per.len(),
                        per_sequence: MeanStd::of(&per, Unit::Dimensionless),
                        pooled: pooled.hellinger(pooled).ok(),
                        outside_fraction: Some(pooled.outside_fraction()),
                        histogram: pooled.relative_frequencies().unwrap_or_default(),
                    }
                }
                None => unavailable(&p.label, p.note.clone()),
            })
            .collect();
        self.summarise(
            "ground truth",
            Collected {
                per_sequence,
                hellinger,
            },
            false,
        )
    }

    /// The row of system `name`, whose sequences `seqs` pair with the reference's in order.
    pub(super) fn system_report(
        &self,
        name: &str,
        seqs: &[&Motion],
    ) -> Result<SystemReport, EvalError> {
        let mismatch = |seq: &Motion, reason: String| EvalError::JointMismatch {
            system: name.to_string(),
            path: source(seq),
            reason,
        };
        // Per sequence (in parallel): figures, and per plan its histogram or why there is none.
        let results = par_map(seqs, |i, pred| {
            let r = self.refs[i];
            let f = self.frames[i];
            let pos = pred.rows().slice_move(s![..f, ..]);
            let main = map_joints(r, &self.ref_main[i], pred).map_err(|e| mismatch(pred, e))?;
            let k = kinematics(pos, &main, self.tb, self.fps, key(pred))?;
            let ref_sel = select_joints(self.ref_pos[i].view(), &self.ref_main[i]);
            let pred_sel = select_joints(pos, &main);
            let wrap = |source| EvalError::Metrics {
                sequence: key(pred).to_string(),
                source,
            };
            let ape = average_position_error(ref_sel.view(), pred_sel.view()).map_err(wrap)?;
            let mae = mean_absolute_error(ref_sel.view(), pred_sel.view()).map_err(wrap)?;
            let cca = match &self.ref_bases[i] {
                Ok(rb) => PrincipalBasis::new(pred_sel.view(), &self.cca)
                    .and_then(|pb| rb.canonical_correlation(&pb))
                    .ok(),
                Err(_) => None,
            };
            let mut hellinger = BTreeMap::new();
            let mut outside = BTreeMap::new();
            let mut hists = Vec::with_capacity(self.plans.len());
            for p in self.plans {
                let Some(bins) = p.bins else {
                    hists.push(Err(p.note.clone().unwrap_or_default()));
                    continue;
                };
                let idx = match map_joints(r, &p.ref_idx[i], pred) {
                    Ok(idx) => idx,
                    Err(e) => {
                        hists.push(Err(format!("{}: {e}", pred.describe())));
                        continue;
                    }
                };
                let h = Histogram::of(bins, speed_values(&k, &idx));
                hellinger.insert(p.label.clone(), p.ref_hists[i].hellinger(&h).ok());
                outside.insert(p.label.clone(), h.outside_fraction());
                hists.push(Ok(h));
            }
            let figures = SequenceFigures {
                name: key(pred).to_string(),
                frames: f,
                ape: Some(ape),
                mae_xyz: Some(mae),
                speed: k.speed,
                acceleration: k.acceleration,
                jerk: k.jerk,
                cca,
                hellinger,
                outside_fraction: outside,
            };
            Ok::<_, EvalError>((figures, hists))
        });
        // Pool in sequence order: per plan the summed histogram, distances, undefined count.
        let mut pooled: Vec<Result<Histogram, String>> = self
            .plans
            .iter()
            .map(|p| match p.bins {
                Some(b) => Ok(Histogram::new(b)),
                None => Err(p.note.clone().unwrap_or_default()),
            })
            .collect();
        let mut distances: Vec<Vec<f64>> = vec![Vec::new(); self.plans.len()];
        let mut undefined = vec![0usize; self.plans.len()];
        let mut per_sequence = Vec::with_capacity(seqs.len());
        for result in results {
            let (figures, hists) = result?;
            for (j, h) in hists.into_iter().enumerate() {
                match (h, &mut pooled[j]) {
                    (Ok(h), Ok(pool)) => {
                        let _ = pool.merge(&h);
                        match figures
                            .hellinger
                            .get(&self.plans[j].label)
                            .copied()
                            .flatten()
                        {
                            Some(d) => distances[j].push(d),
                            None => undefined[j] += 1,
                        }
                    }
                    (Err(note), slot @ Ok(_)) => *slot = Err(note),
                    _ => {}
                }
            }
            per_sequence.push(figures);
        }
        let hellinger = self
            .plans
            .iter()
            .zip(pooled)
            .enumerate()
            .map(|(j, (p, pool))| match (pool, &p.ref_pooled) {
                (Ok(pool), Some(ref_pool)) => HellingerReport {
                    set: p.label.clone(),
                    available: true,
                    note: None,
                    per_sequence: MeanStd::of(&distances[j], Unit::Dimensionless),
                    undefined: undefined[j],
                    pooled: ref_pool.hellinger(&pool).ok(),
                    outside_fraction: Some(pool.outside_fraction()),
                    histogram: pool.relative_frequencies().unwrap_or_default(),
                },
                (Err(note), _) => unavailable(&p.label, Some(note)),
                (Ok(_), None) => unavailable(&p.label, p.note.clone()),
            })
            .collect();
        Ok(self.summarise(
            name,
            Collected {
                per_sequence,
                hellinger,
            },
            true,
        ))
    }
}
