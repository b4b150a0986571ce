//! Output files written atomically: into a temporary file in the target directory, renamed into
//! place only when complete, so an error or an interrupt never leaves a partial file.

use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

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
    let mut tmp = tempfile::Builder::new()
        .prefix(".gesture-partial-")
        .tempfile_in(&dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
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
