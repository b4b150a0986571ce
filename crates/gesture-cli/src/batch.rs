//! The one batch runner of every command that takes several inputs: the inputs shared out over
//! `-j` workers, a progress bar for more than one, every failure reported as it happens and
//! named again in an "N of M inputs failed" summary. Exit code 0 when all succeeded, 1 when some
//! failed (the others were processed).
//!
//! The workers and the work inside each input (frames, feature blocks, network windows) share
//! one pool of `--threads` threads, so `-j` never multiplies the threads.

use anyhow::Result;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Runs `job(i)` for every input `i`, `jobs` at a time (at least one), on `pool`; returns the
/// exit code.
pub fn run(
    pool: &rayon::ThreadPool,
    inputs: &[PathBuf],
    jobs: usize,
    job: impl Fn(usize) -> Result<()> + Sync,
) -> Result<i32> {
    let failures = Mutex::new(Vec::<usize>::new());
    let progress = (inputs.len() > 1).then(|| crate::progress::bar(inputs.len() as u64));
    let next = AtomicUsize::new(0);
    pool.scope(|scope| {
        for _ in 0..jobs.clamp(1, inputs.len().max(1)) {
            scope.spawn(|_| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= inputs.len() {
                    break;
                }
                if let Err(e) = job(i) {
                    let msg = format!("error: {}", crate::usage::message(&e));
                    match &progress {
                        Some(p) => p.println(msg),
                        None => eprintln!("{msg}"),
                    }
                    failures.lock().unwrap_or_else(|e| e.into_inner()).push(i);
                }
                if let Some(p) = &progress {
                    p.inc(1);
                }
            });
        }
    });
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    let mut failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    failures.sort_unstable();
    if failures.is_empty() {
        if inputs.len() > 1 {
            eprintln!("{} files done", inputs.len());
        }
        return Ok(0);
    }
    let names: Vec<String> = failures
        .iter()
        .map(|&i| inputs[i].display().to_string())
        .collect();
    eprintln!(
        "{} of {} inputs failed: {}",
        failures.len(),
        inputs.len(),
        names.join(", ")
    );
    Ok(1)
}

/// Workers, or threads: the number asked for, else one per core.
pub fn jobs(asked: Option<usize>) -> usize {
    asked
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}
