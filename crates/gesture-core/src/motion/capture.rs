//! A BVH capture to joint positions at a uniform frame rate: what `gesture-cli motion` writes
//! (a float32 table, optionally with velocities, and its sidecar), and optionally the
//! processed positions back as BVH on the capture's skeleton.
//!
//! Positions are computed in `f64` throughout (forward kinematics, hip-centring, smoothing,
//! velocities) and rounded to `f32` only in the table.

use super::repr::{self, ColumnLayout};
use super::sidecar::Sidecar;
use super::{Motion, MotionError, Provenance};
use crate::bvh::{self, Bvh, BvhError, BvhLimits};
use crate::postprocess::{PostProcess, PostProcessError, Smoothing};
use crate::skeleton::Skeleton;
use ndarray::{Array2, ShapeBuilder};
use std::path::{Path, PathBuf};

/// How frames between capture frames are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Resampling {
    /// Slerp of each joint's rotation, translations linearly, then FK: bones keep their
    /// lengths (the default).
    #[default]
    Rotations,
    /// Linear interpolation of the joint positions after FK, which shortens bones that turn
    /// fast.
    Positions,
    /// No resampling: the file's own frame rate.
    None,
}

impl Resampling {
    /// The name recorded in sidecars.
    pub fn name(self) -> &'static str {
        match self {
            Resampling::Rotations => "rotations",
            Resampling::Positions => "positions",
            Resampling::None => "none",
        }
    }
}

/// What [`load`] does with a capture. Defaults give every joint (end sites excluded) at 20 fps,
/// resampled in its rotations, not hip-centred, not smoothed, in cm.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureOptions {
    /// Output frame rate (default 20); ignored with [`Resampling::None`].
    pub fps: f64,
    /// How frames are resampled (default [`Resampling::Rotations`]).
    pub resampling: Resampling,
    /// Joint names to keep, in the column order wanted (default `None`: every joint, end sites
    /// only with `end_sites`).
    pub joints: Option<Vec<String>>,
    /// Include BVH End Sites (named `<Parent>_End`) in the default joint set (default false).
    pub end_sites: bool,
    /// Append per-frame velocities `p_t − p_{t−1}` (`v_0 = 0`) to the table (default false).
    pub velocities: bool,
    /// Subtract the hip joint's position from every joint, per frame (default false).
    pub hip_center: bool,
    /// The joint hip-centring subtracts (default `None`: the BVH ROOT).
    pub hip_joint: Option<String>,
    /// Smoothing after resampling (default none).
    pub smooth: Smoothing,
    /// Units recorded; values are copied from the file unscaled (default `cm`).
    pub units: String,
    /// Limits on the BVH file (default [`BvhLimits::DEFAULT`]).
    pub limits: BvhLimits,
}

impl Default for CaptureOptions {
    fn default() -> Self {
        Self {
            fps: 20.0,
            resampling: Resampling::Rotations,
            joints: None,
            end_sites: false,
            velocities: false,
            hip_center: false,
            hip_joint: None,
            smooth: Smoothing::None,
            units: "cm".into(),
            limits: BvhLimits::DEFAULT,
        }
    }
}

/// What can go wrong turning a capture into positions.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaptureError {
    /// The BVH file could not be read.
    #[error("{}", read_message(path, error))]
    Read {
        /// The file.
        path: PathBuf,
        /// What the reader said (its message is part of this one's).
        error: BvhError,
    },
    /// The output frame rate is not a positive number.
    #[error("the frame rate must be positive, got {0}")]
    BadRate(f64),
    /// A joint asked for is not in the file.
    #[error("joints: {0}")]
    Joints(String),
    /// The hip joint asked for is not in the file.
    #[error("hip joint: no joint '{0}' in the file")]
    HipJoint(String),
    /// A step failed on this file.
    #[error("{step} {}", path.display())]
    Step {
        /// The step (`resampling`, `forward kinematics of`, `smoothing`, …).
        step: &'static str,
        /// The file.
        path: PathBuf,
        /// What failed.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// The reader's message, naming the file once (most reading errors name it already).
fn read_message(path: &Path, e: &BvhError) -> String {
    if e.names_file() {
        e.to_string()
    } else {
        format!("reading {}: {e}", path.display())
    }
}

impl CaptureError {
    /// Whether the error is about the options (joints, hip joint, rate) rather than the file.
    pub fn is_usage(&self) -> bool {
        matches!(self, Self::BadRate(_) | Self::Joints(_) | Self::HipJoint(_))
    }
}

/// A capture as positions: the processed motion of the kept joints, the table to store and its
/// sidecar.
#[derive(Debug, Clone)]
pub struct Capture {
    /// The kept joints' positions (hip-centred and smoothed as asked), `f64`.
    pub motion: Motion,
    /// The kept joints as a BVH skeleton (file order, parents before children).
    pub skeleton: Skeleton,
    /// The table to store: positions (and velocities), float32.
    pub table: Array2<f32>,
    /// The table's sidecar.
    pub sidecar: Sidecar,
}

fn step<'p>(
    step: &'static str,
    path: &'p Path,
) -> impl FnOnce(Box<dyn std::error::Error + Send + Sync>) -> CaptureError + 'p {
    move |source| CaptureError::Step {
        step,
        path: path.to_path_buf(),
        source,
    }
}

/// Reads the BVH capture `path` and turns it into positions as `options` say.
pub fn load(path: &Path, options: &CaptureOptions) -> Result<Capture, CaptureError> {
    let fps_ok = options.fps.is_finite() && options.fps > 0.0;
    if options.resampling != Resampling::None && !fps_ok {
        return Err(CaptureError::BadRate(options.fps));
    }
    let take = bvh::read_file_with(path, &options.limits).map_err(|error| CaptureError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    from_take(&take, path, options)
}

/// [`load`] of a capture already read (`path` names it in messages and the sidecar).
pub fn from_take(
    take: &Bvh,
    path: &Path,
    options: &CaptureOptions,
) -> Result<Capture, CaptureError> {
    let fk_of = |b: &Bvh| {
        crate::fk::forward_kinematics(b).map_err(|e| step("forward kinematics of", path)(e.into()))
    };
    let resampling = |e: crate::resample::ResampleError| step("resampling", path)(e.into());
    let all = match options.resampling {
        Resampling::None => fk_of(take)?,
        Resampling::Rotations => {
            fk_of(&crate::resample::resample_take(take, options.fps).map_err(resampling)?)?
        }
        Resampling::Positions => fk_of(take)?.resampled(options.fps).map_err(resampling)?,
    };

    let skel = &take.skeleton;
    let names: Vec<String> = match &options.joints {
        Some(list) => {
            skel.indices_of(list)
                .map_err(|e| CaptureError::Joints(e.to_string()))?;
            list.clone()
        }
        None => skel
            .joints()
            .iter()
            .filter(|j| options.end_sites || !j.end_site)
            .map(|j| j.name.clone())
            .collect(),
    };
    let subset = skel
        .subset(&names)
        .map_err(|e| CaptureError::Joints(e.to_string()))?;
    let post = PostProcess {
        hip_center: options.hip_center,
        smooth: options.smooth,
    };
    // Hip-centre on the full set (the hips need not be among the kept joints), smooth after.
    let hip = match &options.hip_joint {
        Some(name) => skel
            .index_of(name)
            .ok_or_else(|| CaptureError::HipJoint(name.clone()))?,
        None => 0,
    };
    let mut all = all;
    if post.hip_center {
        repr::hip_center(all.rows_mut(), hip).map_err(|e| step("hip-centring", path)(e.into()))?;
    }
    let kept = all
        .select(&names)
        .map_err(|e: MotionError| step("selecting joints of", path)(e.into()))?;
    let mut rows = kept.rows().to_owned();
    post.smooth
        .apply(&mut rows)
        .map_err(|e: PostProcessError| step("smoothing", path)(e.into()))?;
    let source = path.display().to_string();
    let motion = kept
        .with_rows(rows)
        .map_err(|e| step("smoothing", path)(e.into()))?
        .with_units(options.units.clone())
        .with_provenance(Provenance::File {
            path: source.clone(),
            source_fps: Some(take.fps()),
        });

    let table = if options.velocities {
        repr::with_velocities(motion.rows()).mapv(|v| v as f32)
    } else {
        // Positions alone are stored column-major (`fortran_order: True`), as every earlier
        // version wrote them (their joint selection built the table column by column): the same
        // file, byte for byte. NumPy reads either order the same.
        let mut t = Array2::<f32>::zeros(motion.rows().raw_dim().f());
        t.zip_mut_with(&motion.rows(), |d, &s| *d = s as f32);
        t
    };
    let mut sidecar = Sidecar::describe(&motion, [table.nrows(), table.ncols()]);
    sidecar.source = Some(source);
    sidecar.source_fps = Some(take.fps());
    sidecar.resampling = Some(options.resampling.name().into());
    sidecar.layout = Some(ColumnLayout::new(names.clone(), options.velocities));
    sidecar.postprocess = Some(post);
    sidecar.hip_joint = Some(post.hip_center.then(|| skel.joints()[hip].name.clone()));
    sidecar.skeleton = Some(subset.clone());
    Ok(Capture {
        motion,
        skeleton: subset,
        table,
        sidecar,
    })
}

impl Capture {
    /// The processed positions back as BVH on the kept joints' skeleton (swing/twist rotations,
    /// root translation from the root joint).
    pub fn to_bvh(&self) -> Result<Bvh, crate::retarget::RetargetError> {
        crate::retarget::positions_to_bvh(&self.skeleton, &self.motion)
    }

    /// Writes the table to `npy`, its sidecar beside it and, if given, the BVH to `bvh_out`,
    /// each atomically; every output is checked (existing without `force`, missing directory)
    /// before anything is written.
    pub fn save(
        &self,
        npy: &Path,
        bvh_out: Option<&Path>,
        force: bool,
    ) -> Result<(), super::SaveError> {
        use crate::output::write_bytes;
        let outputs = check_outputs(npy, bvh_out, force)?;
        let json = self.sidecar.to_json();
        let mut npy_bytes = Vec::new();
        ndarray_npy::WriteNpyExt::write_npy(&self.table, &mut npy_bytes).map_err(|e| {
            crate::output::OutputError::Write {
                path: npy.to_path_buf(),
                source: e.into(),
            }
        })?;
        let bvh_text = match bvh_out {
            Some(_) => {
                let b = self.to_bvh().map_err(super::bvh::ToBvhError::from)?;
                Some(bvh::to_string(&b)?)
            }
            None => None,
        };
        write_bytes(npy, &npy_bytes, force)?;
        write_bytes(&outputs[1], json.as_bytes(), force)?;
        if let (Some(path), Some(text)) = (bvh_out, bvh_text) {
            write_bytes(path, text.as_bytes(), force)?;
        }
        Ok(())
    }
}

/// Checks the outputs of [`Capture::save`] before any work: the table's name ends in `.npy`, and
/// neither it, its sidecar nor `bvh_out` exists without `force` or lies in a missing directory.
/// Gives the table, the sidecar and `bvh_out`, in that order.
pub fn check_outputs(
    npy: &Path,
    bvh_out: Option<&Path>,
    force: bool,
) -> Result<Vec<std::path::PathBuf>, super::SaveError> {
    if super::Format::from_path(npy) != Some(super::Format::Npy) {
        return Err(super::SaveError::NotNpy {
            path: npy.to_path_buf(),
        });
    }
    let mut outputs = super::Format::Npy.outputs(npy)?;
    outputs.extend(bvh_out.map(Path::to_path_buf));
    for p in &outputs {
        crate::output::check_output(p, force)?;
    }
    Ok(outputs)
}
