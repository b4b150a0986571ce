//! Units every reported figure carries, and the time base (per second or per frame) of derivatives.

use serde::Serialize;
use std::fmt;

/// The unit of a reported figure; positions are in centimetres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum Unit {
    /// Centimetres (positions, APE, MAE).
    #[serde(rename = "cm")]
    Cm,
    /// Centimetres per second (speed).
    #[serde(rename = "cm/s")]
    CmPerSecond,
    /// Centimetres per second squared (acceleration).
    #[serde(rename = "cm/s^2")]
    CmPerSecond2,
    /// Centimetres per second cubed (jerk).
    #[serde(rename = "cm/s^3")]
    CmPerSecond3,
    /// Centimetres per frame (speed without fps scaling, as the original scripts reported it).
    #[serde(rename = "cm/frame")]
    CmPerFrame,
    /// Centimetres per frame squared.
    #[serde(rename = "cm/frame^2")]
    CmPerFrame2,
    /// Centimetres per frame cubed.
    #[serde(rename = "cm/frame^3")]
    CmPerFrame3,
    /// A dimensionless number (Hellinger distance, correlation, fraction).
    #[serde(rename = "1")]
    Dimensionless,
}

impl Unit {
    /// The unit as printed in tables and written to JSON (`"cm/s^2"`, `"1"`, ...).
    pub(crate) fn as_str(self) -> &'static str {
        match self {
            Unit::Cm => "cm",
            Unit::CmPerSecond => "cm/s",
            Unit::CmPerSecond2 => "cm/s^2",
            Unit::CmPerSecond3 => "cm/s^3",
            Unit::CmPerFrame => "cm/frame",
            Unit::CmPerFrame2 => "cm/frame^2",
            Unit::CmPerFrame3 => "cm/frame^3",
            Unit::Dimensionless => "1",
        }
    }
}

impl fmt::Display for Unit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which finite difference of the positions a kinematic figure is built on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Derivative {
    /// First difference: speed.
    Speed,
    /// Second difference: acceleration.
    Acceleration,
    /// Third difference: jerk.
    Jerk,
}

impl Derivative {
    /// The order of the finite difference (1, 2 or 3).
    pub(crate) fn order(self) -> usize {
        match self {
            Derivative::Speed => 1,
            Derivative::Acceleration => 2,
            Derivative::Jerk => 3,
        }
    }
}

/// Time base of derivatives: the paper's per-second units or the original scripts' per-frame ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub enum TimeBase {
    /// cm/s, cm/s², cm/s³: the n-th difference scaled by fpsⁿ (the default).
    #[default]
    #[serde(rename = "cm/s")]
    PerSecond,
    /// cm/frame, cm/frame², cm/frame³: the raw n-th difference.
    #[serde(rename = "per-frame")]
    PerFrame,
}

impl TimeBase {
    /// Factor turning an n-th difference (cm per frameⁿ) into this time base at `fps`.
    pub(crate) fn scale(self, derivative: Derivative, fps: f64) -> f64 {
        match self {
            TimeBase::PerSecond => fps.powi(derivative.order() as i32),
            TimeBase::PerFrame => 1.0,
        }
    }

    /// The unit of `derivative` in this time base.
    pub(crate) fn unit(self, derivative: Derivative) -> Unit {
        match (self, derivative) {
            (TimeBase::PerSecond, Derivative::Speed) => Unit::CmPerSecond,
            (TimeBase::PerSecond, Derivative::Acceleration) => Unit::CmPerSecond2,
            (TimeBase::PerSecond, Derivative::Jerk) => Unit::CmPerSecond3,
            (TimeBase::PerFrame, Derivative::Speed) => Unit::CmPerFrame,
            (TimeBase::PerFrame, Derivative::Acceleration) => Unit::CmPerFrame2,
            (TimeBase::PerFrame, Derivative::Jerk) => Unit::CmPerFrame3,
        }
    }
}
