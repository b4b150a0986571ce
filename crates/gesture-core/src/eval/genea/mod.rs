//! The GENEA 2022 challenge's numerical evaluation (`genea-workshop/genea_numerical_evaluations`:
//! `calk_jerk_or_acceleration.py`, `calc_histogram.py`, `hellinger_distance.py`, `calc_cca.py`),
//! reproduced on loaded [`Motion`]s; see [`Genea2022Report`] for the conventions and
//! `docs/genea2022.md` for how they differ from the paper preset.

mod cca;
mod measures;
mod report;
mod table;

pub use cca::CONSTANT_STD;
pub use measures::{ASSUMED_FPS, BIN_TOP, BIN_WIDTH, DROPPED_COLUMNS};
pub use report::{Genea2022Report, Genea2022Sequence, Genea2022Set, HistogramSpec};

use super::pairing::{check_names, common_fps, key, pair_by_name, source};
use super::pool::par_map;
use super::{EvalError, SystemInput};
use crate::metrics::{MeanStd, Unit};
use crate::Motion;
use measures::{average_derivative, bin_edges, hellinger, velocities, Counts};
use ndarray::{concatenate, s, ArrayView2, Axis};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// One sequence's figures that need no reference.
struct Own {
    acceleration: f64,
    jerk: f64,
    counts: Counts,
}

/// Acceleration, jerk and velocity counts of one whole sequence.
fn own_figures(m: &Motion, edges: &[f64]) -> Result<Own, EvalError> {
    if m.frames() < 4 {
        return Err(EvalError::TooShort {
            name: key(m).to_string(),
            frames: m.frames(),
        });
    }
    let err = |source| EvalError::Metrics {
        sequence: key(m).to_string(),
        source,
    };
    let rows = m.rows();
    let mut counts = Counts::new(edges);
    counts.add(edges, velocities(rows).map_err(err)?.iter());
    Ok(Own {
        acceleration: average_derivative(rows, 2).map_err(err)?,
        jerk: average_derivative(rows, 3).map_err(err)?,
        counts,
    })
}

/// A system's CCA figures: per sequence the frames scored and the value, and the global value.
type CcaFigures = (Vec<(usize, Option<f64>)>, Option<f64>);

/// A set's report from its sequences' figures (`cca` absent for the reference).
fn set_report(
    name: &str,
    seqs: &[&Motion],
    own: Vec<Own>,
    edges: &[f64],
    cca: Option<CcaFigures>,
) -> Genea2022Set {
    let mut pooled = Counts::new(edges);
    for o in &own {
        pooled.merge(&o.counts);
    }
    let (per_cca, cca_global) = match cca {
        Some((per, global)) => (Some(per), global),
        None => (None, None),
    };
    let defined: Vec<f64> = per_cca.iter().flatten().filter_map(|c| c.1).collect();
    let acc: Vec<f64> = own.iter().map(|o| o.acceleration).collect();
    let jerk: Vec<f64> = own.iter().map(|o| o.jerk).collect();
    let values = pooled.bins.iter().sum::<u64>() + pooled.outside;
    Genea2022Set {
        name: name.to_string(),
        acceleration: MeanStd::of(&acc, Unit::CmPerSecond2).unwrap_or(MeanStd {
            mean: f64::NAN,
            std: f64::NAN,
            n: 0,
            unit: Unit::CmPerSecond2,
        }),
        jerk: MeanStd::of(&jerk, Unit::CmPerSecond3).unwrap_or(MeanStd {
            mean: f64::NAN,
            std: f64::NAN,
            n: 0,
            unit: Unit::CmPerSecond3,
        }),
        hellinger: None,
        cca_global,
        cca: MeanStd::of(&defined, Unit::Dimensionless),
        cca_undefined: per_cca.as_ref().map_or(0, |p| p.len() - defined.len()),
        velocity_histogram: pooled.bins,
        velocity_outside: pooled.outside,
        velocity_values: values,
        per_sequence: seqs
            .iter()
            .zip(&own)
            .enumerate()
            .map(|(i, (m, o))| Genea2022Sequence {
                name: key(m).to_string(),
                frames: m.frames(),
                acceleration: o.acceleration,
                jerk: o.jerk,
                cca_frames: per_cca.as_ref().map(|p| p[i].0),
                cca: per_cca.as_ref().and_then(|p| p[i].1),
            })
            .collect(),
    }
}

/// `calc_cca.py` for one system: each pair cut to its common length and scored on its own, and
/// all cut pairs concatenated and scored once.
fn cca_figures(refs: &[&Motion], seqs: &[&Motion]) -> CcaFigures {
    let pairs: Vec<(ArrayView2<'_, f64>, ArrayView2<'_, f64>)> = refs
        .iter()
        .zip(seqs)
        .map(|(r, p)| {
            let f = r.frames().min(p.frames());
            (
                r.rows().slice_move(s![..f, ..]),
                p.rows().slice_move(s![..f, ..]),
            )
        })
        .collect();
    let per = par_map(&pairs, |_, (r, p)| (r.nrows(), cca::cca_score(*r, *p)));
    let preds: Vec<ArrayView2<'_, f64>> = pairs.iter().map(|p| p.1).collect();
    let gts: Vec<ArrayView2<'_, f64>> = pairs.iter().map(|p| p.0).collect();
    let global = match (concatenate(Axis(0), &preds), concatenate(Axis(0), &gts)) {
        (Ok(pred), Ok(gt)) => cca::cca_score(pred.view(), gt.view()),
        _ => None,
    };
    (per, global)
}

/// Refuses a predicted sequence whose joint count is not its reference's.
fn check_joints(system: &str, refs: &[&Motion], seqs: &[&Motion]) -> Result<(), EvalError> {
    for (r, p) in refs.iter().zip(seqs) {
        if r.joint_count() != p.joint_count() {
            return Err(EvalError::JointMismatch {
                system: system.to_string(),
                path: source(p),
                reason: format!(
                    "{} joints, the reference has {}",
                    p.joint_count(),
                    r.joint_count()
                ),
            });
        }
    }
    Ok(())
}

/// Runs the GENEA 2022 measures on the reference and every system (paired by name).
pub(super) fn evaluate(
    reference: &[Motion],
    systems: &[SystemInput],
) -> Result<Genea2022Report, EvalError> {
    let first = reference.first().ok_or_else(|| EvalError::NoInputs {
        path: PathBuf::from("<reference>"),
    })?;
    check_names(reference, systems)?;
    let data_fps = common_fps(first.fps(), reference, systems)?;
    let (refs, paired) = pair_by_name(reference, systems)?;
    for (sys, seqs) in systems.iter().zip(&paired) {
        check_joints(&sys.name, &refs, seqs)?;
    }
    let edges = bin_edges();
    let own_of = |seqs: &[&Motion]| -> Result<Vec<Own>, EvalError> {
        par_map(seqs, |_, m| own_figures(m, &edges))
            .into_iter()
            .collect()
    };
    let reference_report = set_report("ground truth", &refs, own_of(&refs)?, &edges, None);
    let mut system_reports = Vec::with_capacity(systems.len());
    for (sys, seqs) in systems.iter().zip(&paired) {
        let own = own_of(seqs)?;
        let mut rep = set_report(&sys.name, seqs, own, &edges, Some(cca_figures(&refs, seqs)));
        rep.hellinger = hellinger(
            &reference_report.velocity_histogram,
            &rep.velocity_histogram,
        );
        system_reports.push(rep);
    }
    let units = BTreeMap::from([
        ("acceleration", Unit::CmPerSecond2),
        ("jerk", Unit::CmPerSecond3),
        ("edges", Unit::CmPerSecond),
        ("hellinger", Unit::Dimensionless),
        ("cca", Unit::Dimensionless),
    ]);
    let columns = first.rows().ncols();
    Ok(Genea2022Report {
        preset: "genea2022",
        assumed_fps: ASSUMED_FPS,
        data_fps,
        units,
        joint_count: first.joint_count(),
        histogram: HistogramSpec {
            dropped_columns: DROPPED_COLUMNS,
            triplets: columns.saturating_sub(DROPPED_COLUMNS) / 3,
            width: BIN_WIDTH,
            count: edges.len() - 1,
            edges,
            unit: Unit::CmPerSecond,
        },
        sequences: refs.iter().map(|r| key(r).to_string()).collect(),
        reference: reference_report,
        systems: system_reports,
    })
}

#[cfg(test)]
mod tests;
