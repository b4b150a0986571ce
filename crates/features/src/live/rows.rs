//! Rows given on as they become final: the output queue of a block, its pooling and its deltas,
//! each computed once per row with the arithmetic of the offline pipeline.

use crate::config::{DeltaConfig, PoolMode, Pooling};

/// A block's output rows (at the output frame rate) not yet handed on: rows
/// `from..from + len()`.
#[derive(Debug, Default)]
pub(super) struct Output {
    pub cols: usize,
    pub data: Vec<f64>,
    pub from: usize,
}

impl Output {
    pub fn new(cols: usize) -> Self {
        Self {
            cols,
            ..Self::default()
        }
    }

    /// One past the last row given to the queue.
    pub fn end(&self) -> usize {
        self.from + self.data.len() / self.cols.max(1)
    }

    pub fn push(&mut self, row: &[f64]) {
        self.data.extend_from_slice(row);
    }

    /// Row `i` (held).
    pub fn row(&self, i: usize) -> &[f64] {
        let at = (i - self.from) * self.cols;
        &self.data[at..at + self.cols]
    }

    /// Drops the rows before `i`.
    pub fn forget_before(&mut self, i: usize) {
        let drop = i.clamp(self.from, self.end()) - self.from;
        self.data.drain(..drop * self.cols);
        self.from += drop;
    }
}

/// Pools native rows as [`crate::pool::pool`] does: the first row of each group, or the sum of
/// the group's rows in order divided by their count (a trailing partial group included).
#[derive(Debug)]
pub(super) struct Pooler {
    pooling: Pooling,
    sum: Vec<f64>,
    in_group: usize,
    seen: usize,
}

impl Pooler {
    pub fn new(pooling: Pooling, cols: usize) -> Self {
        Self {
            pooling,
            sum: vec![0.0; cols],
            in_group: 0,
            seen: 0,
        }
    }

    pub fn push(&mut self, row: &[f64], out: &mut Output) {
        let factor = self.pooling.factor.max(1);
        let first = self.seen.is_multiple_of(factor);
        self.seen += 1;
        if factor == 1 {
            out.push(row);
            return;
        }
        match self.pooling.mode {
            PoolMode::Decimate => {
                if first {
                    out.push(row);
                }
            }
            PoolMode::Mean => {
                for (s, &v) in self.sum.iter_mut().zip(row) {
                    *s += v;
                }
                self.in_group += 1;
                if self.in_group == factor {
                    self.end_group(out);
                }
            }
        }
    }

    /// Ends the input: the partial group's mean, if any.
    pub fn finish(&mut self, out: &mut Output) {
        if self.in_group > 0 {
            self.end_group(out);
        }
    }

    fn end_group(&mut self, out: &mut Output) {
        let k = self.in_group as f64;
        for s in &mut self.sum {
            *s /= k;
        }
        out.push(&self.sum);
        self.sum.fill(0.0);
        self.in_group = 0;
    }
}

/// python_speech_features' deltas ([`crate::deltas::delta`]) of rows that arrive one at a time:
/// a delta row is computed once the `width` rows after it are there (the edge rows repeated at
/// the start, and at the end once [`finish`](Self::finish) says where it is); rows come out as
/// `[row, Δrow, ΔΔrow, …]` up to the configured order.
#[derive(Debug)]
pub(super) struct Deltas {
    width: usize,
    denom: f64,
    /// Level 0 holds the rows themselves, level `j` their `j`-th deltas.
    levels: Vec<Output>,
    given: usize,
    done: bool,
}

impl Deltas {
    pub fn new(config: DeltaConfig, cols: usize) -> Self {
        let width = config.width;
        Self {
            width,
            denom: 2.0 * (1..=width).map(|i| (i * i) as f64).sum::<f64>(),
            levels: (0..=config.order).map(|_| Output::new(cols)).collect(),
            given: 0,
            done: false,
        }
    }

    /// Columns of the rows handed on.
    pub fn cols(&self) -> usize {
        self.levels.len() * self.levels[0].cols
    }

    /// Takes the next row; hands on to `out` every row that became complete.
    pub fn push(&mut self, row: &[f64], out: &mut dyn FnMut(&[f64])) {
        self.levels[0].push(row);
        self.advance(out);
    }

    /// Ends the input: the remaining rows, their deltas with the last row repeated.
    pub fn finish(&mut self, out: &mut dyn FnMut(&[f64])) {
        self.done = true;
        self.advance(out);
    }

    fn advance(&mut self, out: &mut dyn FnMut(&[f64])) {
        let cols = self.levels[0].cols;
        let mut row = vec![0.0; cols];
        for j in 1..self.levels.len() {
            let (below, above) = self.levels.split_at_mut(j);
            let (src, dst) = (&below[j - 1], &mut above[0]);
            let t = src.end();
            loop {
                let ti = dst.end();
                let complete = if self.done {
                    ti < t
                } else {
                    ti + self.width < t
                };
                if !complete {
                    break;
                }
                row.fill(0.0);
                for k in 1..=self.width {
                    let hi = src.row((ti + k).min(t - 1));
                    let lo = src.row(ti.saturating_sub(k));
                    for ((o, h), l) in row.iter_mut().zip(hi).zip(lo) {
                        *o += k as f64 * (h - l);
                    }
                }
                if self.width > 0 {
                    for o in &mut row {
                        *o /= self.denom;
                    }
                }
                dst.push(&row);
            }
        }
        let top = self.levels.len() - 1;
        let mut joined = Vec::with_capacity(self.cols());
        while self.given < self.levels[top].end() {
            joined.clear();
            for level in &self.levels {
                joined.extend_from_slice(level.row(self.given));
            }
            out(&joined);
            self.given += 1;
        }
        // Level j − 1 is read `width` rows back from level j's next row.
        for j in 0..self.levels.len() {
            let next = self.levels.get(j + 1).map_or(self.given, Output::end);
            let keep = next.min(self.given).saturating_sub(self.width);
            if keep >= self.levels[j].from + 64 {
                self.levels[j].forget_before(keep);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deltas::delta;
    use crate::pool::pool;
    use ndarray::Array2;

    fn ramp(n: usize, cols: usize) -> Array2<f64> {
        Array2::from_shape_fn((n, cols), |(i, j)| {
            ((i * 7 + j * 3) % 11) as f64 * 0.37 - i as f64
        })
    }

    #[test]
    fn rows_one_at_a_time_equal_the_whole_bit_for_bit() {
        for (n, width, order) in [(1, 2, 1), (3, 2, 2), (40, 2, 2), (200, 3, 1), (7, 9, 2)] {
            let x = ramp(n, 3);
            let d1 = delta(&x, width);
            let d2 = delta(&d1, width);
            let mut d = Deltas::new(DeltaConfig { order, width }, 3);
            let mut got = Vec::new();
            for row in x.rows() {
                d.push(row.as_slice().unwrap(), &mut |r| got.extend_from_slice(r));
            }
            d.finish(&mut |r| got.extend_from_slice(r));
            let mut want: Vec<f64> = Vec::new();
            for i in 0..n {
                want.extend(x.row(i).iter());
                want.extend(d1.row(i).iter());
                if order == 2 {
                    want.extend(d2.row(i).iter());
                }
            }
            assert_eq!(got, want, "{n} rows, width {width}, order {order}");
        }
    }

    #[test]
    fn pooling_row_by_row_equals_pool() {
        for pooling in [Pooling::mean(9), Pooling::decimate(3), Pooling::mean(1)] {
            for n in [1, 8, 9, 10, 100] {
                let x = ramp(n, 4);
                let mut p = Pooler::new(pooling, 4);
                let mut out = Output::new(4);
                for row in x.rows() {
                    p.push(row.as_slice().unwrap(), &mut out);
                }
                p.finish(&mut out);
                let want = pool(&x, pooling);
                assert_eq!(out.data, want.iter().copied().collect::<Vec<_>>(), "{n}");
            }
        }
    }
}
