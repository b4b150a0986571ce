//! Bytes → `bundle.json` parsing and validation (format, version, features, shapes, file names
//! confined to the bundle). Errors are fine; panics are not.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let _ = gesture_core::bundle::parse_manifest(data, Path::new("fuzz/bundle.json"));
});
