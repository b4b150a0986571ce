//! `gesture-cli generate`: speech recordings → gestures (BVH on the model's skeleton, or joint
//! positions as npy / csv / json, or glTF). Directories are processed in parallel; one bad file does not
//! stop the others; every output is written atomically and never overwritten without `--force`.

use anyhow::{bail, Context, Result};
use clap::Args;
use gesture_core::generate::GenerateError;
use gesture_core::motion::Format;
use gesture_core::postprocess::Smoothing;
use gesture_core::{Bundle, GenerateOptions, Generator, Motion, Speech, Stream};
use gesture_features::decode_file_with;
use ndarray::Array2;
use std::path::{Path, PathBuf};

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
    /// Output format: bvh, npy (float32 [frames, joints·3] + JSON sidecar), csv, json, glb
    /// (binary glTF 2.0: skinned skeleton, animation, a simple body), gltf (the same as JSON
    /// with an embedded buffer) or vrma (VRM Animation, for any VRM avatar) (default: from the
    /// output's extension, else bvh).
    #[arg(long, value_parser = parse_format)]
    pub format: Option<Format>,
    /// Smoothing, overriding the model's default: none, ma5 (maN, ma:N), euro
    /// (euro:FREQ:MINCUT:BETA:DCUT), savgol (savgol:WINDOW:ORDER).
    #[arg(long, value_parser = crate::smooth_arg::parse)]
    pub smooth: Option<Smoothing>,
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
    /// Threads for the work, shared by the jobs: one recording's frames, feature blocks and
    /// network windows are spread over them (default: all cores). Results are bit-identical for
    /// any number.
    #[arg(long)]
    pub threads: Option<std::num::NonZeroUsize>,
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
    pub rig: crate::rig_arg::RigArgs,
    #[command(flatten)]
    pub audio_limits: crate::limits::AudioLimitArgs,
    #[command(flatten)]
    pub bundle_limits: crate::limits::BundleLimitArgs,
}

fn parse_format(text: &str) -> Result<Format, String> {
    text.parse()
}

impl GenerateArgs {
    /// The generation options the flags ask for.
    fn options(&self) -> GenerateOptions {
        GenerateOptions {
            hip_center: match (self.hip_center, self.no_hip_center) {
                (true, _) => Some(true),
                (_, true) => Some(false),
                _ => None,
            },
            smooth: self.smooth,
            band_fill: !self.no_band_fill,
            raw: self.raw,
        }
    }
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
        None => Bundle::builtin().context("the built-in model is damaged (a build problem)"),
    }
}

/// Runs the command; returns the exit code (0 ok, 1 some inputs failed).
pub fn run(args: GenerateArgs) -> Result<i32> {
    crate::memory::keep_briefly_for_short(&args.inputs);
    // The model is loaded on the threads the inputs will use (its graphs are prepared side by
    // side).
    let pool = gesture_features::parallel::pool(crate::batch::jobs(args.threads.map(|n| n.get())))?;
    let bundle =
        pool.install(|| load_model(args.model.as_deref(), &args.bundle_limits.limits()))?;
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
        gesture_render::check_ffmpeg()?;
    }
    for (f, o) in files.iter().zip(&outputs) {
        if f == o || args.preview.is_some_and(|k| k.path(o) == *f) {
            bail!(
                "{} would overwrite its own input: choose another -o or --format",
                f.display()
            );
        }
    }
    let target = args.rig.load()?;
    if target.is_some() {
        for o in &outputs {
            crate::rig_arg::Target::check_output(o, args.force)?;
        }
    }
    let generator = Generator::new(bundle);
    let jobs = crate::batch::jobs(args.jobs);
    crate::batch::run(&pool, &files, jobs, |i| {
        one(
            &generator,
            &files[i],
            &outputs[i],
            format,
            target.as_ref(),
            &args,
        )
    })
}

fn stem(p: &Path) -> PathBuf {
    PathBuf::from(p.file_stem().unwrap_or_default())
}

/// Positions from feeding `audio` to a [`Stream`] in pieces of `ms` milliseconds.
fn streamed(
    gen: &Generator,
    audio: &gesture_features::Audio,
    ms: u32,
    band_fill: bool,
) -> Result<Array2<f32>, GenerateError> {
    let config = gesture_core::StreamConfig {
        band_fill,
        ..Default::default()
    };
    let mut stream = Stream::with_config(gen, audio.sample_rate, config)?;
    let piece = ((audio.sample_rate as u64 * ms as u64 / 1000) as usize).max(1);
    let width = gen.bundle().manifest().motion.position_dims();
    let mut rows = Vec::new();
    for chunk in audio.samples.chunks(piece) {
        stream.push_into(chunk, &mut rows)?;
    }
    rows.extend(stream.finish()?.iter());
    Ok(Array2::from_shape_vec((rows.len() / width, width), rows).expect("whole frames"))
}

/// A generation error for `input`, naming the file once: decoding errors already name it.
fn with_file(e: GenerateError, input: &Path) -> anyhow::Error {
    match e.path() {
        Some(_) => e.into(),
        None => anyhow::Error::new(e).context(input.display().to_string()),
    }
}

/// The motion for one input, as the flags say.
fn motion_of(gen: &Generator, input: &Path, args: &GenerateArgs) -> Result<Motion> {
    let options = args.options();
    if args.from_features {
        let feats: Array2<f32> = ndarray_npy::read_npy(input).with_context(|| {
            format!(
                "{}: cannot read a [frames, dims] float32 .npy",
                input.display()
            )
        })?;
        return gen
            .generate(Speech::Features(feats.view()), &options)
            .map_err(|e| with_file(e, input));
    }
    let warn = |rate: Option<u32>| {
        for w in rate.map_or_else(Vec::new, |r| gen.input_warnings(r, &options)) {
            eprintln!("warning: {}: {w}", input.display());
        }
    };
    let limits = args.audio_limits.limits();
    let motion = match args.stream {
        Some(ms) => {
            let audio = decode_file_with(input, &limits)?;
            warn(Some(audio.sample_rate));
            let positions =
                streamed(gen, &audio, ms, options.band_fill).map_err(|e| with_file(e, input))?;
            gen.to_motion(positions, Some(audio.sample_rate), &options)
                .map_err(|e| with_file(e, input))?
        }
        // In passes over the file: an hour of speech is never held whole.
        None => {
            let motion = gen
                .generate(
                    Speech::File {
                        path: input,
                        limits,
                    },
                    &options,
                )
                .map_err(|e| with_file(e, input))?;
            if let gesture_core::motion::Provenance::Generated { source_rate, .. } =
                motion.provenance()
            {
                warn(*source_rate);
            }
            motion
        }
    };
    Ok(motion)
}

fn one(
    gen: &Generator,
    input: &Path,
    output: &Path,
    format: Format,
    target: Option<&crate::rig_arg::Target>,
    args: &GenerateArgs,
) -> Result<()> {
    // Every output is checked before any work (a batch never computes what it cannot write):
    // outputs on a rig by `run`, before the model is loaded.
    if target.is_none() {
        for o in format.outputs(output)? {
            crate::output::check_overwrite(&o, args.force)?;
        }
    }
    if let Some(kind) = args.preview {
        crate::output::check_overwrite(&kind.path(output), args.force)?;
    }
    let motion = motion_of(gen, input, args)?;
    match target {
        Some(rig) => rig.write(&motion, output, args.force)?,
        None => motion.save(output, Some(format), args.force)?,
    }
    if let Some(kind) = args.preview {
        let audio = (!args.from_features).then_some(input);
        crate::preview::write(kind, &motion, audio, output, args.force)?;
    }
    Ok(())
}
