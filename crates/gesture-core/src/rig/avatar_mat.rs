//! 4×4 matrices of [`super::avatar`]: products, glTF's column-major storage, nodes' TRS.

use serde_json::Value;

/// A 4×4 matrix, row-major.
pub(crate) type Mat4 = [[f64; 4]; 4];

pub(crate) fn identity() -> Mat4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

pub(crate) fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, c) in row.iter_mut().enumerate() {
            *c = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

pub(crate) fn from_column_major(c: &[f64]) -> Mat4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = c[4 * j + i];
        }
    }
    m
}

/// `T · R · S` of a translation, a quaternion `[x, y, z, w]` and a scale.
pub(crate) fn trs(t: &[f64; 3], q: &[f64; 4], s: &[f64; 3]) -> Mat4 {
    let r = crate::gltf::quaternion_matrix(*q).unwrap_or(crate::rotation::IDENTITY);
    let mut m = identity();
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = r[i][j] * s[j];
        }
        m[i][3] = t[i];
    }
    m
}

/// A node's rest local matrix (`matrix`, or its TRS), `None` where a number is missing.
pub(crate) fn node_matrix(node: &Value) -> Option<Mat4> {
    let nums = |key: &str| -> Option<Option<Vec<f64>>> {
        match node.get(key) {
            None => Some(None),
            Some(v) => v
                .as_array()?
                .iter()
                .map(Value::as_f64)
                .collect::<Option<Vec<f64>>>()
                .map(Some),
        }
    };
    if let Some(m) = nums("matrix")? {
        return (m.len() == 16).then(|| from_column_major(&m));
    }
    let t = nums("translation")?.unwrap_or(vec![0.0; 3]);
    let q = nums("rotation")?.unwrap_or(vec![0.0, 0.0, 0.0, 1.0]);
    let s = nums("scale")?.unwrap_or(vec![1.0; 3]);
    if t.len() != 3 || q.len() != 4 || s.len() != 3 {
        return None;
    }
    Some(trs(
        &[t[0], t[1], t[2]],
        &[q[0], q[1], q[2], q[3]],
        &[s[0], s[1], s[2]],
    ))
}
