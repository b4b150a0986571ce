//! `gesture-cli generate`: speech recordings → gestures (BVH on the model's skeleton, or joint
//! positions as npy / csv / json). Directories are processed in parallel; one bad file does not
//! stop the others; every output is written atomically and never overwritten without `--force`.

use crate::output::{check_overwrite, write_atomic, write_csv, write_npy};
use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, ValueEnum};
use gesture_core::generate::GenerateError;
use gesture_core::{Bundle, Generator, Stream};
use gesture_features::{decode_file_with, FileSource};
use ndarray::Array2;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Arguments of `gesture-cli generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Audio files or directories of them (WAV, FLAC, MP3, Ogg, …).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output file (one input) or directory (several inputs or a directory).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Model bundle directory (default: the model built into the binary).
    #[arg(short, long)]
    pub model: Option<PathBuf>,
    /// Output format (default: from the output's extension, else bvh).
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// Smoothing, overriding the model's default.
    #[arg(long, value_enum)]
    pub smooth: Option<Smooth>,
    /// Subtract the hip position from every joint (overrides the model's default).
    #[arg(long, overrides_with = "no_hip_center")]
    pub hip_center: bool,
    /// Keep the root's motion (overrides the model's default).
    #[arg(long)]
    pub no_hip_center: bool,
    /// Overwrite existing outputs.
    #[arg(long)]
    pub force: bool,
    /// Parallel jobs for directories (default: all cores).
    #[arg(short, long)]
    pub jobs: Option<usize>,
    /// Inputs are feature matrices (`.npy`, `[frames, dims]`) computed with the model's
    /// configuration (`gesture-cli features --config`), not audio.
    #[arg(long)]
    pub from_features: bool,
    /// Write the de-normalised network output without any post-processing (for checks).
    #[arg(long)]
    pub raw: bool,
    /// Do not add a noise floor to the empty band of audio below the model's sample rate.
    #[arg(long)]
    pub no_band_fill: bool,
    /// Feed the audio through the streaming API in pieces of this many milliseconds, as live
    /// input would arrive, instead of generating from the whole file (shows what a live agent
    /// would produce; see the streaming section of the README).
    #[arg(long, value_name = "MS", conflicts_with = "from_features")]
    pub stream: Option<u32>,
    /// Also write a preview next to each output, with the input speech: `--preview` or
    /// `--preview=mp4` (skeleton video, needs ffmpeg), `--preview=html` (a page that plays it).
    #[arg(long, value_enum, num_args = 0..=1, require_equals = true, default_missing_value = "mp4")]
    pub preview: Option<crate::preview::Preview>,
    #[command(flatten)]
    pub audio_limits: crate::limits::AudioLimitArgs,
    #[command(flatten)]
    pub bundle_limits: crate::limits::BundleLimitArgs,
}

/// Output formats of `generate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Animated BVH on the model's skeleton.
    Bvh,
    /// float32 `.npy`, `[frames, joints·3]`, cm, in the model's joint order.
    Npy,
    /// CSV with a header `Joint_x,Joint_y,Joint_z,…`.
    Csv,
    /// JSON: fps, joint names and parents, frames of positions.
    Json,
}

impl Format {
    fn extension(self) -> &'static str {
        match self {
            Format::Bvh => "bvh",
            Format::Npy => "npy",
            Format::Csv => "csv",
            Format::Json => "json",
        }
    }
    fn from_path(p: &Path) -> Option<Self> {
        match p.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "bvh" => Some(Format::Bvh),
            "npy" => Some(Format::Npy),
            "csv" => Some(Format::Csv),
            "json" => Some(Format::Json),
            _ => None,
        }
    }
}

/// Smoothing choices on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Smooth {
    /// No smoothing.
    None,
    /// Centred moving average over 5 frames.
    Ma5,
    /// One-Euro filter (20 Hz, min cutoff 0.1, beta 0.08, d-cutoff 1).
    Euro,
    /// Savitzky–Golay, window 9, order 3.
    Savgol,
}

const AUDIO_EXTENSIONS: &[&str] = &[
    "wav", "flac", "mp3", "ogg", "oga", "m4a", "mp4", "aac", "mkv", "webm", "aif", "aiff",
];

/// Expands directories into their audio (or `.npy`) files, sorted.
fn expand(inputs: &[PathBuf], from_features: bool) -> Result<(Vec<PathBuf>, bool)> {
    let mut files = Vec::new();
    let mut any_dir = false;
    for input in inputs {
        if input.is_dir() {
            any_dir = true;
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .with_context(|| format!("cannot list {}", input.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file()
                        && p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                            let e = e.to_ascii_lowercase();
                            if from_features {
                                e == "npy"
                            } else {
                                AUDIO_EXTENSIONS.contains(&e.as_str())
                            }
                        })
                })
                .collect();
            found.sort();
            if found.is_empty() {
                bail!("{} holds no audio files", input.display());
            }
            files.extend(found);
        } else {
            files.push(input.clone());
        }
    }
    Ok((files, any_dir))
}

/// Loads the model: a bundle directory, or the built-in one.
pub fn load_model(model: Option<&Path>, limits: &gesture_core::BundleLimits) -> Result<Bundle> {
    match model {
        Some(dir) => Bundle::load_with(dir, limits)
            .with_context(|| format!("cannot load the model {}", dir.display())),
        None => crate::default_model::load(),
    }
}

/// Runs the command; returns the exit code (0 ok, 1 some inputs failed).
pub fn run(args: GenerateArgs) -> Result<i32> {
    let bundle = load_model(args.model.as_deref(), &args.bundle_limits.limits())?;
    let (files, any_dir) = expand(&args.inputs, args.from_features)?;
    let format = args
        .format
        .or_else(|| {
            args.output
                .as_deref()
                .and_then(Format::from_path)
                .filter(|_| files.len() == 1 && !any_dir)
        })
        .unwrap_or(Format::Bvh);
    let outputs: Vec<PathBuf> = match &args.output {
        Some(o) if files.len() == 1 && !any_dir && !o.is_dir() => vec![o.clone()],
        Some(o) => {
            std::fs::create_dir_all(o).with_context(|| format!("cannot create {}", o.display()))?;
            files
                .iter()
                .map(|f| o.join(stem(f)).with_extension(format.extension()))
                .collect()
        }
        None => files
            .iter()
            .map(|f| f.with_extension(format.extension()))
            .collect(),
    };
    if args.preview == Some(crate::preview::Preview::Mp4) {
        crate::render::video::check_ffmpeg()?;
    }
    for (f, o) in files.iter().zip(&outputs) {
        if f == o || args.preview.is_some_and(|k| k.path(o) == *f) {
            bail!(
                "{} would overwrite its own input: choose another -o or --format",
                f.display()
            );
        }
    }
    let generator = Generator::new(bundle).with_band_fill(!args.no_band_fill);
    let failures = Mutex::new(Vec::<String>::new());
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let progress = (files.len() > 1).then(|| crate::progress::bar(files.len() as u64));
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(files.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= files.len() {
                    break;
                }
                let result = one(&generator, &files[i], &outputs[i], format, &args);
                if let Err(e) = result {
                    let msg = format!("{e:#}");
                    match &progress {
                        Some(p) => p.println(format!("error: {msg}")),
                        None => eprintln!("error: {msg}"),
                    }
                    failures
                        .lock()
                        .expect("no panics while held")
                        .push(files[i].display().to_string());
                }
                if let Some(p) = &progress {
                    p.inc(1);
                }
            });
        }
    });
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    let failures = failures.into_inner().expect("threads joined");
    if failures.is_empty() {
        if files.len() > 1 {
            eprintln!("{} files done", files.len());
        }
        Ok(0)
    } else {
        eprintln!(
            "{} of {} inputs failed: {}",
            failures.len(),
            files.len(),
            failures.join(", ")
        );
        Ok(1)
    }
}

fn stem(p: &Path) -> PathBuf {
    PathBuf::from(p.file_stem().unwrap_or_default())
}

/// Positions from feeding `audio` to a [`Stream`] in pieces of `ms` milliseconds.
fn streamed(
    gen: &Generator,
    audio: &gesture_features::Audio,
    ms: u32,
) -> Result<Array2<f32>, gesture_core::generate::GenerateError> {
    let mut stream = Stream::new(gen, audio.sample_rate)?;
    let piece = ((audio.sample_rate as u64 * ms as u64 / 1000) as usize).max(1);
    let mut parts = Vec::new();
    for chunk in audio.samples.chunks(piece) {
        parts.push(stream.push(chunk)?);
    }
    parts.push(stream.finish()?);
    let views: Vec<_> = parts.iter().map(|p| p.view()).collect();
    Ok(ndarray::concatenate(ndarray::Axis(0), &views).expect("same width"))
}

/// A generation error for `input`, naming the file once: decoding errors already name it.
fn with_file(e: GenerateError, input: &Path) -> anyhow::Error {
    match e {
        GenerateError::Features(f) if f.path().is_some() => f.into(),
        e => anyhow::Error::new(e).context(input.display().to_string()),
    }
}

fn one(
    gen: &Generator,
    input: &Path,
    output: &Path,
    format: Format,
    args: &GenerateArgs,
) -> Result<()> {
    check_overwrite(output, args.force)?;
    if let Some(kind) = args.preview {
        check_overwrite(&kind.path(output), args.force)?;
    }
    let sidecar = (format == Format::Npy).then(|| output.with_extension("json"));
    if let Some(side) = &sidecar {
        if side == output {
            bail!(
                "{}: an .npy output cannot be named .json (its sidecar takes that name)",
                output.display()
            );
        }
        check_overwrite(side, args.force)?;
    }
    let m = gen.bundle().manifest();
    let positions = if args.from_features {
        let feats: Array2<f32> = ndarray_npy::read_npy(input).with_context(|| {
            format!(
                "{}: cannot read a [frames, dims] float32 .npy",
                input.display()
            )
        })?;
        if feats.ncols() != m.features.dims() {
            bail!(
                "{}: {} feature columns, the model takes {}",
                input.display(),
                feats.ncols(),
                m.features.dims()
            );
        }
        gen.positions_from_features(&feats)
            .with_context(|| format!("{}", input.display()))?
    } else {
        let limits = args.audio_limits.limits();
        let warn = |rate: u32| {
            for w in gen.input_warnings_at(rate) {
                eprintln!("warning: {}: {w}", input.display());
            }
        };
        match args.stream {
            Some(ms) => {
                let audio = decode_file_with(input, &limits)?;
                warn(audio.sample_rate);
                streamed(gen, &audio, ms).with_context(|| format!("{}", input.display()))?
            }
            // In passes over the file: an hour of speech is never held whole.
            None => {
                let mut file = FileSource::new(input, &limits);
                let (positions, info) = gen
                    .positions_from(&mut file)
                    .map_err(|e| with_file(e, input))?;
                warn(info.source_rate);
                positions
            }
        }
    };
    let positions = if args.raw {
        positions
    } else {
        crate::postprocess_opts::apply(gen, positions, args)?
    };
    let joints = &m.motion.joints;
    let written = match format {
        Format::Npy => write_npy(output, &positions, args.force).and_then(|()| {
            // Joint names, parents, rate and units beside it, as `gesture-cli motion` writes
            // them: `render`, `view` and `eval` then know the skeleton.
            let doc = serde_json::json!({
                "format": "gesture-generated/1",
                "model": m.name,
                "fps": m.fps,
                "units": m.motion.units,
                "frames": positions.nrows(),
                "dtype": "float32",
                "shape": [positions.nrows(), positions.ncols()],
                "joints": joints.iter().map(|j| &j.name).collect::<Vec<_>>(),
                "parents": joints.iter().map(|j| j.parent).collect::<Vec<_>>(),
            });
            let side = sidecar.as_deref().expect("planned for npy");
            write_atomic(side, args.force, |w| {
                serde_json::to_writer_pretty(w, &doc).map_err(|e| anyhow!(e))
            })
        }),
        Format::Csv => {
            let header: Vec<String> = joints
                .iter()
                .flat_map(|j| ["x", "y", "z"].map(|a| format!("{}_{a}", j.name)))
                .collect();
            write_csv(output, &header, &positions, args.force)
        }
        Format::Json => write_atomic(output, args.force, |w| {
            let frames: Vec<Vec<f32>> = positions.rows().into_iter().map(|r| r.to_vec()).collect();
            let doc = serde_json::json!({
                "fps": m.fps,
                "units": m.motion.units,
                "joints": joints.iter().map(|j| serde_json::json!({"name": j.name, "parent": j.parent})).collect::<Vec<_>>(),
                "frames": frames,
            });
            serde_json::to_writer(w, &doc).map_err(|e| anyhow!(e))
        }),
        Format::Bvh => crate::postprocess_opts::write_bvh(gen, &positions, output, args.force),
    };
    written?;
    if let Some(kind) = args.preview {
        let audio = (!args.from_features).then_some(input);
        crate::preview::write(kind, m, &positions, audio, output, args.force)?;
    }
    Ok(())
}
