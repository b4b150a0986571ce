//! [`LiveExtractor`]: the features of audio that arrives in pieces (a microphone, a speech
//! synthesiser), each frame computed once, as soon as the samples it reads have arrived.
//!
//! Features of bounded support — MFCC, the mel spectrogram, their deltas and pooling, and the
//! resampling before them — come out exactly as [`extract()`](crate::extract()) computes them on
//! the whole recording: bit for bit when no resampling is needed or when it downsamples, to
//! rounding when it upsamples (a shorter resampling chunk keeps the latency down there).
//!
//! Praat's prosody is not of bounded support (SPEC §3.3): its frame grid is centred on the whole
//! recording, its voicing scale is the recording's global peak, and its Viterbi path runs over
//! all frames. A live extraction places frame 0 half a window after the first sample, takes the
//! peak of what has arrived so far, and searches the path again every [`LiveOptions::hop_s`]
//! over the frames not yet final plus [`LiveOptions::history_s`] before them; a pitch frame is
//! final once it lies [`LiveOptions::margin_s`] before the newest frame. Each frame's candidates
//! are still computed only once. So the prosody differs slightly from offline, and only where the
//! recording's end or its loudest moment would have changed it.
//!
//! What a live extraction gives depends only on the signal, never on how it was cut into
//! pieces: the same rows, in the same order, whatever the pieces' sizes.

mod blocks;
mod rows;

use crate::bandfill::{LiveBandFill, DEFAULT_LEVEL_DB};
use crate::config::FeatureConfig;
use crate::error::{FeatureError, Result};
use crate::resample::StreamResampler;
use blocks::{Block, Timing};

/// Input samples a resampling chunk holds when upsampling live audio (the offline chunk, 4096,
/// would hold frames back for a quarter of a second at 16 kHz).
const LIVE_UPSAMPLING_CHUNK: usize = 1024;

/// How a [`LiveExtractor`] settles Praat's prosody, and whether it fills an empty band.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    /// Seconds of pitch frames between two searches of the Viterbi path (default 0.05).
    pub hop_s: f64,
    /// Seconds at the end of a search whose pitch stays open for the next search (default
    /// 0.25).
    pub margin_s: f64,
    /// Seconds of final pitch frames before the open ones that a search starts from (default
    /// 1).
    pub history_s: f64,
    /// Whether audio below the configuration's sample rate gets a noise floor in its empty
    /// band once upsampled, at [`DEFAULT_LEVEL_DB`] re the RMS of what has arrived so far
    /// ([`crate::bandfill::fill_empty_band`] offline; default false, as [`crate::extract()`]).
    pub band_fill: bool,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            hop_s: 0.05,
            margin_s: 0.25,
            history_s: 1.0,
            band_fill: false,
        }
    }
}

/// The features of a [`FeatureConfig`] for audio that arrives in pieces; see the module
/// documentation for what equals offline extraction.
///
/// ```
/// use gesture_features::{extract, preset, Audio, LiveExtractor, LiveOptions};
///
/// let config = preset("mfcc")?;
/// let tone: Vec<f32> = (0..32_000)
///     .map(|i| 0.3 * (2.0 * std::f32::consts::PI * 150.0 * i as f32 / 16_000.0).sin())
///     .collect();
/// let mut live = LiveExtractor::new(&config, 16_000, &LiveOptions::default())?;
/// let mut rows = Vec::new();
/// for piece in tone.chunks(1_600) {
///     live.push(piece, &mut rows)?; // the rows that became final, often none
/// }
/// live.finish(&mut rows)?;
/// let offline = extract(&Audio::new(tone, 16_000), &config)?;
/// assert_eq!(rows, offline.data.iter().copied().collect::<Vec<f32>>());
/// # Ok::<(), gesture_features::FeatureError>(())
/// ```
pub struct LiveExtractor {
    config: FeatureConfig,
    input_rate: u32,
    resampler: Option<StreamResampler>,
    fill: Option<LiveBandFill>,
    /// Samples at the analysis rate from `base` on.
    buffer: Vec<f32>,
    base: usize,
    blocks: Vec<Block>,
    /// Rows handed on.
    given: usize,
    /// Input samples taken.
    received: usize,
    ended: bool,
}

// A server moves a stream's extractor into the task that serves it.
const _: () = {
    const fn send<T: Send>() {}
    send::<LiveExtractor>()
};

impl LiveExtractor {
    /// Plans the features `config` describes for live audio at `sample_rate` Hz.
    ///
    /// Errors as [`Extractor::new`](crate::Extractor::new), and with [`FeatureError::Config`]
    /// for a negative or non-finite timing in `options`.
    pub fn new(config: &FeatureConfig, sample_rate: u32, options: &LiveOptions) -> Result<Self> {
        config.validate()?;
        if sample_rate == 0 {
            return Err(FeatureError::BadSampleRate { rate: 0.0 });
        }
        for (name, v) in [
            ("hop_s", options.hop_s),
            ("margin_s", options.margin_s),
            ("history_s", options.history_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(FeatureError::Config(format!(
                    "live features: {name} must be a non-negative number of seconds, got {v}"
                )));
            }
        }
        let rate = config.sample_rate.unwrap_or(sample_rate);
        let upsampling = rate > sample_rate;
        let fill = if upsampling && options.band_fill {
            LiveBandFill::new(rate, f64::from(sample_rate) / 2.0, DEFAULT_LEVEL_DB)
        } else {
            None
        };
        let resampler = if rate == sample_rate {
            None
        } else if fill.is_some() {
            let chunk = LIVE_UPSAMPLING_CHUNK;
            Some(StreamResampler::with_chunk(sample_rate, rate, chunk)?)
        } else {
            Some(StreamResampler::new(sample_rate, rate)?)
        };
        let timing = Timing {
            hop_s: options.hop_s,
            margin_s: options.margin_s,
            history_s: options.history_s,
        };
        let blocks = config
            .blocks
            .iter()
            .map(|b| Block::plan(b, rate, timing))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            config: config.clone(),
            input_rate: sample_rate,
            resampler,
            fill,
            buffer: Vec::new(),
            base: 0,
            blocks,
            given: 0,
            received: 0,
            ended: false,
        })
    }

    /// The configuration planned.
    pub fn config(&self) -> &FeatureConfig {
        &self.config
    }

    /// The sample rate of the audio this extractor takes, in Hz.
    pub fn sample_rate(&self) -> u32 {
        self.input_rate
    }

    /// Columns of a row.
    pub fn dims(&self) -> usize {
        self.config.dims()
    }

    /// Rows handed on so far.
    pub fn rows_out(&self) -> usize {
        self.given
    }

    /// Seconds of audio after the end of a row's frame that the row waits for, at most: the
    /// analysis windows that reach past it, the pitch path's margin, and the resampler's chunk
    /// and delay.
    pub fn reach_s(&self) -> f64 {
        let resampling = self
            .resampler
            .as_ref()
            .map_or(0.0, StreamResampler::latency_s);
        let blocks = self.blocks.iter().map(Block::reach_s).fold(0.0, f64::max);
        resampling + blocks
    }

    /// Input samples taken so far.
    pub fn samples_in(&self) -> usize {
        self.received
    }

    /// Takes the next samples (mono, in [-1, 1]) and appends to `out` the rows that became
    /// final (`dims()` values each, row after row); returns how many.
    ///
    /// Errors with [`FeatureError::NonFiniteSamples`] (counting from the stream's first sample)
    /// for a NaN or infinite sample, and then takes none of `samples`; with
    /// [`FeatureError::Ended`] after [`finish`](Self::finish).
    pub fn push(&mut self, samples: &[f32], out: &mut Vec<f32>) -> Result<usize> {
        if self.ended {
            return Err(FeatureError::Ended);
        }
        if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
            return Err(FeatureError::NonFiniteSamples {
                index: self.received + i,
            });
        }
        self.received += samples.len();
        let (buffer, fill) = (&mut self.buffer, &mut self.fill);
        match &mut self.resampler {
            None => buffer.extend_from_slice(samples),
            Some(r) => r.push(samples, &mut |y| {
                append(buffer, fill, y);
                Ok(())
            })?,
        }
        for b in &mut self.blocks {
            b.advance(&self.buffer, self.base)?;
        }
        let given = self.hand_on(None, out);
        self.forget();
        Ok(given)
    }

    /// Ends the audio: appends the remaining rows to `out` (the last frames as offline
    /// extraction computes a recording's end) and returns how many.
    ///
    /// Errors as offline extraction does for audio too short to give a frame
    /// ([`FeatureError::TooShort`]), and with [`FeatureError::Ended`] when called again.
    pub fn finish(&mut self, out: &mut Vec<f32>) -> Result<usize> {
        if self.ended {
            return Err(FeatureError::Ended);
        }
        self.ended = true;
        if let Some(r) = self.resampler.take() {
            let (buffer, fill) = (&mut self.buffer, &mut self.fill);
            r.finish(&mut |y| {
                append(buffer, fill, y);
                Ok(())
            })?;
        }
        let n = self.base + self.buffer.len();
        if n == 0 {
            return Err(FeatureError::TooShort {
                reason: "the audio has no samples".into(),
            });
        }
        for b in &mut self.blocks {
            b.finish(&self.buffer, self.base, n)?;
        }
        let total = self.blocks.iter_mut().map(|b| b.out().end()).min();
        if total.unwrap_or(0) == 0 {
            let duration = n as f64 / f64::from(self.config.sample_rate.unwrap_or(self.input_rate));
            return Err(FeatureError::TooShort {
                reason: format!(
                    "{duration:.4} s of audio gives no feature frame (prosody needs more than 3 \
                     periods of the pitch floor and one time step)"
                ),
            });
        }
        Ok(self.hand_on(total, out))
    }

    /// Appends the rows every block has (up to `limit`) to `out`.
    fn hand_on(&mut self, limit: Option<usize>, out: &mut Vec<f32>) -> usize {
        let ready = self
            .blocks
            .iter_mut()
            .map(|b| b.out().end())
            .min()
            .unwrap_or(0);
        let ready = limit.map_or(ready, |l| ready.min(l));
        let first = self.given;
        for k in first..ready {
            for b in &mut self.blocks {
                out.extend(b.out().row(k).iter().map(|&v| v as f32));
            }
        }
        self.given = ready.max(first);
        for b in &mut self.blocks {
            b.out().forget_before(self.given);
        }
        self.given - first
    }

    /// Lets go of the samples no frame still reads, once there are enough to be worth moving.
    fn forget(&mut self) {
        let end = self.base + self.buffer.len();
        let keep = self
            .blocks
            .iter()
            .map(Block::needed_from)
            .min()
            .unwrap_or(end)
            .clamp(self.base, end);
        let drop = keep - self.base;
        if drop > 0 && drop >= self.buffer.len() / 2 {
            self.buffer.drain(..drop);
            self.base = keep;
        }
    }
}

/// Appends resampled samples to the buffer, with the noise floor when there is one.
fn append(buffer: &mut Vec<f32>, fill: &mut Option<LiveBandFill>, y: &[f32]) {
    let at = buffer.len();
    buffer.extend_from_slice(y);
    if let Some(f) = fill {
        f.apply(&mut buffer[at..]);
    }
}

impl std::fmt::Debug for LiveExtractor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveExtractor")
            .field("sample_rate", &self.input_rate)
            .field("config", &self.config)
            .field("rows_out", &self.given)
            .finish_non_exhaustive()
    }
}
