//! `bundle.json`, the manifest of a model bundle (docs/bundle-format.md, version 1).

use crate::postprocess::PostProcess;
use crate::skeleton::{Skeleton, SkeletonError};
use gesture_features::FeatureConfig;
use serde::{Deserialize, Serialize};

/// The manifest format name every bundle declares.
pub const FORMAT: &str = "gesture-bundle";
/// The manifest version this runtime reads.
pub const VERSION: u32 = 1;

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
    /// Always [`FORMAT`].
    pub format: String,
    /// Manifest version ([`VERSION`]).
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
    pub fn fixed(&self) -> Option<usize> {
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
}

/// One joint of the output skeleton (name, parent, rest offset).
pub type JointSpec = crate::motion::Joint;

impl MotionLayout {
    /// Number of position columns.
    pub fn position_dims(&self) -> usize {
        self.joints.len() * 3
    }
    /// Number of output columns of the network (positions, plus velocities when present).
    pub fn output_dims(&self) -> usize {
        if self.columns == "positions+velocities" {
            self.position_dims() * 2
        } else {
            self.position_dims()
        }
    }
}

impl MotionLayout {
    /// The output skeleton for writing BVH ([`crate::motion::bvh::skeleton`] of the joints).
    pub fn skeleton(&self) -> Result<Skeleton, SkeletonError> {
        crate::motion::bvh::skeleton(&self.joints)
    }
}
