//! MFCCs with python_speech_features 0.6 semantics (SPEC.md §3.1): pre-emphasis, rectangular
//! frames zero-padded at the end, numpy `rfft(frame, nfft)` power spectrum (frames longer than
//! `nfft` are truncated), HTK-mel triangular filters on floored FFT bins, natural log, orthonormal
//! DCT-II, sinusoidal lifter, c0 replaced by the log frame energy.

use crate::config::MfccConfig;
use crate::error::{FeatureError, Result};
use ndarray::Array2;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::Arc;

/// `numpy.finfo(float).eps`, the floor python_speech_features puts under zero energies.
const EPS: f64 = f64::EPSILON;

/// Rounds half up as python_speech_features' `round_half_up` does.
fn round_half_up(x: f64) -> usize {
    (x + 0.5).floor().max(0.0) as usize
}

/// HTK mel scale.
fn hz2mel(hz: f64) -> f64 {
    2595.0 * (1.0 + hz / 700.0).log10()
}

fn mel2hz(mel: f64) -> f64 {
    700.0 * (10f64.powf(mel / 2595.0) - 1.0)
}

/// One triangular filter stored sparsely: weights for bins `start..start + weights.len()`.
#[derive(Debug, Clone)]
struct Filter {
    start: usize,
    weights: Vec<f64>,
}

/// A planned MFCC analysis for one configuration and sample rate: FFT, filters, DCT matrix and
/// lifter are computed once; [`MfccPlan::compute`] then runs over any signal.
pub struct MfccPlan {
    frame_len: usize,
    frame_step: usize,
    nfft: usize,
    numcep: usize,
    preemph: f64,
    scale: f64,
    append_energy: bool,
    filters: Vec<Filter>,
    /// `numcep × nfilt` orthonormal DCT-II rows, lifter folded in.
    dct: Vec<f64>,
    fft: Arc<dyn RealToComplex<f64>>,
}

impl MfccPlan {
    /// Plans the analysis of `config` at `sample_rate` Hz.
    pub fn new(config: &MfccConfig, sample_rate: u32) -> Result<Self> {
        let fs = sample_rate as f64;
        let frame_len = round_half_up(config.winlen * fs);
        let frame_step = round_half_up(config.winstep * fs);
        if frame_len == 0 || frame_step == 0 {
            return Err(FeatureError::UnsupportedRate {
                rate: fs,
                reason: format!(
                    "the MFCC window {} s / step {} s is shorter than one sample",
                    config.winlen, config.winstep
                ),
            });
        }
        let step_exact = config.winstep * fs;
        if (frame_step as f64 - step_exact).abs() > 1e-6 * step_exact.max(1.0) {
            return Err(FeatureError::UnsupportedRate {
                rate: fs,
                reason: format!(
                    "an MFCC step of {} s is {step_exact} samples, not a whole number: frames \
                     would drift against the motion; set the configuration's sample_rate (e.g. \
                     16000 or 44100)",
                    config.winstep
                ),
            });
        }
        let highfreq = config.highfreq.unwrap_or(fs / 2.0);
        if highfreq > fs / 2.0 + 1e-9 {
            return Err(FeatureError::UnsupportedRate {
                rate: fs,
                reason: format!("the MFCC highfreq {highfreq} Hz exceeds half the sample rate"),
            });
        }
        let nfft = config.nfft;
        let nfilt = config.nfilt;
        // Filter edges: numpy.linspace over the mel range, then floor((nfft+1)·hz/fs).
        let (lowmel, highmel) = (hz2mel(config.lowfreq), hz2mel(highfreq));
        let div = (nfilt + 1) as f64;
        let step = (highmel - lowmel) / div;
        let bins: Vec<f64> = (0..nfilt + 2)
            .map(|i| {
                let mel = if i == nfilt + 1 {
                    highmel
                } else {
                    lowmel + step * i as f64
                };
                ((nfft as f64 + 1.0) * mel2hz(mel) / fs).floor()
            })
            .collect();
        let nbins = nfft / 2 + 1;
        let mut filters = Vec::with_capacity(nfilt);
        for j in 0..nfilt {
            let (a, b, c) = (bins[j], bins[j + 1], bins[j + 2]);
            let (ai, bi, ci) = (a as usize, b as usize, c as usize);
            if ci > nbins {
                return Err(FeatureError::UnsupportedRate {
                    rate: fs,
                    reason: format!(
                        "MFCC filter {j} reaches FFT bin {ci}, beyond the {nbins} bins of nfft \
                         {nfft}"
                    ),
                });
            }
            let mut weights = vec![0.0; ci.saturating_sub(ai)];
            for i in ai..bi {
                weights[i - ai] = (i as f64 - a) / (b - a);
            }
            for i in bi..ci {
                weights[i - ai] = (c - i as f64) / (c - b);
            }
            filters.push(Filter { start: ai, weights });
        }
        let numcep = config.numcep;
        let n = nfilt as f64;
        let l = config.ceplifter as f64;
        let mut dct = vec![0.0; numcep * nfilt];
        for k in 0..numcep {
            let norm = if k == 0 {
                (1.0 / n).sqrt()
            } else {
                (2.0 / n).sqrt()
            };
            let lift = if config.ceplifter > 0 {
                1.0 + (l / 2.0) * (std::f64::consts::PI * k as f64 / l).sin()
            } else {
                1.0
            };
            for i in 0..nfilt {
                let angle = std::f64::consts::PI * k as f64 * (2 * i + 1) as f64 / (2.0 * n);
                dct[k * nfilt + i] = norm * lift * angle.cos();
            }
        }
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nfft);
        Ok(Self {
            frame_len,
            frame_step,
            nfft,
            numcep,
            preemph: config.preemph,
            scale: config.sample_scale.factor(),
            append_energy: config.append_energy,
            filters,
            dct,
            fft,
        })
    }

    /// Number of frames for `n` samples: `1 + ceil((n − L)/S)`, or 1 when `n ≤ L`.
    pub fn frame_count(&self, n: usize) -> usize {
        if n <= self.frame_len {
            1
        } else {
            1 + (n - self.frame_len).div_ceil(self.frame_step)
        }
    }

    /// MFCCs of `samples` (mono, in [-1, 1]) as a `[frames, numcep]` matrix.
    pub fn compute(&self, samples: &[f32]) -> Array2<f64> {
        let frames = self.frame_count(samples.len());
        self.compute_range(samples, 0, samples.len(), 0..frames)
    }

    /// The samples frame `f` reads, as a range of absolute sample indices (the pre-emphasis
    /// reads the sample before the frame; nothing past `n`).
    pub fn support(&self, f: usize, n: usize) -> std::ops::Range<usize> {
        let start = f * self.frame_step;
        start.saturating_sub(1)..(start + self.frame_len.min(self.nfft)).min(n)
    }

    /// Frames `frames` of a signal of `n` samples of which `segment` holds those from sample
    /// `base` on: the rows [`compute`](Self::compute) gives for them, bit for bit, as long as
    /// `segment` covers every frame's [`support`](Self::support). Long recordings are
    /// analysed this way piece by piece.
    pub fn compute_range(
        &self,
        segment: &[f32],
        base: usize,
        n: usize,
        frames: std::ops::Range<usize>,
    ) -> Array2<f64> {
        crate::parallel::stacked_rows(frames, 1, self.numcep, |piece| {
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
        let samples = segment;
        let mut out = Array2::<f64>::zeros((frames.len(), self.numcep));
        let mut input = self.fft.make_input_vec();
        let mut spectrum = self.fft.make_output_vec();
        let mut scratch = self.fft.make_scratch_vec();
        let nbins = spectrum.len();
        let mut power = vec![0.0f64; nbins];
        let mut logfb = vec![0.0f64; self.filters.len()];
        let used = self.frame_len.min(self.nfft);
        let at = |i: usize| samples[i - base] as f64;
        let x = |i: usize| -> f64 {
            // Pre-emphasised, scaled signal; zero past the end (framesig pads after emphasis).
            if i >= n {
                0.0
            } else if i == 0 {
                at(0) * self.scale
            } else {
                (at(i) - self.preemph * at(i - 1)) * self.scale
            }
        };
        for (f, mut row) in frames.zip(out.rows_mut()) {
            let start = f * self.frame_step;
            for (k, v) in input.iter_mut().enumerate() {
                *v = if k < used { x(start + k) } else { 0.0 };
            }
            self.fft
                .process_with_scratch(&mut input, &mut spectrum, &mut scratch)
                .expect("buffers come from the plan");
            let inv = 1.0 / self.nfft as f64;
            let mut energy = 0.0;
            for (p, c) in power.iter_mut().zip(&spectrum) {
                *p = c.norm_sqr() * inv;
                energy += *p;
            }
            if energy == 0.0 {
                energy = EPS;
            }
            for (lf, filt) in logfb.iter_mut().zip(&self.filters) {
                let e: f64 = filt
                    .weights
                    .iter()
                    .zip(&power[filt.start..])
                    .map(|(w, p)| w * p)
                    .sum();
                *lf = if e == 0.0 { EPS } else { e }.ln();
            }
            let nfilt = logfb.len();
            for (k, c) in row.iter_mut().enumerate() {
                let basis = &self.dct[k * nfilt..(k + 1) * nfilt];
                *c = basis.iter().zip(&logfb).map(|(b, l)| b * l).sum();
            }
            if self.append_energy {
                row[0] = energy.ln();
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Pooling, SampleScale};

    fn cfg() -> MfccConfig {
        MfccConfig {
            winlen: 0.02,
            winstep: 0.01,
            numcep: 26,
            nfilt: 26,
            nfft: 512,
            lowfreq: 0.0,
            highfreq: None,
            preemph: 0.97,
            ceplifter: 22,
            append_energy: true,
            sample_scale: SampleScale::Int16,
            deltas: None,
            pool: Pooling::mean(5),
        }
    }

    #[test]
    fn frame_count_follows_framesig() {
        let p = MfccPlan::new(&cfg(), 16000).unwrap();
        assert_eq!(p.frame_count(0), 1);
        assert_eq!(p.frame_count(320), 1);
        assert_eq!(p.frame_count(321), 2);
        assert_eq!(p.frame_count(1_101_333), 6883);
    }

    #[test]
    fn silence_gives_log_eps_energy_and_zero_cepstra() {
        let p = MfccPlan::new(&cfg(), 16000).unwrap();
        let m = p.compute(&vec![0.0; 1600]);
        for row in m.rows() {
            assert!((row[0] - EPS.ln()).abs() < 1e-12);
            for &c in row.iter().skip(1) {
                assert!(c.abs() < 1e-9, "{c}");
            }
        }
    }
}
