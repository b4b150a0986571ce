//! The paper's four prosodic features (SPEC.md §3.3): Praat intensity and pitch sampled at
//! `t = 0, Δ, 2Δ, … < duration − Δ`, normalised as Chiu & Marsella (2011)
//! (`max(ln(dB) − 3, 0)`, `max(ln(F0 + 1) − 4, 0)`), and their backward differences divided by Δ
//! in milliseconds. Column order `[intensity, Δintensity, pitch, Δpitch]` as the original code.

use crate::config::ProsodyConfig;
use crate::intensity::IntensityTrack;
use crate::pitch::PitchTrack;
use ndarray::Array2;

/// The sampling grid: `numpy.arange(0, duration − Δ, Δ)`.
pub fn sample_times(duration: f64, dt: f64) -> Vec<f64> {
    let stop = duration - dt;
    if stop <= 0.0 {
        return Vec::new();
    }
    let n = (stop / dt).ceil() as usize;
    (0..n).map(|i| i as f64 * dt).collect()
}

/// The raw Praat tracks of one signal.
pub struct ProsodyTracks<'a> {
    /// The pitch contour.
    pub pitch: &'a PitchTrack,
    /// The intensity contour.
    pub intensity: &'a IntensityTrack,
}

/// Raw F0 in Hz at time `t` (0 where unvoiced or undefined).
pub(crate) fn raw_pitch_at(track: &PitchTrack, t: f64) -> f64 {
    track.value_at(t).unwrap_or(0.0)
}

/// Raw intensity in dB at time `t` (0 where undefined).
pub(crate) fn raw_intensity_at(track: &IntensityTrack, t: f64) -> f64 {
    track.value_at(t).filter(|v| v.is_finite()).unwrap_or(0.0)
}

/// Raw F0 in Hz (0 where unvoiced or undefined) on the sampling grid of a signal lasting
/// `duration` seconds, from its track, as a `[n, 1]` matrix.
pub fn raw_pitch_of(track: &PitchTrack, duration: f64, config: &ProsodyConfig) -> Array2<f64> {
    let times = sample_times(duration, config.time_step);
    Array2::from_shape_fn((times.len(), 1), |(i, _)| raw_pitch_at(track, times[i]))
}

/// Raw intensity in dB (0 where undefined) on the sampling grid of a signal lasting `duration`
/// seconds, from its track, as a `[n, 1]` matrix.
pub fn raw_intensity_of(
    track: &IntensityTrack,
    duration: f64,
    config: &ProsodyConfig,
) -> Array2<f64> {
    let times = sample_times(duration, config.time_step);
    Array2::from_shape_fn((times.len(), 1), |(i, _)| raw_intensity_at(track, times[i]))
}

/// The four prosodic features sample after sample: each row needs the previous one for its
/// differences.
#[derive(Debug, Clone)]
pub(crate) struct ProsodyRows {
    dt_ms: f64,
    /// The previous sample's normalised intensity and pitch, once there is one.
    prev: Option<(f64, f64)>,
}

impl ProsodyRows {
    /// Rows `Δ = time_step` seconds apart, the first one at time 0.
    pub fn new(time_step: f64) -> Self {
        Self {
            dt_ms: time_step * 1000.0,
            prev: None,
        }
    }

    /// The next row, `[intensity, Δintensity, pitch, Δpitch]`, from the tracks at time `t`.
    pub fn next(&mut self, t: &ProsodyTracks<'_>, time: f64) -> [f64; 4] {
        let db = t
            .intensity
            .value_at(time)
            .filter(|v| v.is_finite())
            .unwrap_or(0.0);
        let f0 = t
            .pitch
            .value_at(time)
            .filter(|v| v.is_finite())
            .unwrap_or(0.0);
        let int_n = (db.max(f64::EPSILON).ln() - 3.0).max(0.0);
        let pitch_n = ((f0 + 1.0).ln() - 4.0).max(0.0);
        let (d_int, d_pitch) = match self.prev {
            Some((prev_i, prev_p)) => (
                (int_n - prev_i) / self.dt_ms,
                (pitch_n - prev_p) / self.dt_ms,
            ),
            None => (0.0, 0.0),
        };
        self.prev = Some((int_n, pitch_n));
        [int_n, d_int, pitch_n, d_pitch]
    }
}

/// The four normalised prosodic features on the sampling grid of a signal lasting `duration`
/// seconds, from its tracks, `[n, 4]`.
pub fn prosody_of(t: &ProsodyTracks<'_>, duration: f64, config: &ProsodyConfig) -> Array2<f64> {
    let times = sample_times(duration, config.time_step);
    let mut rows = ProsodyRows::new(config.time_step);
    let mut out = Array2::<f64>::zeros((times.len(), 4));
    for (mut row, &time) in out.rows_mut().into_iter().zip(&times) {
        for (o, v) in row.iter_mut().zip(rows.next(t, time)) {
            *o = v;
        }
    }
    out
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_matches_numpy_arange() {
        // numpy.arange(0, 1.0 - 0.005, 0.005) has 199 values; 68.8333125 s gives 13766.
        assert_eq!(sample_times(1.0, 0.005).len(), 199);
        assert_eq!(sample_times(1_101_333.0 / 16000.0, 0.005).len(), 13766);
        assert!(sample_times(0.004, 0.005).is_empty());
    }
}
