//! The glTF document of a BVH: joint nodes, skin, animation and the procedural body.

use super::container::{bounds, f32_bytes, u16_bytes, u32_bytes, Builder, Layout};
use super::mesh;
use super::pose::Pose;
use super::{GltfError, GltfOptions};
use crate::bvh::Bvh;
use gltf_json::accessor::{ComponentType, Type};
use gltf_json::animation::{Channel, Interpolation, Property, Sampler, Target as AnimTarget};
use gltf_json::buffer::Target;
use gltf_json::material::{PbrBaseColorFactor, PbrMetallicRoughness, StrengthFactor};
use gltf_json::mesh::{Mode, Primitive, Semantic};
use gltf_json::validation::Checked;
use gltf_json::{Accessor, Animation, Asset, Index, Material, Mesh, Node, Root, Scene, Skin};
use std::collections::BTreeMap;

const SCALAR_F32: Layout = Layout {
    kind: Type::Scalar,
    component: ComponentType::F32,
    target: None,
};

/// The document and its binary buffer (buffer 0).
pub(super) fn build(bvh: &Bvh, options: &GltfOptions) -> Result<(Root, Vec<u8>), GltfError> {
    let pose = Pose::new(bvh, options.unit_scale)?;
    let mut b = Builder::new(Root {
        asset: Asset {
            generator: Some(format!("gesture {}", env!("CARGO_PKG_VERSION"))),
            ..Asset::default()
        },
        ..Root::default()
    });
    let joints = joint_nodes(&mut b, &pose);
    // The skin only with the body that uses it (without, it would be an unused object).
    let skin = options.mesh.then(|| skin(&mut b, &pose, &joints));
    animation(&mut b, &pose, &joints, &options.animation_name);
    let mut scene_nodes = vec![joints[0]];
    if let Some(skin) = skin {
        if let Some(mesh) = body_mesh(&mut b, &pose) {
            let node = b.root.push(Node {
                mesh: Some(mesh),
                skin: Some(skin),
                name: Some("body".to_string()),
                ..Node::default()
            });
            scene_nodes.push(node);
        }
    }
    let scene = b.root.push(Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("scene".to_string()),
        nodes: scene_nodes,
    });
    b.root.scene = Some(scene);
    b.finish()
}

/// One node per skeleton joint, in skeleton order, at its rest offset.
fn joint_nodes(b: &mut Builder, pose: &Pose) -> Vec<Index<Node>> {
    let n = pose.names.len();
    let mut children: Vec<Vec<Index<Node>>> = vec![Vec::new(); n];
    for (i, p) in pose.parents.iter().enumerate() {
        if let Some(p) = *p {
            children[p].push(Index::new(i as u32));
        }
    }
    let first = b.root.nodes.len();
    for (i, kids) in children.into_iter().enumerate() {
        let t = pose.rest[i];
        b.root.push(Node {
            name: Some(pose.names[i].clone()),
            translation: (t != [0.0; 3]).then(|| t.map(|c| c as f32)),
            children: (!kids.is_empty()).then(|| {
                kids.iter()
                    .map(|k| Index::new(k.value() as u32 + first as u32))
                    .collect()
            }),
            ..Node::default()
        });
    }
    (first..first + n).map(|i| Index::new(i as u32)).collect()
}

/// The skin over every joint node; inverse bind matrices undo the rest pose (pure translations,
/// as the rest pose has no rotation).
fn skin(b: &mut Builder, pose: &Pose, joints: &[Index<Node>]) -> Index<Skin> {
    let matrices = pose.rest_world.iter().flat_map(|p| {
        let mut m = [0.0f32; 16];
        m[0] = 1.0;
        m[5] = 1.0;
        m[10] = 1.0;
        m[15] = 1.0;
        m[12] = -p[0] as f32;
        m[13] = -p[1] as f32;
        m[14] = -p[2] as f32;
        m
    });
    let ibm = b.accessor(
        &f32_bytes(matrices),
        joints.len(),
        Layout {
            kind: Type::Mat4,
            component: ComponentType::F32,
            target: None,
        },
        None,
    );
    b.root.push(Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(ibm),
        joints: joints.to_vec(),
        name: Some("skeleton".to_string()),
        skeleton: Some(joints[0]),
    })
}

/// One LINEAR animation: rotation of every joint, translation of the root and of the joints
/// with position channels.
fn animation(b: &mut Builder, pose: &Pose, joints: &[Index<Node>], name: &str) {
    let (lo, hi) = bounds(&pose.times.iter().map(|&t| [t]).collect::<Vec<_>>());
    let input = b.accessor(
        &f32_bytes(pose.times.iter().copied()),
        pose.times.len(),
        SCALAR_F32,
        Some((lo, hi)),
    );
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut add = |output: Index<Accessor>, node: usize, path: Property| {
        let sampler = Index::new(samplers.len() as u32);
        samplers.push(Sampler {
            extensions: None,
            extras: Default::default(),
            input,
            interpolation: Checked::Valid(Interpolation::Linear),
            output,
        });
        channels.push(Channel {
            sampler,
            target: AnimTarget {
                extensions: None,
                extras: Default::default(),
                node: joints[node],
                path: Checked::Valid(path),
            },
            extensions: None,
            extras: Default::default(),
        });
    };
    for (node, quats) in &pose.rotations {
        let values = quats.iter().flat_map(|q| q.map(|c| c as f32));
        let output = b.accessor(
            &f32_bytes(values),
            quats.len(),
            Layout {
                kind: Type::Vec4,
                component: ComponentType::F32,
                target: None,
            },
            None,
        );
        add(output, *node, Property::Rotation);
    }
    for (node, moves) in &pose.translations {
        let values = moves.iter().flat_map(|t| t.map(|c| c as f32));
        let output = b.accessor(
            &f32_bytes(values),
            moves.len(),
            Layout {
                kind: Type::Vec3,
                component: ComponentType::F32,
                target: None,
            },
            None,
        );
        add(output, *node, Property::Translation);
    }
    b.root.push(Animation {
        extensions: None,
        extras: Default::default(),
        channels,
        name: Some(name.to_string()),
        samplers,
    });
}

/// The procedural body's mesh and its material, or `None` when no bone is long enough.
fn body_mesh(b: &mut Builder, pose: &Pose) -> Option<Index<Mesh>> {
    let body = mesh::body(&pose.parents, &pose.rest_world);
    if body.indices.is_empty() {
        return None;
    }
    let count = body.positions.len();
    let vertex = |kind, component| Layout {
        kind,
        component,
        target: Some(Target::ArrayBuffer),
    };
    let positions = b.accessor(
        &f32_bytes(body.positions.iter().flatten().copied()),
        count,
        vertex(Type::Vec3, ComponentType::F32),
        Some(bounds(&body.positions)),
    );
    let normals = b.accessor(
        &f32_bytes(body.normals.iter().flatten().copied()),
        count,
        vertex(Type::Vec3, ComponentType::F32),
        None,
    );
    let joints = b.accessor(
        &u16_bytes(body.joints.iter().flatten().copied()),
        count,
        vertex(Type::Vec4, ComponentType::U16),
        None,
    );
    let weights = b.accessor(
        &f32_bytes(body.weights.iter().flatten().copied()),
        count,
        vertex(Type::Vec4, ComponentType::F32),
        None,
    );
    let indices = b.accessor(
        &u32_bytes(body.indices.iter().copied()),
        body.indices.len(),
        Layout {
            kind: Type::Scalar,
            component: ComponentType::U32,
            target: Some(Target::ElementArrayBuffer),
        },
        None,
    );
    let material = b.root.push(Material {
        name: Some("body".to_string()),
        pbr_metallic_roughness: PbrMetallicRoughness {
            base_color_factor: PbrBaseColorFactor([0.80, 0.72, 0.62, 1.0]),
            metallic_factor: StrengthFactor(0.0),
            roughness_factor: StrengthFactor(0.8),
            ..PbrMetallicRoughness::default()
        },
        ..Material::default()
    });
    let attributes = BTreeMap::from([
        (Checked::Valid(Semantic::Positions), positions),
        (Checked::Valid(Semantic::Normals), normals),
        (Checked::Valid(Semantic::Joints(0)), joints),
        (Checked::Valid(Semantic::Weights(0)), weights),
    ]);
    Some(b.root.push(Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some("body".to_string()),
        primitives: vec![Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(indices),
            material: Some(material),
            mode: Checked::Valid(Mode::Triangles),
            targets: None,
        }],
        weights: None,
    }))
}
