//! [`EvalError`]: everything that can go wrong in an evaluation, from reading inputs to pairing
//! them and computing the metrics.

use crate::metrics::MetricsError;
use crate::motion::read::LoadError;
use std::path::PathBuf;

/// What can go wrong in an evaluation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// A directory could not be listed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A motion file could not be read (the message names the file).
    #[error(transparent)]
    Load(#[from] LoadError),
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
    /// A motion without a name, which nothing can pair.
    #[error("motion {index} of {set} has no name to pair it by")]
    Unnamed {
        /// The set (`the reference` or the system's name).
        set: String,
        /// The motion's place in the set.
        index: usize,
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
    /// Options given that a preset has no use for (e.g. histogram bins with `genea2022`).
    #[error("the {preset} preset does not take {}: leave them at their defaults", options.join(", "))]
    PresetOptions {
        /// The preset.
        preset: &'static str,
        /// The options (fields of `EvalOptions`, or the CLI's flags) that were changed.
        options: Vec<&'static str>,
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
                | EvalError::Unnamed { .. }
                | EvalError::UnmatchedNames { .. }
                | EvalError::Load(LoadError::UnsupportedFormat { .. })
                | EvalError::JointSet { .. }
                | EvalError::InvalidOption { .. }
                | EvalError::PresetOptions { .. }
        )
    }
}
