//! Motion as one JSON document: `{"fps", "units", "joints": [{"name", "parent"}], "frames":
//! [[x0, y0, z0, x1, …], …]}` (positions as `f32`).

use super::Motion;
use std::io::Write;

/// The document for `motion`.
pub fn document(motion: &Motion) -> serde_json::Value {
    let names: Vec<String> = match motion.names() {
        Some(n) => n.to_vec(),
        None => (0..motion.joint_count())
            .map(|j| format!("joint{j}"))
            .collect(),
    };
    let parents = motion.parents();
    let joints: Vec<serde_json::Value> = names
        .iter()
        .enumerate()
        .map(|(j, name)| serde_json::json!({"name": name, "parent": parents.and_then(|p| p[j])}))
        .collect();
    let frames: Vec<Vec<f32>> = motion
        .rows()
        .rows()
        .into_iter()
        .map(|r| r.iter().map(|&v| v as f32).collect())
        .collect();
    serde_json::json!({
        "fps": motion.fps(),
        "units": motion.units(),
        "joints": joints,
        "frames": frames,
    })
}

/// Writes `motion` as JSON to `w`.
pub fn write(motion: &Motion, w: &mut impl Write) -> serde_json::Result<()> {
    serde_json::to_writer(w, &document(motion))
}
