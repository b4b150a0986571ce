//! Praat-style intensity contour ("To Intensity" with "subtract mean").
//!
//! PLACEHOLDER: the implementation is being written; until then `intensity_track` returns an error.

use crate::error::{FeatureError, Result};
use serde::{Deserialize, Serialize};

/// Parameters of Praat's "To Intensity" command. Defaults are Praat's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntensityConfig {
    /// Minimum pitch in Hz (default 100); sets the analysis window to 3.2 / min_pitch.
    pub min_pitch: f64,
    /// Subtract each window's mean (DC) before measuring (default true).
    pub subtract_mean: bool,
}

impl Default for IntensityConfig {
    fn default() -> Self {
        Self { min_pitch: 100.0, subtract_mean: true }
    }
}

/// An intensity contour in dB on a regular time grid, as Praat's Intensity object holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct IntensityTrack {
    /// Time of the first frame's centre in seconds.
    pub t1: f64,
    /// Time step in seconds.
    pub dt: f64,
    /// Intensity per frame in dB (re 2·10⁻⁵).
    pub db: Vec<f64>,
}

impl IntensityTrack {
    /// Intensity at time `t` with Praat's default interpolation for `Get value` (cubic),
    /// `None` outside the frames' range.
    pub fn value_at(&self, _t: f64) -> Option<f64> {
        None
    }
}

/// Computes the intensity of `samples` (mono, in [-1, 1]) with frames every `time_step` s.
pub fn intensity_track(
    _samples: &[f32],
    _sample_rate: f64,
    _time_step: f64,
    _config: &IntensityConfig,
) -> Result<IntensityTrack> {
    Err(FeatureError::Config("intensity is not implemented yet".into()))
}
