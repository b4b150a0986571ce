//! Band-limited interpolation of a sampled function.
//!
//! The pitch candidates' lags and strengths are refined by interpolating the autocorrelation with
//! a sinc kernel tapered by a raised cosine (Boersma 1993, eq. 22) and maximising it with Brent's
//! method ([`super::brent`]), which needs no derivative. The searches of a frame's candidates are
//! independent, so [`interpolate_two`] evaluates two positions at once.

use std::f64::consts::PI;

use wide::f64x4;

/// Interpolates `y` (samples at integer positions 0, 1, …) at real position `x` with a windowed
/// sinc reaching `depth` samples to each side (fewer near the ends of `y`).
///
/// At an integer position the sample itself is returned; outside `[0, len − 1]` the nearest end
/// sample. The kernel at distance `d` is `sinc(π d) · ½ (1 + cos(π d / w))`, with `w` the distance
/// from `x` to one past the farthest sample used on that side.
pub(super) fn interpolate(y: &[f64], x: f64, depth: usize) -> f64 {
    Point::at(y, x, depth).value()
}

/// [`interpolate`] at two positions, the two kernels summed side by side where their lengths
/// agree (each lane's operations are those of one [`interpolate`], so are the bits): one kernel's
/// sum waits on its taper's rotation from step to step, and the other's fills those waits.
pub(super) fn interpolate_two(y: &[f64], x: [f64; 2], depth: usize) -> [f64; 2] {
    match (Point::at(y, x[0], depth), Point::at(y, x[1], depth)) {
        (Point::Kernel(a), Point::Kernel(b)) if a.lefts.len() / 2 == b.lefts.len() / 2 => {
            let [sa, sb] = Lanes::sum_two(&a, &b);
            [a.value(sa), b.value(sb)]
        }
        (a, b) => [a.value(), b.value()],
    }
}

/// What [`interpolate`] does at one position: a value read off the samples, or a kernel to sum.
enum Point<'a> {
    Done(f64),
    Kernel(Kernel<'a>),
}

/// A kernel's lanes at their first samples, the samples they weigh, and the factor common to
/// all its terms.
struct Kernel<'a> {
    lanes: Lanes,
    /// The left samples, the farthest first.
    lefts: &'a [f64],
    /// The right samples, the nearest first.
    rights: &'a [f64],
    /// ½ sin(π f).
    half_sin: f64,
}

impl<'a> Point<'a> {
    fn at(y: &'a [f64], x: f64, depth: usize) -> Self {
        let n = y.len();
        if n == 0 {
            return Self::Done(f64::NAN);
        }
        if x >= (n - 1) as f64 {
            return Self::Done(y[n - 1]);
        }
        if x <= 0.0 {
            return Self::Done(y[0]);
        }
        let left_mid = x.floor();
        let ml = left_mid as usize;
        if x == left_mid {
            return Self::Done(y[ml]);
        }
        let mr = ml + 1;
        let depth = depth.min(mr).min(n - 1 - ml);
        match depth {
            0 => return Self::Done(y[(x + 0.5).floor() as usize]),
            1 => return Self::Done(y[ml] + (x - left_mid) * (y[mr] - y[ml])),
            _ => {}
        }
        // The distance to the left neighbour, in (0, 1). Left samples y[ml − k] lie at distances
        // f + k, right ones y[mr + k] at (1 − f) + k, and the taper's half-length is one past the
        // farthest sample on each side.
        let f = x - left_mid;
        let left = Taper::new(f, f + depth as f64);
        let right = Taper::new(1.0 - f, 1.0 - f + depth as f64);
        // sin(π d) alternates in sign from sample to sample and sin(π (1 − f)) = sin(π f), so one
        // sine serves both sides: kernel_k = ½ sin(π f) (−1)^k (1 + cos θ_k) / (π d_k).
        let half_sin = 0.5 * (PI * f).sin();

        // Four lanes: the even and odd samples of the left side, then of the right. Each lane
        // steps two samples at a time, so its taper rotates by twice the side's step; the lanes
        // are independent and run side by side in SIMD registers.
        let double = |(c, s): (f64, f64)| (c * c - s * s, 2.0 * s * c);
        let (lc2, ls2) = double(left.step);
        let (rc2, rs2) = double(right.step);
        let (l1c, l1s) = left.rotated_once();
        let (r1c, r1s) = right.rotated_once();
        let lanes = Lanes {
            cos: [left.start.0, l1c, right.start.0, r1c],
            sin: [left.start.1, l1s, right.start.1, r1s],
            step_cos: [lc2, lc2, rc2, rc2],
            step_sin: [ls2, ls2, rs2, rs2],
            dist: [f, f + 1.0, 1.0 - f, 2.0 - f],
        };
        Self::Kernel(Kernel {
            lanes,
            lefts: &y[mr - depth..=ml],
            rights: &y[mr..mr + depth],
            half_sin,
        })
    }

    /// The interpolated value, the kernel summed alone.
    fn value(self) -> f64 {
        match self {
            Self::Done(v) => v,
            Self::Kernel(k) => k.value(k.lanes.sum(k.lefts, k.rights)),
        }
    }
}

impl Kernel<'_> {
    /// The interpolated value from the lanes' sums.
    fn value(&self, sums: Sums) -> f64 {
        let [even_l, odd_l, even_r, odd_r] = sums.acc;
        let mut total = (even_l - odd_l) + (even_r - odd_r);
        if self.lefts.len() % 2 == 1 {
            // An odd depth leaves one even sample on each side.
            let ([cl, _, cr, _], [dl, _, dr, _]) = (sums.cos, sums.dist);
            let last_right = self.rights[self.rights.len() - 1];
            total += self.lefts[0] * (1.0 + cl) / dl + last_right * (1.0 + cr) / dr;
        }
        self.half_sin / PI * total
    }
}

/// The kernel's four lanes at their first samples: the even and odd samples of the left side,
/// then of the right, each lane stepping two samples at a time (so its taper rotates by twice
/// its side's step).
struct Lanes {
    cos: [f64; 4],
    sin: [f64; 4],
    step_cos: [f64; 4],
    step_sin: [f64; 4],
    /// Each lane's distance from `x` to its sample.
    dist: [f64; 4],
}

/// What [`Lanes::sum`] leaves: each lane's sum, and its taper and distance at the sample after
/// its last.
struct Sums {
    acc: [f64; 4],
    cos: [f64; 4],
    dist: [f64; 4],
}

impl Lanes {
    /// Sums `y · (1 + cos θ) / d` over the pairs of samples nearest `x`: `lefts` ends with the
    /// nearest left sample, `rights` starts with the nearest right one; an odd last sample of
    /// each is left out.
    ///
    /// Where the CPU has AVX, the four lanes run in one 256-bit register instead of two SSE2
    /// halves (the divisions bound the kernel, and a core with 256-bit units divides four
    /// values in the time of two); the operations and their order are the same, each rounded
    /// on its own (no fused multiply-add), so are the bits.
    fn sum(&self, lefts: &[f64], rights: &[f64]) -> Sums {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX.
            return unsafe { avx::sum(self, lefts, rights) };
        }
        self.sum_wide(lefts, rights)
    }

    /// The sums of kernels `a` and `b` (of equal lengths), each what [`Lanes::sum`] gives, the
    /// two computed side by side.
    fn sum_two(a: &Kernel<'_>, b: &Kernel<'_>) -> [Sums; 2] {
        debug_assert_eq!(a.lefts.len() / 2, b.lefts.len() / 2);
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX.
            return unsafe { avx::sum_two(a, b) };
        }
        [
            a.lanes.sum_wide(a.lefts, a.rights),
            b.lanes.sum_wide(b.lefts, b.rights),
        ]
    }

    /// [`Lanes::sum`] in `wide`'s four lanes (two SSE2 registers on plain x86-64).
    fn sum_wide(&self, lefts: &[f64], rights: &[f64]) -> Sums {
        let mut cos = f64x4::from(self.cos);
        let mut sin = f64x4::from(self.sin);
        let step_cos = f64x4::from(self.step_cos);
        let step_sin = f64x4::from(self.step_sin);
        let mut dist = f64x4::from(self.dist);
        let two = f64x4::splat(2.0);
        let one = f64x4::splat(1.0);
        let mut acc = f64x4::splat(0.0);
        for (yl, yr) in lefts.rchunks_exact(2).zip(rights.chunks_exact(2)) {
            let samples = f64x4::from([yl[1], yl[0], yr[0], yr[1]]);
            acc += samples * (one + cos) / dist;
            (cos, sin) = (
                cos * step_cos - sin * step_sin,
                sin * step_cos + cos * step_sin,
            );
            dist += two;
        }
        Sums {
            acc: acc.to_array(),
            cos: cos.to_array(),
            dist: dist.to_array(),
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Kernel, Lanes, Sums};
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_div_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd,
        _mm256_set_pd, _mm256_setzero_pd, _mm256_storeu_pd, _mm256_sub_pd,
    };

    /// One kernel's lanes in 256-bit registers.
    struct Registers {
        cos: __m256d,
        sin: __m256d,
        step_cos: __m256d,
        step_sin: __m256d,
        dist: __m256d,
        acc: __m256d,
    }

    impl Registers {
        /// # Safety
        /// The CPU must have AVX.
        #[target_feature(enable = "avx")]
        #[inline]
        unsafe fn load(lanes: &Lanes) -> Self {
            // SAFETY: four values at `v`.
            let load = |v: &[f64; 4]| unsafe { _mm256_loadu_pd(v.as_ptr()) };
            Self {
                cos: load(&lanes.cos),
                sin: load(&lanes.sin),
                step_cos: load(&lanes.step_cos),
                step_sin: load(&lanes.step_sin),
                dist: load(&lanes.dist),
                acc: _mm256_setzero_pd(),
            }
        }

        /// One step of `sum_wide`'s loop: the pair `yl` of left samples (the nearer second)
        /// and the pair `yr` of right ones.
        ///
        /// # Safety
        /// The CPU must have AVX.
        #[target_feature(enable = "avx")]
        #[inline]
        unsafe fn step(&mut self, yl: &[f64], yr: &[f64]) {
            let (one, two) = (_mm256_set1_pd(1.0), _mm256_set1_pd(2.0));
            let (cos, sin) = (self.cos, self.sin);
            // Lanes 0..4 as `wide`'s [yl[1], yl[0], yr[0], yr[1]] (`set` names the last first).
            let samples = _mm256_set_pd(yr[1], yr[0], yl[0], yl[1]);
            let term = _mm256_div_pd(_mm256_mul_pd(samples, _mm256_add_pd(one, cos)), self.dist);
            self.acc = _mm256_add_pd(self.acc, term);
            self.cos = _mm256_sub_pd(
                _mm256_mul_pd(cos, self.step_cos),
                _mm256_mul_pd(sin, self.step_sin),
            );
            self.sin = _mm256_add_pd(
                _mm256_mul_pd(sin, self.step_cos),
                _mm256_mul_pd(cos, self.step_sin),
            );
            self.dist = _mm256_add_pd(self.dist, two);
        }

        /// # Safety
        /// The CPU must have AVX.
        #[target_feature(enable = "avx")]
        #[inline]
        unsafe fn sums(&self) -> Sums {
            let store = |v: __m256d| {
                let mut out = [0.0; 4];
                // SAFETY: four values at `out`.
                unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
                out
            };
            Sums {
                acc: store(self.acc),
                cos: store(self.cos),
                dist: store(self.dist),
            }
        }
    }

    /// [`Lanes::sum`] in one 256-bit register, operation for operation as `sum_wide`.
    ///
    /// # Safety
    /// The CPU must have AVX.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn sum(lanes: &Lanes, lefts: &[f64], rights: &[f64]) -> Sums {
        // SAFETY (each call): the CPU has AVX.
        let mut r = unsafe { Registers::load(lanes) };
        for (yl, yr) in lefts.rchunks_exact(2).zip(rights.chunks_exact(2)) {
            unsafe { r.step(yl, yr) };
        }
        unsafe { r.sums() }
    }

    /// [`Lanes::sum_two`]: both kernels' steps in one loop.
    ///
    /// # Safety
    /// The CPU must have AVX.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn sum_two(a: &Kernel<'_>, b: &Kernel<'_>) -> [Sums; 2] {
        // SAFETY (each call): the CPU has AVX.
        let (mut ra, mut rb) = unsafe { (Registers::load(&a.lanes), Registers::load(&b.lanes)) };
        let a_pairs = a.lefts.rchunks_exact(2).zip(a.rights.chunks_exact(2));
        let b_pairs = b.lefts.rchunks_exact(2).zip(b.rights.chunks_exact(2));
        for ((yla, yra), (ylb, yrb)) in a_pairs.zip(b_pairs) {
            unsafe {
                ra.step(yla, yra);
                rb.step(ylb, yrb);
            }
        }
        unsafe { [ra.sums(), rb.sums()] }
    }
}

/// The raised-cosine taper along one side: angle `θ_k = π (d0 + k) / width` for the k-th sample.
struct Taper {
    /// cos and sin of θ_0.
    start: (f64, f64),
    /// cos and sin of the step π / width.
    step: (f64, f64),
}

impl Taper {
    fn new(d0: f64, width: f64) -> Self {
        let (s0, c0) = small_sin_cos(PI * d0 / width);
        let (s, c) = small_sin_cos(PI / width);
        Self {
            start: (c0, s0),
            step: (c, s),
        }
    }

    /// cos and sin of θ_1.
    fn rotated_once(&self) -> (f64, f64) {
        let ((c0, s0), (c, s)) = (self.start, self.step);
        (c0 * c - s0 * s, s0 * c + c0 * s)
    }
}

/// Terms kept in the Taylor series of [`small_sin_cos`].
const TAYLOR_TERMS: usize = 4;

/// `1 / ((2n)(2n + 1))` and `1 / ((2n − 1)(2n))` for n = 1 … [`TAYLOR_TERMS`]: the ratios of
/// consecutive terms of the sine and cosine series.
const TAYLOR_RATIOS: ([f64; TAYLOR_TERMS], [f64; TAYLOR_TERMS]) = {
    let (mut sin, mut cos) = ([0.0; TAYLOR_TERMS], [0.0; TAYLOR_TERMS]);
    let mut i = 0;
    while i < TAYLOR_TERMS {
        let n = (i + 1) as f64;
        sin[i] = 1.0 / ((2.0 * n) * (2.0 * n + 1.0));
        cos[i] = 1.0 / ((2.0 * n - 1.0) * (2.0 * n));
        i += 1;
    }
    (sin, cos)
};

/// `(sin θ, cos θ)`: by Taylor series for the small angles of long kernels (|θ| ≤ 0.06, where
/// the first omitted term is below 1e-19), by the library elsewhere.
fn small_sin_cos(theta: f64) -> (f64, f64) {
    if theta.abs() > 0.06 {
        return theta.sin_cos();
    }
    let t2 = theta * theta;
    // Horner forms of sin θ = θ (1 − θ²/3! + θ⁴/5! − …) and cos θ = 1 − θ²/2! + θ⁴/4! − ….
    let (mut s, mut c) = (1.0, 1.0);
    for i in (0..TAYLOR_TERMS).rev() {
        s = 1.0 - s * t2 * TAYLOR_RATIOS.0[i];
        c = 1.0 - c * t2 * TAYLOR_RATIOS.1[i];
    }
    (theta * s, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_reproduces_samples_and_smooth_signals() {
        // A slow sine is reproduced between its samples to high accuracy by a long kernel.
        let y: Vec<f64> = (0..400).map(|i| (0.05 * i as f64).sin()).collect();
        assert_eq!(interpolate(&y, 17.0, 70), y[17]);
        for &x in &[100.25, 200.5, 250.9] {
            let got = interpolate(&y, x, 70);
            assert!((got - (0.05 * x).sin()).abs() < 1e-4, "at {x}: {got}");
        }
        // Edges: clamped to the end samples, linear with one neighbour.
        assert_eq!(interpolate(&y, -3.0, 70), y[0]);
        assert_eq!(interpolate(&y, 1000.0, 70), y[399]);
        let lin = interpolate(&y, 0.5, 70);
        assert!((lin - 0.5 * (y[0] + y[1])).abs() < 1e-15);
    }

    /// The kernel written out term by term, every sine and cosine evaluated directly.
    fn interpolate_directly(y: &[f64], x: f64, depth: usize) -> f64 {
        let ml = x.floor() as usize;
        let mr = ml + 1;
        let depth = depth.min(mr).min(y.len() - 1 - ml);
        let (wl, wr) = (x - (mr - depth) as f64 + 1.0, (ml + depth) as f64 - x + 1.0);
        let kernel = |d: f64, w: f64| (PI * d).sin() / (PI * d) * 0.5 * (1.0 + (PI * d / w).cos());
        (0..depth)
            .map(|k| {
                y[ml - k] * kernel(x - (ml - k) as f64, wl)
                    + y[mr + k] * kernel((mr + k) as f64 - x, wr)
            })
            .sum()
    }

    #[test]
    fn fast_kernel_equals_the_direct_formula() {
        // An autocorrelation-like signal: decaying oscillation with some noise-like detail.
        let y: Vec<f64> = (0..640)
            .map(|i| {
                let t = i as f64;
                (-t / 300.0).exp() * (0.09 * t).cos() + 0.05 * (1.7 * t).sin() * (0.3 * t).cos()
            })
            .collect();
        let mut worst: f64 = 0.0;
        for depth in [2, 3, 5, 8, 30, 70, 700] {
            // Positions with at least two samples on each side (closer ones are linear).
            for &x in &[1.5, 2.7, 5.01, 63.999, 100.25, 321.123_456, 400.5, 637.9] {
                let fast = interpolate(&y, x, depth);
                let direct = interpolate_directly(&y, x, depth);
                worst = worst.max((fast - direct).abs());
            }
        }
        println!("fast vs direct sinc kernel: worst |difference| {worst:.2e}");
        assert!(worst < 1e-13, "{worst}");
        for theta in [0.001, 0.03, 0.06] {
            let (s, c) = small_sin_cos(theta);
            assert!((s - theta.sin()).abs() < 1e-17 && (c - theta.cos()).abs() < 1e-16);
        }
    }

    #[test]
    fn the_avx_lanes_give_the_bits_of_wide() {
        // Kernels of the refinement's and the first estimate's depths (and odd, short and long
        // ones) at many positions of an autocorrelation-like signal, every lane compared.
        let y: Vec<f64> = (0..1500)
            .map(|i| {
                let t = i as f64;
                (-t / 500.0).exp() * (0.07 * t).cos() + 0.03 * (2.3 * t).sin()
            })
            .collect();
        let mut compared = 0;
        for depth in [2, 3, 4, 7, 30, 31, 70, 71, 700] {
            for k in 0..200 {
                let x = 1.0 + k as f64 * 7.377_123 % 1497.0;
                let (ml, f) = (x.floor() as usize, x.fract());
                let depth = depth.min(ml + 1).min(y.len() - 2 - ml);
                let lanes = Lanes {
                    cos: [0.9, 0.8, -0.3, 0.99],
                    sin: [0.1, 0.6, 0.95, -0.1],
                    step_cos: [0.999, 0.999, 0.998, 0.998],
                    step_sin: [0.04, 0.04, 0.06, 0.06],
                    dist: [f, f + 1.0, 1.0 - f, 2.0 - f],
                };
                let (lefts, rights) = (&y[ml + 1 - depth..=ml], &y[ml + 1..ml + 1 + depth]);
                let (got, want) = (lanes.sum(lefts, rights), lanes.sum_wide(lefts, rights));
                for (g, w) in [
                    (got.acc, want.acc),
                    (got.cos, want.cos),
                    (got.dist, want.dist),
                ] {
                    assert_eq!(
                        g.map(f64::to_bits),
                        w.map(f64::to_bits),
                        "x {x}, depth {depth}"
                    );
                }
                compared += 1;
            }
        }
        assert!(compared > 1000);
        #[cfg(target_arch = "x86_64")]
        if !std::is_x86_feature_detected!("avx") {
            eprintln!("no AVX on this CPU: both sums took the wide path");
        }
    }

    #[test]
    fn two_positions_at_once_give_the_bits_of_each_alone() {
        let y: Vec<f64> = (0..900)
            .map(|i| {
                let t = i as f64;
                (-t / 400.0).exp() * (0.11 * t).cos() + 0.02 * (1.9 * t).sin()
            })
            .collect();
        let mut together = 0;
        for depth in [2, 3, 30, 31, 70] {
            for k in 0..300 {
                // Pairs far inside (equal kernels), near either end (clamped, unequal), at a
                // sample, outside, and a pair of one position.
                let a = 0.37 + k as f64 * 2.993_1 % 899.5;
                let b = match k % 5 {
                    0 => a,
                    1 => 898.0 - a * 0.01,
                    2 => (a * 0.5).floor(),
                    3 => -1.0 - a,
                    _ => 450.0 + (a * 0.3) % 440.0,
                };
                let got = interpolate_two(&y, [a, b], depth);
                let want = [interpolate(&y, a, depth), interpolate(&y, b, depth)];
                assert_eq!(
                    got.map(f64::to_bits),
                    want.map(f64::to_bits),
                    "{a} {b} depth {depth}"
                );
                if let (Point::Kernel(ka), Point::Kernel(kb)) =
                    (Point::at(&y, a, depth), Point::at(&y, b, depth))
                {
                    together += usize::from(ka.lefts.len() / 2 == kb.lefts.len() / 2);
                }
            }
        }
        assert!(together > 500, "{together} pairs summed together");
    }
}
