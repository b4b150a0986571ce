//! [`Incremental`]: post-processing of frames that arrive a few at a time (a [`Stream`]'s), each
//! given out as soon as no later frame can change it, bit for bit what [`PostProcess::apply`]
//! gives on the whole sequence.
//!
//! Hip-centring and the One-Euro filter are causal: a frame is final on arrival. A centred
//! moving average of width `w` and Savitzky–Golay of window `w` wait for `w / 2` frames after
//! it; Savitzky–Golay's first `w / 2` frames wait for the first window, its last ones for the
//! end ([`Incremental::finish`]), where they come from the last window's polynomial. As in
//! [`Generator::to_motion`](crate::Generator::to_motion), post-processed values are rounded to
//! `f32`.
//!
//! [`Stream`]: crate::Stream

use super::Smoothing;
use super::{dot, one_euro_step, savgol_hat, smoothing_factor, PostProcess, PostProcessError};
use crate::motion;
use ndarray::{Array2, ArrayView2};
use std::collections::VecDeque;

/// Post-processing of a motion that arrives in pieces.
///
/// ```
/// use gesture_core::postprocess::{Incremental, PostProcess, Smoothing};
/// use ndarray::Array2;
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let post = PostProcess { hip_center: true, smooth: Smoothing::Savgol { window: 9, order: 3 } };
/// let rows = Array2::from_shape_fn((40, 6), |(t, c)| (0.3 * t as f64 + c as f64).sin());
/// let mut whole = rows.clone();
/// post.apply(&mut whole, 0)?;
/// whole.mapv_inplace(|v| v as f32 as f64); // generated motion is f32 again after it
/// let mut inc = Incremental::new(Some(post), 6, 0)?;
/// let mut got = Vec::new();
/// for piece in rows.axis_chunks_iter(ndarray::Axis(0), 7) {
///     got.extend(inc.push(piece)?.iter().copied()); // frames final so far
/// }
/// got.extend(inc.finish()?.iter().copied());
/// assert_eq!(got, whole.iter().copied().collect::<Vec<_>>());
/// # Ok(()) }
/// ```
#[derive(Debug, Clone)]
pub struct Incremental {
    post: Option<PostProcess>,
    width: usize,
    root: usize,
    /// Hip-centred rows from frame `base` on (what later frames still need).
    rows: VecDeque<Vec<f64>>,
    base: usize,
    /// Frames received, and frames given out.
    received: usize,
    emitted: usize,
    /// Moving average: running sums per column before frame `prefix_base + k` (the first is
    /// the sum before frame `prefix_base`).
    prefix: VecDeque<Vec<f64>>,
    prefix_base: usize,
    /// One-Euro: each column's state.
    euro: Vec<Option<(f64, f64)>>,
    /// Savitzky–Golay: the hat matrix.
    hat: Vec<Vec<f64>>,
}

impl Incremental {
    /// Post-processing `post` (`None`: frames pass unchanged) of frames `width` columns wide,
    /// hip-centred about joint `root`.
    pub fn new(
        post: Option<PostProcess>,
        width: usize,
        root: usize,
    ) -> Result<Self, PostProcessError> {
        if let Some(p) = &post {
            p.smooth.validate()?;
            if p.hip_center && 3 * root + 3 > width {
                return Err(motion::MotionError::ShapeMismatch {
                    expected: 3 * (root + 1),
                    got: width,
                }
                .into());
            }
        }
        let hat = match post.map(|p| p.smooth) {
            Some(Smoothing::Savgol { window, order }) => savgol_hat(window, order),
            _ => Vec::new(),
        };
        Ok(Incremental {
            post,
            width,
            root,
            rows: VecDeque::new(),
            base: 0,
            received: 0,
            emitted: 0,
            prefix: VecDeque::from([vec![0.0; width]]),
            prefix_base: 0,
            euro: vec![None; width],
            hat,
        })
    }

    /// Frames after a frame that it waits for before giving it out (half a centred window;
    /// none for the causal filters).
    pub fn delay_frames(&self) -> usize {
        match self.post.map(|p| p.smooth) {
            Some(Smoothing::MovingAverage { window } | Smoothing::Savgol { window, .. }) => {
                window / 2
            }
            _ => 0,
        }
    }

    /// Frames given out so far.
    pub fn frames_out(&self) -> usize {
        self.emitted
    }

    /// Takes the next frames (`[k, width]`) and gives the frames that became final, in order.
    pub fn push(&mut self, frames: ArrayView2<'_, f64>) -> Result<Array2<f64>, PostProcessError> {
        if frames.ncols() != self.width {
            return Err(motion::MotionError::ShapeMismatch {
                expected: self.width,
                got: frames.ncols(),
            }
            .into());
        }
        let mut out = Vec::new();
        for row in frames.rows() {
            let mut row: Vec<f64> = row.to_vec();
            if self.post.is_some_and(|p| p.hip_center) {
                let view = ndarray::ArrayViewMut2::from_shape((1, self.width), &mut row)
                    .expect("one row of the width");
                motion::hip_center(view, self.root)?;
            }
            self.take(row, &mut out);
        }
        self.trim();
        Ok(self.rows_of(out))
    }

    /// The end: the frames still waiting for later ones, as the whole sequence's last frames.
    pub fn finish(mut self) -> Result<Array2<f64>, PostProcessError> {
        let n = self.received;
        let mut out = Vec::new();
        match self.post.map(|p| p.smooth) {
            Some(Smoothing::Savgol { window, .. }) => {
                if window > n {
                    return Err(PostProcessError::TooShort { window, frames: n });
                }
                let half = window / 2;
                while self.emitted < n {
                    let i = self.emitted;
                    let (row, start) = if i < half {
                        (&self.hat[i], 0)
                    } else if i + half >= n {
                        (&self.hat[window - (n - i)], n - window)
                    } else {
                        (&self.hat[half], i - half)
                    };
                    let frame = self.savgol_frame(row, start, window);
                    out.extend(frame);
                    self.emitted += 1;
                }
            }
            Some(Smoothing::MovingAverage { window }) => {
                let half = window / 2;
                while self.emitted < n {
                    let i = self.emitted;
                    let h = half.min(i).min(n - 1 - i);
                    out.extend(self.average_frame(i, h));
                    self.emitted += 1;
                }
            }
            _ => {}
        }
        Ok(self.rows_of(out))
    }

    /// Frame `received` arrives; what became final goes to `out`.
    fn take(&mut self, row: Vec<f64>, out: &mut Vec<f64>) {
        let smooth = self.post.map(|p| p.smooth);
        match smooth {
            None | Some(Smoothing::None) => {
                out.extend(&row);
                self.emitted += 1;
            }
            Some(Smoothing::OneEuro(p)) => {
                let a_d = smoothing_factor(p.d_cutoff, p.freq);
                for (state, v) in self.euro.iter_mut().zip(&row) {
                    let next = one_euro_step(*state, *v, &p, a_d);
                    out.push(next.0);
                    *state = Some(next);
                }
                self.emitted += 1;
            }
            Some(Smoothing::MovingAverage { window }) => {
                let last = self.prefix.back().expect("the sum before frame 0");
                let next: Vec<f64> = last.iter().zip(&row).map(|(a, v)| a + v).collect();
                self.prefix.push_back(next);
                self.rows.push_back(row);
                self.received += 1;
                let half = window / 2;
                // Frame i is final once frame i + half is in: then it is at least half frames
                // from the end, whatever the length.
                while self.emitted + half < self.received {
                    let i = self.emitted;
                    out.extend(self.average_frame(i, half.min(i)));
                    self.emitted += 1;
                }
                return;
            }
            Some(Smoothing::Savgol { window, .. }) => {
                self.rows.push_back(row);
                self.received += 1;
                let half = window / 2;
                while self.received >= window && self.emitted + half < self.received {
                    let i = self.emitted;
                    let (hat_row, start) = match i < half {
                        true => (i, 0),
                        false => (half, i - half),
                    };
                    let frame = self.savgol_frame(&self.hat[hat_row], start, window);
                    out.extend(frame);
                    self.emitted += 1;
                }
                return;
            }
        }
        self.received += 1;
    }

    /// Frame `i` of a moving average over `2h + 1` frames.
    fn average_frame(&self, i: usize, h: usize) -> Vec<f64> {
        let hi = &self.prefix[i + h + 1 - self.prefix_base];
        let lo = &self.prefix[i - h - self.prefix_base];
        hi.iter()
            .zip(lo)
            .map(|(a, b)| (a - b) / (2 * h + 1) as f64)
            .collect()
    }

    /// The fitted value `row · x[start..start + window]` of every column.
    fn savgol_frame(&self, row: &[f64], start: usize, window: usize) -> Vec<f64> {
        let mut column = vec![0.0; window];
        (0..self.width)
            .map(|c| {
                for (k, x) in column.iter_mut().enumerate() {
                    *x = self.rows[start + k - self.base][c];
                }
                dot(row, &column)
            })
            .collect()
    }

    /// Drops the rows and sums no frame still to come can need.
    fn trim(&mut self) {
        let window = match self.post.map(|p| p.smooth) {
            Some(Smoothing::Savgol { window, .. }) | Some(Smoothing::MovingAverage { window }) => {
                window
            }
            _ => 0,
        };
        let half = window / 2;
        // Pending frames reach back half a window; the end's last window reaches back a whole.
        let keep = self
            .emitted
            .saturating_sub(half)
            .min(self.received.saturating_sub(window));
        while self.base < keep && !self.rows.is_empty() {
            self.rows.pop_front();
            self.base += 1;
        }
        let keep_sums = self.emitted.saturating_sub(half);
        while self.prefix_base < keep_sums && self.prefix.len() > 1 {
            self.prefix.pop_front();
            self.prefix_base += 1;
        }
    }

    /// Flat values as `[frames, width]` rows, rounded to `f32` as generated motion is when it
    /// was post-processed.
    fn rows_of(&self, mut flat: Vec<f64>) -> Array2<f64> {
        if self.post.is_some() {
            flat.iter_mut().for_each(|v| *v = *v as f32 as f64);
        }
        let frames = flat.len() / self.width.max(1);
        Array2::from_shape_vec((frames, self.width), flat).expect("whole frames")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::postprocess::OneEuroParams;

    fn check(post: Option<PostProcess>, frames: usize, piece: usize) {
        let rows = Array2::from_shape_fn((frames, 9), |(t, c)| {
            ((0.37 * t as f64 + c as f64).sin() * 10.0 + (t * c) as f64 * 0.01) as f32 as f64
        });
        let mut whole = rows.clone();
        if let Some(p) = post {
            p.apply(&mut whole, 1).expect("offline");
            whole.mapv_inplace(|v| v as f32 as f64);
        }
        let mut inc = Incremental::new(post, 9, 1).expect("incremental");
        let mut got: Vec<f64> = Vec::new();
        for chunk in rows.axis_chunks_iter(ndarray::Axis(0), piece) {
            got.extend(inc.push(chunk).expect("push").iter());
        }
        got.extend(inc.finish().expect("finish").iter());
        let want: Vec<f64> = whole.iter().copied().collect();
        assert_eq!(got.len(), want.len(), "{post:?} {frames} {piece}");
        let same = got
            .iter()
            .zip(&want)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "{post:?}, {frames} frames in pieces of {piece}");
    }

    #[test]
    fn every_smoothing_gives_the_bits_of_the_whole_sequence() {
        let smooths = [
            Smoothing::None,
            Smoothing::MovingAverage { window: 5 },
            Smoothing::MovingAverage { window: 3 },
            Smoothing::OneEuro(OneEuroParams::default()),
            Smoothing::Savgol {
                window: 9,
                order: 3,
            },
            Smoothing::Savgol {
                window: 5,
                order: 2,
            },
        ];
        for smooth in smooths {
            for hip_center in [false, true] {
                let post = Some(PostProcess { hip_center, smooth });
                for (frames, piece) in [(40, 1), (40, 3), (40, 100), (9, 2), (10, 4), (1, 1)] {
                    if matches!(smooth, Smoothing::Savgol { window, .. } if window > frames) {
                        continue;
                    }
                    check(post, frames, piece);
                }
            }
        }
        check(None, 17, 4);
    }

    #[test]
    fn too_short_for_the_window_fails_at_the_end_with_nothing_given() {
        let post = PostProcess {
            hip_center: false,
            smooth: Smoothing::Savgol {
                window: 9,
                order: 3,
            },
        };
        let mut inc = Incremental::new(Some(post), 3, 0).expect("incremental");
        let out = inc.push(Array2::zeros((8, 3)).view()).expect("push");
        assert_eq!(out.nrows(), 0);
        assert!(matches!(
            inc.finish(),
            Err(PostProcessError::TooShort { .. })
        ));
        let mut inc = Incremental::new(Some(post), 3, 0).expect("incremental");
        assert!(
            inc.push(Array2::zeros((2, 4)).view()).is_err(),
            "wrong width"
        );
    }
}
