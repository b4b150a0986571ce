//! One frame of the retargeting: each joint's rotation from the positions, its parent's rotation
//! in the same frame and its own in the frame before ([`State`]).

use super::{Aim, RetargetError, DEFAULT_ORDER};
use crate::rotation::{self, add, sub, Mat3, Vec3};
use crate::skeleton::{Channel, Joint, Skeleton};

fn axis_channel(axis: usize) -> Channel {
    match axis {
        0 => Channel::Xrotation,
        1 => Channel::Yrotation,
        _ => Channel::Zrotation,
    }
}

fn order_of(j: &Joint) -> [usize; 3] {
    match j.rotation_order().as_slice() {
        &[a, b, c] if a != b && b != c && a != c => [a, b, c],
        _ => DEFAULT_ORDER,
    }
}

/// Euler angles equal to `raw` as a rotation, chosen nearest to `prev` (the alternative
/// Tait–Bryan solution and ±360° shifts considered).
pub(super) fn unwrap_angles(raw: [f64; 3], prev: Option<[f64; 3]>) -> [f64; 3] {
    let Some(prev) = prev else { return raw };
    let near = |v: f64, p: f64| v + 360.0 * ((p - v) / 360.0).round();
    let alt = [raw[0] + 180.0, 180.0 - raw[1], raw[2] + 180.0];
    let mut best = raw;
    let mut best_cost = f64::INFINITY;
    for cand in [raw, alt] {
        let c = [
            near(cand[0], prev[0]),
            near(cand[1], prev[1]),
            near(cand[2], prev[2]),
        ];
        let cost: f64 = (0..3).map(|k| (c[k] - prev[k]).abs()).sum();
        if cost < best_cost {
            best_cost = cost;
            best = c;
        }
    }
    best
}

/// The rotations of one skeleton from joint positions, frame after frame: each frame's
/// rotations start from the last frame's (so bones turn the short way and angles unwrap), kept
/// in a [`State`].
pub(super) struct Retargeter<'a> {
    pub(super) joints: &'a [Joint],
    col: Vec<Option<usize>>,
    aim: Aim,
    orders: Vec<[usize; 3]>,
    translated: Vec<bool>,
    pub(super) out_skel: Skeleton,
    pub(super) first_col: Vec<usize>,
    drivers: Vec<Vec<usize>>,
}

/// Per joint, what a frame's rotations start from and leave for the next. A joint reads only
/// its own entries of the frame before and its parent's of the same frame, so the joints of
/// different subtrees can be run apart ([`super::split`]).
pub(super) struct State {
    prev_g: Vec<Mat3>,
    pub(super) g: Vec<Mat3>,
    prev_angles: Vec<Option<[f64; 3]>>,
    pub(super) recon: Vec<Vec3>,
    pairs: Vec<(Vec3, Vec3)>,
}

impl<'a> Retargeter<'a> {
    pub(super) fn new(
        skeleton: &'a Skeleton,
        col: Vec<Option<usize>>,
        aim: Aim,
    ) -> Result<Self, RetargetError> {
        let joints = skeleton.joints();

        // Output skeleton: same hierarchy and offsets, our channels.
        let orders: Vec<[usize; 3]> = joints.iter().map(order_of).collect();
        let translated: Vec<bool> = joints
            .iter()
            .map(|j| {
                !j.end_site && (j.parent.is_none() || j.channels.iter().any(|c| !c.is_rotation()))
            })
            .collect();
        let out_joints: Vec<Joint> = joints
            .iter()
            .zip(&orders)
            .zip(&translated)
            .map(|((j, order), &translated)| {
                let mut channels = Vec::new();
                if !j.end_site {
                    if translated {
                        channels.extend([
                            Channel::Xposition,
                            Channel::Yposition,
                            Channel::Zposition,
                        ]);
                    }
                    channels.extend(order.iter().map(|&a| axis_channel(a)));
                }
                Joint {
                    channels,
                    ..j.clone()
                }
            })
            .collect();
        let out_skel = Skeleton::new(out_joints)?;
        let first_col = out_skel.channel_offsets();

        // Swing child and twist children of every joint.
        let children = skeleton.children();
        let drivers: Vec<Vec<usize>> = children
            .iter()
            .map(|cs| {
                cs.iter()
                    .copied()
                    .filter(|&c| col[c].is_some() && rotation::norm(&joints[c].offset) > 1e-9)
                    .collect()
            })
            .collect();
        // In direction mode a joint that also carries bones with nowhere to point (legs when
        // the motion has none) keeps its rest rotation rather than swinging them with its one
        // aimed bone.
        let held: Vec<bool> = children
            .iter()
            .zip(&drivers)
            .map(|(cs, ds)| {
                aim == Aim::Directions
                    && ds.len() == 1
                    && cs.iter().any(|&c| {
                        col[c].is_none()
                            && !joints[c].end_site
                            && rotation::norm(&joints[c].offset) > 1e-9
                    })
            })
            .collect();
        let drivers = drivers
            .into_iter()
            .zip(&held)
            .map(|(ds, &h)| if h { Vec::new() } else { ds })
            .collect();
        Ok(Self {
            joints,
            col,
            aim,
            orders,
            translated,
            out_skel,
            first_col,
            drivers,
        })
    }

    /// The state before the first frame: the rest pose.
    pub(super) fn state(&self) -> State {
        let n = self.joints.len();
        State {
            prev_g: vec![rotation::IDENTITY; n],
            g: vec![rotation::IDENTITY; n],
            prev_angles: vec![None; n],
            recon: vec![[0.0; 3]; n],
            pairs: Vec::new(),
        }
    }

    /// An error naming the joint of the first position of frame `frame` (`row`) that is not
    /// finite.
    pub(super) fn check(&self, row: &[f64], frame: usize) -> Result<(), RetargetError> {
        match row.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(c) => {
                let j = self.col.iter().position(|&k| k == Some(c / 3)).unwrap_or(0);
                Err(RetargetError::NonFinite {
                    joint: self.joints[j].name.clone(),
                    frame,
                })
            }
        }
    }

    /// The next frame of joints `which` (parents before their children, each joint's parent
    /// among them or already done for this frame in `state`): `row` holds the frame's positions,
    /// `motion` gets the joints' channel values.
    pub(super) fn frame(
        &self,
        state: &mut State,
        which: impl IntoIterator<Item = usize>,
        row: &[f64],
        motion: &mut [f64],
    ) {
        let Self {
            joints,
            col,
            aim,
            orders,
            translated,
            first_col,
            drivers,
            ..
        } = self;
        let State {
            prev_g,
            g,
            prev_angles,
            recon,
            pairs,
        } = state;
        // Joints without a position are only asked for as drivers' parents in `Directions`
        // mode, where they have one whenever a child has (see `crate::rig`).
        let pos = |j: usize| -> Vec3 {
            match col[j] {
                Some(c) => [row[3 * c], row[3 * c + 1], row[3 * c + 2]],
                None => [0.0; 3],
            }
        };
        for j in which {
            let joint = &joints[j];
            if joint.end_site {
                g[j] = joint.parent.map_or(rotation::IDENTITY, |p| g[p]);
                continue;
            }
            // Where FK of the output puts this joint: bones are aimed from there, so a bone-length
            // mismatch in the positions stays local instead of accumulating down the chain.
            let fk = match joint.parent {
                None => pos(j),
                Some(_) if translated[j] => pos(j),
                Some(p) => add(&recon[p], &rotation::apply(&g[p], &joint.offset)),
            };
            recon[j] = fk;
            // Where this joint's bones are aimed from.
            let pj = match *aim {
                Aim::Directions if col[j].is_some() => pos(j),
                _ => fk,
            };
            let mut gj = match drivers[j].first() {
                None => joint.parent.map_or(rotation::IDENTITY, |p| g[p]),
                Some(&c) => {
                    // Where the child goes: its own position, or on a chain of one-child joints
                    // the point nearest to it from which its child can be reached exactly.
                    let ik = match aim {
                        Aim::Positions => ik_grandchild(joints, drivers, translated, j, c),
                        Aim::Directions => None,
                    };
                    let target = match ik {
                        Some(gc) => reach(
                            &pj,
                            rotation::norm(&joints[c].offset),
                            &pos(gc),
                            rotation::norm(&joints[gc].offset),
                            &pos(c),
                        ),
                        None => pos(c),
                    };
                    let d = sub(&target, &pj);
                    match (
                        rotation::normalized(&d),
                        rotation::normalized(&joints[c].offset),
                    ) {
                        (Some(o), Some(r)) => {
                            let a = rotation::apply(&prev_g[j], &r);
                            rotation::mul(&rotation::between(&a, &o), &prev_g[j])
                        }
                        _ => prev_g[j],
                    }
                }
            };
            if drivers[j].len() > 1 {
                // Several children fix the whole rotation: least squares over all of them.
                pairs.clear();
                pairs.extend(
                    drivers[j]
                        .iter()
                        .map(|&c| (joints[c].offset, sub(&pos(c), &pj))),
                );
                if let Some(best) = rotation::best_fit(pairs) {
                    gj = best;
                }
            }
            g[j] = gj;
            prev_g[j] = gj;
            let local = match joint.parent {
                None => gj,
                Some(p) => rotation::mul_tn(&g[p], &gj),
            };
            let angles = unwrap_angles(rotation::to_euler(orders[j], &local), prev_angles[j]);
            prev_angles[j] = Some(angles);
            let mut k = first_col[j];
            if translated[j] {
                let t = match joint.parent {
                    None => fk,
                    Some(p) => {
                        let gp = g[p];
                        let d = sub(&fk, &recon[p]);
                        rotation::apply(&transpose(&gp), &d)
                    }
                };
                for v in t {
                    motion[k] = v;
                    k += 1;
                }
            }
            for a in angles {
                motion[k] = a;
                k += 1;
            }
        }
    }
}

/// The grandchild that joint `j`'s bone towards its child `c` is aimed to reach (two-bone IK),
/// when `j` and `c` each drive one child, `c`'s position follows from `j`'s rotation, and the
/// grandchild is a real joint (not an End Site placed along the last bone).
fn ik_grandchild(
    joints: &[Joint],
    drivers: &[Vec<usize>],
    translated: &[bool],
    j: usize,
    c: usize,
) -> Option<usize> {
    match (drivers[j].as_slice(), drivers[c].as_slice()) {
        (&[_], &[gc]) if !translated[c] && !joints[gc].end_site => Some(gc),
        _ => None,
    }
}

/// The point `b` at distance `l1` from `a` from which `target` is at distance `l2` (the circle of
/// a two-bone chain's middle joint), nearest to `hint`. Out of reach (too far or too near), the
/// chain points straight at or away from the target, whichever comes nearer to it.
pub(super) fn reach(a: &Vec3, l1: f64, target: &Vec3, l2: f64, hint: &Vec3) -> Vec3 {
    let d = sub(target, a);
    let dist = rotation::norm(&d);
    let (Some(u), true) = (rotation::normalized(&d), l1 > 0.0 && dist > 1e-9) else {
        return *hint;
    };
    let cos = ((l1 * l1 + dist * dist - l2 * l2) / (2.0 * l1 * dist)).clamp(-1.0, 1.0);
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let h = sub(hint, a);
    let along = rotation::dot(&h, &u);
    let perp = [
        h[0] - along * u[0],
        h[1] - along * u[1],
        h[2] - along * u[2],
    ];
    // A hint on the line picks no side: any side keeps the target in reach.
    let w = rotation::normalized(&perp).unwrap_or_else(|| {
        let helper = if u[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        rotation::normalized(&rotation::cross(&u, &helper)).unwrap_or([0.0; 3])
    });
    [
        a[0] + l1 * (cos * u[0] + sin * w[0]),
        a[1] + l1 * (cos * u[1] + sin * w[1]),
        a[2] + l1 * (cos * u[2] + sin * w[2]),
    ]
}

fn transpose(m: &Mat3) -> Mat3 {
    [
        [m[0][0], m[1][0], m[2][0]],
        [m[0][1], m[1][1], m[2][1]],
        [m[0][2], m[1][2], m[2][2]],
    ]
}
