//! The motion file formats by name and extension, and saving a motion atomically.

use super::bvh::ToBvhError;
use super::{npy, Motion};
use crate::output::{check_overwrite, write_atomic, OutputError};
use std::path::{Path, PathBuf};

/// A motion file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Format {
    /// Animated BVH on the motion's skeleton ([`super::bvh`]).
    Bvh,
    /// float32 `.npy` `[frames, joints·3]` and a JSON sidecar ([`super::npy`]).
    Npy,
    /// CSV with a header `Joint_x,Joint_y,Joint_z,…` ([`super::csv`]).
    Csv,
    /// One JSON document: fps, joints with parents, frames ([`super::json`]).
    Json,
}

impl Format {
    /// Every format, in the order help texts list them.
    pub const ALL: [Format; 4] = [Format::Bvh, Format::Npy, Format::Csv, Format::Json];

    /// The format's name, which is also its file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Bvh => "bvh",
            Format::Npy => "npy",
            Format::Csv => "csv",
            Format::Json => "json",
        }
    }

    /// The format a file name's extension names (any case), if any.
    pub fn from_path(path: &Path) -> Option<Format> {
        path.extension()?.to_str()?.parse().ok()
    }

    /// The files writing `path` in this format creates: the file, and for `.npy` its sidecar.
    pub fn outputs(self, path: &Path) -> Result<Vec<PathBuf>, SaveError> {
        let mut out = vec![path.to_path_buf()];
        if self == Format::Npy {
            let side = npy::sidecar_path(path);
            if side == path {
                return Err(SaveError::SidecarName {
                    path: path.to_path_buf(),
                });
            }
            out.push(side);
        }
        Ok(out)
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.extension())
    }
}

impl std::str::FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Format, String> {
        let lower = s.to_ascii_lowercase();
        Format::ALL
            .into_iter()
            .find(|f| f.extension() == lower)
            .ok_or_else(|| format!("unknown motion format '{s}' (bvh, npy, csv or json)"))
    }
}

/// Why a motion could not be saved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SaveError {
    /// Creating or writing a file failed, or an output exists.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// An `.npy` named `.json` would be overwritten by its own sidecar.
    #[error("{}: an .npy output cannot be named .json (its sidecar takes that name)", path.display())]
    SidecarName {
        /// The output.
        path: PathBuf,
    },
    /// A capture table (positions, perhaps velocities) named other than `.npy`, the one format
    /// it is written in.
    #[error("{}: a capture's table is written as .npy: give the output that extension (a BVH of it is written separately)", path.display())]
    NotNpy {
        /// The output.
        path: PathBuf,
    },
    /// The extension names no motion format and none was given.
    #[error("{}: the extension names no motion format (bvh, npy, csv or json)", path.display())]
    UnknownFormat {
        /// The output.
        path: PathBuf,
    },
    /// The motion cannot be written as BVH.
    #[error(transparent)]
    Bvh(#[from] ToBvhError),
    /// The BVH text could not be formatted.
    #[error(transparent)]
    BvhText(#[from] crate::bvh::BvhError),
}

impl SaveError {
    /// Whether the error is about how the program was called (an output that exists, a name
    /// that cannot be used) rather than about the motion or the system.
    pub fn is_usage(&self) -> bool {
        match self {
            SaveError::Output(e) => e.is_usage(),
            SaveError::SidecarName { .. }
            | SaveError::UnknownFormat { .. }
            | SaveError::NotNpy { .. } => true,
            _ => false,
        }
    }
}

/// See [`Motion::save`].
pub(crate) fn save(
    motion: &Motion,
    path: &Path,
    format: Option<Format>,
    force: bool,
) -> Result<(), SaveError> {
    let format = match format.or_else(|| Format::from_path(path)) {
        Some(f) => f,
        None => {
            return Err(SaveError::UnknownFormat {
                path: path.to_path_buf(),
            })
        }
    };
    let outputs = format.outputs(path)?;
    for o in &outputs {
        check_overwrite(o, force)?;
    }
    match format {
        Format::Npy => {
            write_atomic(path, force, |w| npy::write_table(motion, w))?;
            let side = npy::sidecar(motion).to_json();
            write_atomic(&outputs[1], force, |w| {
                std::io::Write::write_all(w, side.as_bytes())
            })?;
        }
        Format::Csv => write_atomic(path, force, |w| super::csv::write(motion, w))?,
        Format::Json => write_atomic(path, force, |w| super::json::write(motion, w))?,
        Format::Bvh => {
            let bvh = super::bvh::to_bvh(motion)?;
            // A frame at a time into the temporary file (removed if the motion is refused).
            write_atomic(path, force, |w| crate::bvh::write_to(&bvh, w))?;
        }
    }
    Ok(())
}
