//! The retargeting itself: per frame, where the rig's placed joints go (each paired bone along
//! the motion's bone, with the rig's length), then the rotations that point the rig's bones
//! there ([`crate::retarget`] in its direction mode).

use super::map::{self, Tree};
use super::{RetargetOptions, Retargeted, RigError};
use crate::bvh::Bvh;
use crate::fk::Fk;
use crate::motion::{Motion, MotionError};
use crate::retarget::{fit_rows, Aim};
use crate::rotation::{self, add, scale as mul, sub, Vec3};

/// How a rig joint's position is found each frame.
#[derive(Debug, Clone, Copy)]
enum Place {
    /// Paired with motion joint `source`; `up` is the nearest paired ancestor.
    Anchor { source: usize, up: Option<usize> },
    /// Between paired ancestor `a` and paired descendant `d`, at fraction `f` of the way.
    Between { a: usize, d: usize, f: f64 },
    /// Above the paired joint `d` with no paired ancestor (a dummy root): moves with it.
    Above { d: usize },
    /// Nothing paired around it: keeps its rest rotation.
    Free,
}

pub(crate) fn retarget(
    motion: &Motion,
    rig: &Bvh,
    aliases: &[Option<String>],
    options: &RetargetOptions,
) -> Result<Retargeted, RigError> {
    let snames = motion.names().ok_or(MotionError::Missing("joint names"))?;
    let sparents = motion.parents().ok_or(MotionError::Missing("parents"))?;
    let skel = &rig.skeleton;
    let joints = skel.joints();
    let tnames = skel.names();
    let tparents: Vec<Option<usize>> = joints.iter().map(|j| j.parent).collect();
    let target = Tree {
        names: &tnames,
        parents: &tparents,
        aliases,
    };
    let source = Tree {
        names: snames,
        parents: sparents,
        aliases: &[],
    };
    let pairs = map::anchors(&target, &source, options.map.as_ref())?;
    let n = joints.len();
    let rest = rest_positions(rig);

    // What has a paired joint in its subtree (children come after parents).
    let mut below = pairs.iter().map(Option::is_some).collect::<Vec<_>>();
    for j in (0..n).rev() {
        if let (true, Some(p)) = (below[j], tparents[j]) {
            below[p] = true;
        }
    }
    let paired_up = |mut j: usize| -> Option<usize> {
        while let Some(p) = tparents[j] {
            if pairs[p].is_some() {
                return Some(p);
            }
            j = p;
        }
        None
    };
    // The paired joint a chain of unpaired joints leads down to, when only one does.
    let paired_down = |mut j: usize| -> Option<usize> {
        loop {
            let kids: Vec<usize> = (0..n)
                .filter(|&c| tparents[c] == Some(j) && below[c])
                .collect();
            match kids.as_slice() {
                [c] if pairs[*c].is_some() => return Some(*c),
                [c] => j = *c,
                _ => return None,
            }
        }
    };
    let places: Vec<Place> = (0..n)
        .map(|t| match pairs[t] {
            Some(source) => Place::Anchor {
                source,
                up: paired_up(t),
            },
            None => match (paired_up(t), paired_down(t)) {
                (Some(a), Some(d)) => {
                    let along = path_length(&target, &rest, a, t);
                    let whole = path_length(&target, &rest, a, d);
                    Place::Between {
                        a,
                        d,
                        f: if whole > 0.0 { along / whole } else { 0.0 },
                    }
                }
                (None, Some(d)) => Place::Above { d },
                _ => Place::Free,
            },
        })
        .collect();

    let rows = motion.rows();
    let frames = motion.frames();
    let src = |f: usize, j: usize| -> Vec3 {
        [rows[[f, 3 * j]], rows[[f, 3 * j + 1]], rows[[f, 3 * j + 2]]]
    };
    // The ratio of the skeletons' sizes: their paired bones' lengths.
    let (mut rig_size, mut motion_size) = (0.0, 0.0);
    let mut lengths = Vec::with_capacity(frames);
    for (t, place) in places.iter().enumerate() {
        if let Place::Anchor {
            source: s,
            up: Some(a),
        } = *place
        {
            let sa = pairs[a].expect("anchors' ancestors are paired");
            lengths.clear();
            lengths.extend((0..frames).map(|f| rotation::norm(&sub(&src(f, s), &src(f, sa)))));
            lengths.sort_by(f64::total_cmp);
            if let Some(&m) = lengths.get(lengths.len() / 2) {
                motion_size += m;
                rig_size += rotation::norm(&sub(&rest[t], &rest[a]));
            }
        }
    }
    let scale = if motion_size > 0.0 {
        rig_size / motion_size
    } else {
        1.0
    };

    let col: Vec<Option<usize>> = places
        .iter()
        .enumerate()
        .map(|(t, p)| (!matches!(p, Place::Free)).then_some(t))
        .collect();
    let mut pos = vec![[0.0; 3]; n];
    let bvh = fit_rows(
        skel,
        &col,
        Aim::Directions,
        motion.fps(),
        frames,
        |f, row| {
            for t in 0..n {
                pos[t] = match places[t] {
                    Place::Anchor {
                        source: s,
                        up: None,
                    } => {
                        if options.in_place || frames == 0 {
                            rest[t]
                        } else {
                            let moved = sub(&src(f, s), &src(0, s));
                            add(&rest[t], &mul(&moved, scale))
                        }
                    }
                    Place::Anchor {
                        source: s,
                        up: Some(a),
                    } => {
                        let sa = pairs[a].expect("paired");
                        let length = rotation::norm(&sub(&rest[t], &rest[a]));
                        let dir = rotation::normalized(&sub(&src(f, s), &src(f, sa)))
                            .or_else(|| rotation::normalized(&sub(&rest[t], &rest[a])))
                            .unwrap_or([0.0; 3]);
                        add(&pos[a], &mul(&dir, length))
                    }
                    Place::Between { a, d, f: frac } => {
                        let (sa, sd) = (pairs[a].expect("paired"), pairs[d].expect("paired"));
                        let chord = sub(&src(f, sd), &src(f, sa));
                        let k = rotation::norm(&sub(&rest[d], &rest[a]))
                            / rotation::norm(&chord).max(1e-9);
                        let on = along_chain(&source, |j| src(f, j), sa, sd, frac);
                        add(&pos[a], &mul(&sub(&on, &src(f, sa)), k))
                    }
                    Place::Above { .. } | Place::Free => rest[t],
                };
            }
            // Dummy roots follow the joint below them (computed after it).
            for t in (0..n).rev() {
                if let Place::Above { d } = places[t] {
                    pos[t] = add(&rest[t], &sub(&pos[d], &rest[d]));
                }
            }
            for (k, v) in row.iter_mut().enumerate() {
                *v = pos[k / 3][k % 3];
            }
        },
    )?;

    let paired = pairs
        .iter()
        .enumerate()
        .filter_map(|(t, s)| s.map(|s| (tnames[t].clone(), snames[s].clone())))
        .collect();
    let at_rest = joints
        .iter()
        .enumerate()
        .filter(|(j, joint)| {
            !joint.end_site && !(0..n).any(|c| tparents[c] == Some(*j) && col[c].is_some())
        })
        .map(|(_, joint)| joint.name.clone())
        .collect();
    Ok(Retargeted {
        bvh,
        pairs: paired,
        at_rest,
        gltf: None,
    })
}

/// World positions of the rig at rest: every rotation zero, positions channels (the root's)
/// as in the first frame.
fn rest_positions(rig: &Bvh) -> Vec<Vec3> {
    let skel = &rig.skeleton;
    let mut values = vec![0.0; skel.channel_count()];
    if rig.motion.nrows() > 0 {
        let offsets = skel.channel_offsets();
        for (j, joint) in skel.joints().iter().enumerate() {
            for (k, c) in joint.channels.iter().enumerate() {
                if !c.is_rotation() {
                    values[offsets[j] + k] = rig.motion[[0, offsets[j] + k]];
                }
            }
        }
    }
    let fk = Fk::new(skel);
    let mut globals = vec![rotation::IDENTITY; skel.len()];
    let mut out = vec![0.0; 3 * skel.len()];
    fk.frame_into(&values, &mut globals, &mut out);
    out.chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// The rest length of the rig's joints from `a` down to `d`.
fn path_length(tree: &Tree, rest: &[Vec3], a: usize, d: usize) -> f64 {
    tree.path(a, d).map_or(0.0, |p| {
        p.windows(2)
            .map(|w| rotation::norm(&sub(&rest[w[1]], &rest[w[0]])))
            .sum()
    })
}

/// The point a fraction `frac` of the way from motion joint `a` to `d` along the motion's
/// chain between them (straight between them when `a` is not above `d`).
fn along_chain(tree: &Tree, at: impl Fn(usize) -> Vec3, a: usize, d: usize, frac: f64) -> Vec3 {
    let (pa, pd) = (at(a), at(d));
    let Some(path) = tree.path(a, d) else {
        return add(&pa, &mul(&sub(&pd, &pa), frac));
    };
    let points: Vec<Vec3> = path.iter().map(|&j| at(j)).collect();
    let lens: Vec<f64> = points
        .windows(2)
        .map(|w| rotation::norm(&sub(&w[1], &w[0])))
        .collect();
    let total: f64 = lens.iter().sum();
    let mut left = frac * total;
    for (w, len) in points.windows(2).zip(&lens) {
        if left <= *len && *len > 0.0 {
            return add(&w[0], &mul(&sub(&w[1], &w[0]), left / len));
        }
        left -= len;
    }
    pd
}
