//! The JSON sidecar `X.json` beside a motion `X.npy`: the one owner of its schema, read and
//! written by the same type.
//!
//! Written as format `gesture-motion`, [`VERSION`] 2: the frame rate, units, shape, joint
//! names, parents and (when known) rest offsets, plus where the motion came from and, for
//! captures, how it was processed. Read back: this version, the two version-1 forms the tool
//! wrote before (`gesture-motion/1` from `gesture-cli motion`, `gesture-generated/1` from
//! `generate`), and sidecars of other tools that give at least the joints (as names or as
//! `{"name", "parent"}`); keys other than these are ignored.

use super::{ColumnLayout, Motion, Provenance};
use crate::postprocess::PostProcess;
use crate::skeleton::Skeleton;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize};

/// The format name this module writes.
pub const FORMAT: &str = "gesture-motion";
/// The schema version this module writes.
pub const VERSION: u32 = 2;

/// A joint as a sidecar lists it: its name (what this module writes, with parents in their own
/// list) or `{"name", "parent"}` (as other tools may write).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SidecarJoint {
    /// Just the name.
    Name(String),
    /// Name and parent index.
    Named {
        /// The name.
        name: String,
        /// Parent index into the joints.
        #[serde(default)]
        parent: Option<usize>,
    },
}

impl SidecarJoint {
    /// The joint's name.
    pub fn name(&self) -> &str {
        match self {
            SidecarJoint::Named { name, .. } | SidecarJoint::Name(name) => name,
        }
    }
}

/// Reads a key no reader relies on (what produced the motion, how it was stored): a value of
/// another shape, as another tool may write under the same name, reads as absent.
fn lenient<'de, D: Deserializer<'de>, T: DeserializeOwned>(d: D) -> Result<Option<T>, D::Error> {
    let value = serde_json::Value::deserialize(d)?;
    Ok(T::deserialize(value).ok())
}

/// The sidecar's content. Optional fields are left out when empty. The keys a reader uses
/// (`version`, `fps`, `units`, `joints`, `parents`, `offsets`, `end_sites`) are checked; the
/// others are kept when they have the shape this module writes and dropped otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sidecar {
    /// `gesture-motion` (older files: `gesture-motion/1`, `gesture-generated/1`; absent for
    /// other tools).
    #[serde(default, deserialize_with = "lenient")]
    pub format: Option<String>,
    /// Schema version ([`VERSION`]); absent before version 2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<u32>,
    /// The model that generated the motion.
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub model: Option<String>,
    /// The file the motion was read from.
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub source: Option<String>,
    /// That file's frame rate.
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub source_fps: Option<f64>,
    /// How frames were resampled from the source (`rotations`, `positions`, `none`).
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub resampling: Option<String>,
    /// Frames per second.
    #[serde(default)]
    pub fps: Option<f64>,
    /// Number of frames.
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub frames: Option<usize>,
    /// Length unit of the positions: `cm` (default), `m` or `mm`.
    #[serde(default)]
    pub units: Option<String>,
    /// Element type of the `.npy` (`float32`).
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub dtype: Option<String>,
    /// Shape of the `.npy`.
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub shape: Option<Vec<usize>>,
    /// The joints in column order.
    pub joints: Vec<SidecarJoint>,
    /// Parent of each joint as an index into `joints`, null for roots.
    #[serde(default)]
    pub parents: Option<Vec<Option<usize>>>,
    /// Rest offset of each joint from its parent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offsets: Option<Vec<[f64; 3]>>,
    /// Whether each joint is a BVH End Site.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_sites: Option<Vec<bool>>,
    /// Column layout, when the table holds more than positions.
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub layout: Option<ColumnLayout>,
    /// Post-processing applied.
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub postprocess: Option<PostProcess>,
    /// The joint hip-centring subtracted (null when off).
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub hip_joint: Option<Option<String>>,
    /// The kept joints as a BVH skeleton (file order, parents before children).
    #[serde(
        default,
        deserialize_with = "lenient",
        skip_serializing_if = "Option::is_none"
    )]
    pub skeleton: Option<Skeleton>,
}

/// Why a sidecar cannot describe a motion.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SidecarError {
    /// Written by a newer version of the tool.
    #[error("sidecar version {found} is newer than this tool reads ({VERSION})")]
    Newer {
        /// The version found.
        found: u32,
    },
    /// A unit other than cm, m or mm.
    #[error("unknown units '{0}' (cm, m or mm)")]
    Units(String),
    /// A per-joint list of the wrong length.
    #[error("{what} has {got} entries for {joints} joints")]
    Length {
        /// The list.
        what: &'static str,
        /// Joints listed.
        joints: usize,
        /// Entries found.
        got: usize,
    },
}

impl Sidecar {
    /// The sidecar of `motion` stored as a float32 table of `shape`.
    pub fn describe(motion: &Motion, shape: [usize; 2]) -> Sidecar {
        let (model, source, source_fps) = match motion.provenance() {
            Provenance::Generated { model, .. } => (Some(model.clone()), None, None),
            Provenance::File { path, source_fps } => (None, Some(path.clone()), *source_fps),
            Provenance::Unknown => (None, None, None),
        };
        let joints = match motion.names() {
            Some(n) => n.iter().cloned().map(SidecarJoint::Name).collect(),
            None => (0..motion.joint_count())
                .map(|j| SidecarJoint::Name(format!("joint{j}")))
                .collect(),
        };
        Sidecar {
            format: Some(FORMAT.into()),
            version: Some(VERSION),
            model,
            source,
            source_fps,
            resampling: None,
            fps: Some(motion.fps()),
            frames: Some(motion.frames()),
            units: Some(motion.units().to_string()),
            dtype: Some("float32".into()),
            shape: Some(shape.to_vec()),
            joints,
            parents: motion.parents().map(<[_]>::to_vec),
            offsets: motion.offsets().map(<[_]>::to_vec),
            end_sites: motion.end_sites().map(<[_]>::to_vec),
            layout: None,
            postprocess: None,
            hip_joint: None,
            skeleton: None,
        }
    }

    /// Checks what a reader relies on: the version, the units, the per-joint lists.
    pub fn check(&self) -> Result<(), SidecarError> {
        if let (Some(FORMAT), Some(v)) = (self.format.as_deref(), self.version) {
            if v > VERSION {
                return Err(SidecarError::Newer { found: v });
            }
        }
        self.scale_to_cm()?;
        let n = self.joints.len();
        let lens = [
            ("parents", self.parents.as_ref().map(Vec::len)),
            ("offsets", self.offsets.as_ref().map(Vec::len)),
            ("end_sites", self.end_sites.as_ref().map(Vec::len)),
        ];
        for (what, got) in lens {
            if let Some(got) = got.filter(|&g| g != n) {
                return Err(SidecarError::Length {
                    what,
                    joints: n,
                    got,
                });
            }
        }
        Ok(())
    }

    /// The factor that turns the sidecar's units into centimetres.
    pub fn scale_to_cm(&self) -> Result<f64, SidecarError> {
        match self.units.as_deref().unwrap_or("cm") {
            "cm" => Ok(1.0),
            "m" => Ok(100.0),
            "mm" => Ok(0.1),
            other => Err(SidecarError::Units(other.to_string())),
        }
    }

    /// The joint names.
    pub fn names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name().to_string()).collect()
    }

    /// The parents: the `parents` list, else the joints' own `parent` fields when they are
    /// objects, else unknown.
    pub fn parents(&self) -> Option<Vec<Option<usize>>> {
        if let Some(p) = &self.parents {
            return Some(p.clone());
        }
        let named = self
            .joints
            .iter()
            .all(|j| matches!(j, SidecarJoint::Named { .. }));
        (named && !self.joints.is_empty()).then(|| {
            self.joints
                .iter()
                .map(|j| match j {
                    SidecarJoint::Named { parent, .. } => *parent,
                    SidecarJoint::Name(_) => None,
                })
                .collect()
        })
    }

    /// Pretty JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_what_it_writes_and_the_older_forms() {
        let m = Motion::new(ndarray::Array2::zeros((2, 6)), 20.0)
            .and_then(|m| m.with_names(vec!["a".into(), "b".into()]))
            .and_then(|m| m.with_parents(vec![None, Some(0)]))
            .expect("motion");
        let text = Sidecar::describe(&m, [2, 6]).to_json();
        let back: Sidecar = serde_json::from_str(&text).expect("parses");
        back.check().expect("valid");
        assert_eq!(back.names(), ["a", "b"]);
        assert_eq!(back.parents(), Some(vec![None, Some(0)]));
        assert_eq!(back.version, Some(VERSION));
        let v1 = r#"{"format": "gesture-generated/1", "fps": 20, "units": "cm",
                     "joints": ["a", "b"], "parents": [null, 0]}"#;
        let old: Sidecar = serde_json::from_str(v1).expect("v1");
        assert_eq!(old.parents(), Some(vec![None, Some(0)]));
        let other = r#"{"joints": [{"name": "a"}, {"name": "b", "parent": 0}], "units": "m"}"#;
        let other: Sidecar = serde_json::from_str(other).expect("other tool");
        assert_eq!(other.parents(), Some(vec![None, Some(0)]));
        assert_eq!(other.scale_to_cm(), Ok(100.0));
        // Informational keys in another tool's shapes are dropped; the joints still read.
        let foreign = r#"{"joints": ["a"], "shape": "1x3", "skeleton": [1, 2], "model": {"n": 1},
                         "hip_joint": 4, "format": 7}"#;
        let foreign: Sidecar = serde_json::from_str(foreign).expect("lenient");
        assert_eq!(foreign.names(), ["a"]);
        assert_eq!(
            (foreign.shape, foreign.skeleton, foreign.model),
            (None, None, None)
        );
        assert_eq!((foreign.hip_joint, foreign.format), (None, None));
        let bad_fps = r#"{"joints": ["a"], "fps": "fast"}"#;
        assert!(
            serde_json::from_str::<Sidecar>(bad_fps).is_err(),
            "fps is checked"
        );
        let newer = text.replace("\"version\": 2", "\"version\": 9");
        let newer: Sidecar = serde_json::from_str(&newer).expect("parses");
        assert_eq!(newer.check(), Err(SidecarError::Newer { found: 9 }));
    }
}
