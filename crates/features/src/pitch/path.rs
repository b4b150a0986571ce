//! The path finder: the cheapest sequence of candidates through all frames (Viterbi).
//!
//! Each candidate scores its strength (voiced: minus an octave cost that favours high
//! frequencies; unvoiced: a score that grows as the frame gets quieter). Moving between frames
//! costs the octave jump between two voiced candidates or a fixed voiced/unvoiced cost; both are
//! scaled by `0.01 / dt` so that the costs per second do not depend on the time step.

use super::frames::{relative_peak, Candidates};
use super::PitchConfig;

/// F0 per frame along the best path (0 where unvoiced or at or above the ceiling), for a signal
/// whose global peak is `global_peak` (each frame's intensity is its local peak relative to it).
pub(super) fn best_path(
    candidates: &Candidates,
    global_peak: f64,
    dt: f64,
    config: &PitchConfig,
) -> Vec<f64> {
    let n = candidates.len();
    if n == 0 {
        return Vec::new();
    }
    let cap = candidates.capacity();
    let ceiling = config.ceiling;
    let voiced = |f: f64| f > 0.0 && f < ceiling;
    let per_step = 0.01 / dt;
    let jump_cost = config.octave_jump_cost * per_step;
    let switch_cost = config.voiced_unvoiced_cost * per_step;

    let local = |i: usize, out: &mut [f64]| {
        let unvoiced = if config.silence_threshold <= 0.0 {
            0.0
        } else {
            2.0 - relative_peak(candidates.local_peak(i), global_peak)
                / (config.silence_threshold / (1.0 + config.voicing_threshold))
        };
        let unvoiced = config.voicing_threshold + unvoiced.max(0.0);
        for (o, c) in out.iter_mut().zip(candidates.frame(i)) {
            *o = if voiced(c.frequency) {
                c.strength - config.octave_cost * (ceiling / c.frequency).log2()
            } else {
                unvoiced
            };
        }
    };

    // log2 of every candidate's frequency once, so the transition costs are differences: the
    // previous frame's and this frame's are all the path needs at a time.
    let log2_of = |i: usize, out: &mut [f64]| {
        for (l, c) in out.iter_mut().zip(candidates.frame(i)) {
            *l = if voiced(c.frequency) {
                c.frequency.log2()
            } else {
                0.0
            };
        }
    };
    let at = |i: usize| candidates.offset(i);
    let mut prev_log2 = vec![0.0; cap];
    let mut cur_log2 = vec![0.0; cap];
    log2_of(0, &mut prev_log2);

    let mut back = vec![0u32; candidates.total()];
    let mut score = vec![0.0; cap];
    let mut next_score = vec![0.0; cap];
    let mut here = vec![0.0; cap];
    local(0, &mut score);
    for i in 1..n {
        let prev = candidates.frame(i - 1);
        let cur = candidates.frame(i);
        log2_of(i, &mut cur_log2);
        local(i, &mut here);
        for (k2, c2) in cur.iter().enumerate() {
            let v2 = voiced(c2.frequency);
            let log2_f2 = cur_log2[k2];
            let mut best = f64::NEG_INFINITY;
            let mut from = 0;
            for (k1, (c1, &log2_f1)) in prev.iter().zip(&prev_log2).enumerate() {
                let v1 = voiced(c1.frequency);
                let cost = match (v1, v2) {
                    (false, false) => 0.0,
                    (true, true) => jump_cost * (log2_f1 - log2_f2).abs(),
                    _ => switch_cost,
                };
                let value = score[k1] - cost;
                if value > best {
                    best = value;
                    from = k1;
                }
            }
            next_score[k2] = best + here[k2];
            back[at(i) + k2] = from as u32;
        }
        std::mem::swap(&mut score, &mut next_score);
        std::mem::swap(&mut prev_log2, &mut cur_log2);
    }

    let last = candidates.frame(n - 1).len();
    let mut k = 0;
    for j in 1..last {
        if score[j] > score[k] {
            k = j;
        }
    }
    let mut f0 = vec![0.0; n];
    for i in (0..n).rev() {
        let f = candidates.frame(i)[k].frequency;
        f0[i] = if voiced(f) { f } else { 0.0 };
        if i > 0 {
            k = back[at(i) + k] as usize;
        }
    }
    f0
}
