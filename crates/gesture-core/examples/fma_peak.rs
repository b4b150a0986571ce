//! The single-core f32 peak of this machine: ten independent chains of 8-lane fused
//! multiply-adds (AVX2 + FMA), enough to keep every FMA unit busy. The runtime benchmarks compare
//! against it (docs/benchmarks.md): the paper-size GRU's 48 MFLOP per output frame cannot take
//! less than 48 MFLOP / peak.
//!   cargo run --release -p gesture-core --example fma_peak

use std::time::Instant;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn chains(iters: u64) -> f32 {
    use std::arch::x86_64::*;
    let mut acc = [_mm256_setzero_ps(); 10];
    for (i, a) in acc.iter_mut().enumerate() {
        *a = _mm256_set1_ps(i as f32);
    }
    let (b, c) = (_mm256_set1_ps(0.999_999), _mm256_set1_ps(1e-7));
    for _ in 0..iters {
        for a in acc.iter_mut() {
            *a = _mm256_fmadd_ps(*a, b, c);
        }
    }
    let mut out = [0f32; 8];
    let mut sum = 0.0;
    for a in acc {
        _mm256_storeu_ps(out.as_mut_ptr(), a);
        sum += out[0];
    }
    sum
}

fn main() {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        let iters = 200_000_000u64;
        let t = Instant::now();
        // SAFETY: the CPU has AVX2 and FMA (checked above).
        let sum = unsafe { chains(iters) };
        let s = t.elapsed().as_secs_f64();
        let flops = iters as f64 * 10.0 * 8.0 * 2.0;
        println!(
            "single-core f32 FMA peak: {:.1} GFLOP/s ({s:.3} s, checksum {sum:.3})",
            flops / s / 1e9
        );
        println!(
            "floor for 48 MFLOP per output frame at that peak: {:.2} ms",
            48e6 / (flops / s) * 1e3
        );
        return;
    }
    println!("no AVX2 + FMA on this CPU");
}
