//! Output files: the library writes them atomically ([`gesture_core::output`]); this module
//! installs the interrupt handler that removes partial files, writes to standard output, and
//! turns the library's results into the binary's `anyhow` errors.
//!
//! Interrupts (Ctrl-C, SIGTERM): [`remove_partial_files_on_interrupt`] installs a handler that
//! deletes every temporary file still being written and exits with status 130, so a stopped
//! batch leaves its finished outputs and nothing else.

use anyhow::{Context, Result};
use gesture_core::output as core_output;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Installs the interrupt handler (once, at start-up). A failure to install it is reported and
/// otherwise ignored: the outputs are still atomic, only a temporary file may be left.
pub fn remove_partial_files_on_interrupt() {
    let installed = ctrlc::set_handler(|| {
        core_output::remove_partial_files();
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

/// Refuses to overwrite `path` unless `force`.
pub fn check_overwrite(path: &Path, force: bool) -> Result<()> {
    Ok(core_output::check_overwrite(path, force)?)
}

/// [`gesture_core::output::write_atomic`] with a filler that returns `anyhow` errors.
pub fn write_atomic(
    path: &Path,
    force: bool,
    fill: impl FnOnce(&mut BufWriter<&mut File>) -> Result<()>,
) -> Result<()> {
    Ok(core_output::write_atomic(path, force, fill)?)
}

/// [`gesture_core::output::write_atomic_path`] with a drawer that returns `anyhow` errors.
pub fn write_atomic_path(
    path: &Path,
    force: bool,
    draw: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    Ok(core_output::write_atomic_path(path, force, draw)?)
}
