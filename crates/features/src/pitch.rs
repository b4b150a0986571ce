//! Praat-style pitch (F0) tracking: the autocorrelation method of Boersma (1993) with a Viterbi path.
//!
//! PLACEHOLDER: the implementation is being written; until then `pitch_track` returns an error.

use crate::error::{FeatureError, Result};
use serde::{Deserialize, Serialize};

/// Parameters of Praat's "To Pitch (ac)" command. Defaults are Praat's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PitchConfig {
    /// Pitch floor in Hz (default 75).
    pub floor: f64,
    /// Pitch ceiling in Hz (default 600).
    pub ceiling: f64,
    /// Maximum number of candidates per frame (default 15).
    pub max_candidates: usize,
    /// Silence threshold (default 0.03).
    pub silence_threshold: f64,
    /// Voicing threshold (default 0.45).
    pub voicing_threshold: f64,
    /// Octave cost (default 0.01).
    pub octave_cost: f64,
    /// Octave-jump cost (default 0.35).
    pub octave_jump_cost: f64,
    /// Voiced/unvoiced cost (default 0.14).
    pub voiced_unvoiced_cost: f64,
}

impl Default for PitchConfig {
    fn default() -> Self {
        Self {
            floor: 75.0,
            ceiling: 600.0,
            max_candidates: 15,
            silence_threshold: 0.03,
            voicing_threshold: 0.45,
            octave_cost: 0.01,
            octave_jump_cost: 0.35,
            voiced_unvoiced_cost: 0.14,
        }
    }
}

/// A pitch contour on a regular time grid, as Praat's Pitch object holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct PitchTrack {
    /// Time of the first frame's centre in seconds.
    pub t1: f64,
    /// Time step in seconds.
    pub dt: f64,
    /// F0 per frame in Hz; 0 where unvoiced.
    pub f0: Vec<f64>,
}

impl PitchTrack {
    /// F0 at time `t` as Praat's `Get value at time` (linear interpolation), `None` where unvoiced.
    pub fn value_at(&self, _t: f64) -> Option<f64> {
        None
    }
}

/// Tracks the pitch of `samples` (mono, in [-1, 1]) at `sample_rate` with frames every `time_step` s.
pub fn pitch_track(
    _samples: &[f32],
    _sample_rate: f64,
    _time_step: f64,
    _config: &PitchConfig,
) -> Result<PitchTrack> {
    Err(FeatureError::Config("pitch tracking is not implemented yet".into()))
}
