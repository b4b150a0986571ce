//! Joint positions to an animated BVH on a given skeleton (rest offsets fix the bone lengths).
//!
//! Joints are visited parents first; each bone is aimed from where the output's own FK puts
//! the joint (so bone-length mismatches in generated positions do not accumulate down a chain).
//! Per frame and joint, the global orientation is updated by the minimal rotation (swing) that
//! turns the bone towards its *first* child with a non-zero rest offset (file order) onto the
//! observed direction, starting from the joint's orientation in the previous frame (the rest
//! pose before the first frame), so the twist about the bone stays continuous. On a chain of
//! one-child joints (arm, spine, finger) the bone is aimed not at its child's position but at
//! the point nearest to it from which the grandchild can be reached with the next bone's length
//! (two-bone IK), so that positions whose bone lengths vary (a network's) still put wrists and
//! finger tips where they were: exact wherever the grandchild is in reach. A joint with
//! several non-parallel children (hips, chest, hands) takes instead the rotation that fits all
//! its children best in the least-squares sense (Horn's quaternion method), which is exact for
//! rigid input and spreads the error when generated positions do not keep bone lengths; with
//! parallel children it falls back to the first child's swing. Joints without children keep
//! their parent's orientation. The root's translation channels carry the root joint's position; other
//! joints that have position channels in the given skeleton (Bandai files animate the hips below
//! a fixed dummy root) keep them, holding the translation from the parent that reproduces the
//! observed position exactly; all other joints get the skeleton's rest offsets.
//! Rotation channels follow each joint's own order where it has three rotation channels, else
//! `Zrotation Xrotation Yrotation`; Euler angles are unwrapped to stay near the previous frame.

use crate::bvh::Bvh;
use crate::motion::Motion;
use crate::skeleton::Skeleton;
use frame::Retargeter;
use ndarray::Array2;
use thiserror::Error;

mod frame;
mod split;

/// Errors of positions → BVH.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum RetargetError {
    /// A skeleton joint has no positions.
    #[error("the positions have no joint '{name}' of the skeleton")]
    MissingJoint {
        /// Joint name.
        name: String,
    },
    /// The positions' frame rate is not positive.
    #[error("frame rate must be positive, got {0}")]
    BadRate(f64),
    /// The positions matrix does not have 3 columns per joint name.
    #[error("positions have {got} columns for {joints} joints")]
    ShapeMismatch {
        /// Joint names.
        joints: usize,
        /// Columns.
        got: usize,
    },
    /// A position is NaN or infinite.
    #[error("position of joint '{joint}' at frame {frame} is not finite")]
    NonFinite {
        /// Joint name.
        joint: String,
        /// 0-based frame.
        frame: usize,
    },
    /// The output skeleton is invalid.
    #[error("{0}")]
    Skeleton(#[from] crate::skeleton::SkeletonError),
}

/// Rotation order used when a joint has no complete set of rotation channels.
pub const DEFAULT_ORDER: [usize; 3] = [2, 0, 1];

/// Writes `positions` (matched to `skeleton` joints by name; every joint needs one) as BVH
/// motion on `skeleton`: root with 6 channels, other joints 3 rotation channels, end sites none.
pub fn positions_to_bvh(skeleton: &Skeleton, positions: &Motion) -> Result<Bvh, RetargetError> {
    let names: Vec<String> = match positions.names() {
        Some(n) => n.to_vec(),
        None => {
            return Err(RetargetError::ShapeMismatch {
                joints: 0,
                got: 3 * positions.joint_count(),
            })
        }
    };
    let rows = positions.rows();
    rows_to_bvh(
        skeleton,
        &names,
        positions.fps(),
        positions.frames(),
        |f, row| {
            for (r, &v) in row.iter_mut().zip(rows.row(f)) {
                *r = v;
            }
        },
    )
}

/// [`positions_to_bvh`] of `frames` frames whose positions `fill(frame, row)` writes (in
/// `joint_names` order, x y z each) one frame at a time, so that only the BVH motion is held.
pub fn rows_to_bvh(
    skeleton: &Skeleton,
    joint_names: &[String],
    fps: f64,
    frames: usize,
    fill: impl FnMut(usize, &mut [f64]),
) -> Result<Bvh, RetargetError> {
    let col = columns_of(skeleton, joint_names)?;
    fit_rows(skeleton, &col, Aim::Positions, fps, frames, fill)
}

/// How bones are aimed at the positions they are given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Aim {
    /// Joints should land on their positions: each bone is aimed from where the output's FK put
    /// its joint, with two-bone IK on one-child chains.
    Positions,
    /// Bones should point the way the positions' bones point (retargeting onto other
    /// proportions): each bone is aimed along its given joint's position minus its parent's.
    Directions,
}

/// The column of each skeleton joint in `joint_names` (every joint needs one).
fn columns_of(
    skeleton: &Skeleton,
    joint_names: &[String],
) -> Result<Vec<Option<usize>>, RetargetError> {
    skeleton
        .joints()
        .iter()
        .map(|j| {
            joint_names
                .iter()
                .position(|n| *n == j.name)
                .map(Some)
                .ok_or_else(|| RetargetError::MissingJoint {
                    name: j.name.clone(),
                })
        })
        .collect()
}

/// Rotations of `skeleton` for `frames` frames of positions that `fill` writes; `col[j]` is
/// the position (column triple) of joint `j`, `None` for a joint without one: a joint none of
/// whose children has a position keeps its rest rotation relative to its parent.
pub(crate) fn fit_rows(
    skeleton: &Skeleton,
    col: &[Option<usize>],
    aim: Aim,
    fps: f64,
    frames: usize,
    mut fill: impl FnMut(usize, &mut [f64]),
) -> Result<Bvh, RetargetError> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(RetargetError::BadRate(fps));
    }
    let width = col.iter().flatten().map(|&c| c + 1).max().unwrap_or(0);
    let rt = Retargeter::new(skeleton, col.to_vec(), aim)?;
    let mut motion = Array2::<f64>::zeros((frames, rt.out_skel.channel_count()));
    match split::Split::of(rt.joints, frames) {
        Some(plan) => plan.run(&rt, width, &mut motion, fill)?,
        None => {
            let mut state = rt.state();
            let mut row = vec![0.0; 3 * width];
            for f in 0..frames {
                fill(f, &mut row);
                rt.check(&row, f)?;
                let out = motion.row_mut(f).into_slice().expect("standard layout");
                rt.frame(&mut state, 0..rt.joints.len(), &row, out);
            }
        }
    }
    Ok(Bvh {
        skeleton: rt.out_skel,
        frame_time: 1.0 / fps,
        motion,
    })
}

#[cfg(test)]
mod tests {
    use super::frame::{reach, unwrap_angles};
    use super::*;
    use crate::rotation::{self, sub, Vec3};

    #[test]
    fn non_finite_positions_are_rejected() {
        let text = "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n\
                    End Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 2\nFrame Time: 0.05\n\
                    0 0 0\n10 0 0\n";
        let b = crate::bvh::parse_str(text).unwrap();
        let mut p = crate::fk::forward_kinematics(&b).unwrap();
        assert!(positions_to_bvh(&b.skeleton, &p).is_ok());
        p.rows_mut()[[1, 4]] = f64::NAN;
        let e = positions_to_bvh(&b.skeleton, &p).unwrap_err();
        assert_eq!(
            e,
            RetargetError::NonFinite {
                joint: "A_End".into(),
                frame: 1
            }
        );
    }

    #[test]
    fn two_bone_reach_lands_on_the_target_nearest_the_hint() {
        let dist = |a: &Vec3, b: &Vec3| rotation::norm(&sub(a, b));
        let a = [1.0, 2.0, 3.0];
        let target = [1.0, 2.0, 11.0];
        // 5 and 5 reach 8: the middle joint is 3 off the line, on the hint's side.
        let b = reach(&a, 5.0, &target, 5.0, &[1.0, 9.0, 7.0]);
        assert!((dist(&b, &a) - 5.0).abs() < 1e-12 && (dist(&b, &target) - 5.0).abs() < 1e-12);
        assert!(
            (b[1] - 5.0).abs() < 1e-12 && (b[2] - 7.0).abs() < 1e-12,
            "{b:?}"
        );
        // Out of reach the chain points at the target; too near, the longer first bone passes it.
        let far = reach(&a, 2.0, &target, 3.0, &[5.0, 2.0, 3.0]);
        assert!(dist(&far, &[1.0, 2.0, 5.0]) < 1e-12, "{far:?}");
        let near = reach(&a, 10.0, &target, 1.0, &[5.0, 2.0, 3.0]);
        assert!(dist(&near, &[1.0, 2.0, 13.0]) < 1e-12, "{near:?}");
        // A hint exactly on the line still gives a point of the circle.
        let on = reach(&a, 5.0, &target, 5.0, &[1.0, 2.0, 7.0]);
        assert!((dist(&on, &target) - 5.0).abs() < 1e-12 && (dist(&on, &a) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn alternative_euler_solution_is_the_same_rotation() {
        for order in [
            [0, 1, 2],
            [2, 0, 1],
            [2, 1, 0],
            [1, 0, 2],
            [0, 2, 1],
            [1, 2, 0],
        ] {
            let raw = [30.0, 50.0, -70.0];
            let a = rotation::from_euler(order, raw);
            let b = rotation::from_euler(order, unwrap_angles(raw, Some([210.0, 130.0, 110.0])));
            for i in 0..3 {
                for k in 0..3 {
                    assert!((a[i][k] - b[i][k]).abs() < 1e-12, "{order:?}");
                }
            }
        }
    }
}
