//! `gesture.features`, `gesture.feature_config`, `gesture.silence_features` and
//! `gesture.presets`: the speech features of `gesture-cli features`, bit for bit.

use crate::audio::{self, Input};
use crate::errors::{self, Kind};
use crate::motion::json_to_py;
use gesture_features::presets::{preset, PRESETS};
use gesture_features::{extract, extract_from, silence_vector, AudioLimits, FeatureConfig};
use gesture_features::{FeatureError, FileSource};
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The configuration of `preset` or of `config` (a dict, as `feature_config` gives it).
fn config_of(
    preset_name: Option<&str>,
    config: Option<&Bound<'_, PyAny>>,
) -> PyResult<FeatureConfig> {
    match (preset_name, config) {
        (Some(_), Some(_)) => Err(errors::raise(
            Kind::Argument,
            "give preset or config, not both",
        )),
        (None, Some(c)) => {
            let text: String = c
                .py()
                .import("json")?
                .call_method1("dumps", (c,))?
                .extract()?;
            FeatureConfig::from_json(&text).map_err(|e| errors::within(Kind::Argument, "config", e))
        }
        (name, None) => {
            let name = name.unwrap_or("mfcc");
            preset(name).map_err(|e| errors::from(Kind::Argument, e))
        }
    }
}

/// The features of `audio` (a path, or samples at `sample_rate`) with a named `preset` (see
/// `presets()`) or a `config` dict: float32 `[frames, dims]`, what `gesture-cli features` writes.
#[pyfunction]
#[pyo3(signature = (audio, preset=None, *, config=None, sample_rate=None))]
pub(crate) fn features<'py>(
    py: Python<'py>,
    audio: &Bound<'py, PyAny>,
    preset: Option<&str>,
    config: Option<&Bound<'py, PyAny>>,
    sample_rate: Option<u32>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let config = config_of(preset, config)?;
    let input = audio::input(audio, sample_rate)?;
    let result = py.detach(|| match &input {
        Input::Path(path) => {
            // In two passes over the file, as the CLI reads it.
            let mut file = FileSource::new(path, &AudioLimits::DEFAULT);
            extract_from(&mut file, &config).map(|(f, _)| f)
        }
        Input::Samples(a) => extract(a, &config),
    });
    let features = result.map_err(|e: FeatureError| match (e.path(), input.path()) {
        (None, Some(p)) => errors::within(Kind::Audio, &p.display().to_string(), e),
        _ => errors::from(Kind::Audio, e),
    })?;
    crate::arrays::matrix(py, &features.data)
}

/// The configuration of `preset` (or of the `config` dict, checked) as a dict: what
/// `gesture-cli features --print-config` prints.
#[pyfunction]
#[pyo3(signature = (preset=None, *, config=None))]
pub(crate) fn feature_config<'py>(
    py: Python<'py>,
    preset: Option<&str>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    json_to_py(py, &config_of(preset, config)?.to_json())
}

/// The feature vector of silence (what pads context windows at the edges) for `preset` or
/// `config`: what `gesture-cli features --print-padding` prints.
#[pyfunction]
#[pyo3(signature = (preset=None, *, config=None))]
pub(crate) fn silence_features(
    preset: Option<&str>,
    config: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<f32>> {
    silence_vector(&config_of(preset, config)?).map_err(|e| errors::from(Kind::Argument, e))
}

/// The feature presets, in `gesture-cli features --list` order: `{name: description}`.
#[pyfunction]
pub(crate) fn presets(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (name, about) in PRESETS {
        d.set_item(name, about)?;
    }
    Ok(d)
}
