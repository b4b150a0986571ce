//! Motion: joint positions over time on a skeleton, the one type every reader, writer, metric and
//! drawing works on (SPEC §9).
//!
//! A [`Motion`] holds positions `[frames, joints, 3]` at a frame rate, with what is known of the
//! skeleton (joint names, parents, rest offsets), the length unit and where it came from. Readers
//! and writers live beside it, one module per format: [`npy`] (with the JSON sidecar of
//! [`sidecar`]), [`csv`], [`json`] and [`bvh`]; [`Format`] picks one by name or extension and
//! [`Motion::save`] writes a file atomically. [`capture`] turns a BVH capture into motion at a
//! uniform rate. The networks' view of motion (velocities, column layouts, normalisation) is in
//! [`repr`].
//!
//! Positions are kept as `f64`: forward kinematics of a capture and measurements on float64
//! data keep their precision, and generated motion holds its `f32` values exactly. Files are
//! written as the tool always wrote them (float32 `.npy`, `f32` text).

pub mod bvh;
pub mod capture;
pub mod csv;
mod format;
pub mod json;
pub mod npy;
pub mod read;
pub mod repr;
pub mod sidecar;

pub use format::Format;
pub use repr::{
    hip_center, velocities, with_velocities, ColumnBlock, ColumnLayout, MotionError, Normalizer,
    Quantity, NORM_EPS_FORWARD, NORM_EPS_INVERSE,
};

use ndarray::{Array2, Array3, ArrayView2, ArrayView3, ArrayViewMut2, Axis};
use serde::{Deserialize, Serialize};

/// One joint of a motion's skeleton, as model bundles and sidecars describe it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    /// Joint name.
    pub name: String,
    /// Parent index, `None` for the root.
    pub parent: Option<usize>,
    /// Rest offset from the parent (in the motion's units).
    pub offset: [f64; 3],
}

/// Where a motion came from (recorded in sidecars, shown in messages).
#[derive(Debug, Clone, PartialEq, Default)]
#[non_exhaustive]
pub enum Provenance {
    /// Nothing is known.
    #[default]
    Unknown,
    /// Generated from speech by a model.
    Generated {
        /// The model's name.
        model: String,
        /// Sample rate of the speech as it was recorded, when known (before any resampling).
        source_rate: Option<u32>,
    },
    /// Read from a file (a capture, a `.npy`).
    File {
        /// The file, as given.
        path: String,
        /// The file's own frame rate, when it differs from the motion's (resampled).
        source_fps: Option<f64>,
    },
}

/// Joint positions over time on a skeleton.
///
/// ```
/// use gesture_core::Motion;
/// use ndarray::Array3;
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// // Two joints, three frames at 20 fps: a root and a joint 10 cm above it, rising.
/// let positions = Array3::from_shape_fn((3, 2, 3), |(t, j, a)| {
///     if a == 1 { (10 * j + t) as f64 } else { 0.0 }
/// });
/// let motion = Motion::from_positions(positions, 20.0)?
///     .with_names(vec!["Hips".into(), "Spine".into()])?
///     .with_parents(vec![None, Some(0)])?;
/// assert_eq!((motion.frames(), motion.joint_count()), (3, 2));
/// assert_eq!(motion.positions()[[2, 1, 1]], 12.0);
/// let csv = gesture_core::motion::csv::to_string(&motion)?;
/// assert!(csv.starts_with("Hips_x,Hips_y,Hips_z,Spine_x"));
/// # Ok(()) }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// `[frames, joints·3]`, joint `j` axis `a` at column `3j + a`.
    data: Array2<f64>,
    fps: f64,
    names: Option<Vec<String>>,
    parents: Option<Vec<Option<usize>>>,
    offsets: Option<Vec<[f64; 3]>>,
    /// Whether `offsets` are the typical bones of the model's output (measured at import), which
    /// writers keep instead of fitting a skeleton to this motion.
    typical: bool,
    end_sites: Option<Vec<bool>>,
    units: String,
    name: Option<String>,
    provenance: Provenance,
}

impl Motion {
    /// Motion from positions `[frames, joints·3]` (x, y, z of each joint in turn) at `fps`
    /// frames per second, in centimetres, with nothing known of its skeleton.
    pub fn new(data: Array2<f64>, fps: f64) -> Result<Motion, MotionError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(MotionError::BadRate(fps));
        }
        if data.ncols() % 3 != 0 {
            return Err(MotionError::ShapeMismatch {
                expected: 3 * (data.ncols() / 3 + 1),
                got: data.ncols(),
            });
        }
        let data = if data.is_standard_layout() {
            data
        } else {
            data.as_standard_layout().into_owned()
        };
        Ok(Motion {
            data,
            fps,
            names: None,
            parents: None,
            offsets: None,
            typical: false,
            end_sites: None,
            units: "cm".into(),
            name: None,
            provenance: Provenance::Unknown,
        })
    }

    /// Motion from positions `[frames, joints, 3]` (see [`new`](Self::new)).
    pub fn from_positions(positions: Array3<f64>, fps: f64) -> Result<Motion, MotionError> {
        let (t, j, _) = positions.dim();
        if positions.dim().2 != 3 {
            return Err(MotionError::ShapeMismatch {
                expected: 3,
                got: positions.dim().2,
            });
        }
        let flat = Array2::from_shape_fn((t, 3 * j), |(f, c)| positions[[f, c / 3, c % 3]]);
        Motion::new(flat, fps)
    }

    /// Motion on the joints of a model bundle or sidecar: names, parents and rest offsets.
    pub fn on_joints(data: Array2<f64>, fps: f64, joints: &[Joint]) -> Result<Motion, MotionError> {
        Motion::new(data, fps)?
            .with_names(joints.iter().map(|j| j.name.clone()).collect())?
            .with_parents(joints.iter().map(|j| j.parent).collect())?
            .with_offsets(joints.iter().map(|j| j.offset).collect())
    }

    fn check_len(&self, what: &'static str, got: usize) -> Result<(), MotionError> {
        if got != self.joint_count() {
            return Err(MotionError::PerJoint {
                what,
                joints: self.joint_count(),
                got,
            });
        }
        Ok(())
    }

    /// The joint names, one per joint.
    pub fn with_names(mut self, names: Vec<String>) -> Result<Motion, MotionError> {
        self.check_len("joint names", names.len())?;
        self.names = Some(names);
        Ok(self)
    }

    /// The parent of each joint (`None` for a root), as indices into the joints.
    pub fn with_parents(mut self, parents: Vec<Option<usize>>) -> Result<Motion, MotionError> {
        self.check_len("parents", parents.len())?;
        for (joint, p) in parents.iter().enumerate() {
            if let Some(parent) = *p {
                if parent >= parents.len() || parent == joint {
                    return Err(MotionError::BadParent { joint, parent });
                }
            }
        }
        self.parents = Some(parents);
        Ok(self)
    }

    /// The rest offset of each joint from its parent.
    pub fn with_offsets(mut self, offsets: Vec<[f64; 3]>) -> Result<Motion, MotionError> {
        self.check_len("offsets", offsets.len())?;
        self.offsets = Some(offsets);
        self.typical = false;
        Ok(self)
    }

    /// Rest offsets that are the typical bones of the model's output (a bundle's measured rest
    /// skeleton): the BVH and glTF writers keep them for every motion of the model, instead of
    /// fitting a skeleton to each motion ([`crate::fit`]), so all its outputs share one skeleton.
    pub fn with_typical_offsets(mut self, offsets: Vec<[f64; 3]>) -> Result<Motion, MotionError> {
        self = self.with_offsets(offsets)?;
        self.typical = true;
        Ok(self)
    }

    /// Whether the offsets are the model's typical bones ([`with_typical_offsets`](Self::with_typical_offsets)).
    pub fn has_typical_offsets(&self) -> bool {
        self.typical && self.offsets.is_some()
    }

    /// The rest offsets a skeleton driven by rotations (BVH, glTF, retargeting) gives this
    /// motion: its typical offsets when it has them, else those fitted to its positions
    /// ([`crate::fit::fit_offsets`]), else its own offsets (motion that keeps its bone lengths).
    pub fn rest_offsets(&self) -> Result<Vec<[f64; 3]>, MotionError> {
        let joints = self.joints()?;
        if !self.typical {
            if let Some(fitted) = crate::fit::fit_offsets(&joints, self.data.view()) {
                return Ok(fitted);
            }
        }
        Ok(joints.into_iter().map(|j| j.offset).collect())
    }

    /// Which joints are BVH End Sites.
    pub fn with_end_sites(mut self, end_sites: Vec<bool>) -> Result<Motion, MotionError> {
        self.check_len("end sites", end_sites.len())?;
        self.end_sites = Some(end_sites);
        Ok(self)
    }

    /// The length unit of the positions (default `cm`); values are not converted.
    pub fn with_units(mut self, units: impl Into<String>) -> Motion {
        self.units = units.into();
        self
    }

    /// What to call the motion: shown in drawings and messages, the key that pairs motions in
    /// an evaluation, the animation's name in exported files ([`load`](Self::load) gives the
    /// file's stem).
    pub fn with_name(mut self, name: impl Into<String>) -> Motion {
        self.name = Some(name.into());
        self
    }

    /// Where the motion came from.
    pub fn with_provenance(mut self, provenance: Provenance) -> Motion {
        self.provenance = provenance;
        self
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.data.nrows()
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.data.ncols() / 3
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Length of the motion in seconds (frames / fps).
    pub fn duration_s(&self) -> f64 {
        self.frames() as f64 / self.fps
    }

    /// Positions `[frames, joints, 3]`.
    pub fn positions(&self) -> ArrayView3<'_, f64> {
        let (t, j) = (self.frames(), self.joint_count());
        self.data
            .view()
            .into_shape_with_order((t, j, 3))
            .expect("standard layout, 3 columns a joint")
    }

    /// Positions as `f32` `[frames, joints, 3]` (what engines and NumPy users take).
    pub fn positions_f32(&self) -> Array3<f32> {
        self.positions().mapv(|v| v as f32)
    }

    /// Positions as rows `[frames, joints·3]` (joint `j` axis `a` at column `3j + a`).
    pub fn rows(&self) -> ArrayView2<'_, f64> {
        self.data.view()
    }

    /// Mutable rows `[frames, joints·3]`.
    pub fn rows_mut(&mut self) -> ArrayViewMut2<'_, f64> {
        self.data.view_mut()
    }

    /// The rows `[frames, joints·3]`, taking them out of the motion.
    pub fn into_rows(self) -> Array2<f64> {
        self.data
    }

    /// Position of joint `j` at frame `t`.
    pub fn at(&self, t: usize, j: usize) -> [f64; 3] {
        let r = self.data.row(t);
        [r[3 * j], r[3 * j + 1], r[3 * j + 2]]
    }

    /// The joint names, when known.
    pub fn names(&self) -> Option<&[String]> {
        self.names.as_deref()
    }

    /// The parents, when known.
    pub fn parents(&self) -> Option<&[Option<usize>]> {
        self.parents.as_deref()
    }

    /// The rest offsets, when known.
    pub fn offsets(&self) -> Option<&[[f64; 3]]> {
        self.offsets.as_deref()
    }

    /// Which joints are BVH End Sites, when known.
    pub fn end_sites(&self) -> Option<&[bool]> {
        self.end_sites.as_deref()
    }

    /// The length unit (`cm` unless a file said otherwise).
    pub fn units(&self) -> &str {
        &self.units
    }

    /// Where the motion came from.
    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }

    /// What the motion is called, when it has a name (see [`with_name`](Self::with_name)).
    pub fn name(&self) -> Option<&str> {
        self.name.as_deref()
    }

    /// How messages refer to the motion: the file it was read from, else its name, else
    /// `<motion>`.
    pub fn describe(&self) -> String {
        match (&self.provenance, &self.name) {
            (Provenance::File { path, .. }, _) => path.clone(),
            (_, Some(name)) => name.clone(),
            _ => "<motion>".into(),
        }
    }

    /// The frames `range` only (same joints, rate and name).
    pub fn frames_in(&self, range: std::ops::Range<usize>) -> Result<Motion, MotionError> {
        if range.start > range.end || range.end > self.frames() {
            return Err(MotionError::FrameRange {
                start: range.start,
                end: range.end,
                frames: self.frames(),
            });
        }
        Ok(self.on_rows(self.data.slice(ndarray::s![range, ..]).to_owned(), self.fps))
    }

    /// This motion's skeleton, name and provenance over other rows at `fps` (the rows are not
    /// copied twice, as a clone and a replacement would).
    fn on_rows(&self, data: Array2<f64>, fps: f64) -> Motion {
        Motion {
            data,
            fps,
            names: self.names.clone(),
            parents: self.parents.clone(),
            offsets: self.offsets.clone(),
            typical: self.typical,
            end_sites: self.end_sites.clone(),
            units: self.units.clone(),
            name: self.name.clone(),
            provenance: self.provenance.clone(),
        }
    }

    /// Index of the joint named `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.as_ref()?.iter().position(|n| n == name)
    }

    /// The joints with names, parents and offsets, for formats that need the whole skeleton.
    pub fn joints(&self) -> Result<Vec<Joint>, MotionError> {
        let names = self
            .names
            .as_ref()
            .ok_or(MotionError::Missing("joint names"))?;
        let parents = self
            .parents
            .as_ref()
            .ok_or(MotionError::Missing("parents"))?;
        let offsets = self
            .offsets
            .as_ref()
            .ok_or(MotionError::Missing("offsets"))?;
        Ok(names
            .iter()
            .zip(parents)
            .zip(offsets)
            .map(|((name, &parent), &offset)| Joint {
                name: name.clone(),
                parent,
                offset,
            })
            .collect())
    }

    /// The motion of the named joints only, in the order given. Each kept joint's parent
    /// becomes its nearest kept ancestor, its offset the sum of the offsets on the way there.
    pub fn select<S: AsRef<str>>(&self, names: &[S]) -> Result<Motion, MotionError> {
        let idx: Vec<usize> = names
            .iter()
            .map(|n| {
                self.index_of(n.as_ref())
                    .ok_or_else(|| MotionError::UnknownJoint {
                        name: n.as_ref().to_string(),
                    })
            })
            .collect::<Result<_, _>>()?;
        let cols: Vec<usize> = idx
            .iter()
            .flat_map(|&j| [3 * j, 3 * j + 1, 3 * j + 2])
            .collect();
        let mut out = Motion::new(self.data.select(Axis(1), &cols), self.fps)?
            .with_names(names.iter().map(|n| n.as_ref().to_string()).collect())?
            .with_units(self.units.clone())
            .with_provenance(self.provenance.clone());
        out.name = self.name.clone();
        if let Some(parents) = &self.parents {
            let mut kept_parents = Vec::with_capacity(idx.len());
            let mut kept_offsets = Vec::with_capacity(idx.len());
            for &j in &idx {
                let mut offset = self.offsets.as_ref().map_or([0.0; 3], |o| o[j]);
                let mut p = parents[j];
                while let Some(q) = p {
                    if idx.contains(&q) {
                        break;
                    }
                    if let Some(o) = &self.offsets {
                        (0..3).for_each(|a| offset[a] += o[q][a]);
                    }
                    p = parents[q];
                }
                kept_parents.push(p.and_then(|q| idx.iter().position(|&k| k == q)));
                kept_offsets.push(offset);
            }
            out = out.with_parents(kept_parents)?;
            if self.offsets.is_some() {
                out = out.with_offsets(kept_offsets)?;
            }
        }
        if let Some(e) = &self.end_sites {
            out = out.with_end_sites(idx.iter().map(|&j| e[j]).collect())?;
        }
        Ok(out)
    }

    /// Replaces the positions (same joints and rate), e.g. after a computation on the rows.
    pub(crate) fn with_rows(mut self, data: Array2<f64>) -> Result<Motion, MotionError> {
        if data.ncols() != self.data.ncols() {
            return Err(MotionError::ShapeMismatch {
                expected: self.data.ncols(),
                got: data.ncols(),
            });
        }
        self.data = data.as_standard_layout().into_owned();
        Ok(self)
    }

    /// The same motion at `fps`, resampled uniformly in time by linear interpolation of the
    /// positions (for captures, [`capture`] resamples the rotations instead).
    pub fn resampled(&self, fps: f64) -> Result<Motion, crate::resample::ResampleError> {
        let data = crate::resample::resample_rows(self.data.view(), self.fps, fps)?;
        Ok(self.on_rows(data, fps))
    }

    /// Rounds every position to the nearest `f32`, as a network's output or a float32 file
    /// holds it.
    pub fn round_to_f32(&mut self) {
        self.data.mapv_inplace(|v| v as f32 as f64);
    }

    /// Reads the motion in `path` (`.npy` with its sidecar, or `.bvh`), as [`read::load`].
    pub fn load(
        path: impl AsRef<std::path::Path>,
        options: &read::LoadOptions,
    ) -> Result<Motion, read::LoadError> {
        read::load(path.as_ref(), options)
    }

    /// Writes the motion to `path` in `format` (`None`: from the extension), atomically; an
    /// `.npy` gets its sidecar beside it. Refuses to overwrite unless `force`.
    pub fn save(
        &self,
        path: impl AsRef<std::path::Path>,
        format: Option<Format>,
        force: bool,
    ) -> Result<(), format::SaveError> {
        format::save(self, path.as_ref(), format, force)
    }
}

pub use format::{SaveError, WriteError};
