//! [`MotionStream`]: a [`Stream`] whose frames come out post-processed, as the motion of
//! [`Generator::generate`] would have them: the one live pipeline behind the server's
//! WebSocket streams and the Python package's `Generator.stream`.
//!
//! The stream's de-normalised positions go through [`Incremental`] post-processing (the
//! bundle's hip-centring and smoothing, or what [`GenerateOptions`] asks for), which gives out
//! each frame once no later frame can change it: bit for bit what
//! [`Generator::to_motion`] gives for the whole sequence of the stream's frames.

use crate::generate::{GenerateError, GenerateOptions, Generator};
use crate::postprocess::Incremental;
use crate::stream::{Stream, StreamConfig};
use ndarray::{concatenate, Array2, Axis};
use std::borrow::Borrow;

/// Live generation with post-processing: audio in pieces, final motion frames out.
///
/// ```
/// use gesture_core::{GenerateOptions, Generator, MotionStream, StreamConfig};
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let generator = Generator::builtin()?;
/// let mut stream =
///     MotionStream::new(&generator, 16_000, StreamConfig::default(), &GenerateOptions::default())?;
/// let tone: Vec<f32> = (0..48_000).map(|i| 0.2 * (i as f32 * 0.05).sin()).collect();
/// let mut frames = 0;
/// for piece in tone.chunks(1_600) {
///     frames += stream.push(piece)?.nrows(); // [k, joints·3], cm, post-processed
/// }
/// frames += stream.finish()?.nrows();
/// assert!((frames as i64 - 60).abs() <= 1); // 3 s at 20 fps
/// # Ok(()) }
/// ```
pub struct MotionStream<G: Borrow<Generator>> {
    stream: Stream<G>,
    post: Incremental,
}

impl<G: Borrow<Generator>> std::fmt::Debug for MotionStream<G> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MotionStream")
            .field("frames_out", &self.post.frames_out())
            .finish_non_exhaustive()
    }
}

impl<G: Borrow<Generator>> MotionStream<G> {
    /// A stream of audio at `sample_rate`, timed by `config`, post-processed as `options` say
    /// (`options.band_fill` is ignored: `config.band_fill` decides).
    pub fn new(
        generator: G,
        sample_rate: u32,
        config: StreamConfig,
        options: &GenerateOptions,
    ) -> Result<Self, GenerateError> {
        let manifest = generator.borrow().bundle().manifest();
        let width = manifest.motion.position_dims();
        let post = Incremental::new(options.postprocess(&manifest.postprocess), width, 0)?;
        let stream = Stream::with_config(generator, sample_rate, config)?;
        Ok(Self { stream, post })
    }

    /// Feeds the next samples (mono, in [-1, 1]); returns the frames that became final
    /// (`[frames, joints·3]`, cm), often none.
    pub fn push(&mut self, samples: &[f32]) -> Result<Array2<f64>, GenerateError> {
        let raw = self.stream.push(samples)?;
        Ok(self.post.push(raw.mapv(f64::from).view())?)
    }

    /// Ends the stream: every frame not given out yet.
    pub fn finish(self) -> Result<Array2<f64>, GenerateError> {
        let Self { stream, mut post } = self;
        let raw = stream.finish()?;
        let frames = post.push(raw.mapv(f64::from).view())?;
        let rest = post.finish()?;
        Ok(concatenate(Axis(0), &[frames.view(), rest.view()]).expect("rows of one width"))
    }

    /// Seconds of speech after a frame's end that the frame waits for: the stream's
    /// [look-ahead](Stream::lookahead_s) and half a centred smoothing window.
    pub fn lookahead_s(&self) -> f64 {
        let fps = self.stream.generator().bundle().manifest().fps;
        self.stream.lookahead_s() + self.post.delay_frames() as f64 / fps
    }

    /// Frames given out so far.
    pub fn frames_out(&self) -> usize {
        self.post.frames_out()
    }

    /// The generator the stream runs.
    pub fn generator(&self) -> &Generator {
        self.stream.generator()
    }
}
