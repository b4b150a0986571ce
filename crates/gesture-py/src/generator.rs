//! `gesture.Generator` and `gesture.Stream`: a model (the built-in one or a bundle directory) run
//! on whole recordings or on live audio, with the GIL released while Rust works, so that one
//! generator serves many Python threads.

use crate::audio::{self, Input};
use crate::errors::{self, Kind};
use crate::motion::{rows_to_positions, smoothing, PyMotion};
use gesture_core::generate::GenerateError;
use gesture_core::{
    Bundle, BundleLimits, GenerateOptions, Generator, MotionStream, Speech, StreamConfig,
};
use gesture_features::AudioLimits;
use numpy::{PyArray2, PyArray3};
use pyo3::exceptions::PyUserWarning;
use pyo3::prelude::*;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A model ready to run: `Generator()` is the authors' model built into the package,
/// `Generator("path/to/bundle")` a bundle directory (as `gesture-cli generate --model`).
///
/// One generator may be used from many threads at once; each call releases the GIL.
#[pyclass(name = "Generator", module = "gesture", frozen)]
pub struct PyGenerator {
    inner: Arc<Generator>,
}

/// The exception for a generation error about `input`, naming the file once as the CLI does.
fn generate_error(e: GenerateError, input: Option<&Path>) -> PyErr {
    let kind = match &e {
        GenerateError::Features(_) => Kind::Audio,
        GenerateError::FeatureWidth { .. } | GenerateError::PostProcess(_) => Kind::Argument,
        _ => Kind::Model,
    };
    match (e.path(), input) {
        (None, Some(path)) => errors::within(kind, &path.display().to_string(), e),
        _ => errors::from(kind, e),
    }
}

/// The generation options of the keyword arguments.
fn options(
    hip_center: Option<bool>,
    smooth: Option<&str>,
    band_fill: bool,
    raw: bool,
) -> PyResult<GenerateOptions> {
    Ok(GenerateOptions {
        hip_center,
        smooth: smooth.map(smoothing).transpose()?,
        band_fill,
        raw,
    })
}

/// Emits each warning as a Python `UserWarning`, after `prefix` (the file, when there is one).
fn warn(py: Python<'_>, warnings: Vec<String>, prefix: Option<&Path>) -> PyResult<()> {
    for w in warnings {
        let text = match prefix {
            Some(p) => format!("{}: {w}", p.display()),
            None => w,
        };
        let text = CString::new(text).unwrap_or_default();
        PyErr::warn(py, &py.get_type::<PyUserWarning>(), &text, 1)?;
    }
    Ok(())
}

#[pymethods]
impl PyGenerator {
    /// Loads `model` (a bundle directory), or the built-in model when it is `None`.
    #[new]
    #[pyo3(signature = (model=None))]
    fn new(py: Python<'_>, model: Option<PathBuf>) -> PyResult<Self> {
        let bundle = py.detach(|| match &model {
            Some(dir) => Bundle::load_with(dir, &BundleLimits::default()).map_err(|e| {
                errors::within(
                    Kind::Model,
                    &format!("cannot load the model {}", dir.display()),
                    e,
                )
            }),
            None => Bundle::builtin().map_err(|e| {
                errors::within(
                    Kind::Model,
                    "the built-in model is damaged (a build problem)",
                    e,
                )
            }),
        })?;
        Ok(Self {
            inner: Arc::new(Generator::new(bundle)),
        })
    }

    /// Motion for `speech`: a path to an audio file (WAV, FLAC, MP3, Ogg, …), or samples
    /// (`[samples]` or `[samples, channels]`) at `sample_rate`. The same motion as
    /// `gesture-cli generate` with the matching flags: `hip_center` and `smooth` (`none`,
    /// `ma5`, `euro`, `savgol`, …) override the model's post-processing, `band_fill=False` is
    /// `--no-band-fill`, `raw=True` is `--raw`. A recording below the model's sample rate
    /// gives a `UserWarning`, as the CLI warns.
    #[pyo3(signature = (speech, sample_rate=None, *, hip_center=None, smooth=None,
        band_fill=true, raw=false))]
    #[allow(clippy::too_many_arguments)]
    fn generate(
        &self,
        py: Python<'_>,
        speech: &Bound<'_, PyAny>,
        sample_rate: Option<u32>,
        hip_center: Option<bool>,
        smooth: Option<&str>,
        band_fill: bool,
        raw: bool,
    ) -> PyResult<PyMotion> {
        let input = audio::input(speech, sample_rate)?;
        let options = options(hip_center, smooth, band_fill, raw)?;
        let generator = &self.inner;
        let result = py.detach(|| match &input {
            Input::Path(path) => generator.generate(
                Speech::File {
                    path,
                    limits: AudioLimits::DEFAULT,
                },
                &options,
            ),
            Input::Samples(audio) => generator.generate(Speech::Audio(audio), &options),
        });
        let motion = result.map_err(|e| generate_error(e, input.path()))?;
        if let gesture_core::motion::Provenance::Generated {
            source_rate: Some(rate),
            ..
        } = motion.provenance()
        {
            warn(py, generator.input_warnings(*rate, &options), input.path())?;
        }
        let motion = match input.path().and_then(Path::file_stem) {
            Some(stem) => motion.with_name(stem.to_string_lossy()),
            None => motion,
        };
        Ok(PyMotion::new(motion))
    }

    /// A live stream of audio at `sample_rate`: `push(samples)` gives the frames that became
    /// final, `finish()` the rest; the frames are post-processed as `generate` would have them.
    #[pyo3(signature = (sample_rate, *, hip_center=None, smooth=None, band_fill=true))]
    fn stream(
        &self,
        sample_rate: u32,
        hip_center: Option<bool>,
        smooth: Option<&str>,
        band_fill: bool,
    ) -> PyResult<PyStream> {
        let options = options(hip_center, smooth, band_fill, false)?;
        let config = StreamConfig {
            band_fill,
            ..StreamConfig::default()
        };
        let stream = MotionStream::new(Arc::clone(&self.inner), sample_rate, config, &options)
            .map_err(|e| generate_error(e, None))?;
        Ok(PyStream {
            sample_rate,
            lookahead_s: stream.lookahead_s(),
            inner: Mutex::new(Some(stream)),
        })
    }

    /// The model's features of `speech` (a path, or samples at `sample_rate`): what its
    /// networks read, float32 `[frames, dims]`, before normalisation.
    #[pyo3(signature = (speech, sample_rate=None, *, band_fill=true))]
    fn features<'py>(
        &self,
        py: Python<'py>,
        speech: &Bound<'py, PyAny>,
        sample_rate: Option<u32>,
        band_fill: bool,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let input = audio::input(speech, sample_rate)?;
        let options = options(None, None, band_fill, false)?;
        let generator = &self.inner;
        let features = py
            .detach(|| match &input {
                Input::Path(path) => {
                    let mut file = gesture_features::FileSource::new(path, &AudioLimits::DEFAULT);
                    generator.features_from(&mut file, &options).map(|(f, _)| f)
                }
                Input::Samples(audio) => generator.features(audio, &options),
            })
            .map_err(|e| generate_error(e, input.path()))?;
        crate::arrays::matrix(py, &features.data)
    }

    /// The model's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.bundle().manifest().name.clone()
    }

    /// The model's system: `aud2repr2pose`, `aud2pose` or `aud2motion`.
    #[getter]
    fn system(&self) -> String {
        serde_json::to_value(self.inner.bundle().manifest().system)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    }

    /// Motion frames per second.
    #[getter]
    fn fps(&self) -> f64 {
        self.inner.bundle().manifest().fps
    }

    /// The sample rate the model's features are computed at (`None`: the audio's own).
    #[getter]
    fn sample_rate(&self) -> Option<u32> {
        self.inner.bundle().manifest().features.sample_rate
    }

    /// The joints of the model's skeleton.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        let m = self.inner.bundle().manifest();
        m.motion.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Each joint's parent index (`None` for the root).
    #[getter]
    fn parents(&self) -> Vec<Option<usize>> {
        let m = self.inner.bundle().manifest();
        m.motion.joints.iter().map(|j| j.parent).collect()
    }

    fn __repr__(&self) -> String {
        let m = self.inner.bundle().manifest();
        format!(
            "<gesture.Generator {} ({}, {} joints at {} fps)>",
            m.name,
            self.system(),
            m.motion.joints.len(),
            m.fps
        )
    }
}

/// Live generation: audio pushed as it arrives, motion frames out as soon as their look-ahead
/// is there (made by `Generator.stream`).
#[pyclass(name = "Stream", module = "gesture", frozen)]
pub struct PyStream {
    sample_rate: u32,
    lookahead_s: f64,
    inner: Mutex<Option<MotionStream<Arc<Generator>>>>,
}

impl PyStream {
    /// Runs `f` on the stream (GIL released), or raises `StreamError` once it has finished.
    fn with<T: Send>(
        &self,
        py: Python<'_>,
        take: bool,
        f: impl FnOnce(&mut Option<MotionStream<Arc<Generator>>>) -> Result<T, GenerateError> + Send,
    ) -> PyResult<T> {
        py.detach(|| {
            let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
            if guard.is_none() {
                return Err(errors::raise(
                    Kind::Stream,
                    "the stream has finished: start another with Generator.stream()",
                ));
            }
            let result = f(&mut guard);
            if take || result.is_err() {
                // A stream that refused its input is over, as a server closes such a stream.
                *guard = None;
            }
            result.map_err(|e| generate_error(e, None))
        })
    }
}

#[pymethods]
impl PyStream {
    /// Feeds the next samples (mono, or `[samples, channels]`, at the stream's rate); returns
    /// the frames that became final, float32 `[k, joints, 3]` in cm (`k` may be 0).
    fn push<'py>(
        &self,
        py: Python<'py>,
        samples: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let audio = match audio::input(samples, Some(self.sample_rate))? {
            Input::Samples(a) => a,
            Input::Path(p) => {
                return Err(errors::raise(
                    Kind::Argument,
                    format!(
                        "{}: push takes samples, not a file (Generator.generate reads files)",
                        p.display()
                    ),
                ))
            }
        };
        let rows = self.with(py, false, |s| {
            s.as_mut().expect("checked").push(&audio.samples)
        })?;
        crate::arrays::cube(py, &rows_to_positions(&rows))
    }

    /// Ends the stream: the frames not given out yet, float32 `[k, joints, 3]`.
    fn finish<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let rows = self.with(py, true, |s| s.take().expect("checked").finish())?;
        crate::arrays::cube(py, &rows_to_positions(&rows))
    }

    /// Seconds of speech after a frame's end that the frame waits for.
    #[getter]
    fn lookahead_s(&self) -> f64 {
        self.lookahead_s
    }

    /// The stream's sample rate.
    #[getter]
    fn sample_rate(&self) -> u32 {
        self.sample_rate
    }
}
