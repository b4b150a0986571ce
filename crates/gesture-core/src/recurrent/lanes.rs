//! The GRU's sigmoid and tanh over slices, eight lanes in one AVX register, giving the bits of
//! the `wide` versions ([`super::simd_sigmoid`], [`super::simd_tanh`]).
//!
//! Our builds target plain x86-64, so `wide::f32x8` runs as two SSE2 halves and its `round` as
//! a convert there and back; perf put the gate activations at 15 % of the paper-size network.
//! Here the same operations, in the same order, run on 256-bit registers when the CPU has AVX2:
//! every multiply and add is rounded on its own as in the SSE2 path (no fused multiply-add), so
//! the values are the same to the bit, which the tests check against `wide` itself. Two steps
//! take a shorter instruction with the same results (a negation by the sign bit, the rounding
//! to an integer in one instruction: see `sigmoid` and `exp`), which shortens each value's
//! chain of dependent steps: the loops are bound by that chain's latency, not by the ports.

/// Applies tanh (`TANH`) or `1 / (1 + e^−x)` in place, as [`super::simd_tanh`] or
/// [`super::simd_sigmoid`] does; false when the CPU has no AVX2 (nothing done).
pub(super) fn apply<const TANH: bool>(xs: &mut [f32]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        unsafe { avx::each::<TANH>(xs) };
        return true;
    }
    let _ = xs;
    false
}

#[cfg(target_arch = "x86_64")]
pub(super) mod avx {
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_castps_si256, _mm256_castsi256_ps, _mm256_div_ps,
        _mm256_loadu_ps, _mm256_max_ps, _mm256_min_ps, _mm256_mul_ps, _mm256_round_ps,
        _mm256_set1_ps, _mm256_slli_epi32, _mm256_storeu_ps, _mm256_sub_ps, _mm256_xor_ps,
        _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEAREST_INT,
    };

    /// tanh (`TANH`) or the sigmoid on each full eight of `xs`, and on the rest through one
    /// padded register.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn each<const TANH: bool>(xs: &mut [f32]) {
        let f = |v| if TANH { tanh(v) } else { sigmoid(v) };
        let mut chunks = xs.chunks_exact_mut(8);
        for c in &mut chunks {
            // SAFETY: eight values at `c`.
            unsafe { _mm256_storeu_ps(c.as_mut_ptr(), f(_mm256_loadu_ps(c.as_ptr()))) };
        }
        let rest = chunks.into_remainder();
        if !rest.is_empty() {
            let mut pad = [0.0f32; 8];
            pad[..rest.len()].copy_from_slice(rest);
            // SAFETY: eight values in `pad`.
            unsafe { _mm256_storeu_ps(pad.as_mut_ptr(), f(_mm256_loadu_ps(pad.as_ptr()))) };
            rest.copy_from_slice(&pad[..rest.len()]);
        }
    }

    /// `1 / (1 + e^−x)` with `x` clamped to ±80 (`max`/`min` as SSE's: a NaN gives the bound).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(in crate::recurrent) fn sigmoid(x: __m256) -> __m256 {
        let c = _mm256_min_ps(
            _mm256_max_ps(x, _mm256_set1_ps(-80.0)),
            _mm256_set1_ps(80.0),
        );
        // −c by its sign bit (one cycle) where `wide` takes 0 − c: they differ only for c = +0,
        // whose e^−0 and e^+0 are both 1 (see `exp`: a zero `x` gives z = +0).
        let e = exp(_mm256_xor_ps(c, _mm256_set1_ps(-0.0)));
        let one = _mm256_set1_ps(1.0);
        _mm256_div_ps(one, _mm256_add_ps(one, e))
    }

    /// `1 − 2 / (e^{2x} + 1)` with `x` clamped to ±40.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(in crate::recurrent) fn tanh(x: __m256) -> __m256 {
        let c = _mm256_min_ps(
            _mm256_max_ps(x, _mm256_set1_ps(-40.0)),
            _mm256_set1_ps(40.0),
        );
        let e = exp(_mm256_mul_ps(c, _mm256_set1_ps(2.0)));
        let one = _mm256_set1_ps(1.0);
        _mm256_sub_ps(
            one,
            _mm256_div_ps(_mm256_set1_ps(2.0), _mm256_add_ps(e, one)),
        )
    }

    /// `wide`'s `f32x8::exp` as its SSE2 halves compute it, for `v` within ±80 (both callers
    /// clamp their argument there): `e^v = 2^r · e^x` with `r = round(v·log2 e)` and
    /// `x = v − r·ln 2` in two parts, `e^x` by a degree-7 polynomial.
    ///
    /// In that range `wide`'s guards change nothing, so they are left out: its rounding (a
    /// convert to integers and back, the value itself where the convert overflowed) cannot
    /// overflow for |v·log2 e| < 116, and its result is kept unmasked, as it is for finite
    /// |v| < 87.3. They were a third of the operations here.
    ///
    /// The convert and back is one rounding instruction here (to nearest, ties to even, as the
    /// convert rounds by default): the same `r`, except −0 where the convert gives +0 (for
    /// `v·log2 e` in (−0.5, −0]), which changes no result: `r·ln 2` is then ±0, so `x` is `v`
    /// unless `v` is ±0, and then only the sign of a zero `x`, which the last `z·x² + x`
    /// (`+0 + ±0`) drops; `2^r` is read from `r + 2²³ + 127`, the same for ±0. The tests
    /// compare every result with `wide`'s.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn exp(v: __m256) -> __m256 {
        let mul = |a, b| _mm256_mul_ps(a, b);
        let add = |a, b| _mm256_add_ps(a, b);
        let c = |v: f32| _mm256_set1_ps(v);
        let r = _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(mul(
            v,
            c(std::f32::consts::LOG2_E),
        ));
        let x = _mm256_sub_ps(v, mul(r, c(0.693_359_4)));
        let x = _mm256_sub_ps(x, mul(r, c(-2.121_944_4e-4)));
        // polynomial_5: c3·x + c2, then (c5·x + c4)·x⁴ + (c1·x + c0), then one times x² plus the
        // other.
        let x2 = mul(x, x);
        let x4 = mul(x2, x2);
        let p32 = add(mul(c(1.0 / 120.0), x), c(1.0 / 24.0));
        let p54 = add(mul(c(1.0 / 5040.0), x), c(1.0 / 720.0));
        let p10 = add(mul(c(1.0 / 6.0), x), c(1.0 / 2.0));
        let z = add(mul(p32, x2), add(mul(p54, x4), p10));
        let z = add(mul(z, x2), x);
        // 2^r from the exponent bits.
        let a = add(r, c(127.0 + 8_388_608.0));
        let n2 = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_castps_si256(a)));
        mul(add(z, c(1.0)), n2)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{simd_sigmoid, simd_tanh};
    use wide::f32x8;

    /// Values across the activations' whole range and beyond, with the special ones.
    fn inputs() -> Vec<f32> {
        let mut v: Vec<f32> = (-200_000..=200_000).map(|i| i as f32 * 1e-3).collect();
        let mut s = 0x1234_5678_u32;
        for _ in 0..200_000 {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            v.push(f32::from_bits(s)); // any bit pattern: NaNs, infinities, subnormals
        }
        v.extend([
            0.0,
            -0.0,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
            f32::MAX,
            f32::MIN,
            40.0,
            -40.0,
            80.0,
            -80.0,
            87.3,
            -87.3,
            1e-30,
        ]);
        v.push(0.5); // a remainder of length not a multiple of eight
        v
    }

    fn by_wide(xs: &[f32], f: fn(f32x8) -> f32x8) -> Vec<f32> {
        let mut out = xs.to_vec();
        for c in out.chunks_mut(8) {
            let mut pad = [0.0f32; 8];
            pad[..c.len()].copy_from_slice(c);
            let n = c.len();
            c.copy_from_slice(&f(f32x8::from(pad)).to_array()[..n]);
        }
        out
    }

    #[test]
    fn the_avx_lanes_give_the_bits_of_wide() {
        let xs = inputs();
        for (name, ours, theirs) in [
            (
                "sigmoid",
                super::apply::<false> as fn(&mut [f32]) -> bool,
                simd_sigmoid as fn(_) -> _,
            ),
            ("tanh", super::apply::<true>, simd_tanh),
        ] {
            let want = by_wide(&xs, theirs);
            let mut got = xs.clone();
            if !ours(&mut got) {
                eprintln!("no AVX2 on this CPU: {name} takes the wide path");
                continue;
            }
            for ((x, g), w) in xs.iter().zip(&got).zip(&want) {
                assert_eq!(g.to_bits(), w.to_bits(), "{name}({x:e}): {g:e} vs {w:e}");
            }
        }
    }
}
