//! Streaming generation: audio fed chunk by chunk, motion frames given out as soon as their
//! look-ahead has arrived.
//!
//! A [`Stream`] computes the bundle's features live ([`gesture_features::LiveExtractor`]): each
//! feature frame once, as soon as the samples it reads have arrived, with the FFTs, filterbanks
//! and windows planned once for the stream. The speech network then runs on every frame whose
//! context (`C` frames after it for the window systems, none for Aud2Motion, whose forward GRU
//! carries its state from one piece to the next) is complete. [`Stream::finish`] ends the
//! features and pads the end with silence as offline generation does.
//!
//! What equals offline generation: features of bounded support (MFCC, mel spectrogram, their
//! deltas and pooling) and everything after them, so such a bundle streams the same frames as
//! [`Generator::positions`] (bit for bit in the features at the model's rate or above it).
//! Praat's prosody is not of bounded support: its frame grid is centred on the whole recording,
//! a frame's voicing threshold is relative to the recording's global peak, and its Viterbi path
//! is chosen over all frames. A stream can know none of these before the end (it fixes the grid
//! at the start, takes the peak so far, and settles the path [`StreamConfig::margin_s`] behind
//! the newest audio every [`StreamConfig::hop_s`]), so prosody features (and the motion from
//! them) differ slightly from offline generation; `gesture-cli generate --stream` shows by how
//! much on a given file. Below the model's sample rate the noise floor of
//! [`GenerateOptions::band_fill`] follows the level of the speech so far, not of the whole
//! recording. The frames never depend on how the audio was cut into pieces.

use crate::bundle::System;
use crate::generate::{GenerateError, Generator};
use crate::network::NetworkError;
use gesture_features::{LiveExtractor, LiveOptions};
use ndarray::Array2;
use std::borrow::Borrow;

/// Timing of a [`Stream`].
#[derive(Debug, Clone, PartialEq)]
pub struct StreamConfig {
    /// Seconds of audio between two searches of the prosody's pitch path (default 0.05): prosody
    /// rows, and the frames that wait for them, come out once a hop.
    pub hop_s: f64,
    /// Seconds of final pitch frames before the open ones that a search of the path starts
    /// from (default 1).
    pub history_s: f64,
    /// Seconds behind the newest audio before which the pitch path is final (default 0.25).
    pub margin_s: f64,
    /// Whether audio below the model's sample rate gets a noise floor in its empty band, as
    /// in [`GenerateOptions::band_fill`] (default true).
    pub band_fill: bool,
}

impl Default for StreamConfig {
    fn default() -> Self {
        Self {
            hop_s: 0.05,
            history_s: 1.0,
            margin_s: 0.25,
            band_fill: true,
        }
    }
}

/// Generation from audio that arrives in pieces (a microphone, a speech synthesiser).
///
/// A stream borrows its generator (`Stream::new(&generator, rate)`) or owns a handle to it
/// (`Stream::new(Arc::clone(&generator), rate)`), so that a server can hold many streams of one
/// model, each with its own state.
///
/// ```
/// use gesture_core::{Generator, Stream};
/// use std::sync::Arc;
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let generator = Arc::new(Generator::builtin()?);
/// let mut stream = Stream::new(Arc::clone(&generator), 44_100)?;
/// let mut frames = 0;
/// for chunk in 0..30 {
///     // 100 ms of a gliding tone per chunk stands in for live speech.
///     let piece: Vec<f32> = (0..4_410)
///         .map(|i| {
///             let t = (chunk * 4_410 + i) as f32 / 44_100.0;
///             0.3 * (2.0 * std::f32::consts::PI * (120.0 + 20.0 * t) * t).sin()
///         })
///         .collect();
///     frames += stream.push(&piece)?.nrows(); // the frames that became ready
/// }
/// frames += stream.finish()?.nrows();
/// assert!((frames as i64 - 60).abs() <= 1); // 3 s at 20 fps
/// # Ok(()) }
/// ```
pub struct Stream<G: Borrow<Generator>> {
    generator: G,
    config: StreamConfig,
    /// The features, computed as their audio arrives.
    live: LiveExtractor,
    /// Rows the live features gave last, before normalisation.
    fresh: Vec<f32>,
    /// Normalised features of frames `feat_start..feat_end`, row-major, `dims` wide
    /// (Aud2Motion), or their projections for the speech network's GRU, per direction,
    /// `proj_width` wide (the window systems).
    feats: Vec<f32>,
    proj: Vec<Vec<f32>>,
    /// The projections of the padding (silence) row, per direction.
    pad_proj: Vec<Vec<f32>>,
    proj_width: usize,
    dims: usize,
    feat_start: usize,
    feat_end: usize,
    /// Frames given out so far.
    emitted: usize,
    /// Aud2Motion's recurrent state.
    state: Vec<f32>,
}

impl<G: Borrow<Generator>> Stream<G> {
    /// A stream of audio at `sample_rate` with the default [`StreamConfig`].
    pub fn new(generator: G, sample_rate: u32) -> Result<Self, GenerateError> {
        Self::with_config(generator, sample_rate, StreamConfig::default())
    }

    /// A stream of audio at `sample_rate` timed by `config`.
    pub fn with_config(
        generator: G,
        sample_rate: u32,
        config: StreamConfig,
    ) -> Result<Self, GenerateError> {
        // The live features check the timings and the rate.
        let gen: &Generator = generator.borrow();
        let m = &gen.bundle().manifest();
        let state = match m.system {
            System::Aud2motion => vec![0.0; gen.bundle().speech()?.state_len()],
            _ => Vec::new(),
        };
        let options = LiveOptions {
            hop_s: config.hop_s,
            margin_s: config.margin_s,
            history_s: config.history_s,
            band_fill: config.band_fill,
        };
        let live = LiveExtractor::new(&m.features, sample_rate, &options)?;
        let pad_proj: Vec<Vec<f32>> = match m.system {
            System::Aud2motion => Vec::new(),
            _ => {
                let pad = gen.padding_row();
                let row = Array2::from_shape_vec((1, pad.len()), pad).expect("one row");
                gen.project(row.view())?
                    .into_iter()
                    .map(|g| g.into_raw_vec_and_offset().0)
                    .collect()
            }
        };
        Ok(Self {
            dims: m.features.dims(),
            proj: vec![Vec::new(); pad_proj.len()],
            proj_width: pad_proj.first().map_or(0, Vec::len),
            pad_proj,
            generator,
            config,
            live,
            fresh: Vec::new(),
            feats: Vec::new(),
            feat_start: 0,
            feat_end: 0,
            emitted: 0,
            state,
        })
    }

    /// Seconds of audio after a motion frame's end that the frame waits for: the network's
    /// context after it (none for Aud2Motion) and what its features read or wait for past it
    /// ([`LiveExtractor::reach_s`]: analysis windows, the pitch path's margin, the resampler).
    pub fn lookahead_s(&self) -> f64 {
        let m = &self.gen().bundle().manifest();
        let context = match m.system {
            System::Aud2motion => 0,
            _ => m.context,
        };
        context as f64 / m.fps + self.live.reach_s()
    }

    /// Seconds between the end of a motion frame's audio arriving and the frame being given
    /// out, at most, computation aside: the [look-ahead](Self::lookahead_s) and one hop (the
    /// prosody's path is settled once a hop).
    pub fn latency_s(&self) -> f64 {
        self.lookahead_s() + self.config.hop_s
    }

    /// Frames given out so far.
    pub fn frames_out(&self) -> usize {
        self.emitted
    }

    /// The generator the stream runs.
    pub fn generator(&self) -> &Generator {
        self.generator.borrow()
    }

    fn gen(&self) -> &Generator {
        self.generator.borrow()
    }

    /// Feeds the next samples (mono, in [-1, 1]); returns the joint positions of the frames
    /// that became ready (`[frames, joints·3]`, cm, de-normalised, not post-processed), often
    /// none.
    pub fn push(&mut self, samples: &[f32]) -> Result<Array2<f32>, GenerateError> {
        self.take(samples)?;
        self.run_network(false)
    }

    /// [`push`](Self::push) that appends the ready frames' positions (`joints·3` values a
    /// frame, row after row) to `out`, a buffer the caller keeps; returns how many frames it
    /// appended.
    pub fn push_into(
        &mut self,
        samples: &[f32],
        out: &mut Vec<f32>,
    ) -> Result<usize, GenerateError> {
        self.take(samples)?;
        let frames = self.run_network(false)?;
        out.extend(frames.iter());
        Ok(frames.nrows())
    }

    /// Computes the features `samples` complete; the live features refuse NaN and infinities.
    fn take(&mut self, samples: &[f32]) -> Result<(), GenerateError> {
        self.fresh.clear();
        self.live.push(samples, &mut self.fresh)?;
        self.keep_fresh()
    }

    /// Normalises the rows the features gave last and keeps them, projected for the GRU when
    /// the windows read them.
    fn keep_fresh(&mut self) -> Result<(), GenerateError> {
        let rows = self.fresh.len() / self.dims;
        if rows == 0 {
            return Ok(());
        }
        let fresh = std::mem::take(&mut self.fresh);
        let mut x = Array2::from_shape_vec((rows, self.dims), fresh).expect("whole rows");
        self.gen().normalise(&mut x);
        if self.pad_proj.is_empty() {
            self.feats.extend(x.iter());
        } else {
            let gx = self.gen().project(x.view())?;
            for (kept, g) in self.proj.iter_mut().zip(gx) {
                kept.extend(g.iter());
            }
        }
        self.feat_end += rows;
        self.fresh = x.into_raw_vec_and_offset().0;
        Ok(())
    }

    /// Ends the stream: the remaining frames, the last ones padded with silence as offline.
    pub fn finish(mut self) -> Result<Array2<f32>, GenerateError> {
        self.fresh.clear();
        self.live.finish(&mut self.fresh)?;
        self.keep_fresh()?;
        self.run_network(true)
    }

    fn empty(&self) -> Array2<f32> {
        Array2::zeros((0, self.gen().bundle().manifest().motion.position_dims()))
    }

    /// Runs the network on the frames whose context has arrived (all of them when `last`).
    fn run_network(&mut self, last: bool) -> Result<Array2<f32>, GenerateError> {
        let gen: &Generator = self.generator.borrow();
        let m = &gen.bundle().manifest();
        let c = m.context;
        let ready = if last || m.system == System::Aud2motion {
            self.feat_end
        } else {
            self.feat_end.saturating_sub(c)
        };
        if ready <= self.emitted {
            return Ok(self.empty());
        }
        let raw = match m.system {
            System::Aud2motion => {
                let x = self.rows(self.emitted, ready);
                gen.run_networks(x.view(), Some(&mut self.state))?
            }
            System::Aud2pose | System::Aud2repr2pose => {
                let from = self.emitted as isize - c as isize;
                let to = (ready + c) as isize;
                gen.run_projected(&self.projected(from, to))?
            }
        };
        if raw.nrows() != ready - self.emitted {
            return Err(GenerateError::Network(NetworkError::Shape(format!(
                "the network gave {} frames for {}",
                raw.nrows(),
                ready - self.emitted
            ))));
        }
        self.emitted = ready;
        // Keep the features the next windows still read.
        let keep_from = self.emitted.saturating_sub(c).max(self.feat_start);
        let dropped = keep_from - self.feat_start;
        self.feats
            .drain(..(dropped * self.dims).min(self.feats.len()));
        for kept in &mut self.proj {
            kept.drain(..dropped * self.proj_width);
        }
        self.feat_start = keep_from;
        Ok(self.gen().denormalise(raw))
    }

    /// Feature rows `from..to` (global frames, all held).
    fn rows(&self, from: usize, to: usize) -> Array2<f32> {
        let a = (from - self.feat_start) * self.dims;
        let b = (to - self.feat_start) * self.dims;
        Array2::from_shape_vec((to - from, self.dims), self.feats[a..b].to_vec()).expect("rows")
    }

    /// The projections of frames `from..to` per direction, the padding's where frames lie
    /// before the start or past the end.
    fn projected(&self, from: isize, to: isize) -> Vec<Array2<f32>> {
        let w = self.proj_width;
        self.proj
            .iter()
            .zip(&self.pad_proj)
            .map(|(kept, pad)| {
                let mut out = Vec::with_capacity((to - from) as usize * w);
                for g in from..to {
                    if g < self.feat_start as isize || g >= self.feat_end as isize {
                        out.extend_from_slice(pad);
                    } else {
                        let a = (g as usize - self.feat_start) * w;
                        out.extend_from_slice(&kept[a..a + w]);
                    }
                }
                Array2::from_shape_vec(((to - from) as usize, w), out).expect("whole rows")
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Bundle, GenerateOptions};
    use gesture_features::{Audio, FeatureError};

    fn shipped() -> Generator {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/default");
        Generator::new(Bundle::load(dir).expect("the shipped model"))
    }

    #[test]
    fn bad_settings_and_samples_are_errors() {
        let g = shipped();
        assert!(Stream::new(&g, 0).is_err());
        let neg = StreamConfig {
            hop_s: -1.0,
            ..StreamConfig::default()
        };
        assert!(Stream::with_config(&g, 44_100, neg).is_err());
        let mut s = Stream::new(&g, 44_100).expect("stream");
        let mut piece = vec![0.0f32; 100];
        piece[42] = f32::NAN;
        let err = s.push(&piece).expect_err("NaN is refused");
        assert!(err.to_string().contains("sample 42"), "{err}");
    }

    #[test]
    fn odd_rates_stream_and_short_input_fails_like_offline() {
        let g = shipped();
        // 22 050 Hz gives 1102.5 samples per frame.
        let mut s = Stream::new(&g, 22_050).expect("stream");
        assert!(s.latency_s() > 1.5);
        let tone: Vec<f32> = (0..22_050 * 3)
            .map(|i| 0.3 * (2.0 * std::f32::consts::PI * 140.0 * i as f32 / 22_050.0).sin())
            .collect();
        let mut frames = 0;
        for piece in tone.chunks(2_205) {
            frames += s.push(piece).expect("push").nrows();
        }
        frames += s.finish().expect("finish").nrows();
        let offline = g
            .generate(&Audio::new(tone, 22_050), &GenerateOptions::default())
            .expect("offline");
        assert_eq!(frames, offline.frames());
        // 10 ms is shorter than one prosody window: offline and streaming both refuse it.
        let short = vec![0.1f32; 441];
        let offline = g.generate(
            &Audio::new(short.clone(), 44_100),
            &GenerateOptions::default(),
        );
        assert!(offline.is_err());
        let mut s = Stream::new(&g, 44_100).expect("stream");
        assert_eq!(s.push(&short).expect("waits").nrows(), 0);
        assert!(matches!(
            s.finish(),
            Err(GenerateError::Features(FeatureError::TooShort { .. }))
        ));
    }
}
