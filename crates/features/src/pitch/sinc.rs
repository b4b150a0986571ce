//! Band-limited interpolation of a sampled function and the search for its maximum.
//!
//! The pitch candidates' lags and strengths are refined by interpolating the autocorrelation with
//! a sinc kernel tapered by a raised cosine (Boersma 1993, eq. 22) and maximising it with Brent's
//! method, which needs no derivative.

use std::f64::consts::PI;

/// Interpolates `y` (samples at integer positions 0, 1, …) at real position `x` with a windowed
/// sinc reaching `depth` samples to each side (fewer near the ends of `y`).
///
/// At an integer position the sample itself is returned; outside `[0, len − 1]` the nearest end
/// sample. The kernel at distance `d` is `sinc(π d) · ½ (1 + cos(π d / w))`, with `w` the distance
/// from `x` to one past the farthest sample used on that side.
pub(super) fn interpolate(y: &[f64], x: f64, depth: usize) -> f64 {
    let n = y.len();
    if n == 0 {
        return f64::NAN;
    }
    if x >= (n - 1) as f64 {
        return y[n - 1];
    }
    if x <= 0.0 {
        return y[0];
    }
    let left_mid = x.floor();
    let ml = left_mid as usize;
    if x == left_mid {
        return y[ml];
    }
    let mr = ml + 1;
    let depth = depth.min(mr).min(n - 1 - ml);
    match depth {
        0 => return y[(x + 0.5).floor() as usize],
        1 => return y[ml] + (x - left_mid) * (y[mr] - y[ml]),
        _ => {}
    }
    let first = mr - depth; // farthest sample on the left
    let last = ml + depth; // farthest sample on the right

    // Both sides hold `depth` samples: the left ones ml, ml − 1, … at distances x − ml + k, the
    // right ones mr, mr + 1, … at mr − x + k. The two sums run side by side (independent
    // recurrences), with sines and cosines stepped by rotation instead of evaluated per sample.
    let mut l = Side::new(x - left_mid, x - first as f64 + 1.0);
    let mut r = Side::new(mr as f64 - x, last as f64 - x + 1.0);
    let mut sum_left = 0.0;
    let mut sum_right = 0.0;
    for (&vl, &vr) in y[first..=ml].iter().rev().zip(&y[mr..=last]) {
        sum_left += vl * l.weight();
        sum_right += vr * r.weight();
        l.advance();
        r.advance();
    }
    sum_left + sum_right
}

/// The kernel's state along one side: distance `a = π d`, `½ sin a`, and the taper's phase.
struct Side {
    a: f64,
    half_sin_a: f64,
    taper_sin: f64,
    taper_cos: f64,
    step_sin: f64,
    step_cos: f64,
}

impl Side {
    /// Starts at distance `dist0` with a taper of half-length `width`.
    fn new(dist0: f64, width: f64) -> Self {
        let a = PI * dist0;
        let (taper_sin, taper_cos) = (a / width).sin_cos();
        let (step_sin, step_cos) = (PI / width).sin_cos();
        Self {
            a,
            half_sin_a: 0.5 * a.sin(),
            taper_sin,
            taper_cos,
            step_sin,
            step_cos,
        }
    }

    /// Kernel value at the current distance: `sinc(a) · ½ (1 + cos(a / width))`.
    fn weight(&self) -> f64 {
        self.half_sin_a / self.a * (1.0 + self.taper_cos)
    }

    /// Moves one sample farther out.
    fn advance(&mut self) {
        self.a += PI;
        self.half_sin_a = -self.half_sin_a;
        let c = self.taper_cos * self.step_cos - self.taper_sin * self.step_sin;
        self.taper_sin = self.taper_sin * self.step_cos + self.taper_cos * self.step_sin;
        self.taper_cos = c;
    }
}

/// Maximises `f` on `[a, b]` with Brent's method (golden sections and parabolic steps) until the
/// bracket is narrower than about `tol` relative to the abscissa. Returns `(x, f(x))`.
pub(super) fn maximise(f: impl Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> (f64, f64) {
    const GOLDEN: f64 = 0.381_966_011_250_105_1; // (3 − √5) / 2
    const MAX_ITERATIONS: usize = 100;
    let g = |x: f64| -f(x);
    let (mut lo, mut hi) = if a < b { (a, b) } else { (b, a) };
    let mut x = lo + GOLDEN * (hi - lo);
    let (mut w, mut v) = (x, x);
    let mut gx = g(x);
    let (mut gw, mut gv) = (gx, gx);
    let mut step = 0.0f64; // the last step taken
    let mut prev_step = 0.0f64; // the step before it
    for _ in 0..MAX_ITERATIONS {
        let mid = 0.5 * (lo + hi);
        let tol1 = tol * x.abs() + 1e-14;
        let tol2 = 2.0 * tol1;
        if (x - mid).abs() <= tol2 - 0.5 * (hi - lo) {
            break;
        }
        let mut golden = true;
        if prev_step.abs() > tol1 {
            // Parabola through (v, gv), (w, gw), (x, gx).
            let r = (x - w) * (gx - gv);
            let q0 = (x - v) * (gx - gw);
            let mut p = (x - v) * q0 - (x - w) * r;
            let mut q = 2.0 * (q0 - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let older = prev_step;
            prev_step = step;
            if p.abs() < (0.5 * q * older).abs() && p > q * (lo - x) && p < q * (hi - x) {
                step = p / q;
                let u = x + step;
                if u - lo < tol2 || hi - u < tol2 {
                    step = tol1.copysign(mid - x);
                }
                golden = false;
            }
        }
        if golden {
            prev_step = if x >= mid { lo - x } else { hi - x };
            step = GOLDEN * prev_step;
        }
        let u = if step.abs() >= tol1 {
            x + step
        } else {
            x + tol1.copysign(step)
        };
        let gu = g(u);
        if gu <= gx {
            if u >= x {
                lo = x;
            } else {
                hi = x;
            }
            (v, gv) = (w, gw);
            (w, gw) = (x, gx);
            (x, gx) = (u, gu);
        } else {
            if u < x {
                lo = u;
            } else {
                hi = u;
            }
            if gu <= gw || w == x {
                (v, gv) = (w, gw);
                (w, gw) = (u, gu);
            } else if gu <= gv || v == x || v == w {
                (v, gv) = (u, gu);
            }
        }
    }
    (x, -gx)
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

    #[test]
    fn brent_finds_a_parabola_top() {
        let (x, fx) = maximise(|x| 3.0 - (x - 1.234_567).powi(2), 0.0, 2.0, 1e-10);
        assert!((x - 1.234_567).abs() < 1e-7, "{x}");
        assert!((fx - 3.0).abs() < 1e-12);
    }
}
