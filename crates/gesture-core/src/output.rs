//! Output files written atomically: into a temporary file in the target directory, renamed into
//! place only when complete, so an error or an interrupt never leaves a partial file.
//!
//! New files get the usual mode for new files (0666 less the process's umask, so 0644 under the
//! common umask 022); a file replaced with `force` keeps its own mode. Every temporary file being
//! written is registered, so a program's interrupt handler can remove them all with
//! [`remove_partial_files`] before it exits.

use std::collections::HashSet;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// What can go wrong while writing an output file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output exists and overwriting was not asked for.
    #[error("{} already exists (use --force to overwrite)", path.display())]
    Exists {
        /// The output.
        path: PathBuf,
    },
    /// The output's directory does not exist.
    #[error("output directory {} does not exist", dir.display())]
    NoDirectory {
        /// The missing directory.
        dir: PathBuf,
    },
    /// Another program created the output while it was being written.
    #[error("{} appeared while writing ({source}); use --force to overwrite", path.display())]
    Appeared {
        /// The output.
        path: PathBuf,
        /// What the rename said.
        source: std::io::Error,
    },
    /// No temporary file could be created beside the output.
    #[error("cannot create a temporary file in {}", dir.display())]
    TempFile {
        /// The output's directory.
        dir: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// Writing the content failed (the temporary file is removed).
    #[error("writing {}", path.display())]
    Write {
        /// The output.
        path: PathBuf,
        /// What failed: the writer's own error or the system's.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The finished file could not be moved into place.
    #[error("cannot move the finished file to {}", path.display())]
    Persist {
        /// The output.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
}

impl OutputError {
    /// Whether the error is about how the program was called (an output that exists, a missing
    /// directory) rather than about the data or the system.
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            Self::Exists { .. } | Self::NoDirectory { .. } | Self::Appeared { .. }
        )
    }
}

/// Temporary files being written right now.
static IN_PROGRESS: Mutex<Option<HashSet<PathBuf>>> = Mutex::new(None);

fn in_progress() -> MutexGuard<'static, Option<HashSet<PathBuf>>> {
    // A writer that panicked while holding the lock left a valid set behind.
    IN_PROGRESS.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes every temporary file still being written (for an interrupt handler that then exits).
pub fn remove_partial_files() {
    for path in in_progress().take().unwrap_or_default() {
        let _ = std::fs::remove_file(path);
    }
}

/// Keeps `path` in the set of files [`remove_partial_files`] removes while the guard lives.
struct Registered(PathBuf);

impl Registered {
    fn new(path: &Path) -> Registered {
        in_progress()
            .get_or_insert_with(HashSet::new)
            .insert(path.to_path_buf());
        Registered(path.to_path_buf())
    }
}

impl Drop for Registered {
    fn drop(&mut self) {
        if let Some(live) = in_progress().as_mut() {
            live.remove(&self.0);
        }
    }
}

/// Refuses to overwrite `path` unless `force`.
pub fn check_overwrite(path: &Path, force: bool) -> Result<(), OutputError> {
    if path.exists() && !force {
        return Err(OutputError::Exists {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// [`check_overwrite`], and that the directory `path` goes into exists.
pub fn check_output(path: &Path, force: bool) -> Result<(), OutputError> {
    check_overwrite(path, force)?;
    let dir = parent_dir(path);
    if !dir.is_dir() {
        return Err(OutputError::NoDirectory { dir });
    }
    Ok(())
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A new temporary file in `dir` (named `.gesture-partial-*`, ending in `suffix`), with the mode
/// of a new file.
fn partial_file(dir: &Path, suffix: &str) -> Result<tempfile::NamedTempFile, OutputError> {
    let mut b = tempfile::Builder::new();
    b.prefix(".gesture-partial-").suffix(suffix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // open(2) takes the umask off, as for any new file.
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir).map_err(|source| OutputError::TempFile {
        dir: dir.to_path_buf(),
        source,
    })
}

/// Moves the finished temporary file to `path`: over an existing file (keeping that file's
/// mode) with `force`, otherwise only if nothing appeared there meanwhile.
fn persist(tmp: tempfile::NamedTempFile, path: &Path, force: bool) -> Result<(), OutputError> {
    if force {
        if let Ok(meta) = std::fs::metadata(path) {
            std::fs::set_permissions(tmp.path(), meta.permissions()).map_err(|source| {
                OutputError::Persist {
                    path: path.to_path_buf(),
                    source,
                }
            })?;
        }
        tmp.persist(path).map_err(|e| OutputError::Persist {
            path: path.to_path_buf(),
            source: e.error,
        })?;
    } else {
        tmp.persist_noclobber(path)
            .map_err(|e| OutputError::Appeared {
                path: path.to_path_buf(),
                source: e.error,
            })?;
    }
    Ok(())
}

/// Writes `path` through `fill`, atomically: into a temporary file in the same directory
/// (removed on any error, even a panic), synced, then renamed into place. Without `force` an
/// existing file is refused, and the rename refuses to replace a file that appeared meanwhile.
pub fn write_atomic<E>(
    path: &Path,
    force: bool,
    fill: impl FnOnce(&mut BufWriter<&mut File>) -> Result<(), E>,
) -> Result<(), OutputError>
where
    E: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    check_overwrite(path, force)?;
    let failed = |source: Box<dyn std::error::Error + Send + Sync>| OutputError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = partial_file(&parent_dir(path), "")?;
    let _registered = Registered::new(tmp.path());
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        fill(&mut w).map_err(|e| failed(e.into()))?;
        w.flush().map_err(|e| failed(e.into()))?;
    }
    tmp.as_file().sync_all().map_err(|e| failed(e.into()))?;
    persist(tmp, path, force)
}

/// [`write_atomic`] of bytes already in memory.
pub fn write_bytes(path: &Path, bytes: &[u8], force: bool) -> Result<(), OutputError> {
    write_atomic(path, force, |w| w.write_all(bytes))
}

/// Like [`write_atomic`] for writers that need a path rather than a stream (a plotting
/// library): `draw` writes the temporary file at the path it is given, which keeps `path`'s
/// extension.
pub fn write_atomic_path<E>(
    path: &Path,
    force: bool,
    draw: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), OutputError>
where
    E: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    check_overwrite(path, force)?;
    let suffix = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = partial_file(&parent_dir(path), &suffix)?;
    let _registered = Registered::new(tmp.path());
    draw(tmp.path()).map_err(|e| OutputError::Write {
        path: path.to_path_buf(),
        source: e.into(),
    })?;
    persist(tmp, path, force)
}

/// Writes a float32 `.npy` table `[rows, columns]` atomically.
pub fn write_npy(path: &Path, data: &ndarray::Array2<f32>, force: bool) -> Result<(), OutputError> {
    use ndarray_npy::WriteNpyExt;
    write_atomic(path, force, |w| data.write_npy(w))
}

/// Writes a table as CSV atomically: a header row of `header`, then one line per row (the
/// shortest text that reads back as the same `f32`).
pub fn write_csv(
    path: &Path,
    header: &[String],
    data: &ndarray::Array2<f32>,
    force: bool,
) -> Result<(), OutputError> {
    write_atomic(path, force, |w| {
        crate::motion::csv::write_table(w, header, data.view())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_fill_leaves_nothing() {
        let dir = tempfile::tempdir().expect("dir");
        let out = dir.path().join("x.txt");
        let err = write_atomic(&out, false, |w| {
            w.write_all(b"half")?;
            Err::<(), _>(std::io::Error::other("refused"))
        })
        .expect_err("fails");
        assert!(matches!(err, OutputError::Write { .. }), "{err}");
        assert_eq!(std::fs::read_dir(dir.path()).expect("list").count(), 0);
        write_bytes(&out, b"one", false).expect("written");
        let again = write_bytes(&out, b"two", false).expect_err("exists");
        assert!(again.is_usage() && again.to_string().contains("already exists"));
        write_bytes(&out, b"two", true).expect("forced");
        assert_eq!(std::fs::read(&out).expect("read"), b"two");
    }

    #[cfg(unix)]
    #[test]
    fn forced_outputs_keep_their_mode() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().expect("dir");
        let out = dir.path().join("x.txt");
        std::fs::write(&out, b"old").expect("old");
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o640)).expect("chmod");
        write_bytes(&out, b"new", true).expect("forced");
        let mode = std::fs::metadata(&out).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode, 0o640);
    }
}
