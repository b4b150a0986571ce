//! Post-processing of generated positions (SPEC §5): hip-centring and smoothing along time
//! (centred moving average, One-Euro filter, Savitzky–Golay). Every column is filtered on its own.

mod incremental;

pub use incremental::Incremental;

use crate::motion::{self, MotionError};
use ndarray::{Array2, ArrayViewMut1};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::str::FromStr;
use thiserror::Error;

/// Errors of post-processing.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum PostProcessError {
    /// A filter parameter is out of range.
    #[error("bad smoothing parameters: {0}")]
    BadParameters(String),
    /// The Savitzky–Golay window is longer than the sequence.
    #[error("Savitzky-Golay window {window} is longer than the {frames} frames")]
    TooShort {
        /// The window length.
        window: usize,
        /// Frames available.
        frames: usize,
    },
    /// A smoothing name could not be parsed.
    #[error(
        "unknown smoothing '{0}' (expected none, ma5, ma:N, euro, euro:FREQ:MINCUT:BETA:DCUT, \
         savgol or savgol:WINDOW:ORDER)"
    )]
    UnknownName(String),
    /// Hip-centring failed.
    #[error("{0}")]
    Motion(#[from] MotionError),
}

/// One-Euro filter parameters (Casiez, Roussel & Vogel 2012); defaults from the original code.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OneEuroParams {
    /// Sampling rate in Hz (default 20).
    pub freq: f64,
    /// Minimum cutoff frequency in Hz (default 0.1).
    pub min_cutoff: f64,
    /// Speed coefficient (default 0.08).
    pub beta: f64,
    /// Cutoff of the derivative filter in Hz (default 1.0).
    pub d_cutoff: f64,
}

impl Default for OneEuroParams {
    fn default() -> Self {
        OneEuroParams {
            freq: 20.0,
            min_cutoff: 0.1,
            beta: 0.08,
            d_cutoff: 1.0,
        }
    }
}

/// A smoothing filter along time. Serde form: `{"kind":"none"}`,
/// `{"kind":"moving_average","window":5}`, `{"kind":"one_euro","freq":20,...}`,
/// `{"kind":"savgol","window":9,"order":3}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Smoothing {
    /// No smoothing (the default).
    #[default]
    None,
    /// Centred moving average over an odd `window`; near the ends the window shrinks
    /// symmetrically (to `2·min(i, n−1−i) + 1` frames) so it stays centred.
    MovingAverage {
        /// Odd window length in frames.
        window: usize,
    },
    /// One-Euro filter, one state per coordinate, run forwards in time.
    OneEuro(OneEuroParams),
    /// Savitzky–Golay filter, edges as `scipy.signal.savgol_filter(mode='interp')`.
    Savgol {
        /// Odd window length in frames.
        window: usize,
        /// Polynomial order (< window).
        order: usize,
    },
}

impl FromStr for Smoothing {
    type Err = PostProcessError;

    /// Short names: `none`, `ma5` (or `maN`, `ma:N`), `euro` (defaults) or
    /// `euro:FREQ:MINCUT:BETA:DCUT`, `savgol` (9, 3) or `savgol:WINDOW:ORDER`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || PostProcessError::UnknownName(s.to_string());
        let parts: Vec<&str> = s.trim().split(':').collect();
        let smoothing = match parts.as_slice() {
            ["none"] => Smoothing::None,
            ["ma", w] => Smoothing::MovingAverage {
                window: w.parse().map_err(|_| bad())?,
            },
            [m] if m.starts_with("ma") && m.len() > 2 => Smoothing::MovingAverage {
                window: m[2..].parse().map_err(|_| bad())?,
            },
            ["euro"] => Smoothing::OneEuro(OneEuroParams::default()),
            ["euro", f, m, b, d] => Smoothing::OneEuro(OneEuroParams {
                freq: f.parse().map_err(|_| bad())?,
                min_cutoff: m.parse().map_err(|_| bad())?,
                beta: b.parse().map_err(|_| bad())?,
                d_cutoff: d.parse().map_err(|_| bad())?,
            }),
            ["savgol"] => Smoothing::Savgol {
                window: 9,
                order: 3,
            },
            ["savgol", w, o] => Smoothing::Savgol {
                window: w.parse().map_err(|_| bad())?,
                order: o.parse().map_err(|_| bad())?,
            },
            _ => return Err(bad()),
        };
        smoothing.validate()?;
        Ok(smoothing)
    }
}

impl Smoothing {
    /// Checks the parameters (odd windows, order below the window, positive rates).
    pub fn validate(&self) -> Result<(), PostProcessError> {
        let bad = |m: String| Err(PostProcessError::BadParameters(m));
        match *self {
            Smoothing::None => Ok(()),
            Smoothing::MovingAverage { window } if window == 0 || window % 2 == 0 => {
                bad(format!("moving-average window must be odd, got {window}"))
            }
            Smoothing::Savgol { window, .. } if window % 2 == 0 => {
                bad(format!("Savitzky-Golay window must be odd, got {window}"))
            }
            Smoothing::Savgol { window, order } if order >= window => bad(format!(
                "Savitzky-Golay order {order} must be below the window {window}"
            )),
            Smoothing::OneEuro(p) if !one_euro_params_ok(&p) => {
                bad(format!("One-Euro parameters must be positive: {p:?}"))
            }
            _ => Ok(()),
        }
    }

    /// Filters every column of `data` (`[frames, columns]`) along time, in place.
    pub fn apply(&self, data: &mut Array2<f64>) -> Result<(), PostProcessError> {
        self.validate()?;
        match *self {
            Smoothing::None => {}
            Smoothing::MovingAverage { window } => {
                each_column(data, |col, scratch| moving_average(col, window, scratch));
            }
            Smoothing::OneEuro(p) => each_column(data, |col, _| one_euro(col, &p)),
            Smoothing::Savgol { window, order } => {
                let n = data.nrows();
                if window > n {
                    return Err(PostProcessError::TooShort { window, frames: n });
                }
                let hat = savgol_hat(window, order);
                each_column(data, |col, scratch| savgol(col, window, &hat, scratch));
            }
        }
        Ok(())
    }
}

/// Values from which the columns are smoothed on the pool's threads.
const PARALLEL_VALUES: usize = 1 << 14;

/// `smooth(column, scratch)` for every column of `data`, the columns shared out over the
/// threads of the pool in scope: each column is smoothed alone, so the result is the same on any
/// number of threads.
fn each_column(data: &mut Array2<f64>, smooth: impl Fn(ArrayViewMut1<f64>, &mut Vec<f64>) + Sync) {
    let values = data.len();
    let columns: Vec<ArrayViewMut1<f64>> = data.columns_mut().into_iter().collect();
    if values < PARALLEL_VALUES || rayon::current_num_threads() < 2 {
        let mut scratch = Vec::new();
        for col in columns {
            smooth(col, &mut scratch);
        }
    } else {
        columns
            .into_par_iter()
            .with_min_len(8)
            .for_each_init(Vec::new, |scratch, col| smooth(col, scratch));
    }
}

fn one_euro_params_ok(p: &OneEuroParams) -> bool {
    let finite = [p.freq, p.min_cutoff, p.beta, p.d_cutoff]
        .iter()
        .all(|v| v.is_finite());
    finite && p.freq > 0.0 && p.min_cutoff > 0.0 && p.d_cutoff > 0.0 && p.beta >= 0.0
}

/// Post-processing a model bundle carries: hip-centring (first), then smoothing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct PostProcess {
    /// Subtract the root joint's position from every joint per frame (default false).
    pub hip_center: bool,
    /// Smoothing along time (default none).
    pub smooth: Smoothing,
}

impl PostProcess {
    /// Applies hip-centring about joint `root` (if on) and then the smoothing, to positions
    /// `[frames, joints*3]`.
    pub fn apply(&self, data: &mut Array2<f64>, root: usize) -> Result<(), PostProcessError> {
        if self.hip_center {
            motion::hip_center(data.view_mut(), root)?;
        }
        self.smooth.apply(data)
    }
}

/// Centred moving average with symmetric shrinking at the ends.
fn moving_average(mut x: ArrayViewMut1<f64>, window: usize, scratch: &mut Vec<f64>) {
    let n = x.len();
    let half = window / 2;
    // Prefix sums: sum of x[a..b] = prefix[b] - prefix[a].
    scratch.clear();
    scratch.push(0.0);
    let mut acc = 0.0;
    for &v in x.iter() {
        acc += v;
        scratch.push(acc);
    }
    for i in 0..n {
        let h = half.min(i).min(n - 1 - i);
        x[i] = (scratch[i + h + 1] - scratch[i - h]) / (2 * h + 1) as f64;
    }
}

pub(crate) fn smoothing_factor(cutoff: f64, freq: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff);
    1.0 / (1.0 + tau * freq)
}

/// One-Euro filter over one coordinate, its own state (Casiez et al. 2012, their pseudo-code:
/// the derivative is taken against the previous *filtered* value).
fn one_euro(mut x: ArrayViewMut1<f64>, p: &OneEuroParams) {
    let mut prev: Option<(f64, f64)> = None; // (x_hat, dx_hat)
    let a_d = smoothing_factor(p.d_cutoff, p.freq);
    for v in x.iter_mut() {
        let state = one_euro_step(prev, *v, p, a_d);
        *v = state.0;
        prev = Some(state);
    }
}

/// One sample `v` through the One-Euro filter after state `prev` (filtered value and
/// derivative; `None` at the start); `a_d` is the derivative's smoothing factor.
pub(crate) fn one_euro_step(
    prev: Option<(f64, f64)>,
    v: f64,
    p: &OneEuroParams,
    a_d: f64,
) -> (f64, f64) {
    match prev {
        None => (v, 0.0),
        Some((px, pdx)) => {
            let dx = (v - px) * p.freq;
            let dx_hat = a_d * dx + (1.0 - a_d) * pdx;
            let a = smoothing_factor(p.min_cutoff + p.beta * dx_hat.abs(), p.freq);
            (a * v + (1.0 - a) * px, dx_hat)
        }
    }
}

/// `Σ row[j]·xs[j]`, in order (offline and incremental smoothing give the same bits).
pub(crate) fn dot(row: &[f64], xs: &[f64]) -> f64 {
    row.iter().zip(xs).map(|(a, b)| a * b).sum()
}

/// Hat matrix `H = Q·Qᵀ` of the least-squares polynomial fit of degree `order` to `window`
/// equally spaced points: row `i` gives the fitted value at point `i` from the window's samples.
pub(crate) fn savgol_hat(window: usize, order: usize) -> Vec<Vec<f64>> {
    let c = (window / 2) as f64;
    // Columns of the Vandermonde matrix in centred coordinates, orthonormalised by modified
    // Gram-Schmidt (twice, for accuracy).
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(order + 1);
    for k in 0..=order {
        let mut v: Vec<f64> = (0..window)
            .map(|i| ((i as f64 - c) / c.max(1.0)).powi(k as i32))
            .collect();
        for _ in 0..2 {
            for u in &q {
                let d: f64 = u.iter().zip(&v).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(u).for_each(|(x, y)| *x -= d * y);
            }
        }
        let n = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        v.iter_mut().for_each(|x| *x /= n);
        q.push(v);
    }
    (0..window)
        .map(|i| {
            (0..window)
                .map(|j| q.iter().map(|u| u[i] * u[j]).sum())
                .collect()
        })
        .collect()
}

/// Savitzky–Golay smoothing: interior points from the centre row of the hat matrix; the first
/// and last `window/2` points from the polynomial fitted to the first / last window
/// (`scipy.signal.savgol_filter(mode='interp')`).
fn savgol(mut x: ArrayViewMut1<f64>, window: usize, hat: &[Vec<f64>], scratch: &mut Vec<f64>) {
    let n = x.len();
    let half = window / 2;
    scratch.clear();
    scratch.extend(x.iter().copied());
    let dot = |row: &[f64], start: usize| dot(row, &scratch[start..start + window]);
    for i in 0..n {
        x[i] = if i < half {
            dot(&hat[i], 0)
        } else if i + half >= n {
            dot(&hat[window - (n - i)], n - window)
        } else {
            dot(&hat[half], i - half)
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    #[test]
    fn short_names_parse() {
        assert_eq!(
            "ma5".parse::<Smoothing>().unwrap(),
            Smoothing::MovingAverage { window: 5 }
        );
        assert_eq!(
            "savgol".parse::<Smoothing>().unwrap(),
            Smoothing::Savgol {
                window: 9,
                order: 3
            }
        );
        assert_eq!(
            "euro".parse::<Smoothing>().unwrap(),
            Smoothing::OneEuro(OneEuroParams::default())
        );
        assert!("ma4".parse::<Smoothing>().is_err());
        assert!("blur".parse::<Smoothing>().is_err());
    }

    #[test]
    fn serde_forms() {
        let s: Smoothing =
            serde_json::from_str(r#"{"kind":"savgol","window":9,"order":3}"#).unwrap();
        assert_eq!(
            s,
            Smoothing::Savgol {
                window: 9,
                order: 3
            }
        );
        let e: Smoothing = serde_json::from_str(r#"{"kind":"one_euro","beta":0.5}"#).unwrap();
        assert_eq!(
            e,
            Smoothing::OneEuro(OneEuroParams {
                beta: 0.5,
                ..OneEuroParams::default()
            })
        );
        let p: PostProcess =
            serde_json::from_str(r#"{"hip_center":true,"smooth":{"kind":"none"}}"#).unwrap();
        assert!(p.hip_center);
        assert_eq!(
            serde_json::to_string(&Smoothing::MovingAverage { window: 5 }).unwrap(),
            r#"{"kind":"moving_average","window":5}"#
        );
    }

    #[test]
    fn savgol_keeps_cubics_exactly() {
        // A cubic is its own least-squares cubic fit, edges included.
        let mut d = Array2::from_shape_fn((30, 1), |(i, _)| {
            let t = i as f64 * 0.1;
            1.0 - 2.0 * t + 0.5 * t * t - 0.3 * t * t * t
        });
        let orig = d.clone();
        Smoothing::Savgol {
            window: 9,
            order: 3,
        }
        .apply(&mut d)
        .unwrap();
        assert!(d.iter().zip(&orig).all(|(a, b)| (a - b).abs() < 1e-9));
    }

    #[test]
    fn smoothing_is_the_same_to_the_bit_on_any_number_of_threads() {
        // 400 frames of 138 columns (the default model's): over PARALLEL_VALUES, so the columns
        // are shared out.
        let data = Array2::from_shape_fn((400, 138), |(i, j)| {
            ((i * 7 + j * 13) as f64 * 0.05).sin() * 10.0 + (i as f64 * j as f64 * 1e-3).cos()
        });
        assert!(data.len() >= PARALLEL_VALUES);
        for smoothing in [
            Smoothing::MovingAverage { window: 5 },
            Smoothing::OneEuro(OneEuroParams::default()),
            Smoothing::Savgol {
                window: 9,
                order: 3,
            },
        ] {
            let on = |threads: usize| {
                let mut d = data.clone();
                crate::test_pool(threads)
                    .install(|| smoothing.apply(&mut d))
                    .expect("valid");
                d.iter().map(|v| v.to_bits()).collect::<Vec<u64>>()
            };
            let one = on(1);
            assert_ne!(one, data.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
            for threads in [2, 5] {
                assert!(on(threads) == one, "{smoothing:?} on {threads} threads");
            }
        }
    }

    #[test]
    fn one_euro_columns_are_independent() {
        let mut both = Array2::from_shape_fn((50, 2), |(i, j)| {
            if j == 0 {
                (i as f64 * 0.3).sin()
            } else {
                100.0 + i as f64
            }
        });
        let mut alone = both.column(0).to_owned().insert_axis(ndarray::Axis(1));
        let f = Smoothing::OneEuro(OneEuroParams::default());
        f.apply(&mut both).unwrap();
        f.apply(&mut alone).unwrap();
        assert_eq!(both.column(0), alone.column(0));
        // A constant signal passes unchanged.
        let mut c = Array2::from_elem((10, 1), 3.5);
        f.apply(&mut c).unwrap();
        assert!(c.iter().all(|&v| (v - 3.5).abs() < 1e-12));
    }
}
