//! Output files written atomically: into a temporary file in the target directory, renamed into
//! place only when complete, so an error or an interrupt never leaves a partial file.
//!
//! Interrupts (Ctrl-C, SIGTERM): [`remove_partial_files_on_interrupt`] installs a handler that
//! deletes every temporary file still being written and exits with status 130, so a stopped
//! batch leaves its finished outputs and nothing else.

use anyhow::{Context, Result};
use std::collections::HashSet;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// Temporary files being written right now.
static IN_PROGRESS: Mutex<Option<HashSet<PathBuf>>> = Mutex::new(None);

fn in_progress() -> MutexGuard<'static, Option<HashSet<PathBuf>>> {
    // A writer that panicked while holding the lock left a valid set behind.
    IN_PROGRESS.lock().unwrap_or_else(|e| e.into_inner())
}

/// Installs the interrupt handler (once, at start-up). A failure to install it is reported and
/// otherwise ignored: the outputs are still atomic, only a temporary file may be left.
pub fn remove_partial_files_on_interrupt() {
    let installed = ctrlc::set_handler(|| {
        let mut live = in_progress();
        for path in live.take().unwrap_or_default() {
            let _ = std::fs::remove_file(path);
        }
        eprintln!("interrupted: finished outputs kept, partial ones removed");
        std::process::exit(130);
    });
    if let Err(e) = installed {
        eprintln!("warning: cannot handle Ctrl-C ({e}); an interrupt may leave a temporary file");
    }
}

/// Writes `text` to standard output. A reader that went away (`gesture-cli … | head`) is not an
/// error: the rest of the command (files it writes) goes on; other write errors are reported.
pub fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).context("writing to standard output")
        }
        _ => Ok(()),
    }
}

/// Keeps `path` in the set of files an interrupt removes while the guard lives.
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
pub fn check_overwrite(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        return Err(crate::usage::usage(format!(
            "{} already exists (use --force to overwrite)",
            path.display()
        )));
    }
    Ok(())
}

/// Writes `path` through `fill`, atomically: into a temporary file in the same directory
/// (removed on any error, even a panic), synced, then renamed into place. Without `force` the
/// rename refuses to replace a file that appeared meanwhile.
pub fn write_atomic(
    path: &Path,
    force: bool,
    fill: impl FnOnce(&mut BufWriter<&mut File>) -> Result<()>,
) -> Result<()> {
    check_overwrite(path, force)?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp = partial_file(&dir, "")?;
    let _registered = Registered::new(tmp.path());
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        fill(&mut w).with_context(|| format!("writing {}", path.display()))?;
        w.flush()
            .with_context(|| format!("writing {}", path.display()))?;
    }
    tmp.as_file()
        .sync_all()
        .with_context(|| format!("writing {}", path.display()))?;
    if force {
        tmp.persist(path)
            .map_err(|e| anyhow::Error::new(e.error))
            .with_context(|| format!("cannot move the finished file to {}", path.display()))?;
    } else {
        tmp.persist_noclobber(path).map_err(|e| {
            crate::usage::usage(format!(
                "{} appeared while writing ({}); use --force to overwrite",
                path.display(),
                e.error
            ))
        })?;
    }
    Ok(())
}

/// A new temporary file in `dir` (named `.gesture-partial-*`, ending in `suffix`).
fn partial_file(dir: &Path, suffix: &str) -> Result<tempfile::NamedTempFile> {
    tempfile::Builder::new()
        .prefix(".gesture-partial-")
        .suffix(suffix)
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))
}

/// Like [`write_atomic`] for writers that need a path rather than a stream (plotters): `draw`
/// writes the temporary file at the path it is given, which keeps `path`'s extension.
pub fn write_atomic_path(
    path: &Path,
    force: bool,
    draw: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    check_overwrite(path, force)?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let suffix = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = partial_file(&dir, &suffix)?;
    let _registered = Registered::new(tmp.path());
    draw(tmp.path()).with_context(|| format!("writing {}", path.display()))?;
    let persisted = if force {
        tmp.persist(path).map(|_| ())
    } else {
        tmp.persist_noclobber(path).map(|_| ())
    };
    persisted
        .map_err(|e| anyhow::Error::new(e.error))
        .with_context(|| format!("cannot move the finished file to {}", path.display()))
}

/// Writes a float32 `.npy` file.
pub fn write_npy(path: &Path, data: &ndarray::Array2<f32>, force: bool) -> Result<()> {
    use ndarray_npy::WriteNpyExt;
    write_atomic(path, force, |w| data.write_npy(w).map_err(Into::into))
}

/// Writes a CSV file with a header row.
pub fn write_csv(
    path: &Path,
    header: &[String],
    data: &ndarray::Array2<f32>,
    force: bool,
) -> Result<()> {
    write_atomic(path, force, |w| {
        writeln!(w, "{}", header.join(","))?;
        for row in data.rows() {
            let line: Vec<String> = row.iter().map(|v| v.to_string()).collect();
            writeln!(w, "{}", line.join(","))?;
        }
        Ok(())
    })
}
