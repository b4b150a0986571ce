//! The viewer page on the user's avatar: one self-contained HTML page that draws the skinned
//! mesh of a glTF/VRM rig with the motion retargeted onto it, with its own WebGL2 code (linear
//! blend skinning in the vertex shader, the joints' matrices of the current frame in a float
//! texture, Lambert lighting, depth test) and the stick figure page's controls and clock.
//!
//! The mesh and the matrices are embedded as base64 little-endian arrays (float32 positions,
//! normals, weights and colours, uint16 joints, uint32 indices); the matrices take
//! `frames × joints × 12` floats (48 bytes per joint and frame before base64's third).

use crate::error::RenderError;
use crate::scene::{label, Scene};
use crate::viewer::{data_uri, Page};
use base64::Engine as _;
use gesture_core::rig::Avatar;
use serde::Serialize;
use std::path::Path;

/// The page, with `/*GESTURE_DATA*/` where the JSON goes.
const TEMPLATE: &str = include_str!("avatar.html");

#[derive(Debug, Serialize)]
struct AvatarData {
    title: String,
    fps: f64,
    frames: usize,
    /// Seconds into the audio of frame 0.
    start: f64,
    audio: Option<String>,
    avatar: Mesh,
}

#[derive(Debug, Serialize)]
struct Mesh {
    vertex_count: usize,
    joint_count: usize,
    /// Centre and diagonal of the skinned vertices' box at frame 0 (metres).
    centre: [f64; 3],
    extent: f64,
    positions: String,
    normals: String,
    joints: String,
    weights: String,
    colours: String,
    indices: String,
    matrices: String,
}

fn b64<T: Copy>(values: &[T], bytes: impl Fn(T) -> Vec<u8>) -> String {
    let raw: Vec<u8> = values.iter().flat_map(|&v| bytes(v)).collect();
    base64::engine::general_purpose::STANDARD.encode(raw)
}

fn f32s(v: &[f32]) -> String {
    b64(v, |x| x.to_le_bytes().to_vec())
}

impl Page {
    /// The page of `avatar` (one motion retargeted onto a glTF rig, [`Avatar`]), titled and
    /// timed by `scene` (its first motion's label, `scene.start`), with the file `audio`
    /// embedded as [`Page::new`] does.
    pub fn avatar(
        scene: &Scene,
        avatar: &Avatar,
        audio: Option<&Path>,
    ) -> Result<Page, RenderError> {
        let audio = audio.map(data_uri).transpose()?;
        let (lo, hi) = avatar.bounds(0).unwrap_or(([0.0; 3], [0.0; 3]));
        let centre = [0, 1, 2].map(|a| (lo[a] + hi[a]) / 2.0);
        let extent = (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>().sqrt();
        let data = AvatarData {
            title: scene.motions.first().map(label).unwrap_or("").to_string(),
            fps: avatar.fps,
            frames: avatar.frames(),
            start: scene.start,
            audio,
            avatar: Mesh {
                vertex_count: avatar.vertex_count(),
                joint_count: avatar.joint_count,
                centre,
                extent,
                positions: f32s(&avatar.positions),
                normals: f32s(&avatar.normals),
                joints: b64(&avatar.joints, |x| x.to_le_bytes().to_vec()),
                weights: f32s(&avatar.weights),
                colours: f32s(&avatar.colours),
                indices: b64(&avatar.indices, |x| x.to_le_bytes().to_vec()),
                matrices: f32s(&avatar.matrices),
            },
        };
        Ok(Page {
            html: crate::viewer::fill(TEMPLATE, &data)?,
        })
    }
}
