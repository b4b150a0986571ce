//! [`EvalError`]: everything that can go wrong in an evaluation, from reading inputs to pairing
//! them and computing the metrics.

use crate::metrics::MetricsError;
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
