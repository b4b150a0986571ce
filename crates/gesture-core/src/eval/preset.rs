//! [`Preset`]: which conventions an evaluation follows, [`Report`]: what either preset computed,
//! and [`evaluate_preset`], the one entry point for both.

use super::genea::{self, Genea2022Report};
use super::{evaluate, EvalError, EvalOptions, EvalReport, SystemInput};
use crate::Motion;
use serde::Serialize;
use std::fmt;

/// The conventions an evaluation follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Preset {
    /// The paper's measures (SPEC §6): APE, MAE, speed / acceleration / jerk at the data's frame
    /// rate, per-sequence and pooled speed-histogram Hellinger distances, reduced CCA. The
    /// default; everything in [`EvalOptions`] applies.
    #[default]
    Paper,
    /// The GENEA 2022 challenge's numerical evaluation scripts
    /// (`genea-workshop/genea_numerical_evaluations`), reproduced convention for convention:
    /// see [`Genea2022Report`]. [`EvalOptions`] must be left at its defaults.
    Genea2022,
}

impl Preset {
    /// Every preset, in the order `--help` lists them.
    pub const ALL: [Preset; 2] = [Preset::Paper, Preset::Genea2022];

    /// Parses a preset's [name](Preset::name): `paper` or `genea2022`.
    pub fn parse(text: &str) -> Result<Preset, EvalError> {
        let wanted = text.trim();
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == wanted)
            .ok_or_else(|| EvalError::InvalidOption {
                option: "--preset",
                value: text.to_string(),
                reason: format!(
                    "expected one of {}",
                    Preset::ALL.map(Preset::name).join(", ")
                ),
            })
    }

    /// The preset's name as `--preset` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Genea2022 => "genea2022",
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What an evaluation computed, under either preset. Serialises as the preset's own report, so
/// the paper preset's JSON is exactly [`EvalReport`]'s; the GENEA report carries
/// `"preset": "genea2022"`.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
#[non_exhaustive]
pub enum Report {
    /// The paper preset's report.
    Paper(EvalReport),
    /// The GENEA 2022 preset's report.
    Genea2022(Genea2022Report),
}

impl Report {
    /// The preset that produced the report.
    pub fn preset(&self) -> Preset {
        match self {
            Report::Paper(_) => Preset::Paper,
            Report::Genea2022(_) => Preset::Genea2022,
        }
    }

    /// The report as text tables (what `gesture-cli eval` prints).
    pub fn table(&self) -> String {
        match self {
            Report::Paper(r) => r.table(),
            Report::Genea2022(r) => r.table(),
        }
    }

    /// The paper preset's report, when it is one (the speed-histogram plot draws it).
    pub fn as_paper(&self) -> Option<&EvalReport> {
        match self {
            Report::Paper(r) => Some(r),
            Report::Genea2022(_) => None,
        }
    }

    /// The GENEA 2022 preset's report, when it is one.
    pub fn as_genea2022(&self) -> Option<&Genea2022Report> {
        match self {
            Report::Genea2022(r) => Some(r),
            Report::Paper(_) => None,
        }
    }
}

/// Evaluates every system against the reference under `preset`. [`Preset::Paper`] is
/// [`evaluate`]; [`Preset::Genea2022`] refuses any `options` field changed from its default
/// ([`EvalError::PresetOptions`] names them), since the GENEA scripts have no such settings.
pub fn evaluate_preset(
    reference: &[Motion],
    systems: &[SystemInput],
    preset: Preset,
    options: &EvalOptions,
) -> Result<Report, EvalError> {
    match preset {
        Preset::Paper => evaluate(reference, systems, options).map(Report::Paper),
        Preset::Genea2022 => {
            let changed = changed_options(options);
            if !changed.is_empty() {
                return Err(EvalError::PresetOptions {
                    preset: preset.name(),
                    options: changed,
                });
            }
            genea::evaluate(reference, systems).map(Report::Genea2022)
        }
    }
}

/// The fields of `options` that differ from [`EvalOptions::default`].
fn changed_options(options: &EvalOptions) -> Vec<&'static str> {
    let d = EvalOptions::default();
    [
        ("joints", options.joints != d.joints),
        ("time_base", options.time_base != d.time_base),
        ("bins", options.bins != d.bins),
        ("histogram_sets", options.histogram_sets != d.histogram_sets),
        ("cca", options.cca != d.cca),
    ]
    .into_iter()
    .filter_map(|(name, changed)| changed.then_some(name))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{JointSet, TimeBase};

    #[test]
    fn presets_parse_by_name() {
        for p in Preset::ALL {
            assert_eq!(Preset::parse(p.name()).expect("known"), p);
        }
        assert_eq!(Preset::default(), Preset::Paper);
        let e = Preset::parse("genea2020").expect_err("unknown");
        assert!(e.is_usage());
        assert!(e.to_string().contains("paper, genea2022"), "{e}");
    }

    #[test]
    fn genea2022_refuses_changed_options_by_name() {
        let m = Motion::new(ndarray::Array2::zeros((10, 12)), 30.0)
            .expect("motion")
            .with_name("a");
        let sys = SystemInput {
            name: "s".into(),
            sequences: vec![m.clone()],
        };
        let options = EvalOptions {
            joints: JointSet::Wrists,
            time_base: TimeBase::PerFrame,
            ..EvalOptions::default()
        };
        let e = evaluate_preset(&[m], &[sys], Preset::Genea2022, &options).expect_err("refused");
        assert!(e.is_usage());
        let msg = e.to_string();
        assert!(
            msg.contains("genea2022") && msg.contains("joints, time_base"),
            "{msg}"
        );
    }
}
