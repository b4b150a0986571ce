//! Praat-style intensity contour ("To Intensity" with "subtract mean").
//!
//! [`intensity_track`] reproduces Praat's "Sound: To Intensity...": a Kaiser–Bessel window
//! 6.4 / min_pitch long (effective length 3.2 / min_pitch) around every frame centre, the window's
//! mean removed, and the weighted mean square in dB re (2·10⁻⁵)². [`IntensityTrack::value_at`] is
//! Praat's "Get value at time..." with its default cubic interpolation.

use crate::error::{FeatureError, Result};
use crate::pitch::{check_finite, check_input, frame_grid};
use crate::sums::{lanes_sum, weighted_power};
use serde::{Deserialize, Serialize};

/// The dB value Praat gives a frame whose weighted mean square is zero (digital silence).
pub const SILENCE_DB: f64 = -300.0;

/// The length a live signal counts as until its end is known: past any real one.
const LIVE_LENGTH: usize = 1 << 50;

/// Squared reference pressure, (2·10⁻⁵ Pa)².
const REFERENCE_POWER: f64 = 4.0e-10;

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
        Self {
            min_pitch: 100.0,
            subtract_mean: true,
        }
    }
}

/// An intensity contour in dB on a regular time grid, as Praat's Intensity object holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct IntensityTrack {
    /// Time of frame 0's centre in seconds: frame `i` of the grid is centred at `t1 + i dt`.
    pub t1: f64,
    /// Time step in seconds.
    pub dt: f64,
    /// The grid frame `db[0]` is: 0 for a whole recording's track, more for a live track that
    /// has let go of its first frames.
    pub first: usize,
    /// Intensity per frame in dB (re 2·10⁻⁵); [`SILENCE_DB`] (−300) where the window is silent.
    pub db: Vec<f64>,
}

impl IntensityTrack {
    /// Centre time of `db[i]`'s frame in seconds.
    pub fn time(&self, i: usize) -> f64 {
        self.t1 + (self.first + i) as f64 * self.dt
    }

    /// Intensity at time `t` with Praat's default interpolation for `Get value` (cubic),
    /// `None` outside the frames' range.
    ///
    /// The range is the frames' cells: from half a step before the first centre to half a step
    /// after the last. Between the outer centres and the cell edges the outer frame's value is
    /// returned; next to the first and last frame the interpolation falls back to linear.
    pub fn value_at(&self, t: f64) -> Option<f64> {
        let n = self.db.len();
        if n == 0 || self.dt.is_nan() || self.dt <= 0.0 || !t.is_finite() {
            return None;
        }
        let left_edge = self.t1 + (self.first as f64 - 0.5) * self.dt;
        let right_edge = left_edge + n as f64 * self.dt;
        if t < left_edge || t > right_edge {
            return None;
        }
        // The grid index less the frames let go of (an exact subtraction), so that the
        // interpolation does not depend on how many were.
        Some(cubic_at(
            &self.db,
            (t - self.t1) / self.dt - self.first as f64,
        ))
    }
}

/// Praat's "cubic" interpolation of `y` at real index `x` (0-based): a cubic through the two
/// neighbours with central-difference slopes; linear next to the ends, clamped outside.
fn cubic_at(y: &[f64], x: f64) -> f64 {
    let n = y.len();
    if x >= (n - 1) as f64 {
        return y[n - 1];
    }
    if x <= 0.0 {
        return y[0];
    }
    let left = x.floor();
    let l = left as usize;
    if x == left {
        return y[l];
    }
    let r = l + 1;
    let fl = x - left; // distance to the left neighbour
    let fr = 1.0 - fl;
    if l == 0 || r == n - 1 {
        return y[l] + fl * (y[r] - y[l]);
    }
    let (yl, yr) = (y[l], y[r]);
    let slope_l = 0.5 * (yr - y[l - 1]);
    let slope_r = 0.5 * (y[r + 1] - yl);
    yl * fr + yr * fl
        - fl * fr * (0.5 * (slope_r - slope_l) + (fl - 0.5) * (slope_l + slope_r - 2.0 * (yr - yl)))
}

/// Modified Bessel function of the first kind, order 0, by its power series (converges quickly
/// for the arguments of the Kaiser window, up to about 20).
fn bessel_i0(x: f64) -> f64 {
    let q = 0.25 * x * x;
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut k = 1.0;
    while term > 1e-17 * sum {
        term *= q / (k * k);
        sum += term;
        k += 1.0;
    }
    sum
}

/// Computes the intensity of `samples` (mono, in [-1, 1]) with frames every `time_step` s.
///
/// Frames are centred on the signal like Praat's: `floor((duration − 6.4/min_pitch) / time_step)
/// + 1` of them. Audio shorter than one window (64 ms by default) is an error,
/// [`FeatureError::TooShort`], as in Praat; invalid parameters give [`FeatureError::Config`], a
/// rate that is not positive [`FeatureError::BadSampleRate`] and a NaN or infinite sample
/// [`FeatureError::NonFiniteSamples`].
/// Silent windows get [`SILENCE_DB`], never NaN or −∞.
pub fn intensity_track(
    samples: &[f32],
    sample_rate: f64,
    time_step: f64,
    config: &IntensityConfig,
) -> Result<IntensityTrack> {
    check_input("intensity", samples, sample_rate, time_step)?;
    let plan = IntensityPlan::new(samples.len(), sample_rate, time_step, config)?;
    let db = plan.frames_range(samples, 0, 0..plan.frames());
    Ok(plan.track(db))
}

/// The intensity analysis of a signal of known length, planned once: its frame grid and window.
/// Frames can then be computed piece by piece from segments of the signal
/// ([`IntensityPlan::frames_range`]), with the same values as [`intensity_track`].
pub struct IntensityPlan {
    n: usize,
    dx: f64,
    time_step: f64,
    n_frames: usize,
    t1: f64,
    /// Window length in seconds (6.4 periods of the minimum pitch).
    window: f64,
    min_pitch: f64,
    half: usize,
    weights: Vec<f64>,
    full_weight: f64,
    subtract_mean: bool,
}

impl IntensityPlan {
    /// Plans the analysis of `n` samples at `sample_rate`; errors as [`intensity_track`].
    pub fn new(
        n: usize,
        sample_rate: f64,
        time_step: f64,
        config: &IntensityConfig,
    ) -> Result<Self> {
        let mut plan = Self::for_rate(sample_rate, time_step, config)?;
        plan.set_length(n)?;
        Ok(plan)
    }

    /// Plans the analysis at `sample_rate` of signals of any length (the window), checking what
    /// does not depend on the length; [`track_of`](Self::track_of) then analyses each signal.
    pub(crate) fn for_rate(
        sample_rate: f64,
        time_step: f64,
        config: &IntensityConfig,
    ) -> Result<Self> {
        check_input("intensity", &[], sample_rate, time_step)?;
        if !(config.min_pitch.is_finite() && config.min_pitch > 0.0) {
            return Err(FeatureError::Config(format!(
                "intensity: min_pitch must be a positive frequency, got {}",
                config.min_pitch
            )));
        }
        let dx = 1.0 / sample_rate;
        let window = 6.4 / config.min_pitch;
        // Kaiser–Bessel window over ±half, indexed by offset + half.
        let half_duration = 0.5 * window;
        let half = (half_duration / dx).floor() as usize;
        let weights: Vec<f64> = (0..=2 * half)
            .map(|k| {
                let u = (k as f64 - half as f64) * dx / half_duration;
                let root = 1.0 - u * u;
                if root <= 0.0 {
                    0.0
                } else {
                    bessel_i0(
                        (2.0 * std::f64::consts::PI * std::f64::consts::PI + 0.5) * root.sqrt(),
                    )
                }
            })
            .collect();
        let full_weight = lanes_sum(&weights);
        Ok(Self {
            n: 0,
            dx,
            time_step,
            n_frames: 0,
            t1: 0.0,
            window,
            min_pitch: config.min_pitch,
            half,
            weights,
            full_weight,
            subtract_mean: config.subtract_mean,
        })
    }

    /// Plans the analysis of a live signal, whose length is not known: frame 0 is centred half
    /// a window after the first sample and the frames go on until [`end_live`](Self::end_live)
    /// says where the signal ends.
    pub(crate) fn live(sample_rate: f64, time_step: f64, config: &IntensityConfig) -> Result<Self> {
        let mut plan = Self::for_rate(sample_rate, time_step, config)?;
        (plan.n, plan.n_frames, plan.t1) = (LIVE_LENGTH, usize::MAX, 0.5 * plan.window);
        Ok(plan)
    }

    /// A live signal ends after `n` samples: the frames are those that fit in it whole (as many
    /// as Praat places on `n` samples), and samples past the end are not read.
    /// Frames that fit whole in `n` samples.
    pub(crate) fn frames_fitting(&self, n: usize) -> usize {
        frame_grid(n, self.dx, self.window, self.time_step).map_or(0, |g| g.0)
    }

    /// Errors as [`intensity_track`] when not one window fits.
    pub(crate) fn end_live(&mut self, n: usize) -> Result<()> {
        let (n_frames, _) =
            frame_grid(n, self.dx, self.window, self.time_step).ok_or_else(|| self.too_short(n))?;
        (self.n, self.n_frames) = (n, n_frames);
        Ok(())
    }

    /// Places the frames on a signal of `n` samples, centred as Praat centres them.
    fn set_length(&mut self, n: usize) -> Result<()> {
        let Some((n_frames, t1)) = frame_grid(n, self.dx, self.window, self.time_step) else {
            return Err(self.too_short(n));
        };
        (self.n, self.n_frames, self.t1) = (n, n_frames, t1);
        Ok(())
    }

    fn too_short(&self, n: usize) -> FeatureError {
        FeatureError::TooShort {
            reason: format!(
                "intensity analysis needs at least {:.4} s (6.4 periods of {} Hz), got {:.4} s",
                self.window,
                self.min_pitch,
                n as f64 * self.dx
            ),
        }
    }

    /// The track of `samples`, as [`intensity_track`] gives it at the planned rate, bit for bit.
    pub(crate) fn track_of(&mut self, samples: &[f32]) -> Result<IntensityTrack> {
        check_finite(samples)?;
        self.set_length(samples.len())?;
        let db = self.frames_range(samples, 0, 0..self.n_frames);
        Ok(self.track(db))
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.n_frames
    }

    /// Centre sample of frame `i` and the samples its window reads (absolute indices).
    fn span(&self, i: usize) -> (isize, std::ops::Range<usize>) {
        let t = self.t1 + i as f64 * self.time_step;
        let mid = ((t - 0.5 * self.dx) / self.dx + 0.5).floor() as isize;
        let first = (mid - self.half as isize).max(0) as usize;
        let last = ((mid + self.half as isize) as usize).min(self.n - 1);
        (mid, first..last + 1)
    }

    /// Seconds between frames.
    pub(crate) fn time_step(&self) -> f64 {
        self.time_step
    }

    /// Centre time of frame `i` in seconds.
    pub(crate) fn frame_time(&self, i: usize) -> f64 {
        self.t1 + i as f64 * self.time_step
    }

    /// The samples frame `i` reads, as absolute sample indices.
    pub fn support(&self, i: usize) -> std::ops::Range<usize> {
        self.span(i).1
    }

    /// Intensity in dB of frames `frames`, from `segment`, which holds the samples from `base`
    /// on and must cover every frame's [`support`](Self::support).
    pub fn frames_range(
        &self,
        segment: &[f32],
        base: usize,
        frames: std::ops::Range<usize>,
    ) -> Vec<f64> {
        crate::parallel::map_pieces(frames, 1, |piece| self.db_of(segment, base, piece)).concat()
    }

    /// [`frames_range`](Self::frames_range) on one thread.
    fn db_of(&self, segment: &[f32], base: usize, frames: std::ops::Range<usize>) -> Vec<f64> {
        frames
            .map(|i| {
                let (mid, range) = self.span(i);
                let first = range.start;
                let span = &segment[range.start - base..range.end - base];
                let mean = if self.subtract_mean {
                    lanes_sum(span) / span.len() as f64
                } else {
                    0.0
                };
                let w = &self.weights[(first as isize - mid + self.half as isize) as usize..]
                    [..span.len()];
                let weight = if span.len() == self.weights.len() {
                    self.full_weight
                } else {
                    lanes_sum(w)
                };
                let power = weighted_power(span, w, mean);
                let mean_square = power / weight;
                if mean_square > 0.0 {
                    10.0 * (mean_square / REFERENCE_POWER).log10()
                } else {
                    SILENCE_DB
                }
            })
            .collect()
    }

    /// The track of all frames' values.
    pub fn track(&self, db: Vec<f64>) -> IntensityTrack {
        IntensityTrack {
            t1: self.t1,
            dt: self.time_step,
            first: 0,
            db,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bessel_matches_known_values() {
        // I0(1) and I0(10) from Abramowitz & Stegun, table 9.8.
        assert!((bessel_i0(1.0) - 1.266_065_877_752_008).abs() < 1e-14);
        assert!((bessel_i0(10.0) / 2_815.716_628_466_254 - 1.0).abs() < 1e-13);
    }

    #[test]
    fn sine_has_the_intensity_of_its_mean_square() {
        // A 0.1-amplitude sine has mean square 0.005: 10·log10(0.005 / 4e-10) ≈ 70.97 dB.
        let rate = 16_000.0;
        let x: Vec<f32> = (0..16_000)
            .map(|i| (0.1 * (2.0 * std::f64::consts::PI * 250.0 * i as f64 / rate).sin()) as f32)
            .collect();
        let track = intensity_track(&x, rate, 0.005, &IntensityConfig::default()).unwrap();
        let expected = 10.0 * (0.005f64 / 4e-10).log10();
        let worst = track
            .db
            .iter()
            .fold(0.0f64, |m, v| m.max((v - expected).abs()));
        println!("250 Hz sine: worst deviation from {expected:.3} dB is {worst:.2e} dB");
        assert!(worst < 0.01);
    }

    #[test]
    fn subtract_mean_removes_a_dc_offset() {
        let rate = 16_000.0;
        let tone: Vec<f64> = (0..8_000)
            .map(|i| 0.05 * (2.0 * std::f64::consts::PI * 300.0 * i as f64 / rate).sin())
            .collect();
        let plain: Vec<f32> = tone.iter().map(|&v| v as f32).collect();
        let offset: Vec<f32> = tone.iter().map(|&v| (v + 0.2) as f32).collect();
        let on = IntensityConfig::default();
        let off = IntensityConfig {
            subtract_mean: false,
            ..on.clone()
        };
        let a = intensity_track(&plain, rate, 0.01, &on).unwrap();
        let b = intensity_track(&offset, rate, 0.01, &on).unwrap();
        let c = intensity_track(&offset, rate, 0.01, &off).unwrap();
        for ((a, b), c) in a.db.iter().zip(&b.db).zip(&c.db) {
            assert!((a - b).abs() < 1e-3, "DC left in: {a} vs {b}");
            // Without subtraction the offset's power (0.04 + 0.00125) dominates: ≈ 80.1 dB.
            let expected = 10.0 * ((0.04 + 0.05f64.powi(2) / 2.0) / 4e-10).log10();
            assert!((c - expected).abs() < 0.05, "{c} vs {expected}");
        }
    }

    #[test]
    fn silence_is_finite() {
        let x = vec![0.0f32; 16_000];
        let track = intensity_track(&x, 16_000.0, 0.005, &IntensityConfig::default()).unwrap();
        assert_eq!(track.db.len(), 188);
        assert!(track.db.iter().all(|&v| v == SILENCE_DB));
        assert_eq!(track.value_at(0.5), Some(SILENCE_DB));
    }

    #[test]
    fn unusual_settings_do_not_panic() {
        let x: Vec<f32> = (0..8_000)
            .map(|i| ((i % 37) as f32 - 18.0) / 40.0)
            .collect();
        for min_pitch in [1.0, 50.0, 1_000.0, 1e6] {
            let config = IntensityConfig {
                min_pitch,
                ..IntensityConfig::default()
            };
            match intensity_track(&x, 16_000.0, 0.003, &config) {
                Ok(track) => assert!(track.db.iter().all(|v| v.is_finite())),
                Err(FeatureError::TooShort { .. }) => assert!(min_pitch < 10.0),
                Err(e) => panic!("unexpected error {e}"),
            }
        }
    }

    #[test]
    fn too_short_is_an_error() {
        let x = vec![0.1f32; 1000]; // 62.5 ms < 64 ms
        match intensity_track(&x, 16_000.0, 0.005, &IntensityConfig::default()) {
            Err(FeatureError::TooShort { reason }) => assert!(reason.contains("0.064")),
            other => panic!("expected TooShort, got {other:?}"),
        }
    }

    #[test]
    fn value_at_is_cubic_inside_and_clamped_at_the_cells() {
        let track = IntensityTrack {
            t1: 0.1,
            dt: 0.01,
            first: 0,
            db: vec![1.0, 2.0, 4.0, 8.0, 16.0],
        };
        assert_eq!(track.value_at(0.0949), None);
        assert_eq!(track.value_at(0.1451), None);
        assert_eq!(track.value_at(0.096), Some(1.0));
        assert_eq!(track.value_at(0.144), Some(16.0));
        assert!((track.value_at(0.12).unwrap() - 4.0).abs() < 1e-12);
        // Next to the ends: linear.
        assert!((track.value_at(0.105).unwrap() - 1.5).abs() < 1e-12);
        // Inside: a cubic exact on the samples of a cubic polynomial.
        let cubic: Vec<f64> = (0..6).map(|i| f64::from(i * i)).collect();
        let t = IntensityTrack {
            t1: 0.0,
            dt: 1.0,
            first: 0,
            db: cubic,
        };
        assert!((t.value_at(2.5).unwrap() - 6.25).abs() < 1e-12);
    }
}
