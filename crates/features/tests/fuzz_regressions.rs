//! Inputs the fuzzer (fuzz/, scripts/fuzz.sh) found, kept so they stay fixed.

use std::path::Path;

fn regressions(kind: &str) -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions")
        .join(kind);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "no regression inputs in {}",
        dir.display()
    );
    files
}

#[test]
fn wav_declaring_more_data_than_the_file_holds_is_truncated_not_allocated() {
    // 212 bytes whose data chunk declares 1.75 G frames: decoding reserved 7 GB before the fix.
    let path = regressions("audio")
        .into_iter()
        .find(|p| p.ends_with("wav-declares-7gb-of-data.wav"))
        .expect("the regression input");
    let err = gesture_features::decode_file(&path).expect_err("a truncated file");
    let msg = err.to_string();
    assert!(
        msg.contains("truncated") && msg.contains("wav-declares-7gb-of-data.wav"),
        "{msg}"
    );
}

#[test]
fn every_audio_regression_gives_a_result_or_an_error() {
    for path in regressions("audio") {
        if let Ok(audio) = gesture_features::decode_file(&path) {
            assert!(
                audio.samples.iter().all(|s| s.is_finite()),
                "{}",
                path.display()
            );
        }
    }
}

#[test]
fn flac_comment_declaring_more_than_its_block_is_refused_before_symphonia_allocates_it() {
    // 287 bytes whose Vorbis comment declares a 4 GB field: Symphonia allocated it before the
    // pre-check of the metadata blocks.
    let path = regressions("audio")
        .into_iter()
        .find(|p| p.ends_with("flac-comment-declares-4gb.flac"))
        .expect("the regression input");
    let msg = gesture_features::decode_file(&path)
        .expect_err("a damaged file")
        .to_string();
    println!("{msg}");
    assert!(
        msg.contains("flac-comment-declares-4gb.flac") && msg.contains("FLAC metadata block"),
        "{msg}"
    );
}

#[test]
fn wav_with_a_zero_sample_rate_that_hound_declines_is_an_error() {
    // Found by the audio fuzz target: hound declined the header, Symphonia asserted on the 0 Hz
    // rate (TimeBase::new panics).
    let path = regressions("audio")
        .into_iter()
        .find(|p| p.ends_with("wav-rate-zero-symphonia-panics.wav"))
        .expect("the regression input");
    let msg = gesture_features::decode_file(&path)
        .expect_err("a damaged file")
        .to_string();
    assert!(msg.contains("sample rate of 0 Hz"), "{msg}");
}
