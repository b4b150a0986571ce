//! The procedural body: one box per bone (from each joint to each of its children), in the rest
//! pose, skinned rigidly to the bone's parent joint, with flat normals.

/// Vertices and triangles of the body.
#[derive(Debug, Clone, Default)]
pub(super) struct Body {
    /// Rest-pose positions, metres.
    pub positions: Vec<[f32; 3]>,
    /// Unit normals.
    pub normals: Vec<[f32; 3]>,
    /// `JOINTS_0`: skin joint indices (the bone's parent joint, then three unused zeros).
    pub joints: Vec<[u16; 4]>,
    /// `WEIGHTS_0`: `[1, 0, 0, 0]`.
    pub weights: Vec<[f32; 4]>,
    /// Triangle indices, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
}

/// Bones shorter than this (metres) get no box.
const MIN_BONE: f64 = 1e-4;

/// A box along every bone `parent → child` of the rest pose `world` (metres). Its half-width is
/// 12 % of the bone's length, kept within 0.5–3 cm.
pub(super) fn body(parents: &[Option<usize>], world: &[[f64; 3]]) -> Body {
    let mut out = Body::default();
    for (child, parent) in parents.iter().enumerate() {
        let Some(parent) = *parent else { continue };
        let a = world[parent];
        let b = world[child];
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if length < MIN_BONE {
            continue;
        }
        let axis = d.map(|c| c / length);
        let half = (0.12 * length).clamp(0.005, 0.03);
        let (u, w) = perpendiculars(axis);
        // The other three influences carry weight 0 and, as glTF asks of unused ones, index 0.
        let influences = [parent as u16, 0, 0, 0];
        // Each face: its outward normal n and two edge directions e1, e2 with e1 × e2 = n.
        let faces = [
            (u, w, axis),
            (u.map(|c| -c), axis, w),
            (w, axis, u),
            (w.map(|c| -c), u, axis),
            (axis, u, w),
            (axis.map(|c| -c), w, u),
        ];
        for (n, e1, e2) in faces {
            // Half-extents along n, e1 and e2 in the box's own frame: `half` across, `length / 2`
            // along the bone.
            let extent = |v: [f64; 3]| {
                if dot(v, axis).abs() > 0.5 {
                    length / 2.0
                } else {
                    half
                }
            };
            let centre_of_box = [a[0] + d[0] / 2.0, a[1] + d[1] / 2.0, a[2] + d[2] / 2.0];
            let (hn, h1, h2) = (extent(n), extent(e1), extent(e2));
            let base = out.positions.len() as u32;
            for (s1, s2) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let p: [f64; 3] = std::array::from_fn(|k| {
                    centre_of_box[k] + n[k] * hn + e1[k] * h1 * s1 + e2[k] * h2 * s2
                });
                out.positions.push(p.map(|c| c as f32));
                out.normals.push(n.map(|c| c as f32));
                out.joints.push(influences);
                out.weights.push([1.0, 0.0, 0.0, 0.0]);
            }
            out.indices
                .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
    }
    out
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Two unit vectors `u`, `w` with `(u, w, axis)` right-handed and orthonormal.
fn perpendiculars(axis: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    // The coordinate axis least aligned with the bone.
    let helper = if axis[0].abs() <= axis[1].abs() && axis[0].abs() <= axis[2].abs() {
        [1.0, 0.0, 0.0]
    } else if axis[1].abs() <= axis[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let u = cross(axis, helper);
    let n = dot(u, u).sqrt();
    let u = u.map(|c| c / n);
    let w = cross(axis, u);
    // (u, w, axis): u × w = u × (axis × u) = axis (|u| = 1, u ⊥ axis).
    (u, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faces_wind_outwards() {
        let body = body(&[None, Some(0)], &[[0.0, 0.0, 0.0], [0.0, 0.3, 0.1]]);
        assert_eq!(body.positions.len(), 24);
        assert_eq!(body.indices.len(), 36);
        let centre = [0.0, 0.15, 0.05];
        for tri in body.indices.chunks(3) {
            let p: [[f64; 3]; 3] =
                std::array::from_fn(|v| body.positions[tri[v] as usize].map(f64::from));
            let e1 = std::array::from_fn(|k| p[1][k] - p[0][k]);
            let e2 = std::array::from_fn(|k| p[2][k] - p[0][k]);
            let n = cross(e1, e2);
            let out: [f64; 3] = std::array::from_fn(|k| p[0][k] - centre[k]);
            assert!(dot(n, out) > 0.0, "triangle {tri:?} faces inwards");
            let given = body.normals[tri[0] as usize].map(f64::from);
            assert!(dot(n, given) > 0.0);
        }
    }
}
