//! The floor's noise: a deterministic white noise through an 8th-order Butterworth high-pass.
//!
//! The filter is a recurrence, so one sample follows another. Its four sections are skewed (at
//! step `i` section `k` filters sample `i − k`), so the four recurrences of a step are
//! independent; where the CPU has AVX2 they run as the four lanes of one 256-bit register. Each
//! lane does the scalar section's operations in the scalar order, each rounded on its own, so
//! every value is the same to the bit on any CPU.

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
        // Below 2^53, so exact either way; from i64 it is one instruction.
        ((v >> 11) as i64) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// The filtered noise: the generator and the filters' states.
#[derive(Clone)]
pub(super) struct Filtered {
    noise: Noise,
    chain: [Biquad; SECTIONS],
}

impl Filtered {
    /// The noise at its start.
    pub(super) fn new(rate: u32, cutoff_hz: f64) -> Self {
        Self {
            noise: Noise(0x9e37_79b9_7f4a_7c15),
            chain: butterworth_highpass(cutoff_hz, rate as f64),
        }
    }

    /// Hands the next `n` values to `each`, in order.
    ///
    /// The sections are skewed: at step `i` section `k` filters sample `i - k`, so that the four
    /// recurrences of a step do not wait on one another (in order, a sample went through the
    /// four one after the other: about three times slower). Each section does the same
    /// operations on the same samples as in order, so the values are the same, bit for bit.
    #[inline]
    pub(super) fn run(&mut self, n: usize, mut each: impl FnMut(f64)) {
        let mut noise = self.noise.clone();
        let mut chain = self.chain.clone();
        // `pipe[k]`: section k's output at the step before.
        let mut pipe = [0.0f64; SECTIONS];
        // A step with only the sections that have a sample: `k <= i < n + k`.
        let edge = |i: usize,
                    noise: &mut Noise,
                    chain: &mut [Biquad; SECTIONS],
                    pipe: &mut [f64; SECTIONS]| {
            for k in (0..SECTIONS).rev() {
                if k <= i && i < n + k {
                    let x = if k == 0 { noise.next() } else { pipe[k - 1] };
                    pipe[k] = chain[k].run(x);
                }
            }
        };
        if n == 0 {
            return;
        }
        for i in 0..LAST {
            edge(i, &mut noise, &mut chain, &mut pipe);
        }
        steady(
            &mut noise,
            &mut chain,
            &mut pipe,
            n.saturating_sub(LAST),
            &mut each,
        );
        for i in n.max(LAST)..n + LAST {
            edge(i, &mut noise, &mut chain, &mut pipe);
            each(pipe[LAST]);
        }
        self.noise = noise;
        self.chain = chain;
    }

    /// Adds the next values, times `gain`, to `x`.
    pub(super) fn add(&mut self, x: &mut [f32], gain: f64) {
        let mut samples = x.iter_mut();
        self.run(samples.len(), |v| {
            if let Some(s) = samples.next() {
                *s = (*s as f64 + gain * v) as f32;
            }
        });
    }
}

/// The last section.
const LAST: usize = SECTIONS - 1;

/// `steps` steps with every section at work (`pipe` holds the sections' outputs of the step
/// before, the first three of them filled), the last section's output of each to `each`.
#[inline]
fn steady(
    noise: &mut Noise,
    chain: &mut [Biquad; SECTIONS],
    pipe: &mut [f64; SECTIONS],
    steps: usize,
    each: &mut impl FnMut(f64),
) {
    #[cfg(target_arch = "x86_64")]
    if steps > 0 && std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        unsafe { avx::steady(noise, chain, pipe, steps, each) };
        return;
    }
    steady_scalar(noise, chain, pipe, steps, each);
}

/// [`steady`] one section after another.
fn steady_scalar(
    noise: &mut Noise,
    chain: &mut [Biquad; SECTIONS],
    pipe: &mut [f64; SECTIONS],
    steps: usize,
    each: &mut impl FnMut(f64),
) {
    for _ in 0..steps {
        let fresh = noise.next();
        for k in (1..SECTIONS).rev() {
            pipe[k] = chain[k].run(pipe[k - 1]);
        }
        pipe[0] = chain[0].run(fresh);
        each(pipe[LAST]);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Biquad, Noise, LAST, SECTIONS};
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_blend_pd, _mm256_loadu_pd, _mm256_mul_pd,
        _mm256_permute4x64_pd, _mm256_set1_pd, _mm256_storeu_pd, _mm256_sub_pd,
    };

    /// [`super::steady`] with section `k` in lane `k` of 256-bit registers: the coefficients
    /// and both histories stay in registers, where the scalar loop keeps some of its 36 values on
    /// the stack, so a step waits only on its sections' own recurrences (a multiply and three
    /// additions) and not on a store and a load as well.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn steady(
        noise: &mut Noise,
        chain: &mut [Biquad; SECTIONS],
        pipe: &mut [f64; SECTIONS],
        steps: usize,
        each: &mut impl FnMut(f64),
    ) {
        let lanes = |f: &dyn Fn(&Biquad) -> f64| -> __m256d {
            let v: [f64; SECTIONS] = std::array::from_fn(|k| f(&chain[k]));
            // SAFETY: four values at `v`.
            unsafe { _mm256_loadu_pd(v.as_ptr()) }
        };
        let store = |v: __m256d| -> [f64; SECTIONS] {
            let mut out = [0.0; SECTIONS];
            // SAFETY: four values at `out`.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
            out
        };
        let (b0, b1, b2) = (lanes(&|q| q.b[0]), lanes(&|q| q.b[1]), lanes(&|q| q.b[2]));
        let (a0, a1) = (lanes(&|q| q.a[0]), lanes(&|q| q.a[1]));
        let (mut x0, mut x1) = (lanes(&|q| q.x[0]), lanes(&|q| q.x[1]));
        let (mut y0, mut y1) = (lanes(&|q| q.y[0]), lanes(&|q| q.y[1]));
        // The sections before the last ran at the step before: their outputs are their y0.
        debug_assert!((0..LAST).all(|k| pipe[k].to_bits() == chain[k].y[0].to_bits()));
        for _ in 0..steps {
            let fresh = _mm256_set1_pd(noise.next());
            // Section k's input is section k - 1's output of the step before; section 0's the
            // fresh noise: lanes [y3, y0, y1, y2], then lane 0 replaced.
            let x = _mm256_blend_pd::<0b0001>(_mm256_permute4x64_pd::<0b10_01_00_11>(y0), fresh);
            // Biquad::run's order: ((b1 x0 + b2 x1) - a0 y0) - a1 y1, then b0 x + that.
            let past = _mm256_sub_pd(
                _mm256_sub_pd(
                    _mm256_add_pd(_mm256_mul_pd(b1, x0), _mm256_mul_pd(b2, x1)),
                    _mm256_mul_pd(a0, y0),
                ),
                _mm256_mul_pd(a1, y1),
            );
            let y = _mm256_add_pd(_mm256_mul_pd(b0, x), past);
            (x1, x0, y1, y0) = (x0, x, y0, y);
            each(store(y)[LAST]);
        }
        let (x0, x1, y0, y1) = (store(x0), store(x1), store(y0), store(y1));
        for (k, q) in chain.iter_mut().enumerate() {
            q.x = [x0[k], x1[k]];
            q.y = [y0[k], y1[k]];
        }
        *pipe = y0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The noise through the four sections one sample at a time, as written down.
    fn in_order(f: &mut Filtered, n: usize) -> Vec<f64> {
        (0..n)
            .map(|_| {
                let mut v = f.noise.next();
                for b in &mut f.chain {
                    v = b.run(v);
                }
                v
            })
            .collect()
    }

    fn bits(v: Vec<f64>) -> Vec<u64> {
        v.into_iter().map(f64::to_bits).collect()
    }

    #[test]
    fn the_skewed_sections_give_the_noise_filtered_in_order() {
        // Runs shorter than, as long as and longer than the sections, one after the other, at
        // the cutoffs of 8, 11.025 and 16 kHz recordings and one near the 44.1 kHz Nyquist.
        let lengths = [0, 1, 2, 3, 4, 5, 1000, 2, 7, 20_000, 3];
        for cutoff in [4_000.0, 5_512.5, 8_000.0, 21_000.0] {
            let mut skewed = Filtered::new(44_100, cutoff);
            let mut plain = skewed.clone();
            for n in lengths {
                let mut got = Vec::new();
                skewed.run(n, |v| got.push(v));
                assert_eq!(bits(got), bits(in_order(&mut plain, n)), "{cutoff} Hz, {n}");
            }
        }
    }

    #[test]
    fn the_lanes_give_the_scalar_steps_bits() {
        // From the states the edge steps leave, as `Filtered::run` hands them over. (Without
        // AVX2 both sides are the scalar steps.)
        for cutoff in [4_000.0, 8_000.0, 21_000.0] {
            let start = Filtered::new(44_100, cutoff);
            let mut state = start.clone();
            let mut pipe = [0.0; SECTIONS];
            for i in 0..LAST {
                for k in (0..=i).rev() {
                    let x = if k == 0 {
                        state.noise.next()
                    } else {
                        pipe[k - 1]
                    };
                    pipe[k] = state.chain[k].run(x);
                }
            }
            let (mut scalar, mut lanes) = (state.clone(), state);
            let (mut scalar_pipe, mut lanes_pipe) = (pipe, pipe);
            let (mut want, mut got) = (Vec::new(), Vec::new());
            steady_scalar(
                &mut scalar.noise,
                &mut scalar.chain,
                &mut scalar_pipe,
                5000,
                &mut |v| want.push(v),
            );
            steady(
                &mut lanes.noise,
                &mut lanes.chain,
                &mut lanes_pipe,
                5000,
                &mut |v| got.push(v),
            );
            assert_eq!(bits(got), bits(want), "{cutoff} Hz");
            assert_eq!(bits(lanes_pipe.to_vec()), bits(scalar_pipe.to_vec()));
            for (l, s) in lanes.chain.iter().zip(&scalar.chain) {
                let state = |q: &Biquad| bits(q.x.iter().chain(&q.y).copied().collect());
                assert_eq!(state(l), state(s), "{cutoff} Hz: the sections' states");
            }
            assert_eq!(lanes.noise.0, scalar.noise.0);
        }
    }
}
