//! The native module of the Python package `gesture` (`gesture._native`): thin bindings over
//! `gesture-core` and `gesture-features`, so that Python gets the very results of
//! `gesture-cli`. Every call that computes releases the GIL.
//!
//! - [`generator`]: `Generator` (built-in model or bundle) → `Motion`, and live `Stream`s.
//! - [`motion`]: `Motion`, `load_motion` (BVH captures as `gesture-cli motion` reads them).
//! - [`features`]: `features`, `feature_config`, `silence_features`, `presets`.
//! - [`evaluate`]: `evaluate`, the report of `gesture-cli eval --json`.
//! - [`errors`]: `GestureError` and its subclasses, with the CLI's messages.
#![deny(missing_docs)]

mod arrays;
mod audio;
mod errors;
mod evaluate;
mod features;
mod generator;
mod motion;

use pyo3::prelude::*;

/// gesture: speech in, 3D co-speech gestures out (Aud2Repr2Pose), from Python.
#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<generator::PyGenerator>()?;
    m.add_class::<generator::PyStream>()?;
    m.add_class::<motion::PyMotion>()?;
    m.add_function(wrap_pyfunction!(motion::load_motion, m)?)?;
    m.add_function(wrap_pyfunction!(features::features, m)?)?;
    m.add_function(wrap_pyfunction!(features::feature_config, m)?)?;
    m.add_function(wrap_pyfunction!(features::silence_features, m)?)?;
    m.add_function(wrap_pyfunction!(features::presets, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate, m)?)?;
    Ok(())
}
