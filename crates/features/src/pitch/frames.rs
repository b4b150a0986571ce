//! Per-frame analysis: windowed autocorrelation and its voiced candidates.
//!
//! [`FrameAnalyser`] holds everything planned once per rate and configuration (the FFTs, the Hann
//! window and its autocorrelation) and the scratch buffers, so analysing a frame allocates
//! nothing; the signal's length is set per signal. [`Candidates`] stores every frame's candidate
//! list back to back, in blocks, and its local peak: the signal's global peak, which scales the
//! local peaks for the path finder, need not be known before the frames are analysed.

use super::autocorr::Autocorrelation;
use super::brent::{self, Search};
use super::sinc;
use super::PitchConfig;
use crate::error::{FeatureError, Result};
use crate::sums::lanes_sum;

/// How far (in samples) the sinc kernel reaches when a candidate's lag is first estimated.
const FIRST_ESTIMATE_DEPTH: usize = 30;
/// How far the sinc kernel reaches when a candidate is refined (Praat's "sinc70").
const REFINE_DEPTH: usize = 70;
/// The absolute part of the refined lag's precision, as Praat passes it to Brent's method
/// (see [`Search`]).
const REFINE_TOLERANCE: f64 = 1e-10;

/// One pitch hypothesis of a frame: frequency 0 is the unvoiced hypothesis.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Candidate {
    /// Frequency in Hz (0 for unvoiced).
    pub frequency: f64,
    /// Normalised autocorrelation at the candidate's lag, in [0, 1].
    pub strength: f64,
}

/// The candidates of every frame, stored back to back (slot 0 of each frame is the unvoiced
/// one): an hour holds about 650 000 frames, and a fixed 15 slots each would be 155 MB where the
/// candidates found take a third of that. They are kept in blocks of [`BLOCK`] slots, a frame
/// never split across two, so the store grows without a doubling vector's slack and copies.
pub(super) struct Candidates {
    capacity: usize,
    blocks: Vec<Vec<Candidate>>,
    /// Frame `i`'s candidates start at slot `starts[i]` (block `starts[i] / BLOCK`).
    starts: Vec<usize>,
    counts: Vec<u16>,
    local_peaks: Vec<f64>,
    /// The frame being analysed, `capacity` slots.
    scratch: Vec<Candidate>,
    /// Slots the first block is made for (the frames expected times their capacity).
    first_block: usize,
}

/// Slots in a block of [`Candidates`] (1 MiB).
const BLOCK: usize = 1 << 16;

/// Mutable view of one frame's candidates, filled by [`FrameAnalyser::analyse`].
pub(super) struct FrameSlot<'a> {
    list: &'a mut [Candidate],
    count: &'a mut usize,
    local_peak: &'a mut f64,
}

impl Candidates {
    /// Room for `n_frames` frames of at most `capacity` candidates.
    pub fn new(n_frames: usize, capacity: usize) -> Self {
        Self {
            capacity: capacity.min(BLOCK),
            blocks: Vec::new(),
            starts: Vec::with_capacity(n_frames),
            counts: Vec::with_capacity(n_frames),
            local_peaks: Vec::with_capacity(n_frames),
            scratch: vec![Candidate::default(); capacity.min(BLOCK)],
            first_block: n_frames.saturating_mul(capacity),
        }
    }

    /// Empties the store for `n_frames` new frames, keeping the memory of its first block.
    pub fn clear(&mut self, n_frames: usize) {
        self.blocks.truncate(1);
        if let Some(first) = self.blocks.first_mut() {
            first.clear();
        }
        self.starts.clear();
        self.starts.reserve(n_frames);
        self.counts.clear();
        self.counts.reserve(n_frames);
        self.local_peaks.clear();
        self.local_peaks.reserve(n_frames);
        self.first_block = n_frames.saturating_mul(self.capacity);
    }

    /// Frames stored.
    pub fn len(&self) -> usize {
        self.local_peaks.len()
    }

    /// Frame `i`'s candidates.
    pub fn frame(&self, i: usize) -> &[Candidate] {
        let (start, count) = (self.starts[i], usize::from(self.counts[i]));
        let at = start % BLOCK;
        &self.blocks[start / BLOCK][at..at + count]
    }

    /// Slot index of frame `i`'s first candidate, below [`Candidates::total`]: per-candidate
    /// arrays are indexed by it.
    pub fn offset(&self, i: usize) -> usize {
        self.starts[i]
    }

    /// One past the last slot index in use.
    pub fn total(&self) -> usize {
        self.blocks
            .last()
            .map_or(0, |b| (self.blocks.len() - 1) * BLOCK + b.len())
    }

    /// Frame `i`'s local peak (the largest absolute windowed value near its centre).
    pub fn local_peak(&self, i: usize) -> f64 {
        self.local_peaks[i]
    }

    /// The most candidates a frame has.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Appends a frame filled by `fill`.
    pub fn push_frame(&mut self, fill: impl FnOnce(FrameSlot<'_>) -> Result<()>) -> Result<()> {
        let (mut count, mut local_peak) = (1, 0.0);
        fill(FrameSlot {
            list: &mut self.scratch,
            count: &mut count,
            local_peak: &mut local_peak,
        })?;
        if self.blocks.last().is_none_or(|b| b.len() + count > BLOCK) {
            // The first block is no larger than the frames expected need (a stream's window
            // holds a few hundred); it grows, never past a block, if more come.
            let room = if self.blocks.is_empty() {
                self.first_block.clamp(count, BLOCK)
            } else {
                BLOCK
            };
            self.blocks.push(Vec::with_capacity(room));
        }
        let block = self.blocks.len() - 1;
        let last = &mut self.blocks[block];
        self.starts.push(block * BLOCK + last.len());
        self.counts
            .push(u16::try_from(count).expect("at most BLOCK candidates"));
        last.extend_from_slice(&self.scratch[..count]);
        self.local_peaks.push(local_peak);
        Ok(())
    }

    /// Appends a frame with the candidates `list` (the unvoiced one first) and `local_peak`.
    pub fn push_copy(&mut self, list: &[Candidate], local_peak: f64) {
        let n = list.len().min(self.capacity);
        let copied = self.push_frame(|slot| {
            slot.list[..n].copy_from_slice(&list[..n]);
            *slot.count = n;
            *slot.local_peak = local_peak;
            Ok(())
        });
        debug_assert!(copied.is_ok(), "copying cannot fail");
    }
}

impl<'a> FrameSlot<'a> {
    /// A slot writing into `list` (room for the candidates), `count` and `local_peak`.
    pub fn new(list: &'a mut [Candidate], count: &'a mut usize, local_peak: &'a mut f64) -> Self {
        Self {
            list,
            count,
            local_peak,
        }
    }
}

/// A frame's local peak relative to the signal's global peak, at most 1 (0 for a silent
/// signal): the "intensity" the unvoiced candidate's strength is made of.
pub(super) fn relative_peak(local_peak: f64, global_peak: f64) -> f64 {
    if global_peak > 0.0 && local_peak < global_peak {
        local_peak / global_peak
    } else if global_peak > 0.0 {
        1.0
    } else {
        0.0
    }
}

/// Cloned for each thread that analyses frames: the FFT plans are shared, the scratch memory is
/// its own.
#[derive(Clone)]
pub(super) struct FrameAnalyser {
    /// Samples in the whole signal (a frame may be analysed from a segment of it).
    n: usize,
    sample_rate: f64,
    dx: f64,
    floor: f64,
    octave_cost: f64,
    voicing_threshold: f64,
    /// Window length in samples (even).
    window_len: usize,
    /// Samples per floor period: the local mean spans one period each side of the centre.
    period_len: usize,
    /// Half-width of the span searched for the local peak.
    peak_half_width: usize,
    /// Lags searched for maxima: `2..max_lag`.
    max_lag: usize,
    /// Largest lag at which the autocorrelation is kept.
    r_max_lag: usize,
    window: Vec<f64>,
    /// Reciprocal of the window's autocorrelation (normalised to 1 at lag 0), lags
    /// `0..=r_max_lag`.
    inv_window_r: Vec<f64>,
    autocorrelation: Autocorrelation,
    /// The frame, then its autocorrelation ([`Autocorrelation::compute`]).
    buffer: Vec<f64>,
    /// Normalised autocorrelation at lags `−r_max_lag..=r_max_lag` (index `lag + r_max_lag`).
    r: Vec<f64>,
    /// The refinement's searches, a candidate each.
    searches: Vec<Search>,
}

impl FrameAnalyser {
    /// Plans the analysis at `sample_rate` with `config`; [`set_signal`](Self::set_signal) then
    /// says which signal the frames come from.
    pub fn new(sample_rate: f64, config: &PitchConfig) -> Result<Self> {
        let dx = 1.0 / sample_rate;
        let periods_per_window = 3.0;
        let raw_len = (periods_per_window / config.floor / dx).floor() as usize;
        let half = (raw_len / 2).saturating_sub(1);
        if half < 2 {
            return Err(FeatureError::UnsupportedRate {
                rate: sample_rate,
                reason: format!(
                    "pitch: three periods of the {} Hz floor span fewer than 6 samples",
                    config.floor
                ),
            });
        }
        let window_len = 2 * half;
        let period_len = (1.0 / dx / config.floor).floor() as usize;
        let peak_half_width = period_len / 2 + 1;
        let max_lag =
            ((window_len as f64 / periods_per_window).floor() as usize + 2).min(window_len);
        let r_max_lag = window_len / 2;
        // The maxima search reads one lag beyond the last one tried.
        let max_lag = max_lag.min(r_max_lag);
        let fft_len = autocorrelation_fft_len(window_len);

        // Hann window without zero end points: the n-th of N + 2 points of a zero-ended one.
        let window: Vec<f64> = (1..=window_len)
            .map(|i| {
                0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (window_len + 1) as f64).cos()
            })
            .collect();

        let autocorrelation = Autocorrelation::new(fft_len);
        let mut analyser = Self {
            n: 0,
            sample_rate,
            dx,
            floor: config.floor,
            octave_cost: config.octave_cost,
            voicing_threshold: config.voicing_threshold,
            window_len,
            period_len,
            peak_half_width,
            max_lag,
            r_max_lag,
            inv_window_r: vec![0.0; r_max_lag + 1],
            buffer: autocorrelation.make_buffer(),
            autocorrelation,
            r: vec![0.0; 2 * r_max_lag + 1],
            searches: Vec::with_capacity(config.max_candidates),
            window,
        };
        analyser.buffer[..window_len].copy_from_slice(&analyser.window);
        analyser.autocorrelate_buffer()?;
        let r0 = analyser.buffer[0];
        for lag in 0..=r_max_lag {
            analyser.inv_window_r[lag] = r0 / analyser.buffer[lag];
        }
        Ok(analyser)
    }

    /// The sample rate planned for.
    pub fn sample_rate(&self) -> f64 {
        self.sample_rate
    }

    /// Frames to come are from a signal of `n` samples.
    pub fn set_signal(&mut self, n: usize) {
        self.n = n;
    }

    /// Replaces the first `window_len` samples of the buffer (the rest is zeroed here) by their
    /// autocorrelation at lags `0..=r_max_lag` (unnormalised).
    fn autocorrelate_buffer(&mut self) -> Result<()> {
        self.buffer[self.window_len..].fill(0.0);
        self.autocorrelation
            .compute(&mut self.buffer, self.r_max_lag)
    }

    /// The samples the frame centred at time `t` reads, as absolute indices.
    pub fn support(&self, t: f64) -> std::ops::Range<usize> {
        let left = ((t - 0.5 * self.dx) / self.dx).floor() as isize;
        let right = left + 1;
        let period = self.period_len as isize;
        let start = (right - period).min(right - (self.window_len / 2) as isize);
        let end = (left + period + 1).max(start + self.window_len as isize);
        let n = self.n as isize;
        start.clamp(0, n) as usize..end.clamp(0, n) as usize
    }

    /// Analyses the frame centred at time `t` (seconds, first sample at `dx / 2`) into `slot`,
    /// from `segment`, which holds the signal's samples from `base` on and covers the frame's
    /// [`support`](Self::support).
    pub fn analyse(
        &mut self,
        segment: &[f32],
        base: usize,
        t: f64,
        slot: FrameSlot<'_>,
    ) -> Result<()> {
        let left = ((t - 0.5 * self.dx) / self.dx).floor() as isize;
        let right = left + 1;
        let n = self.n;
        let within = |start: isize, end: isize| within(segment, base, n, start, end);

        // Local mean over one floor period each side of the centre (samples outside the signal
        // count as zeros).
        let period = self.period_len as isize;
        let mean = lanes_sum(within(right - period, left + period + 1)) / (2 * period) as f64;

        let start = right - (self.window_len / 2) as isize;
        let end = start + self.window_len as isize;
        let inside = within(start, end);
        // Where the window sticks out of the signal, the missing samples are zeros.
        let skip = ((-start).max(0) as usize).min(self.window_len);
        let frame = &mut self.buffer[..self.window_len];
        frame[..skip]
            .iter_mut()
            .zip(&self.window)
            .for_each(|(b, w)| *b = -mean * w);
        for ((b, &s), &w) in frame[skip..]
            .iter_mut()
            .zip(inside)
            .zip(&self.window[skip..])
        {
            *b = (f64::from(s) - mean) * w;
        }
        let tail = skip + inside.len();
        for (b, &w) in frame[tail..].iter_mut().zip(&self.window[tail..]) {
            *b = -mean * w;
        }
        let centre = self.window_len / 2;
        // The local peak is sought over a span symmetric about the window's centre.
        let lo = centre.saturating_sub(self.peak_half_width);
        let hi = (centre + self.peak_half_width - 1).min(self.window_len - 1);
        let local_peak = self.buffer[lo..=hi]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));

        slot.list[0] = Candidate::default();
        *slot.count = 1;
        *slot.local_peak = local_peak;
        if local_peak == 0.0 {
            return Ok(());
        }

        self.autocorrelate_buffer()?;
        let ac0 = self.buffer[0];
        if ac0.is_nan() || ac0 <= 0.0 {
            return Ok(());
        }
        let m = self.r_max_lag;
        let inv_ac0 = 1.0 / ac0;
        // Lags 0..=m, then their mirror images: two loops over slices, which vectorise, where
        // one loop writing both ends went a value at a time.
        let (negative, positive) = self.r.split_at_mut(m);
        for ((v, &b), &inv_w) in positive
            .iter_mut()
            .zip(&self.buffer[..=m])
            .zip(&self.inv_window_r)
        {
            *v = b * inv_ac0 * inv_w;
        }
        for (mirror, &v) in negative.iter_mut().rev().zip(&positive[1..]) {
            *mirror = v;
        }

        let capacity = slot.list.len();
        let threshold = 0.5 * self.voicing_threshold;
        for lag in 2..self.max_lag {
            let (prev, here, next) = (self.r[m + lag - 1], self.r[m + lag], self.r[m + lag + 1]);
            if !(here > threshold && here > prev && here >= next) {
                continue;
            }
            let slope = 0.5 * (next - prev);
            let curvature = 2.0 * here - prev - next;
            let best_lag = lag as f64 + slope / curvature;
            let frequency = self.sample_rate / best_lag;
            let mut strength =
                sinc::interpolate(&self.r, best_lag + m as f64, FIRST_ESTIMATE_DEPTH);
            if strength > 1.0 {
                strength = 1.0 / strength;
            }
            let place = if *slot.count < capacity {
                *slot.count += 1;
                Some(*slot.count - 1)
            } else {
                // Replace the weakest voiced candidate if this one ranks higher.
                let rank = |c: &Candidate| {
                    c.strength - self.octave_cost * (self.floor / c.frequency).log2()
                };
                let mut weakest = (2.0, None);
                for (k, c) in slot.list.iter().enumerate().take(*slot.count).skip(1) {
                    let score = rank(c);
                    if score < weakest.0 {
                        weakest = (score, Some(k));
                    }
                }
                let mine = rank(&Candidate {
                    frequency,
                    strength,
                });
                if mine <= weakest.0 {
                    None
                } else {
                    weakest.1
                }
            };
            if let Some(k) = place {
                slot.list[k] = Candidate {
                    frequency,
                    strength,
                };
            }
        }

        // Refine every voiced candidate on the sinc-interpolated autocorrelation: a Brent search
        // for each, two at a time, their points interpolated together.
        let count = *slot.count;
        let (sample_rate, m_lag) = (self.sample_rate, m as f64);
        self.searches.clear();
        self.searches.extend(slot.list[1..count].iter().map(|c| {
            let lag = sample_rate / c.frequency;
            // Brent's bracket: one sample either side of the nearest whole lag, searched in
            // Praat's coordinates (1-based positions in the autocorrelation, position 1 at
            // index 0 of `r`), which set the search's precision.
            let start = lag.round() + m_lag + 1.0;
            Search::new(start - 1.0, start + 1.0, REFINE_TOLERANCE)
        }));
        let r = &self.r;
        brent::run_in_pairs(
            &mut self.searches,
            |p| sinc::interpolate(r, p - 1.0, REFINE_DEPTH),
            |p| sinc::interpolate_two(r, p.map(|p| p - 1.0), REFINE_DEPTH),
        );
        for (c, search) in slot.list[1..count].iter_mut().zip(&self.searches) {
            let (p, y) = search.best();
            c.frequency = sample_rate / (p - 1.0 - m_lag);
            c.strength = if y > 1.0 { 1.0 / y } else { y };
        }
        Ok(())
    }
}

/// Odd parts `m` of the FFT lengths `m · 2^k` the autocorrelation may use: sizes rustfft runs at
/// about the speed of a power of two per `n log n` (measured on this project's machine, f64 real
/// forward and inverse: 2688 = 21 · 2^7 in 11.4 µs, 2880 = 45 · 2^6 in 12.4 µs, 3072 = 3 · 2^10 in
/// 13.9 µs, 4096 in 16.1 µs; sizes with larger primes or several sevens, such as 2744 = 7^3 · 2^3,
/// are slower per `n log n`).
const FAST_ODD_PARTS: [usize; 7] = [1, 3, 5, 7, 9, 21, 45];

/// The FFT length for the autocorrelation of a `window_len`-sample frame: the smallest
/// `m · 2^k` (`m` in [`FAST_ODD_PARTS`], `k ≥ 2` for [`Autocorrelation`]) of at least
/// 1.5 `window_len`.
///
/// Zero-padded to `N` samples, the circular autocorrelation at lag `l` adds the linear one at lag
/// `N − l`, which is zero while `N ≥ window_len + l`; lags up to `window_len / 2` are kept, so any
/// `N ≥ 1.5 window_len` gives the same values up to rounding. Praat takes the next power of two,
/// 4096 for the 1762-sample window at 44.1 kHz; 2688 does the same work in 70 % of the time.
fn autocorrelation_fft_len(window_len: usize) -> usize {
    let needed = window_len + window_len.div_ceil(2);
    FAST_ODD_PARTS
        .iter()
        .map(|&m| {
            let mut n = 4 * m;
            while n < needed {
                n *= 2;
            }
            n
        })
        .min()
        .unwrap_or(needed)
}

/// The part of samples `start..end` (absolute, may run past either end) that lies inside a
/// signal of `n` samples, read from `segment`, which holds the samples from `base` on.
fn within(segment: &[f32], base: usize, n: usize, start: isize, end: isize) -> &[f32] {
    let n = n as isize;
    let (a, b) = (start.clamp(0, n) as usize, end.clamp(0, n) as usize);
    &segment[a - base..b.max(a) - base]
}

/// Largest absolute deviation of `x` from its mean.
pub(super) fn global_peak(x: &[f32]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / x.len() as f64;
    x.iter()
        .fold(0.0f64, |m, &v| m.max((f64::from(v) - mean).abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_lengths_are_fast_sizes_long_enough_for_the_kept_lags() {
        // 1762 samples: three periods of 75 Hz at 44.1 kHz; 640 at 16 kHz; 1918 at 48 kHz.
        assert_eq!(autocorrelation_fft_len(1762), 2688);
        assert_eq!(autocorrelation_fft_len(640), 1024);
        assert_eq!(autocorrelation_fft_len(1918), 2880);
        for w in (6..5000).step_by(2) {
            let n = autocorrelation_fft_len(w);
            assert!(
                n >= w + w / 2 && n <= 2 * (w + w / 2) && n.is_multiple_of(4),
                "{w}: {n}"
            );
        }
    }

    #[test]
    fn the_fft_autocorrelation_equals_the_direct_sum() {
        let config = PitchConfig::default();
        let mut analyser = FrameAnalyser::new(44_100.0, &config).expect("plans");
        let w = analyser.window_len;
        let x: Vec<f64> = (0..w)
            .map(|i| ((0.013 * i as f64).sin() + 0.3 * (0.21 * i as f64).cos()) * 0.5)
            .collect();
        analyser.buffer[..w].copy_from_slice(&x);
        analyser.autocorrelate_buffer().expect("transforms");
        let scale = analyser.buffer.len() as f64; // the inverse transform is unnormalised
        let mut worst: f64 = 0.0;
        for lag in 0..=analyser.r_max_lag {
            let direct: f64 = (0..w - lag).map(|i| x[i] * x[i + lag]).sum();
            worst = worst.max((analyser.buffer[lag] / scale - direct).abs());
        }
        assert!(worst < 1e-9, "worst difference {worst:e}");
    }
}
