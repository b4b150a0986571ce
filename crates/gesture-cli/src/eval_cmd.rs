//! `gesture-cli eval`: turns arguments into evaluation options, runs `gesture_core::eval` under
//! the chosen `--preset`, prints its table and writes `--json` / `--plot`.

use crate::usage::usage;
use anyhow::{Context, Result};
use clap::{ArgAction, Args};
use gesture_core::eval::{self, BinSpec, EvalOptions, Preset, SystemInput};
use gesture_core::metrics::{CcaOptions, JointSet, TimeBase};
use gesture_core::motion::read::LoadOptions;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `gesture-cli eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Reference ("ground truth") sequences: a directory or files. `.npy` positions in cm,
    /// `[frames, joints*3]`, float32/64, with an optional `X.json` sidecar
    /// (`{"joints": [{"name": ...}, ...], "fps": 20}`).
    #[arg(long, required = true, num_args = 1..)]
    reference: Vec<PathBuf>,
    /// One predicted set (a system): a directory or files, paired with the reference by base
    /// name. Repeat `--predicted` for several systems.
    #[arg(long, required = true, num_args = 1.., action = ArgAction::Append)]
    predicted: Vec<PathBuf>,
    /// The `--predicted` values grouped per occurrence (one group per system); filled by
    /// [`EvalArgs::group_predicted`], since clap's derive flattens repeated multi-value options.
    #[arg(skip)]
    predicted_sets: Vec<Vec<PathBuf>>,
    /// Name of each `--predicted` set, in order (default: its directory name).
    #[arg(long, action = ArgAction::Append)]
    name: Vec<String>,
    /// Joints APE, speed/acc/jerk and CCA are computed over: all, elbows, wrists or
    /// comma-separated joint names.
    #[arg(long, default_value = "all")]
    joints: String,
    /// Write the full report (per-sequence figures, histograms, bins) as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw the speed histograms of every set against the reference (paper Figs. 5/6); .png or
    /// .svg. Needs a TrueType font (fonts-dejavu-core, or set GESTURE_FONT).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Overwrite an existing --json or --plot file.
    #[arg(long)]
    force: bool,
    /// Units of speed / acceleration / jerk: cm/s (cm/s, cm/s², cm/s³) or per-frame.
    #[arg(long, default_value = "cm/s", value_parser = ["cm/s", "per-frame"])]
    units: String,
    /// Speed-histogram bins: auto (0 to the reference's 99.5th percentile, 40 bins), paper
    /// (0-20 cm/s, 1 cm/s bins) or MIN:MAX:N in the chosen units.
    #[arg(long, default_value = "auto")]
    bins: String,
    /// Frame rate of inputs whose sidecar does not state one.
    #[arg(long, default_value_t = 20.0)]
    fps: f64,
    /// Principal components kept per sequence before CCA (0 keeps all).
    #[arg(long, default_value_t = 10)]
    cca_components: usize,
    /// Which conventions to follow: paper (the paper's measures, the default) or genea2022 (the
    /// GENEA 2022 challenge's numerical evaluation scripts: AA, AJ, velocity-histogram
    /// Hellinger distance, CCA; see docs/genea2022.md). genea2022 takes none of --joints,
    /// --units, --bins, --cca-components, --plot, and reads BVH at 30 fps unless --fps is given.
    #[arg(long, default_value = "paper")]
    preset: String,
    /// The flags given on the command line (not left at their defaults); filled by
    /// [`EvalArgs::group_predicted`].
    #[arg(skip)]
    given: Vec<&'static str>,
    #[command(flatten)]
    limits: crate::limits::BvhLimitArgs,
}

/// Flags whose values only the paper preset uses, by clap id and flag.
const PAPER_ONLY: [(&str, &str); 5] = [
    ("joints", "--joints"),
    ("units", "--units"),
    ("bins", "--bins"),
    ("cca_components", "--cca-components"),
    ("plot", "--plot"),
];

impl EvalArgs {
    /// Groups the `--predicted` values by occurrence, and notes which flags were given on the
    /// command line, from the `eval` subcommand's matches.
    pub fn group_predicted(&mut self, matches: &clap::ArgMatches) {
        if let Ok(Some(groups)) = matches.try_get_occurrences::<PathBuf>("predicted") {
            self.predicted_sets = groups.map(|g| g.cloned().collect()).collect();
        }
        let given =
            |id: &str| matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
        self.given = PAPER_ONLY
            .iter()
            .chain(&[("fps", "--fps")])
            .filter(|(id, _)| given(id))
            .map(|&(_, flag)| flag)
            .collect();
    }

    /// Whether `flag` was given on the command line. Without matches (`given` never filled),
    /// a flag counts as given when its value differs from the default.
    fn was_given(&self, flag: &str) -> bool {
        if !self.given.is_empty() {
            return self.given.contains(&flag);
        }
        match flag {
            "--joints" => self.joints != "all",
            "--units" => self.units != "cm/s",
            "--bins" => self.bins != "auto",
            "--cca-components" => self.cca_components != 10,
            "--plot" => self.plot.is_some(),
            "--fps" => self.fps != 20.0,
            _ => false,
        }
    }

    fn predicted_groups(&self) -> Vec<Vec<PathBuf>> {
        if self.predicted_sets.is_empty() {
            // Not grouped by the caller: each value is one system.
            self.predicted.iter().map(|p| vec![p.clone()]).collect()
        } else {
            self.predicted_sets.clone()
        }
    }
}

/// Exit code for an error returned by [`run`]: 2 for usage/setup errors, 1 for failed inputs.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    crate::usage::exit_code(err)
}

/// Runs the evaluation; returns the exit code (0) or an error for [`exit_code`].
pub fn run(mut args: EvalArgs) -> Result<u8> {
    let preset = Preset::parse(&args.preset)?;
    if preset == Preset::Genea2022 {
        let refused: Vec<&str> = PAPER_ONLY
            .iter()
            .map(|&(_, flag)| flag)
            .filter(|flag| args.was_given(flag))
            .collect();
        if !refused.is_empty() {
            return Err(usage(format!(
                "--preset genea2022 does not take {}: the GENEA scripts have no such settings",
                refused.join(", ")
            )));
        }
        if !args.was_given("--fps") {
            // bvh2npy.py's DownSampler: the scripts' positions are at 30 fps.
            args.fps = eval::genea::ASSUMED_FPS;
        }
    }
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(usage(format!(
            "--fps {} must be a positive number",
            args.fps
        )));
    }
    let predicted = args.predicted_groups();
    if args.name.len() > predicted.len() {
        return Err(usage(format!(
            "{} --name given for {} --predicted sets",
            args.name.len(),
            predicted.len()
        )));
    }
    if let Some(plot) = &args.plot {
        gesture_render::plot::check_path(plot)?;
    }
    for path in args.json.iter().chain(&args.plot) {
        crate::output::check_overwrite(path, args.force)?;
    }
    let options = EvalOptions {
        joints: JointSet::parse(&args.joints),
        time_base: if args.units == "per-frame" {
            TimeBase::PerFrame
        } else {
            TimeBase::PerSecond
        },
        bins: BinSpec::parse(&args.bins)?,
        cca: CcaOptions {
            components: args.cca_components,
            ..CcaOptions::default()
        },
        ..EvalOptions::default()
    };
    // Every set at --fps: BVH takes resampled in their rotations, the rate of a .npy without one.
    let load = LoadOptions {
        bvh_fps: Some(args.fps),
        default_fps: args.fps,
        limits: args.limits.limits(),
    };
    let reference = eval::load_set(&args.reference, &load).context("reading --reference")?;
    let mut systems = Vec::with_capacity(predicted.len());
    for (i, paths) in predicted.iter().enumerate() {
        let name = args
            .name
            .get(i)
            .cloned()
            .unwrap_or_else(|| eval::set_name(paths, i));
        if systems.iter().any(|s: &SystemInput| s.name == name) {
            return Err(usage(format!(
                "two --predicted sets are named '{name}': give each a --name"
            )));
        }
        let sequences = eval::load_set(paths, &load)
            .with_context(|| format!("reading --predicted set '{name}'"))?;
        systems.push(SystemInput { name, sequences });
    }
    let report = eval::evaluate_preset(&reference, &systems, preset, &options)?;
    crate::output::print_stdout(&report.table())?;
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report).context("serialising the report")?;
        crate::output::write_atomic(path, args.force, |w| Ok(writeln!(w, "{text}")?))?;
    }
    if let Some(path) = &args.plot {
        crate::output::write_atomic_path(path, args.force, |tmp| {
            let paper = report
                .as_paper()
                .ok_or_else(|| usage("--plot draws the paper preset's histograms only"))?;
            Ok(gesture_render::plot::draw(paper, tmp)?)
        })?;
    }
    Ok(0)
}
