//! Loading position sequences for evaluation: `.npy` arrays with an optional JSON sidecar, and
//! BVH takes through forward kinematics. [`load_clip`] also keeps the skeleton's parents, for
//! drawing (`gesture-cli render` / `view`).

use super::EvalError;
use crate::bvh::BvhLimits;
use ndarray::{Array2, ArrayD, Ix2};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One motion sequence as joint positions in centimetres.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// Base name (file stem) used to pair reference and predicted sequences.
    pub name: String,
    /// Positions `[frames, joints * 3]` in cm (x, y, z per joint).
    pub positions: Array2<f64>,
    /// Joint names, when a sidecar gave them; without them only the "all" set exists.
    pub joint_names: Option<Vec<String>>,
    /// Frames per second.
    pub fps: f64,
    /// Where it was read from (for messages).
    pub source: PathBuf,
}

impl Sequence {
    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.positions.ncols() / 3
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.positions.nrows()
    }
}

/// A [`Sequence`] with the parent of each joint, when the file tells them (a BVH, or a sidecar
/// with `parents` or joints as `{"name", "parent"}`).
#[derive(Debug, Clone)]
pub struct Clip {
    /// The positions (cm), names and frame rate.
    pub sequence: Sequence,
    /// Parent of each joint as an index into the joints, `None` for a root; absent when unknown.
    pub parents: Option<Vec<Option<usize>>>,
}

/// The JSON sidecar `X.json` beside `X.npy`; keys other than these are ignored.
#[derive(Debug, Deserialize)]
struct Sidecar {
    joints: Vec<SidecarJoint>,
    /// Parent index of each joint (as `gesture-cli motion` writes them).
    #[serde(default)]
    parents: Option<Vec<Option<usize>>>,
    #[serde(default)]
    fps: Option<f64>,
    /// Unit of the positions: "cm" (default), "m" or "mm"; converted to cm on load.
    #[serde(default)]
    units: Option<String>,
}

/// A joint of the sidecar: `{"name": …}` or just its name (as `gesture-cli motion` writes).
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum SidecarJoint {
    Named {
        name: String,
        #[serde(default)]
        parent: Option<usize>,
    },
    Name(String),
}

impl SidecarJoint {
    fn name(&self) -> &str {
        match self {
            SidecarJoint::Named { name, .. } | SidecarJoint::Name(name) => name,
        }
    }
}

/// Loads one sequence. `.npy` (float32 or float64, `[frames, joints*3]` or `[frames, joints, 3]`)
/// with an optional `X.json` sidecar; `default_fps` applies when no sidecar gives the rate.
pub fn load_sequence(path: &Path, default_fps: f64) -> Result<Sequence, EvalError> {
    load_sequence_with(path, default_fps, &BvhLimits::DEFAULT)
}

/// [`load_sequence`] with BVH files read within `limits`.
pub(crate) fn load_sequence_with(
    path: &Path,
    default_fps: f64,
    limits: &BvhLimits,
) -> Result<Sequence, EvalError> {
    load_clip_with(path, Some(default_fps), default_fps, limits).map(|c| c.sequence)
}

/// Loads one sequence with its parents. A BVH is resampled to `bvh_fps` in its rotations (`None`:
/// kept at the file's rate); `default_fps` is the rate of a `.npy` whose sidecar gives none.
pub fn load_clip(path: &Path, bvh_fps: Option<f64>, default_fps: f64) -> Result<Clip, EvalError> {
    load_clip_with(path, bvh_fps, default_fps, &BvhLimits::DEFAULT)
}

/// [`load_clip`] with BVH files read within `limits`.
pub fn load_clip_with(
    path: &Path,
    bvh_fps: Option<f64>,
    default_fps: f64,
    limits: &BvhLimits,
) -> Result<Clip, EvalError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("npy") => load_npy(path, default_fps),
        Some("bvh") => load_bvh(path, bvh_fps, limits),
        _ => Err(EvalError::UnsupportedFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// A BVH take: resampled to `fps` in its rotations (as `gesture-cli motion` does), then forward
/// kinematics (file units, taken as cm).
fn load_bvh(path: &Path, fps: Option<f64>, limits: &BvhLimits) -> Result<Clip, EvalError> {
    let bad = |reason: String| EvalError::Bvh {
        path: path.to_path_buf(),
        reason,
    };
    let take = crate::bvh::read_file_with(path, limits).map_err(|e| match e.names_file() {
        true => EvalError::BvhFile(e),
        false => bad(e.to_string()),
    })?;
    let resampled = match fps {
        Some(fps) => {
            Some(crate::resample::resample_take(&take, fps).map_err(|e| bad(e.to_string()))?)
        }
        None => None,
    };
    let motion = resampled.as_ref().unwrap_or(&take);
    let fps = motion.fps();
    let positions = crate::fk::forward_kinematics(motion).map_err(|e| bad(e.to_string()))?;
    // Real joints only, as `gesture-cli motion` writes them: end sites are not evaluated.
    let joint_names = positions.names().unwrap_or_default().to_vec();
    let keep: Vec<usize> = (0..joint_names.len())
        .filter(|&j| {
            take.skeleton
                .index_of(&joint_names[j])
                .is_some_and(|k| !take.skeleton.joints()[k].end_site)
        })
        .collect();
    let cols: Vec<usize> = keep
        .iter()
        .flat_map(|&j| [3 * j, 3 * j + 1, 3 * j + 2])
        .collect();
    // FK gives one position per skeleton node, in skeleton order; end sites are leaves, so every
    // kept joint's parent is kept too.
    let parents = keep
        .iter()
        .map(|&j| {
            let p = take.skeleton.joints().get(j)?.parent?;
            keep.iter().position(|&k| k == p)
        })
        .collect();
    let sequence = Sequence {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        positions: positions.rows().select(ndarray::Axis(1), &cols),
        joint_names: Some(keep.iter().map(|&j| joint_names[j].clone()).collect()),
        fps,
        source: path.to_path_buf(),
    };
    Ok(Clip {
        sequence,
        parents: Some(parents),
    })
}

fn load_npy(path: &Path, default_fps: f64) -> Result<Clip, EvalError> {
    let raw = read_float_array(path)?;
    let shape = raw.shape().to_vec();
    let bad_shape = |reason: &str| EvalError::BadShape {
        path: path.to_path_buf(),
        shape: shape.clone(),
        reason: reason.to_string(),
    };
    let positions: Array2<f64> = match shape.as_slice() {
        [_, c] if c.is_multiple_of(3) && *c > 0 => raw
            .into_dimensionality::<Ix2>()
            .map_err(|_| bad_shape("expected 2 dimensions"))?,
        [_, _] => return Err(bad_shape("columns must be joints x 3 (x, y, z per joint)")),
        [f, j, 3] if *j > 0 => {
            let flat: Vec<f64> = raw.iter().copied().collect();
            Array2::from_shape_vec((*f, j * 3), flat)
                .map_err(|_| bad_shape("cannot flatten [frames, joints, 3]"))?
        }
        _ => {
            return Err(bad_shape(
                "expected [frames, joints*3] or [frames, joints, 3]",
            ))
        }
    };
    if let Some((i, _)) = positions.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EvalError::NonFinite {
            path: path.to_path_buf(),
            frame: i / positions.ncols(),
            column: i % positions.ncols(),
        });
    }
    let mut seq = Sequence {
        name: base_name(path),
        positions,
        joint_names: None,
        fps: default_fps,
        source: path.to_path_buf(),
    };
    let sidecar_path = path.with_extension("json");
    let parents = if sidecar_path.is_file() {
        apply_sidecar(&mut seq, &sidecar_path)?
    } else {
        None
    };
    if !(seq.fps.is_finite() && seq.fps > 0.0) {
        return Err(EvalError::BadFps {
            path: path.to_path_buf(),
            fps: seq.fps,
        });
    }
    Ok(Clip {
        sequence: seq,
        parents,
    })
}

fn read_float_array(path: &Path) -> Result<ArrayD<f64>, EvalError> {
    use ndarray_npy::ReadNpyError;
    match ndarray_npy::read_npy::<_, ArrayD<f64>>(path) {
        Ok(a) => Ok(a),
        Err(ReadNpyError::Io(source)) => Err(EvalError::Io {
            path: path.to_path_buf(),
            source,
        }),
        Err(first) => match ndarray_npy::read_npy::<_, ArrayD<f32>>(path) {
            Ok(a) => Ok(a.mapv(f64::from)),
            Err(_) => Err(EvalError::Npy {
                path: path.to_path_buf(),
                reason: format!("not a float32/float64 .npy array ({first})"),
            }),
        },
    }
}

/// Applies the sidecar's names, rate and units; returns its parents, when it has them.
fn apply_sidecar(
    seq: &mut Sequence,
    sidecar_path: &Path,
) -> Result<Option<Vec<Option<usize>>>, EvalError> {
    let text = std::fs::read_to_string(sidecar_path).map_err(|source| EvalError::Io {
        path: sidecar_path.to_path_buf(),
        source,
    })?;
    let sidecar: Sidecar = serde_json::from_str(&text).map_err(|e| EvalError::Sidecar {
        path: sidecar_path.to_path_buf(),
        line: e.line(),
        reason: e.to_string(),
    })?;
    if sidecar.joints.len() != seq.joint_count() {
        return Err(EvalError::SidecarJoints {
            path: sidecar_path.to_path_buf(),
            named: sidecar.joints.len(),
            columns: seq.positions.ncols(),
        });
    }
    let scale = match sidecar.units.as_deref() {
        None | Some("cm") => 1.0,
        Some("m") => 100.0,
        Some("mm") => 0.1,
        Some(other) => {
            return Err(EvalError::Sidecar {
                path: sidecar_path.to_path_buf(),
                line: 0,
                reason: format!("unknown \"units\" {other:?}: expected \"cm\", \"m\" or \"mm\""),
            })
        }
    };
    if scale != 1.0 {
        seq.positions.mapv_inplace(|v| v * scale);
    }
    if let Some(fps) = sidecar.fps {
        seq.fps = fps;
    }
    let parents = match sidecar.parents {
        Some(p) => Some(p),
        None => sidecar
            .joints
            .iter()
            .map(|j| match j {
                SidecarJoint::Named { parent, .. } => Some(*parent),
                SidecarJoint::Name(_) => None,
            })
            .collect(),
    };
    let joints = sidecar.joints.len();
    let bad_parent = parents.as_ref().and_then(|p: &Vec<Option<usize>>| {
        if p.len() != joints {
            return Some(format!("{} \"parents\" for {joints} joints", p.len()));
        }
        p.iter()
            .enumerate()
            .find(|(_, q)| q.is_some_and(|q| q >= joints))
            .map(|(i, q)| format!("joint {i} has parent {q:?}, beyond the {joints} joints"))
    });
    if let Some(reason) = bad_parent {
        return Err(EvalError::Sidecar {
            path: sidecar_path.to_path_buf(),
            line: 0,
            reason,
        });
    }
    seq.joint_names = Some(
        sidecar
            .joints
            .into_iter()
            .map(|j| j.name().to_string())
            .collect(),
    );
    Ok(parents)
}

/// The pairing key of a file: its name without the extension.
pub(crate) fn base_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Expands directories into their `.npy` / `.bvh` files (sorted); files are kept as given.
pub(crate) fn collect_inputs(paths: &[PathBuf]) -> Result<Vec<PathBuf>, EvalError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let entries = std::fs::read_dir(p).map_err(|source| EvalError::Io {
                path: p.clone(),
                source,
            })?;
            let mut found = Vec::new();
            for entry in entries {
                let entry = entry.map_err(|source| EvalError::Io {
                    path: p.clone(),
                    source,
                })?;
                let path = entry.path();
                let ext = path
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase);
                if path.is_file() && matches!(ext.as_deref(), Some("npy") | Some("bvh")) {
                    found.push(path);
                }
            }
            if found.is_empty() {
                return Err(EvalError::NoInputs { path: p.clone() });
            }
            found.sort();
            out.extend(found);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            return Err(EvalError::MissingPath { path: p.clone() });
        }
    }
    Ok(out)
}

/// Loads every sequence of a set (directories expanded); two files with one base name are an error.
pub fn load_set(paths: &[PathBuf], default_fps: f64) -> Result<Vec<Sequence>, EvalError> {
    load_set_with(paths, default_fps, &BvhLimits::DEFAULT)
}

/// [`load_set`] with BVH files read within `limits`.
pub fn load_set_with(
    paths: &[PathBuf],
    default_fps: f64,
    limits: &BvhLimits,
) -> Result<Vec<Sequence>, EvalError> {
    let files = collect_inputs(paths)?;
    let mut seqs: Vec<Sequence> = Vec::with_capacity(files.len());
    for f in &files {
        let seq = load_sequence_with(f, default_fps, limits)?;
        if let Some(prev) = seqs.iter().find(|s| s.name == seq.name) {
            return Err(EvalError::DuplicateName {
                name: seq.name,
                first: prev.source.clone(),
                second: f.clone(),
            });
        }
        seqs.push(seq);
    }
    Ok(seqs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_keep_the_parents_of_bvh_and_sidecar() {
        let dir = tempfile::tempdir().unwrap();
        let bvh = dir.path().join("t.bvh");
        std::fs::write(
            &bvh,
            "HIERARCHY\nROOT Hips\n{\n OFFSET 0 90 0\n CHANNELS 3 Xposition Yposition Zposition\n \
             JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  \
             End Site\n  {\n   OFFSET 0 5 0\n  }\n }\n JOINT LeftLeg\n {\n  OFFSET 5 -3 0\n  \
             CHANNELS 3 Zrotation Xrotation Yrotation\n }\n}\nMOTION\nFrames: 2\n\
             Frame Time: 0.05\n0 0 0 0 0 0 0 0 0\n1 0 0 0 0 0 0 0 0\n",
        )
        .unwrap();
        let clip = load_clip(&bvh, None, 20.0).unwrap();
        assert_eq!(clip.parents, Some(vec![None, Some(0), Some(0)]));
        assert_eq!(clip.sequence.joint_count(), 3, "end sites left out");

        let npy = dir.path().join("m.npy");
        let data = Array2::<f32>::zeros((4, 6));
        ndarray_npy::write_npy(&npy, &data).unwrap();
        let sidecar = npy.with_extension("json");
        std::fs::write(
            &sidecar,
            r#"{"joints": ["a", "b"], "parents": [null, 0], "fps": 30}"#,
        )
        .unwrap();
        let clip = load_clip(&npy, None, 20.0).unwrap();
        assert_eq!(clip.parents, Some(vec![None, Some(0)]));
        assert_eq!(clip.sequence.fps, 30.0);
        let named = r#"{"joints": [{"name": "a", "parent": null}, {"name": "b", "parent": 0}]}"#;
        std::fs::write(&sidecar, named).unwrap();
        assert_eq!(
            load_clip(&npy, None, 20.0).unwrap().parents,
            Some(vec![None, Some(0)])
        );
        std::fs::write(&sidecar, r#"{"joints": ["a", "b"], "parents": [null, 7]}"#).unwrap();
        assert!(matches!(
            load_clip(&npy, None, 20.0),
            Err(EvalError::Sidecar { .. })
        ));
        std::fs::write(&sidecar, r#"{"joints": ["a", "b"]}"#).unwrap();
        assert_eq!(load_clip(&npy, None, 20.0).unwrap().parents, None);
    }
}
