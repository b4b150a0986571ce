//! `gesture-features`: speech audio in, the paper's feature sets out.
//!
//! The main types are [`Audio`] (decoded mono samples), [`FeatureConfig`] (every parameter of a
//! feature set, serde-serialisable so model bundles carry it) and [`Features`] (a `[frames, dims]`
//! matrix at the motion frame rate). Presets name the paper's settings. A long recording is
//! analysed without being held whole by [`passes::extract_from`], in passes over a
//! [`source::Source`] such as [`FileSource`]; the features are the same bit for bit.
#![deny(missing_docs)]

pub mod audio;
pub mod bandfill;
pub mod config;
pub mod decode;
pub mod deltas;
pub mod error;
pub mod extract;
pub mod intensity;
pub mod limits;
pub mod mel;
mod metadata_check;
pub mod mfcc;
pub mod passes;
pub mod pitch;
pub mod pool;
pub mod presets;
pub mod prosody;
pub mod resample;
pub mod source;
mod sums;

pub use error::{FeatureError, Result};

pub use audio::Audio;
pub use config::FeatureConfig;
pub use decode::{decode_file, decode_file_with, decode_into, FileSource};
pub use extract::{extract, silence_vector, Features};
pub use limits::AudioLimits;
pub use passes::extract_from;
pub use presets::preset;
