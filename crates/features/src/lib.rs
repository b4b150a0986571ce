//! `gesture-features`: speech audio in, the paper's feature sets out.
//!
//! The main types are [`Audio`] (decoded mono samples), [`FeatureConfig`] (every parameter of a
//! feature set, serde-serialisable so model bundles carry it) and [`Features`] (a `[frames, dims]`
//! matrix at the motion frame rate). Presets name the paper's settings.
#![deny(missing_docs)]

pub mod error;
pub mod intensity;
pub mod pitch;

pub use error::{FeatureError, Result};
pub mod config;
pub mod presets;

pub use config::FeatureConfig;
