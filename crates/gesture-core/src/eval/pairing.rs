//! Pairing: the sequences of every set matched to the reference's by base name and cut to a
//! common length per name; joints matched by name or position.

use super::{EvalError, SystemInput};
use crate::metrics::JointSet;
use crate::Motion;
use std::collections::HashMap;
use std::path::PathBuf;

/// The key that pairs a motion: its name ([`check_names`] made sure there is one).
pub(super) fn key(m: &Motion) -> &str {
    m.name().unwrap_or_default()
}

/// The file (or name) messages give for a motion.
pub(super) fn source(m: &Motion) -> PathBuf {
    m.describe().into()
}

/// Refuses a motion without a name: nothing would pair it.
pub(super) fn check_names(reference: &[Motion], systems: &[SystemInput]) -> Result<(), EvalError> {
    let sets = std::iter::once(("the reference", reference)).chain(
        systems
            .iter()
            .map(|s| (s.name.as_str(), s.sequences.as_slice())),
    );
    for (set, motions) in sets {
        if let Some(index) = motions.iter().position(|m| m.name().is_none()) {
            return Err(EvalError::Unnamed {
                set: set.to_string(),
                index,
            });
        }
    }
    Ok(())
}

/// The frame rate every motion shares (`fps`, the reference's first); refuses one at another.
pub(super) fn common_fps(
    fps: f64,
    reference: &[Motion],
    systems: &[SystemInput],
) -> Result<f64, EvalError> {
    let all = reference
        .iter()
        .chain(systems.iter().flat_map(|s| s.sequences.iter()));
    for seq in all {
        if (seq.fps() - fps).abs() > 1e-9 * fps {
            return Err(EvalError::FpsMismatch {
                path: source(seq),
                fps: seq.fps(),
                expected: fps,
            });
        }
    }
    Ok(fps)
}

/// The reference in name order, and per system its sequences in the same order. Refuses two
/// sequences of one set with the same name and names that are not in every set.
pub(super) fn pair_by_name<'a>(
    reference: &'a [Motion],
    systems: &'a [SystemInput],
) -> Result<(Vec<&'a Motion>, Vec<Vec<&'a Motion>>), EvalError> {
    let mut refs: Vec<&Motion> = reference.iter().collect();
    refs.sort_by(|a, b| key(a).cmp(key(b)));
    for w in refs.windows(2) {
        if key(w[0]) == key(w[1]) {
            return Err(EvalError::DuplicateName {
                name: key(w[0]).to_string(),
                first: source(w[0]),
                second: source(w[1]),
            });
        }
    }
    let mut paired: Vec<Vec<&Motion>> = Vec::with_capacity(systems.len());
    for system in systems {
        let mut by_name: HashMap<&str, &Motion> = HashMap::new();
        for seq in &system.sequences {
            if let Some(prev) = by_name.insert(key(seq), seq) {
                return Err(EvalError::DuplicateName {
                    name: key(seq).to_string(),
                    first: source(prev),
                    second: source(seq),
                });
            }
        }
        let only_in_reference: Vec<String> = refs
            .iter()
            .filter(|r| !by_name.contains_key(key(r)))
            .map(|r| key(r).to_string())
            .collect();
        let mut only_in_predicted: Vec<String> = by_name
            .keys()
            .filter(|n| !refs.iter().any(|r| key(r) == **n))
            .map(|n| n.to_string())
            .collect();
        only_in_predicted.sort();
        if !only_in_reference.is_empty() || !only_in_predicted.is_empty() {
            return Err(EvalError::UnmatchedNames {
                system: system.name.clone(),
                only_in_reference,
                only_in_predicted,
            });
        }
        paired.push(refs.iter().map(|r| by_name[key(r)]).collect());
    }
    Ok((refs, paired))
}

/// Per reference name, the shortest length among the reference and the systems (`paired`, in
/// the reference's order); refuses a name with fewer than the 4 frames jerk needs.
pub(super) fn common_lengths(
    refs: &[&Motion],
    paired: &[Vec<&Motion>],
) -> Result<Vec<usize>, EvalError> {
    let frames: Vec<usize> = refs
        .iter()
        .enumerate()
        .map(|(i, r)| {
            paired
                .iter()
                .map(|p| p[i].frames())
                .fold(r.frames(), usize::min)
        })
        .collect();
    for (r, &f) in refs.iter().zip(&frames) {
        if f < 4 {
            return Err(EvalError::TooShort {
                name: key(r).to_string(),
                frames: f,
            });
        }
    }
    Ok(frames)
}

/// Maps reference joint indices to a predicted sequence's: by name when both are named,
/// otherwise by position (same joint count required).
pub(super) fn map_joints(
    reference: &Motion,
    ref_idx: &[usize],
    pred: &Motion,
) -> Result<Vec<usize>, String> {
    match (reference.names(), pred.names()) {
        (Some(rn), Some(pn)) => {
            let names = ref_idx.iter().map(|&i| rn[i].clone()).collect();
            JointSet::Named(names)
                .resolve(Some(pn), pred.joint_count())
                .map_err(|e| e.to_string())
        }
        _ if reference.joint_count() == pred.joint_count() => Ok(ref_idx.to_vec()),
        _ => Err(format!(
            "{} joints, the reference has {} (without joint names in both, joints pair by position)",
            pred.joint_count(),
            reference.joint_count()
        )),
    }
}
