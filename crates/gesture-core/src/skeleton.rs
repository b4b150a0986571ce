//! Skeleton hierarchy: joints with parents, rest offsets and BVH channels.
//!
//! BVH `End Site` blocks are kept as joints flagged [`Joint::end_site`] and named
//! `<Parent>_End` (`<Parent>_End2`, … when one joint has several), so that their positions can be
//! computed and written like any other joint's.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of skeleton construction and lookup.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SkeletonError {
    /// A joint name was asked for that the skeleton does not have.
    #[error("unknown joint '{name}' (the skeleton has {available})")]
    UnknownJoint {
        /// The name asked for.
        name: String,
        /// A short list of the names the skeleton has.
        available: String,
    },
    /// Two joints share a name.
    #[error("duplicate joint name '{name}'")]
    DuplicateName {
        /// The repeated name.
        name: String,
    },
    /// A joint's parent index does not come before it.
    #[error("joint {index} ('{name}') has parent {parent}, which does not precede it")]
    BadParent {
        /// Index of the joint.
        index: usize,
        /// Its name.
        name: String,
        /// The offending parent index.
        parent: usize,
    },
    /// Only the first joint may be a root.
    #[error("joint {index} ('{name}') has no parent; only joint 0 may be the root")]
    ExtraRoot {
        /// Index of the joint.
        index: usize,
        /// Its name.
        name: String,
    },
    /// The skeleton has no joints.
    #[error("the skeleton has no joints")]
    Empty,
}

/// One BVH channel: a translation or a rotation (degrees) about a local axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Channel {
    /// Translation along x.
    Xposition,
    /// Translation along y.
    Yposition,
    /// Translation along z.
    Zposition,
    /// Rotation about x, degrees.
    Xrotation,
    /// Rotation about y, degrees.
    Yrotation,
    /// Rotation about z, degrees.
    Zrotation,
}

impl Channel {
    /// Parses a BVH channel name (`Xposition`, `Zrotation`, …; case-insensitive).
    pub fn from_bvh_name(name: &str) -> Option<Channel> {
        match name.to_ascii_lowercase().as_str() {
            "xposition" => Some(Channel::Xposition),
            "yposition" => Some(Channel::Yposition),
            "zposition" => Some(Channel::Zposition),
            "xrotation" => Some(Channel::Xrotation),
            "yrotation" => Some(Channel::Yrotation),
            "zrotation" => Some(Channel::Zrotation),
            _ => None,
        }
    }

    /// The BVH spelling of the channel.
    pub fn bvh_name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// The axis (0 = x, 1 = y, 2 = z).
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }

    /// Whether this is a rotation channel.
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }
}

/// One node of the hierarchy (a BVH `ROOT`, `JOINT` or `End Site`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Name as in the file (`mixamorig:` prefixes kept); end sites are `<Parent>_End`.
    pub name: String,
    /// Index of the parent joint (always smaller than this joint's index); `None` for the root.
    pub parent: Option<usize>,
    /// Rest offset from the parent (the BVH `OFFSET`), in the file's units.
    pub offset: [f64; 3],
    /// Animation channels in file order (empty for end sites).
    pub channels: Vec<Channel>,
    /// Whether this node is a BVH `End Site`.
    pub end_site: bool,
}

impl Joint {
    /// The rotation axes in channel order (e.g. `[2, 0, 1]` for `Zrotation Xrotation Yrotation`).
    pub fn rotation_order(&self) -> Vec<usize> {
        self.channels
            .iter()
            .filter(|c| c.is_rotation())
            .map(|c| c.axis())
            .collect()
    }
}

/// A joint hierarchy, parents before children (depth-first file order for BVH).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SkeletonRepr", into = "SkeletonRepr")]
pub struct Skeleton {
    joints: Vec<Joint>,
}

/// Serde form of [`Skeleton`], validated on the way in.
#[derive(Serialize, Deserialize)]
struct SkeletonRepr {
    joints: Vec<Joint>,
}

impl TryFrom<SkeletonRepr> for Skeleton {
    type Error = SkeletonError;
    fn try_from(r: SkeletonRepr) -> Result<Self, Self::Error> {
        Skeleton::new(r.joints)
    }
}

impl From<Skeleton> for SkeletonRepr {
    fn from(s: Skeleton) -> Self {
        SkeletonRepr { joints: s.joints }
    }
}

impl Skeleton {
    /// Builds a skeleton, checking that names are unique, joint 0 is the only root and every
    /// parent precedes its child.
    pub fn new(joints: Vec<Joint>) -> Result<Skeleton, SkeletonError> {
        if joints.is_empty() {
            return Err(SkeletonError::Empty);
        }
        let mut seen = std::collections::HashSet::new();
        for (i, j) in joints.iter().enumerate() {
            if !seen.insert(j.name.as_str()) {
                return Err(SkeletonError::DuplicateName {
                    name: j.name.clone(),
                });
            }
            match j.parent {
                None if i != 0 => {
                    return Err(SkeletonError::ExtraRoot {
                        index: i,
                        name: j.name.clone(),
                    })
                }
                Some(p) if p >= i => {
                    return Err(SkeletonError::BadParent {
                        index: i,
                        name: j.name.clone(),
                        parent: p,
                    })
                }
                _ => {}
            }
        }
        if joints[0].parent.is_some() {
            return Err(SkeletonError::BadParent {
                index: 0,
                name: joints[0].name.clone(),
                parent: joints[0].parent.unwrap_or(0),
            });
        }
        Ok(Skeleton { joints })
    }

    /// All joints, end sites included, parents first.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Number of nodes, end sites included.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Always false: a skeleton has at least its root.
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Number of real joints (BVH `ROOT` and `JOINT`), end sites not counted.
    pub fn joint_count(&self) -> usize {
        self.joints.iter().filter(|j| !j.end_site).count()
    }

    /// Total number of motion channels (values per BVH frame line).
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// First motion column of every joint (a prefix sum of channel counts).
    pub fn channel_offsets(&self) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.joints.len());
        let mut acc = 0;
        for j in &self.joints {
            out.push(acc);
            acc += j.channels.len();
        }
        out
    }

    /// Joint names in order.
    pub fn names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Names of the real joints (no end sites), in order.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints
            .iter()
            .filter(|j| !j.end_site)
            .map(|j| j.name.clone())
            .collect()
    }

    /// Index of the joint with this exact name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The joint with this name, or [`SkeletonError::UnknownJoint`].
    pub fn joint(&self, name: &str) -> Result<&Joint, SkeletonError> {
        self.index_of(name)
            .map(|i| &self.joints[i])
            .ok_or_else(|| self.unknown(name))
    }

    /// Indices of the named joints, in the order given.
    pub fn indices_of<S: AsRef<str>>(&self, names: &[S]) -> Result<Vec<usize>, SkeletonError> {
        names
            .iter()
            .map(|n| {
                self.index_of(n.as_ref())
                    .ok_or_else(|| self.unknown(n.as_ref()))
            })
            .collect()
    }

    /// Children of every joint, in index order.
    pub fn children(&self) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new(); self.joints.len()];
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                out[p].push(i);
            }
        }
        out
    }

    /// The skeleton restricted to the named joints, kept in this skeleton's order (not the order
    /// given). Each kept joint's parent becomes its nearest kept ancestor and its offset the sum
    /// of the rest offsets along the dropped chain (exact for the rest pose). The first kept
    /// joint must be an ancestor of all the others, so the result has one root.
    pub fn subset<S: AsRef<str>>(&self, names: &[S]) -> Result<Skeleton, SkeletonError> {
        let wanted = self.indices_of(names)?;
        let mut keep = vec![false; self.joints.len()];
        for &i in &wanted {
            keep[i] = true;
        }
        let mut new_index = vec![usize::MAX; self.joints.len()];
        let mut out = Vec::new();
        for (i, j) in self.joints.iter().enumerate() {
            if !keep[i] {
                continue;
            }
            let mut offset = j.offset;
            let mut p = j.parent;
            while let Some(pi) = p {
                if keep[pi] {
                    break;
                }
                for (o, po) in offset.iter_mut().zip(self.joints[pi].offset) {
                    *o += po;
                }
                p = self.joints[pi].parent;
            }
            new_index[i] = out.len();
            out.push(Joint {
                name: j.name.clone(),
                parent: p.map(|pi| new_index[pi]),
                offset,
                channels: j.channels.clone(),
                end_site: j.end_site,
            });
        }
        Skeleton::new(out)
    }

    fn unknown(&self, name: &str) -> SkeletonError {
        let mut available: Vec<&str> = self
            .joints
            .iter()
            .take(8)
            .map(|j| j.name.as_str())
            .collect();
        if self.joints.len() > 8 {
            available.push("…");
        }
        SkeletonError::UnknownJoint {
            name: name.to_string(),
            available: format!("{} joints: {}", self.joints.len(), available.join(", ")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(name: &str, parent: Option<usize>, offset: [f64; 3]) -> Joint {
        Joint {
            name: name.into(),
            parent,
            offset,
            channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
            end_site: false,
        }
    }

    fn chain() -> Skeleton {
        Skeleton::new(vec![
            joint("Hips", None, [0.0, 90.0, 0.0]),
            joint("Spine", Some(0), [0.0, 10.0, 0.0]),
            joint("Neck", Some(1), [0.0, 20.0, 1.0]),
            joint("Leg", Some(0), [5.0, -3.0, 0.0]),
        ])
        .unwrap()
    }

    #[test]
    fn subset_reparents_and_sums_offsets() {
        let s = chain().subset(&["Neck", "Hips"]).unwrap();
        assert_eq!(s.names(), vec!["Hips", "Neck"]);
        assert_eq!(s.joints()[1].parent, Some(0));
        assert_eq!(s.joints()[1].offset, [0.0, 30.0, 1.0]);
    }

    #[test]
    fn unknown_names_are_reported() {
        let err = chain().subset(&["Hips", "Tail"]).unwrap_err();
        assert!(matches!(err, SkeletonError::UnknownJoint { ref name, .. } if name == "Tail"));
        assert!(err.to_string().contains("'Tail'"));
    }

    #[test]
    fn serde_round_trip_validates() {
        let s = chain();
        let text = serde_json::to_string(&s).unwrap();
        let back: Skeleton = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        let bad = text.replace("\"Leg\"", "\"Spine\"");
        assert!(serde_json::from_str::<Skeleton>(&bad).is_err());
    }
}
