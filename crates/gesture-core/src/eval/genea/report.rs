//! The serialisable result of a GENEA 2022 evaluation (`gesture-cli eval --preset genea2022
//! --json` writes it as is).

use crate::metrics::{MeanStd, Unit};
use serde::Serialize;
use std::collections::BTreeMap;

/// Everything the GENEA 2022 scripts report, for the reference and every system.
///
/// Conventions, as the scripts have them: positions flattened to `[frames, joints * 3]` in the
/// order loaded; every derivative scaled by 30 fps whatever the data's rate (`assumed_fps`);
/// acceleration and jerk per sequence on the whole sequence (no cutting), mean ± population std
/// over sequences; one velocity histogram per set, pooled over sequences and over the "joints"
/// left after dropping the first 8 columns; one Hellinger distance per system between pooled
/// histograms; CCA refitted on every pair cut to its common length, and once on all pairs
/// concatenated (`cca_global`).
#[derive(Debug, Clone, Serialize)]
pub struct Genea2022Report {
    /// Always `"genea2022"`.
    pub preset: &'static str,
    /// The frame rate the scripts assume (30), by which derivatives are scaled.
    pub assumed_fps: f64,
    /// The inputs' actual frame rate (not used by any figure).
    pub data_fps: f64,
    /// Unit of every figure by field name, valid when the data really is at `assumed_fps`.
    pub units: BTreeMap<&'static str, Unit>,
    /// Number of joints of the reference's first sequence.
    pub joint_count: usize,
    /// The velocity histogram's conventions.
    pub histogram: HistogramSpec,
    /// The compared sequences' names, sorted (the scripts' file order).
    pub sequences: Vec<String>,
    /// The reference's figures (`hellinger` and CCA absent).
    pub reference: Genea2022Set,
    /// One entry per system, in the order given.
    pub systems: Vec<Genea2022Set>,
}

/// How the velocity histogram is built.
#[derive(Debug, Clone, Serialize)]
pub struct HistogramSpec {
    /// Leading columns of the flattened array left out (8).
    pub dropped_columns: usize,
    /// Triplets ("joints") histogrammed per frame in the reference: `(columns - 8) / 3`.
    pub triplets: usize,
    /// Bin width (0.05).
    pub width: f64,
    /// Number of bins (980).
    pub count: usize,
    /// Bin edges (`count + 1` values, 0 to 49).
    pub edges: Vec<f64>,
    /// Unit of the velocities binned.
    pub unit: Unit,
}

/// The figures of one set of sequences (a system, or the reference).
#[derive(Debug, Clone, Serialize)]
pub struct Genea2022Set {
    /// System name (`ground truth` for the reference).
    pub name: String,
    /// Average acceleration (AA), mean ± std over sequences.
    pub acceleration: MeanStd,
    /// Average jerk (AJ), mean ± std over sequences.
    pub jerk: MeanStd,
    /// Hellinger distance of the pooled velocity histogram to the reference's.
    pub hellinger: Option<f64>,
    /// CCA of all sequences concatenated (the script's "Global CCA value").
    pub cca_global: Option<f64>,
    /// CCA per sequence, mean ± std over the sequences where it is defined.
    pub cca: Option<MeanStd>,
    /// Sequences where CCA was undefined (NaN in the script, left out of the mean).
    pub cca_undefined: usize,
    /// Pooled velocity counts per bin (the `Total` column of `hmd_vel_0.05.csv`).
    pub velocity_histogram: Vec<u64>,
    /// Velocities outside the bins (above 49), which the script drops silently.
    pub velocity_outside: u64,
    /// Velocities computed in all (inside and outside the bins).
    pub velocity_values: u64,
    /// Figures of every sequence, in the order of `Genea2022Report::sequences`.
    pub per_sequence: Vec<Genea2022Sequence>,
}

/// The figures of one sequence of one set.
#[derive(Debug, Clone, Serialize)]
pub struct Genea2022Sequence {
    /// Base name.
    pub name: String,
    /// Frames of the sequence (all used for acceleration, jerk and velocities).
    pub frames: usize,
    /// Average acceleration.
    pub acceleration: f64,
    /// Average jerk.
    pub jerk: f64,
    /// Frames CCA was computed on: the common length with the reference's sequence.
    pub cca_frames: Option<usize>,
    /// CCA with the reference's sequence (absent for the reference or where undefined).
    pub cca: Option<f64>,
}
