//! `gesture-cli features`: audio files → feature matrices (`.npy` float32 `[frames, dims]` or CSV).

use crate::output::print_stdout;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use gesture_features::presets::{preset, PRESETS};
use gesture_features::{extract_from, silence_vector, FeatureConfig, FileSource};
use std::path::{Path, PathBuf};

/// Arguments of `gesture-cli features`.
#[derive(Debug, Args)]
pub struct FeaturesArgs {
    /// Audio files (WAV, FLAC, MP3, Ogg Vorbis, …; the format is read from the content).
    pub inputs: Vec<PathBuf>,
    /// A named feature set (see --list).
    #[arg(long, conflicts_with = "config")]
    pub preset: Option<String>,
    /// A feature configuration as JSON (as `--print-config` writes it).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output file (one input) or directory (several inputs; files named after the inputs).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Npy)]
    pub format: Format,
    /// Overwrite existing outputs.
    #[arg(long)]
    pub force: bool,
    /// List the presets with their dimensions and exit.
    #[arg(long)]
    pub list: bool,
    /// Print the configuration (preset or file) as JSON and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Print the feature vector of silence (the padding of context windows) as JSON and exit.
    #[arg(long)]
    pub print_padding: bool,
    /// Parallel jobs for several inputs (default: all cores).
    #[arg(short, long)]
    pub jobs: Option<usize>,
    /// Threads for the work, shared by the jobs: one recording's frames and feature blocks are
    /// spread over them (default: all cores). Results are bit-identical for any number.
    #[arg(long)]
    pub threads: Option<std::num::NonZeroUsize>,
    #[command(flatten)]
    pub limits: crate::limits::AudioLimitArgs,
}

/// Output formats of `features`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// NumPy `.npy`, float32, `[frames, dims]`.
    Npy,
    /// Comma-separated values with a header of column names.
    Csv,
}

impl Format {
    fn extension(self) -> &'static str {
        match self {
            Format::Npy => "npy",
            Format::Csv => "csv",
        }
    }
}

fn load_config(args: &FeaturesArgs) -> Result<FeatureConfig> {
    if let Some(path) = &args.config {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the configuration {}", path.display()))?;
        return FeatureConfig::from_json(&text).with_context(|| format!("{}", path.display()));
    }
    match &args.preset {
        Some(name) => Ok(preset(name)?),
        None => bail!("give --preset NAME or --config FILE.json (see --list)"),
    }
}

/// Runs the command; returns the process exit code (0 ok, 1 some inputs failed).
pub fn run(args: FeaturesArgs) -> Result<i32> {
    crate::memory::keep_briefly_for_short(&args.inputs);
    if args.list {
        let mut text = format!("{:<22} {:>4}  description\n", "preset", "dims");
        for (name, about) in PRESETS {
            let dims = preset(name)?.dims();
            text += &format!("{name:<22} {dims:>4}  {about}\n");
        }
        print_stdout(&text)?;
        return Ok(0);
    }
    let config = load_config(&args)?;
    if args.print_config {
        print_stdout(&format!("{}\n", config.to_json()))?;
        return Ok(0);
    }
    if args.print_padding {
        print_stdout(&format!(
            "{}\n",
            serde_json::to_string(&silence_vector(&config)?)?
        ))?;
        return Ok(0);
    }
    if args.inputs.is_empty() {
        bail!("no input files (give AUDIO... or --list)");
    }
    let Some(output) = &args.output else {
        bail!("give the output with -o (a file for one input, a directory for several)");
    };
    let outputs: Vec<PathBuf> = if args.inputs.len() == 1 && !output.is_dir() {
        vec![output.clone()]
    } else {
        if !output.is_dir() {
            bail!(
                "{} must be a directory for several inputs",
                output.display()
            );
        }
        args.inputs
            .iter()
            .map(|i| {
                output
                    .join(Path::new(i.file_stem().unwrap_or_default()))
                    .with_extension(args.format.extension())
            })
            .collect()
    };
    let pool = gesture_features::parallel::pool(crate::batch::jobs(args.threads.map(|n| n.get())))?;
    crate::batch::run(&pool, &args.inputs, crate::batch::jobs(args.jobs), |i| {
        one(&args.inputs[i], &outputs[i], &config, &args)
    })
}

fn one(input: &Path, output: &Path, config: &FeatureConfig, args: &FeaturesArgs) -> Result<()> {
    crate::output::check_overwrite(output, args.force)?;
    // In two passes over the file: an hour of speech is never held whole.
    let mut file = FileSource::new(input, &args.limits.limits());
    let (features, _) = extract_from(&mut file, config).map_err(|e| match e.path() {
        Some(_) => anyhow::Error::new(e),
        None => anyhow::Error::new(e).context(input.display().to_string()),
    })?;
    use gesture_core::output::{write_csv, write_npy};
    match args.format {
        Format::Npy => write_npy(output, &features.data, args.force)?,
        Format::Csv => write_csv(output, &features.columns, &features.data, args.force)?,
    }
    Ok(())
}
