//! Bytes → a file → the audio decoder (content-detected: WAV through hound, the rest through
//! Symphonia). A decoded signal must be non-empty and finite; nothing may panic (a panic inside
//! Symphonia must be caught and become an error); features read in passes over the file equal
//! those of the decoded signal.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::io::Write;

static QUIET: std::sync::Once = std::sync::Once::new();

fuzz_target!(|data: &[u8]| {
    // Panics inside Symphonia are caught by decode_file and reported as errors (as in the CLI);
    // every other panic still reaches libFuzzer's hook.
    QUIET.call_once(gesture_features::decode::silence_caught_decoder_panics);
    let mut file = tempfile::NamedTempFile::new().expect("temporary file");
    file.write_all(data).expect("write");
    file.flush().expect("flush");
    if let Ok(audio) = gesture_features::decode_file(file.path()) {
        assert!(!audio.samples.is_empty());
        assert!(audio.samples.iter().all(|s| s.is_finite()));
        assert!(audio.sample_rate > 0);
        // Short clips at speech rates: the features in passes over the file (decoded afresh
        // each pass) equal the features of the decoded signal, or fail the same way.
        if audio.duration() < 2.0 && audio.sample_rate >= 4000 {
            let config = gesture_features::preset("mfcc+prosody").expect("a preset");
            let whole = gesture_features::extract(&audio, &config);
            let mut source = gesture_features::FileSource::new(
                file.path(),
                &gesture_features::AudioLimits::DEFAULT,
            )
            .with_memory(0);
            let passes = gesture_features::extract_from(&mut source, &config).map(|(f, _)| f);
            match (whole, passes) {
                (Ok(a), Ok(b)) => assert_eq!(a, b),
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                (a, b) => panic!("whole {a:?} but passes {b:?}"),
            }
        }
    }
});
