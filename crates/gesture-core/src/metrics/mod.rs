//! Objective measures of generated motion (SPEC §6): position errors, speed / acceleration / jerk,
//! speed histograms with Hellinger distances, and the first canonical correlation (CCA).
//!
//! Every function works on joint positions in centimetres, shaped `[frames, joints * 3]`
//! (x, y, z per joint, joint after joint). Sequence-level figures are combined over sequences with
//! [`MeanStd`]; every figure carries its [`Unit`].

mod cca;
mod eigen;
mod histogram;
mod joints;
mod kinematics;
mod position_error;
mod stats;
mod unit;

pub(crate) use cca::PrincipalBasis;
pub use cca::{first_canonical_correlation, CcaOptions};
pub use histogram::Bins;
pub(crate) use histogram::Histogram;
pub(crate) use joints::select_joints;
pub use joints::JointSet;
pub(crate) use kinematics::difference_norms;
pub use kinematics::mean_derivative_norm;
pub(crate) use position_error::{average_position_error, mean_absolute_error};
pub use stats::MeanStd;
pub use unit::{Derivative, TimeBase, Unit};

/// What can go wrong computing a metric.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// The column count is not a multiple of 3 (x, y, z per joint).
    #[error("position array has {columns} columns, not a multiple of 3 (x, y, z per joint)")]
    NotXyz {
        /// Columns found.
        columns: usize,
    },
    /// Two arrays that must have the same shape do not.
    #[error("shapes differ: {left:?} vs {right:?} ([frames, columns])")]
    ShapeMismatch {
        /// Shape of the first array.
        left: (usize, usize),
        /// Shape of the second array.
        right: (usize, usize),
    },
    /// A sequence is too short for the measure.
    #[error("{what} needs at least {needed} frames, the sequence has {got}")]
    TooFewFrames {
        /// The measure.
        what: &'static str,
        /// Frames needed.
        needed: usize,
        /// Frames present.
        got: usize,
    },
    /// Histogram bins that cannot hold values (empty range, zero bins, non-finite edges).
    #[error("invalid histogram bins: {0}")]
    InvalidBins(String),
    /// Two histograms to compare have different bin counts.
    #[error("histograms have {left} and {right} bins; they must share the same bins")]
    HistogramLength {
        /// Bins of the first.
        left: usize,
        /// Bins of the second.
        right: usize,
    },
    /// No value fell inside the bins, so the histogram cannot be normalised.
    #[error("histogram is empty: no value fell inside the bins")]
    EmptyHistogram,
    /// A percentile of no values, or a percentile outside 0..=100.
    #[error("percentile {q} of {n} values is undefined")]
    Percentile {
        /// Requested percentile.
        q: f64,
        /// Number of values.
        n: usize,
    },
    /// CCA is undefined, e.g. one side does not move at all.
    #[error("canonical correlation undefined: {0}")]
    Degenerate(String),
    /// Joint names asked for that the sequence does not have.
    #[error("joint set '{set}': no joint named {missing:?}")]
    UnknownJoints {
        /// The set's label.
        set: String,
        /// The names not found.
        missing: Vec<String>,
    },
    /// A named joint set was asked for but the sequence has no joint names.
    #[error("joint set '{set}' needs joint names, and the sequence has none (add a JSON sidecar)")]
    UnnamedJoints {
        /// The set's label.
        set: String,
    },
}

/// Result of a metric computation.
pub type Result<T> = std::result::Result<T, MetricsError>;
