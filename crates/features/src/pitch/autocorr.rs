//! The autocorrelation of a zero-padded frame by FFT, its inverse half as long as the forward.
//!
//! The frame's power spectrum is real and even, so the inverse transform that gives the
//! autocorrelation is a DCT-I of `M + 1` points (`M = N / 2` for an `N`-point FFT). That DCT-I is
//! computed by a real FFT of `M` points (Numerical Recipes' `cosft1`): the spectrum folded about
//! its middle with a sine weight, transformed, and the odd lags rebuilt by a running sum of the
//! imaginary parts. Praat's `NUMfft` inverts the whole `N`-point spectrum; this does the same sum
//! in half the work, the lags agreeing with the full inverse up to rounding (about 1e-15 of lag 0,
//! see the tests).

use std::sync::Arc;

use realfft::num_complex::Complex;

use super::real_fft::RealForward;
use crate::error::Result;

/// Plans and scratch memory for autocorrelations of `N`-point zero-padded frames. Cloned for each
/// thread: the plans and tables are shared, the buffers its own.
#[derive(Clone)]
pub(super) struct Autocorrelation {
    /// `N`, a multiple of 4.
    len: usize,
    forward: RealForward,
    /// The `M = N / 2`-point transform of the folded power spectrum.
    half: RealForward,
    /// `2 sin(π j / M)` and `cos(π j / M)` for `j = 0..=M / 2`.
    weights: Arc<[(f64, f64)]>,
    spectrum: Vec<Complex<f64>>,
    /// `|X_j|²`, `j = 0..=M`.
    power: Vec<f64>,
    folded: Vec<f64>,
    half_spectrum: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl Autocorrelation {
    /// Plans autocorrelations by `len`-point FFTs (`len` a multiple of 4).
    pub fn new(len: usize) -> Self {
        debug_assert!(len.is_multiple_of(4) && len > 0);
        let m = len / 2;
        let mut planner = rustfft::FftPlanner::<f64>::new();
        let forward = RealForward::new(len, &mut planner);
        let half = RealForward::new(m, &mut planner);
        let weights = (0..=m / 2)
            .map(|j| {
                let (s, c) = (std::f64::consts::PI * j as f64 / m as f64).sin_cos();
                (2.0 * s, c)
            })
            .collect();
        let scratch = forward.scratch_len().max(half.scratch_len());
        Self {
            len,
            spectrum: forward.make_output(),
            power: vec![0.0; m + 1],
            folded: vec![0.0; m],
            half_spectrum: half.make_output(),
            scratch: vec![Complex::default(); scratch],
            forward,
            half,
            weights,
        }
    }

    /// A zeroed frame buffer of the planned length.
    pub fn make_buffer(&self) -> Vec<f64> {
        vec![0.0; self.len]
    }

    /// Replaces `buffer` (`N` samples: the frame, then zeros) by its circular autocorrelation
    /// at lags `0..=lags` (`lags < N / 2`), unnormalised: `r[l] = Σ_k |X_k|² e^{2πikl/N}` over
    /// the whole spectrum, as an unnormalised inverse FFT gives it. The rest of `buffer` is left
    /// unspecified.
    pub fn compute(&mut self, buffer: &mut [f64], lags: usize) -> Result<()> {
        let m = self.len / 2;
        debug_assert!(buffer.len() == self.len && lags < m);
        self.forward
            .process(buffer, &mut self.spectrum, &mut self.scratch);
        // The power spectrum y_j, j = 0..=M, folded: z_j = (y_j + y_{M-j}) - 2 sin(πj/M)
        // (y_j - y_{M-j}), whose M-point transform has the even lags in its real parts and the
        // steps between odd lags in its imaginary parts. Lag 1 is summed directly:
        // r_1 = y_0 - y_M + 2 Σ_{j=1}^{M-1} y_j cos(πj/M), the terms j and M - j paired.
        for (p, c) in self.power.iter_mut().zip(&self.spectrum) {
            *p = c.norm_sqr();
        }
        let half = m / 2;
        let (y0, ym, ymid) = (self.power[0], self.power[m], self.power[half]);
        // Pairs (j, M - j) for j = 1..M/2, four at a time: j rising in `low`, M - j falling
        // in `high`, each four read from the end of `high`'s chunk.
        let (low, high) = self.power.split_at(half + 1);
        let (low, high) = (&low[1..half], &high[..half - 1]);
        let (z_low, z_high) = self.folded.split_at_mut(half + 1);
        let (z_low, z_high) = (&mut z_low[1..half], z_high);
        let weights = &self.weights[1..half];
        let mut lanes = [0.0f64; 4];
        let four = low.len() / 4 * 4;
        for (((a, b), (zl, zh)), w) in low[..four]
            .chunks_exact(4)
            .zip(high.rchunks_exact(4))
            .zip(
                z_low[..four]
                    .chunks_exact_mut(4)
                    .zip(z_high.rchunks_exact_mut(4)),
            )
            .zip(weights.chunks_exact(4))
        {
            for i in 0..4 {
                let (x, y) = (a[i], b[3 - i]);
                let (sum, diff) = (x + y, x - y);
                zl[i] = sum - w[i].0 * diff;
                zh[3 - i] = sum + w[i].0 * diff;
                lanes[i] += diff * w[i].1;
            }
        }
        let mut tail = 0.0;
        for i in four..low.len() {
            let (x, y) = (low[i], high[high.len() - 1 - i]);
            let (sum, diff) = (x + y, x - y);
            z_low[i] = sum - weights[i].0 * diff;
            z_high[high.len() - 1 - i] = sum + weights[i].0 * diff;
            tail += diff * weights[i].1;
        }
        let cosine_sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) + tail;
        self.folded[0] = y0 + ym;
        self.folded[half] = 2.0 * ymid;
        let mut odd = (y0 - ym) + 2.0 * cosine_sum;
        self.half
            .process(&mut self.folded, &mut self.half_spectrum, &mut self.scratch);
        // Lags 2k and 2k + 1 from the k-th output; the odd ones by the running sum.
        let (first, rest) = self.half_spectrum.split_at(1);
        buffer[0] = first[0].re;
        buffer[1] = odd;
        for (lag_pair, z) in buffer[2..].chunks_exact_mut(2).zip(rest).take(lags / 2) {
            odd -= z.im;
            lag_pair[0] = z.re;
            lag_pair[1] = odd;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use realfft::RealFftPlanner;

    /// A frame of `w` samples of a decaying chirp with noise, deterministic.
    fn frame(w: usize) -> Vec<f64> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        (0..w)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                let t = i as f64 / w as f64;
                (40.0 * t * (1.0 + 3.0 * t)).sin() * (-2.0 * t).exp() + 0.1 * noise
            })
            .collect()
    }

    /// The autocorrelation summed in the time domain: `Σ_n x_n x_{n+l}`.
    fn direct(x: &[f64], lags: usize) -> Vec<f64> {
        (0..=lags)
            .map(|l| x.iter().zip(&x[l.min(x.len())..]).map(|(a, b)| a * b).sum())
            .collect()
    }

    fn computed(x: &[f64], len: usize, lags: usize) -> Vec<f64> {
        let mut ac = Autocorrelation::new(len);
        let mut buffer = ac.make_buffer();
        buffer[..x.len()].copy_from_slice(x);
        ac.compute(&mut buffer, lags).unwrap();
        buffer[..=lags].to_vec()
    }

    #[test]
    fn the_lags_are_the_time_domain_sums() {
        // The 44.1 kHz and 16 kHz frames of a 75 Hz floor, their FFT lengths, and small ones.
        for (w, len) in [(1762, 2688), (640, 1024), (1918, 2880), (10, 16), (6, 12)] {
            let x = frame(w);
            let lags = w / 2;
            let want = direct(&x, lags);
            // The inverse is unnormalised: N times the time-domain sums.
            let got: Vec<f64> = computed(&x, len, lags)
                .iter()
                .map(|g| g / len as f64)
                .collect();
            for (l, (g, d)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g - d).abs() <= 1e-13 * want[0],
                    "w {w}, N {len}, lag {l}: {g} vs {d}"
                );
            }
        }
    }

    #[test]
    fn the_lags_are_the_full_inverse_fft_s() {
        let (w, len) = (1762, 2688);
        let x = frame(w);
        let mut planner = RealFftPlanner::<f64>::new();
        let (fwd, inv) = (planner.plan_fft_forward(len), planner.plan_fft_inverse(len));
        let mut buffer = vec![0.0; len];
        buffer[..w].copy_from_slice(&x);
        let mut spectrum = fwd.make_output_vec();
        fwd.process(&mut buffer, &mut spectrum).unwrap();
        for c in spectrum.iter_mut() {
            *c = Complex::new(c.norm_sqr(), 0.0);
        }
        inv.process(&mut spectrum, &mut buffer).unwrap();
        let got = computed(&x, len, w / 2);
        let worst = got
            .iter()
            .zip(&buffer)
            .map(|(g, f)| (g - f).abs() / buffer[0])
            .fold(0.0, f64::max);
        assert!(worst <= 4e-15, "largest difference {worst:e} of lag 0");
    }

    #[test]
    fn a_few_lags_even_or_odd_in_number_are_the_same_sums() {
        let x = frame(100);
        let want = direct(&x, 8);
        for lags in [0, 1, 7, 8] {
            let got = computed(&x, 160, lags);
            for (l, g) in got.iter().enumerate() {
                assert!(
                    (g / 160.0 - want[l]).abs() <= 1e-13 * want[0],
                    "{lags}: lag {l}"
                );
            }
        }
    }
}
