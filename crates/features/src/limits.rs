//! Bounds on the audio a decoder accepts. Each guards time and memory against hostile or mistaken
//! files (a header may declare a billion channels or a week of samples); every one can be raised.

use crate::error::{FeatureError, Result};
use std::path::Path;

/// Limits checked while decoding: against the header first, then against what actually decodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AudioLimits {
    /// Longest recording accepted, in seconds (default 4 hours).
    pub max_seconds: f64,
    /// Highest sample rate accepted, in Hz (default 384 kHz, the highest rate of common
    /// converters).
    pub max_sample_rate: u32,
    /// Most channels accepted (default 64).
    pub max_channels: usize,
}

impl AudioLimits {
    /// Four hours, 384 kHz, 64 channels.
    pub const DEFAULT: Self = Self {
        max_seconds: 4.0 * 3600.0,
        max_sample_rate: 384_000,
        max_channels: 64,
    };

    /// No limits at all (for trusted input).
    pub const NONE: Self = Self {
        max_seconds: f64::INFINITY,
        max_sample_rate: u32::MAX,
        max_channels: usize::MAX,
    };

    /// The most mono frames a file at `rate` Hz may hold.
    pub fn max_frames(&self, rate: u32) -> usize {
        let n = self.max_seconds * f64::from(rate);
        if n >= usize::MAX as f64 {
            usize::MAX
        } else {
            n.floor() as usize
        }
    }

    /// Refuses a stream whose channel count or rate is beyond these limits.
    pub(crate) fn check_layout(&self, path: &Path, channels: usize, rate: u32) -> Result<()> {
        if channels > self.max_channels {
            return Err(FeatureError::Limit {
                path: path.into(),
                what: format!("{channels} channels"),
                setting: "max-channels",
                limit: self.max_channels.to_string(),
            });
        }
        if rate > self.max_sample_rate {
            return Err(FeatureError::Limit {
                path: path.into(),
                what: format!("a sample rate of {rate} Hz"),
                setting: "max-sample-rate",
                limit: format!("{} Hz", self.max_sample_rate),
            });
        }
        Ok(())
    }

    /// Refuses `frames` mono frames at `rate` when they last longer than these limits allow.
    pub(crate) fn check_frames(&self, path: &Path, frames: usize, rate: u32) -> Result<()> {
        if frames > self.max_frames(rate) {
            return Err(FeatureError::Limit {
                path: path.into(),
                what: format!("{:.1} s of audio", frames as f64 / f64::from(rate.max(1))),
                setting: "max-audio-seconds",
                limit: format!("{} s", self.max_seconds),
            });
        }
        Ok(())
    }
}

impl Default for AudioLimits {
    fn default() -> Self {
        Self::DEFAULT
    }
}
