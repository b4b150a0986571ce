//! Per-sequence kinematics of one set: the speed of every joint (for the histograms) and mean
//! speed, acceleration and jerk over the evaluated joints.

use super::EvalError;
use crate::metrics::{difference_norms, select_joints, Derivative, TimeBase};
use ndarray::{Array2, ArrayView2};

/// Per-sequence kinematics of one set, cut to the common length.
pub(super) struct Kinematics {
    /// Speed norms of every joint, `[frames - 1, joints]`, in the report's unit.
    pub(super) speed_all: Array2<f64>,
    pub(super) speed: f64,
    pub(super) acceleration: f64,
    pub(super) jerk: f64,
}

/// Speeds of every joint, and mean speed, acceleration and jerk over the `main` joints, of
/// positions `pos` at `fps`, in `time_base` units (`name` labels errors).
pub(super) fn kinematics(
    pos: ArrayView2<'_, f64>,
    main: &[usize],
    time_base: TimeBase,
    fps: f64,
    name: &str,
) -> Result<Kinematics, EvalError> {
    let wrap = |source| EvalError::Metrics {
        sequence: name.to_string(),
        source,
    };
    let scale = |d| time_base.scale(d, fps);
    let speed_all = difference_norms(pos, 1).map_err(wrap)? * scale(Derivative::Speed);
    let speed = main.iter().map(|&j| speed_all.column(j).sum()).sum::<f64>()
        / (main.len() * speed_all.nrows()) as f64;
    let selected = select_joints(pos, main);
    let mean_norm = |order| -> Result<f64, EvalError> {
        Ok(difference_norms(selected.view(), order)
            .map_err(wrap)?
            .mean()
            .unwrap_or(0.0))
    };
    Ok(Kinematics {
        speed,
        acceleration: mean_norm(2)? * scale(Derivative::Acceleration),
        jerk: mean_norm(3)? * scale(Derivative::Jerk),
        speed_all,
    })
}

/// The speeds of `joints`, joint after joint.
pub(super) fn speed_values<'a>(
    k: &'a Kinematics,
    joints: &'a [usize],
) -> impl Iterator<Item = f64> + 'a {
    joints
        .iter()
        .flat_map(move |&j| k.speed_all.column(j).to_vec())
}
