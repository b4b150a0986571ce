//! The allocator and when it hands freed memory back to the system.
//!
//! mimalloc instead of the system allocator: eval and generate allocate many multi-megabyte
//! arrays, which glibc maps fresh (and the kernel zero-fills) each time. Freed memory is handed
//! back at once by default, so that the long passes over an hour of speech keep a low peak, and
//! after [`SHORT_INPUT_DELAY_MS`] for short inputs, which are worth the memory it keeps.
//! A `MIMALLOC_PURGE_DELAY` in the environment wins over both.

use std::path::{Path, PathBuf};

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc's `mi_option_purge_delay` (position 15 of `mi_option_t` in its v2 and v3 headers).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Inputs of at most this many bytes are short: a 16-bit recording of the samples a pass keeps
/// in memory ([`gesture_features::source::KEPT_SAMPLES`]), i.e. 17 minutes of 16 kHz mono.
const SHORT_INPUT_BYTES: u64 = 2 * gesture_features::source::KEPT_SAMPLES as u64;

/// How long freed memory stays with the process for short inputs, in milliseconds.
///
/// Each stage of a generation (model load, features, networks, BVH) frees the last one's
/// arrays, and memory handed back at once is faulted in and zero-filled again by the next:
/// 4 400 page faults for the 62 s BEAT recording, 1 300 with 50 ms. On the project's machine
/// (2026-12-24, fast host, 21 alternating runs) `generate` on BEAT took wall best 346 → 311 ms,
/// median 417 → 396 ms, CPU best 571 → 516 ms; an hour of speech (a long input, left at 0)
/// would peak at 226–245 MiB instead of 212–221 MiB for no measurable gain.
const SHORT_INPUT_DELAY_MS: std::ffi::c_long = 50;

/// Hands freed memory back to the system at once (the process default, for long inputs and
/// the server), unless the user set `MIMALLOC_PURGE_DELAY`, which mimalloc has read.
pub fn purge_at_once() {
    set_purge_delay(0);
}

/// Keeps freed memory [`SHORT_INPUT_DELAY_MS`] when every input is short ([`all_short`]);
/// leaves the setting alone otherwise.
pub fn keep_briefly_for_short(inputs: &[PathBuf]) {
    if all_short(inputs) {
        set_purge_delay(SHORT_INPUT_DELAY_MS);
    }
}

/// Whether every input, each file given and each file in a directory given, has at most
/// [`SHORT_INPUT_BYTES`] (one that cannot be read counts as short: its error comes later).
fn all_short(inputs: &[PathBuf]) -> bool {
    let size = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len());
    inputs.iter().all(|p| match std::fs::read_dir(p) {
        Ok(mut entries) => entries.all(|e| e.map_or(0, |e| size(&e.path())) <= SHORT_INPUT_BYTES),
        Err(_) => size(p) <= SHORT_INPUT_BYTES,
    })
}

fn set_purge_delay(ms: std::ffi::c_long) {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_some() {
        return; // the user's own setting
    }
    // SAFETY: sets a plain integer option; mimalloc allows it at any time.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, ms) };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_are_short_up_to_a_kept_recording_of_16_bits() {
        let dir = std::env::temp_dir().join(format!("gesture-memory-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a temporary directory");
        let file = |name: &str, len: u64| {
            let p = dir.join(name);
            let f = std::fs::File::create(&p).expect("a file");
            f.set_len(len).expect("its length"); // sparse: no disk used
            p
        };
        let small = file("small.wav", 1_000_000);
        let edge = file("edge.wav", SHORT_INPUT_BYTES);
        assert!(all_short(&[small.clone(), edge.clone()]));
        assert!(all_short(&[dir.join("missing.wav")]));
        let sub = dir.join("long");
        std::fs::create_dir(&sub).expect("a directory");
        let big = sub.join("hour.wav");
        std::fs::File::create(&big)
            .and_then(|f| f.set_len(SHORT_INPUT_BYTES + 1))
            .expect("a long file");
        assert!(!all_short(&[small.clone(), big]));
        assert!(!all_short(&[small, sub]), "a directory holding a long file");
        assert!(all_short(&[edge]));
        std::fs::remove_dir_all(&dir).expect("the temporary directory removed");
    }
}
