//! Named joint sets (all, elbows, wrists, any list of names) and picking their columns.

use super::{MetricsError, Result};
use ndarray::{Array2, ArrayView2};

/// A set of joints a figure is computed over.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum JointSet {
    /// Every joint of the sequence (the default).
    #[default]
    All,
    /// `LeftForeArm` and `RightForeArm` (the elbow joints, as in the paper's histograms).
    Elbows,
    /// `LeftHand` and `RightHand` (the wrist joints).
    Wrists,
    /// Joints by name.
    Named(Vec<String>),
}

impl JointSet {
    /// Parses `all`, `elbows`, `wrists` or a comma-separated list of joint names.
    pub fn parse(text: &str) -> Self {
        match text.trim() {
            "all" => JointSet::All,
            "elbows" => JointSet::Elbows,
            "wrists" => JointSet::Wrists,
            other => JointSet::Named(
                other
                    .split(',')
                    .map(|s| s.trim().to_string())
                    .filter(|s| !s.is_empty())
                    .collect(),
            ),
        }
    }

    /// Short label for tables and JSON: `all`, `elbows`, `wrists` or the names joined by `,`.
    pub(crate) fn label(&self) -> String {
        match self {
            JointSet::All => "all".into(),
            JointSet::Elbows => "elbows".into(),
            JointSet::Wrists => "wrists".into(),
            JointSet::Named(names) => names.join(","),
        }
    }

    /// The joint names this set asks for; `None` for [`JointSet::All`].
    pub(crate) fn names(&self) -> Option<Vec<String>> {
        match self {
            JointSet::All => None,
            JointSet::Elbows => Some(vec!["LeftForeArm".into(), "RightForeArm".into()]),
            JointSet::Wrists => Some(vec!["LeftHand".into(), "RightHand".into()]),
            JointSet::Named(names) => Some(names.clone()),
        }
    }

    /// Indices of this set's joints in a sequence of `joint_count` joints named `names`.
    /// A name matches exactly or after a `prefix:` (so `mixamorig:LeftHand` is `LeftHand`).
    pub(crate) fn resolve(
        &self,
        names: Option<&[String]>,
        joint_count: usize,
    ) -> Result<Vec<usize>> {
        let Some(wanted) = self.names() else {
            return Ok((0..joint_count).collect());
        };
        let Some(names) = names else {
            return Err(MetricsError::UnnamedJoints { set: self.label() });
        };
        let mut indices = Vec::with_capacity(wanted.len());
        let mut missing = Vec::new();
        for w in &wanted {
            let exact = names.iter().position(|n| n == w);
            let found = exact.or_else(|| {
                names
                    .iter()
                    .position(|n| n.rsplit(':').next().is_some_and(|base| base == w))
            });
            match found {
                Some(i) => indices.push(i),
                None => missing.push(w.clone()),
            }
        }
        if !missing.is_empty() || wanted.is_empty() {
            return Err(MetricsError::UnknownJoints {
                set: self.label(),
                missing,
            });
        }
        Ok(indices)
    }
}

/// The columns of `joints` (x, y, z each) of a `[frames, joints * 3]` array, in that order.
pub(crate) fn select_joints(positions: ArrayView2<'_, f64>, joints: &[usize]) -> Array2<f64> {
    let columns: Vec<usize> = joints
        .iter()
        .flat_map(|&j| [3 * j, 3 * j + 1, 3 * j + 2])
        .collect();
    let mut out = Array2::zeros((positions.nrows(), columns.len()));
    for (mut to, from) in out.rows_mut().into_iter().zip(positions.rows()) {
        for (t, &c) in to.iter_mut().zip(&columns) {
            *t = from[c];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn resolves_sets_by_name() {
        let n = names(&[
            "Hips",
            "RightHand",
            "mixamorig:LeftHand",
            "LeftForeArm",
            "RightForeArm",
        ]);
        assert_eq!(
            JointSet::Wrists.resolve(Some(&n), 5).expect("w"),
            vec![2, 1]
        );
        assert_eq!(
            JointSet::Elbows.resolve(Some(&n), 5).expect("e"),
            vec![3, 4]
        );
        assert_eq!(JointSet::All.resolve(None, 3).expect("a"), vec![0, 1, 2]);
        assert_eq!(
            JointSet::parse("Hips, RightHand"),
            JointSet::Named(names(&["Hips", "RightHand"]))
        );
        let err = JointSet::parse("Hips,Tail").resolve(Some(&n), 5);
        assert!(
            matches!(err, Err(MetricsError::UnknownJoints { missing, .. }) if missing == ["Tail"])
        );
        assert!(matches!(
            JointSet::Elbows.resolve(None, 5),
            Err(MetricsError::UnnamedJoints { .. })
        ));
    }

    #[test]
    fn selects_xyz_columns() {
        let p = Array2::from_shape_fn((2, 9), |(t, c)| (10 * t + c) as f64);
        let s = select_joints(p.view(), &[2, 0]);
        assert_eq!(s.row(1).to_vec(), vec![16.0, 17.0, 18.0, 10.0, 11.0, 12.0]);
    }
}
