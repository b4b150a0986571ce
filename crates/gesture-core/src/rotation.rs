//! 3×3 rotation matrices in f64: products, axis rotations, Euler angles in any order, and the
//! minimal rotation between two directions. Shared by forward kinematics and retargeting.

/// A row-major 3×3 matrix.
pub type Mat3 = [[f64; 3]; 3];
/// A 3-vector.
pub type Vec3 = [f64; 3];

/// The identity matrix.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `a · b`.
#[inline]
pub fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}

/// `aᵀ · b`.
#[inline]
pub fn mul_tn(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[0][i] * b[0][j] + a[1][i] * b[1][j] + a[2][i] * b[2][j];
        }
    }
    r
}

/// `m · v`.
#[inline]
pub fn apply(m: &Mat3, v: &Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// Rotation by `degrees` about coordinate axis `axis` (0 = x, 1 = y, 2 = z), right-handed.
#[inline]
pub fn axis_rotation(axis: usize, degrees: f64) -> Mat3 {
    let (s, c) = degrees.to_radians().sin_cos();
    match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// `m · R_axis(degrees)` in place, touching only the two columns the axis rotation mixes.
#[inline]
pub fn rotate_right(m: &mut Mat3, axis: usize, degrees: f64) {
    let (s, c) = degrees.to_radians().sin_cos();
    let (a, b) = match axis {
        0 => (1, 2),
        1 => (2, 0),
        _ => (0, 1),
    };
    for row in m.iter_mut() {
        let (ra, rb) = (row[a], row[b]);
        row[a] = c * ra + s * rb;
        row[b] = c * rb - s * ra;
    }
}

/// `R = R_{order[0]}(angles[0]) · R_{order[1]}(angles[1]) · R_{order[2]}(angles[2])` (intrinsic
/// rotations in BVH channel order, degrees).
pub fn from_euler(order: [usize; 3], angles: [f64; 3]) -> Mat3 {
    let a = axis_rotation(order[0], angles[0]);
    let b = axis_rotation(order[1], angles[1]);
    let c = axis_rotation(order[2], angles[2]);
    mul(&mul(&a, &b), &c)
}

/// Euler angles (degrees) with `from_euler(order, angles) == m` for a permutation `order` of the
/// three axes. In gimbal lock the last angle is set to 0.
pub fn to_euler(order: [usize; 3], m: &Mat3) -> [f64; 3] {
    let [i, j, k] = order;
    // +1 for cyclic orders (xyz, yzx, zxy), −1 for the others.
    let s = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    let sb = (s * m[i][k]).clamp(-1.0, 1.0);
    let b = sb.asin();
    let (a, c);
    if sb.abs() < 1.0 - 1e-12 {
        a = (-s * m[j][k]).atan2(m[k][k]);
        c = (-s * m[i][j]).atan2(m[i][i]);
    } else {
        // cos b = 0: only a ± c is defined; put it all in a.
        a = (s * m[k][j]).atan2(m[j][j]);
        c = 0.0;
    }
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// Rotation by `angle` radians about the unit vector `axis` (Rodrigues).
pub fn axis_angle(axis: &Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let [x, y, z] = *axis;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

/// Dot product.
#[inline]
pub fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product.
#[inline]
pub fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a + b`.
#[inline]
pub fn add(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a − b`.
#[inline]
pub fn sub(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `k · a`.
#[inline]
pub fn scale(a: &Vec3, k: f64) -> Vec3 {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// Euclidean norm.
#[inline]
pub fn norm(a: &Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// `a / |a|`, or `None` for a (near) zero vector.
pub fn normalized(a: &Vec3) -> Option<Vec3> {
    let n = norm(a);
    (n > 1e-12).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

/// The minimal rotation taking unit vector `a` onto unit vector `b` (about `a × b`). For opposite
/// vectors it turns by 180° about an axis perpendicular to `a`.
pub fn between(a: &Vec3, b: &Vec3) -> Mat3 {
    let c = dot(a, b).clamp(-1.0, 1.0);
    let axis = cross(a, b);
    let s = norm(&axis);
    if s < 1e-12 {
        if c > 0.0 {
            return IDENTITY;
        }
        // Any perpendicular axis will do for a half turn.
        let helper = if a[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let p = normalized(&cross(a, &helper)).unwrap_or([0.0, 0.0, 1.0]);
        return axis_angle(&p, std::f64::consts::PI);
    }
    let axis = [axis[0] / s, axis[1] / s, axis[2] / s];
    axis_angle(&axis, s.atan2(c))
}

/// The rotation `R` maximising `Σ vᵢ·(R rᵢ)` (least squares `Σ |R rᵢ − vᵢ|²` for fixed
/// lengths; Horn 1987, unit quaternions), or `None` when the pairs do not fix it (fewer than two
/// non-parallel directions).
pub fn best_fit(pairs: &[(Vec3, Vec3)]) -> Option<Mat3> {
    let mut s = [[0.0; 3]; 3];
    for (r, v) in pairs {
        for a in 0..3 {
            for b in 0..3 {
                s[a][b] += r[a] * v[b];
            }
        }
    }
    let n = [
        [
            s[0][0] + s[1][1] + s[2][2],
            s[1][2] - s[2][1],
            s[2][0] - s[0][2],
            s[0][1] - s[1][0],
        ],
        [
            s[1][2] - s[2][1],
            s[0][0] - s[1][1] - s[2][2],
            s[0][1] + s[1][0],
            s[2][0] + s[0][2],
        ],
        [
            s[2][0] - s[0][2],
            s[0][1] + s[1][0],
            -s[0][0] + s[1][1] - s[2][2],
            s[1][2] + s[2][1],
        ],
        [
            s[0][1] - s[1][0],
            s[2][0] + s[0][2],
            s[1][2] + s[2][1],
            -s[0][0] - s[1][1] + s[2][2],
        ],
    ];
    let (values, vectors) = symmetric_eigen4(n);
    let mut idx = [0, 1, 2, 3];
    idx.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
    let scale = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if scale <= 0.0 || values[idx[0]] - values[idx[1]] <= 1e-9 * scale {
        return None;
    }
    let q: Vec<f64> = (0..4).map(|k| vectors[k][idx[0]]).collect();
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (w, x, y, z) = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm);
    Some([
        [
            w * w + x * x - y * y - z * z,
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            w * w - x * x + y * y - z * z,
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            w * w - x * x - y * y + z * z,
        ],
    ])
}

/// Eigenvalues and eigenvectors (columns) of a symmetric 4×4 matrix by cyclic Jacobi rotations.
fn symmetric_eigen4(mut a: [[f64; 4]; 4]) -> ([f64; 4], [[f64; 4]; 4]) {
    let mut v = [[0.0; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|i| (0..4).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        let diag: f64 = (0..4).map(|i| a[i][i] * a[i][i]).sum();
        if off <= 1e-28 * diag || off < 1e-300 {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (rp, rq) = (a[p], a[q]);
                for (k, (&apk, &aqk)) in rp.iter().zip(rq.iter()).enumerate() {
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2], a[3][3]], v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Mat3, b: &Mat3, tol: f64) -> bool {
        (0..3).all(|i| (0..3).all(|j| (a[i][j] - b[i][j]).abs() < tol))
    }

    const ORDERS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];

    #[test]
    fn euler_round_trip_every_order() {
        let angle_sets = [
            [10.0, 20.0, 30.0],
            [-170.0, 45.0, 100.0],
            [5.0, -80.0, -60.0],
            [33.0, 90.0, 0.0],
            [-20.0, -90.0, 0.0],
            [0.0, 0.0, 0.0],
        ];
        for order in ORDERS {
            for angles in angle_sets {
                let m = from_euler(order, angles);
                let back = from_euler(order, to_euler(order, &m));
                assert!(close(&m, &back, 1e-9), "{order:?} {angles:?}");
            }
        }
    }

    #[test]
    fn best_fit_recovers_a_rotation() {
        let r = from_euler([2, 0, 1], [40.0, -25.0, 130.0]);
        let pts = [[1.0, 2.0, 0.5], [-3.0, 0.2, 1.0], [0.3, -1.0, 2.0]];
        let pairs: Vec<(Vec3, Vec3)> = pts.iter().map(|p| (*p, apply(&r, p))).collect();
        assert!(close(&best_fit(&pairs).unwrap(), &r, 1e-9));
        // One direction (or parallel ones) leaves the twist free.
        assert!(best_fit(&pairs[..1]).is_none());
        let par = [
            (pts[0], apply(&r, &pts[0])),
            ([2.0, 4.0, 1.0], apply(&r, &[2.0, 4.0, 1.0])),
        ];
        assert!(best_fit(&par).is_none());
    }

    #[test]
    fn rotate_right_matches_the_product() {
        let m = from_euler([0, 1, 2], [12.0, -40.0, 77.0]);
        for axis in 0..3 {
            let mut r = m;
            rotate_right(&mut r, axis, 33.0);
            assert!(close(&r, &mul(&m, &axis_rotation(axis, 33.0)), 1e-12));
        }
    }

    #[test]
    fn between_maps_a_onto_b() {
        let a = normalized(&[1.0, 2.0, -0.5]).unwrap();
        for b in [[0.0, 0.0, 1.0], [-a[0], -a[1], -a[2]], a] {
            let r = between(&a, &b);
            let got = apply(&r, &a);
            assert!((0..3).all(|i| (got[i] - b[i]).abs() < 1e-12));
            assert!(close(&mul_tn(&r, &r), &IDENTITY, 1e-12));
        }
    }
}
