//! A BVH's rest pose and per-frame local transforms in glTF terms: translations in metres and
//! rotations as unit quaternions `[x, y, z, w]`.

use super::GltfError;
use crate::bvh::Bvh;
use crate::rotation::{self, Mat3};

/// A joint's local rotation and translation in frame `frame` of a BVH's motion (`row`, the
/// joint's channels from column `first`): the product of its rotation channels in file order,
/// and its offset with position channels replacing the matching components ([`crate::fk`]'s
/// meaning).
pub(crate) fn channel_pose(
    joint: &crate::skeleton::Joint,
    row: ndarray::ArrayView1<f64>,
    first: usize,
    frame: usize,
) -> Result<(Mat3, [f64; 3]), GltfError> {
    let mut m = rotation::IDENTITY;
    let mut local = joint.offset;
    for (k, c) in joint.channels.iter().enumerate() {
        let value = row[first + k];
        if !value.is_finite() {
            return Err(GltfError::NonFinite {
                frame,
                joint: joint.name.clone(),
                value,
            });
        }
        if c.is_rotation() {
            rotation::rotate_right(&mut m, c.axis(), value);
        } else {
            local[c.axis()] = value;
        }
    }
    Ok((m, local))
}

/// The rotation matrix of a quaternion `[x, y, z, w]` (normalised first; `None` for a zero or
/// non-finite one).
pub(crate) fn quaternion_matrix(q: [f64; 4]) -> Option<Mat3> {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    if !(n.is_finite() && n > 1e-9) {
        return None;
    }
    let [x, y, z, w] = q.map(|c| c / n);
    Some([
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ])
}

/// The unit quaternion `[x, y, z, w]` of a rotation matrix (Shepperd's method: the largest of
/// the four squared components is taken from the trace, the others from off-diagonal sums, so no
/// branch divides by a small number). The sign is the one with `w ≥ 0` where that is decided.
pub fn quaternion_from_matrix(m: &Mat3) -> [f64; 4] {
    let trace = m[0][0] + m[1][1] + m[2][2];
    let q = if trace > 0.0 {
        let s = 2.0 * (1.0 + trace).sqrt();
        [
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            0.25 * s,
        ]
    } else if m[0][0] >= m[1][1] && m[0][0] >= m[2][2] {
        let s = 2.0 * (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt();
        [
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[2][1] - m[1][2]) / s,
        ]
    } else if m[1][1] >= m[2][2] {
        let s = 2.0 * (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt();
        [
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
            (m[0][2] - m[2][0]) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt();
        [
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
            (m[1][0] - m[0][1]) / s,
        ]
    };
    let q = normalise(q);
    if q[3] < 0.0 {
        q.map(|c| -c)
    } else {
        q
    }
}

/// `q` or `−q` (the same rotation), whichever lies on `prev`'s hemisphere (`prev · q ≥ 0`), so
/// that interpolating from `prev` to it takes the short way.
pub fn continue_hemisphere(prev: &[f64; 4], q: [f64; 4]) -> [f64; 4] {
    let dot: f64 = prev.iter().zip(&q).map(|(a, b)| a * b).sum();
    if dot < 0.0 {
        q.map(|c| -c)
    } else {
        q
    }
}

fn normalise(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    q.map(|c| c / n)
}

/// The skeleton's rest pose and animation, ready to be laid out as glTF.
#[derive(Debug, Clone)]
pub(super) struct Pose {
    /// Node names, one per skeleton joint (End Sites included).
    pub names: Vec<String>,
    /// Parent of every node.
    pub parents: Vec<Option<usize>>,
    /// Rest translation of every node (offset × scale), metres.
    pub rest: Vec<[f64; 3]>,
    /// Rest-pose world position of every node (rotations identity), metres.
    pub rest_world: Vec<[f64; 3]>,
    /// Keyframe times, seconds.
    pub times: Vec<f32>,
    /// `(node, quaternion per frame)` of every real joint.
    pub rotations: Vec<(usize, Vec<[f64; 4]>)>,
    /// `(node, translation per frame)` of the root and every joint with position channels.
    pub translations: Vec<(usize, Vec<[f64; 3]>)>,
}

impl Pose {
    /// Reads `bvh` (checking its shape, frame rate and values) with `scale` metres per unit.
    pub fn new(bvh: &Bvh, scale: f64) -> Result<Pose, GltfError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(GltfError::Scale(scale));
        }
        let skeleton = &bvh.skeleton;
        if skeleton.joint_count() == 0 {
            return Err(GltfError::NoJoints);
        }
        if skeleton.len() > usize::from(u16::MAX) + 1 {
            return Err(GltfError::TooManyJoints(skeleton.len()));
        }
        if bvh.motion.ncols() != skeleton.channel_count() {
            return Err(GltfError::ShapeMismatch {
                expected: skeleton.channel_count(),
                got: bvh.motion.ncols(),
            });
        }
        let frames = bvh.frames();
        if frames == 0 {
            return Err(GltfError::NoFrames);
        }
        let times = keyframe_times(bvh.frame_time, frames)?;
        let joints = skeleton.joints();
        let offsets = skeleton.channel_offsets();
        let rest: Vec<[f64; 3]> = joints.iter().map(|j| j.offset.map(|o| o * scale)).collect();
        let mut rest_world = Vec::with_capacity(joints.len());
        for (j, r) in joints.iter().zip(&rest) {
            let base = j.parent.map_or([0.0; 3], |p: usize| rest_world[p]);
            rest_world.push([base[0] + r[0], base[1] + r[1], base[2] + r[2]]);
        }
        let mut rotations = Vec::new();
        let mut translations = Vec::new();
        for (i, (j, &first)) in joints.iter().zip(&offsets).enumerate() {
            if j.end_site {
                continue;
            }
            let mut quats: Vec<[f64; 4]> = Vec::with_capacity(frames);
            let has_position = j.channels.iter().any(|c| !c.is_rotation());
            let mut moves = Vec::with_capacity(if has_position || i == 0 { frames } else { 0 });
            for (t, row) in bvh.motion.rows().into_iter().enumerate() {
                let (m, local) = channel_pose(j, row, first, t)?;
                let q = quaternion_from_matrix(&m);
                let q = match quats.last() {
                    Some(prev) => continue_hemisphere(prev, q),
                    None => q,
                };
                quats.push(q);
                if has_position || i == 0 {
                    moves.push(local.map(|v| v * scale));
                }
            }
            rotations.push((i, quats));
            if has_position || i == 0 {
                translations.push((i, moves));
            }
        }
        Ok(Pose {
            names: skeleton.names(),
            parents: joints.iter().map(|j| j.parent).collect(),
            rest,
            rest_world,
            times,
            rotations,
            translations,
        })
    }
}

/// `k · frame_time` seconds for every frame, in `f32`, checked to increase strictly.
pub(crate) fn keyframe_times(frame_time: f64, frames: usize) -> Result<Vec<f32>, GltfError> {
    if !(frame_time.is_finite() && frame_time > 0.0) {
        return Err(GltfError::FrameRate { frame_time });
    }
    let fps = 1.0 / frame_time;
    let times: Vec<f32> = (0..frames).map(|k| (k as f64 / fps) as f32).collect();
    if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
        return Err(GltfError::TimePrecision { frame: k + 1, fps });
    }
    Ok(times)
}
