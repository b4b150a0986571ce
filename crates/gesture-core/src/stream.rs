//! Streaming generation: audio fed chunk by chunk, motion frames given out as soon as their
//! look-ahead has arrived.
//!
//! A [`Stream`] keeps a trailing stretch of the audio received so far. Every
//! [`StreamConfig::hop_s`] seconds it recomputes the bundle's features on that stretch, which
//! starts on a frame boundary at least [`StreamConfig::history_s`] before the first frame still
//! to compute, and takes the frames that lie more than [`StreamConfig::margin_s`] before the end
//! of what has arrived: there every analysis window sees the same samples as in offline
//! generation. The speech network then runs on every frame whose context (`C` frames after it
//! for the window systems, none for Aud2Motion, whose forward GRU carries its state from one
//! piece to the next) is complete. [`Stream::finish`] pads the end with silence as offline
//! generation does.
//!
//! What equals offline generation: features of bounded support (MFCC, mel spectrogram, their
//! deltas and pooling) and everything after them, so such a bundle streams the same frames as
//! [`Generator::positions`]. Praat's prosody is not of bounded support: its frame grid is
//! centred on the whole recording, a frame's voicing threshold is relative to the recording's
//! global peak, and its Viterbi path is chosen over all frames. A stream can know none of these
//! before the end, so prosody features (and the motion from them) differ slightly from offline
//! generation; `gesture-cli generate --stream` shows by how much on a given file.

use crate::bundle::System;
use crate::generate::{GenerateError, GenerateOptions, Generator};
use crate::network::NetworkError;
use gesture_features::{Audio, FeatureError};
use ndarray::{s, Array2};
use std::borrow::Borrow;

/// Timing of a [`Stream`].
#[derive(Debug, Clone, PartialEq)]
pub struct StreamConfig {
    /// Seconds of new audio gathered before features are recomputed (default 0.2).
    pub hop_s: f64,
    /// Seconds of audio kept before the first frame still to compute, so that its analysis
    /// windows and the resampler see the same past as offline (default 2).
    pub history_s: f64,
    /// Seconds at the end of the audio received so far whose features wait for more audio,
    /// because their analysis windows reach past it (default 0.25).
    pub margin_s: f64,
    /// Whether audio below the model's sample rate gets a noise floor in its empty band, as
    /// in [`GenerateOptions::band_fill`] (default true).
    pub band_fill: bool,
}

impl Default for StreamConfig {
    fn default() -> Self {
        Self {
            hop_s: 0.2,
            history_s: 2.0,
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
    rate: u32,
    /// Input samples per output frame.
    frame_len: f64,
    /// Frame indices where a stretch may start: multiples of this, which fall on whole samples.
    align: usize,
    /// The audio kept, from frame `audio_start` on.
    audio: Vec<f32>,
    audio_start: usize,
    /// Samples received in all.
    received: usize,
    since_update: usize,
    /// Normalised features of frames `feat_start..feat_end`, row-major, `dims` wide.
    feats: Vec<f32>,
    dims: usize,
    feat_start: usize,
    feat_end: usize,
    /// Frames given out so far.
    emitted: usize,
    /// Aud2Motion's recurrent state.
    state: Vec<f32>,
    /// The feature analysis, planned once for the stream (FFTs, filterbanks, windows).
    extractor: gesture_features::Extractor,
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
        let bad = GenerateError::Stream;
        for (name, v) in [
            ("hop_s", config.hop_s),
            ("history_s", config.history_s),
            ("margin_s", config.margin_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(format!(
                    "{name} must be a non-negative number of seconds, got {v}"
                )));
            }
        }
        let gen: &Generator = generator.borrow();
        let m = &gen.bundle().manifest();
        if sample_rate == 0 {
            return Err(bad("the sample rate must be positive".into()));
        }
        let frame_len = sample_rate as f64 / m.fps;
        let align = (1..=1000)
            .find(|&a| {
                let x = a as f64 * frame_len;
                (x - x.round()).abs() < 1e-6
            })
            .ok_or_else(|| {
                bad(format!(
                    "{sample_rate} Hz does not divide into frames of 1/{} s",
                    m.fps
                ))
            })?;
        let state = match m.system {
            System::Aud2motion => vec![0.0; gen.bundle().speech().state_len()],
            _ => Vec::new(),
        };
        let dims = m.features.dims();
        let options = GenerateOptions {
            band_fill: config.band_fill,
            ..GenerateOptions::default()
        };
        let extractor = gen.extractor(sample_rate, &options)?;
        Ok(Self {
            generator,
            config,
            rate: sample_rate,
            frame_len,
            align,
            audio: Vec::new(),
            audio_start: 0,
            received: 0,
            since_update: 0,
            feats: Vec::new(),
            dims,
            feat_start: 0,
            feat_end: 0,
            emitted: 0,
            state,
            extractor,
        })
    }

    /// Seconds between a sound arriving and the motion for it being given out, at most: the
    /// network's look-ahead, the feature margin and one hop.
    pub fn latency_s(&self) -> f64 {
        let m = &self.gen().bundle().manifest();
        m.context as f64 / m.fps + self.config.margin_s + self.config.hop_s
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
        if !self.due() {
            return Ok(self.empty());
        }
        self.update(false)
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
        if !self.due() {
            return Ok(0);
        }
        let frames = self.update(false)?;
        out.extend(frames.iter());
        Ok(frames.nrows())
    }

    /// Keeps `samples`, refusing NaN and infinities.
    fn take(&mut self, samples: &[f32]) -> Result<(), GenerateError> {
        if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
            return Err(GenerateError::Stream(format!(
                "sample {} is NaN or infinite",
                self.received + i
            )));
        }
        self.audio.extend_from_slice(samples);
        self.received += samples.len();
        self.since_update += samples.len();
        Ok(())
    }

    /// Whether a hop of new audio has gathered (and the features are to be recomputed).
    fn due(&mut self) -> bool {
        if (self.since_update as f64) < self.config.hop_s * self.rate as f64 {
            return false;
        }
        self.since_update = 0;
        true
    }

    /// Ends the stream: the remaining frames, the last ones padded with silence as offline.
    pub fn finish(mut self) -> Result<Array2<f32>, GenerateError> {
        self.update(true)
    }

    fn empty(&self) -> Array2<f32> {
        Array2::zeros((0, self.gen().bundle().manifest().motion.position_dims()))
    }

    /// First sample of frame `f`.
    fn sample_of(&self, f: usize) -> usize {
        (f as f64 * self.frame_len).round() as usize
    }

    /// Recomputes the features of the kept audio, takes the settled frames and runs the network
    /// on every frame whose context is complete.
    fn update(&mut self, last: bool) -> Result<Array2<f32>, GenerateError> {
        let audio = Audio::new(self.audio.clone(), self.rate);
        let options = GenerateOptions {
            band_fill: self.config.band_fill,
            ..GenerateOptions::default()
        };
        let gen: &Generator = self.generator.borrow();
        let feats = match gen.features_with(&mut self.extractor, &audio, &options) {
            Ok(f) => f.data,
            // Not yet enough audio for one frame: wait for more.
            Err(GenerateError::Features(FeatureError::TooShort { .. })) if !last => {
                return Ok(self.empty())
            }
            Err(GenerateError::Features(FeatureError::TooShort { .. }))
                if last && self.feat_end > 0 =>
            {
                Array2::zeros((0, self.dims))
            }
            Err(e) => return Err(e),
        };
        let available = self.audio_start + feats.nrows();
        let settled = if last {
            available
        } else {
            let margin = (self.config.margin_s * self.rate as f64).ceil() as usize;
            let heard = self.received.saturating_sub(margin) as f64 / self.frame_len;
            (heard.floor() as usize).min(available)
        };
        if settled > self.feat_end {
            let mut rows = feats
                .slice(s![
                    self.feat_end - self.audio_start..settled - self.audio_start,
                    ..
                ])
                .to_owned();
            self.gen().normalise(&mut rows);
            self.feats.extend(rows.iter());
            self.feat_end = settled;
        }
        self.forget_audio();
        let out = self.run_network(last)?;
        Ok(out)
    }

    /// Drops the audio that no frame still to compute needs.
    fn forget_audio(&mut self) {
        let history = (self.config.history_s * self.gen().bundle().manifest().fps).ceil() as usize;
        let keep_from = self.feat_end.saturating_sub(history) / self.align * self.align;
        if keep_from > self.audio_start {
            let drop = self.sample_of(keep_from) - self.sample_of(self.audio_start);
            self.audio.drain(..drop.min(self.audio.len()));
            self.audio_start = keep_from;
        }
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
                let pad = gen.padding_row();
                let from = self.emitted as isize - c as isize;
                let to = (ready + c) as isize;
                let padded = self.rows_padded(from, to, &pad);
                gen.run_networks(padded.view(), None)?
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
        let drop = (keep_from - self.feat_start) * self.dims;
        self.feats.drain(..drop);
        self.feat_start = keep_from;
        Ok(self.gen().denormalise(raw))
    }

    /// Feature rows `from..to` (global frames, all held).
    fn rows(&self, from: usize, to: usize) -> Array2<f32> {
        let a = (from - self.feat_start) * self.dims;
        let b = (to - self.feat_start) * self.dims;
        Array2::from_shape_vec((to - from, self.dims), self.feats[a..b].to_vec()).expect("rows")
    }

    /// Feature rows `from..to`, where frames before the start or past the end are `pad`.
    fn rows_padded(&self, from: isize, to: isize, pad: &[f32]) -> Array2<f32> {
        let mut out = Array2::<f32>::zeros(((to - from) as usize, self.dims));
        for (mut row, g) in out.rows_mut().into_iter().zip(from..to) {
            if g < self.feat_start as isize || g >= self.feat_end as isize {
                row.assign(&ndarray::ArrayView1::from(pad));
            } else {
                let a = (g as usize - self.feat_start) * self.dims;
                row.assign(&ndarray::ArrayView1::from(&self.feats[a..a + self.dims]));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Bundle;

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
    fn odd_rates_align_and_short_input_fails_like_offline() {
        let g = shipped();
        // 22 050 Hz gives 1102.5 samples per frame: stretches start every second frame.
        let s = Stream::new(&g, 22_050).expect("stream");
        assert_eq!(s.align, 2);
        assert!(s.latency_s() > 1.5);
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
