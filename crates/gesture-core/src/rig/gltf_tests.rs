//! Tests of glTF rigs: reading the skeleton (world offsets through a scaled, rotated
//! `Armature`), the refusals, and the written rotations (`q = W_n⁻¹ · L · W`).

use super::gltf_in::{self, Xf};
use super::gltf_out;
use crate::bvh::Bvh;
use crate::gltf::quaternion_matrix;
use crate::motion::Format;
use crate::rotation::{self, Vec3};
use serde_json::{json, Value};
use std::path::Path;

fn quat_about(axis: Vec3, degrees: f64) -> [f64; 4] {
    let h = degrees.to_radians() / 2.0;
    let n = rotation::normalized(&axis).expect("axis");
    [n[0] * h.sin(), n[1] * h.sin(), n[2] * h.sin(), h.cos()]
}

/// An Armature (−90° about x, scale 0.01) over hips → spine → head, every joint with a rest
/// rotation of its own.
fn rig_json() -> Value {
    json!({
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "Armature", "rotation": quat_about([1.0, 0.0, 0.0], -90.0),
             "scale": [0.01, 0.01, 0.01], "children": [1]},
            {"name": "mixamorig:Hips", "translation": [0.0, 0.0, 100.0],
             "rotation": quat_about([0.3, 1.0, 0.2], 40.0), "children": [2]},
            {"name": "Spine", "translation": [0.0, 10.0, 0.0],
             "rotation": quat_about([1.0, 0.0, 0.5], 25.0), "children": [3]},
            {"name": "Head", "translation": [0.0, 20.0, 0.0]}
        ],
        "skins": [{"joints": [1, 2, 3]}]
    })
}

fn write(dir: &Path, name: &str, json: &Value) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec(json).expect("json")).expect("written");
    path
}

/// World transforms of the document's nodes 0..4 (a chain), with `rotations` replacing
/// the joints' local rotations where given.
fn chain_world(json: &Value, rotations: &[Option<[f64; 4]>]) -> Vec<Xf> {
    let mut out: Vec<Xf> = Vec::new();
    for (i, node) in json["nodes"].as_array().expect("nodes").iter().enumerate() {
        let f = |key: &str, n: usize, default: f64| -> Vec<f64> {
            (0..n)
                .map(|k| node[key][k].as_f64().unwrap_or(default))
                .collect()
        };
        let q = f("rotation", 4, 0.0);
        let q = rotations.get(i).copied().flatten().unwrap_or([
            q[0],
            q[1],
            q[2],
            if node["rotation"].is_null() {
                1.0
            } else {
                q[3]
            },
        ]);
        let t = f("translation", 3, 0.0);
        let local = Xf {
            r: quaternion_matrix(q).expect("rotation"),
            s: f("scale", 1, 1.0)[0],
            t: [t[0], t[1], t[2]],
        };
        let base = out.last().copied().unwrap_or(Xf::IDENTITY);
        out.push(base.then(&local));
    }
    out
}

#[test]
fn world_offsets_and_the_written_rotations() {
    let dir = tempfile::tempdir().expect("dir");
    let json = rig_json();
    let path = write(dir.path(), "rig.gltf", &json);
    let (bvh, aliases, rig) = gltf_in::read(&path).expect("read");
    assert_eq!(
        bvh.skeleton.names(),
        vec!["mixamorig:Hips", "Spine", "Head"]
    );
    assert_eq!(aliases, vec![None, None, None]);
    let world = chain_world(&json, &[]);
    // Offsets are differences of world positions, in centimetres.
    let joints = bvh.skeleton.joints();
    assert!(rotation::norm(&rotation::sub(&joints[0].offset, &[0.0, 100.0, 0.0])) < 1e-4);
    for k in 1..3 {
        let want = rotation::sub(&world[k + 1].t, &world[k].t).map(|v| v * 100.0);
        assert!(rotation::norm(&rotation::sub(&joints[k].offset, &want)) < 1e-4);
    }
    assert_eq!(joints[0].channels.len(), 6);
    assert_eq!(joints[1].channels.len(), 3);

    // A frame that turns the hips 30° about z (BVH channels Zrotation Xrotation Yrotation).
    let mut motion = bvh.motion.clone();
    let rest_frame = motion.row(0).to_owned();
    motion = ndarray::stack![ndarray::Axis(0), rest_frame.view(), rest_frame.view()];
    motion[[1, 3]] = 30.0;
    motion[[1, 0]] += 5.0;
    let moved = Bvh {
        motion,
        ..bvh.clone()
    };
    let bytes = gltf_out::bytes(&rig, &moved, Format::Gltf, false).expect("written");
    let out: Value = serde_json::from_slice(&bytes).expect("json");
    assert_eq!(out["animations"][0]["name"], "gesture");
    assert_eq!(out["nodes"], json["nodes"]);
    let data = out["buffers"][0]["uri"].as_str().expect("uri");
    let (_, b64) = data.split_once(",").expect("data uri");
    use base64::Engine as _;
    let bin = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .expect("base64");
    let read = |accessor: usize| -> Vec<f32> {
        let a = &out["accessors"][accessor];
        let v = &out["bufferViews"][a["bufferView"].as_u64().expect("view") as usize];
        let at = v["byteOffset"].as_u64().expect("offset") as usize;
        let len = v["byteLength"].as_u64().expect("len") as usize;
        bin[at..at + len]
            .chunks(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    let anim = &out["animations"][0];
    let mut rotations: Vec<Vec<[f64; 4]>> = vec![Vec::new(); 4];
    let mut root_moves = Vec::new();
    for ch in anim["channels"].as_array().expect("channels") {
        let node = ch["target"]["node"].as_u64().expect("node") as usize;
        let s = &anim["samplers"][ch["sampler"].as_u64().expect("sampler") as usize];
        let values = read(s["output"].as_u64().expect("output") as usize);
        match ch["target"]["path"].as_str() {
            Some("rotation") => {
                rotations[node] = values
                    .chunks(4)
                    .map(|q| [q[0], q[1], q[2], q[3]].map(f64::from))
                    .collect()
            }
            _ => root_moves = values,
        }
    }
    // At rest the nodes' own rotations and the root's own translation come back.
    let rest = chain_world(&json, &[]);
    for frame in 0..2 {
        let given: Vec<Option<[f64; 4]>> =
            (0..4).map(|n| rotations[n].get(frame).copied()).collect();
        let w = chain_world(&json, &given);
        if frame == 0 {
            for k in 1..4 {
                let d = rotation::mul(&gltf_in::transpose(&rest[k].r), &w[k].r);
                assert!(
                    (d[0][0] + d[1][1] + d[2][2] - 3.0).abs() < 1e-6,
                    "joint {k}"
                );
            }
            assert!((root_moves[2] - 100.0).abs() < 1e-3);
        } else {
            // Bones below the hips turned 30° about world z; the hips moved 5 cm along x.
            let turn = rotation::axis_rotation(2, 30.0);
            let rest_bone = rotation::sub(&rest[3].t, &rest[2].t);
            let bone = rotation::sub(&w[3].t, &w[2].t);
            let want = rotation::apply(&turn, &rest_bone);
            assert!(rotation::norm(&rotation::sub(&bone, &want)) < 1e-6);
            // Each bone keeps its roll relative to the turn: R = G·W.
            let r = rotation::mul(&turn, &rest[2].r);
            let d = rotation::mul(&gltf_in::transpose(&r), &w[2].r);
            assert!((d[0][0] + d[1][1] + d[2][2] - 3.0).abs() < 1e-6);
            let moved: Vec<f64> = root_moves[3..6].iter().map(|&v| f64::from(v)).collect();
            let hips = rest[0].then(&Xf {
                t: [moved[0], moved[1], moved[2]],
                ..Xf::IDENTITY
            });
            let shift = rotation::sub(&hips.t, &rest[1].t);
            assert!(rotation::norm(&rotation::sub(&shift, &[0.05, 0.0, 0.0])) < 1e-5);
        }
    }
}

#[test]
fn refusals_give_the_reason() {
    let dir = tempfile::tempdir().expect("dir");
    let reason = |json: &Value, name: &str| -> String {
        gltf_in::read(&write(dir.path(), name, json)).expect_err("refused")
    };
    let mut j = rig_json();
    j.as_object_mut().expect("object").remove("skins");
    assert!(reason(&j, "a.gltf").contains("no skin"));
    let mut j = rig_json();
    j["skins"][0]["joints"] = json!([1]);
    assert!(reason(&j, "b.gltf").contains("at least two"));
    let mut j = rig_json();
    j["nodes"][0]["scale"] = json!([0.01, 0.02, 0.01]);
    assert!(reason(&j, "c.gltf").contains("non-uniform"));
    let mut j = rig_json();
    j["buffers"] = json!([{"byteLength": 8, "uri": "gone.bin"}]);
    assert!(reason(&j, "d.gltf").contains("gone.bin"));
    let mut j = rig_json();
    j["nodes"][3]["children"] = json!([1]);
    assert!(reason(&j, "e.gltf").contains("more than one parent"));
    let glb = dir.path().join("f.glb");
    std::fs::write(&glb, b"glTF\x02\0\0\0\x40\0\0\0").expect("written");
    assert!(gltf_in::read(&glb)
        .expect_err("short")
        .contains("malformed GLB"));
    std::fs::write(&glb, b"{not json").expect("written");
    assert!(gltf_in::read(&glb)
        .expect_err("junk")
        .contains("not glTF JSON"));
}

#[test]
fn a_glb_round_trips_with_one_buffer() {
    let dir = tempfile::tempdir().expect("dir");
    let mut json = rig_json();
    // A node given as a matrix (a joint): it becomes TRS in the output.
    json["nodes"][3] = json!({"name": "Head", "matrix": [
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 20.0, 0.0, 1.0]});
    json["buffers"] = json!([{"byteLength": 4}]);
    json["bufferViews"] = json!([{"buffer": 0, "byteLength": 4}]);
    let text = serde_json::to_vec(&json).expect("json");
    let glb = crate::gltf::glb_bytes(text, vec![1, 2, 3, 4]).expect("glb");
    let path = dir.path().join("r.vrm");
    std::fs::write(&path, glb).expect("written");
    let (bvh, _, rig) = gltf_in::read(&path).expect("read");
    assert_eq!(&rig.bin[..4], &[1, 2, 3, 4]);
    let bytes = gltf_out::bytes(&rig, &bvh, Format::Glb, true).expect("written");
    assert_eq!(&bytes[..4], b"glTF");
    let total = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
    assert_eq!(total, bytes.len());
    let n = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
    let out: Value = serde_json::from_slice(&bytes[20..20 + n]).expect("json");
    assert!(out["nodes"][3]["matrix"].is_null());
    assert_eq!(out["nodes"][3]["translation"], json!([0.0, 20.0, 0.0]));
    let bin_len =
        u32::from_le_bytes([bytes[20 + n], bytes[21 + n], bytes[22 + n], bytes[23 + n]]) as u64;
    assert_eq!(out["buffers"][0]["byteLength"].as_u64(), Some(bin_len));
    assert_eq!(out["buffers"].as_array().map(Vec::len), Some(1));
}

#[test]
fn the_largest_joint_tree_is_the_rig() {
    let dir = tempfile::tempdir().expect("dir");
    let mut json = rig_json();
    json["nodes"][0]["children"] = json!([1, 4]);
    let nodes = json["nodes"].as_array_mut().expect("nodes");
    nodes.push(json!({"name": "prop", "translation": [5.0, 0.0, 0.0], "children": [5]}));
    nodes.push(json!({"name": "prop_tip", "translation": [0.0, 3.0, 0.0]}));
    json["skins"] = json!([{"joints": [4, 5]}, {"joints": [1, 2, 3]}]);
    let (bvh, _, rig) = gltf_in::read(&write(dir.path(), "two.gltf", &json)).expect("read");
    assert_eq!(
        bvh.skeleton.names(),
        vec!["mixamorig:Hips", "Spine", "Head"]
    );
    assert_eq!(
        rig.joints.iter().map(|j| j.node).collect::<Vec<_>>(),
        vec![1, 2, 3]
    );
}
