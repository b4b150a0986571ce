//! Analysing a long recording piece by piece gives exactly the rows of analysing it whole: the
//! ground work for feature extraction whose memory does not grow with the recording.

use gesture_features::config::FeatureBlock;
use gesture_features::mfcc::MfccPlan;
use gesture_features::presets::{paper_mfcc, trinity_mfcc};
use gesture_features::{decode_file, resample::resample};
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    assert!(p.exists(), "{} is missing", p.display());
    p
}

#[test]
fn mfcc_in_pieces_equals_mfcc_of_the_whole() {
    let speech = decode_file(data("paired/zeggs/067_Speech_2_x_1_0.wav")).unwrap();
    for (block, rate) in [(paper_mfcc(), 16_000), (trinity_mfcc(), 44_100)] {
        let FeatureBlock::Mfcc(config) = block else {
            unreachable!("MFCC presets")
        };
        let audio = resample(&speech, rate).unwrap();
        let x = &audio.samples;
        let n = x.len();
        let plan = MfccPlan::new(&config, rate).unwrap();
        let whole = plan.compute(x);
        let frames = whole.nrows();
        // Pieces of uneven lengths, each given only the samples its frames read.
        let mut f0 = 0;
        let mut piece = 0;
        for len in [1usize, 7, 333, 1000, 2049].iter().cycle() {
            if f0 >= frames {
                break;
            }
            let f1 = (f0 + len).min(frames);
            let lo = plan.support(f0, n).start;
            let hi = plan.support(f1 - 1, n).end;
            let part = plan.compute_range(&x[lo..hi], lo, n, f0..f1);
            assert_eq!(
                part,
                whole.slice(ndarray::s![f0..f1, ..]),
                "frames {f0}..{f1}"
            );
            f0 = f1;
            piece += 1;
        }
        println!("{rate} Hz: {frames} frames in {piece} pieces, bit-identical");
    }
}

#[test]
fn intensity_in_pieces_equals_intensity_of_the_whole() {
    use gesture_features::intensity::{intensity_track, IntensityConfig, IntensityPlan};
    let speech = decode_file(data("paired/zeggs/067_Speech_2_x_1_0.wav")).unwrap();
    for rate in [16_000, 44_100] {
        let audio = resample(&speech, rate).unwrap();
        let x = &audio.samples;
        let (fs, dt, config) = (f64::from(rate), 0.005, IntensityConfig::default());
        let whole = intensity_track(x, fs, dt, &config).unwrap();
        let plan = IntensityPlan::new(x.len(), fs, dt, &config).unwrap();
        assert_eq!(plan.frames(), whole.db.len());
        let mut db = Vec::new();
        let mut f0 = 0;
        for len in [1usize, 13, 500, 4001].iter().cycle() {
            if f0 >= plan.frames() {
                break;
            }
            let f1 = (f0 + len).min(plan.frames());
            let (lo, hi) = (plan.support(f0).start, plan.support(f1 - 1).end);
            db.extend(plan.frames_range(&x[lo..hi], lo, f0..f1));
            f0 = f1;
        }
        assert_eq!(plan.track(db), whole, "{rate} Hz");
        println!(
            "{rate} Hz: {} intensity frames in pieces, bit-identical",
            whole.db.len()
        );
    }
}

#[test]
fn pitch_in_pieces_equals_pitch_of_the_whole() {
    use gesture_features::pitch::{pitch_track, PeakTracker, PitchConfig, PitchPlan};
    let speech = decode_file(data("paired/zeggs/067_Speech_2_x_1_0.wav")).unwrap();
    for rate in [16_000, 44_100] {
        let audio = resample(&speech, rate).unwrap();
        let x = &audio.samples;
        let (fs, dt, config) = (f64::from(rate), 0.005, PitchConfig::default());
        let whole = pitch_track(x, fs, dt, &config).unwrap();
        // Frames from segments that hold just their support; the global peak from other pieces
        // of the signal, given at the end.
        let mut plan = PitchPlan::new(x.len(), fs, dt, &config).unwrap();
        let mut f0 = 0;
        for len in [1usize, 17, 640, 3001].iter().cycle() {
            if f0 >= plan.frames() {
                break;
            }
            let f1 = (f0 + len).min(plan.frames());
            let (lo, hi) = (plan.support(f0).start, plan.support(f1 - 1).end);
            plan.analyse_range(&x[lo..hi], lo, f0..f1).unwrap();
            f0 = f1;
        }
        let mut peak = PeakTracker::default();
        for piece in x.chunks(10_007) {
            peak.push(piece);
        }
        let pieces = plan.finish(peak.peak());
        assert_eq!(pieces, whole, "{rate} Hz");
        let voiced = whole.f0.iter().filter(|&&f| f > 0.0).count();
        println!(
            "{rate} Hz: {} pitch frames ({voiced} voiced) in pieces, bit-identical",
            whole.f0.len()
        );
    }
}
