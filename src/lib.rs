//! `gesture`: speech audio in, 3D co-speech gestures out.
//!
//! This facade re-exports the workspace crates so that the Criterion benchmarks in `benches/`
//! reach everything through one name (the end-to-end tests are in Python, `tests/python`, and
//! drive the `gesture-cli` binary; each crate has its own Rust tests).
//! - [`features`]: audio decoding and the paper's speech features (`gesture-features`).
//! - [`core`]: motion, model bundles, generation, streaming and metrics (`gesture-core`).

pub use gesture_core as core;
pub use gesture_features as features;
