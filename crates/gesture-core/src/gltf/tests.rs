//! Unit tests of the glTF writer: container layout, quaternions, errors, and agreement of the
//! written transforms with [`crate::fk`] on real captures; the VRMA writer ([`vrma`]).

use super::container::{CHUNK_HEADER_LEN, HEADER_LEN};
use super::pose::Pose;
use super::*;
use crate::bvh::{self, Bvh};
use crate::rotation::{self, Mat3};
use crate::skeleton::{Channel, Joint, Skeleton};
use ndarray::Array2;
use std::path::PathBuf;

fn shared_bvh(rel: &str) -> Bvh {
    let dir = match std::env::var_os("GESTURE_SHARED") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"),
    };
    let path = dir.join("data/bvh").join(rel);
    assert!(path.is_file(), "{} is missing (real data)", path.display());
    bvh::read_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

const ZXY: [Channel; 3] = [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];

fn joint(name: &str, parent: Option<usize>, offset: [f64; 3], channels: &[Channel]) -> Joint {
    Joint {
        name: name.into(),
        parent,
        offset,
        channels: channels.to_vec(),
        end_site: false,
    }
}

/// Hips (6 channels) → Spine (3) → End Site.
fn small(frames: usize) -> Bvh {
    let mut root_channels = vec![Channel::Xposition, Channel::Yposition, Channel::Zposition];
    root_channels.extend(ZXY);
    let mut end = joint("Spine_End", Some(1), [0.0, 20.0, 0.0], &[]);
    end.end_site = true;
    let skeleton = Skeleton::new(vec![
        joint("Hips", None, [0.0, 90.0, 0.0], &root_channels),
        joint("Spine", Some(0), [0.0, 10.0, 2.0], &ZXY),
        end,
    ])
    .expect("skeleton");
    let motion = Array2::from_shape_fn((frames, 9), |(t, c)| (t as f64 + 1.0) * (c as f64 - 3.5));
    Bvh {
        skeleton,
        frame_time: 1.0 / 30.0,
        motion,
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

#[test]
fn glb_header_and_chunks_are_laid_out_and_aligned() {
    let glb = bvh_to_glb(&small(5), &GltfOptions::default()).expect("glb");
    assert_eq!(&glb[0..4], b"glTF");
    assert_eq!(u32_at(&glb, 4), 2);
    assert_eq!(u32_at(&glb, 8) as usize, glb.len());
    let json_len = u32_at(&glb, HEADER_LEN) as usize;
    assert_eq!(&glb[16..20], b"JSON");
    assert_eq!(json_len % 4, 0);
    let json = &glb[HEADER_LEN + CHUNK_HEADER_LEN..HEADER_LEN + CHUNK_HEADER_LEN + json_len];
    let bin_at = HEADER_LEN + CHUNK_HEADER_LEN + json_len;
    assert_eq!(bin_at % 4, 0);
    let bin_len = u32_at(&glb, bin_at) as usize;
    assert_eq!(&glb[bin_at + 4..bin_at + 8], b"BIN\0");
    assert_eq!(bin_len % 4, 0);
    assert_eq!(bin_at + CHUNK_HEADER_LEN + bin_len, glb.len());
    // The JSON is padded with spaces only, and describes a buffer that fits in the BIN chunk.
    let text = std::str::from_utf8(json).expect("utf-8");
    let doc = gltf_json::Root::from_str(text.trim_end_matches(' ')).expect("json");
    assert_eq!(doc.buffers.len(), 1);
    assert!(doc.buffers[0].byte_length.0 as usize <= bin_len);
    assert!(doc.buffers[0].uri.is_none());
    for view in &doc.buffer_views {
        let end = view.byte_offset.map_or(0, |o| o.0) + view.byte_length.0;
        assert!(end <= doc.buffers[0].byte_length.0);
        assert_eq!(view.byte_offset.map_or(0, |o| o.0) % 4, 0);
    }
    // Nodes: three joints and the body; rotation channels for the two real joints and the
    // root's translation.
    let names: Vec<_> = doc.nodes.iter().filter_map(|n| n.name.clone()).collect();
    assert_eq!(names, ["Hips", "Spine", "Spine_End", "body"]);
    assert_eq!(doc.skins[0].joints.len(), 3);
    assert_eq!(doc.animations[0].channels.len(), 3);
    let times = &doc.accessors[doc.animations[0].samplers[0].input.value()];
    assert_eq!(times.count.0, 5);
    assert!(times.min.is_some() && times.max.is_some());
}

#[test]
fn embedded_gltf_carries_its_buffer_as_base64() {
    let text = bvh_to_gltf(&small(2), &GltfOptions::default()).expect("gltf");
    let doc = gltf_json::Root::from_slice(&text).expect("json");
    let uri = doc.buffers[0].uri.as_deref().expect("uri");
    let data = uri
        .strip_prefix("data:application/octet-stream;base64,")
        .expect("data uri");
    let bytes =
        base64::Engine::decode(&base64::engine::general_purpose::STANDARD, data).expect("base64");
    assert_eq!(bytes.len() as u64, doc.buffers[0].byte_length.0);
}

#[test]
fn quaternion_of_known_euler_rotations() {
    // 90° about Z: (0, 0, sin 45°, cos 45°).
    let q = quaternion_from_matrix(&rotation::from_euler([2, 0, 1], [90.0, 0.0, 0.0]));
    let h = std::f64::consts::FRAC_1_SQRT_2;
    for (a, b) in q.iter().zip([0.0, 0.0, h, h]) {
        assert!((a - b).abs() < 1e-12, "{q:?}");
    }
    // 180° about X: (1, 0, 0, 0) up to sign.
    let q = quaternion_from_matrix(&rotation::from_euler([0, 1, 2], [180.0, 0.0, 0.0]));
    assert!((q[0].abs() - 1.0).abs() < 1e-12, "{q:?}");
    // Any Euler triple: the quaternion rotates vectors as the matrix does.
    for (k, angles) in [
        [30.0, -70.0, 120.0],
        [170.0, 89.9, -179.0],
        [-5.0, 2.0, 250.0],
    ]
    .into_iter()
    .enumerate()
    {
        let order = [[2, 0, 1], [0, 1, 2], [1, 2, 0]][k];
        let m = rotation::from_euler(order, angles);
        let q = quaternion_from_matrix(&m);
        let norm: f64 = q.iter().map(|c| c * c).sum();
        assert!((norm - 1.0).abs() < 1e-12);
        assert_matrix_close(&quaternion_matrix(q).expect("unit quaternion"), &m);
    }
}

#[test]
fn consecutive_quaternions_stay_on_one_hemisphere() {
    // A full turn about Y, 10° a frame: w changes sign half way unless kept continuous.
    let mut prev: Option<[f64; 4]> = None;
    let mut flipped = 0;
    for k in 0..=72 {
        let raw = quaternion_from_matrix(&rotation::axis_rotation(1, 10.0 * k as f64));
        let q = match prev {
            Some(p) => continue_hemisphere(&p, raw),
            None => raw,
        };
        if q != raw {
            flipped += 1;
        }
        if let Some(p) = prev {
            let dot: f64 = p.iter().zip(&q).map(|(a, b)| a * b).sum();
            assert!(dot > 0.9, "frame {k}: dot {dot}");
        }
        prev = Some(q);
    }
    assert!(flipped > 0, "the test should cross the hemisphere boundary");
    // The writer does the same per joint.
    let mut bvh = small(40);
    for (t, mut row) in bvh.motion.rows_mut().into_iter().enumerate() {
        row[8] = 15.0 * t as f64; // Spine's Yrotation
    }
    let pose = Pose::new(&bvh, 0.01).expect("pose");
    for (_, quats) in &pose.rotations {
        for w in quats.windows(2) {
            let dot: f64 = w[0].iter().zip(&w[1]).map(|(a, b)| a * b).sum();
            assert!(dot >= 0.0);
        }
    }
}

#[test]
fn unwritable_bvhs_are_refused_with_the_reason() {
    let options = GltfOptions::default();
    let mut zero_rate = small(3);
    zero_rate.frame_time = 0.0;
    let e = bvh_to_glb(&zero_rate, &options).expect_err("zero frame time");
    assert!(matches!(e, GltfError::FrameRate { .. }), "{e}");
    assert!(e.to_string().contains("frame time"));
    let mut nan_rate = small(3);
    nan_rate.frame_time = f64::NAN;
    assert!(matches!(
        bvh_to_glb(&nan_rate, &options),
        Err(GltfError::FrameRate { .. })
    ));

    let e = bvh_to_glb(&small(0), &options).expect_err("no frames");
    assert!(matches!(e, GltfError::NoFrames), "{e}");

    let mut nan = small(3);
    nan.motion[[1, 7]] = f64::NAN;
    let e = bvh_to_glb(&nan, &options).expect_err("NaN");
    assert!(
        matches!(e, GltfError::NonFinite { frame: 1, ref joint, .. } if joint == "Spine"),
        "{e}"
    );

    let mut only_end = joint("Tip", None, [0.0; 3], &[]);
    only_end.end_site = true;
    let empty = Bvh {
        skeleton: Skeleton::new(vec![only_end]).expect("skeleton"),
        frame_time: 1.0 / 30.0,
        motion: Array2::zeros((3, 0)),
    };
    let e = bvh_to_glb(&empty, &options).expect_err("no joints");
    assert!(matches!(e, GltfError::NoJoints), "{e}");

    let mut wide = small(3);
    wide.motion = Array2::zeros((3, 4));
    assert!(matches!(
        bvh_to_glb(&wide, &options),
        Err(GltfError::ShapeMismatch {
            expected: 9,
            got: 4
        })
    ));

    let bad_scale = GltfOptions {
        unit_scale: -1.0,
        ..GltfOptions::default()
    };
    assert!(matches!(
        bvh_to_glb(&small(3), &bad_scale),
        Err(GltfError::Scale(_))
    ));
    // Nothing reaches the writer when the BVH is refused.
    let mut out = Vec::new();
    assert!(write_glb(&zero_rate, &options, &mut out).is_err());
    assert!(out.is_empty());
}

/// The nodes' TRS, composed down the hierarchy, put every joint where [`crate::fk`] does.
#[test]
fn node_transforms_reproduce_forward_kinematics_on_real_captures() {
    for rel in [
        "misc/mocapbank_crlf.bvh",
        "misc/mixamo_rig.bvh",
        "bandai/dataset-1_bow_normal_001.bvh",
    ] {
        let bvh = shared_bvh(rel);
        let fk = crate::fk::forward_kinematics(&bvh).expect("fk");
        let scale = 0.01;
        let pose = Pose::new(&bvh, scale).expect("pose");
        let n = pose.names.len();
        let mut worst: f64 = 0.0;
        for t in (0..bvh.frames()).step_by(7) {
            let mut world_r = vec![rotation::IDENTITY; n];
            let mut world_p = vec![[0.0; 3]; n];
            for i in 0..n {
                let mut local_t = pose.rest[i];
                if let Some((_, m)) = pose.translations.iter().find(|(j, _)| *j == i) {
                    local_t = m[t];
                }
                let local_r = pose
                    .rotations
                    .iter()
                    .find(|(j, _)| *j == i)
                    .map_or(rotation::IDENTITY, |(_, q)| {
                        quaternion_matrix(q[t]).expect("unit quaternion")
                    });
                let (pr, pp) = match pose.parents[i] {
                    Some(p) => (world_r[p], world_p[p]),
                    None => (rotation::IDENTITY, [0.0; 3]),
                };
                let d = rotation::apply(&pr, &local_t);
                world_p[i] = [pp[0] + d[0], pp[1] + d[1], pp[2] + d[2]];
                world_r[i] = rotation::mul(&pr, &local_r);
                for (k, m) in world_p[i].iter().enumerate() {
                    worst = worst.max((m / scale - fk.positions()[[t, i, k]]).abs());
                }
            }
        }
        assert!(worst < 1e-6, "{rel}: worst {worst} cm");
        bvh_to_glb(&bvh, &GltfOptions::default()).expect("glb");
    }
}

fn assert_matrix_close(a: &Mat3, b: &Mat3) {
    for r in 0..3 {
        for c in 0..3 {
            assert!((a[r][c] - b[r][c]).abs() < 1e-9, "{a:?} vs {b:?}");
        }
    }
}

mod vrma {
    //! The VRMA writer: facing, the extension's bones, the units it refuses.

    use super::super::vrma::{face_plus_z, EXTENSION};
    use super::super::{motion_to_vrma, VrmaError};
    use crate::motion::{Joint as MotionJoint, Motion};
    use crate::rig::map::{keys, Tree};
    use ndarray::Array2;
    use serde_json::{json, Value};

    /// An upper body facing −Z (its right arm at +X), two frames: the left forearm drops.
    fn motion() -> Motion {
        let joints: Vec<(&str, Option<usize>, [f64; 3])> = vec![
            ("Hips", None, [0.0, 100.0, 0.0]),
            ("Spine", Some(0), [0.0, 20.0, 0.0]),
            ("Spine1", Some(1), [0.0, 20.0, 0.0]),
            ("Neck", Some(2), [0.0, 15.0, 0.0]),
            ("Head", Some(3), [0.0, 10.0, 0.0]),
            ("LeftShoulder", Some(2), [-3.0, 12.0, 0.0]),
            ("LeftArm", Some(5), [-12.0, 0.0, 0.0]),
            ("LeftForeArm", Some(6), [-28.0, 0.0, 0.0]),
            ("RightShoulder", Some(2), [3.0, 12.0, 0.0]),
            ("RightArm", Some(8), [12.0, 0.0, 0.0]),
            ("RightForeArm", Some(9), [28.0, 0.0, 0.0]),
        ];
        let n = joints.len();
        let mut rows = Array2::zeros((2, 3 * n));
        for f in 0..2 {
            let mut world = vec![[0.0; 3]; n];
            for (j, (name, parent, offset)) in joints.iter().enumerate() {
                let o = if f == 1 && *name == "LeftForeArm" {
                    [0.0, -28.0, 0.0]
                } else {
                    *offset
                };
                let base = parent.map_or([0.0; 3], |p| world[p]);
                world[j] = std::array::from_fn(|a| base[a] + o[a]);
                for a in 0..3 {
                    rows[[f, 3 * j + a]] = world[j][a];
                }
            }
        }
        let joints: Vec<MotionJoint> = joints
            .iter()
            .map(|(name, parent, offset)| MotionJoint {
                name: name.to_string(),
                parent: *parent,
                offset: *offset,
            })
            .collect();
        Motion::on_joints(rows, 20.0, &joints).expect("motion")
    }

    fn json_chunk(glb: &[u8]) -> Value {
        let len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
        serde_json::from_slice(&glb[20..20 + len]).expect("json")
    }

    #[test]
    fn motion_facing_minus_z_is_turned_to_face_plus_z() {
        let mut m = motion();
        let names = m.names().expect("names").to_vec();
        let parents = m.parents().expect("parents").to_vec();
        let k = keys(&Tree {
            names: &names,
            parents: &parents,
            aliases: &[],
        });
        face_plus_z(&mut m, &k);
        // Facing +Z, the character's left arm is at +X.
        let (l, r) = (6, 9);
        assert!(m.rows()[[0, 3 * l]] > 10.0 && m.rows()[[0, 3 * r]] < -10.0);
        // Already facing +Z: kept.
        let before = m.rows().to_owned();
        face_plus_z(&mut m, &k);
        assert_eq!(m.rows(), before.view());
    }

    #[test]
    fn vrma_names_its_human_bones_and_animates_them() {
        let glb = motion_to_vrma(&motion()).expect("vrma");
        let doc = json_chunk(&glb);
        assert_eq!(doc["extensionsUsed"], json!([EXTENSION]));
        let ext = &doc["extensions"][EXTENSION];
        assert_eq!(ext["specVersion"], "1.0");
        let bones = ext["humanoid"]["humanBones"].as_object().expect("bones");
        assert_eq!(bones["hips"]["node"], 0);
        for (bone, v) in bones {
            let node = v["node"].as_u64().expect("node") as usize;
            assert_eq!(doc["nodes"][node]["name"], bone.as_str());
        }
        assert!(bones.contains_key("leftThumbMetacarpal") && bones.contains_key("rightToes"));
        assert!(!bones.keys().any(|b| b.ends_with("_End")));
        let channels = doc["animations"][0]["channels"]
            .as_array()
            .expect("channels");
        let rotations = channels
            .iter()
            .filter(|c| c["target"]["path"] == "rotation")
            .count();
        assert_eq!(rotations, bones.len());
        // The hips stand as high as the legs are long (defaults scaled to the motion).
        let hips_y = doc["nodes"][0]["translation"][1].as_f64().expect("y");
        assert!((0.5..1.5).contains(&hips_y), "{hips_y}");

        let m = motion().with_units("furlong");
        assert!(matches!(motion_to_vrma(&m), Err(VrmaError::Units(_))));
    }
}
