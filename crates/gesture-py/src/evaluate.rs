//! `gesture.evaluate`: motion against a reference, the report `gesture-cli eval --json` writes.

use crate::errors::{self, Kind};
use crate::motion::{check_fps, PyMotion};
use gesture_core::eval::{self, BinSpec, EvalOptions, SystemInput};
use gesture_core::metrics::{CcaOptions, JointSet, TimeBase};
use gesture_core::motion::read::LoadOptions;
use gesture_core::Motion;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::path::PathBuf;

/// One set's inputs: files and directories to read, and motions already in memory.
#[derive(Default)]
struct SetInput {
    paths: Vec<PathBuf>,
    motions: Vec<Motion>,
}

/// A set given as a path, a `Motion`, or a list / tuple of them.
fn set_input(value: &Bound<'_, PyAny>, what: &str) -> PyResult<SetInput> {
    let mut set = SetInput::default();
    let items: Vec<Bound<'_, PyAny>> =
        if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
            value.try_iter()?.collect::<PyResult<_>>()?
        } else {
            vec![value.clone()]
        };
    for item in items {
        if let Ok(m) = item.cast::<PyMotion>() {
            set.motions.push(m.get().motion.clone());
        } else if let Ok(p) = item.extract::<PathBuf>() {
            set.paths.push(p);
        } else {
            return Err(errors::raise(
                Kind::Argument,
                format!(
                    "{what}: expected paths or gesture.Motion objects, got {}",
                    item.get_type().name()?
                ),
            ));
        }
    }
    if set.paths.is_empty() && set.motions.is_empty() {
        return Err(errors::raise(Kind::Argument, format!("{what} is empty")));
    }
    Ok(set)
}

/// Reads a set's files (as `gesture-cli eval` reads them) and adds its motions.
fn load(set: SetInput, options: &LoadOptions, context: &str) -> PyResult<Vec<Motion>> {
    let mut motions = match set.paths.is_empty() {
        true => Vec::new(),
        false => eval::load_set(&set.paths, options)
            .map_err(|e| errors::within(Kind::Evaluation, context, e))?,
    };
    motions.extend(set.motions);
    Ok(motions)
}

/// A set's name: its directory's name (or the parent directory of its first file), as the CLI
/// names an unnamed `--predicted` set.
fn default_name(paths: &[PathBuf], index: usize) -> String {
    let dir = match paths {
        [one] if one.is_dir() => Some(one.as_path()),
        _ => paths.first().and_then(|p| p.parent()),
    };
    dir.and_then(std::path::Path::file_name)
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| format!("system {}", index + 1))
}

/// Evaluates `predicted` against `reference` and returns the report as a dict: exactly what
/// `gesture-cli eval --json` writes for the same sets and options.
///
/// `reference` is a directory, files, or `Motion` objects (a list of any of them); `predicted`
/// one such set (named after its directory) or a dict `{name: set}` of several systems.
/// Sequences pair by name (a file's base name, `Motion.name`). `joints`, `units`
/// (`"cm/s"` or `"per-frame"`), `bins` (`"auto"`, `"paper"` or `"MIN:MAX:N"`), `fps` and
/// `cca_components` are the CLI's options of the same names; `preset` is `None` or `"paper"`.
#[pyfunction]
#[pyo3(signature = (reference, predicted, preset=None, *, joints="all", units="cm/s",
    bins="auto", fps=20.0, cca_components=10))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    predicted: &Bound<'py, PyAny>,
    preset: Option<&str>,
    joints: &str,
    units: &str,
    bins: &str,
    fps: f64,
    cca_components: usize,
) -> PyResult<Bound<'py, PyAny>> {
    match preset {
        None | Some("paper") => {}
        Some(other) => {
            return Err(errors::raise(
                Kind::Argument,
                format!("preset={other:?}: expected paper"),
            ))
        }
    }
    let fps = check_fps(fps)?;
    let time_base = match units {
        "cm/s" => TimeBase::PerSecond,
        "per-frame" => TimeBase::PerFrame,
        other => {
            return Err(errors::raise(
                Kind::Argument,
                format!("units={other:?}: expected cm/s or per-frame"),
            ))
        }
    };
    let options = EvalOptions {
        joints: JointSet::parse(joints),
        time_base,
        bins: BinSpec::parse(bins).map_err(|e| errors::from(Kind::Argument, e))?,
        cca: CcaOptions {
            components: cca_components,
            ..CcaOptions::default()
        },
        ..EvalOptions::default()
    };
    let reference = set_input(reference, "reference")?;
    let mut sets: Vec<(Option<String>, SetInput)> = Vec::new();
    if let Ok(dict) = predicted.cast::<PyDict>() {
        for (name, value) in dict.iter() {
            let name: String = name.extract()?;
            let set = set_input(&value, &format!("predicted set '{name}'"))?;
            sets.push((Some(name), set));
        }
    } else {
        sets.push((None, set_input(predicted, "predicted")?));
    }
    let load_options = LoadOptions {
        bvh_fps: Some(fps),
        default_fps: fps,
        ..LoadOptions::default()
    };
    let report = py.detach(|| -> PyResult<String> {
        let reference = load(reference, &load_options, "reading --reference")?;
        let mut systems: Vec<SystemInput> = Vec::with_capacity(sets.len());
        for (i, (name, set)) in sets.into_iter().enumerate() {
            let name = name.unwrap_or_else(|| default_name(&set.paths, i));
            let context = format!("reading --predicted set '{name}'");
            let sequences = load(set, &load_options, &context)?;
            systems.push(SystemInput { name, sequences });
        }
        let report = eval::evaluate(&reference, &systems, &options)
            .map_err(|e| errors::from(Kind::Evaluation, e))?;
        serde_json::to_string(&report).map_err(|e| errors::from(Kind::Evaluation, e))
    })?;
    py.import("json")?.call_method1("loads", (report,))
}
