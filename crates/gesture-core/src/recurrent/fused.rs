//! The element-wise part of a GRU step in one pass per window and gate group, in 256-bit
//! registers where the CPU has AVX2.
//!
//! The plain step adds the input projection and bias to the gates' products in one pass, runs
//! the activation over them in a second, forms `r ⊙ h` in a third, and likewise for the
//! candidate and the new state: each value went through memory (and the SSE2 units our x86-64
//! builds are limited to) three times. Here one pass loads each value once and does the same
//! operations in the same order, each rounded on its own (no fused multiply-add), with the
//! activations of [`super::lanes`]: the same bits, which the tests check against the plain step.

use super::Activation;

/// The fused passes for a direction's activations: a sigmoid or hard sigmoid gate and a tanh
/// candidate, where the CPU has AVX2. Only [`Fused::of`] makes one, so holding one means the
/// CPU has AVX2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Fused {
    gate: Gate,
}

/// The gate activation of [`Fused`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Gate {
    /// `1 / (1 + e^−x)`, as [`super::lanes`] computes it.
    Sigmoid,
    /// `max(0, min(1, α·x + β))`.
    Hard { alpha: f32, beta: f32 },
}

impl Fused {
    /// The fused passes for gate activation `f` and candidate activation `g`, or `None` where
    /// they do not apply (other activations, or no AVX2).
    pub(super) fn of(f: Activation, g: Activation) -> Option<Self> {
        if g != Activation::Tanh || !avx2() {
            return None;
        }
        let gate = match f {
            Activation::Sigmoid => Gate::Sigmoid,
            Activation::HardSigmoid { alpha, beta } => Gate::Hard { alpha, beta },
            _ => return None,
        };
        Some(Self { gate })
    }

    /// One window's gates in place: `zr` (`[2H]`, z then r, the recurrent products) becomes
    /// `f(zr + (x + b))` for the gates' input projections `x` and recurrent biases `b`; with
    /// `rh` given, `rh = r ⊙ h` for the window's state `h` (`[H]` each).
    ///
    /// # Panics
    /// If the lengths do not fit together.
    pub(super) fn gates(
        self,
        zr: &mut [f32],
        x: &[f32],
        b: &[f32],
        h: &[f32],
        rh: Option<&mut [f32]>,
    ) {
        let hid = h.len();
        assert!(
            zr.len() == 2 * hid && x.len() == 2 * hid && b.len() == 2 * hid,
            "gates of {} values for a state of {hid}",
            zr.len()
        );
        assert!(rh.as_ref().is_none_or(|rh| rh.len() == hid));
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `Fused` exists only where the CPU has AVX2 (`Fused::of`); lengths checked.
        unsafe {
            avx::gates(self.gate, zr, x, b, h, rh)
        };
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("no AVX2 here, so no Fused: {zr:?} {x:?} {b:?} {h:?} {rh:?}");
    }

    /// One window's candidate and new state: `c = tanh((x + hh) + b)`, or with the reset gate
    /// `r` given (ONNX's `linear_before_reset`) `c = tanh(x + r·(hh + b))`, then
    /// `h = (1 − z)·c + z·h`, for the candidate's recurrent product `hh`, input projection `x`
    /// and recurrent bias `b` (`[H]` each).
    ///
    /// # Panics
    /// If the lengths differ.
    pub(super) fn update(
        self,
        hh: &[f32],
        x: &[f32],
        b: &[f32],
        r: Option<&[f32]>,
        z: &[f32],
        h: &mut [f32],
    ) {
        let hid = h.len();
        assert!(
            [hh.len(), x.len(), b.len(), z.len()] == [hid; 4] && r.is_none_or(|r| r.len() == hid),
            "candidate of {} values for a state of {hid}",
            hh.len()
        );
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `gates`.
        unsafe {
            avx::update(hh, x, b, r, z, h)
        };
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("no AVX2 here, so no Fused: {hh:?} {x:?} {b:?} {r:?} {z:?} {h:?}");
    }
}

fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::super::lanes::avx::{sigmoid, tanh};
    use super::Gate;
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_loadu_ps, _mm256_max_ps, _mm256_min_ps, _mm256_mul_ps,
        _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps, _mm256_sub_ps,
    };

    /// Eight values from `s` at `i`.
    ///
    /// # Safety
    /// `s` must hold `i + 8` values.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn load(s: &[f32], i: usize) -> __m256 {
        // SAFETY: the caller's bound.
        unsafe { _mm256_loadu_ps(s.as_ptr().add(i)) }
    }

    /// Runs `f` on every eight values of `ins` and `io` (all of one length), storing its
    /// results over `io`; the last partial eight through zero-padded copies.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn eights<const I: usize, const O: usize>(
        ins: [&[f32]; I],
        mut io: [&mut [f32]; O],
        f: impl Fn([__m256; I], [__m256; O]) -> [__m256; O],
    ) {
        let n = io.first().map_or(0, |s| s.len());
        assert!(ins.iter().all(|s| s.len() == n) && io.iter().all(|s| s.len() == n));
        let full = n - n % 8;
        for i in (0..full).step_by(8) {
            // SAFETY: every slice holds `n >= i + 8` values.
            let out = unsafe { f(ins.map(|s| load(s, i)), io.each_ref().map(|s| load(s, i))) };
            for (s, v) in io.iter_mut().zip(out) {
                // SAFETY: as the loads.
                unsafe { _mm256_storeu_ps(s.as_mut_ptr().add(i), v) };
            }
        }
        if full < n {
            let pad = |s: &[f32]| {
                let mut p = [0.0f32; 8];
                p[..n - full].copy_from_slice(&s[full..]);
                p
            };
            let pin = ins.map(pad);
            let mut pio = io.each_ref().map(|s| pad(s));
            // SAFETY: eight values in each padded copy.
            let out = unsafe {
                f(
                    pin.each_ref().map(|p| load(p, 0)),
                    pio.each_ref().map(|p| load(p, 0)),
                )
            };
            for ((s, p), v) in io.iter_mut().zip(&mut pio).zip(out) {
                // SAFETY: eight values in `p`.
                unsafe { _mm256_storeu_ps(p.as_mut_ptr(), v) };
                s[full..].copy_from_slice(&p[..n - full]);
            }
        }
    }

    /// The gate activation, as the plain step's: the sigmoid of [`super::super::lanes`], or
    /// `(α·x + β).clamp(0, 1)` (`max(0, ·)` with zero first, so that a NaN or −0 passes as
    /// `clamp` lets it).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn gate(g: Gate, v: __m256) -> __m256 {
        match g {
            Gate::Sigmoid => sigmoid(v),
            Gate::Hard { alpha, beta } => {
                let y = _mm256_add_ps(
                    _mm256_mul_ps(_mm256_set1_ps(alpha), v),
                    _mm256_set1_ps(beta),
                );
                _mm256_min_ps(_mm256_set1_ps(1.0), _mm256_max_ps(_mm256_setzero_ps(), y))
            }
        }
    }

    /// [`super::Fused::gates`].
    ///
    /// # Safety
    /// The CPU must have AVX2; the lengths as `Fused::gates` checks them.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn gates(
        g: Gate,
        zr: &mut [f32],
        x: &[f32],
        b: &[f32],
        h: &[f32],
        rh: Option<&mut [f32]>,
    ) {
        let hid = h.len();
        let (z, r) = zr.split_at_mut(hid);
        let (xz, xr) = x.split_at(hid);
        let (bz, br) = b.split_at(hid);
        let pre = |v, x, b| gate(g, _mm256_add_ps(v, _mm256_add_ps(x, b)));
        eights([xz, bz], [z], |[x, b], [v]| [pre(v, x, b)]);
        match rh {
            Some(rh) => eights([xr, br, h], [r, rh], |[x, b, h], [v, _]| {
                let r = pre(v, x, b);
                [r, _mm256_mul_ps(r, h)]
            }),
            None => eights([xr, br], [r], |[x, b], [v]| [pre(v, x, b)]),
        }
    }

    /// [`super::Fused::update`].
    ///
    /// # Safety
    /// The CPU must have AVX2; the lengths as `Fused::update` checks them.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn update(
        hh: &[f32],
        x: &[f32],
        b: &[f32],
        r: Option<&[f32]>,
        z: &[f32],
        h: &mut [f32],
    ) {
        let one = _mm256_set1_ps(1.0);
        let new = |c, z, h| {
            let c = tanh(c);
            _mm256_add_ps(_mm256_mul_ps(_mm256_sub_ps(one, z), c), _mm256_mul_ps(z, h))
        };
        match r {
            None => eights([hh, x, b, z], [h], |[v, x, b, z], [h]| {
                [new(_mm256_add_ps(_mm256_add_ps(x, v), b), z, h)]
            }),
            Some(r) => eights([hh, x, b, r, z], [h], |[v, x, b, r, z], [h]| {
                let c = _mm256_add_ps(x, _mm256_mul_ps(r, _mm256_add_ps(v, b)));
                [new(c, z, h)]
            }),
        }
    }
}
