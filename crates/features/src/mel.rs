//! Log mel spectrogram with librosa semantics (SPEC.md §3.2): centred STFT (reflect or zero
//! padding of half a window), periodic Hann window, `|X|^power`, Slaney mel filters with Slaney
//! area normalisation, then `ln(S + offset)`.

use crate::config::{MelConfig, PadMode};
use crate::error::{FeatureError, Result};
use ndarray::Array2;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Slaney's mel scale as librosa's `hz_to_mel(htk=False)`: linear below 1 kHz, log above.
fn hz_to_mel(hz: f64) -> f64 {
    let f_sp = 200.0 / 3.0;
    let min_log_hz = 1000.0;
    let min_log_mel = min_log_hz / f_sp;
    let logstep = 6.4f64.ln() / 27.0;
    if hz >= min_log_hz {
        min_log_mel + (hz / min_log_hz).ln() / logstep
    } else {
        hz / f_sp
    }
}

fn mel_to_hz(mel: f64) -> f64 {
    let f_sp = 200.0 / 3.0;
    let min_log_hz = 1000.0;
    let min_log_mel = min_log_hz / f_sp;
    let logstep = 6.4f64.ln() / 27.0;
    if mel >= min_log_mel {
        min_log_hz * (logstep * (mel - min_log_mel)).exp()
    } else {
        f_sp * mel
    }
}

/// librosa's `filters.mel(sr, n_fft, n_mels, fmin, fmax, htk=False, norm="slaney")` as sparse rows.
fn mel_filters(
    sr: f64,
    n_fft: usize,
    n_mels: usize,
    fmin: f64,
    fmax: f64,
) -> Vec<(usize, Vec<f64>)> {
    let nbins = n_fft / 2 + 1;
    let d = 1.0 / (n_fft as f64 * (1.0 / sr));
    let fftfreqs: Vec<f64> = (0..nbins).map(|i| i as f64 * d).collect();
    let (lo, hi) = (hz_to_mel(fmin), hz_to_mel(fmax));
    let n = n_mels + 2;
    let step = (hi - lo) / (n - 1) as f64;
    let mel_f: Vec<f64> = (0..n)
        .map(|i| mel_to_hz(if i == n - 1 { hi } else { lo + step * i as f64 }))
        .collect();
    (0..n_mels)
        .map(|i| {
            let (fd0, fd1) = (mel_f[i + 1] - mel_f[i], mel_f[i + 2] - mel_f[i + 1]);
            let enorm = 2.0 / (mel_f[i + 2] - mel_f[i]);
            let w: Vec<f64> = fftfreqs
                .iter()
                .map(|&f| {
                    let lower = -(mel_f[i] - f) / fd0;
                    let upper = (mel_f[i + 2] - f) / fd1;
                    lower.min(upper).max(0.0) * enorm
                })
                .collect();
            let start = w.iter().position(|&v| v > 0.0).unwrap_or(0);
            let end = w.iter().rposition(|&v| v > 0.0).map_or(start, |e| e + 1);
            (start, w[start..end].to_vec())
        })
        .collect()
}

/// The samples of a signal of `n` from `base` on.
struct Segment<'a> {
    x: &'a [f32],
    base: usize,
    n: usize,
}

impl Segment<'_> {
    fn at(&self, i: usize) -> f32 {
        self.x[i - self.base]
    }
}

/// A planned log-mel analysis for one configuration and sample rate.
pub struct MelPlan {
    n_fft: usize,
    hop: usize,
    center: bool,
    pad_mode: PadMode,
    power: f64,
    log_offset: f64,
    scale: f64,
    window: Vec<f64>,
    filters: Vec<(usize, Vec<f64>)>,
    fft: Arc<dyn Fft<f64>>,
}

impl MelPlan {
    /// Plans the analysis of `config` at `sample_rate` Hz; lengths in seconds are rounded to
    /// whole samples.
    pub fn new(config: &MelConfig, sample_rate: u32) -> Result<Self> {
        let fs = sample_rate as f64;
        let n_fft = (config.n_fft_s * fs).round() as usize;
        let hop_exact = config.hop_s * fs;
        let hop = hop_exact.round() as usize;
        if n_fft < 2 || hop == 0 {
            return Err(FeatureError::UnsupportedRate {
                rate: fs,
                reason: format!(
                    "the mel window {} s / hop {} s is too short",
                    config.n_fft_s, config.hop_s
                ),
            });
        }
        if (hop as f64 - hop_exact).abs() > 1e-6 * hop_exact {
            return Err(FeatureError::UnsupportedRate {
                rate: fs,
                reason: format!(
                    "a mel hop of {} s is {hop_exact} samples, not a whole number: frames would \
                     drift against the motion; set the configuration's sample_rate (e.g. 16000 \
                     or 48000)",
                    config.hop_s
                ),
            });
        }
        let fmax = config.fmax.unwrap_or(fs / 2.0);
        if fmax > fs / 2.0 + 1e-9 {
            return Err(FeatureError::UnsupportedRate {
                rate: fs,
                reason: format!("the mel fmax {fmax} Hz exceeds half the sample rate"),
            });
        }
        let window = (0..n_fft)
            .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n_fft as f64).cos())
            .collect();
        Ok(Self {
            n_fft,
            hop,
            center: config.center,
            pad_mode: config.pad_mode,
            power: config.power,
            log_offset: config.log_offset,
            scale: config.sample_scale.factor(),
            window,
            filters: mel_filters(fs, n_fft, config.n_mels, config.fmin, fmax),
            fft: FftPlanner::<f64>::new().plan_fft_forward(n_fft),
        })
    }

    /// Number of frames for `n` samples.
    pub fn frame_count(&self, n: usize) -> usize {
        let padded = if self.center {
            n + 2 * (self.n_fft / 2)
        } else {
            n
        };
        if padded < self.n_fft {
            0
        } else {
            1 + (padded - self.n_fft) / self.hop
        }
    }

    /// The samples frame `f` of a signal of `n` samples reads, padding included (a reflected
    /// sample is read where it lies), as absolute indices.
    pub fn support(&self, f: usize, n: usize) -> std::ops::Range<usize> {
        let (start, end) = self.window_span(f);
        let n_i = n as isize;
        if start >= 0 && end <= n_i {
            return start as usize..end as usize;
        }
        let clamp = |i: isize| i.clamp(0, n_i) as usize;
        match self.pad_mode {
            PadMode::Constant => clamp(start)..clamp(end),
            // Shorter than a window: the reflections may fold more than once.
            PadMode::Reflect if n <= self.n_fft => 0..n,
            PadMode::Reflect => {
                // One fold each side: -i before the start, 2(n − 1) − i after the end.
                let mut lo = start.max(0);
                let mut hi = end.min(n_i);
                if start < 0 {
                    hi = hi.max(1 - start);
                }
                if end > n_i {
                    lo = lo.min(2 * n_i - 1 - end);
                }
                clamp(lo)..clamp(hi)
            }
        }
    }

    /// First sample of frame `f`'s window and one past its last, relative to the signal's start.
    fn window_span(&self, f: usize) -> (isize, isize) {
        let offset = if self.center {
            (self.n_fft / 2) as isize
        } else {
            0
        };
        let start = (f * self.hop) as isize - offset;
        (start, start + self.n_fft as isize)
    }

    /// Sample `i` of the (virtually) padded signal, `i` relative to the original start.
    fn padded(&self, seg: &Segment<'_>, i: isize) -> f64 {
        let n = seg.n as isize;
        let idx = if (0..n).contains(&i) {
            i
        } else {
            match self.pad_mode {
                PadMode::Constant => return 0.0,
                PadMode::Reflect if n == 1 => 0,
                PadMode::Reflect => {
                    let period = 2 * (n - 1);
                    let m = i.rem_euclid(period);
                    if m >= n {
                        period - m
                    } else {
                        m
                    }
                }
            }
        };
        seg.at(idx as usize) as f64 * self.scale
    }

    /// Log mel spectrogram of `samples` as a `[frames, n_mels]` matrix.
    ///
    /// Frames are transformed two at a time, one as the real and one as the imaginary part of a
    /// complex FFT, and separated by the FFT's symmetry: that halves the work for every length,
    /// and the paper's window (2048 samples at 44.1 kHz, 743 at 16 kHz — a prime) has no fast
    /// real transform of its own.
    pub fn compute(&self, samples: &[f32]) -> Array2<f64> {
        let n = samples.len();
        let frames = if n == 0 { 0 } else { self.frame_count(n) };
        self.compute_range(samples, 0, n, 0..frames)
    }

    /// Frames `frames` of a signal of `n` samples of which `segment` holds those from sample
    /// `base` on: the rows [`compute`](Self::compute) gives for them, bit for bit, as long as
    /// `segment` covers every frame's [`support`](Self::support). Frames are paired as
    /// `compute` pairs them, so `frames` must start at an even frame and end at an even one or
    /// at the last.
    pub fn compute_range(
        &self,
        segment: &[f32],
        base: usize,
        n: usize,
        frames: std::ops::Range<usize>,
    ) -> Array2<f64> {
        let total = if n == 0 { 0 } else { self.frame_count(n) };
        assert!(
            frames.start.is_multiple_of(2) && (frames.end.is_multiple_of(2) || frames.end == total),
            "mel frames {frames:?} split a pair"
        );
        // Pieces of whole pairs: each frame shares its FFT with the frame it has on one thread.
        crate::parallel::stacked_rows(frames, 2, self.filters.len(), |piece| {
            self.rows(segment, base, n, piece)
        })
    }

    /// [`compute_range`](Self::compute_range) on one thread.
    fn rows(
        &self,
        segment: &[f32],
        base: usize,
        n: usize,
        frames: std::ops::Range<usize>,
    ) -> Array2<f64> {
        let seg = Segment {
            x: segment,
            base,
            n,
        };
        let n_mels = self.filters.len();
        let mut out = Array2::<f64>::zeros((frames.len(), n_mels));
        let n = self.n_fft;
        let nbins = n / 2 + 1;
        let mut buffer = vec![Complex::new(0.0, 0.0); n];
        let mut scratch = vec![Complex::new(0.0, 0.0); self.fft.get_inplace_scratch_len()];
        let mut frame_a = vec![0.0f64; n];
        let mut frame_b = vec![0.0f64; n];
        let mut mag_a = vec![0.0f64; nbins];
        let mut mag_b = vec![0.0f64; nbins];
        let mut f = frames.start;
        while f < frames.end {
            let a_silent = self.windowed(&seg, f, &mut frame_a);
            let has_b = f + 1 < frames.end;
            let b_silent = !has_b || self.windowed(&seg, f + 1, &mut frame_b);
            // A frame of digital silence is left out of the pair, so its spectrum stays exactly
            // zero (the other frame's rounding would otherwise leak into it).
            for (k, z) in buffer.iter_mut().enumerate() {
                let re = if a_silent { 0.0 } else { frame_a[k] };
                let im = if b_silent { 0.0 } else { frame_b[k] };
                *z = Complex::new(re, im);
            }
            self.fft.process_with_scratch(&mut buffer, &mut scratch);
            for k in 0..nbins {
                let (z, w) = (buffer[k], buffer[(n - k) % n]);
                // X_a = (Z_k + conj Z_{N−k}) / 2, X_b = (Z_k − conj Z_{N−k}) / 2i.
                let pa = 0.25 * ((z.re + w.re).powi(2) + (z.im - w.im).powi(2));
                let pb = 0.25 * ((z.re - w.re).powi(2) + (z.im + w.im).powi(2));
                mag_a[k] = self.magnitude(pa);
                mag_b[k] = self.magnitude(pb);
            }
            let row = f - frames.start;
            self.mel_row(&mag_a, out.row_mut(row));
            if has_b {
                self.mel_row(&mag_b, out.row_mut(row + 1));
            }
            f += 2;
        }
        out
    }

    /// Writes frame `f`'s windowed samples into `frame`; true when they are all zero.
    fn windowed(&self, seg: &Segment<'_>, f: usize, frame: &mut [f64]) -> bool {
        let (start, end) = self.window_span(f);
        if start >= 0 && end <= seg.n as isize {
            let s = &seg.x[start as usize - seg.base..end as usize - seg.base];
            for ((v, &x), w) in frame.iter_mut().zip(s).zip(&self.window) {
                *v = x as f64 * self.scale * w;
            }
        } else {
            for (k, (v, w)) in frame.iter_mut().zip(&self.window).enumerate() {
                *v = self.padded(seg, start + k as isize) * w;
            }
        }
        frame.iter().all(|&v| v == 0.0)
    }

    /// `|X|^power` from the power `|X|²`.
    fn magnitude(&self, p: f64) -> f64 {
        if self.power == 2.0 {
            p
        } else {
            p.sqrt().powf(self.power)
        }
    }

    /// The log mel energies of one magnitude spectrum.
    fn mel_row(&self, mag: &[f64], mut row: ndarray::ArrayViewMut1<'_, f64>) {
        for (v, (start, w)) in row.iter_mut().zip(&self.filters) {
            let s: f64 = w.iter().zip(&mag[*start..]).map(|(a, b)| a * b).sum();
            *v = (s + self.log_offset).ln();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slaney_scale_round_trips() {
        for hz in [0.0, 20.0, 500.0, 999.0, 1000.0, 4000.0, 8000.0, 22050.0] {
            assert!((mel_to_hz(hz_to_mel(hz)) - hz).abs() < 1e-9 * (1.0 + hz));
        }
        assert!((hz_to_mel(1000.0) - 15.0).abs() < 1e-12);
    }

    #[test]
    fn reflect_padding_mirrors_without_the_edge() {
        let cfg = MelConfig {
            n_fft_s: 8.0 / 1000.0,
            hop_s: 0.002,
            n_mels: 2,
            fmin: 0.0,
            fmax: None,
            power: 2.0,
            center: true,
            pad_mode: PadMode::Reflect,
            log_offset: 1e-10,
            sample_scale: crate::config::SampleScale::Unit,
            deltas: None,
            pool: crate::config::Pooling::NONE,
        };
        let p = MelPlan::new(&cfg, 1000).unwrap();
        let x = [1.0f32, 2.0, 3.0];
        let seg = Segment {
            x: &x,
            base: 0,
            n: 3,
        };
        let got: Vec<f64> = (-4..7).map(|i| p.padded(&seg, i)).collect();
        // numpy.pad([1,2,3], 4, mode="reflect")[0:11] = [1,2,3,2,1,2,3,2,1,2,3]
        assert_eq!(
            got,
            vec![1.0, 2.0, 3.0, 2.0, 1.0, 2.0, 3.0, 2.0, 1.0, 2.0, 3.0]
        );
    }
}
