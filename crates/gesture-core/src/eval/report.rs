//! The plain, serialisable result of an evaluation (`gesture-cli eval --json` writes it as is).

use crate::metrics::{Bins, MeanStd, TimeBase, Unit};
use serde::Serialize;
use std::collections::BTreeMap;

/// Everything an evaluation computed: the reference ("ground truth") row and one row per system.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// Frame rate of every sequence.
    pub fps: f64,
    /// Time base of speed / acceleration / jerk and of the histogram bins.
    pub time_base: TimeBase,
    /// Unit of every figure by field name (`ape`, `mae`, `speed`, ..., `hellinger`, `cca`,
    /// `outside_fraction`), so bare per-sequence numbers are labelled too.
    pub units: BTreeMap<&'static str, Unit>,
    /// Label of the joint set APE, MAE, kinematics and CCA were computed over.
    pub joints: String,
    /// Number of joints in that set (in the reference).
    pub joint_count: usize,
    /// Compared sequences (by base name) and the common length each was cut to.
    pub sequences: Vec<SequenceInfo>,
    /// Principal components kept per sequence for CCA (0 = all).
    pub cca_components: usize,
    /// How the histogram bins were chosen (`auto`, `paper` or `fixed`).
    pub bins_mode: String,
    /// The speed-histogram joint sets, their bins and whether they could be computed.
    pub histogram_sets: Vec<HistogramSet>,
    /// Statistics of the reference itself (APE, MAE and CCA absent).
    pub reference: SystemReport,
    /// One entry per predicted set, in the order given.
    pub systems: Vec<SystemReport>,
}

/// A compared sequence.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceInfo {
    /// Base name.
    pub name: String,
    /// Frames after cutting every set to the common length.
    pub frames: usize,
}

/// A joint set whose speeds are histogrammed.
#[derive(Debug, Clone, Serialize)]
pub struct HistogramSet {
    /// `all`, `elbows`, `wrists` or the joint names.
    pub set: String,
    /// Whether the reference has these joints.
    pub available: bool,
    /// Why not, when unavailable.
    pub note: Option<String>,
    /// Number of joints in the set.
    pub joints: usize,
    /// The bins shared by every compared set (absent when unavailable).
    pub bins: Option<Bins>,
    /// Bin edges (`bins.count + 1` values).
    pub edges: Vec<f64>,
    /// Unit of the speeds binned.
    pub unit: Unit,
}

/// The figures of one set of sequences (a system, or the reference).
#[derive(Debug, Clone, Serialize)]
pub struct SystemReport {
    /// System name (`ground truth` for the reference).
    pub name: String,
    /// Average position error to the reference, mean ± std over sequences (cm).
    pub ape: Option<MeanStd>,
    /// Mean absolute error over all coordinates (the mean of x, y, z) (cm).
    pub mae: Option<MeanStd>,
    /// Mean absolute error per coordinate x, y, z (cm).
    pub mae_xyz: Option<[MeanStd; 3]>,
    /// Mean joint speed.
    pub speed: MeanStd,
    /// Mean joint acceleration.
    pub acceleration: MeanStd,
    /// Mean joint jerk.
    pub jerk: MeanStd,
    /// First canonical correlation with the reference, over the sequences where it is defined.
    pub cca: Option<MeanStd>,
    /// Sequences where CCA was undefined (a side does not move).
    pub cca_undefined: usize,
    /// Hellinger distances of speed histograms to the reference, one per histogram set.
    pub hellinger: Vec<HellingerReport>,
    /// Figures of every sequence, in the order of `EvalReport::sequences`.
    pub per_sequence: Vec<SequenceFigures>,
}

/// Hellinger distance of one joint set's speed histograms to the reference's.
#[derive(Debug, Clone, Serialize)]
pub struct HellingerReport {
    /// Joint set label.
    pub set: String,
    /// Whether it could be computed for this system.
    pub available: bool,
    /// Why not, when unavailable.
    pub note: Option<String>,
    /// Per-sequence distances, mean ± std (paper Tables 2/3).
    pub per_sequence: Option<MeanStd>,
    /// Sequences whose histogram had no value inside the bins (distance undefined, left out).
    pub undefined: usize,
    /// Distance between the histograms pooled over all sequences.
    pub pooled: Option<f64>,
    /// Fraction of this system's speed values outside the bins, over all sequences.
    pub outside_fraction: Option<f64>,
    /// Pooled relative frequencies per bin (sum 1; empty when unavailable or empty).
    pub histogram: Vec<f64>,
}

/// The figures of one sequence of one system.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceFigures {
    /// Base name.
    pub name: String,
    /// Frames compared.
    pub frames: usize,
    /// APE (cm); absent for the reference.
    pub ape: Option<f64>,
    /// MAE per coordinate x, y, z (cm); absent for the reference.
    pub mae_xyz: Option<[f64; 3]>,
    /// Mean speed, in the report's speed unit.
    pub speed: f64,
    /// Mean acceleration, in the report's acceleration unit.
    pub acceleration: f64,
    /// Mean jerk, in the report's jerk unit.
    pub jerk: f64,
    /// First canonical correlation with the reference (absent for the reference or if undefined).
    pub cca: Option<f64>,
    /// Hellinger distance per histogram set (absent when undefined or unavailable).
    pub hellinger: BTreeMap<String, Option<f64>>,
    /// Fraction of speed values outside the bins, per histogram set.
    pub outside_fraction: BTreeMap<String, f64>,
}
