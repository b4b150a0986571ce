//! The BVH writer's numbers: fixed notation with at least nine significant digits.
//!
//! A value is written as `format!("{v:.d$}")` writes it (the exact binary value correctly
//! rounded to `d` decimals, ties to even), `d` set by the value's magnitude, with the trailing
//! zeros trimmed. The standard formatter finds those digits by a general algorithm (Grisu with a
//! Dragon fallback) at about 100 ns a value, which made the text of a minute of motion (300 000
//! values) the slowest part of writing it. Here `|v| · 10^d` is rounded in 128-bit integer
//! arithmetic from the value's mantissa and exponent, which is exact, so the digits are the
//! same; values of 2^52 and more, which no motion has, still go through the standard formatter.
//! The magnitude that sets `d` is counted against powers of ten, and taken from `log10` as
//! before only next to one, where `log10`'s rounding could decide it. The take of
//! `benches/motion.rs` (410 400 values, one thread): 14.5 ms of text, against 40–45 ms for
//! the standard formatter alone in the same run.

use std::io::Write as _;

/// Appends the text of `v`: at least 9 significant digits for |v| ≥ 1e-11, fixed notation,
/// trailing zeros trimmed; "0" for zero, for a value that rounds to zero, and for non-finite
/// values (which the writer rejects before formatting). The text is ASCII.
pub(super) fn push_value(out: &mut Vec<u8>, v: f64) {
    if v == 0.0 || !v.is_finite() {
        out.push(b'0');
        return;
    }
    let decimals = decimals(v.abs());
    match scaled(v.abs(), decimals) {
        Some(q) => push_fixed(out, v < 0.0, q, decimals),
        None => push_formatted(out, v, decimals as usize),
    }
}

/// The decimals a value `a > 0` is written with: `8 − ⌊log10 a⌋`, at least 6 and at most 20,
/// with `⌊log10 a⌋` as the C library's `log10` gives it.
fn decimals(a: f64) -> u32 {
    // ⌊log10 a⌋ clamped to −12..=2 is the number of the boundaries 10^−11..=10^2 at or below a,
    // less 12, wherever a is far enough from a boundary that `log10`'s rounding (within a few
    // 1e−16 of the result) cannot move it across an integer: a relative 1e−9 is far enough.
    const BOUNDARIES: [f64; 14] = [
        1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1e0, 1e1, 1e2,
    ];
    const NEAR: f64 = 1e-9;
    let below = BOUNDARIES.iter().filter(|&&b| b <= a).count();
    let near = |i: usize| {
        BOUNDARIES
            .get(i)
            .is_some_and(|&b| (a - b).abs() <= NEAR * b)
    };
    let magnitude = if near(below) || (below > 0 && near(below - 1)) {
        a.log10().floor() as i32
    } else {
        below as i32 - 12
    };
    (8 - magnitude).clamp(6, 20) as u32
}

/// `10^k` for `k = 0..=20`.
const POWERS_OF_TEN: [u128; 21] = {
    let mut p = [1u128; 21];
    let mut k = 1;
    while k < 21 {
        p[k] = p[k - 1] * 10;
        k += 1;
    }
    p
};

/// `a · 10^decimals` rounded to an integer, ties to even, for a finite `0 < a < 2^52`
/// (`decimals` ≤ 20); `None` for larger `a`.
fn scaled(a: f64, decimals: u32) -> Option<u128> {
    let bits = a.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1 << 52) - 1);
    // a = mantissa · 2^exponent exactly.
    let (mantissa, exponent) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | 1 << 52, biased - 1075)
    };
    if exponent >= 0 {
        return None;
    }
    let shift = exponent.unsigned_abs();
    // mantissa < 2^53 and 10^20 < 2^67: the product is below 2^120.
    let product = u128::from(mantissa) * POWERS_OF_TEN[decimals as usize];
    if shift >= 121 {
        // Below 2^120 ≤ half of 2^shift: rounds to zero.
        return Some(0);
    }
    let whole = product >> shift;
    let rest = product & ((1u128 << shift) - 1);
    let half = 1u128 << (shift - 1);
    Some(if rest > half || (rest == half && whole & 1 == 1) {
        whole + 1
    } else {
        whole
    })
}

/// Appends `±q / 10^decimals` in fixed notation, trailing zeros trimmed ("0" for `q = 0`).
fn push_fixed(out: &mut Vec<u8>, negative: bool, q: u128, decimals: u32) {
    if q == 0 {
        out.push(b'0');
        return;
    }
    // q < 2^52 · 10^20 < 10^36: 36 digits at most, and as many leading zeros as decimals.
    let mut digits = [b'0'; 64];
    // Nearly always a u64, whose divisions by ten the compiler turns into multiplications (a
    // u128 division is a library call).
    let (start, decimals) = match u64::try_from(q) {
        Ok(q) => write_digits(q, decimals as usize, &mut digits),
        Err(_) => write_digits(q, decimals as usize, &mut digits),
    };
    // At least one digit before the point.
    let point = digits.len() - decimals;
    if negative {
        out.push(b'-');
    }
    out.extend_from_slice(&digits[start.min(point - 1)..point]);
    if decimals > 0 {
        out.push(b'.');
        out.extend_from_slice(&digits[point..]);
    }
}

/// Writes the digits of `q / 10^decimals` without its trailing zeros at the end of `digits`;
/// gives where they start and the decimals left.
fn write_digits<T>(mut q: T, mut decimals: usize, digits: &mut [u8]) -> (usize, usize)
where
    T: Copy + PartialEq + From<u8> + std::ops::Rem<Output = T> + std::ops::Div<Output = T>,
    u8: TryFrom<T>,
{
    let (zero, ten) = (T::from(0), T::from(10));
    while decimals > 0 && q % ten == zero {
        q = q / ten;
        decimals -= 1;
    }
    let mut start = digits.len();
    while q != zero {
        start -= 1;
        digits[start] = b'0' + u8::try_from(q % ten).unwrap_or(0);
        q = q / ten;
    }
    (start, decimals)
}

/// The standard formatter's text of `v` to `decimals` places, trailing zeros trimmed.
fn push_formatted(out: &mut Vec<u8>, v: f64, decimals: usize) {
    let from = out.len();
    let _ = write!(out, "{v:.decimals$}");
    if out[from..].contains(&b'.') {
        while out.last() == Some(&b'0') {
            out.pop();
        }
        if out.last() == Some(&b'.') {
            out.pop();
        }
    }
    if &out[from..] == b"-0" {
        out.truncate(from);
        out.push(b'0');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the writer wrote before this module: the standard formatter for every value.
    fn reference(v: f64) -> String {
        if v == 0.0 || !v.is_finite() {
            return "0".into();
        }
        let decimals = (8 - v.abs().log10().floor() as i32).clamp(6, 20) as usize;
        let mut s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.truncate(s.trim_end_matches('0').trim_end_matches('.').len());
        }
        if s == "-0" {
            s = "0".into();
        }
        s
    }

    fn mine(v: f64) -> String {
        let mut s = Vec::new();
        push_value(&mut s, v);
        String::from_utf8(s).expect("ASCII")
    }

    fn check(v: f64) {
        assert_eq!(mine(v), reference(v), "{v:e} (bits {:#x})", v.to_bits());
    }

    /// Deterministic 64-bit values (xorshift).
    fn randoms(n: usize) -> impl Iterator<Item = u64> {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        (0..n).map(move |_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        })
    }

    #[test]
    fn values_of_every_magnitude_are_written_as_the_standard_formatter_writes_them() {
        // Uniform in log scale from 1e-30 to 1e18, both signs: every clamp of the decimals,
        // the fast path and the fallback above 2^52.
        for r in randoms(200_000) {
            let unit = (r >> 11) as f64 / (1u64 << 53) as f64;
            let v = 10f64.powf(-30.0 + 48.0 * unit);
            check(if r & 1 == 1 { -v } else { v });
        }
        // Motion-sized values: degrees and centimetres.
        for r in randoms(100_000) {
            let unit = (r >> 11) as f64 / (1u64 << 53) as f64;
            check(360.0 * unit - 180.0);
        }
        // Arbitrary bit patterns (subnormals, huge values, NaN and infinities among them).
        for r in randoms(50_000) {
            check(f64::from_bits(r));
        }
    }

    #[test]
    fn the_decimals_are_those_log10_gives_near_every_power_of_ten() {
        let by_log10 = |a: f64| (8 - a.log10().floor() as i32).clamp(6, 20) as u32;
        for e in -14..=5 {
            let p = 10f64.powi(e);
            // Steps of 1e-12 relative through the band where log10 is asked, and beyond it.
            for k in -3000..=3000 {
                let a = p * (1.0 + f64::from(k) * 1e-12);
                assert_eq!(decimals(a), by_log10(a), "{a:e}");
            }
            // The last ulps either side of the boundary, and of the band's edges.
            for centre in [p, p * (1.0 - 1e-9), p * (1.0 + 1e-9)] {
                let bits = centre.to_bits();
                for d in 0..64 {
                    for a in [f64::from_bits(bits - d), f64::from_bits(bits + d)] {
                        assert_eq!(decimals(a), by_log10(a), "{a:e}");
                    }
                }
            }
        }
    }

    #[test]
    fn exact_halves_round_to_even_as_the_standard_formatter_does() {
        // v · 10^d is an exact half when v = odd / 2^(d+1) (10^d = 2^d · 5^d); near each
        // power of two such values exist for decimals 6 to 13.
        let mut ties = 0;
        for d in 6..=13u32 {
            let denominator = f64::from(1u32 << (d + 1));
            for odd in (1..200_000u32).step_by(2) {
                let v = f64::from(odd) / denominator;
                let decimals = (8 - v.log10().floor() as i32).clamp(6, 20) as u32;
                if decimals == d {
                    ties += 1;
                    check(v);
                    check(-v);
                    check(f64::from_bits(v.to_bits() + 1));
                    check(f64::from_bits(v.to_bits() - 1));
                }
            }
        }
        assert!(ties > 50_000, "{ties} ties tried");
        assert_eq!(mine(100.507_812_5), "100.507812"); // ...812|5: 2 is even
        assert_eq!(mine(100.523_437_5), "100.523438"); // ...437|5: 7 is odd
    }

    #[test]
    fn edges_are_written_as_the_standard_formatter_writes_them() {
        let mut edges = vec![
            f64::MIN_POSITIVE,
            5e-324,
            1e-300,
            4.9999999e-21,
            5e-21,
            5.0000001e-21,
            1e-11,
            9.99999999999e-12,
            0.1,
            0.3,
            2.0,
            123.456_789_012,
            999.999_999_9,
            999_999.999_999_5,
            2f64.powi(52) - 0.5,
            2f64.powi(52),
            2f64.powi(53),
            1e300,
            f64::MAX,
        ];
        // Either side of every power of ten, where the number of decimals changes.
        for e in -25..=17 {
            let p = 10f64.powi(e);
            edges.extend([
                p,
                f64::from_bits(p.to_bits() - 1),
                f64::from_bits(p.to_bits() + 1),
            ]);
        }
        for v in edges {
            check(v);
            check(-v);
        }
        assert_eq!(mine(-0.0), "0");
        assert_eq!(mine(-1e-30), "0");
        assert_eq!(mine(2.0), "2");
        assert_eq!(mine(-0.25), "-0.25");
        assert_eq!(mine(f64::NAN), "0");
    }
}
