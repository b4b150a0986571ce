//! `gesture.evaluate`: motion against a reference, the report `gesture-cli eval --json` writes.

use crate::errors::{self, Kind};
use crate::motion::{check_fps, PyMotion};
use gesture_core::eval::{self, BinSpec, EvalError, EvalOptions, Preset, SystemInput};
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

/// Evaluates `predicted` against `reference` and returns the report as a dict: exactly what
/// `gesture-cli eval --json` writes for the same sets and options.
///
/// `reference` is a directory, files, or `Motion` objects (a list of any of them); `predicted`
/// one such set (named after its directory) or a dict `{name: set}` of several systems.
/// Sequences pair by name (a file's base name, `Motion.name`). `preset` is `"paper"` (the
/// default: the paper's measures) or `"genea2022"` (the GENEA 2022 challenge's numerical
/// evaluation scripts). `joints` (default `"all"`), `units` (`"cm/s"` or `"per-frame"`), `bins`
/// (`"auto"`, `"paper"` or `"MIN:MAX:N"`) and `cca_components` (default 10) are the paper
/// preset's, as the CLI's options of the same names; `fps` is the rate BVH files are read at
/// (default 20, or 30 under genea2022, as the CLI).
#[pyfunction]
#[pyo3(signature = (reference, predicted, preset=None, *, joints=None, units=None, bins=None,
    fps=None, cca_components=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    predicted: &Bound<'py, PyAny>,
    preset: Option<&str>,
    joints: Option<&str>,
    units: Option<&str>,
    bins: Option<&str>,
    fps: Option<f64>,
    cca_components: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let preset =
        Preset::parse(preset.unwrap_or("paper")).map_err(|e| errors::from(Kind::Argument, e))?;
    if preset == Preset::Genea2022 {
        let given = [
            (joints.is_some(), "joints"),
            (units.is_some(), "units"),
            (bins.is_some(), "bins"),
            (cca_components.is_some(), "cca_components"),
        ];
        let options: Vec<&'static str> = given
            .iter()
            .filter(|(on, _)| *on)
            .map(|(_, n)| *n)
            .collect();
        if !options.is_empty() {
            let e = EvalError::PresetOptions {
                preset: preset.name(),
                options,
            };
            return Err(errors::from(Kind::Argument, e));
        }
    }
    let fps = check_fps(fps.unwrap_or(match preset {
        Preset::Genea2022 => eval::genea::ASSUMED_FPS,
        _ => 20.0,
    }))?;
    let time_base = match units.unwrap_or("cm/s") {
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
        joints: JointSet::parse(joints.unwrap_or("all")),
        time_base,
        bins: BinSpec::parse(bins.unwrap_or("auto"))
            .map_err(|e| errors::from(Kind::Argument, e))?,
        cca: CcaOptions {
            components: cca_components.unwrap_or(CcaOptions::default().components),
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
            let name = name.unwrap_or_else(|| eval::set_name(&set.paths, i));
            let context = format!("reading --predicted set '{name}'");
            let sequences = load(set, &load_options, &context)?;
            systems.push(SystemInput { name, sequences });
        }
        let report = eval::evaluate_preset(&reference, &systems, preset, &options)
            .map_err(|e| errors::from(Kind::Evaluation, e))?;
        serde_json::to_string(&report).map_err(|e| errors::from(Kind::Evaluation, e))
    })?;
    py.import("json")?.call_method1("loads", (report,))
}
