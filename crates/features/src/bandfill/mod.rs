//! A stationary noise floor in the empty band of upsampled audio.
//!
//! A model trained on full-band speech (the authors' model: 44.1 kHz) sees an empty band above
//! the original Nyquist frequency when given upsampled 16 kHz speech, and its MFCCs change a lot
//! (digital silence in those filters). Measured on Trinity speech (models/default/MODEL_CARD.md),
//! white noise high-passed above the old Nyquist at about −33 dB re the recording's RMS brings the
//! motion much closer to what the full-band recording gives than plain resampling does.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use crate::error::Result;
use crate::source::{first_non_finite, SignalInfo, Sink, Source, Surveyed};

mod filter;

use filter::Filtered;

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
    /// The noise from the next sample on.
    noise: Filtered,
    /// Samples of noise added so far.
    at: usize,
    /// The noise at every multiple of [`PROBE_STEP`] samples the planning probe passed, from
    /// which pieces of the floor are made on several threads.
    states: Arc<[Filtered]>,
}

impl BandFill {
    /// Plans the floor; `None` when there is nothing to add (silent or empty signal, or a cutoff
    /// at or above Nyquist).
    pub fn new(rate: u32, cutoff_hz: f64, level_db: f64, energy: Energy) -> Option<Self> {
        Self::probed(rate, cutoff_hz, level_db, energy, None)
    }

    /// [`BandFill::new`], going on with `probe` (made beside the pass that measured `energy`,
    /// for the same rate and cutoff) where it got to.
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
        let fresh = Filtered::new(rate, cutoff_hz);
        // The filtered noise's RMS over the signal's length sets the gain.
        let mut probe = probe.unwrap_or_else(|| Probe::start(fresh.clone()));
        let noise_rms = (probe.energy_to(n) / n as f64).sqrt();
        if noise_rms == 0.0 {
            return None;
        }
        Some(Self {
            gain: rms * 10f64.powf(level_db / 20.0) / noise_rms,
            noise: fresh,
            at: 0,
            states: probe.steps.into_iter().map(|(.., state)| state).collect(),
        })
    }

    /// Adds the floor to the next samples. The pieces that start at a kept state are made side
    /// by side on the threads of the pool in scope, each value the one the noise made in order
    /// gives.
    pub fn apply(&mut self, x: &mut [f32]) {
        let (start, gain) = (self.at, self.gain);
        self.at += x.len();
        let head = (start.next_multiple_of(PROBE_STEP) - start).min(x.len());
        let (head, rest) = x.split_at_mut(head);
        self.noise.add(head, gain);
        let first = (start + head.len()) / PROBE_STEP;
        let pieces = rest.len().div_ceil(PROBE_STEP);
        match self.states.get(first..first + pieces) {
            Some(states) if pieces > 1 && rayon::current_num_threads() > 1 => {
                let ends: Vec<Filtered> = rest
                    .par_chunks_mut(PROBE_STEP)
                    .zip(states)
                    .map(|(piece, state)| {
                        let mut noise = state.clone();
                        noise.add(piece, gain);
                        noise
                    })
                    .collect();
                if let Some(end) = ends.into_iter().last() {
                    self.noise = end;
                }
            }
            _ => self.noise.add(rest, gain),
        }
    }
}

/// The filtered noise's energy (its sum of squares, in order) over its first samples, with the
/// noise's state kept every [`PROBE_STEP`] samples: the energy over any length is read from the
/// nearest step before it and the samples after, as one sum from the start would give it.
struct Probe {
    /// `(samples, energy over them, the noise from there on)`, the first at 0.
    steps: Vec<(usize, f64, Filtered)>,
}

/// Samples between the states a [`Probe`] keeps.
const PROBE_STEP: usize = 1 << 14;

/// The most samples a probe made before the signal's length is known runs ahead (an unlikely
/// length hint does not set it off for long).
const PROBE_AHEAD: usize = 1 << 26;

impl Probe {
    /// A probe of `fresh` over nothing yet.
    fn start(fresh: Filtered) -> Self {
        Self {
            steps: vec![(0, 0.0, fresh)],
        }
    }

    /// The probe made past `len` samples (at most [`PROBE_AHEAD`]), or less far once `enough`
    /// is below that.
    fn made(fresh: Filtered, len: usize, enough: &AtomicUsize) -> Self {
        let mut probe = Self::start(fresh);
        let len = len.min(PROBE_AHEAD);
        while probe.reached() <= len.min(enough.load(Ordering::Relaxed)) {
            probe.step();
        }
        probe
    }

    /// Samples the last kept state is at.
    fn reached(&self) -> usize {
        self.steps.last().map_or(0, |s| s.0)
    }

    /// Keeps the state one step further on.
    fn step(&mut self) {
        if let Some((at, energy, noise)) = self.steps.last() {
            let (mut noise, mut energy) = (noise.clone(), *energy);
            noise.run(PROBE_STEP, |v| energy += v * v);
            self.steps.push((at + PROBE_STEP, energy, noise));
        }
    }

    /// The energy over the first `n` samples, keeping the states up to past them.
    fn energy_to(&mut self, n: usize) -> f64 {
        while self.reached() <= n {
            self.step();
        }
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
/// once, for its energy, and counts the signal ([`Source::surveyed`]): the floor is finite, so
/// the filled signal has the same length and, unless a sum overflows, the same non-finite
/// samples.
pub struct BandFilled<S> {
    inner: S,
    fill: Option<BandFill>,
    info: Option<SignalInfo>,
    /// Samples the planning pass counted, and its first non-finite one.
    counted: (usize, Option<usize>),
    /// The floor was added to the samples `inner` holds ([`Source::held`]), once for every
    /// pass that replays them.
    in_place: bool,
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
        // A signal the planning pass left in memory gets its floor there, once: every pass
        // then replays it as it is, with no copy of it made.
        let mut in_place = false;
        if let (Some(fill), Some((_, samples))) = (&fill, inner.held()) {
            fill.clone().apply(samples);
            in_place = true;
        }
        Ok(Self {
            inner,
            fill,
            info: m.info,
            counted: (m.energy.n, m.non_finite),
            in_place,
        })
    }

    /// Whether the inner source holds the filled samples (or there is no floor to add), so that
    /// a pass is the inner source's own.
    fn passes_through(&mut self) -> bool {
        self.fill.is_none() || (self.in_place && self.inner.held().is_some())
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
    non_finite: Option<usize>,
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
            let fresh = Filtered::new(info.sample_rate, cutoff);
            let (probe, enough) = (self.probe, self.enough);
            self.scope.spawn(move |_| {
                let _ = probe.set(Probe::made(fresh, info.frames_hint, enough));
            });
        }
        Ok(())
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        let m = &mut *self.measure;
        if m.non_finite.is_none() {
            m.non_finite = first_non_finite(samples).map(|i| m.energy.n + i);
        }
        m.energy.add(samples);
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
        if self.passes_through() {
            return self.inner.pass(sink);
        }
        // Filled as the samples come: a long signal, or one the inner source let go of (it is
        // computed afresh, without the floor, and the floor is made again from its start).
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

    fn held(&mut self) -> Option<(SignalInfo, &mut [f32])> {
        if self.passes_through() {
            self.inner.held()
        } else {
            None
        }
    }

    /// What the planning pass counted. An infinity a sum with the floor might make (a sample
    /// within a few percent of the largest f32) is not among its non-finite samples: a reader
    /// relying on it checks the samples it gets.
    fn surveyed(&self) -> Option<Surveyed> {
        let (n, non_finite) = self.counted;
        self.info.map(|info| Surveyed {
            info,
            n,
            non_finite,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parallel::test_pool as pool;
    use crate::source::Kept;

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
    fn the_floor_made_in_parallel_pieces_is_the_floor_made_in_order() {
        let rate = 44_100;
        let x: Vec<f32> = (0..200_000)
            .map(|i| ((i as f32) * 0.003).sin() * 0.4)
            .collect();
        let mut in_order = x.clone();
        pool(1).install(|| fill_empty_band(&mut in_order, rate, 8000.0, -33.0));
        let mut at_once = x.clone();
        pool(3).install(|| fill_empty_band(&mut at_once, rate, 8000.0, -33.0));
        assert_eq!(at_once, in_order);
        // Uneven pieces, some spanning several kept states, on past the probe's states.
        let mut energy = Energy::default();
        energy.add(&x);
        let mut fill = BandFill::new(rate, 8000.0, -33.0, energy).unwrap();
        let mut pieces: Vec<f32> = x.iter().chain(&x[..50_000]).copied().collect();
        pool(3).install(|| {
            let mut rest = &mut pieces[..];
            for len in [5, 40_000, 16_384, 70_001, 3, 100_000, 1] {
                let (piece, after) = rest.split_at_mut(len.min(rest.len()));
                fill.apply(piece);
                rest = after;
            }
            fill.apply(rest);
        });
        assert_eq!(&pieces[..x.len()], &in_order[..]);
        let mut longer: Vec<f32> = x.iter().chain(&x[..50_000]).copied().collect();
        let mut in_order = BandFill::new(rate, 8000.0, -33.0, energy).unwrap();
        pool(1).install(|| in_order.apply(&mut longer));
        assert_eq!(pieces, longer);
    }

    #[test]
    fn a_probe_reads_the_energy_one_sum_gives_for_any_length() {
        let fresh = Filtered::new(44_100, 8000.0);
        let direct = |n: usize| {
            let mut e = 0.0;
            fresh.clone().run(n, |v| e += v * v);
            e
        };
        let unbounded = AtomicUsize::new(usize::MAX);
        let mut short = Probe::made(fresh.clone(), 3 * PROBE_STEP + 5, &unbounded);
        assert_eq!(short.reached(), 4 * PROBE_STEP);
        let known = AtomicUsize::new(PROBE_STEP);
        let mut stopped = Probe::made(fresh.clone(), 50 * PROBE_STEP, &known);
        assert_eq!(
            stopped.reached(),
            2 * PROBE_STEP,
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
            assert_eq!(short.energy_to(n), direct(n), "{n}");
            assert_eq!(stopped.energy_to(n), direct(n), "{n}");
            assert_eq!(Probe::start(fresh.clone()).energy_to(n), direct(n), "{n}");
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
        let (x, whole) = upsampled_tone(n, 0.011, 0.25);
        // Hints short of, at and past the length; pools of one and of three threads.
        for hint in [0, n / 3, n, 4 * n] {
            for threads in [1, 3] {
                let got = pool(threads).install(|| {
                    let source = Upsampled {
                        samples: x.clone(),
                        hint,
                    };
                    one_pass(&mut BandFilled::new(source, DEFAULT_LEVEL_DB).unwrap())
                });
                assert_eq!(got, whole, "hint {hint}, {threads} threads");
            }
        }
    }

    /// `n` samples of a tone at 44.1 kHz (`step` radians a sample, amplitude `amp`), and the
    /// same with the floor above 8 kHz added at once.
    fn upsampled_tone(n: usize, step: f32, amp: f32) -> (Vec<f32>, Vec<f32>) {
        let x: Vec<f32> = (0..n).map(|i| ((i as f32) * step).sin() * amp).collect();
        let mut whole = x.clone();
        fill_empty_band(&mut whole, 44_100, 8000.0, DEFAULT_LEVEL_DB);
        (x, whole)
    }

    /// Every sample of one pass of `source`.
    fn one_pass(source: &mut impl Source) -> Vec<f32> {
        let mut out = crate::source::Collect::new();
        source.pass(&mut out).unwrap();
        out.finish().expect("a signal").samples
    }

    #[test]
    fn a_kept_signal_gets_its_floor_in_place_and_every_pass_after_a_release_too() {
        let n = 3 * PROBE_STEP + 555;
        let (x, whole) = upsampled_tone(n, 0.007, 0.3);
        let upsampled = Upsampled {
            samples: x.clone(),
            hint: n,
        };
        let mut filled = BandFilled::new(Kept::new(upsampled), DEFAULT_LEVEL_DB).unwrap();
        // The planning pass left the signal in memory, and the floor was added there.
        let (info, held) = filled.held().expect("the kept signal, filled");
        assert_eq!((info.sample_rate, info.source_rate), (44_100, 16_000));
        assert_eq!(held, &whole[..]);
        assert_eq!(one_pass(&mut filled), whole);
        assert_eq!(one_pass(&mut filled), whole);
        // A stage keeping what it reads makes no copy of a held signal and replays it as is.
        let mut kept = Kept::new(&mut filled);
        assert_eq!(one_pass(&mut kept), whole);
        assert_eq!(one_pass(&mut kept), whole);
        assert_eq!(
            kept.held().map(|(_, s)| s.as_ptr()),
            Some(held_ptr(&mut filled))
        );
        // Let go of, the signal is read afresh and filled again as it comes.
        filled.release();
        assert!(filled.held().is_none());
        assert_eq!(one_pass(&mut filled), whole);
    }

    fn held_ptr(source: &mut impl Source) -> *const f32 {
        source.held().expect("a held signal").1.as_ptr()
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
