//! Speech given from Python: a path (`str` or `os.PathLike`), or samples (anything NumPy turns
//! into a float array: mono `[samples]` or `[samples, channels]`, mixed to mono by the mean in
//! float64 as the decoders mix files)
//! with their sample rate.

use crate::errors::{self, Kind};
use gesture_features::Audio;
use pyo3::prelude::*;
use std::path::PathBuf;

/// Speech from Python.
pub(crate) enum Input {
    /// A file, decoded as `gesture-cli` decodes it.
    Path(PathBuf),
    /// Decoded samples.
    Samples(Audio),
}

impl Input {
    /// The file, when the input is one.
    pub(crate) fn path(&self) -> Option<&std::path::Path> {
        match self {
            Input::Path(p) => Some(p),
            Input::Samples(_) => None,
        }
    }
}

/// Reads `speech`: a path, or samples at `sample_rate`.
pub(crate) fn input(speech: &Bound<'_, PyAny>, sample_rate: Option<u32>) -> PyResult<Input> {
    if let Ok(path) = speech.extract::<PathBuf>() {
        if sample_rate.is_some() {
            return Err(errors::raise(
                Kind::Argument,
                format!(
                    "{}: sample_rate is for samples; a file's rate is read from the file",
                    path.display()
                ),
            ));
        }
        return Ok(Input::Path(path));
    }
    let Some(rate) = sample_rate else {
        return Err(errors::raise(
            Kind::Argument,
            "samples need their sample_rate (e.g. generate(samples, sample_rate=16000))",
        ));
    };
    if rate == 0 {
        return Err(errors::raise(
            Kind::Argument,
            "sample_rate must be positive",
        ));
    }
    Ok(Input::Samples(Audio::new(mono(speech)?, rate)))
}

/// Samples as mono float32: `[n]` as it is, `[n, channels]` averaged over the channels.
fn mono(samples: &Bound<'_, PyAny>) -> PyResult<Vec<f32>> {
    let (shape, values) = crate::arrays::floats(samples, "speech must be a path or samples")?;
    match shape[..] {
        [_] => Ok(values.iter().map(|&v| v as f32).collect()),
        [_, channels] if (1..=16).contains(&channels) => Ok(values
            .chunks(channels)
            .map(|frame| (frame.iter().sum::<f64>() / channels as f64) as f32)
            .collect()),
        _ => Err(errors::raise(
            Kind::Argument,
            format!(
                "samples must be [samples] or [samples, channels] (up to 16 channels), got shape \
                 {shape:?}"
            ),
        )),
    }
}
