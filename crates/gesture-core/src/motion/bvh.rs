//! Motion as an animated BVH: joint rotations fitted to the positions (see
//! [`crate::retarget`]) on a skeleton built from the motion's joints, with rest offsets fitted
//! to the positions where their bone lengths vary ([`crate::fit`]).

use super::{Joint, Motion, MotionError};
use crate::bvh::Bvh;
use crate::retarget::{rows_to_bvh, RetargetError};
use crate::skeleton::{Channel, Joint as BvhJoint, Skeleton, SkeletonError};

/// Why a motion cannot be written as BVH.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ToBvhError {
    /// The motion lacks names, parents or offsets.
    #[error(transparent)]
    Motion(#[from] MotionError),
    /// Its joints do not form a skeleton.
    #[error("the motion's skeleton: {0}")]
    Skeleton(#[from] SkeletonError),
    /// Positions could not be turned into joint rotations.
    #[error(transparent)]
    Retarget(#[from] RetargetError),
}

/// The BVH skeleton of `joints`: the root carries position and rotation channels, every other
/// joint ZXY rotations; leaf joints get an End Site along their bone (a third of its length).
pub fn skeleton(joints: &[Joint]) -> Result<Skeleton, SkeletonError> {
    let rot = [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];
    let mut out: Vec<BvhJoint> = joints
        .iter()
        .map(|j| BvhJoint {
            name: j.name.clone(),
            parent: j.parent,
            offset: j.offset,
            channels: if j.parent.is_none() {
                [Channel::Xposition, Channel::Yposition, Channel::Zposition]
                    .into_iter()
                    .chain(rot)
                    .collect()
            } else {
                rot.to_vec()
            },
            end_site: false,
        })
        .collect();
    for (i, j) in joints.iter().enumerate() {
        if !joints.iter().any(|c| c.parent == Some(i)) && j.parent.is_some() {
            let o = j.offset;
            out.push(BvhJoint {
                name: format!("{}_End", j.name),
                parent: Some(i),
                offset: [o[0] / 3.0, o[1] / 3.0, o[2] / 3.0],
                channels: vec![],
                end_site: true,
            });
        }
    }
    Skeleton::new(order_depth_first(out))
}

/// Reorders joints so that every joint's subtree follows it (BVH's nesting), keeping parents
/// before children and sibling order.
fn order_depth_first(joints: Vec<BvhJoint>) -> Vec<BvhJoint> {
    let n = joints.len();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, j) in joints.iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut stack: Vec<usize> = (0..n)
        .filter(|&i| joints[i].parent.is_none())
        .rev()
        .collect();
    while let Some(i) = stack.pop() {
        order.push(i);
        stack.extend(children[i].iter().rev());
    }
    let mut new_index = vec![0; n];
    for (k, &i) in order.iter().enumerate() {
        new_index[i] = k;
    }
    order
        .into_iter()
        .map(|i| {
            let mut j = joints[i].clone();
            j.parent = j.parent.map(|p| new_index[p]);
            j
        })
        .collect()
}

/// `motion` as an animated BVH on the skeleton of its joints ([`skeleton`]). Rotations are
/// computed a frame at a time, so only the BVH's channels are held. The skeleton's offsets are
/// [`Motion::rest_offsets`]: a model's typical bones when its bundle measured them, else those
/// fitted to the motion ([`crate::fit::fit_offsets`]) when it does not keep its bone lengths (a
/// network's output), so that the skeleton's joints land near the positions; motion that keeps
/// them keeps its skeleton.
pub fn to_bvh(motion: &Motion) -> Result<Bvh, ToBvhError> {
    let mut joints = motion.joints()?;
    for (j, o) in joints.iter_mut().zip(motion.rest_offsets()?) {
        j.offset = o;
    }
    let skel = skeleton(&joints)?;
    // Order the position columns as the BVH skeleton orders its joints.
    let names = skel.names();
    let src: Vec<Option<usize>> = names
        .iter()
        .map(|name| joints.iter().position(|j| &j.name == name))
        .collect();
    let bvh_joints = skel.joints();
    let rows = motion.rows();
    Ok(rows_to_bvh(
        &skel,
        &names,
        motion.fps(),
        motion.frames(),
        |t, row| {
            for (k, s) in src.iter().enumerate() {
                for a in 0..3 {
                    row[3 * k + a] = match s {
                        Some(j) => rows[[t, 3 * j + a]],
                        None => f64::NAN,
                    };
                }
            }
            // End sites are not in the motion: place them along their parent's bone.
            for (k, joint) in bvh_joints.iter().enumerate() {
                if joint.end_site {
                    let p = joint.parent.expect("end sites have parents");
                    let gp = bvh_joints[p].parent.expect("leaf joints have parents");
                    for a in 0..3 {
                        let (pp, gpp) = (row[3 * p + a], row[3 * gp + a]);
                        row[3 * k + a] = pp + (pp - gpp) / 3.0;
                    }
                }
            }
        },
    )?)
}
