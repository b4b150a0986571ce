//! Forward kinematics: BVH channel values to global joint positions (f64 throughout).
//!
//! Local rotation from the channel order (`Zrotation Xrotation Yrotation` → `R = Rz·Rx·Ry`,
//! intrinsic, degrees); `p_child = p_parent + G_parent·offset_child`, `G_child = G_parent·R_child`.
//! Position channels replace the matching components of that joint's OFFSET (the root's are its
//! position; Bandai files carry them on every joint), as Blender's importer and PyMO read BVH.

use crate::bvh::Bvh;
use crate::motion::Motion;
use crate::rotation::{self, Mat3};
use crate::skeleton::Skeleton;
use ndarray::{Array2, ArrayView2};
use thiserror::Error;

/// Errors of forward kinematics.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum FkError {
    /// The motion matrix does not have one column per channel.
    #[error("motion has {got} columns but the skeleton has {expected} channels")]
    ShapeMismatch {
        /// Channels of the skeleton.
        expected: usize,
        /// Columns given.
        got: usize,
    },
    /// The file's frame rate or skeleton cannot describe a motion (e.g. a zero frame time).
    #[error("{0}")]
    Motion(String),
}

/// One joint's recipe, planned once per skeleton.
#[derive(Debug, Clone)]
struct JointPlan {
    parent: Option<usize>,
    offset: [f64; 3],
    /// `(axis, column)` of each rotation channel, in channel order.
    rotations: Vec<(usize, usize)>,
    /// Column of the x/y/z position channel, where present.
    positions: [Option<usize>; 3],
}

/// Forward kinematics planned for one skeleton; reusable for any number of frames.
#[derive(Debug, Clone)]
pub struct Fk {
    plan: Vec<JointPlan>,
    channels: usize,
}

impl Fk {
    /// Plans FK for `skeleton` (channel columns, rotation orders).
    pub fn new(skeleton: &Skeleton) -> Fk {
        let offsets = skeleton.channel_offsets();
        let plan = skeleton
            .joints()
            .iter()
            .zip(offsets)
            .map(|(j, first)| {
                let mut rotations = Vec::new();
                let mut positions = [None; 3];
                for (k, c) in j.channels.iter().enumerate() {
                    if c.is_rotation() {
                        rotations.push((c.axis(), first + k));
                    } else {
                        positions[c.axis()] = Some(first + k);
                    }
                }
                JointPlan {
                    parent: j.parent,
                    offset: j.offset,
                    rotations,
                    positions,
                }
            })
            .collect();
        Fk {
            plan,
            channels: skeleton.channel_count(),
        }
    }

    /// Number of joints (end sites included) this FK outputs.
    pub fn joints(&self) -> usize {
        self.plan.len()
    }

    /// FK of one frame: `values` holds the frame's channels, `globals` is scratch of one matrix
    /// per joint (left holding each joint's global rotation), `out` receives `joints*3`
    /// coordinates. Does not allocate. Panics if `values` is shorter than the skeleton's channel
    /// count or `globals`/`out` shorter than `joints()` / `3·joints()` (a caller bug, not input).
    pub fn frame_into(&self, values: &[f64], globals: &mut [Mat3], out: &mut [f64]) {
        for (i, jp) in self.plan.iter().enumerate() {
            let mut local = jp.offset;
            for (a, col) in jp.positions.iter().enumerate() {
                if let Some(c) = col {
                    local[a] = values[*c];
                }
            }
            // `local` becomes the global position, `g` the global rotation.
            let mut g = match jp.parent {
                None => rotation::IDENTITY,
                Some(p) => {
                    let g = globals[p];
                    let d = rotation::apply(&g, &local);
                    local = [
                        out[3 * p] + d[0],
                        out[3 * p + 1] + d[1],
                        out[3 * p + 2] + d[2],
                    ];
                    g
                }
            };
            for &(axis, col) in &jp.rotations {
                rotation::rotate_right(&mut g, axis, values[col]);
            }
            globals[i] = g;
            out[3 * i..3 * i + 3].copy_from_slice(&local);
        }
    }

    /// FK of every frame of `motion` (`[frames, channels]`): positions `[frames, joints·3]` in
    /// skeleton order.
    pub fn run(&self, motion: ArrayView2<f64>) -> Result<Array2<f64>, FkError> {
        if motion.ncols() != self.channels {
            return Err(FkError::ShapeMismatch {
                expected: self.channels,
                got: motion.ncols(),
            });
        }
        let n = self.plan.len();
        let mut data = Array2::<f64>::zeros((motion.nrows(), 3 * n));
        let mut globals = vec![rotation::IDENTITY; n];
        let mut values = Vec::with_capacity(self.channels);
        for (row, mut out) in motion.rows().into_iter().zip(data.rows_mut()) {
            values.clear();
            values.extend(row.iter().copied());
            match out.as_slice_mut() {
                Some(o) => self.frame_into(&values, &mut globals, o),
                None => {
                    let mut tmp = vec![0.0; 3 * n];
                    self.frame_into(&values, &mut globals, &mut tmp);
                    out.iter_mut().zip(tmp).for_each(|(d, s)| *d = s);
                }
            }
        }
        Ok(data)
    }
}

/// Global positions of every joint (end sites included) of every frame of `bvh`, named as the
/// skeleton names them, with its parents, offsets and end sites.
pub fn forward_kinematics(bvh: &Bvh) -> Result<Motion, FkError> {
    let data = Fk::new(&bvh.skeleton).run(bvh.motion.view())?;
    let joints = bvh.skeleton.joints();
    let motion = Motion::new(data, bvh.fps())
        .and_then(|m| m.with_names(bvh.skeleton.names()))
        .and_then(|m| m.with_parents(joints.iter().map(|j| j.parent).collect()))
        .and_then(|m| m.with_offsets(joints.iter().map(|j| j.offset).collect()))
        .and_then(|m| m.with_end_sites(joints.iter().map(|j| j.end_site).collect()))
        .map_err(|e| FkError::Motion(e.to_string()))?;
    Ok(motion)
}
