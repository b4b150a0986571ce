//! `gesture-features`: speech audio in, the paper's feature sets out.
//!
//! The main types:
//!
//! - [`Audio`]: mono samples at a known rate, decoded from a file by [`decode_file`] (WAV, FLAC,
//!   MP3, Ogg Vorbis, MP4/AAC, …, refused beyond [`AudioLimits`]) or built from samples.
//! - [`FeatureConfig`]: every parameter of a feature set, serde-serialisable so that model
//!   bundles carry it; [`preset`] names the paper's settings.
//! - [`Features`]: a `[frames, dims]` matrix at the motion frame rate, one label per column.
//! - [`Extractor`]: a configuration planned once for audio at one rate (resampler, FFTs,
//!   filterbanks, windows), for computing features of many signals; [`extract()`] is the
//!   one-call form.
//! - [`LiveExtractor`]: the features of audio that arrives in pieces, each frame computed once
//!   as soon as its samples are there ([`live`]: what equals offline extraction).
//! - [`FeatureError`]: what went wrong, one variant per thing the caller can do about it.
//!
//! A long recording is analysed without being held whole by [`extract_from`], in passes over a
//! [`source::Source`] such as [`FileSource`]; the features are the same bit for bit.
//!
//! ```
//! use gesture_features::{extract, preset, Audio, Extractor};
//!
//! // One second of a 120 Hz buzz at 16 kHz, where a recording would come from `decode_file`.
//! let rate = 16_000;
//! let samples: Vec<f32> = (0..rate)
//!     .map(|i| 0.3 * (2.0 * std::f32::consts::PI * 120.0 * i as f32 / rate as f32).sin())
//!     .collect();
//! let audio = Audio::new(samples, rate);
//!
//! // The paper's MFCCs and prosody, pooled to 20 frames a second.
//! let config = preset("mfcc+prosody")?;
//! let features = extract(&audio, &config)?;
//! assert_eq!((features.frames(), features.data.ncols()), (20, 30));
//! assert_eq!(features.columns[26], "intensity");
//!
//! // Planned once, the same analysis for every recording at this rate.
//! let mut extractor = Extractor::new(&config, rate)?;
//! assert_eq!(extractor.extract(&audio)?, features);
//! # Ok::<(), gesture_features::FeatureError>(())
//! ```
#![deny(missing_docs)]

pub mod audio;
pub mod bandfill;
pub mod config;
pub mod decode;
pub mod deltas;
pub mod error;
pub mod extract;
mod extractor;
pub mod intensity;
pub mod limits;
pub mod live;
pub(crate) mod mel;
mod metadata_check;
pub mod mfcc;
pub mod parallel;
pub mod passes;
pub mod pcm;
pub mod pitch;
pub mod pool;
pub mod presets;
pub(crate) mod prosody;
pub mod resample;
pub mod source;
mod sums;

pub use error::{FeatureError, Result};

pub use audio::Audio;
pub use config::FeatureConfig;
pub use decode::{decode_file, decode_file_with, decode_into, FileSource};
pub use extract::{extract, silence_vector, Features};
pub use extractor::Extractor;
pub use limits::AudioLimits;
pub use live::{LiveExtractor, LiveOptions};
pub use passes::extract_from;
pub use presets::preset;
