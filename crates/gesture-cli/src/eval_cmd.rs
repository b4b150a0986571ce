//! `gesture-cli eval`: turns arguments into evaluation options, runs `gesture_core::eval`, prints
//! the paper-style table and writes `--json` / `--plot`.

use crate::usage::usage;
use anyhow::{Context, Result};
use clap::{ArgAction, Args};
use gesture_core::eval::{self, BinSpec, EvalOptions, EvalReport, SystemInput};
use gesture_core::metrics::{CcaOptions, JointSet, MeanStd, TimeBase};
use std::io::Write;
use std::path::{Path, PathBuf};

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
    #[command(flatten)]
    limits: crate::limits::BvhLimitArgs,
}

impl EvalArgs {
    /// Groups the `--predicted` values by occurrence, from the `eval` subcommand's matches.
    pub fn group_predicted(&mut self, matches: &clap::ArgMatches) {
        if let Ok(Some(groups)) = matches.try_get_occurrences::<PathBuf>("predicted") {
            self.predicted_sets = groups.map(|g| g.cloned().collect()).collect();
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
pub fn run(args: EvalArgs) -> Result<u8> {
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
    let reference = eval::load_set_with(&args.reference, args.fps, &args.limits.limits())
        .context("reading --reference")?;
    let mut systems = Vec::with_capacity(predicted.len());
    for (i, paths) in predicted.iter().enumerate() {
        let name = args
            .name
            .get(i)
            .cloned()
            .unwrap_or_else(|| default_name(paths, i));
        if systems.iter().any(|s: &SystemInput| s.name == name) {
            return Err(usage(format!(
                "two --predicted sets are named '{name}': give each a --name"
            )));
        }
        let sequences = eval::load_set_with(paths, args.fps, &args.limits.limits())
            .with_context(|| format!("reading --predicted set '{name}'"))?;
        systems.push(SystemInput { name, sequences });
    }
    let report = eval::evaluate(&reference, &systems, &options)?;
    crate::output::print_stdout(&render_table(&report))?;
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report).context("serialising the report")?;
        crate::output::write_atomic(path, args.force, |w| Ok(writeln!(w, "{text}")?))?;
    }
    if let Some(path) = &args.plot {
        crate::output::write_atomic_path(path, args.force, |tmp| {
            Ok(gesture_render::plot::draw(&report, tmp)?)
        })?;
    }
    Ok(0)
}

/// A set's name: its directory's name (or the parent directory of its first file).
fn default_name(paths: &[PathBuf], index: usize) -> String {
    let dir = match paths {
        [one] if one.is_dir() => Some(one.as_path()),
        _ => paths.first().and_then(|p| p.parent()),
    };
    dir.and_then(Path::file_name)
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| format!("system {}", index + 1))
}

fn fmt_stat(s: Option<&MeanStd>, digits: usize) -> String {
    match s {
        Some(s) if s.n > 0 => format!("{:.*} ± {:.*}", digits, s.mean, digits, s.std),
        _ => "n/a".into(),
    }
}

/// The paper-style tables: APE / speed / acc / jerk, then Hellinger distances, then extras.
fn render_table(r: &EvalReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let rows: Vec<&gesture_core::eval::SystemReport> =
        std::iter::once(&r.reference).chain(&r.systems).collect();
    let width = rows
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(12)
        .max(12)
        + 2;
    let _ = writeln!(
        out,
        "{} sequences at {} fps; joints: {} ({}); mean ± std over sequences",
        r.sequences.len(),
        r.fps,
        r.joints,
        r.joint_count
    );
    let head = [
        "APE (cm)".to_string(),
        format!("speed ({})", r.reference.speed.unit),
        format!("acc ({})", r.reference.acceleration.unit),
        format!("jerk ({})", r.reference.jerk.unit),
    ];
    let _ = write!(out, "\n{:width$}", "system");
    for h in &head {
        let _ = write!(out, "{h:>22}");
    }
    out.push('\n');
    for s in &rows {
        let ape = if s.ape.is_none() && s.name == r.reference.name {
            "0".to_string()
        } else {
            fmt_stat(s.ape.as_ref(), 2)
        };
        let _ = writeln!(
            out,
            "{:width$}{:>22}{:>22}{:>22}{:>22}",
            s.name,
            ape,
            fmt_stat(Some(&s.speed), 2),
            fmt_stat(Some(&s.acceleration), 2),
            fmt_stat(Some(&s.jerk), 2)
        );
    }

    let _ = writeln!(
        out,
        "\nHellinger distance between speed histograms: per sequence mean ± std [pooled]"
    );
    let _ = write!(out, "{:width$}", "system");
    for set in &r.histogram_sets {
        let _ = write!(out, "{:>28}", set.set);
    }
    out.push('\n');
    for s in &rows {
        let _ = write!(out, "{:width$}", s.name);
        for h in &s.hellinger {
            let cell = if h.available {
                let pooled = h.pooled.map_or("n/a".into(), |p| format!("{p:.3}"));
                format!("{} [{pooled}]", fmt_stat(h.per_sequence.as_ref(), 3))
            } else {
                "n/a".into()
            };
            let _ = write!(out, "{cell:>28}");
        }
        out.push('\n');
    }
    let _ = writeln!(out, "\nBins ({}):", r.bins_mode);
    for set in &r.histogram_sets {
        match &set.bins {
            Some(b) => {
                let outside: Vec<String> = rows
                    .iter()
                    .filter_map(|s| {
                        let h = s.hellinger.iter().find(|h| h.set == set.set)?;
                        Some(format!(
                            "{} {:.1}%",
                            s.name,
                            100.0 * h.outside_fraction.unwrap_or(f64::NAN)
                        ))
                    })
                    .collect();
                let _ = writeln!(
                    out,
                    "  {} ({} joints): {:.3}..{:.3} {}, {} bins; outside: {}",
                    set.set,
                    set.joints,
                    b.min,
                    b.max,
                    set.unit,
                    b.count,
                    outside.join(", ")
                );
            }
            None => {
                let _ = writeln!(
                    out,
                    "  {}: unavailable ({})",
                    set.set,
                    set.note.as_deref().unwrap_or("")
                );
            }
        }
    }
    if !r.systems.is_empty() {
        let _ = writeln!(
            out,
            "\n{:width$}{:>22}{:>22}",
            "system",
            "MAE (cm)",
            format!("CCA ({} PCs)", r.cca_components)
        );
        for s in &r.systems {
            let cca = match (&s.cca, s.cca_undefined) {
                (c, 0) => fmt_stat(c.as_ref(), 3),
                (c, n) => format!("{} ({n} undef.)", fmt_stat(c.as_ref(), 3)),
            };
            let _ = writeln!(
                out,
                "{:width$}{:>22}{:>22}",
                s.name,
                fmt_stat(s.mae.as_ref(), 2),
                cca
            );
        }
    }
    out
}
