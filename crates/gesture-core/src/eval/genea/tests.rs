//! Tests of the GENEA 2022 preset as a whole (the pieces test themselves).

use super::*;
use ndarray::Array2;

/// A 5-joint sequence of smooth motion, `amp` times as wide, at `fps`.
fn take(name: &str, frames: usize, amp: f64, fps: f64) -> Motion {
    let rows = Array2::from_shape_fn((frames, 15), |(t, c)| {
        let t = t as f64 / 30.0;
        amp * (c as f64 + 1.0) * (0.9 * t + 0.7 * c as f64).sin() + c as f64
    });
    Motion::new(rows, fps).expect("motion").with_name(name)
}

fn system(name: &str, sequences: Vec<Motion>) -> SystemInput {
    SystemInput {
        name: name.into(),
        sequences,
    }
}

#[test]
fn a_copy_scores_perfectly_and_sequences_are_not_cut_for_kinematics() {
    let reference = vec![take("a", 90, 1.0, 30.0), take("b", 60, 1.0, 30.0)];
    // the copy's "a" is 30 frames longer: its kinematics use all 120, CCA the 90 shared.
    let copy = system(
        "copy",
        vec![take("b", 60, 1.0, 30.0), take("a", 120, 1.0, 30.0)],
    );
    let r = evaluate(&reference, &[copy]).expect("eval");
    assert_eq!(r.sequences, ["a", "b"]);
    let s = &r.systems[0];
    assert_eq!(s.per_sequence[0].frames, 120);
    assert_eq!(s.per_sequence[0].cca_frames, Some(90));
    assert_ne!(s.per_sequence[0].jerk, r.reference.per_sequence[0].jerk);
    assert_eq!(s.per_sequence[1].jerk, r.reference.per_sequence[1].jerk);
    assert!((s.cca.expect("cca").mean - 1.0).abs() < 1e-9);
    assert!((s.cca_global.expect("global") - 1.0).abs() < 1e-9);
    assert_eq!(r.reference.cca, None);
    assert_eq!(r.histogram.triplets, 2);
    assert_eq!(r.histogram.count, 980);
    // 2 triplets x 89 + 59 velocities in the reference
    assert_eq!(r.reference.velocity_values, 2 * (89 + 59));
}

#[test]
fn thirty_fps_is_assumed_whatever_the_data_rate() {
    let at = |fps: f64| {
        let reference = vec![take("a", 80, 1.0, fps)];
        let sys = system("wide", vec![take("a", 80, 2.0, fps)]);
        evaluate(&reference, &[sys]).expect("eval")
    };
    let (r20, r30) = (at(20.0), at(30.0));
    assert_eq!(r20.data_fps, 20.0);
    assert_eq!(r20.systems[0].jerk.mean, r30.systems[0].jerk.mean);
    assert_eq!(r20.systems[0].hellinger, r30.systems[0].hellinger);
    assert_eq!(r20.assumed_fps, 30.0);
    // twice as wide: twice the acceleration, histograms apart, correlation still perfect.
    let s = &r30.systems[0];
    assert!((s.acceleration.mean - 2.0 * r30.reference.acceleration.mean).abs() < 1e-9);
    assert!(s.hellinger.expect("hellinger") > 0.05);
    assert!((s.cca.expect("cca").mean - 1.0).abs() < 1e-9);
}

#[test]
fn joint_counts_must_match_the_reference() {
    let reference = vec![take("a", 40, 1.0, 30.0)];
    let fewer = Motion::new(Array2::zeros((40, 12)), 30.0)
        .expect("motion")
        .with_name("a");
    let e = evaluate(&reference, &[system("x", vec![fewer])]).expect_err("mismatch");
    assert!(
        e.to_string().contains("4 joints, the reference has 5"),
        "{e}"
    );
}

#[test]
fn sequences_too_short_for_jerk_are_refused() {
    let reference = vec![take("a", 3, 1.0, 30.0)];
    let e = evaluate(&reference, &[]).expect_err("short");
    assert!(matches!(e, EvalError::TooShort { frames: 3, .. }), "{e}");
}

#[test]
fn the_report_serialises_and_prints() {
    let reference = vec![take("a", 50, 1.0, 30.0)];
    let r = evaluate(&reference, &[system("s", vec![take("a", 50, 1.5, 30.0)])]).expect("eval");
    let json = serde_json::to_value(&r).expect("json");
    assert_eq!(json["preset"], "genea2022");
    assert_eq!(
        json["systems"][0]["velocity_histogram"]
            .as_array()
            .map(Vec::len),
        Some(980)
    );
    let text = r.table();
    assert!(
        text.contains("AA (cm/s^2)") && text.contains("ground truth"),
        "{text}"
    );
}
