//! The motions one preview shows: [`Motion`]s of `gesture_core` on one time axis at the output
//! frame rate (resampled where their own rate differs), cut to the shortest. Each is labelled
//! with its [name](Motion::name); a motion drawn here always has joint names and parents
//! ([`Scene::new`] fills in what is unknown).

use crate::error::{RenderError, Warning};
use gesture_core::bvh::BvhLimits;
use gesture_core::motion::read::LoadOptions;
use gesture_core::Motion;
use std::path::{Path, PathBuf};

/// Rate of a `.npy` motion whose sidecar gives none (`generate`'s rate).
const DEFAULT_NPY_FPS: f64 = 20.0;

/// The label drawn above a motion's panel.
pub(crate) fn label(m: &Motion) -> &str {
    m.name().unwrap_or_default()
}

/// Joint names (a scene's motions always have them).
pub(crate) fn names(m: &Motion) -> &[String] {
    m.names().unwrap_or_default()
}

/// The parent of joint `j`, when it has one.
pub(crate) fn parent(m: &Motion, j: usize) -> Option<usize> {
    m.parents().and_then(|p| p.get(j).copied().flatten())
}

/// Position of joint `j` at frame `k`, as drawing works on it.
pub(crate) fn point(m: &Motion, k: usize, j: usize) -> [f32; 3] {
    m.at(k, j).map(|v| v as f32)
}

/// Motions on a shared time axis.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The motions, in the order given (drawn left to right), in cm with y up.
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
    /// Loads `.bvh` / `.npy` (+ sidecar) files with [`Motion::load`]; `labels` name them in
    /// order (file stems for the rest). BVH takes are resampled in their rotations, `.npy`
    /// positions linearly. `warn` hears of motions drawn without bones
    /// ([`Warning::NoParents`]).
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
            let mut motion = load_motion(path, fps, limits, &mut warn)?;
            if let Some(label) = labels.get(i) {
                motion = motion.with_name(label.clone());
            }
            fps.get_or_insert(motion.fps());
            motions.push(motion);
        }
        let fps = fps.unwrap_or(DEFAULT_NPY_FPS);
        Scene::new(motions, fps, timing)
    }

    /// A scene of motions already at `fps`, cut to `timing` (its `fps` is checked, not used).
    /// Joints without names are called `joint0`, `joint1`, …; without parents they are drawn
    /// as dots only; a motion without a name gets an empty label.
    pub fn new(motions: Vec<Motion>, fps: f64, timing: Timing) -> Result<Scene, RenderError> {
        timing.check()?;
        if motions.is_empty() {
            return Err(RenderError::NoMotion);
        }
        let frames = motions.iter().map(Motion::frames).min().unwrap_or(0);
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
            .iter()
            .map(|m| drawable(m, first..end))
            .collect::<Result<_, _>>()?;
        Ok(Scene {
            motions,
            fps,
            start: first as f64 / fps,
        })
    }

    /// The scene of one motion at its own rate, e.g. a generated one, whole.
    pub fn of(motion: Motion) -> Result<Scene, RenderError> {
        let fps = motion.fps();
        Scene::new(vec![motion], fps, Timing::default())
    }

    /// Number of frames (the same for every motion).
    pub fn frames(&self) -> usize {
        self.motions.first().map_or(0, Motion::frames)
    }

    /// Seconds shown.
    pub fn duration(&self) -> f64 {
        self.frames() as f64 / self.fps
    }
}

/// Frames `range` of `m`, with every joint named and given a parent entry.
fn drawable(m: &Motion, range: std::ops::Range<usize>) -> Result<Motion, RenderError> {
    let inconsistent = |source| RenderError::Inconsistent {
        motion: m.describe(),
        source,
    };
    let mut out = m.frames_in(range).map_err(inconsistent)?;
    let joints = out.joint_count();
    if out.names().is_none() {
        let names = (0..joints).map(|j| format!("joint{j}")).collect();
        out = out.with_names(names).map_err(inconsistent)?;
    }
    if out.parents().is_none() {
        out = out.with_parents(vec![None; joints]).map_err(inconsistent)?;
    }
    if out.name().is_none() {
        out = out.with_name("");
    }
    Ok(out)
}

/// Loads one file at `fps` (its own rate when `None`).
fn load_motion(
    path: &Path,
    fps: Option<f64>,
    limits: &BvhLimits,
    warn: &mut impl FnMut(Warning),
) -> Result<Motion, RenderError> {
    if !path.is_file() {
        return Err(RenderError::MissingMotion {
            path: path.to_path_buf(),
        });
    }
    let options = LoadOptions {
        bvh_fps: fps,
        default_fps: DEFAULT_NPY_FPS,
        limits: *limits,
    };
    // Loading errors name the file.
    let mut motion = Motion::load(path, &options).map_err(RenderError::Motion)?;
    if motion.parents().is_none() {
        warn(Warning::NoParents {
            path: path.to_path_buf(),
            sidecar: path.with_extension("json"),
        });
    }
    if let Some(out) = fps.filter(|&f| (f - motion.fps()).abs() > 1e-9) {
        motion = motion
            .resampled(out)
            .map_err(|source| RenderError::Resample {
                path: path.to_path_buf(),
                fps: out,
                source,
            })?;
    }
    if motion.frames() == 0 {
        return Err(RenderError::EmptyMotion {
            path: path.to_path_buf(),
        });
    }
    Ok(motion)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion(frames: usize) -> Motion {
        let rows = ndarray::Array2::from_shape_fn((frames, 3), |(t, _)| t as f64);
        Motion::new(rows, 20.0).expect("motion").with_name("m")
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
        assert_eq!(point(&scene.motions[1], 0, 0)[0], 10.0);
        assert_eq!(
            names(&scene.motions[1]),
            ["joint0"],
            "unnamed joints are numbered"
        );
        assert_eq!(parent(&scene.motions[1], 0), None);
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
