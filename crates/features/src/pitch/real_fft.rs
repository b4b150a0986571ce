//! realfft's forward transform of even length, to the bit, with its last pass in AVX.
//!
//! realfft computes an `N`-point real FFT as a complex FFT of `N / 2` points followed by a pass
//! that untangles the two halves with twiddle factors, one complex value a step in SSE2
//! registers: about 5 % of a one-thread `generate`'s CPU, most of it in the pitch
//! tracker's two transforms a frame. This runs the same complex FFT (planned by rustfft's
//! planner, as realfft plans it) and then the same pass, value for value and operation for
//! operation (each product and sum rounded on its own, no fused multiply-add), two pairs of
//! values a step in 256-bit registers where the CPU has AVX. The tests compare every bit with
//! realfft's output. Written by hand, not taken from realfft, because realfft's pass is private
//! to it; measured on BEAT (21 alternating runs, 2026-12-25): `features --preset trinity-demo
//! --threads 1` CPU best 288 → 280 ms, median 308 → 296 ms.

use std::sync::Arc;

use realfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

/// A planned forward real FFT of even length `N`: `N / 2 + 1` complex outputs.
#[derive(Clone)]
pub(super) struct RealForward {
    len: usize,
    fft: Arc<dyn Fft<f64>>,
    /// `e^{-2πik/N} / 2` for `k = 1..`, one for each pair of outputs the pass untangles.
    twiddles: Arc<[Complex<f64>]>,
}

impl RealForward {
    /// Plans the transform of `len` (even, at least 2) real values.
    pub fn new(len: usize, planner: &mut FftPlanner<f64>) -> Self {
        debug_assert!(len >= 2 && len.is_multiple_of(2));
        // As realfft: N / 4 pairs when 4 divides N (the middle output is left alone), else
        // N / 4 + 1; the first (k = 0) needs no twiddle.
        let pairs = if len.is_multiple_of(4) {
            len / 4
        } else {
            len / 4 + 1
        };
        let twiddles = (1..pairs)
            .map(|k| {
                let angle = -2f64 * std::f64::consts::PI / len as f64 * k as f64;
                Complex::new(angle.cos(), angle.sin()) * 0.5
            })
            .collect();
        Self {
            len,
            fft: planner.plan_fft_forward(len / 2),
            twiddles,
        }
    }

    /// Scratch values [`process`](Self::process) needs.
    pub fn scratch_len(&self) -> usize {
        self.fft.get_outofplace_scratch_len()
    }

    /// A zeroed output buffer (`N / 2 + 1` values).
    pub fn make_output(&self) -> Vec<Complex<f64>> {
        vec![Complex::default(); self.len / 2 + 1]
    }

    /// The transform of `input` (`N` values, overwritten) into `output` (`N / 2 + 1`), as
    /// realfft's `RealToComplexEven::process_with_scratch` gives it.
    pub fn process(
        &self,
        input: &mut [f64],
        output: &mut [Complex<f64>],
        scratch: &mut [Complex<f64>],
    ) {
        self.process_with(input, output, scratch, avx_available());
    }

    fn process_with(
        &self,
        input: &mut [f64],
        output: &mut [Complex<f64>],
        scratch: &mut [Complex<f64>],
        avx: bool,
    ) {
        let half = self.len / 2;
        assert!(
            input.len() == self.len
                && output.len() == half + 1
                && scratch.len() >= self.scratch_len(),
            "buffers of the planned lengths"
        );
        let values = input.as_mut_ptr().cast::<Complex<f64>>();
        // SAFETY: `Complex<f64>` is `#[repr(C)]` with `re` then `im` and the alignment of f64,
        // so the N values in `input` are N / 2 complex values, borrowed from it (realfft reads
        // its input the same way).
        let pairs = unsafe { std::slice::from_raw_parts_mut(values, half) };
        self.fft
            .process_outofplace_with_scratch(pairs, &mut output[..half], scratch);
        let first = output[0];
        output[0] = Complex::new(first.re + first.im, 0.0);
        output[half] = Complex::new(first.re - first.im, 0.0);
        #[cfg(target_arch = "x86_64")]
        let done = if avx {
            // SAFETY: the caller found AVX.
            unsafe { avx::untangle(output, &self.twiddles) }
        } else {
            0
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = {
            let _ = avx;
            0
        };
        untangle(output, &self.twiddles, done);
        if output.len() % 2 == 1 {
            let middle = output.len() / 2;
            output[middle].im = -output[middle].im;
        }
    }
}

#[cfg(target_arch = "x86_64")]
fn avx_available() -> bool {
    std::is_x86_feature_detected!("avx")
}

#[cfg(not(target_arch = "x86_64"))]
fn avx_available() -> bool {
    false
}

/// realfft's pass over the pairs of outputs `k` and `N / 2 − k` for `k = from + 1..` (one
/// for each twiddle from the `from`-th), with its operations in its order.
fn untangle(output: &mut [Complex<f64>], twiddles: &[Complex<f64>], from: usize) {
    let last = output.len() - 1;
    for (i, &twiddle) in twiddles.iter().enumerate().skip(from) {
        let k = i + 1;
        let (out, out_rev) = (output[k], output[last - k]);
        let sum = out + out_rev;
        let diff = out - out_rev;
        let twiddled_re_sum = sum * twiddle.re;
        let twiddled_im_sum = sum * twiddle.im;
        let twiddled_re_diff = diff * twiddle.re;
        let twiddled_im_diff = diff * twiddle.im;
        let half_sum_re = 0.5 * sum.re;
        let half_diff_im = 0.5 * diff.im;
        let output_twiddled_real = twiddled_re_sum.im + twiddled_im_diff.re;
        let output_twiddled_im = twiddled_im_sum.im - twiddled_re_diff.re;
        output[k] = Complex::new(
            half_sum_re + output_twiddled_real,
            half_diff_im + output_twiddled_im,
        );
        output[last - k] = Complex::new(
            half_sum_re - output_twiddled_real,
            output_twiddled_im - half_diff_im,
        );
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use realfft::num_complex::Complex;
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_blend_pd, _mm256_loadu_pd, _mm256_movedup_pd, _mm256_mul_pd,
        _mm256_permute2f128_pd, _mm256_permute_pd, _mm256_set1_pd, _mm256_set_pd, _mm256_storeu_pd,
        _mm256_sub_pd, _mm256_xor_pd,
    };

    /// [`super::untangle`] for two values of `k` a step, each lane computing what the scalar
    /// pass computes for its value; gives how many twiddles it used (the rest are left to the
    /// scalar pass).
    ///
    /// # Safety
    /// The CPU must have AVX.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn untangle(output: &mut [Complex<f64>], twiddles: &[Complex<f64>]) -> usize {
        let last = output.len() - 1;
        let steps = twiddles.len() / 2;
        let half = _mm256_set1_pd(0.5);
        // −0.0 in the odd lanes: flips the sign of an imaginary part.
        let negate_im = _mm256_set_pd(-0.0, 0.0, -0.0, 0.0);
        let base = output.as_mut_ptr().cast::<f64>();
        for step in 0..steps {
            let k = 2 * step + 1;
            // SAFETY: k + 1 ≤ twiddles.len() < last − k − 1 (see `RealForward::new`), so the
            // values k, k + 1 and last − k − 1, last − k lie within `output`, apart; the
            // twiddles 2·step and 2·step + 1 exist.
            let (out, rev, twiddle) = unsafe {
                (
                    _mm256_loadu_pd(base.add(2 * k)),
                    _mm256_loadu_pd(base.add(2 * (last - k - 1))),
                    _mm256_loadu_pd(twiddles.as_ptr().add(2 * step).cast::<f64>()),
                )
            };
            // The partners of k and k + 1 in that order: last − k, then last − k − 1.
            let rev = _mm256_permute2f128_pd::<1>(rev, rev);
            let sum = _mm256_add_pd(out, rev);
            let diff = _mm256_sub_pd(out, rev);
            // [t.re, t.re] and [t.im, t.im] for each k.
            let t_re = _mm256_movedup_pd(twiddle);
            let t_im = _mm256_permute_pd::<0b1111>(twiddle);
            // twiddled_re_sum.im + twiddled_im_diff.re = sum.im · t.re + diff.re · t.im, and
            // twiddled_im_sum.im − twiddled_re_diff.re = sum.im · t.im − diff.re · t.re:
            // [sum.im, sum.im] · [t.re, t.im] and [diff.re, diff.re] · [t.im, t.re].
            let sum_im = _mm256_permute_pd::<0b1111>(sum);
            let diff_re = _mm256_movedup_pd(diff);
            let t_swapped = _mm256_blend_pd::<0b1010>(t_im, t_re);
            let x = _mm256_mul_pd(sum_im, twiddle);
            let y = _mm256_mul_pd(diff_re, t_swapped);
            // [x.re + y.re, x.im − y.im]: a − b is a + (−b), to the bit.
            let twiddled = _mm256_add_pd(x, _mm256_xor_pd(y, negate_im));
            // [0.5 · sum.re, 0.5 · diff.im].
            let halves = _mm256_mul_pd(half, _mm256_blend_pd::<0b1010>(sum, diff));
            let new_out = _mm256_add_pd(halves, twiddled);
            // [halves.re − twiddled.re, twiddled.im − halves.im].
            let new_rev = _mm256_sub_pd(
                _mm256_blend_pd::<0b1010>(halves, twiddled),
                _mm256_blend_pd::<0b1010>(twiddled, halves),
            );
            let new_rev: __m256d = _mm256_permute2f128_pd::<1>(new_rev, new_rev);
            // SAFETY: as the loads.
            unsafe {
                _mm256_storeu_pd(base.add(2 * k), new_out);
                _mm256_storeu_pd(base.add(2 * (last - k - 1)), new_rev);
            }
        }
        2 * steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use realfft::RealFftPlanner;

    /// Deterministic values in [−1, 1), with runs of exact zeros and repeated values (sums and
    /// differences that are exactly zero, whose signs must agree too).
    fn signal(n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed | 1;
        (0..n)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                match i % 7 {
                    0 | 1 if i > n / 2 => 0.0,
                    2 => 0.25,
                    _ => (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0,
                }
            })
            .collect()
    }

    fn check(n: usize, avx: bool) {
        let mut planner = FftPlanner::<f64>::new();
        let mine = RealForward::new(n, &mut planner);
        let theirs = RealFftPlanner::<f64>::new().plan_fft_forward(n);
        for seed in [1, 2, 3] {
            let x = signal(n, seed);
            let (mut a, mut b) = (x.clone(), x);
            let mut out_mine = mine.make_output();
            let mut out_theirs = theirs.make_output_vec();
            let mut scratch = vec![Complex::default(); mine.scratch_len()];
            mine.process_with(&mut a, &mut out_mine, &mut scratch, avx);
            theirs
                .process(&mut b, &mut out_theirs)
                .expect("realfft transforms");
            for (k, (m, t)) in out_mine.iter().zip(&out_theirs).enumerate() {
                assert!(
                    m.re.to_bits() == t.re.to_bits() && m.im.to_bits() == t.im.to_bits(),
                    "N {n}, avx {avx}, output {k}: {m} vs {t}"
                );
            }
        }
    }

    #[test]
    fn the_outputs_are_realfft_s_to_the_bit() {
        // The pitch tracker's lengths at 44.1 and 16 kHz, both residues of N mod 4, and the
        // smallest, where the pass has no pair or one.
        let lengths = [
            2, 4, 6, 8, 10, 12, 14, 16, 18, 22, 30, 64, 126, 1024, 1344, 2688, 2050,
        ];
        for n in lengths {
            check(n, false);
            if avx_available() {
                check(n, true);
            }
        }
    }

    #[test]
    fn the_avx_pass_is_the_scalar_pass_lane_for_lane() {
        if !avx_available() {
            return; // nothing to compare: the scalar pass is the one that runs
        }
        for n in [8, 12, 20, 40, 2688] {
            let mut planner = FftPlanner::<f64>::new();
            let plan = RealForward::new(n, &mut planner);
            let rounding: Vec<Complex<f64>> = signal(n + 2, 7)
                .chunks_exact(2)
                .map(|c| Complex::new(c[0] * 1e3, c[1] / 3.0))
                .collect();
            // Few distinct values, signed zeros among them: sums, differences and products
            // that are exactly zero, where a − b and −(b − a) differ in sign.
            let (res, ims) = ([0.0, 1.0, -1.0, 0.5, -0.0], [0.0, -0.0, 1.0]);
            let cancelling: Vec<Complex<f64>> = (0..n / 2 + 1)
                .map(|i| Complex::new(res[i % 5], ims[i % 3]))
                .collect();
            let constant = vec![Complex::new(1.5, 0.0); n / 2 + 1];
            for start in [rounding, cancelling, constant] {
                compare_passes(&plan, start, n);
            }
        }
    }

    /// The scalar pass and the AVX one (then the scalar on what it left) on `start`.
    fn compare_passes(plan: &RealForward, start: Vec<Complex<f64>>, n: usize) {
        let (mut scalar, mut wide) = (start.clone(), start);
        untangle(&mut scalar, &plan.twiddles, 0);
        // SAFETY: the caller found AVX.
        let done = unsafe { avx::untangle(&mut wide, &plan.twiddles) };
        untangle(&mut wide, &plan.twiddles, done);
        for (k, (s, w)) in scalar.iter().zip(&wide).enumerate() {
            assert!(
                s.re.to_bits() == w.re.to_bits() && s.im.to_bits() == w.im.to_bits(),
                "N {n}, output {k}: {s} vs {w}"
            );
        }
    }
}
