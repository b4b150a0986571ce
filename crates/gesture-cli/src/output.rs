//! Output files written atomically: into a temporary file in the target directory, renamed into
//! place only when complete, so an error or an interrupt never leaves a partial file.

use anyhow::{bail, Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Refuses to overwrite `path` unless `force`.
pub fn check_overwrite(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!(
            "{} already exists (use --force to overwrite)",
            path.display()
        );
    }
    Ok(())
}

/// Writes `path` through `fill`, atomically; refuses to overwrite unless `force`.
pub fn write_atomic(
    path: &Path,
    force: bool,
    fill: impl FnOnce(&mut BufWriter<File>) -> Result<()>,
) -> Result<()> {
    check_overwrite(path, force)?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.partial-{}", std::process::id()));
    let result = (|| -> Result<()> {
        let file =
            File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot move the finished file to {}", path.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {}", path.display()))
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
