//! Humanoid bone names: the canonical set (VRM 1.0's humanoid bone names) and how the common
//! skeleton conventions name them.
//!
//! - Trinity / ZEGGS / CMU style: `Hips`, `Spine`…`Spine3`, `Neck`, `Neck1`, `Head`,
//!   `LeftShoulder`, `LeftArm`, `LeftForeArm`, `LeftHand`, `LeftHandThumb1`…`3`,
//!   `LeftHandIndex1`…`3`, `LeftUpLeg`, `LeftLeg`, `LeftFoot`, `LeftToeBase`.
//! - Mixamo: the same with a `mixamorig:` prefix (any `prefix:` is dropped).
//! - VRM 1.0 humanoid: `hips`, `spine`, `chest`, `upperChest`, `neck`, `head`, `leftShoulder`,
//!   `leftUpperArm`, `leftLowerArm`, `leftHand`, `leftThumbMetacarpal`, `leftIndexProximal`…
//! - Unreal mannequin: `pelvis`, `spine_01`…, `neck_01`…, `head`, `clavicle_l`, `upperarm_l`,
//!   `lowerarm_l`, `hand_l`, `thumb_01_l`, `index_01_l`…, `thigh_l`, `calf_l`, `foot_l`, `ball_l`.
//!
//! Spine and neck joints beyond the first are *chain* joints: the first spine joint is `spine`,
//! the last one below the neck `chest` (whatever the convention calls it), and those between are
//! placed along the other skeleton's chain ([`super::map`]).

/// What a joint name says about the bone.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Named {
    /// A canonical humanoid bone (VRM name).
    Bone(String),
    /// A spine joint, numbered from the hips (0 = the first).
    Spine(u32),
    /// A neck joint, numbered from the chest (0 = the first).
    Neck(u32),
}

/// The finger names of the canonical set, thumb to little finger, and their three joints.
const FINGERS: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Little"];
const THUMB_JOINTS: [&str; 3] = ["Metacarpal", "Proximal", "Distal"];
const FINGER_JOINTS: [&str; 3] = ["Proximal", "Intermediate", "Distal"];

/// Every canonical bone name a skeleton can map (VRM 1.0 humanoid, less eyes and jaw).
pub(crate) fn canonical() -> Vec<String> {
    let mut out: Vec<String> = ["hips", "spine", "chest", "upperChest", "neck", "head"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for side in ["left", "right"] {
        for part in [
            "Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes",
        ] {
            out.push(format!("{side}{part}"));
        }
        for (f, finger) in FINGERS.iter().enumerate() {
            let joints = if f == 0 { THUMB_JOINTS } else { FINGER_JOINTS };
            for j in joints {
                out.push(format!("{side}{finger}{j}"));
            }
        }
    }
    out
}

/// What `name` says, in any of the conventions, or `None`.
pub(crate) fn parse(name: &str) -> Option<Named> {
    let bare = name.rsplit(':').next().unwrap_or(name);
    if let Some(c) = canonical()
        .into_iter()
        .find(|c| c.eq_ignore_ascii_case(bare))
    {
        return Some(match c.as_str() {
            "spine" => Named::Spine(0),
            "chest" | "upperChest" => Named::Bone(c),
            "neck" => Named::Neck(0),
            _ => Named::Bone(c),
        });
    }
    cmu(bare).or_else(|| unreal(bare))
}

/// `Spine` / `Spine1`… , `LeftForeArm`, `RightHandIndex2`.
fn cmu(name: &str) -> Option<Named> {
    if let Some(n) = numbered(name, "Spine") {
        return Some(Named::Spine(n));
    }
    if let Some(n) = numbered(name, "Neck") {
        return Some(Named::Neck(n));
    }
    match name {
        "Hips" => return Some(Named::Bone("hips".into())),
        "Head" => return Some(Named::Bone("head".into())),
        _ => {}
    }
    let (side, rest) = if let Some(r) = name.strip_prefix("Left") {
        ("left", r)
    } else if let Some(r) = name.strip_prefix("Right") {
        ("right", r)
    } else {
        return None;
    };
    let part = match rest {
        "Shoulder" => "Shoulder",
        "Arm" => "UpperArm",
        "ForeArm" => "LowerArm",
        "Hand" => "Hand",
        "UpLeg" => "UpperLeg",
        "Leg" => "LowerLeg",
        "Foot" => "Foot",
        "ToeBase" => "Toes",
        _ => {
            let finger = rest.strip_prefix("Hand")?;
            let (f, k) = finger_joint(finger, &["Thumb", "Index", "Middle", "Ring", "Pinky"])?;
            return Some(Named::Bone(finger_name(side, f, k)));
        }
    };
    Some(Named::Bone(format!("{side}{part}")))
}

/// `pelvis`, `spine_01`, `upperarm_l`, `index_02_r`.
fn unreal(name: &str) -> Option<Named> {
    let lower = name.to_ascii_lowercase();
    if lower == "pelvis" {
        return Some(Named::Bone("hips".into()));
    }
    if let Some(n) = lower
        .strip_prefix("spine_")
        .and_then(|n| n.parse::<u32>().ok())
    {
        return Some(Named::Spine(n.checked_sub(1)?));
    }
    if let Some(n) = lower
        .strip_prefix("neck_")
        .and_then(|n| n.parse::<u32>().ok())
    {
        return Some(Named::Neck(n.checked_sub(1)?));
    }
    let (stem, side) = if let Some(s) = lower.strip_suffix("_l") {
        (s, "left")
    } else if let Some(s) = lower.strip_suffix("_r") {
        (s, "right")
    } else {
        return None;
    };
    let part = match stem {
        "clavicle" => "Shoulder",
        "upperarm" => "UpperArm",
        "lowerarm" => "LowerArm",
        "hand" => "Hand",
        "thigh" => "UpperLeg",
        "calf" => "LowerLeg",
        "foot" => "Foot",
        "ball" => "Toes",
        _ => {
            let (finger, k) = stem.split_once("_0")?;
            let f = ["thumb", "index", "middle", "ring", "pinky"]
                .iter()
                .position(|x| *x == finger)?;
            let k: usize = k.parse().ok()?;
            return (1..=3)
                .contains(&k)
                .then(|| Named::Bone(finger_name(side, f, k - 1)));
        }
    };
    Some(Named::Bone(format!("{side}{part}")))
}

/// `Index2` → (1, 1) given the finger words; joints numbered from 1, at most 3.
fn finger_joint(s: &str, words: &[&str; 5]) -> Option<(usize, usize)> {
    let f = words.iter().position(|w| s.starts_with(w))?;
    let k: usize = s[words[f].len()..].parse().ok()?;
    (1..=3).contains(&k).then_some((f, k - 1))
}

fn finger_name(side: &str, f: usize, k: usize) -> String {
    let joints = if f == 0 { THUMB_JOINTS } else { FINGER_JOINTS };
    format!("{side}{}{}", FINGERS[f], joints[k])
}

/// `Spine` → 0, `Spine2` → 2 (the bare word is the first joint).
fn numbered(name: &str, word: &str) -> Option<u32> {
    let rest = name.strip_prefix(word)?;
    if rest.is_empty() {
        Some(0)
    } else {
        rest.parse().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bone(s: &str) -> Option<Named> {
        Some(Named::Bone(s.into()))
    }

    #[test]
    fn conventions_name_the_same_bones() {
        for (name, want) in [
            ("LeftForeArm", bone("leftLowerArm")),
            ("mixamorig:RightHandPinky3", bone("rightLittleDistal")),
            ("LeftHandThumb1", bone("leftThumbMetacarpal")),
            ("mixamorig:LeftHandIndex4", None),
            ("leftIndexProximal", bone("leftIndexProximal")),
            ("upperarm_l", bone("leftUpperArm")),
            ("index_03_r", bone("rightIndexDistal")),
            ("ball_l", bone("leftToes")),
            ("Spine3", Some(Named::Spine(3))),
            ("spine_02", Some(Named::Spine(1))),
            ("Neck1", Some(Named::Neck(1))),
            ("chest", bone("chest")),
            ("mixamorig:HeadTop_End", None),
            ("LeftEye", None),
            ("pelvis", bone("hips")),
        ] {
            assert_eq!(parse(name), want, "{name}");
        }
        assert_eq!(canonical().len(), 6 + 2 * (8 + 15));
    }
}
