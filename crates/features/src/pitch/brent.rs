//! Brent's method (golden sections and parabolic steps) for the maximum of a function on an
//! interval, as a search that asks for one value at a time, so that the caller can evaluate the
//! points of several independent searches together.

/// √ε for ε = 2⁻⁵³, the unit roundoff of f64 (Praat's `NUMfpp -> eps`, LAPACK's "Epsilon").
const SQRT_EPSILON: f64 = 1.053_671_212_772_350_9e-8;

/// (3 − √5) / 2, the golden section's step.
const GOLDEN: f64 = 0.381_966_011_250_105_1;

/// Steps after the first point.
const MAX_ITERATIONS: usize = 100;

/// One search for the maximum of a function on `[a, b]` with Brent's method, stopping at Praat's
/// precision (`NUMminimize_brent`): once the best point `x` lies within `2 t` of both ends of the
/// bracket, `t = √ε |x| + tol / 3`, and no step is shorter than `t`. The relative part makes the
/// precision depend on where the abscissa's zero lies: Praat measures a pitch candidate's lag in
/// 1-based positions of the autocorrelation.
///
/// [`Search::point`] names the abscissa whose value the search needs next and
/// [`Search::report`] hands that value in, until there is no point left; [`Search::best`] is
/// then the maximum found. The function is minimised as its negative, as Praat does.
#[derive(Debug, Clone)]
pub(super) struct Search {
    tol: f64,
    lo: f64,
    hi: f64,
    /// The best point so far, the second best, and the one before it, with their values
    /// (negated).
    x: f64,
    w: f64,
    v: f64,
    gx: f64,
    gw: f64,
    gv: f64,
    /// The last step taken, and the one before it.
    step: f64,
    prev_step: f64,
    /// Whether the first point's value is still awaited.
    first: bool,
    /// Steps taken after the first point.
    iterations: usize,
    /// The point whose value is awaited.
    pending: Option<f64>,
}

impl Search {
    /// A search on the interval between `a` and `b`, to the precision of `tol`.
    pub fn new(a: f64, b: f64, tol: f64) -> Self {
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        let x = lo + GOLDEN * (hi - lo);
        Self {
            tol,
            lo,
            hi,
            x,
            w: x,
            v: x,
            gx: f64::NAN,
            gw: f64::NAN,
            gv: f64::NAN,
            step: 0.0,
            prev_step: 0.0,
            first: true,
            iterations: 0,
            pending: Some(x),
        }
    }

    /// The point whose value the search needs, or `None` once it has finished.
    pub fn point(&self) -> Option<f64> {
        self.pending
    }

    /// Hands in the function's value at [`Search::point`].
    pub fn report(&mut self, value: f64) {
        let Some(u) = self.pending else {
            return;
        };
        let gu = -value;
        if self.first {
            (self.gx, self.gw, self.gv) = (gu, gu, gu);
            self.first = false;
        } else {
            self.update(u, gu);
            self.iterations += 1;
        }
        self.pending = self.next_point();
    }

    /// The best point found and the function's value there.
    pub fn best(&self) -> (f64, f64) {
        (self.x, -self.gx)
    }

    /// The bracket and the three best points after the value `gu` at `u`.
    fn update(&mut self, u: f64, gu: f64) {
        if gu <= self.gx {
            if u >= self.x {
                self.lo = self.x;
            } else {
                self.hi = self.x;
            }
            (self.v, self.gv) = (self.w, self.gw);
            (self.w, self.gw) = (self.x, self.gx);
            (self.x, self.gx) = (u, gu);
        } else {
            if u < self.x {
                self.lo = u;
            } else {
                self.hi = u;
            }
            if gu <= self.gw || self.w == self.x {
                (self.v, self.gv) = (self.w, self.gw);
                (self.w, self.gw) = (u, gu);
            } else if gu <= self.gv || self.v == self.x || self.v == self.w {
                (self.v, self.gv) = (u, gu);
            }
        }
    }

    /// The next point to try, or `None` when the search is done.
    fn next_point(&mut self) -> Option<f64> {
        if self.iterations >= MAX_ITERATIONS {
            return None;
        }
        let (lo, hi, x) = (self.lo, self.hi, self.x);
        let mid = 0.5 * (lo + hi);
        let tol1 = SQRT_EPSILON * x.abs() + self.tol / 3.0;
        let tol2 = 2.0 * tol1;
        if (x - mid).abs() <= tol2 - 0.5 * (hi - lo) {
            return None;
        }
        let mut golden = true;
        if self.prev_step.abs() > tol1 {
            // Parabola through (v, gv), (w, gw), (x, gx).
            let (w, v, gx, gw, gv) = (self.w, self.v, self.gx, self.gw, self.gv);
            let r = (x - w) * (gx - gv);
            let q0 = (x - v) * (gx - gw);
            let mut p = (x - v) * q0 - (x - w) * r;
            let mut q = 2.0 * (q0 - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let older = self.prev_step;
            self.prev_step = self.step;
            if p.abs() < (0.5 * q * older).abs() && p > q * (lo - x) && p < q * (hi - x) {
                self.step = p / q;
                let u = x + self.step;
                if u - lo < tol2 || hi - u < tol2 {
                    self.step = tol1.copysign(mid - x);
                }
                golden = false;
            }
        }
        if golden {
            self.prev_step = if x >= mid { lo - x } else { hi - x };
            self.step = GOLDEN * self.prev_step;
        }
        Some(if self.step.abs() >= tol1 {
            x + self.step
        } else {
            x + tol1.copysign(self.step)
        })
    }
}

/// Runs every search to its end, two at a time: `two` gives the function's values at a pair of
/// points (from two searches), `one` at a point alone. A search gets the values it asks for in its
/// own order, whatever the other does, so each ends where it ends run alone.
pub(super) fn run_in_pairs(
    searches: &mut [Search],
    one: impl Fn(f64) -> f64,
    two: impl Fn([f64; 2]) -> [f64; 2],
) {
    let mut next = 0;
    let mut running: [Option<usize>; 2] = [None, None];
    loop {
        for slot in &mut running {
            if slot.is_some_and(|i| searches[i].point().is_some()) {
                continue;
            }
            *slot = None;
            while next < searches.len() && slot.is_none() {
                if searches[next].point().is_some() {
                    *slot = Some(next);
                }
                next += 1;
            }
        }
        match running.map(|s| s.and_then(|i| Some((i, searches[i].point()?)))) {
            [Some((a, pa)), Some((b, pb))] => {
                let [fa, fb] = two([pa, pb]);
                searches[a].report(fa);
                searches[b].report(fb);
            }
            [Some((i, p)), None] | [None, Some((i, p))] => searches[i].report(one(p)),
            [None, None] => return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brent's method as one loop that calls `f` (the form this module's searches were made
    /// from), with every point it evaluates.
    fn maximise_in_a_loop(
        f: impl Fn(f64) -> f64,
        a: f64,
        b: f64,
        tol: f64,
    ) -> (f64, f64, Vec<f64>) {
        let mut asked = Vec::new();
        let mut g = |x: f64| {
            asked.push(x);
            -f(x)
        };
        let (mut lo, mut hi) = if a < b { (a, b) } else { (b, a) };
        let mut x = lo + GOLDEN * (hi - lo);
        let (mut w, mut v) = (x, x);
        let mut gx = g(x);
        let (mut gw, mut gv) = (gx, gx);
        let (mut step, mut prev_step) = (0.0f64, 0.0f64);
        for _ in 0..MAX_ITERATIONS {
            let mid = 0.5 * (lo + hi);
            let tol1 = SQRT_EPSILON * x.abs() + tol / 3.0;
            let tol2 = 2.0 * tol1;
            if (x - mid).abs() <= tol2 - 0.5 * (hi - lo) {
                break;
            }
            let mut golden = true;
            if prev_step.abs() > tol1 {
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
        (x, -gx, asked)
    }

    /// A function to maximise, its interval's ends and the precision asked.
    type Case = (Box<dyn Fn(f64) -> f64>, f64, f64, f64);

    /// Functions of all the kinds a search meets: smooth peaks (parabolic steps), a kink, a
    /// flat top and a staircase (golden sections, equal values), a peak at an end, one that
    /// never settles within the steps allowed, and NaN.
    fn functions() -> Vec<Case> {
        vec![
            (
                Box::new(|x: f64| 3.0 - (x - 1.234_567).powi(2)),
                0.0,
                2.0,
                1e-10,
            ),
            (
                Box::new(|x: f64| (x * 0.7).cos() * (-0.1 * x).exp()),
                300.0,
                302.0,
                1e-10,
            ),
            (Box::new(|x: f64| -(x - 0.3).abs()), 2.0, -1.0, 1e-10),
            (
                Box::new(|x: f64| if x < 5.5 { 1.0 } else { 0.0 }),
                5.0,
                7.0,
                1e-10,
            ),
            (
                Box::new(|x: f64| -(4.0 * (x - 0.45).abs()).floor()),
                0.0,
                3.0,
                1e-10,
            ),
            (
                Box::new(|x: f64| -(x - 0.8).abs().max(0.3).powi(2)),
                0.0,
                3.0,
                1e-10,
            ),
            (
                Box::new(|x: f64| ((x - 2.2).powi(2) * 8.0).round() * -0.125),
                0.0,
                3.0,
                1e-10,
            ),
            (Box::new(|x: f64| x), 10.0, 12.0, 1e-10),
            (Box::new(|x: f64| (1e3 * x).sin()), 0.0, 2.0, 0.0),
            (Box::new(|_| f64::NAN), 1.0, 3.0, 1e-10),
        ]
    }

    #[test]
    fn a_search_asks_for_the_points_of_the_loop_and_ends_where_it_does() {
        for (k, (f, a, b, tol)) in functions().into_iter().enumerate() {
            let (x, fx, asked) = maximise_in_a_loop(&f, a, b, tol);
            let mut search = Search::new(a, b, tol);
            let mut points = Vec::new();
            while let Some(u) = search.point() {
                points.push(u);
                search.report(f(u));
            }
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&points), bits(&asked), "function {k}: the points");
            let (sx, sfx) = search.best();
            assert_eq!(
                bits(&[sx, sfx]),
                bits(&[x, fx]),
                "function {k}: the best point"
            );
        }
        let (x, fx) = {
            let mut s = Search::new(0.0, 2.0, 1e-10);
            while let Some(u) = s.point() {
                s.report(3.0 - (u - 1.234_567).powi(2));
            }
            s.best()
        };
        assert!(
            (x - 1.234_567).abs() < 1e-7 && (fx - 3.0).abs() < 1e-12,
            "{x} {fx}"
        );
    }

    #[test]
    fn searches_run_in_pairs_end_where_they_end_alone() {
        // Searches of different lengths, so that a pair breaks up and a freed slot takes the
        // next search; two already ended before they are run. Search k runs on its function
        // moved by 1000 k, so that the point says which search asked for it.
        let fs = functions();
        let moved = |k: usize| {
            let (f, a, b, tol) = &fs[k];
            let at = 1000.0 * k as f64;
            (move |x: f64| f(x - at), a + at, b + at, *tol)
        };
        let mut ended = Search::new(0.5, 2.0, 1e-10);
        while let Some(u) = ended.point() {
            ended.report(-u * u);
        }
        let mut searches: Vec<Search> = (0..fs.len())
            .map(|k| {
                let (_, a, b, tol) = moved(k);
                Search::new(a, b, tol)
            })
            .collect();
        searches.insert(2, ended.clone());
        searches.push(ended.clone());
        let value = |p: f64| {
            let k = ((p + 500.0) / 1000.0).floor() as usize;
            moved(k).0(p)
        };
        let pairs = std::cell::Cell::new(0);
        run_in_pairs(&mut searches, value, |p| {
            pairs.set(pairs.get() + 1);
            p.map(value)
        });
        assert!(pairs.get() > 20, "{} pairs", pairs.get());
        let mut which: Vec<Option<usize>> = (0..fs.len()).map(Some).collect();
        which.insert(2, None);
        which.push(None);
        for (s, k) in searches.iter().zip(&which) {
            assert!(s.point().is_none());
            let (x, fx) = s.best();
            let (wx, wfx) = match *k {
                Some(k) => {
                    let (f, a, b, tol) = moved(k);
                    let (x, fx, _) = maximise_in_a_loop(f, a, b, tol);
                    (x, fx)
                }
                None => ended.best(),
            };
            assert_eq!(
                [x.to_bits(), fx.to_bits()],
                [wx.to_bits(), wfx.to_bits()],
                "{k:?}"
            );
        }
    }
}
