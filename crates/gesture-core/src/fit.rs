//! Rest skeletons fitted to joint positions whose bone lengths vary over time.
//!
//! A network's positions do not keep bone lengths: on the default model's output for a 20 s
//! clip a finger bone's length varies by several centimetres, and the rest offsets a bundle
//! carries (differences of the mean pose) are shorter than any typical frame, because averaging
//! positions that turn shortens the mean bone. A skeleton that rotations drive (BVH, glTF,
//! retargeting) can only follow such positions closely when its rest offsets are the *typical*
//! bones of the motion, so [`fit_offsets`] chooses them from the motion itself:
//!
//! - a bone whose parent joint has one child keeps the direction of its given rest offset (the
//!   rest pose still looks like the model's mean pose) and takes the median of its lengths over
//!   the frames;
//! - the children of a joint with several children (hips, chest, hands) move together with one
//!   rotation of that joint, so their offsets are fitted as one rigid layout: the layout that
//!   best matches every frame after that frame's best rotation (generalised Procrustes:
//!   alternate Horn's rotation per frame and the mean of the rotated-back offsets), each offset
//!   then scaled to its bone's median length.
//!
//! Bones that keep their rest lengths (motion read from a BVH, or forward kinematics of one)
//! keep their offsets exactly, and so does the layout of a joint whose children all keep
//! theirs; when every bone does, [`fit_offsets`] returns `None`. (A capture whose hips
//! translate below a fixed root, as Bandai's, has only that one bone refitted.)

use crate::motion::Joint;
use crate::rotation::{self, add, sub, Vec3};
use gesture_features::parallel::map_pieces;
use ndarray::ArrayView2;

/// A bone keeps its rest length when every frame's length is within this fraction of it (f32
/// rounding of positions in centimetres stays far below it).
const RIGID_TOLERANCE: f64 = 1e-4;
/// Rounds of the generalised Procrustes fit of a several-children layout (each one lowers the
/// squared error; the layouts of the default model settle within a few rounds).
const LAYOUT_ROUNDS: usize = 6;

/// Rest offsets that follow `rows` (`[frames, 3·joints]`, joint `j` axis `a` in column `3j+a`),
/// or `None` when every bone already keeps its length from `joints`' offsets (or there are no
/// frames). Roots, and the children of a joint whose children all keep their lengths, keep
/// their offsets.
pub fn fit_offsets(joints: &[Joint], rows: ArrayView2<f64>) -> Option<Vec<[f64; 3]>> {
    let frames = rows.nrows();
    if frames == 0 || rows.ncols() != 3 * joints.len() {
        return None;
    }
    let pos = |t: usize, j: usize| -> Vec3 {
        [rows[[t, 3 * j]], rows[[t, 3 * j + 1]], rows[[t, 3 * j + 2]]]
    };
    let bone = |t: usize, j: usize, p: usize| sub(&pos(t, j), &pos(t, p));

    // Median lengths, and whether the motion keeps the rest lengths.
    let mut median = vec![0.0; joints.len()];
    let mut rigid = vec![true; joints.len()];
    let mut lengths = Vec::with_capacity(frames);
    for (j, joint) in joints.iter().enumerate() {
        let Some(p) = joint.parent else { continue };
        lengths.clear();
        lengths.extend((0..frames).map(|t| rotation::norm(&bone(t, j, p))));
        let rest = rotation::norm(&joint.offset);
        let tol = RIGID_TOLERANCE * rest.max(1.0);
        rigid[j] = lengths.iter().all(|l| (l - rest).abs() <= tol);
        median[j] = median_of(&mut lengths);
    }
    if rigid.iter().all(|&r| r) {
        return None;
    }

    let mut children: Vec<Vec<usize>> = vec![Vec::new(); joints.len()];
    for (j, joint) in joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            children[p].push(j);
        }
    }
    let mut out: Vec<[f64; 3]> = joints.iter().map(|j| j.offset).collect();
    for (p, kids) in children.iter().enumerate() {
        // The layout of the children the joint's rotation moves: those with a length.
        let moving: Vec<usize> = kids.iter().copied().filter(|&c| median[c] > 0.0).collect();
        if kids.iter().all(|&c| rigid[c]) {
            continue;
        }
        for &c in kids {
            out[c] = scaled(&initial_direction(joints, c, frames, &bone), median[c]);
        }
        if moving.len() > 1 {
            fit_layout(&moving, p, frames, &bone, &mut out);
            for &c in &moving {
                out[c] = scaled(&out[c], median[c]);
            }
        }
    }
    Some(out)
}

/// The rest direction of bone `c`: its given offset's, or where that is zero the direction of
/// its mean over the frames.
fn initial_direction(
    joints: &[Joint],
    c: usize,
    frames: usize,
    bone: &impl Fn(usize, usize, usize) -> Vec3,
) -> Vec3 {
    if let Some(d) = rotation::normalized(&joints[c].offset) {
        return d;
    }
    let p = joints[c].parent.unwrap_or(c);
    let mut sum = [0.0; 3];
    for t in 0..frames {
        sum = add(&sum, &bone(t, c, p));
    }
    rotation::normalized(&sum).unwrap_or([0.0; 3])
}

/// Generalised Procrustes for the children `kids` of joint `p`: `out[c]` starts as a guess of
/// each child's rest offset and ends as the rigid layout nearest to all frames. The frames'
/// rotations are fitted in pieces on the pool's threads; their sums are taken in frame order, so
/// the layout is the same to the bit for any number of threads.
fn fit_layout(
    kids: &[usize],
    p: usize,
    frames: usize,
    bone: &(impl Fn(usize, usize, usize) -> Vec3 + Sync),
    out: &mut [[f64; 3]],
) {
    for _ in 0..LAYOUT_ROUNDS {
        let guess: Vec<Vec3> = kids.iter().map(|&c| out[c]).collect();
        // Per piece, each frame's children turned back into the joint's rest frame (Rᵀ v, R the
        // frame's best rotation), `kids.len()` vectors a frame; a frame whose children do not
        // fix a rotation (all in a line) says nothing and is left out.
        let pieces = map_pieces(0..frames, 1, |range| {
            let mut pairs: Vec<(Vec3, Vec3)> = Vec::with_capacity(kids.len());
            let mut backs: Vec<Vec3> = Vec::with_capacity(range.len() * kids.len());
            for t in range {
                pairs.clear();
                pairs.extend(guess.iter().zip(kids).map(|(g, &c)| (*g, bone(t, c, p))));
                let Some(r) = rotation::best_fit(&pairs) else {
                    continue;
                };
                backs.extend(pairs.iter().map(|(_, v)| {
                    [
                        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
                        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
                        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
                    ]
                }));
            }
            backs
        });
        let mut sums = vec![[0.0; 3]; kids.len()];
        let mut counted = 0usize;
        for frame in pieces
            .iter()
            .flat_map(|backs| backs.chunks_exact(kids.len()))
        {
            for (s, back) in sums.iter_mut().zip(frame) {
                *s = add(s, back);
            }
            counted += 1;
        }
        if counted == 0 {
            return;
        }
        for (&c, s) in kids.iter().zip(&sums) {
            let n = counted as f64;
            out[c] = [s[0] / n, s[1] / n, s[2] / n];
        }
    }
}

/// The median of `values` (sorted in place); 0 for none.
fn median_of(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

fn scaled(v: &Vec3, length: f64) -> Vec3 {
    match rotation::normalized(v) {
        Some(d) => [d[0] * length, d[1] * length, d[2] * length],
        None => [0.0; 3],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn joint(name: &str, parent: Option<usize>, offset: [f64; 3]) -> Joint {
        Joint {
            name: name.into(),
            parent,
            offset,
        }
    }

    /// A root with two children in a rigid layout that turns about y, and a chain bone whose
    /// length alternates between 9 and 11.
    fn turning(frames: usize) -> (Vec<Joint>, Array2<f64>) {
        let joints = vec![
            joint("root", None, [0.0; 3]),
            joint("a", Some(0), [1.0, 0.0, 0.0]),
            joint("b", Some(0), [0.0, 1.0, 0.0]),
            joint("tip", Some(1), [1.0, 0.0, 0.0]),
        ];
        let mut rows = Array2::zeros((frames, 12));
        for t in 0..frames {
            let r = rotation::axis_rotation(1, 40.0 * t as f64);
            let a = rotation::apply(&r, &[4.0, 0.0, 0.0]);
            let b = rotation::apply(&r, &[0.0, 3.0, 2.0]);
            let len = if t % 2 == 0 { 9.0 } else { 11.0 };
            let tip = add(&a, &rotation::apply(&r, &[len, 0.0, 0.0]));
            for (j, v) in [[0.0; 3], a, b, tip].iter().enumerate() {
                for k in 0..3 {
                    rows[[t, 3 * j + k]] = v[k];
                }
            }
        }
        (joints, rows)
    }

    #[test]
    fn layouts_and_lengths_come_from_the_motion() {
        let (joints, rows) = turning(9);
        let fitted = fit_offsets(&joints, rows.view()).expect("lengths vary");
        // The rigid layout is recovered exactly (up to one rotation: the first guess fixes it).
        let dot_ab = rotation::dot(&fitted[1], &fitted[2]);
        assert!((rotation::norm(&fitted[1]) - 4.0).abs() < 1e-9);
        assert!((rotation::norm(&fitted[2]) - 13f64.sqrt()).abs() < 1e-9);
        assert!(dot_ab.abs() < 1e-9, "{dot_ab}");
        // The chain bone keeps its direction and takes the median length (9, 11 → 10 for 9
        // frames: five 9s and four 11s give 9).
        assert_eq!(fitted[3], [9.0, 0.0, 0.0]);
        assert_eq!(fitted[0], [0.0; 3]);
    }

    /// Three children whose layout wobbles and whose lengths vary from frame to frame, with
    /// frames where all three lie in a line (no rotation: left out of the sums).
    fn wobbling(frames: usize) -> (Vec<Joint>, Array2<f64>) {
        let joints = vec![
            joint("root", None, [0.0; 3]),
            joint("a", Some(0), [1.0, 0.0, 0.0]),
            joint("b", Some(0), [0.0, 1.0, 0.0]),
            joint("c", Some(0), [0.0, 0.0, 1.0]),
        ];
        let mut rows = Array2::zeros((frames, 12));
        for t in 0..frames {
            let w = (t as f64 * 0.37).sin();
            let r = rotation::mul(
                &rotation::axis_rotation(1, 7.0 * t as f64),
                &rotation::axis_rotation(0, 3.0 * t as f64),
            );
            let kids = if t % 97 == 5 {
                [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-3.0, 0.0, 0.0]]
            } else {
                [
                    [4.0 + w, 0.1 * w, 0.0],
                    [0.2, 3.0 - w, 0.5],
                    [0.0, 0.3 * w, 2.0 + w],
                ]
            };
            for (j, v) in kids.iter().enumerate() {
                let v = rotation::apply(&r, v);
                for k in 0..3 {
                    rows[[t, 3 * (j + 1) + k]] = v[k];
                }
            }
        }
        (joints, rows)
    }

    #[test]
    fn layouts_are_the_same_to_the_bit_on_any_number_of_threads() {
        let (joints, rows) = wobbling(1000);
        let on = |threads: usize| {
            crate::test_pool(threads)
                .install(|| fit_offsets(&joints, rows.view()).expect("lengths vary"))
        };
        let one = on(1);
        assert!(one[1..].iter().all(|o| rotation::norm(o) > 1.0), "{one:?}");
        for threads in [2, 3, 8] {
            let bits = |o: &Vec<[f64; 3]>| -> Vec<u64> {
                o.iter().flatten().map(|v| v.to_bits()).collect()
            };
            assert_eq!(bits(&on(threads)), bits(&one), "{threads} threads");
        }
    }

    #[test]
    fn rigid_motion_keeps_its_skeleton() {
        let joints = vec![
            joint("root", None, [0.0; 3]),
            joint("a", Some(0), [0.0, 2.0, 0.0]),
        ];
        let mut rows = Array2::zeros((3, 6));
        for t in 0..3 {
            let v = rotation::apply(
                &rotation::axis_rotation(2, 30.0 * t as f64),
                &[0.0, 2.0, 0.0],
            );
            for k in 0..3 {
                rows[[t, 3 + k]] = v[k] as f32 as f64;
            }
        }
        assert_eq!(fit_offsets(&joints, rows.view()), None);
        assert_eq!(fit_offsets(&joints, Array2::zeros((0, 6)).view()), None);
    }
}
