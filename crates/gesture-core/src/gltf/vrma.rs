//! VRM Animation (`.vrma`, the `VRMC_vrm_animation` 1.0 extension): motion for any VRM avatar,
//! as three-vrm's `VRMAnimationLoaderPlugin` and VRM applications load it.
//!
//! A VRMA is a GLB whose humanoid bones are nodes in the VRM T-pose (+Y up, metres, the
//! character facing +Z, its left arm along +X), named by the extension's `humanBones`, with one
//! animation: a rotation channel per bone and the translation of the hips. The motion's own
//! skeleton is not in that pose, so the motion is retargeted ([`crate::rig`]) onto a humanoid
//! built here in the T-pose: VRM bone names, the motion's bone lengths where its joints name
//! the same bones (the defaults of a 1.7 m adult, scaled to the motion, elsewhere), legs
//! standing on the ground (y = 0) whether the motion has legs or not. Before that the motion is
//! turned about the vertical by the multiple of 90° that makes its character face +Z on average
//! (the Trinity captures face −Z), so a take that turns keeps its turns.

use super::{container, document, GltfError, GltfOptions};
use crate::bvh::Bvh;
use crate::motion::{Motion, MotionError};
use crate::rig::map::{keys, Tree};
use crate::rig::{retarget, RetargetOptions, Rig, RigError};
use crate::skeleton::{Channel, Joint, Skeleton, SkeletonError};
use ndarray::Array2;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use thiserror::Error;

/// The extension's name.
pub(super) const EXTENSION: &str = "VRMC_vrm_animation";

/// Why a motion cannot be written as VRM Animation.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum VrmaError {
    /// The motion lacks joint names or parents.
    #[error("the motion: {0}")]
    Motion(#[from] MotionError),
    /// The motion's length unit is not one a VRM's metres can be had from.
    #[error("the motion's length unit '{0}' is not cm, m or mm: no VRM metres from it")]
    Units(String),
    /// The built humanoid is not a skeleton (a bug, reported rather than hidden).
    #[error("the VRM humanoid: {0}")]
    Skeleton(#[from] SkeletonError),
    /// The motion could not be retargeted onto the humanoid.
    #[error("retargeting onto the VRM humanoid: {0}")]
    Rig(#[from] Box<RigError>),
    /// The animated humanoid could not be written as glTF.
    #[error(transparent)]
    Gltf(#[from] GltfError),
}

/// One bone of the T-pose humanoid: its name, its parent's, and its default offset from the
/// parent in centimetres (left side; the right one mirrors x).
struct Bone {
    name: String,
    parent: Option<String>,
    offset: [f64; 3],
    end_site: bool,
}

/// A finger: its name, its three joints, the first joint's offset from the hand and the three
/// bones' lengths (cm).
type Finger = (&'static str, [&'static str; 3], [f64; 3], [f64; 3]);

/// The default T-pose humanoid (VRM bone names, End Sites as `<bone>_End`), parents first.
fn humanoid() -> Vec<Bone> {
    let mut out = Vec::new();
    let mut add = |name: &str, parent: Option<&str>, offset: [f64; 3]| {
        out.push(Bone {
            end_site: name.ends_with("_End"),
            name: name.to_string(),
            parent: parent.map(str::to_string),
            offset,
        });
    };
    add("hips", None, [0.0; 3]);
    add("spine", Some("hips"), [0.0, 10.0, 0.0]);
    add("chest", Some("spine"), [0.0, 12.0, 0.0]);
    add("upperChest", Some("chest"), [0.0, 12.0, 0.0]);
    add("neck", Some("upperChest"), [0.0, 14.0, 0.0]);
    add("head", Some("neck"), [0.0, 9.0, 0.0]);
    add("head_End", Some("head"), [0.0, 18.0, 0.0]);
    // Fingers straight along the arm, the thumb halfway between +X and +Z (forward).
    let fingers: [Finger; 5] = [
        (
            "Thumb",
            ["Metacarpal", "Proximal", "Distal"],
            [2.0, -0.5, 2.0],
            [2.0, 2.5, 2.0],
        ),
        (
            "Index",
            ["Proximal", "Intermediate", "Distal"],
            [9.0, 0.0, 2.5],
            [4.0, 2.5, 2.0],
        ),
        (
            "Middle",
            ["Proximal", "Intermediate", "Distal"],
            [9.5, 0.0, 0.8],
            [4.5, 3.0, 2.0],
        ),
        (
            "Ring",
            ["Proximal", "Intermediate", "Distal"],
            [9.0, 0.0, -0.8],
            [4.0, 2.8, 2.0],
        ),
        (
            "Little",
            ["Proximal", "Intermediate", "Distal"],
            [8.0, 0.0, -2.4],
            [3.0, 2.0, 1.8],
        ),
    ];
    for (side, x) in [("left", 1.0), ("right", -1.0)] {
        let b = |part: &str| format!("{side}{part}");
        let m = |o: [f64; 3]| [x * o[0], o[1], o[2]];
        add(&b("Shoulder"), Some("upperChest"), m([2.0, 10.0, 0.0]));
        add(&b("UpperArm"), Some(&b("Shoulder")), m([13.0, 0.0, 0.0]));
        add(&b("LowerArm"), Some(&b("UpperArm")), m([28.0, 0.0, 0.0]));
        add(&b("Hand"), Some(&b("LowerArm")), m([26.0, 0.0, 0.0]));
        for (finger, joints, first, lengths) in &fingers {
            // The direction of the finger's bones beyond its first joint.
            let along = if *finger == "Thumb" {
                [0.5f64.sqrt(), 0.0, 0.5f64.sqrt()]
            } else {
                [1.0, 0.0, 0.0]
            };
            let mut parent = b("Hand");
            for (k, joint) in joints.iter().enumerate() {
                let name = b(&format!("{finger}{joint}"));
                let offset = match k {
                    0 => *first,
                    _ => along.map(|a| a * lengths[k - 1]),
                };
                add(&name, Some(&parent), m(offset));
                parent = name;
            }
            add(
                &format!("{parent}_End"),
                Some(&parent),
                m(along.map(|a| a * lengths[2])),
            );
        }
    }
    for (side, x) in [("left", 1.0), ("right", -1.0)] {
        let b = |part: &str| format!("{side}{part}");
        let m = |o: [f64; 3]| [x * o[0], o[1], o[2]];
        add(&b("UpperLeg"), Some("hips"), m([9.0, -6.0, 0.0]));
        add(&b("LowerLeg"), Some(&b("UpperLeg")), m([0.0, -42.0, 0.0]));
        add(&b("Foot"), Some(&b("LowerLeg")), m([0.0, -40.0, 0.0]));
        add(&b("Toes"), Some(&b("Foot")), m([0.0, -6.0, 12.0]));
        add(&b("Toes_End"), Some(&b("Toes")), m([0.0, 0.0, 5.0]));
    }
    out
}

/// Metres per unit of a motion's length unit.
fn metres_per_unit(units: &str) -> Option<f64> {
    match units {
        "cm" => Some(0.01),
        "m" => Some(1.0),
        "mm" => Some(0.001),
        _ => None,
    }
}

/// The VRMA (GLB) of `motion`: see the module's documentation.
pub fn motion_to_vrma(motion: &Motion) -> Result<Vec<u8>, VrmaError> {
    let unit_scale =
        metres_per_unit(motion.units()).ok_or_else(|| VrmaError::Units(motion.units().into()))?;
    let names = motion.names().ok_or(MotionError::Missing("joint names"))?;
    let parents = motion.parents().ok_or(MotionError::Missing("parents"))?;
    let source = Tree {
        names,
        parents,
        aliases: &[],
    };
    let mkeys = keys(&source);
    let mut motion = motion.clone();
    face_plus_z(&mut motion, &mkeys);

    let bones = humanoid();
    let bnames: Vec<String> = bones.iter().map(|b| b.name.clone()).collect();
    let bparents: Vec<Option<usize>> = bones
        .iter()
        .map(|b| {
            b.parent
                .as_ref()
                .and_then(|p| bnames.iter().position(|n| n == p))
        })
        .collect();
    let target = Tree {
        names: &bnames,
        parents: &bparents,
        aliases: &[],
    };
    let by_key: BTreeMap<&str, usize> = mkeys
        .iter()
        .enumerate()
        .filter_map(|(j, k)| k.as_deref().map(|k| (k, j)))
        .collect();
    let paired: Vec<Option<usize>> = keys(&target)
        .iter()
        .map(|k| k.as_deref().and_then(|k| by_key.get(k).copied()))
        .collect();
    let offsets = fitted_offsets(&motion, &source, &bones, &bparents, &paired, unit_scale);
    // Legs stand on the ground: the hips as high as the leg's chain is long.
    let leg = ["leftUpperLeg", "leftLowerLeg", "leftFoot", "leftToes"];
    let height: f64 = leg
        .iter()
        .filter_map(|b| bnames.iter().position(|n| n == b))
        .map(|j| -offsets[j][1])
        .sum();

    let rot = [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];
    let joints: Vec<Joint> = bones
        .iter()
        .enumerate()
        .map(|(j, b)| Joint {
            name: b.name.clone(),
            parent: bparents[j],
            offset: if j == 0 {
                [0.0, height, 0.0]
            } else {
                offsets[j]
            },
            channels: match (j, b.end_site) {
                (_, true) => vec![],
                (0, _) => [Channel::Xposition, Channel::Yposition, Channel::Zposition]
                    .into_iter()
                    .chain(rot)
                    .collect(),
                _ => rot.to_vec(),
            },
            end_site: b.end_site,
        })
        .collect();
    let skeleton = Skeleton::new(joints)?;
    let mut rest = Array2::zeros((1, skeleton.channel_count()));
    rest[[0, 1]] = height;
    let rig = Rig::from_bvh(Bvh {
        skeleton,
        frame_time: 1.0 / motion.fps(),
        motion: rest,
    })
    .map_err(Box::new)?;
    let options = RetargetOptions {
        map: Some(end_site_map(&bones, &bparents, &paired, &source)).filter(|m| !m.is_empty()),
        in_place: false,
    };
    let done = retarget(&motion, &rig, &options).map_err(Box::new)?;

    let gltf = GltfOptions {
        unit_scale,
        mesh: false,
        animation_name: "motion".into(),
    };
    let (root, bin) = document::build(&without_end_sites(done.bvh)?, &gltf)?;
    let mut human = serde_json::Map::new();
    for b in bones.iter().filter(|b| !b.end_site) {
        let node = root
            .nodes
            .iter()
            .position(|n| n.name.as_deref() == Some(&b.name));
        if let Some(node) = node {
            human.insert(b.name.clone(), json!({ "node": node }));
        }
    }
    let mut doc = serde_json::to_value(&root).map_err(GltfError::from)?;
    if let Value::Object(o) = &mut doc {
        o.insert("extensionsUsed".into(), json!([EXTENSION]));
        o.insert(
            "extensions".into(),
            json!({ EXTENSION: { "specVersion": "1.0", "humanoid": { "humanBones": human } } }),
        );
    }
    let json = serde_json::to_vec(&doc).map_err(GltfError::from)?;
    Ok(container::glb_bytes(json, bin)?)
}

/// `bvh` less its End Sites (leaves without channels, so the motion's columns stay): a VRMA
/// needs the bones alone, and End Sites would be empty nodes.
fn without_end_sites(bvh: Bvh) -> Result<Bvh, SkeletonError> {
    let joints = bvh.skeleton.joints();
    let mut index = vec![None; joints.len()];
    let mut kept = Vec::new();
    for (j, joint) in joints.iter().enumerate() {
        if !joint.end_site {
            index[j] = Some(kept.len());
            kept.push(Joint {
                parent: joint.parent.and_then(|p| index[p]),
                ..joint.clone()
            });
        }
    }
    Ok(Bvh {
        skeleton: Skeleton::new(kept)?,
        ..bvh
    })
}

/// Turns `motion` about the vertical through the origin by the multiple of 90° that makes its
/// character face +Z: the facing is `up × right`, right being from the left to the right upper
/// arm (or leg, or shoulder) averaged over the frames. Motion without such a pair is kept.
pub(super) fn face_plus_z(motion: &mut Motion, mkeys: &[Option<String>]) {
    let find = |k: &str| mkeys.iter().position(|m| m.as_deref() == Some(k));
    let pair = ["UpperArm", "UpperLeg", "Shoulder"]
        .iter()
        .find_map(|p| Some((find(&format!("left{p}"))?, find(&format!("right{p}"))?)));
    let Some((l, r)) = pair else { return };
    let rows = motion.rows();
    let (mut rx, mut rz) = (0.0, 0.0);
    for row in rows.rows() {
        rx += row[3 * r] - row[3 * l];
        rz += row[3 * r + 2] - row[3 * l + 2];
    }
    if rx == 0.0 && rz == 0.0 {
        return;
    }
    // up × right = (rz, 0, −rx); its yaw from +Z, in quarter turns.
    let yaw = rz.atan2(-rx);
    let quarters = (yaw / std::f64::consts::FRAC_PI_2).round() as i64;
    let (sin, cos) = match quarters.rem_euclid(4) {
        0 => return,
        1 => (-1.0, 0.0),
        2 => (0.0, -1.0),
        _ => (1.0, 0.0),
    };
    // A turn by −yaw about +Y: x' = x cos + z sin, z' = −x sin + z cos.
    let mut rows = motion.rows_mut();
    for mut row in rows.rows_mut() {
        for j in 0..row.len() / 3 {
            let (x, z) = (row[3 * j], row[3 * j + 2]);
            row[3 * j] = x * cos + z * sin;
            row[3 * j + 2] = -x * sin + z * cos;
        }
    }
}

/// The humanoid's offsets in the motion's units: each chain of bones between two humanoid
/// joints the motion names gets the motion's median length between those joints, shared in
/// the default proportions; every other bone the default length scaled as the measured ones
/// are on average (or converted from cm when none is).
fn fitted_offsets(
    motion: &Motion,
    source: &Tree,
    bones: &[Bone],
    bparents: &[Option<usize>],
    paired: &[Option<usize>],
    unit_scale: f64,
) -> Vec<[f64; 3]> {
    let rows = motion.rows();
    let n = bones.len();
    let norm = |o: &[f64; 3]| o.iter().map(|c| c * c).sum::<f64>().sqrt();
    let mut factor: Vec<Option<f64>> = vec![None; n];
    let (mut measured, mut default) = (0.0, 0.0);
    for c in 0..n {
        let Some(mc) = paired[c] else { continue };
        let mut a = bparents[c];
        while let Some(x) = a {
            if paired[x].is_some() {
                break;
            }
            a = bparents[x];
        }
        let Some(a) = a else { continue };
        let Some(ma) = paired[a] else { continue };
        if source.path(ma, mc).is_none() {
            continue;
        }
        let mut lengths: Vec<f64> = rows
            .rows()
            .into_iter()
            .map(|r| {
                let d: [f64; 3] = std::array::from_fn(|k| r[3 * mc + k] - r[3 * ma + k]);
                norm(&d)
            })
            .filter(|l| l.is_finite())
            .collect();
        lengths.sort_by(f64::total_cmp);
        let Some(&length) = lengths.get(lengths.len() / 2) else {
            continue;
        };
        let mut chain = vec![c];
        let mut k = c;
        while let Some(p) = bparents[k].filter(|&p| p != a) {
            chain.push(p);
            k = p;
        }
        let whole: f64 = chain.iter().map(|&j| norm(&bones[j].offset)).sum();
        if length > 1e-6 && whole > 0.0 {
            for &j in &chain {
                factor[j] = Some(length / whole);
            }
            measured += length;
            default += whole;
        }
    }
    let overall = if default > 0.0 {
        measured / default
    } else {
        0.01 / unit_scale
    };
    (0..n)
        .map(|j| {
            let f = factor[j]
                .or_else(|| {
                    bones[j]
                        .end_site
                        .then(|| bparents[j].and_then(|p| factor[p]))?
                })
                .unwrap_or(overall);
            bones[j].offset.map(|o| o * f)
        })
        .collect()
}

/// End Sites aimed at the motion's joint beyond a leaf bone, where the motion has one: the
/// head's top (ZEGGS' `HeadEnd`), the fourth finger joints, the toes' ends. Without them those
/// bones would keep their rest rotation.
fn end_site_map(
    bones: &[Bone],
    bparents: &[Option<usize>],
    paired: &[Option<usize>],
    source: &Tree,
) -> BTreeMap<String, String> {
    let skeys = keys(source);
    let mut out = BTreeMap::new();
    for (j, b) in bones.iter().enumerate() {
        let Some(ms) = bparents[j].filter(|_| b.end_site).and_then(|p| paired[p]) else {
            continue;
        };
        let kids: Vec<usize> = (0..source.parents.len())
            .filter(|&c| source.parents[c] == Some(ms))
            .collect();
        if let [only] = kids.as_slice() {
            if skeys[*only].is_none() {
                out.insert(b.name.clone(), source.names[*only].clone());
            }
        }
    }
    out
}
