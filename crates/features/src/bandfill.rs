//! A stationary noise floor in the empty band of upsampled audio.
//!
//! A model trained on full-band speech (the authors' model: 44.1 kHz) sees an empty band above
//! the original Nyquist frequency when given upsampled 16 kHz speech, and its MFCCs change a lot
//! (digital silence in those filters). Measured on Trinity speech (models/default/MODEL_CARD.md),
//! white noise high-passed above the old Nyquist at about −33 dB re the recording's RMS brings the
//! motion much closer to what the full-band recording gives than plain resampling does.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use crate::error::Result;
use crate::source::{SignalInfo, Sink, Source};

/// One RBJ high-pass biquad (direct form I).
#[derive(Clone)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
}

impl Biquad {
    fn highpass(cutoff: f64, rate: f64, q: f64) -> Self {
        let w0 = 2.0 * std::f64::consts::PI * cutoff / rate;
        let (s, c) = w0.sin_cos();
        let alpha = s / (2.0 * q);
        let a0 = 1.0 + alpha;
        Self {
            b: [(1.0 + c) / 2.0 / a0, -(1.0 + c) / a0, (1.0 + c) / 2.0 / a0],
            a: [-2.0 * c / a0, (1.0 - alpha) / a0],
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }

    /// The terms from earlier samples are summed first, so the new sample (the output of the
    /// biquad before, in a chain) is one multiply and one add from the output.
    #[inline]
    fn run(&mut self, x: f64) -> f64 {
        let past = self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        let y = self.b[0] * x + past;
        self.x = [x, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }
}

/// Biquads in the 8th-order Butterworth high-pass.
const SECTIONS: usize = 4;

/// An 8th-order Butterworth high-pass as four biquads.
fn butterworth_highpass(cutoff: f64, rate: f64) -> [Biquad; SECTIONS] {
    std::array::from_fn(|i| {
        let k = i + 1;
        let theta = std::f64::consts::PI * (2 * k - 1) as f64 / (4 * SECTIONS) as f64;
        Biquad::highpass(cutoff, rate, 1.0 / (2.0 * theta.cos()))
    })
}

/// Deterministic white noise (xorshift64*, uniform in [-1, 1)), so results are reproducible.
#[derive(Clone)]
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (v >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Level of the floor relative to the recording's RMS, in dB.
pub const DEFAULT_LEVEL_DB: f64 = -33.0;

/// Adds white noise high-passed above `cutoff_hz` to `samples` (at `rate` Hz), scaled to
/// `level_db` relative to the samples' RMS. Silent input stays silent.
pub fn fill_empty_band(samples: &mut [f32], rate: u32, cutoff_hz: f64, level_db: f64) {
    let mut energy = Energy::default();
    energy.add(samples);
    if let Some(mut fill) = BandFill::new(rate, cutoff_hz, level_db, energy) {
        fill.apply(samples);
    }
}

/// Count and sum of squares of a signal read in pieces, in order (for its RMS).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Energy {
    /// Samples added.
    pub n: usize,
    /// Sum of their squares, accumulated in f64 in order.
    pub sum_squares: f64,
}

impl Energy {
    /// Adds the next piece.
    pub fn add(&mut self, x: &[f32]) {
        for &s in x {
            self.sum_squares += (s as f64).powi(2);
        }
        self.n += x.len();
    }

    fn rms(&self) -> f64 {
        (self.sum_squares / self.n as f64).sqrt()
    }
}

/// The noise floor for one signal, planned from its [`Energy`]: [`BandFill::apply`] to its
/// samples in order, in pieces or at once, adds what [`fill_empty_band`] adds.
#[derive(Clone)]
pub(crate) struct BandFill {
    gain: f64,
    noise: Noise,
    chain: [Biquad; SECTIONS],
}

impl BandFill {
    /// Plans the floor; `None` when there is nothing to add (silent or empty signal, or a cutoff
    /// at or above Nyquist).
    pub fn new(rate: u32, cutoff_hz: f64, level_db: f64, energy: Energy) -> Option<Self> {
        Self::probed(rate, cutoff_hz, level_db, energy, None)
    }

    /// [`BandFill::new`], with the noise's energy read from `probe` (made beside the pass that
    /// measured `energy`, for the same rate and cutoff) as far as it reaches.
    fn probed(
        rate: u32,
        cutoff_hz: f64,
        level_db: f64,
        energy: Energy,
        probe: Option<Probe>,
    ) -> Option<Self> {
        let n = energy.n;
        if n == 0 || cutoff_hz >= rate as f64 / 2.0 {
            return None;
        }
        let rms = energy.rms();
        if rms == 0.0 {
            return None;
        }
        let fresh = Self::fresh(rate, cutoff_hz);
        // The filtered noise's RMS over the signal's length sets the gain.
        let probe = probe.unwrap_or_else(|| Probe::start(fresh.clone()));
        let noise_rms = (probe.energy_at(n) / n as f64).sqrt();
        if noise_rms == 0.0 {
            return None;
        }
        Some(Self {
            gain: rms * 10f64.powf(level_db / 20.0) / noise_rms,
            ..fresh
        })
    }

    /// The noise at its start, unscaled.
    fn fresh(rate: u32, cutoff_hz: f64) -> Self {
        Self {
            gain: 1.0,
            noise: Noise(0x9e37_79b9_7f4a_7c15),
            chain: butterworth_highpass(cutoff_hz, rate as f64),
        }
    }

    /// Hands the next `n` values of the filtered noise to `each`, in order.
    #[inline]
    fn run(&mut self, n: usize, mut each: impl FnMut(f64)) {
        let mut noise = self.noise.clone();
        let mut chain = self.chain.clone();
        for _ in 0..n {
            let mut v = noise.next();
            for b in &mut chain {
                v = b.run(v);
            }
            each(v);
        }
        self.noise = noise;
        self.chain = chain;
    }

    /// Adds the floor to the next samples.
    pub fn apply(&mut self, x: &mut [f32]) {
        let gain = self.gain;
        let mut samples = x.iter_mut();
        self.run(samples.len(), |v| {
            if let Some(s) = samples.next() {
                *s = (*s as f64 + gain * v) as f32;
            }
        });
    }
}

/// The filtered noise's energy (its sum of squares, in order) over its first samples, with the
/// generator's state kept every [`PROBE_STEP`] samples, so that the energy over any length is
/// read from the nearest step before it and the few samples after, as one sum from the start
/// would give it.
struct Probe {
    /// `(samples, energy over them, the noise from there on)`, the first at 0.
    steps: Vec<(usize, f64, BandFill)>,
}

/// Samples between the states a [`Probe`] keeps.
const PROBE_STEP: usize = 1 << 14;

/// The most samples a probe made before the signal's length is known runs ahead (an unlikely
/// length hint does not set it off for long).
const PROBE_AHEAD: usize = 1 << 26;

impl Probe {
    /// A probe of `fresh`'s noise over nothing yet.
    fn start(fresh: BandFill) -> Self {
        Self {
            steps: vec![(0, 0.0, fresh)],
        }
    }

    /// The probe made to at least `len` samples, or fewer once `enough` is below that.
    fn made(fresh: BandFill, len: usize, enough: &AtomicUsize) -> Self {
        let mut probe = Self::start(fresh);
        let len = len.min(PROBE_AHEAD);
        while let Some(&(at, energy, ref noise)) = probe.steps.last() {
            if at >= len.min(enough.load(Ordering::Relaxed)) {
                break;
            }
            let (mut noise, mut energy) = (noise.clone(), energy);
            noise.run(PROBE_STEP, |v| energy += v * v);
            probe.steps.push((at + PROBE_STEP, energy, noise));
        }
        probe
    }

    /// The energy over the first `n` samples.
    fn energy_at(&self, n: usize) -> f64 {
        let i = self.steps.partition_point(|&(at, ..)| at <= n) - 1;
        let (at, mut energy, ref noise) = self.steps[i];
        noise.clone().run(n - at, |v| energy += v * v);
        energy
    }
}

/// The noise floor of a live signal, whose whole RMS is not known: each piece gets the floor at
/// `level_db` re the RMS of everything up to and including it. The noise itself is the one
/// [`fill_empty_band`] adds, sample after sample.
#[derive(Clone)]
pub(crate) struct LiveBandFill {
    fill: BandFill,
    energy: Energy,
    /// Gain per unit of the signal's RMS: the level over the filtered noise's RMS.
    scale: f64,
}

impl LiveBandFill {
    /// Plans the floor for audio at `rate` Hz whose band above `cutoff_hz` is empty; `None`
    /// when the cutoff is at or above Nyquist.
    pub fn new(rate: u32, cutoff_hz: f64, level_db: f64) -> Option<Self> {
        // The filtered noise's RMS, over a second of it, stands in for its RMS over the signal.
        let probe = Energy {
            n: rate.max(1) as usize,
            sum_squares: 1.0,
        };
        let fill = BandFill::new(rate, cutoff_hz, level_db, probe)?;
        // `BandFill::new` scaled the noise to `level` re an RMS of sqrt(1 / n).
        let scale = fill.gain / (1.0 / probe.n as f64).sqrt();
        Some(Self {
            fill,
            energy: Energy::default(),
            scale,
        })
    }

    /// Adds the floor to the next samples.
    pub fn apply(&mut self, x: &mut [f32]) {
        self.energy.add(x);
        self.fill.gain = if self.energy.n == 0 {
            0.0
        } else {
            self.energy.rms() * self.scale
        };
        self.fill.apply(x);
    }
}

/// A source with the noise floor in the band above its recording's Nyquist frequency, when
/// `inner` (e.g. [`crate::resample::Resampled`]) runs at a higher rate than its recording: what
/// resampling and then [`fill_empty_band`] give, pass after pass. Planning it reads `inner`
/// once, for its energy.
pub struct BandFilled<S> {
    inner: S,
    fill: Option<BandFill>,
    info: Option<SignalInfo>,
}

impl<S: Source> BandFilled<S> {
    /// Plans the floor at `level_db` re the signal's RMS over one pass of `inner`.
    ///
    /// The noise's own RMS over the signal depends on nothing but the signal's length: it is
    /// made on another thread of the pool in scope beside the measuring pass, from the length
    /// the signal announces at its start, and finished here once the pass has counted it.
    pub fn new(mut inner: S, level_db: f64) -> Result<Self> {
        let probe = OnceLock::new();
        // The samples the probe need not go past: the signal's length once it is known.
        let enough = AtomicUsize::new(usize::MAX);
        let mut m = Measure::default();
        rayon::in_place_scope(|scope| {
            let passed = inner.pass(&mut Measuring {
                measure: &mut m,
                scope,
                probe: &probe,
                enough: &enough,
            });
            enough.store(m.energy.n, Ordering::Relaxed);
            passed
        })?;
        let fill = m.info.and_then(|info| {
            (info.source_rate < info.sample_rate).then_some(())?;
            BandFill::probed(
                info.sample_rate,
                info.source_rate as f64 / 2.0,
                level_db,
                m.energy,
                probe.into_inner(),
            )
        });
        Ok(Self {
            inner,
            fill,
            info: m.info,
        })
    }

    /// Whether a floor is added.
    pub fn fills(&self) -> bool {
        self.fill.is_some()
    }

    /// What the planning pass learnt of the signal.
    pub fn info(&self) -> Option<SignalInfo> {
        self.info
    }

    /// The source inside.
    pub fn inner(&self) -> &S {
        &self.inner
    }
}

#[derive(Default)]
struct Measure {
    info: Option<SignalInfo>,
    energy: Energy,
}

/// The planning pass's sink: measures the signal and, at its start, sets the noise's probe off.
struct Measuring<'a, 'scope> {
    measure: &'a mut Measure,
    scope: &'a rayon::Scope<'scope>,
    probe: &'scope OnceLock<Probe>,
    enough: &'scope AtomicUsize,
}

impl Sink for Measuring<'_, '_> {
    fn begin(&mut self, info: SignalInfo) -> Result<()> {
        self.measure.info = Some(info);
        let cutoff = info.source_rate as f64 / 2.0;
        if info.source_rate < info.sample_rate && self.probe.get().is_none() {
            let fresh = BandFill::fresh(info.sample_rate, cutoff);
            let (probe, enough) = (self.probe, self.enough);
            self.scope.spawn(move |_| {
                let _ = probe.set(Probe::made(fresh, info.frames_hint, enough));
            });
        }
        Ok(())
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        self.measure.energy.add(samples);
        Ok(())
    }
}

/// Samples [`FillSink`] fills and passes on at a time.
const FILL_PIECE: usize = 1 << 16;

struct FillSink<'a> {
    fill: Option<BandFill>,
    buf: Vec<f32>,
    out: &'a mut dyn Sink,
}

impl Sink for FillSink<'_> {
    fn begin(&mut self, info: SignalInfo) -> Result<()> {
        self.out.begin(info)
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        let Some(fill) = &mut self.fill else {
            return self.out.push(samples);
        };
        // In pieces: a kept signal comes as one slice, and a copy of it all would be megabytes
        // of fresh pages (on this project's machine the kernel zeroes a fresh page at about
        // 3 ms per MiB), written once and read once.
        for piece in samples.chunks(FILL_PIECE) {
            self.buf.clear();
            self.buf.extend_from_slice(piece);
            fill.apply(&mut self.buf);
            self.out.push(&self.buf)?;
        }
        Ok(())
    }
}

impl<S: Source> Source for BandFilled<S> {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        self.inner.pass(&mut FillSink {
            fill: self.fill.clone(),
            buf: Vec::new(),
            out: sink,
        })
    }

    fn release(&mut self) {
        self.inner.release();
    }

    fn memory(&self) -> usize {
        self.inner.memory()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_floor_added_in_pieces_is_the_floor_added_at_once() {
        let rate = 44_100;
        let x: Vec<f32> = (0..30_000)
            .map(|i| ((i as f32) * 0.013).sin() * 0.2)
            .collect();
        let mut whole = x.clone();
        fill_empty_band(&mut whole, rate, 8000.0, -33.0);
        let mut energy = Energy::default();
        for p in x.chunks(777) {
            energy.add(p);
        }
        let mut fill = BandFill::new(rate, 8000.0, -33.0, energy).unwrap();
        let mut pieces = x.clone();
        for p in pieces.chunks_mut(1001) {
            fill.apply(p);
        }
        assert_eq!(pieces, whole);
        assert_ne!(pieces, x);
    }

    #[test]
    fn a_probe_reads_the_energy_one_sum_gives_for_any_length() {
        let fresh = BandFill::fresh(44_100, 8000.0);
        let direct = |n: usize| {
            let mut e = 0.0;
            fresh.clone().run(n, |v| e += v * v);
            e
        };
        let unbounded = AtomicUsize::new(usize::MAX);
        let short = Probe::made(fresh.clone(), 3 * PROBE_STEP + 5, &unbounded);
        assert_eq!(short.steps.last().map(|s| s.0), Some(4 * PROBE_STEP));
        let stopped = Probe::made(
            fresh.clone(),
            50 * PROBE_STEP,
            &AtomicUsize::new(PROBE_STEP),
        );
        assert_eq!(
            stopped.steps.len(),
            2,
            "a probe stops once the length is known"
        );
        for n in [
            0,
            1,
            PROBE_STEP - 1,
            PROBE_STEP,
            2 * PROBE_STEP + 77,
            9 * PROBE_STEP + 3,
        ] {
            // Bit for bit: the same sum in the same order.
            assert_eq!(short.energy_at(n), direct(n), "{n}");
            assert_eq!(stopped.energy_at(n), direct(n), "{n}");
            assert_eq!(Probe::start(fresh.clone()).energy_at(n), direct(n), "{n}");
        }
    }

    /// A 16 kHz recording already at 44.1 kHz, announcing `hint` samples at its start.
    struct Upsampled {
        samples: Vec<f32>,
        hint: usize,
    }

    impl Source for Upsampled {
        fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
            sink.begin(SignalInfo {
                sample_rate: 44_100,
                source_rate: 16_000,
                source_channels: 1,
                frames_hint: self.hint,
            })?;
            for piece in self.samples.chunks(10_007) {
                sink.push(piece)?;
            }
            Ok(())
        }
    }

    #[test]
    fn the_floor_planned_beside_its_pass_is_the_floor_of_the_whole_signal() {
        let n = 5 * PROBE_STEP + 1234;
        let x: Vec<f32> = (0..n).map(|i| ((i as f32) * 0.011).sin() * 0.25).collect();
        let mut whole = x.clone();
        fill_empty_band(&mut whole, 44_100, 8000.0, DEFAULT_LEVEL_DB);
        // Hints short of, at and past the length; pools of one and of three threads.
        for hint in [0, n / 3, n, 4 * n] {
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let got = pool.install(|| {
                    let source = Upsampled {
                        samples: x.clone(),
                        hint,
                    };
                    let mut filled = BandFilled::new(source, DEFAULT_LEVEL_DB).unwrap();
                    let mut out = crate::source::Collect::new();
                    filled.pass(&mut out).unwrap();
                    out.finish().expect("a signal").samples
                });
                assert_eq!(got, whole, "hint {hint}, {threads} threads");
            }
        }
    }

    #[test]
    fn the_floor_sits_above_the_cutoff_at_the_asked_level() {
        let rate = 44_100;
        let n = rate as usize * 2;
        // A 300 Hz tone stands in for band-limited speech.
        let tone: Vec<f32> = (0..n)
            .map(|i| {
                (0.3 * (2.0 * std::f64::consts::PI * 300.0 * i as f64 / rate as f64).sin()) as f32
            })
            .collect();
        let mut x = tone.clone();
        fill_empty_band(&mut x, rate, 8000.0, -33.0);
        let added: Vec<f64> = x.iter().zip(&tone).map(|(a, b)| (*a - *b) as f64).collect();
        let rms = |v: &[f64]| (v.iter().map(|s| s * s).sum::<f64>() / v.len() as f64).sqrt();
        let tone_rms = rms(&tone.iter().map(|&v| v as f64).collect::<Vec<_>>());
        let level = 20.0 * (rms(&added) / tone_rms).log10();
        assert!((level + 33.0).abs() < 0.1, "{level} dB");
        // Little of it below the cutoff: a 1st difference (a crude high-pass) keeps most energy.
        let low: Vec<f64> = added
            .windows(64)
            .step_by(64)
            .map(|w| w.iter().sum::<f64>() / 64.0)
            .collect();
        assert!(
            rms(&low) < 0.05 * rms(&added),
            "{} vs {}",
            rms(&low),
            rms(&added)
        );
        let mut silent = vec![0.0f32; 1000];
        fill_empty_band(&mut silent, rate, 8000.0, -33.0);
        assert!(silent.iter().all(|&v| v == 0.0));
    }
}
