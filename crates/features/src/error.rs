//! The error type of the features crate.

use std::path::PathBuf;

/// Everything that can go wrong while decoding audio or computing features.
///
/// Variants say what the caller can do about it: fix the file, change the configuration, or
/// report a bug.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FeatureError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is empty (zero bytes).
    #[error("{path}: the file is empty")]
    EmptyFile {
        /// The file.
        path: PathBuf,
    },
    /// The content is not audio in any format we can read.
    #[error("{path}: not a supported audio file ({reason})")]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// What the decoders said.
        reason: String,
    },
    /// The container was recognised but its codec is not supported.
    #[error("{path}: unsupported codec: {codec}")]
    UnsupportedCodec {
        /// The file.
        path: PathBuf,
        /// The codec's description.
        codec: String,
    },
    /// The file is recognised but damaged (truncated header, bad chunk sizes, …).
    #[error("{path}: malformed audio: {reason}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Decoding produced no samples at all.
    #[error("{path}: the audio has no samples")]
    NoSamples {
        /// The file.
        path: PathBuf,
    },
    /// The audio contains NaN or infinite samples.
    #[error("{path}: the audio contains non-finite samples (NaN or infinity) at sample {index}")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Index of the first bad sample (per channel frame).
        index: usize,
    },
    /// The file is beyond one of the [`AudioLimits`](crate::limits::AudioLimits).
    #[error("{path}: {what}, more than the {setting} limit of {limit}")]
    Limit {
        /// The file.
        path: PathBuf,
        /// What the file holds or declares.
        what: String,
        /// The limit's name (the CLI option `--{setting}` raises it).
        setting: &'static str,
        /// The limit, with its unit.
        limit: String,
    },
    /// The feature configuration is invalid.
    #[error("invalid feature configuration: {0}")]
    Config(String),
    /// No preset has this name.
    #[error("unknown feature preset '{name}' (known: {known})")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// Comma-separated list of the known presets.
        known: String,
    },
    /// The audio is too short for the configured analysis.
    #[error("audio too short: {reason}")]
    TooShort {
        /// What the analysis needs.
        reason: String,
    },
    /// Resampling failed.
    #[error("resampling from {from} Hz to {to} Hz failed: {reason}")]
    Resample {
        /// Input rate.
        from: u32,
        /// Output rate.
        to: u32,
        /// What the resampler said.
        reason: String,
    },
    /// A source read in passes gave a different signal on a later pass.
    #[error("the audio changed between passes: {reason}")]
    Unstable {
        /// What differed.
        reason: String,
    },
}

impl FeatureError {
    /// The file the error is about, when it names one (decoding errors do; analysis errors
    /// come from samples, not a file).
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            Self::Io { path, .. }
            | Self::EmptyFile { path }
            | Self::UnsupportedFormat { path, .. }
            | Self::UnsupportedCodec { path, .. }
            | Self::Malformed { path, .. }
            | Self::NoSamples { path }
            | Self::NonFinite { path, .. }
            | Self::Limit { path, .. } => Some(path),
            _ => None,
        }
    }
}

/// Result alias of this crate.
pub type Result<T, E = FeatureError> = std::result::Result<T, E>;
