//! A glTF 2.0 file (`.glb`, `.vrm`: the binary container; `.gltf`: JSON with its buffers as
//! `data:` URIs or files beside it) as a rig.
//!
//! The rig's skeleton is the union of the skins' joints; a joint's parent is its nearest
//! ancestor node that is a joint (where the joints form several trees, the largest one is the
//! rig and the others stay at rest). The rest pose is the nodes' own TRS (or `matrix`) as the
//! file stores them. For the retargeting the skeleton is given as a BVH would give it: zero rest
//! rotations, offsets the differences of the joints' rest *world* positions (non-joint ancestors
//! such as a Mixamo `Armature` with its rotation and 0.01 scale included) in centimetres, the
//! root with position and rotation channels, the others with rotation channels. Each joint keeps
//! its rest world rotation `W_j` (scale removed) and its node parent's rest world transform, from
//! which [`super::gltf_out`] writes the animation back onto the file's own nodes.
//!
//! Everything the file holds is kept for the output: its JSON as it is, and one binary buffer
//! (every buffer of the file, and any external image, gathered into buffer 0).

use super::{gltf_file, vrm};
use crate::bvh::Bvh;
use crate::gltf::quaternion_matrix;
use crate::rotation::{self, Mat3, Vec3};
use crate::skeleton::{Channel, Joint, Skeleton};
use ndarray::Array2;
use serde_json::Value;
use std::path::Path;

/// A rigid transform with a uniform scale: `p ↦ t + s·R·p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Xf {
    /// Rotation.
    pub r: Mat3,
    /// Uniform scale (positive).
    pub s: f64,
    /// Translation.
    pub t: Vec3,
}

impl Xf {
    pub const IDENTITY: Xf = Xf {
        r: rotation::IDENTITY,
        s: 1.0,
        t: [0.0; 3],
    };

    /// `self ∘ local`: the world transform of a child whose local transform is `local`.
    pub fn then(&self, local: &Xf) -> Xf {
        let moved = rotation::apply(&self.r, &local.t);
        Xf {
            r: rotation::mul(&self.r, &local.r),
            s: self.s * local.s,
            t: rotation::add(&self.t, &rotation::scale(&moved, self.s)),
        }
    }

    /// The point `p` (world) in this transform's local frame.
    pub fn local_point(&self, p: &Vec3) -> Vec3 {
        let d = rotation::sub(p, &self.t);
        let r_t = transpose(&self.r);
        rotation::scale(&rotation::apply(&r_t, &d), 1.0 / self.s)
    }
}

pub(crate) fn transpose(m: &Mat3) -> Mat3 {
    let mut t = [[0.0; 3]; 3];
    for (i, row) in m.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            t[j][i] = *v;
        }
    }
    t
}

/// One joint of the rig: its node, and its rest pose in world terms.
#[derive(Debug, Clone)]
pub(crate) struct RigJoint {
    /// The joint's node.
    pub node: usize,
    /// Its rest world rotation `W_j` (scale removed).
    pub world: Mat3,
    /// Its node parent's rest world transform (identity for a node at the scene's root).
    pub parent_world: Xf,
    /// Its node's rest local transform.
    pub local: Xf,
}

/// A glTF rig: the file's document and binary data, and the skeleton read from it.
#[derive(Debug, Clone)]
pub(crate) struct GltfRig {
    /// The document as the file has it, buffers gathered into buffer 0.
    pub json: Value,
    /// Buffer 0's bytes.
    pub bin: Vec<u8>,
    /// The skeleton's joints, in skeleton order.
    pub joints: Vec<RigJoint>,
}

/// Why a glTF file cannot be a rig (the caller names the file).
pub(crate) type Reason = String;

/// Per joint, its VRM humanoid bone name, if any.
pub(crate) type Aliases = Vec<Option<String>>;

/// Reads `path` (`.glb`, `.vrm` or `.gltf`): the BVH-equivalent skeleton (one frame: the rest
/// pose), the VRM humanoid bone name of every joint where the file has a humanoid map, and the
/// rig.
pub(crate) fn read(path: &Path) -> Result<(Bvh, Aliases, GltfRig), Reason> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read it: {e}"))?;
    let (json, chunk) = if bytes.starts_with(b"glTF") {
        let (json, bin) = gltf_file::parse_glb(&bytes)?;
        (json, bin)
    } else {
        let json: Value =
            serde_json::from_slice(&bytes).map_err(|e| format!("not glTF JSON: {e}"))?;
        (json, None)
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let (json, bin) = gltf_file::gather(json, chunk, dir)?;
    let doc: gltf_json::Root = serde_json::from_value(json.clone())
        .map_err(|e| format!("not a glTF 2.0 document: {e}"))?;
    let humanoid = vrm::humanoid(&json, doc.nodes.len())?;
    let (joints, bvh, names) = skeleton(&doc, &humanoid)?;
    Ok((bvh, names, GltfRig { json, bin, joints }))
}

/// A node's local transform, refused where its scale is not uniform and positive.
fn local_of(node: &gltf_json::Node, i: usize) -> Result<Xf, Reason> {
    let uneven = || {
        format!(
            "node {i} ('{}') has a non-uniform or negative scale, which a rig cannot keep",
            node.name.as_deref().unwrap_or("")
        )
    };
    if let Some(m) = node.matrix {
        let m = m.map(f64::from);
        let cols = [[m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]];
        let s: Vec<f64> = cols.iter().map(rotation::norm).collect();
        let mean = (s[0] + s[1] + s[2]) / 3.0;
        if !(mean.is_finite() && mean > 0.0) || s.iter().any(|v| (v - mean).abs() > 1e-4 * mean) {
            return Err(uneven());
        }
        let mut r = [[0.0; 3]; 3];
        for (c, col) in cols.iter().enumerate() {
            for (row, v) in col.iter().enumerate() {
                r[row][c] = v / mean;
            }
        }
        let det = rotation::dot(&r[0], &rotation::cross(&r[1], &r[2]));
        if (det - 1.0).abs() > 1e-3 {
            return Err(uneven());
        }
        // Re-orthonormalised through the quaternion.
        let q = crate::gltf::quaternion_from_matrix(&r);
        let r = quaternion_matrix(q).ok_or_else(uneven)?;
        return Ok(Xf {
            r,
            s: mean,
            t: [m[12], m[13], m[14]],
        });
    }
    let t = node.translation.unwrap_or([0.0; 3]).map(f64::from);
    let q = node
        .rotation
        .map_or([0.0, 0.0, 0.0, 1.0], |q| q.0.map(f64::from));
    let r =
        quaternion_matrix(q).ok_or_else(|| format!("node {i} has a zero rotation quaternion"))?;
    let sc = node.scale.unwrap_or([1.0; 3]).map(f64::from);
    let s = sc[0];
    if !(s.is_finite() && s > 0.0) || sc.iter().any(|v| (v - s).abs() > 1e-5 * s) {
        return Err(uneven());
    }
    if !t.iter().all(|v| v.is_finite()) {
        return Err(format!("node {i} has a non-finite translation"));
    }
    Ok(Xf { r, s, t })
}

/// The skeleton of the skins' joints (see the module's documentation).
fn skeleton(
    doc: &gltf_json::Root,
    humanoid: &[Option<String>],
) -> Result<(Vec<RigJoint>, Bvh, Aliases), Reason> {
    let n = doc.nodes.len();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for (i, node) in doc.nodes.iter().enumerate() {
        for c in node.children.iter().flatten() {
            let c = c.value();
            if c >= n {
                return Err(format!("node {i} has a missing child {c}"));
            }
            if parent[c].is_some() || c == i {
                return Err(format!("node {c} has more than one parent"));
            }
            parent[c] = Some(i);
        }
    }
    let mut is_joint = vec![false; n];
    if doc.skins.is_empty() {
        return Err("not a skeleton: the file has no skin (no joints to animate)".into());
    }
    for (k, skin) in doc.skins.iter().enumerate() {
        for j in &skin.joints {
            *is_joint
                .get_mut(j.value())
                .ok_or_else(|| format!("skin {k} names a missing node"))? = true;
        }
    }
    // World transforms, parents first (a cycle never reaches a root).
    let mut world: Vec<Option<Xf>> = vec![None; n];
    for i in 0..n {
        let mut chain = vec![i];
        while let Some(p) = parent[*chain.last().unwrap_or(&i)] {
            if chain.len() > n {
                return Err("the node hierarchy has a cycle".into());
            }
            if world[p].is_some() {
                break;
            }
            chain.push(p);
        }
        for &k in chain.iter().rev() {
            if world[k].is_some() {
                continue;
            }
            let local = local_of(&doc.nodes[k], k);
            let base = parent[k].and_then(|p| world[p]).unwrap_or(Xf::IDENTITY);
            // Nodes off the joints' ancestry may have any scale: only joints' own are checked.
            world[k] = Some(match local {
                Ok(l) => base.then(&l),
                Err(e) if is_joint[k] || has_joint_below(k, &parent, &is_joint) => return Err(e),
                Err(_) => base,
            });
        }
    }
    let joint_up = |mut j: usize| -> Option<usize> {
        while let Some(p) = parent[j] {
            if is_joint[p] {
                return Some(p);
            }
            j = p;
        }
        None
    };
    // Joints depth first under each joint root; the largest tree is the rig.
    let mut kids: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut roots = Vec::new();
    for j in (0..n).filter(|&j| is_joint[j]) {
        match joint_up(j) {
            Some(p) => kids[p].push(j),
            None => roots.push(j),
        }
    }
    let tree = |r: usize| -> Vec<usize> {
        let mut order = Vec::new();
        let mut stack = vec![r];
        while let Some(j) = stack.pop() {
            order.push(j);
            stack.extend(kids[j].iter().rev());
        }
        order
    };
    let order = roots
        .iter()
        .map(|&r| tree(r))
        .max_by_key(Vec::len)
        .unwrap_or_default();
    if order.len() < 2 {
        return Err(format!(
            "not a skeleton: its skins have {} joint(s) in one tree, a rig needs at least two",
            order.len()
        ));
    }
    let index_of = |node: usize| order.iter().position(|&k| k == node);
    let mut used = std::collections::HashSet::new();
    let mut joints = Vec::with_capacity(order.len());
    let mut bvh_joints = Vec::with_capacity(order.len());
    let mut aliases = Vec::with_capacity(order.len());
    for (k, &node) in order.iter().enumerate() {
        let w = world[node].unwrap_or(Xf::IDENTITY);
        let up = if k == 0 {
            None
        } else {
            joint_up(node).and_then(index_of)
        };
        let offset = match up {
            Some(p) => rotation::sub(&w.t, &world[order[p]].unwrap_or(Xf::IDENTITY).t),
            None => w.t,
        };
        let raw = doc.nodes[node].name.clone().unwrap_or_default();
        let mut name: String = raw
            .chars()
            .map(|c| {
                if c.is_whitespace() || c == '{' || c == '}' {
                    '_'
                } else {
                    c
                }
            })
            .collect();
        if name.is_empty() {
            name = format!("node{node}");
        }
        if !used.insert(name.clone()) {
            name = format!("{name}_{node}");
            used.insert(name.clone());
        }
        let mut channels = Vec::new();
        if k == 0 {
            channels.extend([Channel::Xposition, Channel::Yposition, Channel::Zposition]);
        }
        channels.extend([Channel::Zrotation, Channel::Xrotation, Channel::Yrotation]);
        bvh_joints.push(Joint {
            name,
            parent: up,
            offset: offset.map(|v| v * 100.0),
            channels,
            end_site: false,
        });
        aliases.push(humanoid.get(node).cloned().flatten());
        joints.push(RigJoint {
            node,
            world: w.r,
            parent_world: parent[node].and_then(|p| world[p]).unwrap_or(Xf::IDENTITY),
            local: local_of(&doc.nodes[node], node)?,
        });
    }
    let skeleton = Skeleton::new(bvh_joints).map_err(|e| format!("its joints: {e}"))?;
    let mut frame = Array2::zeros((1, skeleton.channel_count()));
    for c in 0..3 {
        frame[[0, c]] = skeleton.joints()[0].offset[c];
    }
    let bvh = Bvh {
        skeleton,
        frame_time: 1.0 / 30.0,
        motion: frame,
    };
    Ok((joints, bvh, aliases))
}

/// Whether a joint lies below node `k`.
fn has_joint_below(k: usize, parent: &[Option<usize>], is_joint: &[bool]) -> bool {
    (0..parent.len()).any(|j| {
        if !is_joint[j] {
            return false;
        }
        let mut a = parent[j];
        let mut steps = 0;
        while let Some(p) = a {
            if p == k {
                return true;
            }
            steps += 1;
            if steps > parent.len() {
                return false;
            }
            a = parent[p];
        }
        false
    })
}
