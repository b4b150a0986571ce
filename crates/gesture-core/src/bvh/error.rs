//! Errors of BVH reading and writing.

use std::path::PathBuf;
use thiserror::Error;

/// What went wrong in a BVH file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BvhError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not a valid BVH file.
    #[error("{source_name}:{line}: {kind}")]
    Parse {
        /// File name, or `<string>` for text parsed from memory.
        source_name: String,
        /// 1-based line number where the problem was found.
        line: usize,
        /// What is wrong.
        kind: ParseErrorKind,
    },
    /// The file is larger than [`BvhLimits::max_bytes`](super::BvhLimits) allows.
    #[error("{}: {size} bytes, more than the max-bvh-mb limit of {limit} bytes", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// The motion to write does not fit the skeleton.
    #[error("motion has {got} columns but the skeleton has {expected} channels")]
    ShapeMismatch {
        /// Channels of the skeleton.
        expected: usize,
        /// Columns of the motion.
        got: usize,
    },
    /// The BVH text could not be written out.
    #[error("cannot write the BVH: {0}")]
    Write(#[source] std::io::Error),
    /// A value to write is NaN or infinite.
    #[error("motion value at frame {frame}, column {column} is not finite ({value})")]
    NonFinite {
        /// 0-based frame.
        frame: usize,
        /// 0-based column.
        column: usize,
        /// The value.
        value: f64,
    },
    /// The skeleton itself is inconsistent.
    #[error("{0}")]
    Skeleton(#[from] crate::skeleton::SkeletonError),
}

impl BvhError {
    /// The line number of a parse error.
    pub fn line(&self) -> Option<usize> {
        match self {
            BvhError::Parse { line, .. } => Some(*line),
            _ => None,
        }
    }

    /// Whether the message names the file already (read and parse errors do).
    pub fn names_file(&self) -> bool {
        matches!(
            self,
            BvhError::Io { .. } | BvhError::Parse { .. } | BvhError::TooLarge { .. }
        )
    }

    /// The kind of a parse error.
    pub fn parse_kind(&self) -> Option<&ParseErrorKind> {
        match self {
            BvhError::Parse { kind, .. } => Some(kind),
            _ => None,
        }
    }
}

/// The kinds of malformed BVH text.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ParseErrorKind {
    /// A keyword or brace was expected.
    #[error("expected {expected}, found '{found}'")]
    Unexpected {
        /// What the grammar wanted.
        expected: String,
        /// The token found.
        found: String,
    },
    /// The text ended early.
    #[error("unexpected end of file, expected {expected}")]
    UnexpectedEof {
        /// What the grammar wanted.
        expected: String,
    },
    /// The hierarchy is not followed by a `MOTION` section.
    #[error("missing MOTION section after the hierarchy")]
    MissingMotion,
    /// A token that should be a number is not one.
    #[error("'{token}' is not a number")]
    NotANumber {
        /// The token.
        token: String,
    },
    /// A number is NaN or infinite.
    #[error("'{token}' is not a finite number")]
    NonFinite {
        /// The token.
        token: String,
    },
    /// An unknown channel name.
    #[error("unknown channel '{name}'")]
    UnknownChannel {
        /// The name found.
        name: String,
    },
    /// `CHANNELS n` lists a different number of names, or a channel repeats.
    #[error("bad CHANNELS list: {reason}")]
    BadChannels {
        /// Why.
        reason: String,
    },
    /// A frame line holds the wrong number of values.
    #[error("frame {frame} has {got} values, the hierarchy has {expected} channels")]
    FrameLength {
        /// 0-based frame index.
        frame: usize,
        /// Channels in the hierarchy.
        expected: usize,
        /// Values on the line.
        got: usize,
    },
    /// Fewer frame lines than `Frames:` declares.
    #[error("Frames: says {declared} but the file ends after {found} frame lines")]
    TooFewFrames {
        /// The declared count.
        declared: usize,
        /// Frame lines found.
        found: usize,
    },
    /// More frame lines than `Frames:` declares.
    #[error("Frames: says {declared} but there are more frame lines")]
    TooManyFrames {
        /// The declared count.
        declared: usize,
    },
    /// `Frames:` is not a non-negative integer.
    #[error("bad frame count '{token}'")]
    BadFrameCount {
        /// The token.
        token: String,
    },
    /// `Frame Time:` is not positive.
    #[error("frame time must be positive, got {value}")]
    BadFrameTime {
        /// The value read.
        value: f64,
    },
    /// Joints nest deeper than the parser's recursion allows.
    #[error("joints nest more than {max} levels deep")]
    TooDeep {
        /// The deepest nesting accepted.
        max: usize,
    },
    /// The file is beyond one of the [`BvhLimits`](super::BvhLimits).
    #[error("{what}, more than the {setting} limit of {limit}")]
    Limit {
        /// What the file holds or declares.
        what: String,
        /// The limit's name (the CLI option `--{setting}` raises it).
        setting: &'static str,
        /// The limit.
        limit: usize,
    },
    /// The hierarchy breaks a skeleton rule (e.g. duplicate names).
    #[error("{0}")]
    Skeleton(crate::skeleton::SkeletonError),
}
