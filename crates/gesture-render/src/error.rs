//! What can go wrong while loading, drawing or encoding, and the warnings along the way.

use std::fmt;
use std::path::PathBuf;
use std::process::ExitStatus;

/// A third-party error kept as the source of a [`RenderError`] (the encoders' own types stay out
/// of this crate's API).
type Cause = Box<dyn std::error::Error + Send + Sync>;

/// Everything that can go wrong in this crate. [`RenderError::is_usage`] tells the request's
/// own faults (options, missing files, no ffmpeg) from the inputs' and the encoders'.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// More labels than motions.
    #[error("{labels} --label for {motions} motions")]
    TooManyLabels {
        /// Labels given.
        labels: usize,
        /// Motions given.
        motions: usize,
    },
    /// A scene without motions.
    #[error("no motion to show")]
    NoMotion,
    /// A motion file that does not exist.
    #[error("{}: no such file", path.display())]
    MissingMotion {
        /// The path given.
        path: PathBuf,
    },
    /// A motion file that cannot be read or turned into positions (the message names the file).
    #[error(transparent)]
    Motion(gesture_core::motion::read::LoadError),
    /// A motion that cannot be resampled to the scene's frame rate.
    #[error("resampling {} to {fps} fps", path.display())]
    Resample {
        /// The motion file.
        path: PathBuf,
        /// The scene's frame rate.
        fps: f64,
        /// Why.
        source: gesture_core::resample::ResampleError,
    },
    /// A motion file without a single frame.
    #[error("{}: the motion has no frames", path.display())]
    EmptyMotion {
        /// The motion file.
        path: PathBuf,
    },
    /// A motion whose parts do not agree (a per-joint list of the wrong length).
    #[error("{motion}: {source}")]
    Inconsistent {
        /// The motion, as its file or name.
        motion: String,
        /// What does not agree.
        source: gesture_core::motion::MotionError,
    },
    /// A frame rate outside (0, 240].
    #[error("--fps must be in (0, 240], got {fps}")]
    BadFps {
        /// The rate asked for.
        fps: f64,
    },
    /// A negative or non-finite start.
    #[error("--start must be ≥ 0, got {start}")]
    BadStart {
        /// Seconds asked for.
        start: f64,
    },
    /// A duration that is not a positive number.
    #[error("--duration must be positive, got {duration}")]
    BadDuration {
        /// Seconds asked for.
        duration: f64,
    },
    /// A start at or past the end of the shortest motion.
    #[error(
        "nothing to show: --start {start} s is past the end of the shortest motion ({length:.2} s)"
    )]
    NothingToShow {
        /// Seconds asked to skip.
        start: f64,
        /// Seconds of the shortest motion.
        length: f64,
    },
    /// An output whose extension names no format this crate writes.
    #[error("{}: the output must end in .mp4, .gif or .png", path.display())]
    UnsupportedOutput {
        /// The output path.
        path: PathBuf,
    },
    /// A view size outside [`VIEW_SIZES`](crate::VIEW_SIZES).
    #[error("view sizes go from 16 to 4096 pixels, got {width}x{height}")]
    BadViewSize {
        /// Width asked for.
        width: u32,
        /// Height asked for.
        height: u32,
    },
    /// An odd view size for MP4 output (H.264 in yuv420p needs even sizes).
    #[error("--size {width}x{height}: MP4 needs even sizes")]
    OddViewSize {
        /// Width of one view.
        width: u32,
        /// Height of one view.
        height: u32,
    },
    /// An odd frame size handed to the MP4 encoder.
    #[error("MP4 frames must have even sizes, got {width}x{height}")]
    OddFrameSize {
        /// Width of a whole frame.
        width: u32,
        /// Height of a whole frame.
        height: u32,
    },
    /// A contact sheet of no rows.
    #[error("--sheet-frames must be at least 1")]
    NoSheetFrames,
    /// A GIF at more than 50 fps, which players would slow down.
    #[error(
        "GIF players slow down frames shorter than 2 centiseconds: use --fps 50 or less (the \
         motion is at {fps} fps)"
    )]
    GifFrameRate {
        /// The scene's frame rate.
        fps: f64,
    },
    /// A frame too large for a GIF.
    #[error("GIF frames are at most 65535 pixels {side}")]
    GifTooLarge {
        /// `"wide"` or `"high"`.
        side: &'static str,
        /// The failed conversion.
        source: std::num::TryFromIntError,
    },
    /// The GIF encoder failed before the first frame.
    #[error("starting the GIF")]
    GifStart {
        /// The encoder's error.
        source: Cause,
    },
    /// The GIF encoder failed on a frame.
    #[error("writing GIF frame {frame}")]
    GifFrame {
        /// The frame.
        frame: usize,
        /// The encoder's error.
        source: Cause,
    },
    /// ffmpeg is not on `PATH` (or where `GESTURE_FFMPEG` points).
    #[error(
        "MP4 output needs ffmpeg, and `{program}` is not on PATH: install it (Debian/Ubuntu: \
         `apt install ffmpeg`) or write a .gif or .png instead"
    )]
    FfmpegMissing {
        /// The program looked for.
        program: String,
    },
    /// `ffmpeg -version` ran and failed.
    #[error("`{program} -version` failed ({status}): MP4 output needs a working ffmpeg")]
    FfmpegBroken {
        /// The program run.
        program: String,
        /// How it ended.
        status: ExitStatus,
    },
    /// ffmpeg could not be run to check it.
    #[error("cannot run `{program}`: {error}")]
    FfmpegUnrunnable {
        /// The program.
        program: String,
        /// Why.
        error: std::io::Error,
    },
    /// ffmpeg could not be started to encode.
    #[error("cannot start `{program}`")]
    FfmpegStart {
        /// The program.
        program: String,
        /// Why.
        source: std::io::Error,
    },
    /// A frame could not be sent to ffmpeg.
    #[error("sending frame {frame} to ffmpeg")]
    FfmpegSend {
        /// The frame.
        frame: usize,
        /// Why.
        source: std::io::Error,
    },
    /// Waiting for ffmpeg to finish failed.
    #[error("waiting for ffmpeg")]
    FfmpegWait {
        /// Why.
        source: std::io::Error,
    },
    /// ffmpeg ended with an error.
    #[error(
        "ffmpeg failed ({status}): {}",
        if log.is_empty() { "no message" } else { log.as_str() }
    )]
    FfmpegFailed {
        /// How it ended.
        status: ExitStatus,
        /// The last lines of its log, joined by `; ` (empty when it said nothing).
        log: String,
    },
    /// Drawing a frame failed.
    #[error("drawing frame {frame}: {reason}")]
    Draw {
        /// The frame.
        frame: usize,
        /// The drawing backend's message.
        reason: String,
    },
    /// The contact sheet could not be saved.
    #[error("saving the contact sheet: {reason}")]
    Sheet {
        /// The backend's message.
        reason: String,
    },
    /// An output file could not be written.
    #[error("writing {}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The audio file to embed in a page cannot be looked at.
    #[error("--audio {}", path.display())]
    AudioMetadata {
        /// The audio file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The audio file to embed in a page cannot be read.
    #[error("reading {}", path.display())]
    AudioRead {
        /// The audio file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An audio file larger than a page embeds.
    #[error(
        "--audio {}: {} MiB is more than the {} MiB a page embeds (cut it, or use render for an \
         MP4)",
        path.display(),
        bytes >> 20,
        max >> 20
    )]
    AudioTooLarge {
        /// The audio file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
        /// [`MAX_AUDIO_BYTES`](crate::viewer::MAX_AUDIO_BYTES).
        max: u64,
    },
    /// A file a page cannot play as audio.
    #[error("--audio {}: not a WAV, MP3, Ogg, FLAC or MP4/M4A file", path.display())]
    NotAudio {
        /// The file.
        path: PathBuf,
    },
    /// The motion could not be encoded as the page's JSON.
    #[error("encoding the motion for the page")]
    PageData {
        /// The encoder's error.
        source: Cause,
    },
    /// A plot file that is neither `.png` nor `.svg`.
    #[error("--plot {}: the file name must end in .png or .svg", path.display())]
    PlotExtension {
        /// The plot file.
        path: PathBuf,
    },
    /// No TrueType font was found for text.
    #[error(
        "--plot needs a TrueType font for its labels; none found at {} (install \
         fonts-dejavu-core or set GESTURE_FONT to a .ttf file)",
        tried.join(", ")
    )]
    NoFont {
        /// The files tried, in order.
        tried: Vec<String>,
    },
    /// Drawing a plot failed.
    #[error("drawing {}: {reason}", path.display())]
    Plot {
        /// The file being drawn.
        path: PathBuf,
        /// The backend's message.
        reason: String,
    },
}

impl RenderError {
    /// Whether the request itself is at fault (its options or paths, a missing or broken
    /// ffmpeg), found before any input is drawn: `gesture-cli` exits 2 for these and 1 for the
    /// others (inputs that cannot be read, failures while drawing or encoding).
    pub fn is_usage(&self) -> bool {
        use RenderError::*;
        matches!(
            self,
            TooManyLabels { .. }
                | NoMotion
                | MissingMotion { .. }
                | BadFps { .. }
                | BadStart { .. }
                | BadDuration { .. }
                | NothingToShow { .. }
                | UnsupportedOutput { .. }
                | BadViewSize { .. }
                | OddViewSize { .. }
                | OddFrameSize { .. }
                | NoSheetFrames
                | GifFrameRate { .. }
                | FfmpegMissing { .. }
                | FfmpegBroken { .. }
                | FfmpegUnrunnable { .. }
                | AudioTooLarge { .. }
                | NotAudio { .. }
                | PlotExtension { .. }
        )
    }
}

/// Something a caller may want to tell its user; the work goes on.
#[derive(Debug)]
#[non_exhaustive]
pub enum Warning {
    /// A `.npy` motion whose sidecar gives no parents: its joints are drawn as dots only.
    NoParents {
        /// The motion file.
        path: PathBuf,
        /// The sidecar looked at.
        sidecar: PathBuf,
    },
    /// No font was found ([`RenderError::NoFont`]): frames are drawn without labels.
    NoLabels(RenderError),
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::NoParents { path, sidecar } => write!(
                f,
                "{}: no parents in a sidecar ({}): joints drawn as dots only",
                path.display(),
                sidecar.display()
            ),
            Warning::NoLabels(e) => write!(f, "drawing without labels: {e}"),
        }
    }
}
