//! The frames of a long motion retargeted on several threads, to the same bits as on one.
//!
//! A joint's rotation in a frame depends on its own rotation in the frame before and on its
//! parent's in the same frame, nothing else ([`super::frame::State`]). So the skeleton is cut
//! into a trunk (the root and the joints down to where the body branches into limbs of about
//! equal weight) and groups of whole subtrees hanging from it: the trunk runs first over a block
//! of frames, then the groups run over the same block side by side on the pool's threads, each
//! from the trunk's rotations and positions of every frame and with a state of its own. Every
//! joint takes the same operations on the same values as in one pass, so the channels are the
//! same to the bit; only the order in which the joints are visited changes.

use super::frame::{Retargeter, State};
use super::RetargetError;
use crate::rotation::{Mat3, Vec3};
use crate::skeleton::Joint;
use ndarray::{s, Array2};
use rayon::prelude::*;

/// Frames retargeted between two handovers from the trunk to the groups: the block's positions
/// and each group's channels are held (a few hundred KiB for a 70-joint skeleton).
const BLOCK_FRAMES: usize = 256;

/// Motions shorter than this stay on one thread.
const MIN_FRAMES: usize = 64;

/// A skeleton cut into a trunk and groups of subtrees, joints in file order (parents first).
pub(super) struct Split {
    trunk: Vec<usize>,
    groups: Vec<Vec<usize>>,
}

impl Split {
    /// The cut for `joints` on the threads of the pool in scope, or `None` when one pass is as
    /// fast (one thread, a short motion, a skeleton that does not branch into limbs).
    pub(super) fn of(joints: &[Joint], frames: usize) -> Option<Split> {
        let threads = rayon::current_num_threads();
        if threads < 2 || frames < MIN_FRAMES {
            return None;
        }
        Self::for_threads(joints, threads)
    }

    /// The cut for `threads` threads that minimises the trunk's joints plus the largest group's
    /// (the time of a block), found by opening the heaviest subtree into its children one at a
    /// time; `None` when no cut beats one pass.
    fn for_threads(joints: &[Joint], threads: usize) -> Option<Split> {
        let n = joints.len();
        let cost = |j: usize| usize::from(!joints[j].end_site);
        let mut children = vec![Vec::new(); n];
        let mut weight: Vec<usize> = (0..n).map(cost).collect();
        for j in (0..n).rev() {
            if let Some(p) = joints[j].parent {
                children[p].push(j);
                weight[p] += weight[j];
            }
        }
        let mut frontier: Vec<usize> = (0..n).filter(|&j| joints[j].parent.is_none()).collect();
        let total: usize = frontier.iter().map(|&r| weight[r]).sum();
        let mut trunk = Vec::new();
        let mut trunk_cost = 0;
        let mut best: Option<(Vec<usize>, Vec<Vec<usize>>)> = None;
        let mut best_time = total;
        while trunk_cost < best_time {
            let bins = pack(&frontier, &weight, threads);
            let time = trunk_cost + bins.iter().map(|(w, _)| *w).max().unwrap_or(0);
            if time < best_time && bins.len() > 1 {
                best_time = time;
                best = Some((trunk.clone(), bins.into_iter().map(|(_, r)| r).collect()));
            }
            let Some(i) = (0..frontier.len()).max_by_key(|&i| (weight[frontier[i]], n - i)) else {
                break;
            };
            let open = frontier.swap_remove(i);
            if weight[open] == 0 {
                break;
            }
            trunk.push(open);
            trunk_cost += cost(open);
            frontier.extend(&children[open]);
        }
        let (mut trunk, roots) = best?;
        trunk.sort_unstable();
        let groups = roots
            .into_iter()
            .map(|rs| {
                let mut group = Vec::new();
                let mut stack = rs;
                while let Some(j) = stack.pop() {
                    group.push(j);
                    stack.extend(&children[j]);
                }
                group.sort_unstable();
                group
            })
            .collect();
        Some(Split { trunk, groups })
    }

    /// Retargets `motion.nrows()` frames of positions that `fill` writes (`3 · width` values a
    /// frame) into `motion`, block by block: the trunk on this thread, then the groups on the
    /// pool's.
    pub(super) fn run(
        &self,
        rt: &Retargeter<'_>,
        width: usize,
        motion: &mut Array2<f64>,
        mut fill: impl FnMut(usize, &mut [f64]),
    ) -> Result<(), RetargetError> {
        let (frames, channels) = motion.dim();
        let block = BLOCK_FRAMES.min(frames);
        let mut rows = Array2::<f64>::zeros((block, 3 * width));
        let mut trunk_state = rt.state();
        // Per trunk joint and frame of the block: its rotation and FK position, which the
        // groups' joints read from their parents.
        let mut handed: Vec<(Mat3, Vec3)> = Vec::with_capacity(block * self.trunk.len());
        let mut groups: Vec<Group> = self
            .groups
            .iter()
            .map(|joints| Group::new(rt, joints, block))
            .collect();
        for start in (0..frames).step_by(block) {
            let len = block.min(frames - start);
            for i in 0..len {
                let row = rows.row_mut(i).into_slice().expect("standard layout");
                fill(start + i, row);
                rt.check(row, start + i)?;
            }
            handed.clear();
            for i in 0..len {
                let row = rows.row(i).to_slice().expect("standard layout");
                let out = motion
                    .row_mut(start + i)
                    .into_slice()
                    .expect("standard layout");
                rt.frame(&mut trunk_state, self.trunk.iter().copied(), row, out);
                handed.extend(
                    self.trunk
                        .iter()
                        .map(|&t| (trunk_state.g[t], trunk_state.recon[t])),
                );
            }
            let block_rows = rows.slice(s![..len, ..]);
            groups.par_iter_mut().for_each(|group| {
                let mut out = vec![0.0; channels];
                for (i, row) in block_rows.outer_iter().enumerate() {
                    let from_trunk = &handed[i * self.trunk.len()..(i + 1) * self.trunk.len()];
                    for (&t, (g, recon)) in self.trunk.iter().zip(from_trunk) {
                        group.state.g[t] = *g;
                        group.state.recon[t] = *recon;
                    }
                    let row = row.to_slice().expect("standard layout");
                    rt.frame(
                        &mut group.state,
                        group.joints.iter().copied(),
                        row,
                        &mut out,
                    );
                    for (k, &c) in group.columns.iter().enumerate() {
                        group.channels[[i, k]] = out[c];
                    }
                }
            });
            for group in &groups {
                for (k, &c) in group.columns.iter().enumerate() {
                    motion
                        .slice_mut(s![start..start + len, c])
                        .assign(&group.channels.slice(s![..len, k]));
                }
            }
        }
        Ok(())
    }
}

/// A group's joints, the state they carry from block to block, and their channels of a block.
struct Group<'s> {
    joints: &'s [usize],
    state: State,
    /// The motion columns of the joints' channels.
    columns: Vec<usize>,
    /// `[block, columns]`.
    channels: Array2<f64>,
}

impl<'s> Group<'s> {
    fn new(rt: &Retargeter<'_>, joints: &'s [usize], block: usize) -> Self {
        let skeleton = rt.out_skel.joints();
        let columns: Vec<usize> = joints
            .iter()
            .flat_map(|&j| rt.first_col[j]..rt.first_col[j] + skeleton[j].channels.len())
            .collect();
        Group {
            joints,
            state: rt.state(),
            channels: Array2::zeros((block, columns.len())),
            columns,
        }
    }
}

/// `roots`' subtrees in `bins` groups of about equal `weight` (largest first into the lightest
/// group); empty groups left out. Each group: its weight and its subtree roots.
fn pack(roots: &[usize], weight: &[usize], bins: usize) -> Vec<(usize, Vec<usize>)> {
    let mut order: Vec<usize> = roots.to_vec();
    order.sort_by_key(|&r| std::cmp::Reverse(weight[r]));
    let mut groups: Vec<(usize, Vec<usize>)> = vec![(0, Vec::new()); bins.min(order.len())];
    for r in order {
        if let Some(lightest) = groups.iter_mut().min_by_key(|(w, _)| *w) {
            lightest.0 += weight[r];
            lightest.1.push(r);
        }
    }
    groups.retain(|(_, rs)| !rs.is_empty());
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Appends a joint (or an end site when `name` is empty) under `parent`; its index.
    fn add(joints: &mut Vec<Joint>, name: &str, parent: Option<usize>) -> usize {
        joints.push(Joint {
            name: if name.is_empty() {
                format!("{}_End", joints[parent.unwrap_or(0)].name)
            } else {
                name.into()
            },
            parent,
            offset: [0.0, 1.0, 0.0],
            channels: Vec::new(),
            end_site: name.is_empty(),
        });
        joints.len() - 1
    }

    /// Hips, spine and chest; a neck and head; two arms with five three-bone fingers each.
    fn upper_body() -> (Vec<Joint>, Vec<usize>, [Vec<usize>; 2]) {
        let mut j = Vec::new();
        let hips = add(&mut j, "Hips", None);
        let spine = add(&mut j, "Spine", Some(hips));
        let chest = add(&mut j, "Chest", Some(spine));
        let neck = add(&mut j, "Neck", Some(chest));
        let head = add(&mut j, "Head", Some(neck));
        add(&mut j, "", Some(head));
        let mut arms = [Vec::new(), Vec::new()];
        for (side, arm) in ["L", "R"].iter().zip(&mut arms) {
            let mut parent = chest;
            for part in ["Shoulder", "Arm", "ForeArm", "Hand"] {
                parent = add(&mut j, &format!("{side}{part}"), Some(parent));
                arm.push(parent);
            }
            let hand = parent;
            for finger in 0..5 {
                let mut p = hand;
                for bone in 0..3 {
                    p = add(&mut j, &format!("{side}Finger{finger}{bone}"), Some(p));
                    arm.push(p);
                }
                arm.push(add(&mut j, "", Some(p)));
            }
        }
        (j, vec![hips, spine, chest], arms)
    }

    #[test]
    fn the_trunk_ends_where_the_arms_branch_off() {
        let (joints, trunk, [left, right]) = upper_body();
        let split = Split::for_threads(&joints, 2).expect("two arms to share out");
        assert_eq!(split.trunk, trunk);
        assert_eq!(split.groups.len(), 2);
        // Each arm in a group of its own; the neck and head join one of them.
        let arm_of = |g: &Vec<usize>| {
            if left.iter().all(|j| g.contains(j)) {
                0
            } else {
                assert!(right.iter().all(|j| g.contains(j)), "{g:?}");
                1
            }
        };
        assert_ne!(arm_of(&split.groups[0]), arm_of(&split.groups[1]));
        // Every joint is in the trunk or in one group, once.
        let mut all: Vec<usize> = split.trunk.clone();
        all.extend(split.groups.iter().flatten());
        all.sort_unstable();
        assert_eq!(all, (0..joints.len()).collect::<Vec<_>>());
        for g in &split.groups {
            assert!(g.windows(2).all(|w| w[0] < w[1]), "parents first: {g:?}");
        }
    }

    #[test]
    fn one_thread_or_a_chain_is_not_split() {
        let (joints, _, _) = upper_body();
        assert!(Split::for_threads(&joints, 1).is_none());
        let mut chain = Vec::new();
        let mut parent = None;
        for k in 0..20 {
            parent = Some(add(&mut chain, &format!("J{k}"), parent));
        }
        add(&mut chain, "", parent);
        assert!(Split::for_threads(&chain, 4).is_none());
    }
}
