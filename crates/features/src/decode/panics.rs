//! Panics inside a decoder (Symphonia asserts on some damaged headers) caught and reported as
//! malformed audio, and kept out of standard error on request; a panic in the code the decoder
//! feeds is not the decoder's and goes on unwinding.

use crate::error::{FeatureError, Result};
use std::path::Path;

thread_local! {
    /// Whether this thread is inside [`catching_panics`] (its panics are caught and reported).
    static DECODING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `decode`, turning a panic into [`FeatureError::Malformed`] for `path`. A panic in the
/// sink it feeds ([`outside_decoder`]) is not the decoder's and goes on unwinding.
pub(super) fn catching_panics<T>(path: &Path, decode: impl FnOnce() -> Result<T>) -> Result<T> {
    let was = DECODING.replace(true);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode));
    let in_decoder = DECODING.replace(was);
    r.unwrap_or_else(|payload| {
        if !in_decoder {
            std::panic::resume_unwind(payload);
        }
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "an internal error".into());
        Err(FeatureError::Malformed {
            path: path.into(),
            reason: format!("the decoder cannot read it ({what})"),
        })
    })
}

/// Runs `f` (the sink's code) with the decoding mark off, so that its panics are its own.
pub(super) fn outside_decoder<T>(f: impl FnOnce() -> T) -> T {
    let was = DECODING.replace(false);
    let r = f();
    DECODING.set(was);
    r
}

/// Whether the current thread is decoding, so that a panic now is one
/// [`decode_file`](super::decode_file) catches and reports as an error (Symphonia asserts on some
/// damaged headers).
pub fn in_decoder() -> bool {
    DECODING.get()
}

/// Keeps the panics [`decode_file`](super::decode_file) catches out of standard error: wraps the
/// process's panic hook so that it stays silent for panics while decoding and runs as before for
/// every other. Call once at start-up (the CLI does).
pub fn silence_caught_decoder_panics() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !in_decoder() {
            previous(info);
        }
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_decoder_panic_becomes_a_malformed_audio_error() {
        let path = Path::new("x.mkv");
        let r: Result<()> = catching_panics(path, || panic!("TimeBase cannot have 0 denominator"));
        let msg = r.unwrap_err().to_string();
        assert_eq!(
            msg,
            "x.mkv: malformed audio: the decoder cannot read it (TimeBase cannot have 0 denominator)"
        );
        let r: Result<u8> = catching_panics(path, || panic!("{} channels", 3));
        assert!(r.unwrap_err().to_string().contains("(3 channels)"));
        assert_eq!(catching_panics(path, || Ok(5)).unwrap(), 5);
    }

    #[test]
    fn a_panic_in_the_sink_is_not_taken_for_the_decoders() {
        let outer = std::panic::catch_unwind(|| {
            let _: Result<()> = catching_panics(Path::new("x.mp3"), || {
                outside_decoder(|| panic!("a bug in the analysis"))
            });
        });
        let payload = outer.expect_err("the sink's panic goes on unwinding");
        assert_eq!(
            payload.downcast_ref::<&str>(),
            Some(&"a bug in the analysis")
        );
        assert!(!in_decoder());
    }

    #[test]
    fn the_decoding_flag_is_set_only_inside_and_cleared_after_a_panic() {
        assert!(!in_decoder());
        let inside = catching_panics(Path::new("x"), || Ok(in_decoder())).unwrap();
        assert!(inside);
        let _ = catching_panics(Path::new("x"), || -> Result<()> { panic!("boom") });
        assert!(!in_decoder());
    }
}
