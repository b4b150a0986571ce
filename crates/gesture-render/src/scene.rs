//! The motions one preview shows: joint positions in cm with their parents, every motion on one
//! time axis at the output frame rate (resampled where its own rate differs), cut to the shortest.
//!
//! [`Motion`] is this crate's own until `gesture_core` has one to take its place: every other
//! module reads motions through this one.

use crate::error::{RenderError, Warning};
use gesture_core::bundle::Manifest;
use gesture_core::bvh::BvhLimits;
use gesture_core::eval::load_clip_with;
use gesture_core::resample::resample_rows;
use ndarray::{s, Array2};
use std::path::{Path, PathBuf};

/// Rate of a `.npy` motion whose sidecar gives none (`generate`'s rate).
const DEFAULT_NPY_FPS: f64 = 20.0;

/// One motion of a scene.
#[derive(Debug, Clone)]
pub struct Motion {
    /// Shown above its panel (default: the file name).
    pub label: String,
    /// Joint names (for colouring left and right), one per 3 columns.
    pub names: Vec<String>,
    /// Parent of each joint; joints without one are drawn as dots only.
    pub parents: Vec<Option<usize>>,
    /// `[frames, joints*3]` in cm, x y z per joint, y up.
    pub positions: Array2<f32>,
}

impl Motion {
    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.names.len()
    }

    /// Position of joint `j` at frame `k`.
    pub fn at(&self, k: usize, j: usize) -> [f32; 3] {
        let r = self.positions.row(k);
        [r[3 * j], r[3 * j + 1], r[3 * j + 2]]
    }
}

/// Motions on a shared time axis.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The motions, in the order given (drawn left to right).
    pub motions: Vec<Motion>,
    /// Frames per second of every motion here.
    pub fps: f64,
    /// Seconds into the source files of frame 0 (for the audio).
    pub start: f64,
}

/// Which stretch of time to show and at what rate.
#[derive(Debug, Clone, Copy, Default)]
pub struct Timing {
    /// Output frame rate, in (0, 240] (default `None`: the first motion's).
    pub fps: Option<f64>,
    /// Seconds to skip at the start, ≥ 0 (default 0).
    pub start: f64,
    /// Seconds to show at most, > 0 (default `None`: all, up to the shortest motion).
    pub duration: Option<f64>,
}

impl Timing {
    /// Checks the values against the ranges their fields give.
    pub fn check(&self) -> Result<(), RenderError> {
        if let Some(fps) = self.fps {
            if !(fps.is_finite() && fps > 0.0 && fps <= 240.0) {
                return Err(RenderError::BadFps { fps });
            }
        }
        if !(self.start.is_finite() && self.start >= 0.0) {
            return Err(RenderError::BadStart { start: self.start });
        }
        if let Some(duration) = self.duration {
            if !(duration.is_finite() && duration > 0.0) {
                return Err(RenderError::BadDuration { duration });
            }
        }
        Ok(())
    }
}

impl Scene {
    /// Loads `.bvh` / `.npy` (+ sidecar) files; `labels` name them in order (file stems for the
    /// rest). BVH takes are resampled in their rotations, `.npy` positions linearly. `warn`
    /// hears of motions drawn without bones ([`Warning::NoParents`]).
    pub fn load(
        paths: &[PathBuf],
        labels: &[String],
        timing: Timing,
        limits: &BvhLimits,
        mut warn: impl FnMut(Warning),
    ) -> Result<Scene, RenderError> {
        timing.check()?;
        if labels.len() > paths.len() {
            return Err(RenderError::TooManyLabels {
                labels: labels.len(),
                motions: paths.len(),
            });
        }
        let mut fps = timing.fps;
        let mut motions = Vec::with_capacity(paths.len());
        for (i, path) in paths.iter().enumerate() {
            let label = labels.get(i).cloned().unwrap_or_else(|| stem(path));
            let (motion, rate) = load_motion(path, label, fps, limits, &mut warn)?;
            fps.get_or_insert(rate);
            motions.push(motion);
        }
        let fps = fps.unwrap_or(DEFAULT_NPY_FPS);
        Scene::new(motions, fps, timing)
    }

    /// A scene of motions already at `fps`, cut to `timing` (its `fps` is checked, not used).
    pub fn new(motions: Vec<Motion>, fps: f64, timing: Timing) -> Result<Scene, RenderError> {
        timing.check()?;
        if motions.is_empty() {
            return Err(RenderError::NoMotion);
        }
        let frames = motions
            .iter()
            .map(|m| m.positions.nrows())
            .min()
            .unwrap_or(0);
        let first = (timing.start * fps).round().max(0.0) as usize;
        let wanted = match timing.duration {
            Some(d) => ((d * fps).round() as usize).max(1),
            None => usize::MAX,
        };
        let end = frames.min(first.saturating_add(wanted));
        if first >= end {
            return Err(RenderError::NothingToShow {
                start: timing.start,
                length: frames as f64 / fps,
            });
        }
        let motions = motions
            .into_iter()
            .map(|mut m| {
                m.positions = m.positions.slice(s![first..end, ..]).to_owned();
                m
            })
            .collect();
        Ok(Scene {
            motions,
            fps,
            start: first as f64 / fps,
        })
    }

    /// The scene of one generated motion: `positions` (`[frames, joints*3]` in cm, as bundles
    /// hold them) on the skeleton and at the rate of the model `manifest` describes, `label`
    /// above it.
    pub fn generated(
        manifest: &Manifest,
        positions: &Array2<f32>,
        label: String,
    ) -> Result<Scene, RenderError> {
        let joints = &manifest.motion.joints;
        if positions.ncols() != 3 * joints.len() {
            return Err(RenderError::PositionColumns {
                columns: positions.ncols(),
                joints: joints.len(),
            });
        }
        let motion = Motion {
            label,
            names: joints.iter().map(|j| j.name.clone()).collect(),
            parents: joints.iter().map(|j| j.parent).collect(),
            positions: positions.clone(),
        };
        Scene::new(vec![motion], manifest.fps, Timing::default())
    }

    /// Number of frames (the same for every motion).
    pub fn frames(&self) -> usize {
        self.motions.first().map_or(0, |m| m.positions.nrows())
    }

    /// Seconds shown.
    pub fn duration(&self) -> f64 {
        self.frames() as f64 / self.fps
    }
}

/// Loads one file at `fps` (its own rate when `None`); returns it with its rate.
fn load_motion(
    path: &Path,
    label: String,
    fps: Option<f64>,
    limits: &BvhLimits,
    warn: &mut impl FnMut(Warning),
) -> Result<(Motion, f64), RenderError> {
    if !path.is_file() {
        return Err(RenderError::MissingMotion {
            path: path.to_path_buf(),
        });
    }
    // Loading errors name the file.
    let clip = load_clip_with(path, fps, DEFAULT_NPY_FPS, limits).map_err(RenderError::Motion)?;
    let seq = clip.sequence;
    let joints = seq.joint_count();
    let names = seq
        .joint_names
        .unwrap_or_else(|| (0..joints).map(|j| format!("joint{j}")).collect());
    let parents = match clip.parents {
        Some(p) => p,
        None => {
            warn(Warning::NoParents {
                path: path.to_path_buf(),
                sidecar: path.with_extension("json"),
            });
            vec![None; joints]
        }
    };
    let mut data = seq.positions;
    let mut rate = seq.fps;
    if let Some(out) = fps.filter(|&f| (f - rate).abs() > 1e-9) {
        data = resample_rows(data.view(), rate, out).map_err(|source| RenderError::Resample {
            path: path.to_path_buf(),
            fps: out,
            source,
        })?;
        rate = out;
    }
    if data.nrows() == 0 {
        return Err(RenderError::EmptyMotion {
            path: path.to_path_buf(),
        });
    }
    Ok((
        Motion {
            label,
            names,
            parents,
            positions: data.mapv(|v| v as f32),
        },
        rate,
    ))
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion(frames: usize) -> Motion {
        Motion {
            label: "m".into(),
            names: vec!["a".into()],
            parents: vec![None],
            positions: Array2::from_shape_fn((frames, 3), |(t, _)| t as f32),
        }
    }

    #[test]
    fn scene_is_cut_to_the_shortest_motion_and_the_window() {
        let timing = Timing {
            fps: None,
            start: 0.5,
            duration: Some(1.0),
        };
        let scene = Scene::new(vec![motion(100), motion(30)], 20.0, timing).unwrap();
        assert_eq!(scene.frames(), 20);
        assert_eq!(scene.motions[1].at(0, 0)[0], 10.0);
        assert!((scene.start - 0.5).abs() < 1e-12);
        let past = Timing {
            start: 5.0,
            ..Timing::default()
        };
        assert!(Scene::new(vec![motion(30)], 20.0, past).is_err());
    }

    #[test]
    fn timing_out_of_range_is_a_usage_error() {
        assert!(Timing::default().check().is_ok());
        let bad = [
            Timing {
                fps: Some(241.0),
                ..Timing::default()
            },
            Timing {
                start: -1.0,
                ..Timing::default()
            },
            Timing {
                duration: Some(f64::NAN),
                ..Timing::default()
            },
        ];
        for timing in bad {
            let e = timing.check().unwrap_err();
            assert!(e.is_usage(), "{e}");
            assert!(Scene::new(vec![motion(30)], 20.0, timing).is_err());
        }
    }
}
