//! BVH motion capture files: reading ([`read_file`], [`parse_str`]) and writing ([`write_file`],
//! [`to_string`]).
//!
//! Our own small parser rather than a crate: it accepts every real file we use (CRLF line
//! endings, `mixamorig:` names, 6 channels on every joint, any rotation order, End Sites) and
//! reports each kind of damage as a typed error with the line number.

mod decimal;
mod error;
mod read;
mod write;

pub use error::{BvhError, ParseErrorKind};
pub use read::{parse_str, parse_str_with, read_file, read_file_with};
pub use write::{format_value, to_string, write_file, write_to};

use crate::skeleton::Skeleton;
use ndarray::Array2;

/// Bounds on the BVH files the parser accepts, against hostile or mistaken input; every one can
/// be raised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BvhLimits {
    /// Most joints (end sites included) in the hierarchy (default 2048).
    pub max_joints: usize,
    /// Most motion frames, checked against `Frames:` before any is read (default 1 728 000:
    /// four hours at 120 fps).
    pub max_frames: usize,
    /// Largest file, in bytes, checked before reading (default 4 GiB).
    pub max_bytes: u64,
}

impl BvhLimits {
    /// 2048 joints, 1 728 000 frames, 4 GiB.
    pub const DEFAULT: Self = Self {
        max_joints: 2048,
        max_frames: 4 * 3600 * 120,
        max_bytes: 4 << 30,
    };

    /// No limits (for trusted input).
    pub const NONE: Self = Self {
        max_joints: usize::MAX,
        max_frames: usize::MAX,
        max_bytes: u64::MAX,
    };
}

impl Default for BvhLimits {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A parsed BVH file: hierarchy plus motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    /// The hierarchy (end sites included as flagged joints).
    pub skeleton: Skeleton,
    /// Seconds per frame (`Frame Time:`).
    pub frame_time: f64,
    /// Channel values, `[frames, skeleton.channel_count()]`, in file order (degrees and file
    /// units).
    pub motion: Array2<f64>,
}

impl Bvh {
    /// Frames per second, `1 / frame_time`.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Number of motion frames.
    pub fn frames(&self) -> usize {
        self.motion.nrows()
    }
}
