//! Reading the sets of an evaluation: directories expanded into their `.npy` / `.bvh` files,
//! each read with [`Motion::load`].

use super::EvalError;
use crate::motion::read::LoadOptions;
use crate::Motion;
use std::path::PathBuf;

/// Expands directories into their `.npy` / `.bvh` files (sorted); files are kept as given.
pub(crate) fn collect_inputs(paths: &[PathBuf]) -> Result<Vec<PathBuf>, EvalError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let entries = std::fs::read_dir(p).map_err(|source| EvalError::Io {
                path: p.clone(),
                source,
            })?;
            let mut found = Vec::new();
            for entry in entries {
                let entry = entry.map_err(|source| EvalError::Io {
                    path: p.clone(),
                    source,
                })?;
                let path = entry.path();
                let ext = path
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase);
                if path.is_file() && matches!(ext.as_deref(), Some("npy") | Some("bvh")) {
                    found.push(path);
                }
            }
            if found.is_empty() {
                return Err(EvalError::NoInputs { path: p.clone() });
            }
            found.sort();
            out.extend(found);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            return Err(EvalError::MissingPath { path: p.clone() });
        }
    }
    Ok(out)
}

/// Loads every motion of a set (directories expanded) with [`Motion::load`], each named for its
/// file's stem (the pairing key); two files with one stem are an error. An evaluation wants
/// every set at one rate: give `options.bvh_fps` as `Some(options.default_fps)`.
pub fn load_set(paths: &[PathBuf], options: &LoadOptions) -> Result<Vec<Motion>, EvalError> {
    let files = collect_inputs(paths)?;
    let mut set: Vec<Motion> = Vec::with_capacity(files.len());
    for f in &files {
        let motion = Motion::load(f, options)?;
        if let Some(prev) = set.iter().find(|m| m.name() == motion.name()) {
            return Err(EvalError::DuplicateName {
                name: motion.name().unwrap_or_default().to_string(),
                first: prev.describe().into(),
                second: f.clone(),
            });
        }
        set.push(motion);
    }
    Ok(set)
}

/// The name of a set given as `paths` (the `index`-th set) when none is given: its directory's
/// name (or the parent directory of its first file), else `system N`.
pub fn set_name(paths: &[PathBuf], index: usize) -> String {
    let dir = match paths {
        [one] if one.is_dir() => Some(one.as_path()),
        _ => paths.first().and_then(|p| p.parent()),
    };
    dir.and_then(std::path::Path::file_name)
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| format!("system {}", index + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_name_motions_for_their_files_and_refuse_two_of_one_name() {
        let dir = tempfile::tempdir().expect("dir");
        let m = Motion::new(ndarray::Array2::zeros((4, 6)), 20.0).expect("motion");
        m.save(dir.path().join("take.npy"), None, false)
            .expect("npy");
        m.save(dir.path().join("other.npy"), None, false)
            .expect("npy");
        let set = load_set(&[dir.path().to_path_buf()], &LoadOptions::default()).expect("set");
        let names: Vec<_> = set.iter().map(|m| m.name()).collect();
        assert_eq!(
            names,
            [Some("other"), Some("take")],
            "sorted, named for their stems"
        );
        let twice = [dir.path().join("take.npy"), dir.path().join("take.npy")];
        let e = load_set(&twice, &LoadOptions::default()).expect_err("one name twice");
        assert!(
            matches!(e, EvalError::DuplicateName { .. }) && e.is_usage(),
            "{e}"
        );
        let missing = [dir.path().join("none.npy")];
        let e = load_set(&missing, &LoadOptions::default()).expect_err("missing");
        assert!(matches!(e, EvalError::MissingPath { .. }), "{e}");
    }
}
