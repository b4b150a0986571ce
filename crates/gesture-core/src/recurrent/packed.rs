//! The GRU step's products against recurrent weights packed once, when the layer is made.
//!
//! matrixmultiply (ndarray's GEMM) packs both operands into fresh buffers on every call; for
//! the GRU's 61 steps per window the weights are the same every time, and perf of the paper-size
//! network put the packing at 7.8 % of its time and the page faults of its buffers at ≈ 8 %.
//! Here the weights `[K, N]` are laid out once in panels of [`NR`] columns, and each product
//! reads the hidden states where they lie, a few rows at a time, into registers: a 6 × 16 tile of
//! accumulators per panel (12 of the 16 AVX registers), every sum over `k` in order.

use ndarray::ArrayView2;

/// Columns of a panel: two 8-lane registers.
pub(crate) const NR: usize = 16;
/// Rows of `a` whose products are accumulated together in registers.
const MR: usize = 6;
/// Rows of `a` taken through all the panels before the next rows: 64 rows of 256 values are
/// 64 KiB, which stay in the L2 cache while each 16 KiB panel stays in L1.
const MC: usize = 64;

/// A `[K, N]` matrix laid out for [`Packed::product`]: panel `p` holds columns
/// `p·NR .. p·NR + NR` of every row in turn, the last panel padded with zeros.
#[derive(Debug, Clone)]
pub(crate) struct Packed {
    k: usize,
    n: usize,
    data: Vec<f32>,
}

impl Packed {
    /// Packs `b` `[K, N]`.
    pub(crate) fn new(b: ArrayView2<f32>) -> Self {
        let (k, n) = b.dim();
        let panels = n.div_ceil(NR);
        let mut data = vec![0.0; panels * k * NR];
        for (p, panel) in data.chunks_exact_mut(k * NR).enumerate() {
            for (row, dst) in panel.chunks_exact_mut(NR).enumerate() {
                for (c, d) in dst.iter_mut().enumerate() {
                    if let Some(&v) = b.get((row, p * NR + c)) {
                        *d = v;
                    }
                }
            }
        }
        Self { k, n, data }
    }

    /// `out = a · b` for `a` `[M, K]` and `out` `[M, N]`, both rows after rows.
    ///
    /// # Panics
    /// If the lengths of `a` and `out` are not multiples of `K` and `N` of the same `M`.
    pub(crate) fn product(&self, a: &[f32], out: &mut [f32]) {
        let m = a.len() / self.k.max(1);
        assert!(
            a.len() == m * self.k && out.len() == m * self.n,
            "product of [{}, {}] by [{}, {}] into {} values",
            m,
            self.k,
            self.k,
            self.n,
            out.len()
        );
        if self.k == 0 {
            out.fill(0.0);
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features the function is compiled for, and the lengths
            // were checked above.
            unsafe { fma::product(self, a, out, m) };
            return;
        }
        self.product_plain(a, out, m);
    }

    /// The same sums in the same order, one value at a time (machines without AVX2 and FMA).
    fn product_plain(&self, a: &[f32], out: &mut [f32], m: usize) {
        let (k, n) = (self.k, self.n);
        for (p, panel) in self.data.chunks_exact(k * NR).enumerate() {
            let cols = NR.min(n - p * NR);
            for i in 0..m {
                let row = &a[i * k..(i + 1) * k];
                let mut acc = [0.0f32; NR];
                for (&s, w) in row.iter().zip(panel.chunks_exact(NR)) {
                    for (o, &w) in acc.iter_mut().zip(w) {
                        *o = s.mul_add(w, *o);
                    }
                }
                out[i * n + p * NR..i * n + p * NR + cols].copy_from_slice(&acc[..cols]);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod fma {
    use super::{Packed, MC, MR, NR};
    use std::arch::x86_64::{
        __m256, _mm256_broadcast_ss, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_setzero_ps,
        _mm256_storeu_ps,
    };

    /// [`Packed::product`] with 8-lane fused multiply-adds.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA; `a` must hold `m·K` values and `out` `m·N`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn product(b: &Packed, a: &[f32], out: &mut [f32], m: usize) {
        let (k, n) = (b.k, b.n);
        for r0 in (0..m).step_by(MC) {
            let r1 = (r0 + MC).min(m);
            for (p, panel) in b.data.chunks_exact(k * NR).enumerate() {
                let cols = NR.min(n - p * NR);
                let mut i = r0;
                while i < r1 {
                    let rows = MR.min(r1 - i);
                    let a = a[i * k..(i + rows) * k].as_ptr();
                    let o = &mut out[i * n + p * NR..];
                    // SAFETY: `a` holds `rows` rows of `k` values, the panel `k` rows of NR,
                    // and `o` reaches `cols` columns into row `rows − 1` (checked by the
                    // slice below it in `store`).
                    unsafe {
                        match rows {
                            6 => tile::<6>(a, k, panel.as_ptr(), o, n, cols),
                            5 => tile::<5>(a, k, panel.as_ptr(), o, n, cols),
                            4 => tile::<4>(a, k, panel.as_ptr(), o, n, cols),
                            3 => tile::<3>(a, k, panel.as_ptr(), o, n, cols),
                            2 => tile::<2>(a, k, panel.as_ptr(), o, n, cols),
                            _ => tile::<1>(a, k, panel.as_ptr(), o, n, cols),
                        }
                    }
                    i += rows;
                }
            }
        }
    }

    /// `R` rows of `a` (row stride `k`) times one panel, into the first `cols` columns of `R`
    /// rows of `o` (row stride `n`).
    ///
    /// # Safety
    /// AVX2 and FMA; `a` readable for `R·k` values, `panel` for `k·NR`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tile<const R: usize>(
        a: *const f32,
        k: usize,
        panel: *const f32,
        o: &mut [f32],
        n: usize,
        cols: usize,
    ) {
        // SAFETY (whole body): the caller's bounds; every offset below is within them.
        unsafe {
            let mut lo: [__m256; R] = [_mm256_setzero_ps(); R];
            let mut hi: [__m256; R] = [_mm256_setzero_ps(); R];
            for kk in 0..k {
                let w = panel.add(kk * NR);
                let b0 = _mm256_loadu_ps(w);
                let b1 = _mm256_loadu_ps(w.add(8));
                for i in 0..R {
                    let s = _mm256_broadcast_ss(&*a.add(i * k + kk));
                    lo[i] = _mm256_fmadd_ps(s, b0, lo[i]);
                    hi[i] = _mm256_fmadd_ps(s, b1, hi[i]);
                }
            }
            let mut tmp = [0.0f32; NR];
            for i in 0..R {
                let dst = &mut o[i * n..i * n + cols];
                if cols == NR {
                    _mm256_storeu_ps(dst.as_mut_ptr(), lo[i]);
                    _mm256_storeu_ps(dst.as_mut_ptr().add(8), hi[i]);
                } else {
                    _mm256_storeu_ps(tmp.as_mut_ptr(), lo[i]);
                    _mm256_storeu_ps(tmp.as_mut_ptr().add(8), hi[i]);
                    dst.copy_from_slice(&tmp[..cols]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn pseudo(n: usize, m: usize, seed: u32) -> Array2<f32> {
        let mut s = seed;
        Array2::from_shape_fn((n, m), |_| {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (s >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        })
    }

    /// Every shape class: rows a multiple of 6 or not, more than one row block, columns a
    /// multiple of 16 or not, against sums in f64.
    #[test]
    fn products_equal_the_sums() {
        for (m, k, n) in [
            (1, 1, 1),
            (7, 5, 16),
            (13, 33, 40),
            (130, 64, 48),
            (6, 256, 512),
        ] {
            let a = pseudo(m, k, 1);
            let b = pseudo(k, n, 2);
            let packed = Packed::new(b.view());
            let mut got = vec![f32::NAN; m * n];
            packed.product(a.as_slice().expect("standard"), &mut got);
            let mut plain = vec![f32::NAN; m * n];
            packed.product_plain(a.as_slice().expect("standard"), &mut plain, m);
            for i in 0..m {
                for j in 0..n {
                    let want: f64 = (0..k).map(|t| a[[i, t]] as f64 * b[[t, j]] as f64).sum();
                    let g = got[i * n + j];
                    assert!(
                        (g as f64 - want).abs() < 1e-5 * (k as f64).sqrt(),
                        "[{m}, {k}, {n}] at ({i}, {j}): {g} vs {want}"
                    );
                    // Both paths fuse each multiply-add and sum over k in order: the same bits.
                    assert_eq!(g.to_bits(), plain[i * n + j].to_bits(), "({i}, {j})");
                }
            }
        }
    }

    #[test]
    fn mismatched_lengths_are_caught() {
        let packed = Packed::new(pseudo(4, 3, 3).view());
        let r = std::panic::catch_unwind(|| {
            let mut out = vec![0.0; 6];
            packed.product(&[0.0; 7], &mut out);
        });
        assert!(r.is_err());
    }
}
