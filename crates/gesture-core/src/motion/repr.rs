//! Motion representation for the networks: hip-centring, velocities, the column layout recorded
//! in sidecars and bundles, and the paper's normalisation (SPEC §2).

use crate::skeleton::SkeletonError;
use ndarray::{s, Array1, Array2, ArrayView2, ArrayViewMut2, Axis};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Added to `max|y|` when normalising (the original code's constant).
pub const NORM_EPS_FORWARD: f64 = 1e-8;
/// Added to `max|y|` when denormalising (the original code's constant, kept for parity).
pub const NORM_EPS_INVERSE: f64 = 1e-15;

/// Errors of the motion representation.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum MotionError {
    /// A joint name is not in the positions.
    #[error("unknown joint '{name}'")]
    UnknownJoint {
        /// The name asked for.
        name: String,
    },
    /// A matrix has the wrong width.
    #[error("expected {expected} columns, got {got}")]
    ShapeMismatch {
        /// Expected columns.
        expected: usize,
        /// Columns found.
        got: usize,
    },
    /// Statistics need at least one frame.
    #[error("no frames to compute statistics on")]
    Empty,
    /// A skeleton lookup failed.
    #[error("{0}")]
    Skeleton(#[from] SkeletonError),
    /// A frame rate that is not a positive number.
    #[error("the frame rate must be a positive number of frames per second, got {0}")]
    BadRate(f64),
    /// A per-joint list does not have one entry per joint.
    #[error("{what}: {got} entries for {joints} joints")]
    PerJoint {
        /// The list.
        what: &'static str,
        /// Joints of the motion.
        joints: usize,
        /// Entries given.
        got: usize,
    },
    /// A parent index that names no joint, or the joint itself.
    #[error("joint {joint}: parent {parent} is not another joint of the motion")]
    BadParent {
        /// The joint's index.
        joint: usize,
        /// The parent index given.
        parent: usize,
    },
    /// What is asked needs something the motion does not carry (joint names, parents, offsets).
    #[error("the motion has no {0}")]
    Missing(&'static str),
    /// A frame range outside the motion.
    #[error("frames {start}..{end} are not within the motion's {frames} frames")]
    FrameRange {
        /// First frame asked for.
        start: usize,
        /// One past the last.
        end: usize,
        /// Frames of the motion.
        frames: usize,
    },
}

/// Subtracts joint `root`'s position from every joint, frame by frame (the root ends at 0).
pub fn hip_center(mut data: ArrayViewMut2<f64>, root: usize) -> Result<(), MotionError> {
    let joints = data.ncols() / 3;
    if 3 * joints != data.ncols() || root >= joints {
        return Err(MotionError::ShapeMismatch {
            expected: 3 * (root + 1),
            got: data.ncols(),
        });
    }
    for mut row in data.rows_mut() {
        let r = [row[3 * root], row[3 * root + 1], row[3 * root + 2]];
        for (c, v) in row.iter_mut().enumerate() {
            *v -= r[c % 3];
        }
    }
    Ok(())
}

/// Velocities `v_t = p_t − p_{t−1}` per frame, `v_0 = 0` (per-frame units, not per second).
pub fn velocities(data: ArrayView2<f64>) -> Array2<f64> {
    let mut v = Array2::<f64>::zeros(data.raw_dim());
    if data.nrows() > 1 {
        let d = &data.slice(s![1.., ..]) - &data.slice(s![..-1, ..]);
        v.slice_mut(s![1.., ..]).assign(&d);
    }
    v
}

/// What a block of columns holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Joint positions.
    Position,
    /// Per-frame first differences of positions.
    Velocity,
}

/// A contiguous block of columns: `joints × 3` values, joint `j` axis `a` at `start + 3j + a`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ColumnBlock {
    /// What the block holds.
    pub quantity: Quantity,
    /// First column.
    pub start: usize,
    /// Number of columns (`3 × joints`).
    pub columns: usize,
}

/// Column layout of a motion matrix: blocks of positions and velocities over the same joints.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ColumnLayout {
    /// Joint names (one per 3 columns in each block).
    pub joints: Vec<String>,
    /// Axis order inside each joint's 3 columns; always `"xyz"`.
    pub axes: String,
    /// The blocks, in column order.
    pub blocks: Vec<ColumnBlock>,
}

impl ColumnLayout {
    /// Positions of `joints`, then (if `with_velocities`) their velocities.
    pub fn new(joints: Vec<String>, with_velocities: bool) -> ColumnLayout {
        let n = 3 * joints.len();
        let mut blocks = vec![ColumnBlock {
            quantity: Quantity::Position,
            start: 0,
            columns: n,
        }];
        if with_velocities {
            blocks.push(ColumnBlock {
                quantity: Quantity::Velocity,
                start: n,
                columns: n,
            });
        }
        ColumnLayout {
            joints,
            axes: "xyz".into(),
            blocks,
        }
    }

    /// Total columns.
    pub fn width(&self) -> usize {
        self.blocks.iter().map(|b| b.columns).sum()
    }

    /// Column of `quantity` of joint index `joint`, axis `axis` (0..3).
    pub fn column(&self, quantity: Quantity, joint: usize, axis: usize) -> Option<usize> {
        let b = self.blocks.iter().find(|b| b.quantity == quantity)?;
        (joint < self.joints.len() && axis < 3).then_some(b.start + 3 * joint + axis)
    }
}

/// `[positions | velocities]` side by side (the layout of [`ColumnLayout::new`] with velocities).
pub fn with_velocities(data: ArrayView2<f64>) -> Array2<f64> {
    let n = data.ncols();
    let mut out = Array2::<f64>::zeros((data.nrows(), 2 * n));
    out.slice_mut(s![.., ..n]).assign(&data);
    out.slice_mut(s![.., n..]).assign(&velocities(data));
    out
}

/// Per-dimension normalisation `ŷ = (y − mean)/(max|y| + 1e−8)`, inverse `ŷ·(max + 1e−15) + mean`,
/// with `max|y|` taken on the uncentred data (SPEC §2). Stored in model bundles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Mean of every column over the training frames.
    pub mean: Vec<f64>,
    /// `max |y|` of every column over the training frames (uncentred).
    pub max_abs: Vec<f64>,
}

impl Normalizer {
    /// Statistics of the columns of `data` (`[frames, dims]`).
    pub fn fit(data: ArrayView2<f64>) -> Result<Normalizer, MotionError> {
        if data.nrows() == 0 {
            return Err(MotionError::Empty);
        }
        let mean: Array1<f64> = data.mean_axis(Axis(0)).ok_or(MotionError::Empty)?;
        let max_abs = data.fold_axis(Axis(0), 0.0f64, |m, &v| m.max(v.abs()));
        Ok(Normalizer {
            mean: mean.to_vec(),
            max_abs: max_abs.to_vec(),
        })
    }

    fn check(&self, data: &ArrayView2<f64>) -> Result<(), MotionError> {
        if data.ncols() != self.mean.len() || self.max_abs.len() != self.mean.len() {
            return Err(MotionError::ShapeMismatch {
                expected: self.mean.len(),
                got: data.ncols(),
            });
        }
        Ok(())
    }

    /// `(y − mean)/(max + 1e−8)`.
    pub fn normalize(&self, data: ArrayView2<f64>) -> Result<Array2<f64>, MotionError> {
        self.check(&data)?;
        let mut out = data.to_owned();
        for mut row in out.rows_mut() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = (*v - self.mean[c]) / (self.max_abs[c] + NORM_EPS_FORWARD);
            }
        }
        Ok(out)
    }

    /// `ŷ·(max + 1e−15) + mean`.
    pub fn denormalize(&self, data: ArrayView2<f64>) -> Result<Array2<f64>, MotionError> {
        self.check(&data)?;
        let mut out = data.to_owned();
        for mut row in out.rows_mut() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = *v * (self.max_abs[c] + NORM_EPS_INVERSE) + self.mean[c];
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn velocities_start_at_zero() {
        let p = array![[1.0, 2.0], [2.0, 4.0], [4.0, 8.0]];
        assert_eq!(
            velocities(p.view()),
            array![[0.0, 0.0], [1.0, 2.0], [2.0, 4.0]]
        );
    }

    #[test]
    fn normalisation_round_trips_and_bounds() {
        let y = array![[1.0, -3.0], [3.0, 5.0], [2.0, 1.0]];
        let n = Normalizer::fit(y.view()).unwrap();
        assert_eq!(n.mean, vec![2.0, 1.0]);
        assert_eq!(n.max_abs, vec![3.0, 5.0]);
        let z = n.normalize(y.view()).unwrap();
        assert!(z.iter().all(|v| v.abs() <= 1.0));
        let back = n.denormalize(z.view()).unwrap();
        assert!(back.iter().zip(&y).all(|(a, b)| (a - b).abs() < 1e-7));
    }

    #[test]
    fn hip_centre_zeroes_the_root() {
        let mut p = array![[1.0, 2.0, 3.0, 4.0, 6.0, 8.0]];
        hip_center(p.view_mut(), 0).unwrap();
        assert_eq!(p, array![[0.0, 0.0, 0.0, 3.0, 4.0, 5.0]]);
    }
}
