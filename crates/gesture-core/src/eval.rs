//! Evaluation of predicted motion against a reference, as the paper's Tables 1–3 report it.
//!
//! Sequences are paired by base name ([`load_set`] reads a directory or files); every set is cut,
//! per name, to the common length of the reference and all systems, so every row is computed on
//! the same frames. [`evaluate`] then computes, per sequence and as mean ± std over sequences:
//! APE and MAE to the reference, mean speed / acceleration / jerk, the first canonical
//! correlation, and Hellinger distances between speed histograms (per sequence and pooled) for
//! all joints, elbows and wrists, using the same bins for every set.
//!
//! ```
//! use gesture_core::eval::{evaluate, EvalOptions, Sequence, SystemInput};
//! use ndarray::Array2;
//! let seq = |f: f64| Sequence {
//!     name: "take".into(),
//!     positions: Array2::from_shape_fn((40, 3), |(t, c)| f * (t as f64 * 0.3 + c as f64).sin()),
//!     joint_names: None,
//!     fps: 20.0,
//!     source: "take.npy".into(),
//! };
//! let system = SystemInput { name: "model".into(), sequences: vec![seq(2.0)] };
//! let report = evaluate(&[seq(1.0)], &[system], &EvalOptions::default())?;
//! assert!(report.systems[0].speed.mean > report.reference.speed.mean);
//! # Ok::<(), gesture_core::eval::EvalError>(())
//! ```

mod input;
mod report;

pub use input::{
    base_name, collect_inputs, load_clip, load_clip_with, load_sequence, load_sequence_with,
    load_set, load_set_with, Clip, Sequence,
};
pub use report::{
    EvalReport, HellingerReport, HistogramSet, SequenceFigures, SequenceInfo, SystemReport,
};

use crate::metrics::{
    average_position_error, difference_norms, mean_absolute_error, select_joints, Bins, CcaOptions,
    Derivative, Histogram, JointSet, MeanStd, MetricsError, PrincipalBasis, TimeBase, Unit,
};
use ndarray::{s, Array2, ArrayView2};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

/// What can go wrong in an evaluation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// A file or directory could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A `.npy` file that is not a float32/float64 array.
    #[error("{}: {reason}", path.display())]
    Npy {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An array of the wrong shape.
    #[error("{}: array of shape {shape:?}: {reason}", path.display())]
    BadShape {
        /// The file.
        path: PathBuf,
        /// Its shape.
        shape: Vec<usize>,
        /// What was expected.
        reason: String,
    },
    /// A NaN or infinite position.
    #[error("{}: non-finite value at frame {frame}, column {column}", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Frame (row).
        frame: usize,
        /// Column.
        column: usize,
    },
    /// A malformed JSON sidecar.
    #[error("{} line {line}: {reason}", path.display())]
    Sidecar {
        /// The sidecar file.
        path: PathBuf,
        /// Line of the problem (1-based; 0 when not tied to a line).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The sidecar names a different number of joints than the array holds.
    #[error("{}: names {named} joints but the array has {columns} columns ({} joints)", path.display(), columns / 3)]
    SidecarJoints {
        /// The sidecar file.
        path: PathBuf,
        /// Joints named.
        named: usize,
        /// Columns in the array.
        columns: usize,
    },
    /// A frame rate that is not a positive number.
    #[error("{}: invalid frame rate {fps}", path.display())]
    BadFps {
        /// The file.
        path: PathBuf,
        /// The rate.
        fps: f64,
    },
    /// A BVH file could not be read (the reader's message names the file and line).
    #[error(transparent)]
    BvhFile(crate::bvh::BvhError),
    /// A BVH input could not be read or turned into positions.
    #[error("{}: {reason}", path.display())]
    Bvh {
        /// The file.
        path: PathBuf,
        /// What went wrong (the BVH reader's messages carry line numbers).
        reason: String,
    },
    /// A file that is neither `.npy` nor `.bvh`.
    #[error("{}: unsupported input (expected .npy positions or .bvh)", path.display())]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },
    /// An input path that does not exist.
    #[error("{}: no such file or directory", path.display())]
    MissingPath {
        /// The path given.
        path: PathBuf,
    },
    /// A directory without `.npy` / `.bvh` files, or an empty set.
    #[error("{}: no .npy or .bvh sequences found", path.display())]
    NoInputs {
        /// The directory.
        path: PathBuf,
    },
    /// Two sequences of one set share a base name.
    #[error("two sequences named '{name}': {} and {}", first.display(), second.display())]
    DuplicateName {
        /// The base name.
        name: String,
        /// First file.
        first: PathBuf,
        /// Second file.
        second: PathBuf,
    },
    /// Reference and predicted sets do not hold the same base names.
    #[error("system '{system}': unmatched sequence names: only in the reference: [{}]; only in the predictions: [{}]", only_in_reference.join(", "), only_in_predicted.join(", "))]
    UnmatchedNames {
        /// The predicted set.
        system: String,
        /// Names missing from the predictions.
        only_in_reference: Vec<String>,
        /// Names missing from the reference.
        only_in_predicted: Vec<String>,
    },
    /// Sequences at different frame rates (resample them first).
    #[error("{}: {fps} fps, but the reference is at {expected} fps; resample first", path.display())]
    FpsMismatch {
        /// The file.
        path: PathBuf,
        /// Its rate.
        fps: f64,
        /// The reference's rate.
        expected: f64,
    },
    /// A sequence is too short after cutting to the common length.
    #[error("sequence '{name}': {frames} common frames; jerk needs at least 4")]
    TooShort {
        /// Base name.
        name: String,
        /// Common frames.
        frames: usize,
    },
    /// The requested joint set does not exist in a reference sequence.
    #[error("{}: {source}", path.display())]
    JointSet {
        /// The reference file.
        path: PathBuf,
        /// Why the set does not resolve.
        source: MetricsError,
    },
    /// A predicted sequence's joints do not correspond to the reference's.
    #[error("system '{system}', {}: {reason}", path.display())]
    JointMismatch {
        /// The system.
        system: String,
        /// The predicted file.
        path: PathBuf,
        /// What differs.
        reason: String,
    },
    /// A command-line style option that does not parse (e.g. `--bins`).
    #[error("invalid {option} '{value}': {reason}")]
    InvalidOption {
        /// The option.
        option: &'static str,
        /// The value given.
        value: String,
        /// What is expected.
        reason: String,
    },
    /// A metric failed on a sequence.
    #[error("sequence '{sequence}': {source}")]
    Metrics {
        /// Base name.
        sequence: String,
        /// The metric error.
        source: MetricsError,
    },
}

impl EvalError {
    /// Whether the error is the caller's setup (names, options, directories) rather than a bad
    /// input file: the CLI exits 2 for these, 1 for the others.
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            EvalError::NoInputs { .. }
                | EvalError::MissingPath { .. }
                | EvalError::DuplicateName { .. }
                | EvalError::UnmatchedNames { .. }
                | EvalError::UnsupportedFormat { .. }
                | EvalError::JointSet { .. }
                | EvalError::InvalidOption { .. }
        )
    }
}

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

    fn mode(&self) -> String {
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

/// One predicted set of sequences: a system.
#[derive(Debug, Clone)]
pub struct SystemInput {
    /// Name shown in the table.
    pub name: String,
    /// Its sequences, one per reference name.
    pub sequences: Vec<Sequence>,
}

/// Per-sequence kinematics of one set, cut to the common length.
struct Kinematics {
    /// Speed norms of every joint, `[frames - 1, joints]`, in the report's unit.
    speed_all: Array2<f64>,
    speed: f64,
    acceleration: f64,
    jerk: f64,
}

fn kinematics(
    pos: ArrayView2<'_, f64>,
    main: &[usize],
    time_base: TimeBase,
    fps: f64,
    name: &str,
) -> Result<Kinematics, EvalError> {
    let wrap = |source| EvalError::Metrics {
        sequence: name.to_string(),
        source,
    };
    let scale = |d| time_base.scale(d, fps);
    let speed_all = difference_norms(pos, 1).map_err(wrap)? * scale(Derivative::Speed);
    let speed = main.iter().map(|&j| speed_all.column(j).sum()).sum::<f64>()
        / (main.len() * speed_all.nrows()) as f64;
    let selected = select_joints(pos, main);
    let mean_norm = |order| -> Result<f64, EvalError> {
        Ok(difference_norms(selected.view(), order)
            .map_err(wrap)?
            .mean()
            .unwrap_or(0.0))
    };
    Ok(Kinematics {
        speed,
        acceleration: mean_norm(2)? * scale(Derivative::Acceleration),
        jerk: mean_norm(3)? * scale(Derivative::Jerk),
        speed_all,
    })
}

fn speed_values<'a>(k: &'a Kinematics, joints: &'a [usize]) -> impl Iterator<Item = f64> + 'a {
    joints
        .iter()
        .flat_map(move |&j| k.speed_all.column(j).to_vec())
}

/// Maps reference joint indices to a predicted sequence's: by name when both are named,
/// otherwise by position (same joint count required).
fn map_joints(
    reference: &Sequence,
    ref_idx: &[usize],
    pred: &Sequence,
) -> Result<Vec<usize>, String> {
    match (&reference.joint_names, &pred.joint_names) {
        (Some(rn), Some(pn)) => {
            let names = ref_idx.iter().map(|&i| rn[i].clone()).collect();
            JointSet::Named(names)
                .resolve(Some(pn), pred.joint_count())
                .map_err(|e| e.to_string())
        }
        _ if reference.joint_count() == pred.joint_count() => Ok(ref_idx.to_vec()),
        _ => Err(format!(
            "{} joints, the reference has {} (without joint names in both, joints pair by position)",
            pred.joint_count(),
            reference.joint_count()
        )),
    }
}

/// A histogram set resolved on the reference.
struct SetPlan {
    label: String,
    /// Per reference sequence: joint indices.
    ref_idx: Vec<Vec<usize>>,
    bins: Option<Bins>,
    note: Option<String>,
    /// Per reference sequence histograms (when available).
    ref_hists: Vec<Histogram>,
    ref_pooled: Option<Histogram>,
}

/// Evaluates every system against the reference (see the module docs for what is computed).
pub fn evaluate(
    reference: &[Sequence],
    systems: &[SystemInput],
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    let first = reference.first().ok_or_else(|| EvalError::NoInputs {
        path: PathBuf::from("<reference>"),
    })?;
    let fps = first.fps;
    let tb = options.time_base;
    let all_seqs = reference
        .iter()
        .chain(systems.iter().flat_map(|s| s.sequences.iter()));
    for seq in all_seqs {
        if (seq.fps - fps).abs() > 1e-9 * fps {
            return Err(EvalError::FpsMismatch {
                path: seq.source.clone(),
                fps: seq.fps,
                expected: fps,
            });
        }
    }

    // Pairing by base name, reference in name order.
    let mut refs: Vec<&Sequence> = reference.iter().collect();
    refs.sort_by(|a, b| a.name.cmp(&b.name));
    for w in refs.windows(2) {
        if w[0].name == w[1].name {
            return Err(EvalError::DuplicateName {
                name: w[0].name.clone(),
                first: w[0].source.clone(),
                second: w[1].source.clone(),
            });
        }
    }
    let mut paired: Vec<Vec<&Sequence>> = Vec::with_capacity(systems.len());
    for system in systems {
        let mut by_name: HashMap<&str, &Sequence> = HashMap::new();
        for seq in &system.sequences {
            if let Some(prev) = by_name.insert(&seq.name, seq) {
                return Err(EvalError::DuplicateName {
                    name: seq.name.clone(),
                    first: prev.source.clone(),
                    second: seq.source.clone(),
                });
            }
        }
        let only_in_reference: Vec<String> = refs
            .iter()
            .filter(|r| !by_name.contains_key(r.name.as_str()))
            .map(|r| r.name.clone())
            .collect();
        let mut only_in_predicted: Vec<String> = by_name
            .keys()
            .filter(|n| !refs.iter().any(|r| r.name == **n))
            .map(|n| n.to_string())
            .collect();
        only_in_predicted.sort();
        if !only_in_reference.is_empty() || !only_in_predicted.is_empty() {
            return Err(EvalError::UnmatchedNames {
                system: system.name.clone(),
                only_in_reference,
                only_in_predicted,
            });
        }
        paired.push(refs.iter().map(|r| by_name[r.name.as_str()]).collect());
    }

    // Common length per name.
    let frames: Vec<usize> = refs
        .iter()
        .enumerate()
        .map(|(i, r)| {
            paired
                .iter()
                .map(|p| p[i].frames())
                .fold(r.frames(), usize::min)
        })
        .collect();
    for (r, &f) in refs.iter().zip(&frames) {
        if f < 4 {
            return Err(EvalError::TooShort {
                name: r.name.clone(),
                frames: f,
            });
        }
    }
    let cut = |seq: &Sequence, f: usize| seq.positions.slice(s![..f, ..]).to_owned();
    let ref_pos: Vec<Array2<f64>> = refs.iter().zip(&frames).map(|(r, &f)| cut(r, f)).collect();

    // Main joint set, resolved on each reference sequence.
    let ref_main: Vec<Vec<usize>> = refs
        .iter()
        .map(|r| {
            options
                .joints
                .resolve(r.joint_names.as_deref(), r.joint_count())
                .map_err(|source| EvalError::JointSet {
                    path: r.source.clone(),
                    source,
                })
        })
        .collect::<Result<_, _>>()?;
    let ref_kin: Vec<Kinematics> = par_map(&refs, |i, r| {
        kinematics(ref_pos[i].view(), &ref_main[i], tb, fps, &r.name)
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
                name: r.name.clone(),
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

fn plan_set(
    set: &JointSet,
    refs: &[&Sequence],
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
        match set.resolve(r.joint_names.as_deref(), r.joint_count()) {
            Ok(idx) => plan.ref_idx.push(idx),
            Err(e) => {
                plan.note = Some(format!("{}: {e}", r.source.display()));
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

struct Context<'a> {
    refs: &'a [&'a Sequence],
    frames: &'a [usize],
    ref_pos: &'a [Array2<f64>],
    ref_main: &'a [Vec<usize>],
    ref_kin: &'a [Kinematics],
    ref_bases: &'a [Result<PrincipalBasis, MetricsError>],
    plans: &'a [SetPlan],
    tb: TimeBase,
    fps: f64,
    cca: CcaOptions,
}

/// Per-sequence figures of one system before summarising.
struct Collected {
    per_sequence: Vec<SequenceFigures>,
    hellinger: Vec<HellingerReport>,
}

impl Context<'_> {
    fn unit(&self, d: Derivative) -> Unit {
        self.tb.unit(d)
    }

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

    fn reference_report(&self) -> SystemReport {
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
                name: r.name.clone(),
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

    fn system_report(&self, name: &str, seqs: &[&Sequence]) -> Result<SystemReport, EvalError> {
        let mismatch = |seq: &Sequence, reason: String| EvalError::JointMismatch {
            system: name.to_string(),
            path: seq.source.clone(),
            reason,
        };
        // Per sequence (in parallel): figures, and per plan its histogram or why there is none.
        let results = par_map(seqs, |i, pred| {
            let r = self.refs[i];
            let f = self.frames[i];
            let pos = pred.positions.slice(s![..f, ..]);
            let main = map_joints(r, &self.ref_main[i], pred).map_err(|e| mismatch(pred, e))?;
            let k = kinematics(pos, &main, self.tb, self.fps, &pred.name)?;
            let ref_sel = select_joints(self.ref_pos[i].view(), &self.ref_main[i]);
            let pred_sel = select_joints(pos, &main);
            let wrap = |source| EvalError::Metrics {
                sequence: pred.name.clone(),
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
                        hists.push(Err(format!("{}: {e}", pred.source.display())));
                        continue;
                    }
                };
                let h = Histogram::of(bins, speed_values(&k, &idx));
                hellinger.insert(p.label.clone(), p.ref_hists[i].hellinger(&h).ok());
                outside.insert(p.label.clone(), h.outside_fraction());
                hists.push(Ok(h));
            }
            let figures = SequenceFigures {
                name: pred.name.clone(),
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

/// Maps `f` over `items` on up to `available_parallelism` scoped threads, keeping the order.
fn par_map<T: Sync, R: Send>(items: &[T], f: impl Fn(usize, &T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len());
    if threads <= 1 {
        return items.iter().enumerate().map(|(i, t)| f(i, t)).collect();
    }
    let chunk = items.len().div_ceil(threads);
    std::thread::scope(|scope| {
        let f = &f;
        let handles: Vec<_> = items
            .chunks(chunk)
            .enumerate()
            .map(|(c, part)| {
                scope.spawn(move || {
                    part.iter()
                        .enumerate()
                        .map(|(i, t)| f(c * chunk + i, t))
                        .collect::<Vec<R>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

fn unavailable(label: &str, note: Option<String>) -> HellingerReport {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(name: &str, frames: usize, shift: f64, named: bool) -> Sequence {
        let names = [
            "Hips",
            "LeftForeArm",
            "RightForeArm",
            "LeftHand",
            "RightHand",
        ];
        Sequence {
            name: name.into(),
            positions: Array2::from_shape_fn((frames, 15), |(t, c)| {
                let t = t as f64 / 20.0;
                (c as f64 + 1.0) * (1.7 * t + c as f64).sin() + shift
            }),
            joint_names: named.then(|| names.iter().map(|s| s.to_string()).collect()),
            fps: 20.0,
            source: format!("{name}.npy").into(),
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
