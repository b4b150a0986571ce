//! Praat-style pitch (F0) tracking: the autocorrelation method of Boersma (1993) with a Viterbi path.
//!
//! [`pitch_track`] reproduces Praat's "Sound: To Pitch (ac)..." with "very accurate" off: frames of
//! three floor periods under a Hann window, the normalised autocorrelation divided by the window's
//! own, up to `max_candidates − 1` voiced candidates per frame refined by sinc interpolation, and
//! the cheapest path through them. [`PitchTrack::value_at`] is Praat's "Get value at time..."
//! (linear interpolation in Hertz).

mod autocorr;
mod brent;
mod frames;
mod live;
mod path;
mod real_fft;
mod sinc;

use crate::error::{FeatureError, Result};
use crate::parallel;
use serde::{Deserialize, Serialize};

use frames::{global_peak, Candidates, FrameAnalyser};
pub(crate) use live::{LivePitch, Settling};

/// Parameters of Praat's "To Pitch (ac)" command. Defaults are Praat's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PitchConfig {
    /// Pitch floor in Hz (default 75).
    pub floor: f64,
    /// Pitch ceiling in Hz (default 600).
    pub ceiling: f64,
    /// Maximum number of candidates per frame, the unvoiced one included as in Praat
    /// (default 15).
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

impl PitchConfig {
    /// Checks that every parameter is usable, naming the first one that is not.
    fn validate(&self) -> Result<()> {
        let bad = |what: &str| Err(FeatureError::Config(format!("pitch: {what}")));
        if !(self.floor.is_finite() && self.floor > 0.0) {
            return bad(&format!(
                "floor must be a positive frequency, got {}",
                self.floor
            ));
        }
        if !(self.ceiling.is_finite() && self.ceiling > self.floor) {
            return bad(&format!(
                "ceiling ({}) must be finite and above the floor ({})",
                self.ceiling, self.floor
            ));
        }
        if !(2..=1000).contains(&self.max_candidates) {
            return bad(&format!(
                "max_candidates must be from 2 (one is the unvoiced candidate) to 1000, got {}",
                self.max_candidates
            ));
        }
        for (name, v) in [
            ("silence_threshold", self.silence_threshold),
            ("voicing_threshold", self.voicing_threshold),
            ("octave_cost", self.octave_cost),
            ("octave_jump_cost", self.octave_jump_cost),
            ("voiced_unvoiced_cost", self.voiced_unvoiced_cost),
        ] {
            if !v.is_finite() {
                return bad(&format!("{name} must be finite, got {v}"));
            }
        }
        Ok(())
    }
}

/// A pitch contour on a regular time grid, as Praat's Pitch object holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct PitchTrack {
    /// Time of frame 0's centre in seconds: frame `i` of the grid is centred at `t1 + i dt`.
    pub t1: f64,
    /// Time step in seconds.
    pub dt: f64,
    /// The grid frame `f0[0]` is: 0 for a whole recording's track, more for a live track that
    /// has let go of its first frames.
    pub first: usize,
    /// F0 per frame in Hz from frame `first` on; 0 where unvoiced.
    pub f0: Vec<f64>,
}

impl PitchTrack {
    /// Centre time of `f0[i]`'s frame in seconds.
    pub fn time(&self, i: usize) -> f64 {
        self.t1 + (self.first + i) as f64 * self.dt
    }

    /// F0 at time `t` as Praat's `Get value at time` (linear interpolation), `None` where unvoiced.
    ///
    /// The frame nearest to `t` decides: unvoiced (or `t` more than half a step outside the
    /// frames) gives `None`. Otherwise the value is interpolated linearly towards the other
    /// neighbouring frame, or is the nearest frame's own value when that neighbour is unvoiced or
    /// missing (the first and last half steps).
    pub fn value_at(&self, t: f64) -> Option<f64> {
        if self.f0.is_empty() || self.dt.is_nan() || self.dt <= 0.0 || !t.is_finite() {
            return None;
        }
        // The grid index less the frames let go of: an exact subtraction, so that the phase
        // between two frames does not depend on how many were.
        let index = (t - self.t1) / self.dt - self.first as f64;
        let left = index.floor();
        let mut phase = index - left;
        let (near, far) = if phase < 0.5 {
            (left, left + 1.0)
        } else {
            phase = 1.0 - phase;
            (left + 1.0, left)
        };
        let voiced = |i: f64| -> Option<f64> {
            if i < 0.0 || i >= self.f0.len() as f64 {
                return None;
            }
            let f = self.f0[i as usize];
            (f > 0.0).then_some(f)
        };
        let f_near = voiced(near)?;
        Some(match voiced(far) {
            Some(f_far) => f_near + phase * (f_far - f_near),
            None => f_near,
        })
    }
}

/// Number of frames and centre of the first one for a short-term analysis, as Praat places them:
/// as many windows of `window` seconds as fit, `dt` apart, centred on the signal. `None` when not
/// even one window fits.
pub(crate) fn frame_grid(n_samples: usize, dx: f64, window: f64, dt: f64) -> Option<(usize, f64)> {
    let duration = n_samples as f64 * dx;
    let fit = ((duration - window) / dt).floor();
    if fit.is_nan() || fit < 0.0 {
        return None;
    }
    let n_frames = fit as usize + 1;
    let t1 = 0.5 * duration - 0.5 * (n_frames as f64 * dt) + 0.5 * dt;
    Some((n_frames, t1))
}

/// Checks the sampling arguments shared by the pitch and intensity trackers.
pub(crate) fn check_input(
    what: &str,
    samples: &[f32],
    sample_rate: f64,
    time_step: f64,
) -> Result<()> {
    if !(sample_rate.is_finite() && sample_rate > 0.0) {
        return Err(FeatureError::BadSampleRate { rate: sample_rate });
    }
    if !(time_step.is_finite() && time_step > 0.0) {
        return Err(FeatureError::Config(format!(
            "{what}: time step must be positive, got {time_step} s"
        )));
    }
    check_finite(samples)
}

/// Refuses NaN and infinite samples, naming the first.
pub(crate) fn check_finite(samples: &[f32]) -> Result<()> {
    match samples.iter().position(|s| !s.is_finite()) {
        Some(index) => Err(FeatureError::NonFiniteSamples { index }),
        None => Ok(()),
    }
}

/// Tracks the pitch of `samples` (mono, in [-1, 1]) at `sample_rate` with frames every `time_step` s.
///
/// Frames are placed as Praat places them (see [`PitchTrack`]); their count is
/// `floor((duration − 3/floor) / time_step) + 1`. Audio shorter than one analysis window
/// (3 / floor seconds, 40 ms by default) is an error, [`FeatureError::TooShort`], as in Praat.
/// A sample rate too low for the floor (a window of fewer than 6 samples) gives
/// [`FeatureError::UnsupportedRate`], invalid parameters [`FeatureError::Config`], a rate that is
/// not positive [`FeatureError::BadSampleRate`] and a NaN or infinite sample
/// [`FeatureError::NonFiniteSamples`].
pub fn pitch_track(
    samples: &[f32],
    sample_rate: f64,
    time_step: f64,
    config: &PitchConfig,
) -> Result<PitchTrack> {
    check_input("pitch", samples, sample_rate, time_step)?;
    // The analysis reads the f32 samples directly (an f64 copy of an hour at 44.1 kHz would be
    // 1.3 GB); every sum and product is still done in f64.
    let mut plan = PitchPlan::new(samples.len(), sample_rate, time_step, config)?;
    plan.analyse_range(samples, 0, 0..plan.frames())?;
    Ok(plan.finish(global_peak(samples)))
}

/// Running sum, minimum and maximum of a signal read in pieces, for its global peak (the
/// largest deviation from the mean, which sets Praat's voicing scale), for
/// [`PitchPlan::finish`].
#[derive(Debug, Clone, Default)]
pub struct PeakTracker {
    sum: f64,
    count: usize,
    min: f64,
    max: f64,
}

impl PeakTracker {
    /// Adds the next piece of the signal.
    pub fn push(&mut self, piece: &[f32]) {
        let Some(&first) = piece.first() else {
            return;
        };
        if self.count == 0 {
            (self.min, self.max) = (f64::from(first), f64::from(first));
        }
        // The sum in order, one value after another (its bits depend on the order).
        let mut sum = self.sum;
        for &v in piece {
            sum += f64::from(v);
        }
        self.sum = sum;
        self.count += piece.len();
        // The extremes in lanes, in any order: a minimum is exact and skips NaN whatever the
        // order, and f32 → f64 keeps the order of values, so these are the values' own.
        const LANES: usize = 8;
        let (mut lo, mut hi) = ([first; LANES], [first; LANES]);
        let mut chunks = piece.chunks_exact(LANES);
        for chunk in &mut chunks {
            for k in 0..LANES {
                lo[k] = lo[k].min(chunk[k]);
                hi[k] = hi[k].max(chunk[k]);
            }
        }
        for &v in chunks.remainder() {
            lo[0] = lo[0].min(v);
            hi[0] = hi[0].max(v);
        }
        for k in 0..LANES {
            self.min = self.min.min(f64::from(lo[k]));
            self.max = self.max.max(f64::from(hi[k]));
        }
    }

    /// The largest absolute deviation from the mean of everything pushed (0 for nothing): the
    /// same value as the whole signal's, as the extremes are the furthest from any mean.
    pub fn peak(&self) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let mean = self.sum / self.count as f64;
        (self.max - mean)
            .abs()
            .max((self.min - mean).abs())
            .max(0.0)
    }
}

/// The pitch analysis of a signal of known length, planned once: frames are analysed piece by
/// piece from segments of the signal ([`PitchPlan::analyse_range`], in order), then
/// [`PitchPlan::finish`] runs the path finder over all of them with the signal's global peak
/// ([`PeakTracker`], which can be gathered beside the frames: they keep their local peaks) — the
/// track [`pitch_track`] gives, bit for bit. Only the candidates of every frame are kept (≈ 90 MB
/// for an hour at 5.6 ms steps), not the signal.
pub struct PitchPlan {
    analyser: FrameAnalyser,
    candidates: Candidates,
    n_frames: usize,
    t1: f64,
    time_step: f64,
    config: PitchConfig,
}

impl PitchPlan {
    /// Plans the analysis of `n` samples at `sample_rate`; errors as [`pitch_track`].
    pub fn new(n: usize, sample_rate: f64, time_step: f64, config: &PitchConfig) -> Result<Self> {
        check_input("pitch", &[], sample_rate, time_step)?;
        config.validate()?;
        let (n_frames, t1) = grid(n, sample_rate, time_step, config)?;
        let mut analyser = FrameAnalyser::new(sample_rate, config)?;
        analyser.set_signal(n);
        Ok(Self {
            analyser,
            candidates: Candidates::new(n_frames, config.max_candidates),
            n_frames,
            t1,
            time_step,
            config: config.clone(),
        })
    }

    /// Plans the analysis at `sample_rate` of signals of any length, checking what does not
    /// depend on the length: each signal then goes through [`track_of`](Self::track_of), which
    /// reuses the FFTs, the window and the candidates' memory.
    pub(crate) fn for_rate(sample_rate: f64, time_step: f64, config: &PitchConfig) -> Result<Self> {
        check_input("pitch", &[], sample_rate, time_step)?;
        config.validate()?;
        Ok(Self {
            analyser: FrameAnalyser::new(sample_rate, config)?,
            candidates: Candidates::new(0, config.max_candidates),
            n_frames: 0,
            t1: 0.0,
            time_step,
            config: config.clone(),
        })
    }

    /// The track of `samples`, as [`pitch_track`] gives it at the planned rate, bit for bit.
    pub(crate) fn track_of(&mut self, samples: &[f32]) -> Result<PitchTrack> {
        check_finite(samples)?;
        let n = samples.len();
        let (n_frames, t1) = grid(n, self.analyser.sample_rate(), self.time_step, &self.config)?;
        self.analyser.set_signal(n);
        self.candidates.clear(n_frames);
        (self.n_frames, self.t1) = (n_frames, t1);
        self.analyse_range(samples, 0, 0..n_frames)?;
        Ok(self.track(global_peak(samples)))
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.n_frames
    }

    /// The samples frame `i` reads, as absolute indices.
    pub fn support(&self, i: usize) -> std::ops::Range<usize> {
        self.analyser.support(self.t1 + i as f64 * self.time_step)
    }

    /// Analyses frames `frames` (the next ones: they continue where the last call stopped) from
    /// `segment`, which holds the samples from `base` on and covers the frames' support.
    pub fn analyse_range(
        &mut self,
        segment: &[f32],
        base: usize,
        frames: std::ops::Range<usize>,
    ) -> Result<()> {
        assert_eq!(
            frames.start,
            self.candidates.len(),
            "frames must come in order"
        );
        let (t1, dt) = (self.t1, self.time_step);
        let time = |i: usize| t1 + i as f64 * dt;
        let mut pieces = parallel::pieces(frames, 1);
        if pieces.len() == 1 {
            let analyser = &mut self.analyser;
            for i in pieces.pop().unwrap_or_default() {
                self.candidates
                    .push_frame(|slot| analyser.analyse(segment, base, time(i), slot))?;
            }
            return Ok(());
        }
        // Each thread analyses its piece with its own scratch memory (the FFTs are shared); the
        // pieces' candidates are then appended in order, as one thread would have stored them.
        let capacity = self.candidates.capacity();
        let analyser = &self.analyser;
        let done = parallel::map_each(pieces, |piece| -> Result<Candidates> {
            let mut analyser = analyser.clone();
            let mut found = Candidates::new(piece.len(), capacity);
            for i in piece {
                found.push_frame(|slot| analyser.analyse(segment, base, time(i), slot))?;
            }
            Ok(found)
        });
        for found in done {
            let found = found?;
            for j in 0..found.len() {
                self.candidates
                    .push_copy(found.frame(j), found.local_peak(j));
            }
        }
        Ok(())
    }

    /// The track along the best path through every frame's candidates, for a signal whose
    /// global peak is `global_peak` ([`PeakTracker::peak`]).
    pub fn finish(self, global_peak: f64) -> PitchTrack {
        self.track(global_peak)
    }

    fn track(&self, global_peak: f64) -> PitchTrack {
        let f0 = path::best_path(&self.candidates, global_peak, self.time_step, &self.config);
        PitchTrack {
            t1: self.t1,
            dt: self.time_step,
            first: 0,
            f0,
        }
    }
}

/// The frame grid of `n` samples at `sample_rate` ([`frame_grid`] with windows of three floor
/// periods), or [`FeatureError::TooShort`] when not one window fits.
fn grid(n: usize, sample_rate: f64, time_step: f64, config: &PitchConfig) -> Result<(usize, f64)> {
    let dx = 1.0 / sample_rate;
    let window = 3.0 / config.floor;
    frame_grid(n, dx, window, time_step).ok_or_else(|| FeatureError::TooShort {
        reason: format!(
            "pitch analysis needs at least {:.4} s (3 periods of the {} Hz floor), got {:.4} s",
            window,
            config.floor,
            n as f64 * dx
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intensity::IntensityTrack;

    fn sine(freq: f64, rate: f64, seconds: f64, amplitude: f64) -> Vec<f32> {
        let n = (rate * seconds) as usize;
        (0..n)
            .map(|i| {
                (amplitude * (2.0 * std::f64::consts::PI * freq * i as f64 / rate).sin()) as f32
            })
            .collect()
    }

    #[test]
    fn the_peak_of_pieces_is_the_peak_of_the_whole_to_the_bit() {
        // An off-centre signal with its extremes in lanes and remainders of every kind, whose
        // f64 sum is rounded (values near 100 between values of 1e-10 and less: a sum of f32
        // values of a few binary orders is exact in f64, in any order) and whose mean is as
        // large as its peak, so that the peak's bits depend on the sum's.
        let x: Vec<f32> = (0..50_000)
            .map(|i| {
                let t = i as f64;
                let v = if i % 2 == 0 {
                    100.0 + (t * 0.013).sin()
                } else {
                    1e-10 * (1.5 + (t * 0.7).sin()) * (-((i * 7919 % 41) as f64)).exp2()
                };
                v as f32
            })
            .collect();
        let whole = frames::global_peak(&x);
        for sizes in [&[1usize][..], &[7, 8, 9], &[4096], &[3, 1000, 17, 64, 1]] {
            let mut peak = PeakTracker::default();
            let mut at = 0;
            for &n in sizes.iter().cycle() {
                if at >= x.len() {
                    break;
                }
                let end = (at + n).min(x.len());
                peak.push(&x[at..end]);
                at = end;
            }
            assert_eq!(
                peak.peak().to_bits(),
                whole.to_bits(),
                "pieces of {sizes:?}"
            );
        }
        assert_eq!(PeakTracker::default().peak(), 0.0);
    }

    #[test]
    fn pure_sine_gives_its_frequency() {
        for (freq, rate) in [(100.0, 16_000.0), (220.0, 44_100.0), (440.0, 48_000.0)] {
            let x = sine(freq, rate, 1.0, 0.5);
            let track = pitch_track(&x, rate, 0.005, &PitchConfig::default()).unwrap();
            assert!(!track.f0.is_empty());
            let mut worst: f64 = 0.0;
            for &f in &track.f0 {
                assert!(f > 0.0, "a frame of a {freq} Hz sine is unvoiced");
                worst = worst.max((f - freq).abs() / freq);
            }
            println!("sine {freq} Hz at {rate} Hz: worst relative F0 error {worst:.2e}");
            assert!(worst < 1e-3, "{freq} Hz sine: worst relative error {worst}");
        }
    }

    #[test]
    fn silence_is_unvoiced() {
        let x = vec![0.0f32; 16_000];
        let track = pitch_track(&x, 16_000.0, 0.005, &PitchConfig::default()).unwrap();
        assert_eq!(track.f0.len(), 193);
        assert!(track.f0.iter().all(|&f| f == 0.0));
        assert_eq!(track.value_at(0.5), None);
    }

    #[test]
    fn too_short_is_an_error() {
        let x = vec![0.1f32; 600]; // 37.5 ms < 40 ms
        match pitch_track(&x, 16_000.0, 0.005, &PitchConfig::default()) {
            Err(FeatureError::TooShort { reason }) => assert!(reason.contains("0.04")),
            other => panic!("expected TooShort, got {other:?}"),
        }
        // Exactly one window fits: one frame.
        let x = sine(200.0, 16_000.0, 0.041, 0.5);
        let track = pitch_track(&x, 16_000.0, 0.005, &PitchConfig::default()).unwrap();
        assert_eq!(track.f0.len(), 1);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let x = vec![0.0f32; 16_000];
        let cfg = PitchConfig::default();
        assert!(matches!(
            pitch_track(&x, 0.0, 0.005, &cfg),
            Err(FeatureError::BadSampleRate { .. })
        ));
        assert!(matches!(
            pitch_track(&x, 16_000.0, -1.0, &cfg),
            Err(FeatureError::Config(_))
        ));
        let bad = PitchConfig {
            ceiling: 50.0,
            ..cfg.clone()
        };
        assert!(matches!(
            pitch_track(&x, 16_000.0, 0.005, &bad),
            Err(FeatureError::Config(_))
        ));
        let mut nan = x.clone();
        nan[5] = f32::NAN;
        assert!(matches!(
            pitch_track(&nan, 16_000.0, 0.005, &cfg),
            Err(FeatureError::NonFiniteSamples { index: 5 })
        ));
    }

    #[test]
    fn unusual_settings_do_not_panic() {
        for rate in [500.0, 1_000.0, 8_000.0, 16_000.0] {
            for floor in [10.0, 75.0, 500.0, 2_000.0, 5_000.0] {
                let x = sine(150.0, rate, 0.5, 0.5);
                let config = PitchConfig {
                    floor,
                    ceiling: floor * 8.0,
                    ..PitchConfig::default()
                };
                match pitch_track(&x, rate, 0.01, &config) {
                    Ok(track) => assert!(track.f0.iter().all(|f| f.is_finite() && *f >= 0.0)),
                    Err(
                        FeatureError::Config(_)
                        | FeatureError::UnsupportedRate { .. }
                        | FeatureError::TooShort { .. },
                    ) => {}
                    Err(e) => panic!("unexpected error {e}"),
                }
            }
        }
    }

    #[test]
    fn a_track_that_let_go_of_its_first_frames_gives_the_same_bits() {
        // A grid whose times are not exact in binary (1/180 s), as the live tracks have.
        let (t1, dt) = (0.011_377, 0.005_555_555_6);
        let f0: Vec<f64> = (0..400)
            .map(|i| 100.0 + (i as f64 * 0.37).sin() * 30.0)
            .collect();
        let whole = PitchTrack {
            t1,
            dt,
            first: 0,
            f0: f0.clone(),
        };
        let db: Vec<f64> = f0.iter().map(|f| f * 0.5).collect();
        let loud = IntensityTrack {
            t1,
            dt,
            first: 0,
            db: db.clone(),
        };
        for first in [1, 37, 200] {
            let rest = PitchTrack {
                t1,
                dt,
                first,
                f0: f0[first..].to_vec(),
            };
            let quiet = IntensityTrack {
                t1,
                dt,
                first,
                db: db[first..].to_vec(),
            };
            for k in 0..2000 {
                let t = t1 + (first + 2) as f64 * dt + k as f64 * 0.000_531;
                if t > whole.time(397) {
                    break;
                }
                let (a, b) = (whole.value_at(t).unwrap(), rest.value_at(t).unwrap());
                assert_eq!(a.to_bits(), b.to_bits(), "pitch, first {first}, t {t}");
                let (a, b) = (loud.value_at(t).unwrap(), quiet.value_at(t).unwrap());
                assert_eq!(a.to_bits(), b.to_bits(), "intensity, first {first}, t {t}");
            }
        }
    }

    #[test]
    fn value_at_interpolates_like_praat() {
        let track = PitchTrack {
            t1: 0.02,
            dt: 0.01,
            first: 0,
            f0: vec![100.0, 200.0, 0.0, 300.0],
        };
        // Before the first half step and after the last: undefined.
        assert_eq!(track.value_at(0.0149), None);
        assert_eq!(track.value_at(0.0551), None);
        // First half step: the first frame's value.
        assert_eq!(track.value_at(0.016), Some(100.0));
        // Between two voiced frames: linear.
        assert!((track.value_at(0.0225).unwrap() - 125.0).abs() < 1e-9);
        // Near a voiced frame whose neighbour is unvoiced: the voiced value.
        assert_eq!(track.value_at(0.0325), Some(200.0));
        // Nearest frame unvoiced: undefined.
        assert_eq!(track.value_at(0.0375), None);
        assert_eq!(track.value_at(0.051), Some(300.0));
    }
}
