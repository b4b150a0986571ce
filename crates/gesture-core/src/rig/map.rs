//! Which joint of one skeleton is which joint of another: anchors named alike in any convention
//! ([`super::names`]) or given by a map, and the chain joints between anchors.

use super::names::{self, Named};
use super::RigError;
use std::collections::BTreeMap;

/// A skeleton's hierarchy as the mapping needs it.
pub(crate) struct Tree<'a> {
    pub names: &'a [String],
    pub parents: &'a [Option<usize>],
    /// Per joint, a humanoid bone name the conventions read instead of the joint's name (a
    /// VRM's humanoid map); empty where there is none.
    pub aliases: &'a [Option<String>],
}

impl Tree<'_> {
    /// The name the naming conventions read for joint `j`: its alias, else its name.
    fn seen_name(&self, j: usize) -> &str {
        match self.aliases.get(j) {
            Some(Some(alias)) => alias,
            _ => &self.names[j],
        }
    }

    /// `a` is `d` or one of its ancestors.
    fn is_ancestor(&self, a: usize, d: usize) -> bool {
        let mut k = Some(d);
        while let Some(j) = k {
            if j == a {
                return true;
            }
            k = self.parents[j];
        }
        false
    }

    /// The joints from `a` down to `d` (both included), when `a` is an ancestor of `d`.
    pub fn path(&self, a: usize, d: usize) -> Option<Vec<usize>> {
        if !self.is_ancestor(a, d) {
            return None;
        }
        let mut out = vec![d];
        let mut k = d;
        while k != a {
            k = self.parents[k]?;
            out.push(k);
        }
        out.reverse();
        Some(out)
    }
}

/// The canonical key of each joint that anchors a mapping (`hips`, `spine`, `chest`, `neck`,
/// `leftUpperArm`…): the first spine joint is `spine`, the last one `chest` (VRM's `upperChest`
/// where there is one), the first neck joint `neck`; other spine and neck joints are chain
/// joints and get no key.
pub(crate) fn keys(tree: &Tree) -> Vec<Option<String>> {
    let parsed: Vec<Option<Named>> = (0..tree.names.len())
        .map(|j| names::parse(tree.seen_name(j)))
        .collect();
    let mut keys: Vec<Option<String>> = vec![None; parsed.len()];
    let mut torso: Vec<(u32, usize)> = Vec::new();
    let mut necks: Vec<(u32, usize)> = Vec::new();
    for (j, p) in parsed.iter().enumerate() {
        match p {
            Some(Named::Bone(b)) if b == "chest" => torso.push((1000, j)),
            Some(Named::Bone(b)) if b == "upperChest" => torso.push((2000, j)),
            Some(Named::Bone(b)) => keys[j] = Some(b.clone()),
            Some(Named::Spine(n)) => torso.push((*n, j)),
            Some(Named::Neck(n)) => necks.push((*n, j)),
            None => {}
        }
    }
    torso.sort();
    necks.sort();
    if let Some(&(_, first)) = torso.first() {
        keys[first] = Some("spine".into());
    }
    if torso.len() > 1 {
        if let Some(&(_, last)) = torso.last() {
            keys[last] = Some("chest".into());
        }
    }
    if let Some(&(_, first)) = necks.first() {
        keys[first] = Some("neck".into());
    }
    keys
}

/// Target joint → source joint for every anchor both skeletons have, with `map` (target name →
/// source name) taking precedence. Refused when the target's root cannot be placed or fewer
/// than two joints pair up; the error lists the joints no convention or map names.
pub(crate) fn anchors(
    target: &Tree,
    source: &Tree,
    map: Option<&BTreeMap<String, String>>,
) -> Result<Vec<Option<usize>>, RigError> {
    let mut pairs: Vec<Option<usize>> = vec![None; target.names.len()];
    let tkeys = keys(target);
    let skeys = keys(source);
    let mut by_key: BTreeMap<&str, usize> = BTreeMap::new();
    for (j, k) in skeys.iter().enumerate() {
        if let Some(k) = k {
            by_key.insert(k.as_str(), j);
        }
    }
    for (t, k) in tkeys.iter().enumerate() {
        if let Some(s) = k.as_deref().and_then(|k| by_key.get(k)) {
            pairs[t] = Some(*s);
        }
    }
    if let Some(map) = map {
        for (tname, sname) in map {
            let t = target
                .names
                .iter()
                .position(|n| n == tname)
                .ok_or_else(|| RigError::Map(format!("the rig has no joint '{tname}'")))?;
            let s = source
                .names
                .iter()
                .position(|n| n == sname)
                .ok_or_else(|| {
                    RigError::Map(format!(
                        "the motion has no joint '{sname}' (mapped from '{tname}')"
                    ))
                })?;
            pairs[t] = Some(s);
        }
    }
    let placed = pairs.iter().flatten().count();
    let root_placed = (0..pairs.len())
        .filter(|&t| target.parents[t].is_none())
        .all(|t| placed_below(target, &pairs, t));
    if placed < 2 || !root_placed {
        let unnamed = |tree: &Tree, keys: &[Option<String>]| -> Vec<String> {
            (0..tree.names.len())
                .filter(|&j| keys[j].is_none() && names::parse(tree.seen_name(j)).is_none())
                .map(|j| tree.names[j].clone())
                .collect()
        };
        return Err(RigError::Unmapped {
            rig: unnamed(target, &tkeys),
            motion: unnamed(source, &skeys),
        });
    }
    Ok(pairs)
}

/// Whether the root `r` is placed or is a chain of one-child joints above a placed joint (a
/// dummy root above the hips).
fn placed_below(tree: &Tree, pairs: &[Option<usize>], r: usize) -> bool {
    let mut j = r;
    loop {
        if pairs[j].is_some() {
            return true;
        }
        let kids: Vec<usize> = (0..tree.parents.len())
            .filter(|&c| tree.parents[c] == Some(j))
            .collect();
        match kids.as_slice() {
            [only] => j = *only,
            _ => return false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(names: &[&str], parents: &[Option<usize>]) -> (Vec<String>, Vec<Option<usize>>) {
        (
            names.iter().map(|s| s.to_string()).collect(),
            parents.to_vec(),
        )
    }

    #[test]
    fn spines_map_their_ends_and_unknown_names_are_listed() {
        let (tn, tp) = tree(
            &[
                "pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head",
            ],
            &[None, Some(0), Some(1), Some(2), Some(3), Some(4)],
        );
        let (sn, sp) = tree(
            &["Hips", "Spine", "Spine1", "Neck", "Neck1", "Head"],
            &[None, Some(0), Some(1), Some(2), Some(3), Some(4)],
        );
        let t = Tree {
            names: &tn,
            parents: &tp,
            aliases: &[],
        };
        let s = Tree {
            names: &sn,
            parents: &sp,
            aliases: &[],
        };
        let pairs = anchors(&t, &s, None).unwrap();
        assert_eq!(
            pairs,
            vec![Some(0), Some(1), None, Some(2), Some(3), Some(5)]
        );
        assert_eq!(t.path(1, 3), Some(vec![1, 2, 3]));
        assert_eq!(t.path(3, 1), None);

        let (bn, bp) = tree(&["root", "torso", "arm"], &[None, Some(0), Some(1)]);
        let b = Tree {
            names: &bn,
            parents: &bp,
            aliases: &[],
        };
        let e = anchors(&b, &s, None).unwrap_err();
        assert!(
            matches!(&e, RigError::Unmapped { rig, .. } if rig.len() == 3),
            "{e}"
        );
        let mut map = BTreeMap::new();
        map.insert("root".to_string(), "Hips".to_string());
        map.insert("torso".to_string(), "Spine1".to_string());
        assert_eq!(
            anchors(&b, &s, Some(&map)).unwrap(),
            vec![Some(0), Some(2), None]
        );
        map.insert("leg".to_string(), "Hips".to_string());
        assert!(matches!(anchors(&b, &s, Some(&map)), Err(RigError::Map(_))));

        // Humanoid bone names (a VRM's map) pair joints whose own names say nothing.
        let aliases = ["hips", "spine", "chest"].map(|a| Some(a.to_string()));
        let v = Tree {
            names: &bn,
            parents: &bp,
            aliases: &aliases,
        };
        assert_eq!(
            anchors(&v, &s, None).unwrap(),
            vec![Some(0), Some(1), Some(2)]
        );
    }
}
