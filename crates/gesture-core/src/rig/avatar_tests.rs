//! Tests of [`super::Avatar`]: byte joints and normalised byte weights, normals computed where
//! the file has none, skinning at rest, and the refusals.

use super::gltf_in;
use super::{AvatarError, Retargeted};
use crate::rotation;
use serde_json::{json, Value};
use std::sync::Arc;

/// Hips → Spine → Head under a rotated, scaled Armature; one triangle per joint, rigid on it
/// (u8 joints, normalised u8 weights, no normals, no indices, no inverse bind matrices).
fn doc(sparse: bool) -> (Value, Vec<u8>) {
    let mut bin = Vec::new();
    for j in 0..3u8 {
        for p in [
            [0.0f32, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.0, 0.1, f32::from(j) * 0.01],
        ] {
            bin.extend(p.iter().flat_map(|c| c.to_le_bytes()));
        }
    }
    for j in 0..9u8 {
        bin.extend([j / 3, 0, 0, 0]);
    }
    for _ in 0..9 {
        bin.extend([255u8, 0, 0, 0]);
    }
    let mut weights = json!({"bufferView": 2, "componentType": 5121, "normalized": true,
                             "count": 9, "type": "VEC4"});
    if sparse {
        weights["sparse"] = json!({"count": 1,
            "indices": {"bufferView": 1, "componentType": 5121},
            "values": {"bufferView": 2}});
    }
    let q = |axis: [f64; 3], deg: f64| {
        let h = f64::to_radians(deg) / 2.0;
        let n = rotation::normalized(&axis).expect("axis");
        [n[0] * h.sin(), n[1] * h.sin(), n[2] * h.sin(), h.cos()]
    };
    let json = json!({
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": [0, 4]}],
        "nodes": [
            {"name": "Armature", "rotation": q([1.0, 0.0, 0.0], -90.0),
             "scale": [0.01, 0.01, 0.01], "children": [1]},
            {"name": "Hips", "translation": [0.0, 0.0, 100.0],
             "rotation": q([0.3, 1.0, 0.2], 40.0), "children": [2]},
            {"name": "Spine", "translation": [0.0, 10.0, 0.0],
             "rotation": q([1.0, 0.0, 0.5], 25.0), "children": [3]},
            {"name": "Head", "translation": [0.0, 20.0, 0.0]},
            {"name": "Body", "mesh": 0, "skin": 0}
        ],
        "skins": [{"joints": [1, 2, 3]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1,
                                                   "WEIGHTS_0": 2}, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 1.0, 1.0]}}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 108},
            {"buffer": 0, "byteOffset": 108, "byteLength": 36},
            {"buffer": 0, "byteOffset": 144, "byteLength": 36}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 9, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5121, "count": 9, "type": "VEC4"},
            weights
        ]
    });
    (json, bin)
}

/// The rig at rest (the reader's one rest frame) as retargeted motion.
fn at_rest(sparse: bool) -> (Retargeted, Arc<gltf_in::GltfRig>) {
    let dir = std::env::temp_dir().join(format!("gesture-avatar-{}-{sparse}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (json, bin) = doc(sparse);
    let glb = crate::gltf::glb_bytes(serde_json::to_vec(&json).expect("json"), bin).expect("glb");
    let path = dir.join("rig.glb");
    std::fs::write(&path, glb).expect("written");
    let (bvh, _, rig) = gltf_in::read(&path).expect("rig");
    let rig = Arc::new(rig);
    let done = Retargeted {
        bvh,
        pairs: Vec::new(),
        at_rest: Vec::new(),
        gltf: Some((rig.clone(), false)),
    };
    (done, rig)
}

#[test]
fn rest_pose_puts_vertices_through_their_joints_world_transform() {
    let (done, rig) = at_rest(false);
    let avatar = done.avatar().expect("avatar");
    assert_eq!(avatar.vertex_count(), 9);
    assert_eq!(avatar.indices, (0..9).collect::<Vec<u32>>());
    assert_eq!(avatar.joint_count, 3);
    assert_eq!(avatar.frames(), 1);
    assert!(avatar.weights.chunks(4).all(|w| w == [1.0, 0.0, 0.0, 0.0]));
    assert_eq!(&avatar.colours[..4], &[0.5, 0.25, 1.0, 1.0]);
    for v in 0..9 {
        let j = v / 3;
        let w = rig.joints[j].parent_world.then(&rig.joints[j].local);
        let p: Vec<f64> = avatar.positions[3 * v..3 * v + 3]
            .iter()
            .map(|&c| f64::from(c))
            .collect();
        let moved = rotation::scale(&rotation::apply(&w.r, &[p[0], p[1], p[2]]), w.s);
        let want = rotation::add(&w.t, &moved);
        let got = avatar.skinned(0, v).expect("vertex");
        let err = rotation::norm(&rotation::sub(&got, &want));
        assert!(err < 1e-6, "vertex {v}: {got:?} vs {want:?}");
        // Computed normals of a triangle in the xy plane (tilted by z) are unit and along +z.
        let n = &avatar.normals[3 * v..3 * v + 3];
        let len = n.iter().map(|c| c * c).sum::<f32>().sqrt();
        assert!((len - 1.0).abs() < 1e-5 && n[2] > 0.9, "{n:?}");
    }
    assert!(avatar.skinned(1, 0).is_none() && avatar.skinned(0, 9).is_none());
}

#[test]
fn sparse_accessors_and_bvh_rigs_are_refused() {
    let (done, _) = at_rest(true);
    let e = done.avatar().expect_err("sparse");
    assert!(e.to_string().contains("sparse"), "{e}");
    let (mut done, _) = at_rest(false);
    done.gltf = None;
    assert!(matches!(done.avatar(), Err(AvatarError::NotGltf)));
}
