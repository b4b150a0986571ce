//! Our own GRU kernel, batched across many sequences (the overlapping context windows of one
//! recording). It honours ONNX's gate activations (HardSigmoid for Keras models) and
//! `linear_before_reset`, which tract 0.23 ignores (sonos/tract issue 2751), and lets the
//! frame-wise input projection `W·x + Wb` be computed once per frame instead of once per window.

use ndarray::{linalg::general_mat_mul, s, Array1, Array2, ArrayView2};
use rayon::prelude::*;
use wide::f32x8;

mod fused;
mod lanes;
mod packed;
use fused::Fused;
use packed::Packed;

/// A gate activation of the ONNX recurrent operators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Activation {
    /// `1 / (1 + e^−x)`.
    Sigmoid,
    /// `tanh(x)`.
    Tanh,
    /// `max(0, min(1, α·x + β))`.
    HardSigmoid {
        /// Slope α.
        alpha: f32,
        /// Offset β.
        beta: f32,
    },
    /// `max(0, x)`.
    Relu,
}

impl Activation {
    /// Parses an ONNX activation name, taking its α/β from `params` when it has any.
    pub(crate) fn from_onnx(name: &str, params: &mut impl Iterator<Item = f32>) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "sigmoid" => Some(Activation::Sigmoid),
            "tanh" => Some(Activation::Tanh),
            "relu" => Some(Activation::Relu),
            "hardsigmoid" => {
                let alpha = params.next().unwrap_or(0.2);
                let beta = params.next().unwrap_or(0.5);
                Some(Activation::HardSigmoid { alpha, beta })
            }
            _ => None,
        }
    }

    #[inline]
    fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Sigmoid => 1.0 / (1.0 + (-x).exp()),
            Activation::Tanh => x.tanh(),
            Activation::HardSigmoid { alpha, beta } => (alpha * x + beta).clamp(0.0, 1.0),
            Activation::Relu => x.max(0.0),
        }
    }

    /// Applies the activation to every value in place, eight at a time in SIMD lanes for the
    /// sigmoid and tanh (their exponentials were a third of the paper-size network's time).
    pub(crate) fn apply_slice(self, xs: &mut [f32]) {
        let in_wide = |xs: &mut [f32], f: fn(f32x8) -> f32x8| {
            let mut chunks = xs.chunks_exact_mut(8);
            for c in &mut chunks {
                let v = f(f32x8::from(<[f32; 8]>::try_from(&*c).expect("eight")));
                c.copy_from_slice(&v.to_array());
            }
            for x in chunks.into_remainder() {
                *x = f(f32x8::splat(*x)).to_array()[0];
            }
        };
        // Where the CPU has AVX2, eight lanes in one register, the same bits (see `lanes`).
        match self {
            Activation::Sigmoid if !lanes::apply::<false>(xs) => in_wide(xs, simd_sigmoid),
            Activation::Tanh if !lanes::apply::<true>(xs) => in_wide(xs, simd_tanh),
            Activation::Sigmoid | Activation::Tanh => {}
            _ => xs.iter_mut().for_each(|x| *x = self.apply(*x)),
        }
    }
}

/// `1 / (1 + e^−x)`; the argument is clamped to ±80, where the result is 0 or 1 in f32
/// anyway, because the SIMD exponential gives 0 beyond ±87.
fn simd_sigmoid(x: f32x8) -> f32x8 {
    let e = (-x.fast_max(f32x8::splat(-80.0)).fast_min(f32x8::splat(80.0))).exp();
    f32x8::ONE / (f32x8::ONE + e)
}

/// `tanh x = 1 − 2 / (e^{2x} + 1)`, with the argument clamped to ±40 (tanh is ±1 in f32 there).
fn simd_tanh(x: f32x8) -> f32x8 {
    let e = (x.fast_max(f32x8::splat(-40.0)).fast_min(f32x8::splat(40.0)) * 2.0).exp();
    f32x8::ONE - f32x8::splat(2.0) / (e + f32x8::ONE)
}

/// Weights of a GRU that do not fit together (the message says which).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("GRU weights do not fit together: {0}")]
pub(crate) struct GruShapeError(String);

/// The weights of one direction of a GRU, in ONNX's gate order z, r, h, with the transposed
/// and packed copies the batched products use. The fields are private and set only by
/// [`GruDirection::new`], so the copies always match the weights.
#[derive(Debug, Clone)]
pub(crate) struct GruDirection {
    /// Input weights `[3H, I]`.
    w: Array2<f32>,
    /// Recurrent weights `[3H, H]`.
    r: Array2<f32>,
    /// Input bias `[3H]`.
    wb: Array1<f32>,
    /// Recurrent bias `[3H]`.
    rb: Array1<f32>,
    /// Gate activation f (z and r).
    f: Activation,
    /// Candidate activation g (h).
    g: Activation,
    /// Runs from the last step to the first.
    reverse: bool,
    /// `Wᵀ` `[I, 3H]`.
    w_t: Array2<f32>,
    /// `R_zrᵀ` `[H, 2H]`, the recurrent weights of the z and r gates transposed, packed.
    rzr_p: Packed,
    /// `R_hᵀ` `[H, H]`, the candidate's recurrent weights transposed, packed.
    rh_p: Packed,
    /// The one-pass element-wise step for these activations, where the CPU has it.
    fused: Option<Fused>,
    /// Whether every recurrent weight is finite, so that a zero state's products are zero.
    finite: bool,
}

impl GruDirection {
    /// Prepares one direction from input weights `w` `[3H, I]`, recurrent weights `r`
    /// `[3H, H]` and biases `wb`, `rb` `[3H]` (gate order z, r, h), checking that the shapes
    /// agree, and transposes the weights once for the batched products.
    pub(crate) fn new(
        w: Array2<f32>,
        r: Array2<f32>,
        wb: Array1<f32>,
        rb: Array1<f32>,
        f: Activation,
        g: Activation,
        reverse: bool,
    ) -> Result<Self, GruShapeError> {
        let h = r.ncols();
        let bad = |what: String| Err(GruShapeError(what));
        if h == 0 {
            return bad("hidden size 0".into());
        }
        if r.nrows() != 3 * h {
            return bad(format!("R is {:?}, expected [3H, H]", r.dim()));
        }
        if w.nrows() != 3 * h {
            return bad(format!("W is {:?}, expected [{}, I]", w.dim(), 3 * h));
        }
        if wb.len() != 3 * h || rb.len() != 3 * h {
            return bad(format!(
                "biases of {} and {} values, expected {} each",
                wb.len(),
                rb.len(),
                3 * h
            ));
        }
        let rzr_p = Packed::new(r.slice(s![..2 * h, ..]).t());
        let rh_p = Packed::new(r.slice(s![2 * h.., ..]).t());
        let w_t = w.t().as_standard_layout().to_owned();
        let fused = Fused::of(f, g);
        let finite = r.iter().all(|v| v.is_finite());
        Ok(Self {
            w,
            r,
            wb,
            rb,
            f,
            g,
            reverse,
            w_t,
            rzr_p,
            rh_p,
            fused,
            finite,
        })
    }

    /// Hidden size H.
    pub(crate) fn hidden(&self) -> usize {
        self.r.ncols()
    }

    /// Input size I.
    pub(crate) fn input(&self) -> usize {
        self.w.ncols()
    }
}

/// A (uni- or bidirectional) GRU layer.
#[derive(Debug, Clone)]
pub(crate) struct Gru {
    /// One or two directions (forward first).
    directions: Vec<GruDirection>,
    /// ONNX `linear_before_reset`.
    linear_before_reset: bool,
}

impl Gru {
    /// A layer of one or two `directions` of the same hidden and input sizes, with ONNX's
    /// `linear_before_reset`.
    pub(crate) fn new(
        directions: Vec<GruDirection>,
        linear_before_reset: bool,
    ) -> Result<Self, GruShapeError> {
        let Some(first) = directions.first() else {
            return Err(GruShapeError("no directions".into()));
        };
        if directions.len() > 2 {
            return Err(GruShapeError(format!(
                "{} directions, at most 2",
                directions.len()
            )));
        }
        let (h, i) = (first.hidden(), first.input());
        if let Some(d) = directions
            .iter()
            .find(|d| d.hidden() != h || d.input() != i)
        {
            return Err(GruShapeError(format!(
                "directions of hidden × input sizes {h} × {i} and {} × {}",
                d.hidden(),
                d.input()
            )));
        }
        Ok(Self {
            directions,
            linear_before_reset,
        })
    }

    /// The directions (forward first).
    pub(crate) fn directions(&self) -> &[GruDirection] {
        &self.directions
    }

    /// Hidden size.
    pub(crate) fn hidden(&self) -> usize {
        self.directions[0].hidden()
    }

    /// Input size.
    pub(crate) fn input(&self) -> usize {
        self.directions[0].input()
    }

    /// The input projections `x·Wᵀ + Wb` of every frame, per direction: `[T, 3H]` each.
    pub(crate) fn project(&self, x: ArrayView2<f32>) -> Vec<Array2<f32>> {
        self.directions
            .iter()
            .map(|d| {
                let mut gx = Array2::<f32>::zeros((x.nrows(), d.w.nrows()));
                general_mat_mul(1.0, &x, &d.w_t, 0.0, &mut gx);
                gx += &d.wb;
                gx
            })
            .collect()
    }

    /// Final hidden states of `starts.len()` windows of `len` frames, window `b` covering
    /// projected frames `starts[b] .. starts[b] + len`, starting from zero state. Returns
    /// `[directions, B, H]` flattened as ONNX's `Y_h`.
    pub(crate) fn final_states(
        &self,
        gx: &[Array2<f32>],
        starts: &[usize],
        len: usize,
    ) -> Vec<f32> {
        let b = starts.len();
        let hid = self.hidden();
        // The windows are independent, and so are the directions: a block of windows at a time
        // runs through every step, so its states and gates stay in the core's cache between the
        // steps instead of passing through memory once per step (the sums are the same whatever
        // the block). Each (direction, block) is a task for the pool in scope, with scratch
        // memory reused by the tasks a thread runs; their states are concatenated in order.
        let tasks: Vec<(&GruDirection, &Array2<f32>, &[usize])> = self
            .directions
            .iter()
            .zip(gx)
            .flat_map(|(d, gxd)| starts.chunks(BLOCK).map(move |block| (d, gxd, block)))
            .collect();
        let run = |scratch: &mut Scratch,
                   (d, gxd, block): (&GruDirection, &Array2<f32>, &[usize])| {
            // The same buffers for every full block (each step overwrites all but h).
            if scratch.h.nrows() == block.len() {
                scratch.h.fill(0.0);
            } else {
                *scratch = Scratch::new(block.len(), hid);
            }
            for k in 0..len {
                let step = if d.reverse { len - 1 - k } else { k };
                self.step(d, gxd, block, step, k == 0, scratch);
            }
            scratch.h.as_slice().expect("standard layout").to_vec()
        };
        // A stream's few windows are not worth waking a thread for.
        let states: Vec<Vec<f32>> = if b >= PARALLEL_WINDOWS && rayon::current_num_threads() > 1 {
            tasks
                .into_par_iter()
                .map_init(|| Scratch::new(0, hid), run)
                .collect()
        } else {
            let mut scratch = Scratch::new(0, hid);
            tasks.into_iter().map(|t| run(&mut scratch, t)).collect()
        };
        states.concat()
    }

    /// All hidden states of one sequence (batch 1) over the projected frames: `[T, dirs·H]`,
    /// as ONNX's `Y` with the direction axis folded into the columns.
    pub(crate) fn sequence(&self, gx: &[Array2<f32>]) -> Array2<f32> {
        let mut state = vec![0.0; self.directions.len() * self.hidden()];
        self.run(gx, &mut state)
    }

    /// Whether every direction runs forward in time, so the layer can be run causally in
    /// pieces ([`Gru::sequence_from`]).
    pub(crate) fn is_causal(&self) -> bool {
        self.directions.iter().all(|d| !d.reverse)
    }

    /// The hidden states of a forward-only GRU over more frames of a sequence, continuing from
    /// `state` (`[dirs·H]`, zeros at the start) and leaving the last hidden state there, so
    /// running pieces one after another equals one run over the whole. `[T, dirs·H]` as
    /// [`Gru::sequence`]. Panics if a direction runs backwards (check [`Gru::is_causal`]).
    pub(crate) fn sequence_from(&self, gx: &[Array2<f32>], state: &mut [f32]) -> Array2<f32> {
        assert!(self.is_causal(), "a backward GRU cannot run in pieces");
        self.run(gx, state)
    }

    /// Every direction over the whole of `gx` (backward ones from the last frame), starting from
    /// and leaving its hidden state in `state`.
    fn run(&self, gx: &[Array2<f32>], state: &mut [f32]) -> Array2<f32> {
        let t = gx[0].nrows();
        let hid = self.hidden();
        let mut y = Array2::<f32>::zeros((t, self.directions.len() * hid));
        let mut scratch = Scratch::new(1, hid);
        for (di, (d, gxd)) in self.directions.iter().zip(gx).enumerate() {
            let h0 = &mut state[di * hid..(di + 1) * hid];
            scratch
                .h
                .row_mut(0)
                .assign(&ndarray::ArrayView1::from(&*h0));
            for k in 0..t {
                let step = if d.reverse { t - 1 - k } else { k };
                self.step(d, gxd, &[0], step, false, &mut scratch);
                y.slice_mut(s![step, di * hid..(di + 1) * hid])
                    .assign(&scratch.h.row(0));
            }
            for (dst, src) in h0.iter_mut().zip(scratch.h.row(0)) {
                *dst = *src;
            }
        }
        y
    }

    /// One time step for every window of the batch; `from_zero` when every window's state is
    /// the zero it starts from (the first step of [`Gru::final_states`]).
    ///
    /// The element-wise work runs over plain slices (no per-value index checks of `ndarray`),
    /// in one pass per window where the direction has [`Fused`] passes; each value takes the
    /// same operations in the same order as the ONNX equations' terms either way.
    fn step(
        &self,
        d: &GruDirection,
        gx: &Array2<f32>,
        starts: &[usize],
        k: usize,
        from_zero: bool,
        sc: &mut Scratch,
    ) {
        let hid = d.hidden();
        let contiguous = "the GRU's buffers are in standard layout";
        let (rb_zr, rb_h) = d.rb.as_slice().expect(contiguous).split_at(2 * hid);
        let x_row = |s0: usize| gx.row(s0 + k).to_slice().expect(contiguous);
        let lbr = self.linear_before_reset;
        // A zero state's products with finite weights are +0 to the bit (every fused
        // multiply-add adds ±0 to +0), so the first step skips them.
        let zero = from_zero && d.finite;
        if zero {
            sc.zr.fill(0.0);
        } else {
            mat_mul(&sc.h, &d.rzr_p, &mut sc.zr);
        }
        let zr_all = sc.zr.as_slice_mut().expect(contiguous);
        let h_all = sc.h.as_slice().expect(contiguous);
        let rh_all = sc.rh.as_slice_mut().expect(contiguous);
        let windows = zr_all
            .chunks_exact_mut(2 * hid)
            .zip(h_all.chunks_exact(hid))
            .zip(rh_all.chunks_exact_mut(hid))
            .zip(starts);
        for (((zr, h), rh), &s0) in windows {
            let x = &x_row(s0)[..2 * hid];
            if let Some(fused) = d.fused {
                fused.gates(zr, x, rb_zr, h, (!lbr).then_some(rh));
                continue;
            }
            for ((v, &x), &b) in zr.iter_mut().zip(x).zip(rb_zr) {
                *v += x + b;
            }
            d.f.apply_slice(zr);
            if !lbr {
                for ((v, &h), &r) in rh.iter_mut().zip(h).zip(&zr[hid..]) {
                    *v = r * h;
                }
            }
        }
        // With linear_before_reset h · R_hᵀ, else (r ⊙ h) · R_hᵀ, which is a zero state's
        // product as well when every r ⊙ h is zero (not where an r is infinite or NaN).
        let rh_all = sc.rh.as_slice().expect(contiguous);
        if zero && (lbr || rh_all.iter().all(|&v| v == 0.0)) {
            sc.hh.fill(0.0);
        } else if lbr {
            mat_mul(&sc.h, &d.rh_p, &mut sc.hh);
        } else {
            mat_mul(&sc.rh, &d.rh_p, &mut sc.hh);
        }
        let hh_all = sc.hh.as_slice_mut().expect(contiguous);
        let h_all = sc.h.as_slice_mut().expect(contiguous);
        for (((hh, h), zr), &s0) in hh_all
            .chunks_exact_mut(hid)
            .zip(h_all.chunks_exact_mut(hid))
            .zip(zr_all.chunks_exact(2 * hid))
            .zip(starts)
        {
            let x = &x_row(s0)[2 * hid..];
            let (z, r) = zr.split_at(hid);
            if let Some(fused) = d.fused {
                fused.update(hh, x, rb_h, lbr.then_some(r), z, h);
                continue;
            }
            // The candidate's pre-activation replaces hh, then its activation, in place.
            if lbr {
                for (((v, &x), &r), &b) in hh.iter_mut().zip(x).zip(r).zip(rb_h) {
                    *v = x + r * (*v + b);
                }
            } else {
                for ((v, &x), &b) in hh.iter_mut().zip(x).zip(rb_h) {
                    *v = x + *v + b;
                }
            }
            d.g.apply_slice(hh);
            for ((h, &c), &z) in h.iter_mut().zip(&*hh).zip(z) {
                *h = (1.0 - z) * c + z * *h;
            }
        }
    }
}

/// `out = a · b`, `b` packed (`[m, k] · [k, n]`, all standard layout). Every sum runs over `k`
/// in order in fused multiply-adds, whatever the number of rows, so a stream's one or two
/// windows at a time get the same bits as a recording's batch of hundreds.
fn mat_mul(a: &Array2<f32>, b: &Packed, out: &mut Array2<f32>) {
    let (Some(a), Some(o)) = (a.as_slice(), out.as_slice_mut()) else {
        unreachable!("the GRU's buffers are in standard layout");
    };
    b.product(a, o);
}

/// Windows in a batch from which the GRU's blocks run on threads of the pool.
const PARALLEL_WINDOWS: usize = 32;

/// Windows run through all the steps together: 8 of the product's 6-row tiles. Their states
/// and gates (48 × 5 × 256 values for H = 256, 240 KiB) stay in a core's L2 cache (512 KiB on
/// the Zen cores measured); the packed recurrent weights (768 KiB a direction) stream from L3
/// each step, which cost the product alone ≈ 2 % against weights that fit (a scratch timing
/// of the step's shape at 96.7 against 98.7 GFLOP/s).
const BLOCK: usize = 48;

/// Per-batch buffers reused across steps.
struct Scratch {
    h: Array2<f32>,
    zr: Array2<f32>,
    rh: Array2<f32>,
    hh: Array2<f32>,
}

impl Scratch {
    fn new(b: usize, hid: usize) -> Self {
        Self {
            h: Array2::zeros((b, hid)),
            zr: Array2::zeros((b, 2 * hid)),
            rh: Array2::zeros((b, hid)),
            hh: Array2::zeros((b, hid)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direct, unbatched transcription of the ONNX GRU equations, one window at a time.
    fn naive(d: &GruDirection, lbr: bool, x: ArrayView2<f32>) -> Vec<f32> {
        let hid = d.hidden();
        let mut h = vec![0.0f32; hid];
        let t = x.nrows();
        for k in 0..t {
            let step = if d.reverse { t - 1 - k } else { k };
            let xt = x.row(step);
            let gate = |row: usize, hv: &[f32]| -> f32 {
                let wx: f32 = (0..xt.len()).map(|i| d.w[[row, i]] * xt[i]).sum();
                let rh: f32 = (0..hid).map(|i| d.r[[row, i]] * hv[i]).sum();
                wx + d.wb[row] + rh + d.rb[row]
            };
            let z: Vec<f32> = (0..hid).map(|j| d.f.apply(gate(j, &h))).collect();
            let r: Vec<f32> = (0..hid).map(|j| d.f.apply(gate(hid + j, &h))).collect();
            let cand: Vec<f32> = (0..hid)
                .map(|j| {
                    let row = 2 * hid + j;
                    let wx: f32 =
                        (0..xt.len()).map(|i| d.w[[row, i]] * xt[i]).sum::<f32>() + d.wb[row];
                    if lbr {
                        let rh: f32 =
                            (0..hid).map(|i| d.r[[row, i]] * h[i]).sum::<f32>() + d.rb[row];
                        d.g.apply(wx + r[j] * rh)
                    } else {
                        let rh: f32 = (0..hid).map(|i| d.r[[row, i]] * r[i] * h[i]).sum::<f32>();
                        d.g.apply(wx + rh + d.rb[row])
                    }
                })
                .collect();
            for j in 0..hid {
                h[j] = (1.0 - z[j]) * cand[j] + z[j] * h[j];
            }
        }
        h
    }

    fn pseudo(n: usize, m: usize, seed: u32) -> Array2<f32> {
        let mut s = seed;
        Array2::from_shape_fn((n, m), |_| {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * 0.8
        })
    }

    #[test]
    fn batched_windows_equal_the_equations_window_by_window() {
        // 52 windows: one block of BLOCK and part of the next.
        let (inp, hid, t, len) = (7, 5, 60, 9);
        assert!((t - len + 1) > BLOCK);
        for (lbr, f, reverse) in [
            (
                false,
                Activation::HardSigmoid {
                    alpha: 0.2,
                    beta: 0.5,
                },
                false,
            ),
            (true, Activation::Sigmoid, false),
            (false, Activation::Sigmoid, true),
        ] {
            let d = GruDirection::new(
                pseudo(3 * hid, inp, 1),
                pseudo(3 * hid, hid, 2),
                pseudo(1, 3 * hid, 3).row(0).to_owned(),
                pseudo(1, 3 * hid, 4).row(0).to_owned(),
                f,
                Activation::Tanh,
                reverse,
            )
            .expect("shapes fit");
            let gru = Gru::new(vec![d.clone()], lbr).expect("one direction");
            let x = pseudo(t, inp, 5);
            let gx = gru.project(x.view());
            let starts: Vec<usize> = (0..=t - len).collect();
            let got = gru.final_states(&gx, &starts, len);
            for (b, &s0) in starts.iter().enumerate() {
                let want = naive(&d, lbr, x.slice(s![s0..s0 + len, ..]));
                for j in 0..hid {
                    let g = got[b * hid + j];
                    assert!(
                        (g - want[j]).abs() < 1e-5,
                        "lbr {lbr} window {b}: {g} vs {}",
                        want[j]
                    );
                }
            }
            // A stream's few windows at a time give the very bits of the whole batch.
            for few in [1, 2, 4, 7] {
                let small = gru.final_states(&gx, &starts[..few], len);
                for (a, b) in small.iter().zip(&got) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{few} windows: {a} vs {b}");
                }
            }
            // The whole-sequence mode ends in the same state as one window over all frames.
            let y = gru.sequence(&gx);
            let last = if reverse { 0 } else { t - 1 };
            let want = naive(&d, lbr, x.view());
            for j in 0..hid {
                assert!((y[[last, j]] - want[j]).abs() < 1e-5);
            }
        }
    }

    /// Equal bits, or NaN both (a NaN's payload depends on the order the compiler gives an
    /// addition's operands).
    fn same(a: &[f32], b: &[f32]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    }

    /// The one-pass element-wise step and the skipped products of the first step against the
    /// plain step with every product computed: every activation pair, both reset modes and
    /// directions, hidden sizes with and without a partial eight, inputs and weights with
    /// values beyond the activations' clamps, infinities and NaNs.
    #[test]
    fn fused_passes_and_skipped_zero_products_give_the_plain_bits() {
        let hard = Activation::HardSigmoid {
            alpha: 0.2,
            beta: 0.5,
        };
        let (inp, t, len) = (6, 70, 11);
        let mut fused_runs = 0;
        for hid in [5, 8, 13, 16] {
            for (f, special) in [
                (Activation::Sigmoid, false),
                (hard, false),
                (hard, true),
                (Activation::Sigmoid, true),
                (Activation::Relu, true),
            ] {
                // An infinite weight of a z gate, whose first products are NaN, not zero; a
                // NaN bias of an r gate, whose r ⊙ h is NaN for a zero state too.
                for (lbr, reverse, bad_weight, bad_bias) in [
                    (false, false, false, false),
                    (true, false, false, false),
                    (false, true, true, false),
                    (true, false, true, false),
                    (false, false, false, true),
                ] {
                    let mut r = pseudo(3 * hid, hid, 32) * 1.5;
                    if bad_weight {
                        r[[1, 0]] = f32::INFINITY;
                    }
                    let mut rb = pseudo(1, 3 * hid, 34).row(0).to_owned();
                    if bad_bias {
                        rb[hid + 1] = f32::NAN;
                    }
                    let d = GruDirection::new(
                        pseudo(3 * hid, inp, 31),
                        r,
                        pseudo(1, 3 * hid, 33).row(0).to_owned(),
                        rb,
                        f,
                        Activation::Tanh,
                        reverse,
                    )
                    .expect("shapes fit");
                    assert_eq!(d.finite, !bad_weight);
                    let mut plain = d.clone();
                    plain.fused = None;
                    plain.finite = false;
                    fused_runs += usize::from(d.fused.is_some());
                    let mut x = pseudo(t, inp, 35) * 2.0;
                    if special {
                        x[[3, 1]] = f32::NAN;
                        x[[20, 2]] = f32::INFINITY;
                        x[[40, 0]] = -1e30;
                    }
                    let fast = Gru::new(vec![d], lbr).expect("one direction");
                    let slow = Gru::new(vec![plain], lbr).expect("one direction");
                    let gx = fast.project(x.view());
                    let starts: Vec<usize> = (0..=t - len).collect();
                    let a = fast.final_states(&gx, &starts, len);
                    let b = slow.final_states(&gx, &starts, len);
                    let what = format!(
                        "H {hid}, {f:?}, special {special}, lbr {lbr}, bad {bad_weight} {bad_bias}"
                    );
                    assert!(same(&a, &b), "{what}: {a:?} vs {b:?}");
                    // As the equations say, 0 · ∞ is NaN, which the hard sigmoid passes on
                    // to every state (the sigmoid's clamp gives its bound for a NaN).
                    if bad_weight && f == hard {
                        let first = naive(&fast.directions()[0], lbr, x.slice(s![0..len, ..]));
                        assert!(first.iter().all(|v| v.is_nan()), "{what}: {first:?}");
                        assert!(a.iter().all(|v| v.is_nan()), "{what}: {a:?}");
                    }
                    if !special && !bad_weight && !bad_bias {
                        assert!(a.iter().all(|v| v.is_finite()), "{what}");
                    }
                    let (ya, yb) = (fast.sequence(&gx), slow.sequence(&gx));
                    let (ya, yb) = (ya.as_slice().expect("std"), yb.as_slice().expect("std"));
                    assert!(same(ya, yb), "{what}: whole sequence");
                }
            }
        }
        if fused_runs == 0 {
            eprintln!("no AVX2 on this CPU: only the skipped products were compared");
        }
    }

    #[test]
    fn a_sequence_run_in_pieces_equals_one_run() {
        let (inp, hid, t) = (6, 4, 41);
        let d = GruDirection::new(
            pseudo(3 * hid, inp, 11),
            pseudo(3 * hid, hid, 12),
            pseudo(1, 3 * hid, 13).row(0).to_owned(),
            pseudo(1, 3 * hid, 14).row(0).to_owned(),
            Activation::Sigmoid,
            Activation::Tanh,
            false,
        )
        .expect("shapes fit");
        for lbr in [false, true] {
            let gru = Gru::new(vec![d.clone()], lbr).expect("one direction");
            assert!(gru.is_causal());
            let gx = gru.project(pseudo(t, inp, 15).view());
            let whole = gru.sequence(&gx);
            let mut state = vec![0.0; hid];
            let mut row = 0;
            for piece in [1, 7, 13, 20] {
                let part: Vec<Array2<f32>> = gx
                    .iter()
                    .map(|g| g.slice(s![row..row + piece, ..]).to_owned())
                    .collect();
                let y = gru.sequence_from(&part, &mut state);
                assert_eq!(
                    y,
                    whole.slice(s![row..row + piece, ..]),
                    "lbr {lbr} at {row}"
                );
                row += piece;
            }
            assert_eq!(row, t);
            assert_eq!(state.as_slice(), whole.row(t - 1).as_slice().unwrap());
        }
        let backward = GruDirection::new(d.w, d.r, d.wb, d.rb, d.f, d.g, true).expect("fit");
        let backward = Gru::new(vec![backward], false).expect("one direction");
        assert!(!backward.is_causal());
    }

    #[test]
    fn weights_that_do_not_fit_are_refused() {
        let (inp, hid) = (6, 4);
        let bias = || Array1::<f32>::zeros(3 * hid);
        let direction = |w: Array2<f32>, r: Array2<f32>, b: Array1<f32>| {
            GruDirection::new(
                w,
                r,
                b,
                bias(),
                Activation::Sigmoid,
                Activation::Tanh,
                false,
            )
        };
        let w = || pseudo(3 * hid, inp, 21);
        let r = || pseudo(3 * hid, hid, 22);
        assert!(direction(w(), r(), bias()).is_ok());
        assert!(direction(pseudo(3 * hid + 1, inp, 21), r(), bias()).is_err());
        assert!(direction(w(), pseudo(3 * hid, hid + 1, 22), bias()).is_err());
        assert!(direction(w(), r(), Array1::zeros(2 * hid)).is_err());
        let empty = GruDirection::new(
            Array2::zeros((0, inp)),
            Array2::zeros((0, 0)),
            Array1::zeros(0),
            Array1::zeros(0),
            Activation::Sigmoid,
            Activation::Tanh,
            false,
        );
        assert!(empty.is_err_and(|e| e.to_string().contains("hidden size 0")));
        let d = direction(w(), r(), bias()).expect("fit");
        let other = direction(pseudo(3 * hid, inp + 1, 23), r(), bias()).expect("fit");
        assert!(Gru::new(vec![], false).is_err());
        assert!(Gru::new(vec![d.clone(), other], false).is_err());
        assert!(Gru::new(vec![d.clone(), d.clone(), d], false).is_err());
    }

    #[test]
    fn hard_sigmoid_is_not_sigmoid() {
        let hs = Activation::HardSigmoid {
            alpha: 0.2,
            beta: 0.5,
        };
        assert_eq!(hs.apply(3.0), 1.0);
        assert!((Activation::Sigmoid.apply(3.0) - 0.952_574_1).abs() < 1e-6);
        assert_eq!(hs.apply(0.5), 0.6);
    }
}
