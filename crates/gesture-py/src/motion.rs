//! `gesture.Motion` and `gesture.load_motion`: joint positions on a skeleton, read from BVH
//! captures (what `gesture-cli motion` computes) or motion files, and written by extension.

use crate::errors::{self, Kind};
use gesture_core::motion::capture::{self, Capture, CaptureOptions, Resampling};
use gesture_core::motion::read::LoadOptions;
use gesture_core::motion::sidecar::Sidecar;
use gesture_core::postprocess::Smoothing;
use gesture_core::{Format, Motion};
use ndarray::{Array2, Array3};
use numpy::{PyArray2, PyArray3};
use pyo3::prelude::*;
use std::path::PathBuf;

/// Joint positions in cm over frames at a frame rate, on a skeleton.
///
/// `positions` is a float32 array `[frames, joints, 3]`; `fps`, `joint_names`, `parents` and
/// `offsets` describe it. `save(path)` writes BVH, `.npy` (+ JSON sidecar), CSV or JSON by the
/// extension, the same bytes as `gesture-cli`.
#[pyclass(name = "Motion", module = "gesture", frozen)]
pub struct PyMotion {
    pub(crate) motion: Motion,
    /// What `gesture-cli motion` writes, for a motion read from a BVH capture.
    capture: Option<Capture>,
}

impl PyMotion {
    pub(crate) fn new(motion: Motion) -> Self {
        Self {
            motion,
            capture: None,
        }
    }
}

/// A smoothing's short name (`none`, `ma5`, `euro`, `savgol:9:3`, …) parsed as the CLI's
/// `--smooth` parses it.
pub(crate) fn smoothing(text: &str) -> PyResult<Smoothing> {
    text.parse::<Smoothing>()
        .map_err(|e| errors::raise(Kind::Argument, format!("smooth={text:?}: {e}")))
}

/// A frame rate that must be positive and finite.
pub(crate) fn check_fps(fps: f64) -> PyResult<f64> {
    if fps.is_finite() && fps > 0.0 {
        Ok(fps)
    } else {
        Err(errors::raise(
            Kind::Argument,
            format!("fps must be a positive number, got {fps}"),
        ))
    }
}

/// A parsed JSON text as a Python object.
pub(crate) fn json_to_py<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

#[pymethods]
impl PyMotion {
    /// A motion from positions `[frames, joints, 3]` (cm) at `fps`, with optional joint names
    /// and parents (`None` for a root).
    #[new]
    #[pyo3(signature = (positions, fps, joint_names=None, parents=None, name=None))]
    fn py_new(
        positions: &Bound<'_, PyAny>,
        fps: f64,
        joint_names: Option<Vec<String>>,
        parents: Option<Vec<Option<usize>>>,
        name: Option<String>,
    ) -> PyResult<Self> {
        let fps = check_fps(fps)?;
        let bad = |e: gesture_core::motion::MotionError| errors::from(Kind::Motion, e);
        let (shape, values) = crate::arrays::floats(positions, "positions")?;
        let positions = match shape[..] {
            [frames, joints, 3] => {
                Array3::from_shape_vec((frames, joints, 3), values).expect("the shape NumPy gave")
            }
            _ => {
                return Err(errors::raise(
                    Kind::Argument,
                    format!("positions must be [frames, joints, 3], got shape {shape:?}"),
                ))
            }
        };
        let mut motion = Motion::from_positions(positions, fps).map_err(bad)?;
        if let Some(names) = joint_names {
            motion = motion.with_names(names).map_err(bad)?;
        }
        if let Some(parents) = parents {
            motion = motion.with_parents(parents).map_err(bad)?;
        }
        if let Some(name) = name {
            motion = motion.with_name(name);
        }
        Ok(Self::new(motion))
    }

    /// Joint positions, float32 `[frames, joints, 3]`, in `units` (cm unless stated).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        crate::arrays::cube(py, &self.motion.positions_f32())
    }

    /// Frames per second.
    #[getter]
    fn fps(&self) -> f64 {
        self.motion.fps()
    }

    /// The joint names (`None` when the file gave none).
    #[getter]
    fn joint_names(&self) -> Option<Vec<String>> {
        self.motion.names().map(<[String]>::to_vec)
    }

    /// Each joint's parent index (`None` for a root), or `None` when unknown.
    #[getter]
    fn parents(&self) -> Option<Vec<Option<usize>>> {
        self.motion.parents().map(<[Option<usize>]>::to_vec)
    }

    /// Rest offsets from the parent, float64 `[joints, 3]`, when the skeleton has them.
    #[getter]
    fn offsets<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.motion
            .offsets()
            .map(|o| {
                let flat: Vec<f64> = o.iter().flatten().copied().collect();
                let a = Array2::from_shape_vec((o.len(), 3), flat).expect("three values a joint");
                crate::arrays::matrix(py, &a)
            })
            .transpose()
    }

    /// The rest offsets, float64 `[joints, 3]`, that BVH and glTF outputs of this motion are
    /// written with: the model's typical bones when its bundle measured them, else a skeleton
    /// fitted to these positions (median bone lengths), else the motion's own offsets.
    fn rest_offsets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let o = self
            .motion
            .rest_offsets()
            .map_err(|e| errors::from(Kind::Motion, e))?;
        let flat: Vec<f64> = o.iter().flatten().copied().collect();
        let a = Array2::from_shape_vec((o.len(), 3), flat).expect("three values a joint");
        crate::arrays::matrix(py, &a)
    }

    /// The motion's name (its file's base name), used to pair sequences in `evaluate`.
    #[getter]
    fn name(&self) -> Option<String> {
        self.motion.name().map(str::to_string)
    }

    /// The unit of the positions (`cm`, `m` or `mm`).
    #[getter]
    fn units(&self) -> String {
        self.motion.units().to_string()
    }

    /// Number of frames.
    #[getter]
    fn frames(&self) -> usize {
        self.motion.frames()
    }

    /// Seconds.
    #[getter]
    fn duration_s(&self) -> f64 {
        self.motion.duration_s()
    }

    fn __len__(&self) -> usize {
        self.motion.frames()
    }

    fn __repr__(&self) -> String {
        format!("<gesture.Motion {}>", self.motion.describe())
    }

    /// The float32 table `[frames, columns]` a `.npy` of this motion holds: positions
    /// `joints·3` wide (and velocities after them for a capture read with `velocities=True`),
    /// exactly what `gesture-cli motion` / `generate --format npy` write.
    fn table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        match &self.capture {
            Some(c) => crate::arrays::matrix(py, &c.table),
            None => crate::arrays::matrix(py, &self.motion.rows().mapv(|v| v as f32)),
        }
    }

    /// The JSON sidecar a `.npy` of this motion gets, as a dict.
    fn sidecar<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = match &self.capture {
            Some(c) => c.sidecar.to_json(),
            None => {
                let shape = [self.motion.frames(), 3 * self.motion.joint_count()];
                Sidecar::describe(&self.motion, shape).to_json()
            }
        };
        json_to_py(py, &text)
    }

    /// Writes the motion to `path`: BVH, `.npy` (+ `.json` sidecar), CSV, JSON, GLB or `.gltf`,
    /// from the extension unless `format` names one. Refuses to overwrite a file unless `force`.
    /// With `rig` (a BVH skeleton, or the user's avatar as `.glb`, `.gltf` or `.vrm`) the motion
    /// is retargeted onto it and written as `.bvh`, `.glb` or `.gltf` with the rig's joints, as
    /// `gesture-cli generate --rig` (`rig_map`: a JSON file pairing rig joints with the motion's;
    /// `in_place`: the root stays where the rig stands). From a glTF/VRM rig a `.glb`/`.gltf` is
    /// the user's own file with the motion added as its first animation, `gesture`.
    #[pyo3(signature = (path, format=None, force=false, rig=None, rig_map=None, in_place=false))]
    #[allow(clippy::too_many_arguments)]
    fn save(
        &self,
        py: Python<'_>,
        path: PathBuf,
        format: Option<&str>,
        force: bool,
        rig: Option<PathBuf>,
        rig_map: Option<PathBuf>,
        in_place: bool,
    ) -> PyResult<()> {
        if let Some(rig) = rig {
            if format.is_some() {
                return Err(errors::raise(
                    Kind::Argument,
                    "format= does not apply with rig=: the path's extension (.bvh, .glb, .gltf) \
                     names the format",
                ));
            }
            return py
                .detach(|| {
                    use gesture_core::rig;
                    let target = rig::Rig::read(&rig)?;
                    let map = rig_map.as_deref().map(rig::read_map).transpose()?;
                    let options = rig::RetargetOptions { map, in_place };
                    rig::Retargeted::check_output(&path, force)?;
                    rig::retarget(&self.motion, &target, &options)?.save(&path, force)
                })
                .map_err(|e: gesture_core::rig::RigError| {
                    let kind = match e {
                        gesture_core::rig::RigError::Output(_) => Kind::Output,
                        _ if e.is_usage() => Kind::Argument,
                        _ => Kind::Motion,
                    };
                    errors::from(kind, e)
                });
        }
        if rig_map.is_some() || in_place {
            return Err(errors::raise(
                Kind::Argument,
                "rig_map= and in_place= need rig=",
            ));
        }
        let format = format
            .map(|f| {
                f.parse::<Format>()
                    .map_err(|e| errors::raise(Kind::Argument, format!("format={f:?}: {e}")))
            })
            .transpose()?;
        let npy = format.or_else(|| Format::from_path(&path)) == Some(Format::Npy);
        py.detach(|| match (&self.capture, npy) {
            (Some(c), true) => c.save(&path, None, force),
            _ => self.motion.save(&path, format, force),
        })
        .map_err(|e| errors::from(Kind::Output, e))
    }
}

/// Reads the motion in `path`.
///
/// A BVH capture becomes global joint positions at `fps` (resampled in its rotations unless
/// `resample="positions"` or `"none"`), as `gesture-cli motion` computes them, with the same
/// options: `joints`, `end_sites`, `velocities` (in `table()`), `hip_center`, `hip_joint`,
/// `smooth`. A `.npy` with its sidecar is read as it is (`fps` for one whose sidecar gives no
/// rate).
#[pyfunction]
#[pyo3(signature = (path, fps=20.0, *, resample="rotations", joints=None, end_sites=false,
    velocities=false, hip_center=false, hip_joint=None, smooth="none", units="cm"))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn load_motion(
    py: Python<'_>,
    path: PathBuf,
    fps: f64,
    resample: &str,
    joints: Option<Vec<String>>,
    end_sites: bool,
    velocities: bool,
    hip_center: bool,
    hip_joint: Option<String>,
    smooth: &str,
    units: &str,
) -> PyResult<PyMotion> {
    let fps = check_fps(fps)?;
    let is_bvh = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("bvh"));
    if !is_bvh {
        let asked = [
            (resample != "rotations", "resample"),
            (joints.is_some(), "joints"),
            (end_sites, "end_sites"),
            (velocities, "velocities"),
            (hip_center, "hip_center"),
            (hip_joint.is_some(), "hip_joint"),
            (smooth != "none", "smooth"),
            (units != "cm", "units"),
        ];
        let given: Vec<&str> = asked
            .iter()
            .filter(|(on, _)| *on)
            .map(|(_, n)| *n)
            .collect();
        if !given.is_empty() {
            return Err(errors::raise(
                Kind::Argument,
                format!(
                    "{}: {} apply to BVH captures only; a motion file is read as it is",
                    path.display(),
                    given.join(", ")
                ),
            ));
        }
        let options = LoadOptions {
            default_fps: fps,
            ..LoadOptions::default()
        };
        let motion = py
            .detach(|| Motion::load(&path, &options))
            .map_err(|e| errors::from(Kind::Motion, e))?;
        return Ok(PyMotion::new(motion));
    }
    let resampling = match resample {
        "rotations" => Resampling::Rotations,
        "positions" => Resampling::Positions,
        "none" => Resampling::None,
        other => {
            return Err(errors::raise(
                Kind::Argument,
                format!("resample={other:?}: expected rotations, positions or none"),
            ))
        }
    };
    let options = CaptureOptions {
        fps,
        resampling,
        joints,
        end_sites,
        velocities,
        hip_center,
        hip_joint,
        smooth: smoothing(smooth)?,
        units: units.to_string(),
        ..CaptureOptions::default()
    };
    let capture = py.detach(|| capture::load(&path, &options)).map_err(|e| {
        let kind = if e.is_usage() {
            Kind::Argument
        } else {
            Kind::Motion
        };
        errors::from(kind, e)
    })?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    let motion = match name {
        Some(n) => capture.motion.clone().with_name(n),
        None => capture.motion.clone(),
    };
    Ok(PyMotion {
        motion,
        capture: Some(capture),
    })
}

/// Positions `[frames, joints·3]` (f64 rows) as float32 `[frames, joints, 3]`.
pub(crate) fn rows_to_positions(rows: &Array2<f64>) -> Array3<f32> {
    let (frames, width) = rows.dim();
    let flat: Vec<f32> = rows.iter().map(|&v| v as f32).collect();
    Array3::from_shape_vec((frames, width / 3, 3), flat).expect("three columns a joint")
}
