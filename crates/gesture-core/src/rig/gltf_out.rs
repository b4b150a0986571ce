//! Motion on a glTF rig written back into the rig's own file: everything the file holds (meshes,
//! materials, textures, skins, other nodes, extensions, its animations) kept, and one animation
//! added first, named `gesture`, that turns the skin's joint nodes.
//!
//! **Rotations.** The retargeted BVH gives every joint `j` a local rotation `L_j` (its rotation
//! channels in file order, as [`crate::fk`] reads them) and a global one `G_j = G_p · L_j` (`p`
//! the parent joint), both relative to the rest pose: at frame `t` a bone of `j` points along
//! `G_j` applied to its rest direction. A skinned vertex follows its joint's world transform
//! times the inverse bind matrix, i.e. turns by `R_j(t) · W_j⁻¹`, with `R_j(t)` the joint node's
//! world rotation at `t` and `W_j` its rest world rotation. Asking that turn to be `G_j` gives
//! `R_j(t) = G_j · W_j`. A node's local rotation is its parent node's world rotation undone:
//! `q_j = R_n(t)⁻¹ · R_j(t)` with `n` the node parent of `j`. That node is either the parent
//! joint, or a node that is not a joint below it (unanimated, so `R_n(t) = G_p · W_n`), or a
//! node above every joint (`R_n = W_n`, with `G_p = I`); in all three cases
//!
//! `q_j = W_n⁻¹ · L_j · W_j`,
//!
//! with `W_n` the rest world rotation of `j`'s node parent (uniform scales commute and cancel).
//! At rest (`L_j = I`) this is the node's own rotation again.
//!
//! **The root's translation**: the BVH root's world position (centimetres) in metres, taken into
//! the parent node's frame through the inverse of that node's rest world transform.

use super::gltf_file::append;
use super::gltf_in::{transpose, GltfRig};
use crate::bvh::Bvh;
use crate::gltf::{channel_pose, continue_hemisphere, quaternion_from_matrix, GltfError};
use crate::motion::Format;
use crate::rotation::{self, Mat3};
use base64::Engine as _;
use serde_json::{json, Value};

/// The bytes of `rig`'s file with `bvh` (the retargeted motion on the rig's skeleton) added as
/// its first animation, as a GLB or (`format` [`Format::Gltf`]) a `.gltf` with the buffer
/// embedded. `in_place` keeps the root's translation at rest.
pub(crate) fn bytes(
    rig: &GltfRig,
    bvh: &Bvh,
    format: Format,
    in_place: bool,
) -> Result<Vec<u8>, GltfError> {
    let skeleton = &bvh.skeleton;
    if skeleton.len() != rig.joints.len() || bvh.motion.ncols() != skeleton.channel_count() {
        return Err(GltfError::ShapeMismatch {
            expected: skeleton.channel_count(),
            got: bvh.motion.ncols(),
        });
    }
    let frames = bvh.frames();
    if frames == 0 {
        return Err(GltfError::NoFrames);
    }
    let times = crate::gltf::keyframe_times(bvh.frame_time, frames)?;
    let (rotations, root_moves) = animated(rig, bvh, in_place)?;

    let mut json = rig.json.clone();
    let mut bin = rig.bin.clone();
    let mut views: Vec<Value> = Vec::new();
    let mut accessors: Vec<Value> = Vec::new();
    let view_base = count(&json, "bufferViews");
    let accessor_base = count(&json, "accessors");
    let mut push = |bytes: Vec<u8>, count: usize, kind: &str, bounds: Option<(f32, f32)>| {
        let at = append(&mut bin, &bytes);
        views.push(json!({"buffer": 0, "byteOffset": at, "byteLength": bytes.len()}));
        let mut a = json!({
            "bufferView": view_base + views.len() - 1,
            "componentType": 5126,
            "count": count,
            "type": kind,
        });
        if let Some((lo, hi)) = bounds {
            a["min"] = json!([lo]);
            a["max"] = json!([hi]);
        }
        accessors.push(a);
        accessor_base + accessors.len() - 1
    };
    let lo = times.first().copied().unwrap_or(0.0);
    let hi = times.last().copied().unwrap_or(0.0);
    let input = push(
        f32_bytes(times.iter().copied()),
        frames,
        "SCALAR",
        Some((lo, hi)),
    );
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut channel = |output: usize, node: usize, path: &str| {
        channels.push(json!({"sampler": samplers.len(), "target": {"node": node, "path": path}}));
        samplers.push(json!({"input": input, "interpolation": "LINEAR", "output": output}));
    };
    for (rj, quats) in rig.joints.iter().zip(&rotations) {
        let values = quats.iter().flat_map(|q| q.map(|c| c as f32));
        let output = push(f32_bytes(values), frames, "VEC4", None);
        channel(output, rj.node, "rotation");
    }
    let values = root_moves.iter().flat_map(|p| p.map(|c| c as f32));
    let output = push(f32_bytes(values), frames, "VEC3", None);
    channel(output, rig.joints[0].node, "translation");

    let root = json
        .as_object_mut()
        .ok_or_else(|| GltfError::Json(serde::de::Error::custom("not an object")))?;
    extend(root, "bufferViews", views);
    extend(root, "accessors", accessors);
    let animation = json!({"name": "gesture", "channels": channels, "samplers": samplers});
    let old = root
        .remove("animations")
        .and_then(|a| a.as_array().cloned())
        .unwrap_or_default();
    let mut animations = vec![animation];
    animations.extend(old);
    root.insert("animations".into(), Value::Array(animations));
    // Animated nodes cannot keep a matrix: it becomes the TRS it stands for.
    if let Some(nodes) = root.get_mut("nodes").and_then(Value::as_array_mut) {
        for rj in &rig.joints {
            if let Some(node) = nodes.get_mut(rj.node).and_then(Value::as_object_mut) {
                if node.remove("matrix").is_some() {
                    let q = quaternion_from_matrix(&rj.local.r);
                    node.insert("translation".into(), json!(rj.local.t.map(|c| c as f32)));
                    node.insert("rotation".into(), json!(q.map(|c| c as f32)));
                    node.insert(
                        "scale".into(),
                        json!([rj.local.s as f32, rj.local.s as f32, rj.local.s as f32]),
                    );
                }
            }
        }
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let len = bin.len() as u64;
    if len > u64::from(u32::MAX) - (1 << 24) {
        return Err(GltfError::TooLarge(len));
    }
    if let Some(b0) = root
        .get_mut("buffers")
        .and_then(Value::as_array_mut)
        .and_then(|b| b.first_mut())
    {
        b0["byteLength"] = json!(len);
    }
    if format == Format::Gltf {
        let data = base64::engine::general_purpose::STANDARD.encode(&bin);
        if let Some(b0) = root
            .get_mut("buffers")
            .and_then(Value::as_array_mut)
            .and_then(|b| b.first_mut())
        {
            b0["uri"] = json!(format!("data:application/octet-stream;base64,{data}"));
        }
        let mut text = serde_json::to_vec_pretty(&json)?;
        text.push(b'\n');
        return Ok(text);
    }
    crate::gltf::glb_bytes(serde_json::to_vec(&json)?, bin)
}

/// Per joint and frame the local rotation `q_j` (quaternions `[x, y, z, w]`, each frame in the
/// previous one's hemisphere) the animation holds, and per frame the root node's translation,
/// for `bvh` on `rig`'s skeleton (its shape checked by the caller).
pub(crate) fn animated(rig: &GltfRig, bvh: &Bvh, in_place: bool) -> Result<Animated, GltfError> {
    let skeleton = &bvh.skeleton;
    let frames = bvh.frames();
    let offsets = skeleton.channel_offsets();
    let mut rotations: Vec<Vec<[f64; 4]>> = vec![Vec::with_capacity(frames); rig.joints.len()];
    let mut root_moves: Vec<[f64; 3]> = Vec::with_capacity(frames);
    for (t, row) in bvh.motion.rows().into_iter().enumerate() {
        for (j, (joint, rj)) in skeleton.joints().iter().zip(&rig.joints).enumerate() {
            let (l, position) = channel_pose(joint, row, offsets[j], t)?;
            let q = quaternion_from_matrix(&local_rotation(&rj.parent_world.r, &l, &rj.world));
            let q = match rotations[j].last() {
                Some(prev) => continue_hemisphere(prev, q),
                None => q,
            };
            rotations[j].push(q);
            if j == 0 {
                root_moves.push(if in_place {
                    rj.local.t
                } else {
                    rj.parent_world.local_point(&position.map(|v| v * 0.01))
                });
            }
        }
    }

    Ok((rotations, root_moves))
}

/// Per joint and frame its local rotation, and per frame the root's translation.
pub(crate) type Animated = (Vec<Vec<[f64; 4]>>, Vec<[f64; 3]>);

/// `q_j = W_n⁻¹ · L_j · W_j` (see the module's documentation).
pub(crate) fn local_rotation(parent_world: &Mat3, l: &Mat3, world: &Mat3) -> Mat3 {
    rotation::mul(&transpose(parent_world), &rotation::mul(l, world))
}

fn count(json: &Value, key: &str) -> usize {
    json.get(key).and_then(Value::as_array).map_or(0, Vec::len)
}

fn extend(root: &mut serde_json::Map<String, Value>, key: &str, items: Vec<Value>) {
    let entry = root.entry(key).or_insert_with(|| Value::Array(Vec::new()));
    if !entry.is_array() {
        *entry = Value::Array(Vec::new());
    }
    if let Some(a) = entry.as_array_mut() {
        a.extend(items);
    }
}

fn f32_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}
