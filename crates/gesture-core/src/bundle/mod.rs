//! Model bundles (docs/bundle-format.md): `bundle.json` plus ONNX graphs, validated once at
//! load time into a runnable model. A bundle is read from a directory or from files compiled
//! into the binary (the default model).

pub mod manifest;
mod networks;
mod sizes;

use crate::network::{join_if, Dense, NetworkError, SpeechNet};
use crate::onnx_split::{self, GruOutput};
use manifest::join;
pub use manifest::{
    parse_manifest, Affine, Dim, JointSpec, Manifest, MotionLayout, NetworkSpec, System,
};
use networks::{Networks, Prepared};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tract_onnx::pb::{self, ModelProto};

/// Largest ONNX file a bundle may hold by default (bytes); bigger files are refused before
/// reading.
pub(crate) const MAX_ONNX_BYTES: u64 = 512 << 20;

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
#[derive(Clone)]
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

/// A loaded, validated bundle, ready to run. Immutable: its parts are read through accessors,
/// so nothing can change a manifest or a network after validation, and one bundle serves many
/// threads.
pub struct Bundle {
    manifest: Manifest,
    networks: Prepared,
    origin: String,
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
    /// The validated manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The speech network (SpeechE, or the whole Aud2Pose / Aud2Motion network). The built-in
    /// model's networks may still be in preparation on another thread: this waits for them.
    pub(crate) fn speech(&self) -> Result<&SpeechNet, Arc<BundleError>> {
        Ok(&self.networks.get()?.speech)
    }

    /// The motion decoder MotionD (aud2repr2pose only); waits as [`Bundle::speech`] does.
    pub(crate) fn decoder(&self) -> Result<Option<&Dense>, Arc<BundleError>> {
        Ok(self.networks.get()?.decoder.as_ref())
    }

    /// Whether the networks were handed to a thread of their own at load.
    #[cfg(test)]
    pub(crate) fn prepared_later(&self) -> bool {
        matches!(self.networks, Prepared::Later { .. })
    }

    /// Where the bundle was loaded from: its directory, or `built-in model` (for messages).
    pub fn origin(&self) -> &str {
        &self.origin
    }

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
    ///
    /// Its manifest is read and checked here. Its networks, when it is called in a pool of more
    /// than one thread, are prepared on a thread of their own while the caller goes on (to the
    /// features of its first input, which do not need them); the first use of a network waits
    /// for them. Compiled in, their graphs were checked when the program was built, so an error
    /// there (met at that first use) means a damaged build. With one thread, or outside a pool,
    /// they are prepared here.
    pub fn from_embedded(
        files: &'static [(&'static str, &'static [u8])],
    ) -> Result<Self, BundleError> {
        let src = Source::Embedded(files);
        let (mpath, manifest) = read_manifest(&src)?;
        let limits = BundleLimits::DEFAULT;
        // Only in a pool of more than one thread (asked outside a pool, rayon would start its
        // global one).
        let in_a_pool = rayon::current_thread_index().is_some();
        let networks = if in_a_pool && rayon::current_num_threads() > 1 {
            let (manifest, path) = (manifest.clone(), mpath.clone());
            let make = move || prepare(&src, &mpath, &manifest, &limits, false);
            Prepared::on_a_thread(make, path)?
        } else {
            Prepared::Ready(prepare(&src, &mpath, &manifest, &limits, true)?)
        };
        Ok(Self {
            manifest,
            networks,
            origin: "built-in model".into(),
        })
    }

    fn from_source(
        src: Source,
        origin: String,
        limits: &BundleLimits,
    ) -> Result<Self, BundleError> {
        let (mpath, manifest) = read_manifest(&src)?;
        let networks = Prepared::Ready(prepare(&src, &mpath, &manifest, limits, true)?);
        Ok(Self {
            manifest,
            networks,
            origin,
        })
    }
}

/// The bundle's manifest, read and checked, and its path (for messages).
fn read_manifest(src: &Source) -> Result<(PathBuf, Manifest), BundleError> {
    let mpath = src.describe("bundle.json");
    let text = src.read("bundle.json", 64 << 20)?;
    let manifest = parse_manifest(&text, &mpath)?;
    Ok((mpath, manifest))
}

/// The manifest's networks, read from `src`, checked and prepared: the two graphs, and the
/// speech network's two plans, side by side on the pool in scope when `side_by_side` (most of a
/// load is tract's optimiser); the speech network's errors are reported first.
fn prepare(
    src: &Source,
    mpath: &Path,
    manifest: &Manifest,
    limits: &BundleLimits,
    side_by_side: bool,
) -> Result<Networks, BundleError> {
    let (speech, decoder) = join_if(
        side_by_side,
        || speech_net(src, mpath, manifest, limits, side_by_side),
        || match &manifest.networks.motion_decoder {
            Some(spec) => {
                let proto = load_graph(src, mpath, spec, limits)?;
                let p = src.describe(&spec.file);
                let (i, o) = (
                    last_fixed(&spec.input_shape, &p)?,
                    last_fixed(&spec.output_shape, &p)?,
                );
                Dense::new(&proto, i, o)
                    .map(Some)
                    .map_err(|source| BundleError::Network { path: p, source })
            }
            None => Ok(None),
        },
    );
    Ok(Networks {
        speech: speech?,
        decoder: decoder?,
    })
}

/// The manifest's speech network, read from `src` and checked against the manifest.
fn speech_net(
    src: &Source,
    mpath: &Path,
    manifest: &Manifest,
    limits: &BundleLimits,
    side_by_side: bool,
) -> Result<SpeechNet, BundleError> {
    let speech_spec = &manifest.networks.speech;
    let speech_proto = load_graph(src, mpath, speech_spec, limits)?;
    let spath = src.describe(&speech_spec.file);
    let d = manifest.features.dims();
    let k_speech = last_fixed(&speech_spec.output_shape, &spath)?;
    let speech = SpeechNet::new(&speech_proto, d, k_speech, side_by_side).map_err(|source| {
        BundleError::Network {
            path: spath.clone(),
            source,
        }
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
    Ok(speech)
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
