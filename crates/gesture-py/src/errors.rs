//! The package's exceptions: `gesture.GestureError` and one subclass per kind of failure, each
//! carrying the message `gesture-cli` prints for the same failure (an error and its causes
//! joined by `": "`, as the CLI's `error: …` line has them).

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use std::error::Error;

create_exception!(
    gesture,
    GestureError,
    PyException,
    "Base class of every error the gesture package raises."
);
create_exception!(
    gesture,
    AudioError,
    GestureError,
    "Audio that cannot be read or analysed: a missing or undecodable file, too short, NaN samples."
);
create_exception!(
    gesture,
    ModelError,
    GestureError,
    "A model bundle that cannot be loaded or run."
);
create_exception!(
    gesture,
    MotionError,
    GestureError,
    "A motion file (BVH, .npy and sidecar) that cannot be read, or motion that does not fit."
);
create_exception!(
    gesture,
    OutputError,
    GestureError,
    "An output that cannot be written: it exists (without force=True), or the format is unknown."
);
create_exception!(
    gesture,
    EvaluationError,
    GestureError,
    "An evaluation that cannot be made: unpaired sequences, other skeletons, bad options."
);
create_exception!(
    gesture,
    StreamError,
    GestureError,
    "A stream used after finish(), or fed samples it refuses."
);
create_exception!(
    gesture,
    ArgumentError,
    GestureError,
    "An argument with a value the package does not take (an unknown preset, a bad rate)."
);

/// Which exception class a failure raises.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Kind {
    Audio,
    Model,
    Motion,
    Output,
    Evaluation,
    Stream,
    Argument,
}

/// An error and its causes, as `anyhow`'s `{:#}` prints them in the CLI.
pub(crate) fn message(e: &(dyn Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// The exception of `kind` with `text`.
pub(crate) fn raise(kind: Kind, text: impl Into<String>) -> PyErr {
    let text = text.into();
    match kind {
        Kind::Audio => AudioError::new_err(text),
        Kind::Model => ModelError::new_err(text),
        Kind::Motion => MotionError::new_err(text),
        // The CLI's flag is the package's keyword argument.
        Kind::Output => OutputError::new_err(text.replace("--force", "force=True")),
        Kind::Evaluation => EvaluationError::new_err(text),
        Kind::Stream => StreamError::new_err(text),
        Kind::Argument => ArgumentError::new_err(text),
    }
}

/// The exception of `kind` for `e`.
pub(crate) fn from(kind: Kind, e: impl Error + 'static) -> PyErr {
    raise(kind, message(&e))
}

/// The exception of `kind` for `e`, after `context` (as the CLI's `.context(…)` adds it).
pub(crate) fn within(kind: Kind, context: &str, e: impl Error + 'static) -> PyErr {
    raise(kind, format!("{context}: {}", message(&e)))
}

/// Adds the exception classes to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("GestureError", py.get_type::<GestureError>())?;
    m.add("AudioError", py.get_type::<AudioError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("MotionError", py.get_type::<MotionError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    m.add("EvaluationError", py.get_type::<EvaluationError>())?;
    m.add("StreamError", py.get_type::<StreamError>())?;
    m.add("ArgumentError", py.get_type::<ArgumentError>())?;
    Ok(())
}
