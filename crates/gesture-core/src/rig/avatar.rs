//! Motion on a glTF rig as something to draw: the skinned meshes of the user's file and, per
//! frame, the skinning matrix of every skin joint (linear blend skinning).
//!
//! **The mesh.** Every primitive of every node that has a mesh and a skin, drawn as triangles
//! (mode `TRIANGLES`, indexed or not; other modes are skipped), with its `POSITION`, `NORMAL`
//! (smooth normals computed from the triangles where the file has none), `JOINTS_0` and
//! `WEIGHTS_0` (unsigned byte or short joints; float or normalised byte or short weights) in
//! the skin's bind space, and its material's `baseColorFactor`. Textures, morph targets, further
//! joint/weight sets and meshes without a skin are not drawn. Sparse accessors are refused.
//!
//! **The matrices.** At frame `t` a skin joint's matrix is its node's animated world matrix
//! times the skin's inverse bind matrix, `M_k(t) = N_k(t) · B_k⁻¹`; a vertex goes to
//! `Σ w_i · M_{j_i}(t) · v`. The animated local rotations and the root's translation are the
//! ones [`super::gltf_out`] writes into the user's file (as f32, the file's precision), so a
//! drawing shows exactly what the written GLB holds; all other nodes keep their rest transform.

use super::gltf_in::GltfRig;
use super::gltf_out;
use super::Retargeted;
use crate::gltf::GltfError;
use serde_json::Value;

use super::avatar_mat::{from_column_major, identity, mul, node_matrix, trs, Mat4};

/// Why motion on a rig cannot be drawn as an avatar.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AvatarError {
    /// The rig is a BVH file: it has no body.
    #[error("the rig has no mesh to draw (a BVH skeleton): an avatar is a .glb, .gltf or .vrm")]
    NotGltf,
    /// The file's skinned meshes cannot be read.
    #[error("its skinned meshes: {0}")]
    Mesh(String),
    /// The file has no skinned triangle mesh.
    #[error("it has no skinned triangle mesh to draw")]
    NoMesh,
    /// The animation could not be computed.
    #[error(transparent)]
    Motion(#[from] GltfError),
}

/// Skinned meshes and their joints' matrices per frame, ready to draw (see the module's
/// documentation). All vertices of all primitives are in one list.
#[derive(Debug, Clone, PartialEq)]
pub struct Avatar {
    /// Bind-space vertex positions, `[vertex][xyz]` flattened (the file's units, metres).
    pub positions: Vec<f32>,
    /// Unit normals, `[vertex][xyz]` flattened.
    pub normals: Vec<f32>,
    /// Four joints per vertex, indices into the matrices' joints.
    pub joints: Vec<u16>,
    /// Four weights per vertex, as the file gives them.
    pub weights: Vec<f32>,
    /// The material's base colour per vertex, `[vertex][rgba]` flattened (linear).
    pub colours: Vec<f32>,
    /// Three vertex indices per triangle.
    pub indices: Vec<u32>,
    /// How many skin joints the matrices have per frame (all skins together).
    pub joint_count: usize,
    /// Frames per second of the motion.
    pub fps: f64,
    /// Per frame and joint the top three rows of `M_k(t)`, row-major: `frames × joints × 12`.
    pub matrices: Vec<f32>,
}

impl Avatar {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.matrices.len() / (12 * self.joint_count.max(1))
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len() / 3
    }

    /// Where vertex `v` is at `frame` (linear blend skinning, computed in f64), if both exist.
    pub fn skinned(&self, frame: usize, v: usize) -> Option<[f64; 3]> {
        if frame >= self.frames() || v >= self.vertex_count() {
            return None;
        }
        let p: Vec<f64> = self.positions[3 * v..3 * v + 3]
            .iter()
            .map(|&c| f64::from(c))
            .collect();
        let mut out = [0.0; 3];
        for i in 0..4 {
            let w = f64::from(self.weights[4 * v + i]);
            let j = usize::from(self.joints[4 * v + i]);
            let m = &self.matrices[(frame * self.joint_count + j) * 12..][..12];
            for (r, o) in out.iter_mut().enumerate() {
                let row = &m[4 * r..4 * r + 4];
                let x = f64::from(row[0]) * p[0] + f64::from(row[1]) * p[1];
                *o += w * (x + f64::from(row[2]) * p[2] + f64::from(row[3]));
            }
        }
        Some(out)
    }

    /// The smallest and largest corner of the skinned vertices at `frame`.
    pub fn bounds(&self, frame: usize) -> Option<([f64; 3], [f64; 3])> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for v in 0..self.vertex_count() {
            let p = self.skinned(frame, v)?;
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        Some((lo, hi))
    }
}

impl Retargeted {
    /// The rig's skinned meshes with this motion, to draw ([`Avatar`]); only for a glTF rig.
    pub fn avatar(&self) -> Result<Avatar, AvatarError> {
        let Some((rig, in_place)) = &self.gltf else {
            return Err(AvatarError::NotGltf);
        };
        let (rotations, root_moves) = gltf_out::animated(rig, &self.bvh, *in_place)?;
        build(rig, &rotations, &root_moves, 1.0 / self.bvh.frame_time)
    }
}

fn mesh_err(s: impl Into<String>) -> AvatarError {
    AvatarError::Mesh(s.into())
}

fn build(
    rig: &GltfRig,
    rotations: &[Vec<[f64; 4]>],
    root_moves: &[[f64; 3]],
    fps: f64,
) -> Result<Avatar, AvatarError> {
    let doc = &rig.json;
    let nodes = array(doc, "nodes");
    let n = nodes.len();
    let mut rest = Vec::with_capacity(n);
    for (i, node) in nodes.iter().enumerate() {
        rest.push(node_matrix(node).ok_or_else(|| mesh_err(format!("node {i}'s transform")))?);
    }
    let mut parent = vec![None; n];
    for (i, node) in nodes.iter().enumerate() {
        for c in node
            .get("children")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            if let Some(c) = c.as_u64().and_then(|c| usize::try_from(c).ok()) {
                if c < n {
                    parent[c] = Some(i);
                }
            }
        }
    }
    // Parents before children.
    let mut order = Vec::with_capacity(n);
    let mut placed = vec![false; n];
    for i in 0..n {
        let mut chain = vec![i];
        while let Some(p) = parent[chain[chain.len() - 1]] {
            if placed[p] || chain.len() > n {
                break;
            }
            chain.push(p);
        }
        for &k in chain.iter().rev() {
            if !placed[k] {
                placed[k] = true;
                order.push(k);
            }
        }
    }

    let mut out = Avatar {
        positions: Vec::new(),
        normals: Vec::new(),
        joints: Vec::new(),
        weights: Vec::new(),
        colours: Vec::new(),
        indices: Vec::new(),
        joint_count: 0,
        fps,
        matrices: Vec::new(),
    };
    // Skins drawn, with the first index of their joints and their inverse bind matrices.
    let skins = array(doc, "skins");
    let mut skin_base: Vec<Option<usize>> = vec![None; skins.len()];
    let mut skin_joints: Vec<(usize, Mat4)> = Vec::new();
    let meshes = array(doc, "meshes");
    for (i, node) in nodes.iter().enumerate() {
        let (Some(m), Some(s)) = (index(node, "mesh"), index(node, "skin")) else {
            continue;
        };
        let mesh = meshes
            .get(m)
            .ok_or_else(|| mesh_err(format!("node {i} names a missing mesh {m}")))?;
        let skin = skins
            .get(s)
            .ok_or_else(|| mesh_err(format!("node {i} names a missing skin {s}")))?;
        let list: Vec<usize> = array(skin, "joints")
            .iter()
            .filter_map(|j| j.as_u64().and_then(|j| usize::try_from(j).ok()))
            .collect();
        let base = match skin_base[s] {
            Some(b) => b,
            None => {
                let ibm = match index(skin, "inverseBindMatrices") {
                    Some(a) => accessor(rig, a)?.0,
                    None => Vec::new(),
                };
                let b = skin_joints.len();
                for (k, &j) in list.iter().enumerate() {
                    if j >= n {
                        return Err(mesh_err(format!("skin {s} names a missing node {j}")));
                    }
                    let inv = match ibm.get(16 * k..16 * k + 16) {
                        Some(c) => from_column_major(c),
                        None => identity(),
                    };
                    skin_joints.push((j, inv));
                }
                skin_base[s] = Some(b);
                b
            }
        };
        for (p, prim) in array(mesh, "primitives").iter().enumerate() {
            let what = format!("mesh {m} primitive {p}");
            primitive(rig, prim, base, list.len(), &what, &mut out)?;
        }
    }
    if out.indices.is_empty() {
        return Err(AvatarError::NoMesh);
    }
    if skin_joints.len() > usize::from(u16::MAX) {
        return Err(mesh_err(format!(
            "{} skin joints, at most 65535",
            skin_joints.len()
        )));
    }
    out.joint_count = skin_joints.len();

    let frames = root_moves.len();
    out.matrices.reserve(frames * skin_joints.len() * 12);
    let mut world = vec![identity(); n];
    for (t, root) in root_moves.iter().enumerate() {
        let mut local = rest.clone();
        for (k, (rj, quats)) in rig.joints.iter().zip(rotations).enumerate() {
            let q = quats
                .get(t)
                .copied()
                .unwrap_or([0.0, 0.0, 0.0, 1.0])
                .map(f32_of);
            let tr = if k == 0 { *root } else { rj.local.t };
            let tr = if k == 0 { tr.map(f32_of) } else { tr };
            local[rj.node] = trs(&tr, &q, &[rj.local.s; 3]);
        }
        for &i in &order {
            world[i] = match parent[i] {
                Some(p) => mul(&world[p], &local[i]),
                None => local[i],
            };
        }
        for (node, inv) in &skin_joints {
            let m = mul(&world[*node], inv);
            out.matrices
                .extend(m[..3].iter().flat_map(|row| row.map(|c| c as f32)));
        }
    }
    Ok(out)
}

/// A value rounded to f32 and back, as the written file holds it.
fn f32_of(v: f64) -> f64 {
    f64::from(v as f32)
}

/// Appends one primitive's triangles to `out`.
fn primitive(
    rig: &GltfRig,
    prim: &Value,
    base: usize,
    skin_len: usize,
    what: &str,
    out: &mut Avatar,
) -> Result<(), AvatarError> {
    if prim.get("mode").and_then(Value::as_u64).unwrap_or(4) != 4 {
        return Ok(());
    }
    let attr = |name: &str| prim.get("attributes").and_then(|a| index(a, name));
    let (Some(pa), Some(ja), Some(wa)) = (attr("POSITION"), attr("JOINTS_0"), attr("WEIGHTS_0"))
    else {
        return Ok(());
    };
    let (pos, pw) = accessor(rig, pa)?;
    let (jts, jw) = accessor(rig, ja)?;
    let (wts, ww) = accessor(rig, wa)?;
    let count = pos.len() / 3;
    if pw != 3 || jw != 4 || ww != 4 || jts.len() != 4 * count || wts.len() != 4 * count {
        return Err(mesh_err(format!(
            "{what}: POSITION, JOINTS_0 and WEIGHTS_0 must be VEC3, VEC4 and VEC4 of one count"
        )));
    }
    let indices: Vec<usize> = match index(prim, "indices") {
        Some(i) => accessor(rig, i)?.0.iter().map(|&v| v as usize).collect(),
        None => (0..count - count % 3).collect(),
    };
    if let Some(bad) = indices.iter().find(|&&i| i >= count) {
        return Err(mesh_err(format!("{what}: index {bad} of {count} vertices")));
    }
    let normals = match attr("NORMAL") {
        Some(a) => {
            let (v, w) = accessor(rig, a)?;
            if w != 3 || v.len() != pos.len() {
                return Err(mesh_err(format!(
                    "{what}: NORMAL is not one VEC3 per vertex"
                )));
            }
            v
        }
        None => smooth_normals(&pos, &indices),
    };
    let first = out.positions.len() / 3;
    if first + count > u32::MAX as usize {
        return Err(mesh_err("more than 2^32 vertices"));
    }
    out.positions.extend(pos.iter().map(|&v| v as f32));
    out.normals.extend(normals.chunks(3).flat_map(|n| {
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-12);
        [n[0] / l, n[1] / l, n[2] / l].map(|c| c as f32)
    }));
    for (k, &j) in jts.iter().enumerate() {
        let j = j as usize;
        if j >= skin_len && wts[k] != 0.0 {
            return Err(mesh_err(format!(
                "{what}: joint {j} of a skin of {skin_len}"
            )));
        }
        out.joints
            .push((base + j.min(skin_len.saturating_sub(1))) as u16);
    }
    out.weights.extend(wts.iter().map(|&w| w as f32));
    let colour = base_colour(&rig.json, prim);
    for _ in 0..count {
        out.colours.extend(colour);
    }
    let tris = indices.len() - indices.len() % 3;
    out.indices
        .extend(indices[..tris].iter().map(|&i| (first + i) as u32));
    Ok(())
}

/// The material's `baseColorFactor` (white without one).
fn base_colour(doc: &Value, prim: &Value) -> [f32; 4] {
    let factor = index(prim, "material")
        .and_then(|m| array(doc, "materials").get(m))
        .and_then(|m| m.get("pbrMetallicRoughness"))
        .and_then(|p| p.get("baseColorFactor"))
        .and_then(Value::as_array);
    let mut c = [1.0f32; 4];
    if let Some(f) = factor {
        for (o, v) in c.iter_mut().zip(f) {
            *o = v.as_f64().unwrap_or(1.0).clamp(0.0, 1.0) as f32;
        }
    }
    c
}

/// Area-weighted vertex normals of the triangles.
fn smooth_normals(pos: &[f64], indices: &[usize]) -> Vec<f64> {
    let mut n = vec![0.0; pos.len()];
    for t in indices.chunks_exact(3) {
        let p = |i: usize| [pos[3 * t[i]], pos[3 * t[i] + 1], pos[3 * t[i] + 2]];
        let (a, b, c) = (p(0), p(1), p(2));
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let f = crate::rotation::cross(&u, &v);
        for &i in t {
            for a in 0..3 {
                n[3 * i + a] += f[a];
            }
        }
    }
    n
}

/// An accessor's values as f64 (normalised integers mapped to [0, 1] or [-1, 1]) and its
/// number of components.
fn accessor(rig: &GltfRig, i: usize) -> Result<(Vec<f64>, usize), AvatarError> {
    let bad = |s: &str| mesh_err(format!("accessor {i}: {s}"));
    let a = array(&rig.json, "accessors")
        .get(i)
        .ok_or_else(|| bad("missing"))?;
    if a.get("sparse").is_some() {
        return Err(bad("sparse accessors are not read"));
    }
    let width = match a.get("type").and_then(Value::as_str) {
        Some("SCALAR") => 1,
        Some("VEC2") => 2,
        Some("VEC3") => 3,
        Some("VEC4") => 4,
        Some("MAT4") => 16,
        _ => return Err(bad("unsupported type")),
    };
    let kind = a.get("componentType").and_then(Value::as_u64).unwrap_or(0);
    let size = match kind {
        5120 | 5121 => 1,
        5122 | 5123 => 2,
        5125 | 5126 => 4,
        _ => return Err(bad("unknown component type")),
    };
    let count = a.get("count").and_then(Value::as_u64).unwrap_or(0) as usize;
    let norm = a
        .get("normalized")
        .and_then(Value::as_bool)
        .unwrap_or(false);
    let Some(view) = index(a, "bufferView") else {
        return Ok((vec![0.0; count * width], width));
    };
    let v = array(&rig.json, "bufferViews")
        .get(view)
        .ok_or_else(|| bad("missing buffer view"))?;
    let off = |o: &Value| o.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
    let start = off(v).checked_add(off(a)).ok_or_else(|| bad("offset"))?;
    let stride = match v.get("byteStride").and_then(Value::as_u64) {
        Some(s) if s > 0 => s as usize,
        _ => size * width,
    };
    let mut out = Vec::with_capacity(count * width);
    for e in 0..count {
        for c in 0..width {
            let at = start + e * stride + c * size;
            let b = rig
                .bin
                .get(at..at + size)
                .ok_or_else(|| bad("reaches past its buffer"))?;
            let x = match kind {
                5120 => f64::from(b[0] as i8),
                5121 => f64::from(b[0]),
                5122 => f64::from(i16::from_le_bytes([b[0], b[1]])),
                5123 => f64::from(u16::from_le_bytes([b[0], b[1]])),
                5125 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                _ => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            };
            out.push(match (norm, kind) {
                (true, 5120) => (x / 127.0).max(-1.0),
                (true, 5121) => x / 255.0,
                (true, 5122) => (x / 32767.0).max(-1.0),
                (true, 5123) => x / 65535.0,
                _ => x,
            });
        }
    }
    if !out.iter().all(|x| x.is_finite()) {
        return Err(bad("holds a non-finite value"));
    }
    Ok((out, width))
}

fn array<'a>(v: &'a Value, key: &str) -> &'a [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

fn index(v: &Value, key: &str) -> Option<usize> {
    v.get(key)?.as_u64().and_then(|i| usize::try_from(i).ok())
}
