//! Evaluation of predicted motion against a reference, as the paper's Tables 1–3 report it.
//!
//! Motions are paired by name ([`load_set`] reads a directory or files, naming each motion for
//! its file); every set is cut,
//! per name, to the common length of the reference and all systems, so every row is computed on
//! the same frames. [`evaluate`] then computes, per sequence and as mean ± std over sequences:
//! APE and MAE to the reference, mean speed / acceleration / jerk, the first canonical
//! correlation, and Hellinger distances between speed histograms (per sequence and pooled) for
//! all joints, elbows and wrists, using the same bins for every set.
//!
//! That is the paper preset. [`evaluate_preset`] runs either [`Preset`]: [`Preset::Paper`]
//! (what [`evaluate`] computes) or [`Preset::Genea2022`], the GENEA 2022 challenge's numerical
//! evaluation scripts reproduced convention for convention ([`genea`]); both give a [`Report`].
//!
//! ```
//! use gesture_core::eval::{evaluate, EvalOptions, SystemInput};
//! use gesture_core::Motion;
//! use ndarray::Array2;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let take = |f: f64| -> Result<Motion, gesture_core::motion::MotionError> {
//!     let rows = Array2::from_shape_fn((40, 3), |(t, c)| f * (t as f64 * 0.3 + c as f64).sin());
//!     Ok(Motion::new(rows, 20.0)?.with_name("take"))
//! };
//! let system = SystemInput { name: "model".into(), sequences: vec![take(2.0)?] };
//! let report = evaluate(&[take(1.0)?], &[system], &EvalOptions::default())?;
//! assert!(report.systems[0].speed.mean > report.reference.speed.mean);
//! # Ok(()) }
//! ```

mod error;
pub mod genea;
mod histograms;
mod input;
mod kinematics;
mod options;
mod pairing;
mod pool;
mod preset;
mod report;
mod scoring;
mod table;

pub use error::EvalError;
pub use genea::{Genea2022Report, Genea2022Sequence, Genea2022Set, HistogramSpec};
pub use input::{load_set, set_name};
pub use options::{BinSpec, EvalOptions};
pub use preset::{evaluate_preset, Preset, Report};
pub use report::{
    EvalReport, HellingerReport, HistogramSet, SequenceFigures, SequenceInfo, SystemReport,
};

use crate::metrics::{select_joints, Derivative, JointSet, MetricsError, PrincipalBasis, Unit};
use crate::Motion;
use histograms::{plan_set, SetPlan};
use kinematics::{kinematics, Kinematics};
use ndarray::{s, Array2};
use pairing::{check_names, common_fps, common_lengths, key, pair_by_name, source};
use pool::par_map;
use scoring::Context;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// One predicted set of motions: a system.
#[derive(Debug, Clone)]
pub struct SystemInput {
    /// Name shown in the table.
    pub name: String,
    /// Its motions, one per reference name (each must have a [name](Motion::name)).
    pub sequences: Vec<Motion>,
}

/// Evaluates every system against the reference (see the module docs for what is computed).
/// Every motion needs a [name](Motion::name): motions pair by name.
pub fn evaluate(
    reference: &[Motion],
    systems: &[SystemInput],
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    let first = reference.first().ok_or_else(|| EvalError::NoInputs {
        path: PathBuf::from("<reference>"),
    })?;
    check_names(reference, systems)?;
    let fps = common_fps(first.fps(), reference, systems)?;
    let tb = options.time_base;
    let (refs, paired) = pair_by_name(reference, systems)?;
    let frames = common_lengths(&refs, &paired)?;
    let cut = |seq: &Motion, f: usize| seq.rows().slice(s![..f, ..]).to_owned();
    let ref_pos: Vec<Array2<f64>> = refs.iter().zip(&frames).map(|(r, &f)| cut(r, f)).collect();

    // Main joint set, resolved on each reference sequence.
    let ref_main: Vec<Vec<usize>> = refs
        .iter()
        .map(|r| {
            options
                .joints
                .resolve(r.names(), r.joint_count())
                .map_err(|e| EvalError::JointSet {
                    path: source(r),
                    source: e,
                })
        })
        .collect::<Result<_, _>>()?;
    let ref_kin: Vec<Kinematics> = par_map(&refs, |i, r| {
        kinematics(ref_pos[i].view(), &ref_main[i], tb, fps, key(r))
    })
    .into_iter()
    .collect::<Result<_, _>>()?;

    // Histogram sets: resolve on the reference, choose bins, bin the reference.
    let mut set_list: Vec<JointSet> = options.histogram_sets.clone();
    if !set_list.contains(&options.joints) {
        set_list.push(options.joints.clone());
    }
    let plans: Vec<SetPlan> = set_list
        .iter()
        .map(|set| plan_set(set, &refs, &ref_kin, &options.bins, tb, fps))
        .collect();

    // CCA bases of the reference, once per sequence.
    let ref_bases: Vec<Result<PrincipalBasis, MetricsError>> = par_map(&ref_pos, |i, p| {
        PrincipalBasis::new(select_joints(p.view(), &ref_main[i]).view(), &options.cca)
    });

    let ctx = Context {
        refs: &refs,
        frames: &frames,
        ref_pos: &ref_pos,
        ref_main: &ref_main,
        ref_kin: &ref_kin,
        ref_bases: &ref_bases,
        plans: &plans,
        tb,
        fps,
        cca: options.cca,
    };
    let reference_report = ctx.reference_report();
    let system_reports = systems
        .iter()
        .zip(&paired)
        .map(|(sys, seqs)| ctx.system_report(&sys.name, seqs))
        .collect::<Result<Vec<_>, _>>()?;

    let units = BTreeMap::from([
        ("ape", Unit::Cm),
        ("mae", Unit::Cm),
        ("mae_xyz", Unit::Cm),
        ("speed", tb.unit(Derivative::Speed)),
        ("acceleration", tb.unit(Derivative::Acceleration)),
        ("jerk", tb.unit(Derivative::Jerk)),
        ("bins", tb.unit(Derivative::Speed)),
        ("hellinger", Unit::Dimensionless),
        ("histogram", Unit::Dimensionless),
        ("cca", Unit::Dimensionless),
        ("outside_fraction", Unit::Dimensionless),
    ]);
    Ok(EvalReport {
        fps,
        time_base: tb,
        units,
        joints: options.joints.label(),
        joint_count: ref_main.first().map_or(0, Vec::len),
        sequences: refs
            .iter()
            .zip(&frames)
            .map(|(r, &f)| SequenceInfo {
                name: key(r).to_string(),
                frames: f,
            })
            .collect(),
        cca_components: options.cca.components,
        bins_mode: options.bins.mode(),
        histogram_sets: plans
            .iter()
            .map(|p| HistogramSet {
                set: p.label.clone(),
                available: p.bins.is_some(),
                note: p.note.clone(),
                joints: p.ref_idx.first().map_or(0, Vec::len),
                bins: p.bins,
                edges: p.bins.map(|b| b.edges()).unwrap_or_default(),
                unit: tb.unit(Derivative::Speed),
            })
            .collect(),
        reference: reference_report,
        systems: system_reports,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(name: &str, frames: usize, shift: f64, named: bool) -> Motion {
        let names = [
            "Hips",
            "LeftForeArm",
            "RightForeArm",
            "LeftHand",
            "RightHand",
        ];
        let rows = Array2::from_shape_fn((frames, 15), |(t, c)| {
            let t = t as f64 / 20.0;
            (c as f64 + 1.0) * (1.7 * t + c as f64).sin() + shift
        });
        let m = Motion::new(rows, 20.0).expect("motion").with_name(name);
        match named {
            true => m
                .with_names(names.iter().map(|s| s.to_string()).collect())
                .expect("names"),
            false => m,
        }
    }

    #[test]
    fn shifted_copy_has_ape_of_the_shift_and_matching_kinematics() {
        // every coordinate +1 cm: distance sqrt(3) per joint; motion unchanged.
        let reference = vec![seq("a", 60, 0.0, true), seq("b", 50, 0.0, true)];
        let sys = SystemInput {
            name: "shifted".into(),
            sequences: vec![seq("b", 45, 1.0, true), seq("a", 70, 1.0, true)],
        };
        let r = evaluate(&reference, &[sys], &EvalOptions::default()).expect("eval");
        let frames: Vec<usize> = r.sequences.iter().map(|s| s.frames).collect();
        assert_eq!(frames, vec![60, 45], "cut to the common length per name");
        let s = &r.systems[0];
        let ape = s.ape.expect("ape");
        assert!((ape.mean - 3f64.sqrt()).abs() < 1e-12 && ape.std < 1e-12);
        assert!((s.speed.mean - r.reference.speed.mean).abs() < 1e-9);
        assert_eq!(s.speed.unit, Unit::CmPerSecond);
        assert!((s.cca.expect("cca").mean - 1.0).abs() < 1e-9);
        for h in &s.hellinger {
            assert!(h.available, "{}", h.set);
            assert!(h.pooled.expect("pooled") < 1e-6, "{} {:?}", h.set, h.pooled);
        }
    }

    #[test]
    fn unnamed_joints_only_have_the_all_set() {
        let reference = vec![seq("a", 40, 0.0, false)];
        let sys = SystemInput {
            name: "x".into(),
            sequences: vec![seq("a", 40, 0.0, false)],
        };
        let r = evaluate(&reference, &[sys], &EvalOptions::default()).expect("eval");
        let avail: Vec<bool> = r.histogram_sets.iter().map(|h| h.available).collect();
        assert_eq!(avail, vec![true, false, false]);
        assert!(r.histogram_sets[1]
            .note
            .as_deref()
            .unwrap_or("")
            .contains("joint names"));
    }

    #[test]
    fn motions_without_a_name_cannot_be_paired() {
        let unnamed = Motion::new(Array2::zeros((40, 3)), 20.0).expect("motion");
        let sys = SystemInput {
            name: "x".into(),
            sequences: vec![unnamed],
        };
        let reference = vec![seq("a", 40, 0.0, false)];
        let err = evaluate(&reference, &[sys], &EvalOptions::default()).expect_err("unnamed");
        assert!(err.is_usage());
        assert!(
            err.to_string().contains("motion 0 of x has no name"),
            "{err}"
        );
    }

    #[test]
    fn unmatched_names_are_listed() {
        let reference = vec![seq("a", 40, 0.0, false), seq("b", 40, 0.0, false)];
        let sys = SystemInput {
            name: "x".into(),
            sequences: vec![seq("a", 40, 0.0, false), seq("c", 40, 0.0, false)],
        };
        let err = evaluate(&reference, &[sys], &EvalOptions::default()).expect_err("unmatched");
        assert!(err.is_usage());
        let msg = err.to_string();
        assert!(
            msg.contains("only in the reference: [b]") && msg.contains("predictions: [c]"),
            "{msg}"
        );
    }
}
