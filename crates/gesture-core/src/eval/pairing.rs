//! Pairing: the sequences of every set matched to the reference's by base name and cut to a
//! common length per name; joints matched by name or position.

use super::{EvalError, Sequence, SystemInput};
use crate::metrics::JointSet;
use std::collections::HashMap;

/// The reference in name order, and per system its sequences in the same order. Refuses two
/// sequences of one set with the same name and names that are not in every set.
pub(super) fn pair_by_name<'a>(
    reference: &'a [Sequence],
    systems: &'a [SystemInput],
) -> Result<(Vec<&'a Sequence>, Vec<Vec<&'a Sequence>>), EvalError> {
    let mut refs: Vec<&Sequence> = reference.iter().collect();
    refs.sort_by(|a, b| a.name.cmp(&b.name));
    for w in refs.windows(2) {
        if w[0].name == w[1].name {
            return Err(EvalError::DuplicateName {
                name: w[0].name.clone(),
                first: w[0].source.clone(),
                second: w[1].source.clone(),
            });
        }
    }
    let mut paired: Vec<Vec<&Sequence>> = Vec::with_capacity(systems.len());
    for system in systems {
        let mut by_name: HashMap<&str, &Sequence> = HashMap::new();
        for seq in &system.sequences {
            if let Some(prev) = by_name.insert(&seq.name, seq) {
                return Err(EvalError::DuplicateName {
                    name: seq.name.clone(),
                    first: prev.source.clone(),
                    second: seq.source.clone(),
                });
            }
        }
        let only_in_reference: Vec<String> = refs
            .iter()
            .filter(|r| !by_name.contains_key(r.name.as_str()))
            .map(|r| r.name.clone())
            .collect();
        let mut only_in_predicted: Vec<String> = by_name
            .keys()
            .filter(|n| !refs.iter().any(|r| r.name == **n))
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
        paired.push(refs.iter().map(|r| by_name[r.name.as_str()]).collect());
    }
    Ok((refs, paired))
}

/// Per reference name, the shortest length among the reference and the systems (`paired`, in
/// the reference's order); refuses a name with fewer than the 4 frames jerk needs.
pub(super) fn common_lengths(
    refs: &[&Sequence],
    paired: &[Vec<&Sequence>],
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
                name: r.name.clone(),
                frames: f,
            });
        }
    }
    Ok(frames)
}

/// Maps reference joint indices to a predicted sequence's: by name when both are named,
/// otherwise by position (same joint count required).
pub(super) fn map_joints(
    reference: &Sequence,
    ref_idx: &[usize],
    pred: &Sequence,
) -> Result<Vec<usize>, String> {
    match (&reference.joint_names, &pred.joint_names) {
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
