//! Evaluation of arbitrary sets: names that pair or do not, duplicate names, different lengths,
//! joint counts and names, frame rates, and values including NaN and infinities. `evaluate`
//! must return a report or an error, never panic.
#![no_main]

use arbitrary::Arbitrary;
use gesture_core::eval::{evaluate, EvalOptions, SystemInput};
use gesture_core::Motion;
use libfuzzer_sys::fuzz_target;
use ndarray::Array2;

#[derive(Debug, Arbitrary)]
struct Seq {
    name: u8,
    frames: u8,
    joints: u8,
    named: bool,
    fps_tenths: u8,
    values: Vec<f32>,
}

#[derive(Debug, Arbitrary)]
struct Input {
    reference: Vec<Seq>,
    systems: Vec<Vec<Seq>>,
}

const NAMES: [&str; 6] = ["Hips", "LeftForeArm", "RightForeArm", "LeftHand", "RightHand", "Head"];

fn sequence(s: &Seq) -> Motion {
    let frames = usize::from(s.frames % 40);
    let joints = usize::from(s.joints % 7);
    let cols = joints * 3;
    let positions = Array2::from_shape_fn((frames, cols), |(t, c)| {
        let i = t * cols + c;
        if s.values.is_empty() {
            i as f64
        } else {
            f64::from(s.values[i % s.values.len()])
        }
    });
    let fps = if s.fps_tenths == 0 { 20.0 } else { f64::from(s.fps_tenths) / 10.0 };
    let motion = Motion::new(positions, fps)
        .expect("3 columns a joint, a positive rate")
        .with_name(format!("take{}", s.name % 4));
    match s.named {
        true => motion
            .with_names((0..joints).map(|j| NAMES[j % NAMES.len()].to_string()).collect())
            .expect("one name a joint"),
        false => motion,
    }
}

fuzz_target!(|input: Input| {
    let reference: Vec<Motion> = input.reference.iter().take(4).map(sequence).collect();
    let systems: Vec<SystemInput> = input
        .systems
        .iter()
        .take(3)
        .enumerate()
        .map(|(i, seqs)| SystemInput {
            name: format!("system{i}"),
            sequences: seqs.iter().take(4).map(sequence).collect(),
        })
        .collect();
    let _ = evaluate(&reference, &systems, &EvalOptions::default());
});
