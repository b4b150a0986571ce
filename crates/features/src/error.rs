//! The error type of the features crate.

use std::path::PathBuf;

/// Everything that can go wrong while decoding audio or computing features.
///
/// Variants say what the caller can do about it: fix the file ([`Malformed`](Self::Malformed),
/// [`NonFinite`](Self::NonFinite), …), raise a limit ([`Limit`](Self::Limit)), change the
/// configuration ([`Config`](Self::Config), [`UnsupportedRate`](Self::UnsupportedRate)), give
/// longer audio ([`TooShort`](Self::TooShort)), or report a bug ([`Internal`](Self::Internal)).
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
    /// The feature configuration is invalid in itself, whatever the audio: a parameter out of
    /// range, pooled rates that do not meet the output rate, JSON that does not parse. Fix the
    /// configuration.
    #[error("invalid feature configuration: {0}")]
    Config(String),
    /// The configuration is valid but cannot analyse audio at this sample rate: a window shorter
    /// than a sample, a frame step that is not a whole number of samples (frames would drift
    /// against the motion), a band edge above half the rate, a rate too low for the pitch floor.
    /// Set the configuration's `sample_rate` so that the audio is resampled, or change the
    /// configuration.
    #[error("the feature configuration cannot analyse audio at {rate} Hz: {reason}")]
    UnsupportedRate {
        /// The sample rate of the audio analysed, in Hz.
        rate: f64,
        /// What does not fit.
        reason: String,
    },
    /// A sample rate that is zero, negative or not a number was given with the samples.
    #[error("the sample rate must be a positive number of Hz, got {rate}")]
    BadSampleRate {
        /// The rate given.
        rate: f64,
    },
    /// Audio in memory holds NaN or infinite samples (the decoders refuse such files with
    /// [`FeatureError::NonFinite`], naming the file). Clean the signal before analysing it.
    #[error("the audio contains non-finite samples (NaN or infinity) at sample {index}")]
    NonFiniteSamples {
        /// Index of the first bad sample.
        index: usize,
    },
    /// An [`Extractor`](crate::Extractor) was given audio at another rate than the one it was
    /// planned for. Plan another extractor, or resample the audio.
    #[error("the extractor was planned for audio at {expected} Hz, got audio at {got} Hz")]
    WrongSampleRate {
        /// The rate the extractor was planned for.
        expected: u32,
        /// The rate of the audio given.
        got: u32,
    },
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
    /// Audio was given to a [`LiveExtractor`](crate::LiveExtractor) after its end.
    #[error("the live audio has ended: no samples can follow its end")]
    Ended,
    /// The worker threads of a [pool](crate::parallel::pool) could not be started.
    #[error("cannot start {threads} worker threads: {reason}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// What the system said.
        reason: String,
    },
    /// A step of the analysis failed where it cannot fail (an FFT refusing buffers it planned):
    /// a bug, to be reported.
    #[error("internal error in the feature analysis (a bug): {reason}")]
    Internal {
        /// What failed.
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
