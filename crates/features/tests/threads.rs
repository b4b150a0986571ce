//! Features are the same bit for bit whatever the number of threads in the pool they run in:
//! frames, feature blocks, pitch and intensity are shared out over the threads and put back in
//! order. Checked for the whole-signal path ([`Extractor`]) and the passes over a file
//! ([`extract_from`]), kept in memory or decoded afresh every pass, on real speech.

use gesture_features::bandfill::{BandFilled, DEFAULT_LEVEL_DB};
use gesture_features::resample::Resampled;
use gesture_features::source::Kept;
use gesture_features::{
    decode_file, extract_from, preset, AudioLimits, Extractor, Features, FileSource,
};
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    assert!(p.exists(), "{} is missing", p.display());
    p
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    gesture_features::parallel::pool(threads)
        .expect("a pool")
        .install(f)
}

#[test]
fn features_do_not_depend_on_the_number_of_threads() {
    // 16 kHz speech (resampled up for trinity-demo), 44.1 kHz speech (resampled down for the
    // paper's presets).
    for (file, names) in [
        (
            "speech/arctic/arctic_a0007.wav",
            &["trinity-demo", "all"][..],
        ),
        (
            "speech/trinity/audio3_20sec.wav",
            &["trinity-demo", "spectrogram+prosody"][..],
        ),
    ] {
        let audio = decode_file(data(file)).unwrap();
        for name in names {
            let config = preset(name).unwrap();
            let whole = |threads| {
                in_pool(threads, || {
                    Extractor::new(&config, audio.sample_rate)
                        .unwrap()
                        .extract(&audio)
                        .unwrap()
                })
            };
            let passes = |threads, memory| -> Features {
                in_pool(threads, || {
                    let mut src =
                        FileSource::new(data(file), &AudioLimits::DEFAULT).with_memory(memory);
                    extract_from(&mut src, &config).unwrap().0
                })
            };
            let one = whole(1);
            assert!(one.frames() > 50, "{file}, {name}");
            for threads in [2, 3, 8] {
                assert_eq!(whole(threads), one, "{file}, {name}, {threads} threads");
            }
            for (threads, memory) in [(1, 0), (3, 0), (1, usize::MAX), (3, usize::MAX)] {
                assert_eq!(
                    passes(threads, memory),
                    one,
                    "{file}, {name}, in passes on {threads} threads, memory {memory}"
                );
            }
            println!(
                "{file}, {name}: {} frames, the same on 1 to 8 threads",
                one.frames()
            );
        }
    }
}

#[test]
fn a_kept_stage_runs_the_stages_before_it_once_for_a_short_file_and_every_pass_for_a_long_one() {
    // The model's path: 16 kHz speech resampled to 44.1 kHz, its RMS measured (and its samples
    // counted) on one pass and the floor added on the analysis's one pass after it.
    let file = data("speech/arctic/arctic_a0007.wav");
    let config = preset("trinity-demo").unwrap();
    let run = |memory: usize| {
        let src = FileSource::new(&file, &AudioLimits::DEFAULT).with_memory(memory);
        let mut filled =
            BandFilled::new(Kept::new(Resampled::new(src, 44_100)), DEFAULT_LEVEL_DB).unwrap();
        assert!(filled.fills());
        let features = extract_from(&mut filled, &config).unwrap().0;
        let kept = filled.inner();
        (
            features,
            kept.inner_passes(),
            kept.inner().inner().decodes(),
        )
    };
    let (short, resampled, decoded) = run(FileSource::DEFAULT_MEMORY);
    assert_eq!(
        (resampled, decoded),
        (1, 1),
        "a short file is decoded and resampled once"
    );
    let (long, resampled, decoded) = run(0);
    assert_eq!(
        (resampled, decoded),
        (2, 2),
        "a file not kept is read on every pass"
    );
    assert_eq!(short, long);
}
