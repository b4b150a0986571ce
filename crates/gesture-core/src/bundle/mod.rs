//! Model bundles (docs/bundle-format.md): `bundle.json` plus ONNX graphs, validated once at
//! load time into a runnable model. A bundle is read from a directory or from files compiled
//! into the binary (the default model).

pub mod manifest;
mod sizes;

use crate::network::{Dense, NetworkError, SpeechNet};
use crate::onnx_split::{self, GruOutput};
pub use manifest::{Affine, Dim, JointSpec, Manifest, MotionLayout, NetworkSpec, System};
use std::path::{Component, Path, PathBuf};
use tract_onnx::pb::{self, ModelProto};

/// Largest ONNX file a bundle may hold by default (bytes); bigger files are refused before
/// reading.
pub const MAX_ONNX_BYTES: u64 = 512 << 20;

/// Bounds on the bundles a runtime loads (files from other people); every one can be raised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BundleLimits {
    /// Largest ONNX file, in bytes, refused before it is read (default 512 MiB).
    pub max_onnx_bytes: u64,
    /// Most elements of any one tensor a graph stores or builds from a constant shape (default
    /// 2²⁸, 1 GiB of float32), checked before the graph is handed to the runtime.
    pub max_tensor_elements: u64,
}

impl BundleLimits {
    /// 512 MiB graphs, 2²⁸-element tensors.
    pub const DEFAULT: Self = Self {
        max_onnx_bytes: MAX_ONNX_BYTES,
        max_tensor_elements: 1 << 28,
    };
}

impl Default for BundleLimits {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Everything that can be wrong with a bundle. Each variant names the file concerned.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BundleError {
    /// A file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file the manifest names does not exist.
    #[error("{path}: missing (named by the bundle manifest)")]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// `bundle.json` is not valid JSON of the expected form.
    #[error("{path}: invalid manifest: {reason}")]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The manifest declares another format or version.
    #[error(
        "{path}: unsupported bundle {what} (this runtime reads format '{}' version {})",
        manifest::FORMAT,
        manifest::VERSION
    )]
    Version {
        /// The manifest.
        path: PathBuf,
        /// What it declares.
        what: String,
    },
    /// A file name in the manifest leaves the bundle directory.
    #[error("{path}: the file name '{file}' leaves the bundle directory")]
    Escape {
        /// The manifest.
        path: PathBuf,
        /// The offending name.
        file: String,
    },
    /// A file is larger than the runtime accepts.
    #[error(
        "{path}: {size} bytes, more than the max-onnx-mb limit of {limit} bytes for ONNX graphs"
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// The manifest contradicts itself or its graphs.
    #[error("{path}: {reason}")]
    Mismatch {
        /// The file where the contradiction shows.
        path: PathBuf,
        /// What does not match.
        reason: String,
    },
    /// A graph could not be prepared.
    #[error("{path}: {source}")]
    Network {
        /// The graph.
        path: PathBuf,
        /// What went wrong.
        source: NetworkError,
    },
}

/// Where bundle files come from.
enum Source {
    Dir(PathBuf),
    Embedded(&'static [(&'static str, &'static [u8])]),
}

impl Source {
    fn describe(&self, name: &str) -> PathBuf {
        match self {
            Source::Dir(d) => d.join(name),
            Source::Embedded(_) => PathBuf::from(format!("<built-in model>/{name}")),
        }
    }

    fn read(&self, name: &str, limit: u64) -> Result<Vec<u8>, BundleError> {
        let path = self.describe(name);
        match self {
            Source::Dir(d) => {
                let full = d.join(name);
                let meta = match std::fs::metadata(&full) {
                    Ok(m) => m,
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                        return Err(BundleError::Missing { path })
                    }
                    Err(source) => return Err(BundleError::Io { path, source }),
                };
                if meta.len() > limit {
                    return Err(BundleError::TooLarge {
                        path,
                        size: meta.len(),
                        limit,
                    });
                }
                // Symbolic links must not lead outside the bundle either.
                let (real, root) = (full.canonicalize(), d.canonicalize());
                if let (Ok(real), Ok(root)) = (real, root) {
                    if !real.starts_with(&root) {
                        return Err(BundleError::Escape {
                            path: d.join("bundle.json"),
                            file: name.to_string(),
                        });
                    }
                }
                std::fs::read(&full).map_err(|source| BundleError::Io { path, source })
            }
            Source::Embedded(files) => files
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, b)| b.to_vec())
                .ok_or(BundleError::Missing { path }),
        }
    }
}

/// A loaded, validated bundle, ready to run. Immutable: one bundle serves many threads.
pub struct Bundle {
    /// The manifest.
    pub manifest: Manifest,
    /// The speech network.
    pub speech: SpeechNet,
    /// The motion decoder (aud2repr2pose).
    pub decoder: Option<Dense>,
    /// Where it was loaded from (for messages).
    pub origin: String,
}

impl std::fmt::Debug for Bundle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bundle")
            .field("name", &self.manifest.name)
            .field("origin", &self.origin)
            .finish()
    }
}

impl Bundle {
    /// Loads and validates the bundle in directory `dir` within the default [`BundleLimits`].
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, BundleError> {
        Self::load_with(dir, &BundleLimits::DEFAULT)
    }

    /// Loads and validates the bundle in directory `dir`; graphs beyond `limits` are refused
    /// before the runtime sees them.
    pub fn load_with(dir: impl AsRef<Path>, limits: &BundleLimits) -> Result<Self, BundleError> {
        let dir = dir.as_ref();
        Self::from_source(
            Source::Dir(dir.to_path_buf()),
            dir.display().to_string(),
            limits,
        )
    }

    /// Loads a bundle whose files are compiled into the program (name → bytes).
    pub fn from_embedded(
        files: &'static [(&'static str, &'static [u8])],
    ) -> Result<Self, BundleError> {
        Self::from_source(
            Source::Embedded(files),
            "built-in model".into(),
            &BundleLimits::DEFAULT,
        )
    }

    fn from_source(
        src: Source,
        origin: String,
        limits: &BundleLimits,
    ) -> Result<Self, BundleError> {
        let mpath = src.describe("bundle.json");
        let text = src.read("bundle.json", 64 << 20)?;
        let manifest = parse_manifest(&text, &mpath)?;
        let speech_spec = &manifest.networks.speech;
        let speech_proto = load_graph(&src, &mpath, speech_spec, limits)?;
        let spath = src.describe(&speech_spec.file);
        let d = manifest.features.dims();
        let k_speech = last_fixed(&speech_spec.output_shape, &spath)?;
        let speech =
            SpeechNet::new(&speech_proto, d, k_speech).map_err(|source| BundleError::Network {
                path: spath.clone(),
                source,
            })?;
        let wants = match manifest.system {
            System::Aud2motion => GruOutput::Sequence,
            _ => GruOutput::Final,
        };
        if speech.reads() != wants {
            return Err(BundleError::Mismatch {
                path: spath,
                reason: format!(
                    "a {:?} network must read the GRU's {}",
                    manifest.system,
                    if wants == GruOutput::Final {
                        "final state Y_h"
                    } else {
                        "sequence Y"
                    }
                ),
            });
        }
        let decoder = match &manifest.networks.motion_decoder {
            Some(spec) => {
                let proto = load_graph(&src, &mpath, spec, limits)?;
                let p = src.describe(&spec.file);
                let (i, o) = (
                    last_fixed(&spec.input_shape, &p)?,
                    last_fixed(&spec.output_shape, &p)?,
                );
                Some(
                    Dense::new(&proto, i, o)
                        .map_err(|source| BundleError::Network { path: p, source })?,
                )
            }
            None => None,
        };
        Ok(Self {
            manifest,
            speech,
            decoder,
            origin,
        })
    }
}

fn last_fixed(shape: &[Dim], path: &Path) -> Result<usize, BundleError> {
    shape
        .last()
        .and_then(Dim::fixed)
        .ok_or_else(|| BundleError::Mismatch {
            path: path.to_path_buf(),
            reason: "the last axis of a declared shape must be a fixed size".into(),
        })
}

/// Parses and checks the manifest on its own (everything that needs no graph).
pub fn parse_manifest(text: &[u8], path: &Path) -> Result<Manifest, BundleError> {
    let value: serde_json::Value =
        serde_json::from_slice(text).map_err(|e| BundleError::Manifest {
            path: path.into(),
            reason: e.to_string(),
        })?;
    let format = value.get("format").and_then(|v| v.as_str()).unwrap_or("");
    let version = value.get("version").and_then(|v| v.as_u64());
    if format != manifest::FORMAT {
        return Err(BundleError::Version {
            path: path.into(),
            what: format!("format '{format}'"),
        });
    }
    if version != Some(manifest::VERSION as u64) {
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

fn opt(v: Option<usize>) -> String {
    v.map_or("an unknown size".into(), |v| v.to_string())
}

fn join(dims: &[Dim]) -> String {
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
    Ok(())
}

/// Reads one graph and checks its declared input and output against the manifest.
fn load_graph(
    src: &Source,
    manifest: &Path,
    spec: &NetworkSpec,
    limits: &BundleLimits,
) -> Result<ModelProto, BundleError> {
    let path = src.describe(&spec.file);
    let bytes = src.read(&spec.file, limits.max_onnx_bytes)?;
    let proto = onnx_split::parse(&bytes).map_err(|e| BundleError::Mismatch {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    let graph = proto.graph.as_ref().ok_or_else(|| BundleError::Mismatch {
        path: path.clone(),
        reason: "the ONNX file holds no graph".into(),
    })?;
    let bad = |reason: String| BundleError::Mismatch {
        path: path.clone(),
        reason,
    };
    sizes::check_graph(graph, limits.max_tensor_elements).map_err(bad)?;
    let inputs: Vec<&pb::ValueInfoProto> = graph
        .input
        .iter()
        .filter(|i| !graph.initializer.iter().any(|t| t.name == i.name))
        .collect();
    let input = inputs
        .iter()
        .find(|i| i.name == spec.input)
        .ok_or_else(|| {
            bad(format!(
                "no input named '{}' (the graph's inputs: {}; named by {})",
                spec.input,
                inputs
                    .iter()
                    .map(|i| i.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                manifest.display()
            ))
        })?;
    let output = graph
        .output
        .iter()
        .find(|o| o.name == spec.output)
        .ok_or_else(|| {
            bad(format!(
                "no output named '{}' (the graph's outputs: {})",
                spec.output,
                graph
                    .output
                    .iter()
                    .map(|o| o.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?;
    for (what, vi, declared) in [
        ("input", *input, &spec.input_shape),
        ("output", output, &spec.output_shape),
    ] {
        if let Some(dims) = declared_dims(vi) {
            if dims.len() != declared.len() {
                return Err(bad(format!(
                    "{what} '{}' has rank {} in the graph but [{}] in the manifest",
                    vi.name,
                    dims.len(),
                    join(declared)
                )));
            }
            for (axis, (g, m)) in dims.iter().zip(declared).enumerate() {
                if let (Some(g), Some(m)) = (g, m.fixed()) {
                    if *g != m {
                        return Err(bad(format!(
                            "{what} '{}' axis {axis} is {g} in the graph but {m} in the manifest",
                            vi.name
                        )));
                    }
                }
            }
            // Refuse absurd declared sizes before anything is allocated from them.
            let total: u128 = dims.iter().map(|d| d.unwrap_or(1) as u128).product();
            if total > u128::from(limits.max_tensor_elements) {
                return Err(bad(format!(
                    "{what} '{}' declares {total} elements, more than the limit of {}",
                    vi.name, limits.max_tensor_elements
                )));
            }
        }
    }
    Ok(proto)
}

/// Fixed sizes (None for symbolic axes) of a value's declared tensor shape.
fn declared_dims(vi: &pb::ValueInfoProto) -> Option<Vec<Option<usize>>> {
    use pb::tensor_shape_proto::dimension::Value;
    let pb::type_proto::Value::TensorType(t) = vi.r#type.as_ref()?.value.as_ref()?;
    let shape = t.shape.as_ref()?;
    Some(
        shape
            .dim
            .iter()
            .map(|d| match &d.value {
                Some(Value::DimValue(v)) if *v >= 0 => Some(*v as usize),
                _ => None,
            })
            .collect(),
    )
}
