//! BVH motion capture files: reading ([`read_file`], [`parse_str`]) and writing ([`write_file`],
//! [`to_string`]).
//!
//! Our own small parser rather than a crate: it accepts every real file we use (CRLF line
//! endings, `mixamorig:` names, 6 channels on every joint, any rotation order, End Sites) and
//! reports each kind of damage as a typed error with the line number.

mod error;
mod read;
mod write;

pub use error::{BvhError, ParseErrorKind};
pub use read::{parse_str, read_file};
pub use write::{format_value, to_string, write_file};

use crate::skeleton::Skeleton;
use ndarray::Array2;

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
