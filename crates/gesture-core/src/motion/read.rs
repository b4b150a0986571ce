//! Reading motion files: `.npy` positions (float32 or float64, `[frames, joints·3]` or
//! `[frames, joints, 3]`) with an optional JSON [`sidecar`](super::sidecar) beside them, and BVH
//! captures through forward kinematics (resampled in their rotations when asked).

use super::sidecar::Sidecar;
use super::{Motion, Provenance};
use crate::bvh::{BvhError, BvhLimits};
use ndarray::{Array2, ArrayD, Ix2};
use std::path::{Path, PathBuf};

/// How [`load`] reads a file.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadOptions {
    /// Rate to resample a BVH capture to, in its rotations (default `Some(20.0)`; `None` keeps
    /// the file's rate).
    pub bvh_fps: Option<f64>,
    /// Rate of a `.npy` whose sidecar gives none (default 20, `generate`'s rate).
    pub default_fps: f64,
    /// Limits on BVH files (default [`BvhLimits::DEFAULT`]).
    pub limits: BvhLimits,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            bvh_fps: Some(20.0),
            default_fps: 20.0,
            limits: BvhLimits::DEFAULT,
        }
    }
}

/// What can go wrong reading a motion file. Every message names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A `.npy` file that is not a float32/float64 array.
    #[error("{}: {reason}", path.display())]
    Npy {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An array of the wrong shape.
    #[error("{}: array of shape {shape:?}: {reason}", path.display())]
    BadShape {
        /// The file.
        path: PathBuf,
        /// Its shape.
        shape: Vec<usize>,
        /// What was expected.
        reason: String,
    },
    /// A NaN or infinite position.
    #[error("{}: non-finite value at frame {frame}, column {column}", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Frame (row).
        frame: usize,
        /// Column.
        column: usize,
    },
    /// A malformed JSON sidecar.
    #[error("{} line {line}: {reason}", path.display())]
    Sidecar {
        /// The sidecar file.
        path: PathBuf,
        /// Line of the problem (1-based; 0 when not tied to a line).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The sidecar names a different number of joints than the array holds.
    #[error("{}: names {named} joints but the array has {columns} columns ({} joints)", path.display(), columns / 3)]
    SidecarJoints {
        /// The sidecar file.
        path: PathBuf,
        /// Joints named.
        named: usize,
        /// Columns in the array.
        columns: usize,
    },
    /// A frame rate that is not a positive number.
    #[error("{}: invalid frame rate {fps}", path.display())]
    BadFps {
        /// The file.
        path: PathBuf,
        /// The rate.
        fps: f64,
    },
    /// A BVH file could not be read (the reader's message names the file and line).
    #[error(transparent)]
    BvhFile(BvhError),
    /// A BVH input could not be turned into positions.
    #[error("{}: {reason}", path.display())]
    Bvh {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A file that is neither `.npy` nor `.bvh`.
    #[error("{}: unsupported input (expected .npy positions or .bvh)", path.display())]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },
}

/// Reads the motion in `path`: `.npy` (with `X.json` beside it when there is one) or `.bvh`
/// (real joints only, end sites left out, with the skeleton's parents and offsets). The motion
/// is named for the file's stem.
pub fn load(path: &Path, options: &LoadOptions) -> Result<Motion, LoadError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let motion = match ext.as_deref() {
        Some("npy") => load_npy(path, options.default_fps),
        Some("bvh") => load_bvh(path, options.bvh_fps, &options.limits),
        _ => Err(LoadError::UnsupportedFormat {
            path: path.to_path_buf(),
        }),
    }?;
    Ok(motion.with_name(stem(path)))
}

/// A file's name without its extension.
pub(crate) fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// A BVH take: resampled to `fps` in its rotations (as `gesture-cli motion` does), then forward
/// kinematics (file units, taken as cm); end sites are left out.
fn load_bvh(path: &Path, fps: Option<f64>, limits: &BvhLimits) -> Result<Motion, LoadError> {
    let bad = |reason: String| LoadError::Bvh {
        path: path.to_path_buf(),
        reason,
    };
    let take = crate::bvh::read_file_with(path, limits).map_err(|e| match e.names_file() {
        true => LoadError::BvhFile(e),
        false => bad(e.to_string()),
    })?;
    let resampled = match fps {
        Some(fps) => {
            Some(crate::resample::resample_take(&take, fps).map_err(|e| bad(e.to_string()))?)
        }
        None => None,
    };
    let all = crate::fk::forward_kinematics(resampled.as_ref().unwrap_or(&take))
        .map_err(|e| bad(e.to_string()))?;
    let real: Vec<String> = take
        .skeleton
        .joints()
        .iter()
        .filter(|j| !j.end_site)
        .map(|j| j.name.clone())
        .collect();
    let motion = all.select(&real).map_err(|e| bad(e.to_string()))?;
    Ok(motion.with_provenance(Provenance::File {
        path: path.display().to_string(),
        source_fps: fps.map(|_| take.fps()),
    }))
}

fn load_npy(path: &Path, default_fps: f64) -> Result<Motion, LoadError> {
    let raw = read_float_array(path)?;
    let shape = raw.shape().to_vec();
    let bad_shape = |reason: &str| LoadError::BadShape {
        path: path.to_path_buf(),
        shape: shape.clone(),
        reason: reason.to_string(),
    };
    let mut positions: Array2<f64> = match shape.as_slice() {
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
        return Err(LoadError::NonFinite {
            path: path.to_path_buf(),
            frame: i / positions.ncols(),
            column: i % positions.ncols(),
        });
    }
    let sidecar_path = super::npy::sidecar_path(path);
    let sidecar = match sidecar_path.is_file() {
        true => Some(read_sidecar(&sidecar_path, positions.ncols())?),
        false => None,
    };
    let fps = sidecar.as_ref().and_then(|s| s.fps).unwrap_or(default_fps);
    if !(fps.is_finite() && fps > 0.0) {
        return Err(LoadError::BadFps {
            path: path.to_path_buf(),
            fps,
        });
    }
    // Positions are held in cm: a sidecar's m or mm are converted (its units were checked).
    if let Some(scale) = sidecar.as_ref().and_then(|s| s.scale_to_cm().ok()) {
        if scale != 1.0 {
            positions.mapv_inplace(|v| v * scale);
        }
    }
    let provenance = Provenance::File {
        path: path.display().to_string(),
        source_fps: None,
    };
    let inconsistent = |e: super::MotionError| LoadError::Sidecar {
        path: sidecar_path.clone(),
        line: 0,
        reason: e.to_string(),
    };
    let mut motion = Motion::new(positions, fps)
        .map_err(|_| LoadError::BadFps {
            path: path.to_path_buf(),
            fps,
        })?
        .with_provenance(provenance);
    if let Some(s) = sidecar {
        motion = motion.with_names(s.names()).map_err(inconsistent)?;
        if let Some(p) = s.parents() {
            motion = motion.with_parents(p).map_err(inconsistent)?;
        }
        if let Some(o) = s.offsets {
            motion = motion.with_offsets(o).map_err(inconsistent)?;
        }
        if let Some(e) = s.end_sites {
            motion = motion.with_end_sites(e).map_err(inconsistent)?;
        }
    }
    Ok(motion)
}

fn read_float_array(path: &Path) -> Result<ArrayD<f64>, LoadError> {
    use ndarray_npy::ReadNpyError;
    match ndarray_npy::read_npy::<_, ArrayD<f64>>(path) {
        Ok(a) => Ok(a),
        Err(ReadNpyError::Io(source)) => Err(LoadError::Io {
            path: path.to_path_buf(),
            source,
        }),
        Err(first) => match ndarray_npy::read_npy::<_, ArrayD<f32>>(path) {
            Ok(a) => Ok(a.mapv(f64::from)),
            Err(_) => Err(LoadError::Npy {
                path: path.to_path_buf(),
                reason: format!("not a float32/float64 .npy array ({first})"),
            }),
        },
    }
}

/// The sidecar at `path` of a table with `columns` columns, checked.
fn read_sidecar(path: &Path, columns: usize) -> Result<Sidecar, LoadError> {
    let text = std::fs::read_to_string(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let sidecar: Sidecar = serde_json::from_str(&text).map_err(|e| LoadError::Sidecar {
        path: path.to_path_buf(),
        line: e.line(),
        reason: e.to_string(),
    })?;
    if 3 * sidecar.joints.len() != columns {
        return Err(LoadError::SidecarJoints {
            path: path.to_path_buf(),
            named: sidecar.joints.len(),
            columns,
        });
    }
    let bad = |reason: String| LoadError::Sidecar {
        path: path.to_path_buf(),
        line: 0,
        reason,
    };
    if let Err(super::sidecar::SidecarError::Units(u)) = sidecar.scale_to_cm() {
        return Err(bad(format!(
            "unknown \"units\" {u:?}: expected \"cm\", \"m\" or \"mm\""
        )));
    }
    let joints = sidecar.joints.len();
    if let Some(p) = sidecar.parents() {
        if p.len() != joints {
            return Err(bad(format!("{} \"parents\" for {joints} joints", p.len())));
        }
        if let Some((i, q)) = p
            .iter()
            .enumerate()
            .find(|(_, q)| q.is_some_and(|q| q >= joints))
        {
            return Err(bad(format!(
                "joint {i} has parent {q:?}, beyond the {joints} joints"
            )));
        }
    }
    sidecar.check().map_err(|e| bad(e.to_string()))?;
    Ok(sidecar)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{Format, Joint};

    fn sample() -> Motion {
        // A rigid chain moving sideways: each joint 10 cm above (and 0.5 cm before) its parent.
        let data = Array2::from_shape_fn((5, 9), |(t, c)| match c % 3 {
            0 => t as f64 * 0.25,
            1 => 90.0 + 10.0 * (c / 3) as f64,
            _ => 0.5 * (c / 3) as f64,
        });
        let joints = [("Hips", None), ("Spine", Some(0)), ("Head", Some(1))].map(|(n, p)| Joint {
            name: n.into(),
            parent: p,
            offset: [0.0, 10.0, 0.5],
        });
        Motion::on_joints(data, 20.0, &joints).expect("motion")
    }

    #[test]
    fn npy_and_sidecar_round_trip() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("m.npy");
        let m = sample();
        m.save(&path, None, false).expect("saved");
        let back = Motion::load(&path, &LoadOptions::default()).expect("loads");
        assert_eq!(back.rows(), m.rows());
        assert_eq!(back.names(), m.names());
        assert_eq!(back.parents(), m.parents());
        assert_eq!(back.offsets(), m.offsets());
        assert_eq!(back.fps(), 20.0);
        // BVH round trip: the joints come back (end sites left out) at the motion's rate.
        let bvh = dir.path().join("m.bvh");
        m.save(&bvh, Some(Format::Bvh), false).expect("bvh");
        let take = Motion::load(&bvh, &LoadOptions::default()).expect("reads");
        assert_eq!(take.names(), m.names());
        assert_eq!(take.frames(), 5);
        let worst = (&take.rows() - &m.rows())
            .iter()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(worst < 1e-3, "{worst}");
    }

    #[test]
    fn bad_files_name_themselves() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("m.npy");
        sample().save(&path, None, false).expect("saved");
        std::fs::write(dir.path().join("m.json"), r#"{"joints": ["a", "b"]}"#).expect("json");
        let e = Motion::load(&path, &LoadOptions::default()).expect_err("2 names, 3 joints");
        assert!(e.to_string().contains("m.json: names 2 joints"), "{e}");
        let other = dir.path().join("m.txt");
        let e = Motion::load(&other, &LoadOptions::default()).expect_err("not a motion");
        assert!(matches!(e, LoadError::UnsupportedFormat { .. }), "{e}");
    }

    #[test]
    fn the_parents_of_bvh_and_sidecar_are_kept() {
        let dir = tempfile::tempdir().expect("dir");
        let bvh = dir.path().join("t.bvh");
        std::fs::write(
            &bvh,
            "HIERARCHY\nROOT Hips\n{\n OFFSET 0 90 0\n CHANNELS 3 Xposition Yposition Zposition\n \
             JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  \
             End Site\n  {\n   OFFSET 0 5 0\n  }\n }\n JOINT LeftLeg\n {\n  OFFSET 5 -3 0\n  \
             CHANNELS 3 Zrotation Xrotation Yrotation\n }\n}\nMOTION\nFrames: 2\n\
             Frame Time: 0.05\n0 0 0 0 0 0 0 0 0\n1 0 0 0 0 0 0 0 0\n",
        )
        .expect("bvh");
        let keep_rate = LoadOptions {
            bvh_fps: None,
            ..LoadOptions::default()
        };
        let take = load(&bvh, &keep_rate).expect("reads");
        assert_eq!(take.parents(), Some(&[None, Some(0), Some(0)][..]));
        assert_eq!(take.joint_count(), 3, "end sites left out");
        assert_eq!(take.name(), Some("t"));

        let npy = dir.path().join("m.npy");
        ndarray_npy::write_npy(&npy, &Array2::<f32>::zeros((4, 6))).expect("npy");
        let sidecar = npy.with_extension("json");
        let write = |text: &str| std::fs::write(&sidecar, text).expect("sidecar");
        write(r#"{"joints": ["a", "b"], "parents": [null, 0], "fps": 30}"#);
        let m = load(&npy, &keep_rate).expect("reads");
        assert_eq!(m.parents(), Some(&[None, Some(0)][..]));
        assert_eq!(m.fps(), 30.0);
        write(r#"{"joints": [{"name": "a", "parent": null}, {"name": "b", "parent": 0}]}"#);
        let m = load(&npy, &keep_rate).expect("reads");
        assert_eq!(m.parents(), Some(&[None, Some(0)][..]));
        write(r#"{"joints": ["a", "b"], "parents": [null, 7]}"#);
        let e = load(&npy, &keep_rate).expect_err("parent beyond the joints");
        assert!(matches!(e, LoadError::Sidecar { .. }), "{e}");
        write(r#"{"joints": ["a", "b"], "units": "m"}"#);
        let m = load(&npy, &keep_rate).expect("reads");
        assert_eq!((m.parents(), m.fps()), (None, 20.0));
        write(r#"{"joints": ["a", "b"], "units": "km"}"#);
        let e = load(&npy, &keep_rate).expect_err("unknown units");
        assert!(e.to_string().contains("unknown \"units\" \"km\""), "{e}");
    }
}
