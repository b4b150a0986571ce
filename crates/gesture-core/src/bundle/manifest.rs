//! `bundle.json`, the manifest of a model bundle (docs/bundle-format.md, version 1), and
//! [`parse_manifest`], which reads it and checks everything that needs no graph.

use super::BundleError;
use crate::postprocess::PostProcess;
use gesture_features::FeatureConfig;
use serde::{Deserialize, Serialize};
use std::path::{Component, Path};

/// The manifest format name every bundle declares.
pub(crate) const FORMAT: &str = "gesture-bundle";
/// The manifest version this runtime reads.
pub(crate) const VERSION: u32 = 1;

/// The three systems of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum System {
    /// Speech windows → pose (+ velocity) (Hasegawa et al. 2018).
    Aud2pose,
    /// A causal recurrent network over the whole sequence, one pose per frame.
    Aud2motion,
    /// Speech windows → motion code (SpeechE) → pose (MotionD).
    Aud2repr2pose,
}

/// The whole manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always `gesture-bundle`.
    pub format: String,
    /// Manifest version (1, the one this runtime reads).
    pub version: u32,
    /// Model name.
    pub name: String,
    /// Which system the networks implement.
    pub system: System,
    /// Motion frame rate = feature frame rate.
    pub fps: f64,
    /// The feature configuration the model was trained with.
    pub features: FeatureConfig,
    /// Context C: windows of 2C+1 frames (0 for aud2motion).
    pub context: usize,
    /// The feature vector of silence that pads the windows.
    pub padding: Vec<f32>,
    /// Optional normalisation of the input features.
    #[serde(default)]
    pub input_norm: Option<Affine>,
    /// The ONNX graphs.
    pub networks: Networks,
    /// De-normalisation of the network output: `y = y_n · scale + mean`.
    pub output_norm: Affine,
    /// What the output columns are.
    pub motion: MotionLayout,
    /// Default post-processing.
    pub postprocess: PostProcess,
    /// Free-form provenance.
    #[serde(default)]
    pub provenance: serde_json::Value,
    /// Licence of the weights.
    #[serde(default)]
    pub license: Option<String>,
}

/// `x_n = (x − mean) / scale` (input) or `y = y_n · scale + mean` (output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Affine {
    /// Per-column mean.
    pub mean: Vec<f32>,
    /// Per-column scale.
    pub scale: Vec<f32>,
}

/// The networks of a bundle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Networks {
    /// The speech network (SpeechE, or the whole Aud2Pose / Aud2Motion network).
    pub speech: NetworkSpec,
    /// MotionD (aud2repr2pose only).
    #[serde(default)]
    pub motion_decoder: Option<NetworkSpec>,
}

/// One ONNX graph with its declared input and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSpec {
    /// File name, relative to the bundle directory.
    pub file: String,
    /// ONNX input name.
    pub input: String,
    /// Input shape: integers, or names for symbolic axes (`batch`, `time`).
    pub input_shape: Vec<Dim>,
    /// ONNX output name.
    pub output: String,
    /// Output shape.
    pub output_shape: Vec<Dim>,
}

/// One axis of a declared shape.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Dim {
    /// A fixed size.
    Fixed(usize),
    /// A symbolic size (`batch`, `time`).
    Symbol(String),
}

impl Dim {
    /// The fixed size, if any.
    pub(crate) fn fixed(&self) -> Option<usize> {
        match self {
            Dim::Fixed(n) => Some(*n),
            Dim::Symbol(_) => None,
        }
    }
}

impl std::fmt::Display for Dim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dim::Fixed(n) => write!(f, "{n}"),
            Dim::Symbol(s) => write!(f, "{s}"),
        }
    }
}

/// The motion the output columns describe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionLayout {
    /// Length unit of positions (`cm`).
    pub units: String,
    /// `positions` or `positions+velocities`.
    pub columns: String,
    /// `joint-xyz`: column `3·j + a` is axis `a` of joint `j`.
    pub layout: String,
    /// Whether positions are relative to the root joint.
    pub hip_centred: bool,
    /// Output joints, parents indexing into this list.
    pub joints: Vec<JointSpec>,
    /// The typical bones of the model's output, measured on a reference clip when the bundle
    /// was made: the skeleton every BVH and glTF of the model is written on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest: Option<RestSkeleton>,
}

/// A model's rest skeleton measured on its own output ([`crate::Motion::rest_offsets`] of the
/// motion it generates for a reference clip).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestSkeleton {
    /// One rest offset (cm) per joint of [`MotionLayout::joints`], from its parent.
    pub offsets: Vec<[f64; 3]>,
    /// The clip they were measured on (its file name).
    pub measured_on: String,
}

/// One joint of the output skeleton (name, parent, rest offset).
pub type JointSpec = crate::motion::Joint;

impl MotionLayout {
    /// Number of position columns.
    pub fn position_dims(&self) -> usize {
        self.joints.len() * 3
    }
    /// Number of output columns of the network (positions, plus velocities when present).
    pub(crate) fn output_dims(&self) -> usize {
        if self.columns == "positions+velocities" {
            self.position_dims() * 2
        } else {
            self.position_dims()
        }
    }
}

impl MotionLayout {}

/// Parses and checks the manifest on its own (everything that needs no graph).
pub fn parse_manifest(text: &[u8], path: &Path) -> Result<Manifest, BundleError> {
    let value: serde_json::Value =
        serde_json::from_slice(text).map_err(|e| BundleError::Manifest {
            path: path.into(),
            reason: e.to_string(),
        })?;
    let format = value.get("format").and_then(|v| v.as_str()).unwrap_or("");
    let version = value.get("version").and_then(|v| v.as_u64());
    if format != FORMAT {
        return Err(BundleError::Version {
            path: path.into(),
            what: format!("format '{format}'"),
        });
    }
    if version != Some(VERSION as u64) {
        return Err(BundleError::Version {
            path: path.into(),
            what: format!(
                "version {}",
                version.map_or("(none)".into(), |v| v.to_string())
            ),
        });
    }
    let m: Manifest = serde_json::from_value(value).map_err(|e| BundleError::Manifest {
        path: path.into(),
        reason: e.to_string(),
    })?;
    let bad = |reason: String| BundleError::Mismatch {
        path: path.into(),
        reason,
    };
    m.features.validate().map_err(|e| bad(e.to_string()))?;
    let d = m.features.dims();
    if (m.fps - m.features.fps).abs() > 1e-9 {
        return Err(bad(format!(
            "fps {} differs from the features' fps {}",
            m.fps, m.features.fps
        )));
    }
    if m.padding.len() != d {
        return Err(bad(format!(
            "padding has {} values, the features have {d} dims",
            m.padding.len()
        )));
    }
    if let Some(n) = &m.input_norm {
        if n.mean.len() != d || n.scale.len() != d {
            return Err(bad(format!("input_norm must have {d} means and scales")));
        }
    }
    for spec in std::iter::once(&m.networks.speech).chain(m.networks.motion_decoder.iter()) {
        check_file_name(&spec.file).map_err(|_| BundleError::Escape {
            path: path.into(),
            file: spec.file.clone(),
        })?;
    }
    let speech = &m.networks.speech;
    let k_out = m.motion.output_dims();
    let window = 2 * m.context + 1;
    match m.system {
        System::Aud2motion => {
            if speech.input_shape.len() != 3 || speech.input_shape[2].fixed() != Some(d) {
                return Err(bad(format!(
                    "aud2motion speech input must be [batch, time, {d}]"
                )));
            }
            if m.networks.motion_decoder.is_some() {
                return Err(bad("aud2motion has no motion decoder".into()));
            }
        }
        System::Aud2pose | System::Aud2repr2pose => {
            let want = [Some(window), Some(d)];
            let got: Vec<Option<usize>> =
                speech.input_shape.iter().skip(1).map(Dim::fixed).collect();
            if speech.input_shape.len() != 3 || got != want {
                return Err(bad(format!(
                    "speech input_shape [{}] should be [batch, {window}, {d}] for context {} and {d} feature dims",
                    join(&speech.input_shape),
                    m.context
                )));
            }
        }
    }
    let speech_k = speech.output_shape.last().and_then(Dim::fixed);
    match (m.system, &m.networks.motion_decoder) {
        (System::Aud2repr2pose, Some(dec)) => {
            let code_in = dec.input_shape.last().and_then(Dim::fixed);
            if code_in != speech_k {
                return Err(bad(format!(
                    "code size mismatch: the speech encoder gives {} but the motion decoder takes {}",
                    opt(speech_k),
                    opt(code_in)
                )));
            }
            let dec_k = dec.output_shape.last().and_then(Dim::fixed);
            if dec_k != Some(k_out) {
                return Err(bad(format!(
                    "the motion decoder gives {} columns, the motion layout has {k_out}",
                    opt(dec_k)
                )));
            }
        }
        (System::Aud2repr2pose, None) => {
            return Err(bad("aud2repr2pose needs a motion_decoder".into()))
        }
        (_, Some(_)) => return Err(bad(format!("{:?} has no motion decoder", m.system))),
        (_, None) => {
            if speech_k != Some(k_out) {
                return Err(bad(format!(
                    "the speech network gives {} columns, the motion layout has {k_out}",
                    opt(speech_k)
                )));
            }
        }
    }
    if m.output_norm.mean.len() != k_out || m.output_norm.scale.len() != k_out {
        return Err(bad(format!(
            "output_norm must have {k_out} means and scales"
        )));
    }
    check_layout(&m.motion).map_err(bad)?;
    Ok(m)
}

/// A size for messages, or "an unknown size".
fn opt(v: Option<usize>) -> String {
    v.map_or("an unknown size".into(), |v| v.to_string())
}

/// The axes of a declared shape, comma-separated (for messages).
pub(super) fn join(dims: &[Dim]) -> String {
    dims.iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// A bundle file name must be relative and stay inside the directory.
fn check_file_name(name: &str) -> Result<(), ()> {
    let p = Path::new(name);
    if name.is_empty() || p.components().any(|c| !matches!(c, Component::Normal(_))) {
        return Err(());
    }
    Ok(())
}

/// Checks the motion layout: units, columns, layout and a well-formed joint tree.
fn check_layout(m: &MotionLayout) -> Result<(), String> {
    if m.units != "cm" {
        return Err(format!("motion units '{}' (only cm is supported)", m.units));
    }
    if m.columns != "positions" && m.columns != "positions+velocities" {
        return Err(format!(
            "motion columns '{}' (positions or positions+velocities)",
            m.columns
        ));
    }
    if m.layout != "joint-xyz" {
        return Err(format!("motion layout '{}' (only joint-xyz)", m.layout));
    }
    if m.joints.is_empty() {
        return Err("the motion has no joints".into());
    }
    let mut names = std::collections::HashSet::new();
    for (i, j) in m.joints.iter().enumerate() {
        if !names.insert(j.name.as_str()) {
            return Err(format!("joint name '{}' appears twice", j.name));
        }
        match j.parent {
            None if i != 0 => {
                return Err(format!(
                    "joint {i} '{}' has no parent but is not first",
                    j.name
                ))
            }
            Some(p) if p >= i => {
                return Err(format!(
                    "joint {i} '{}' has parent {p}, which does not come before it",
                    j.name
                ))
            }
            _ => {}
        }
        if j.offset.iter().any(|v| !v.is_finite()) {
            return Err(format!("joint '{}' has a non-finite offset", j.name));
        }
    }
    if let Some(rest) = &m.rest {
        if rest.offsets.len() != m.joints.len() {
            return Err(format!(
                "rest.offsets has {} offsets for {} joints",
                rest.offsets.len(),
                m.joints.len()
            ));
        }
        for (j, o) in m.joints.iter().zip(&rest.offsets) {
            if o.iter().any(|v| !v.is_finite()) {
                return Err(format!(
                    "rest.offsets: joint '{}' has a non-finite offset",
                    j.name
                ));
            }
        }
    }
    Ok(())
}
