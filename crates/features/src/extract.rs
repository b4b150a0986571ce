//! The feature pipeline: resample if asked, compute every block at its native rate, add deltas,
//! pool to the output rate, concatenate and cut to the shortest block.

use crate::audio::Audio;
use crate::config::{FeatureBlock, FeatureConfig};
use crate::deltas::delta;
use crate::error::{FeatureError, Result};
use crate::extractor::Extractor;
use crate::pool::pool;
use ndarray::{concatenate, s, Array2, Axis};

/// Features at the output frame rate: `data` is `[frames, dims]`, frame `k` starts at `k / fps`.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    /// The matrix.
    pub data: Array2<f32>,
    /// Frames per second.
    pub fps: f64,
    /// One label per column (`mfcc_0`, `mel_63`, `intensity`, `d_pitch`, …).
    pub columns: Vec<String>,
}

impl Features {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.data.nrows()
    }
}

/// Computes the features `config` describes on `audio`.
///
/// Errors with [`FeatureError::TooShort`] when the audio yields no frame at all (prosody needs at
/// least three periods of the pitch floor, 40 ms at 75 Hz, and one time step); MFCC and mel
/// blocks alone give one (zero-padded) frame for any non-empty input.
///
/// This plans the whole analysis for one call: to analyse many signals at one rate, plan an
/// [`Extractor`] once instead (the same features, bit for bit).
pub fn extract(audio: &Audio, config: &FeatureConfig) -> Result<Features> {
    Extractor::new(config, audio.sample_rate)?.extract(audio)
}

/// One block's frames at its native rate, or already pooled (by the same arithmetic as
/// [`pool`]) when it has no deltas.
pub(crate) struct Native {
    pub frames: Array2<f64>,
    pub pooled: bool,
}

/// Adds deltas to each block's native frames, pools them to the output rate, concatenates and
/// cuts to the shortest block: the last steps of [`Extractor::extract`] and of
/// [`crate::passes::extract_from`].
pub(crate) fn assemble(
    config: &FeatureConfig,
    natives: Vec<Native>,
    duration: f64,
) -> Result<Features> {
    let mut blocks = Vec::with_capacity(config.blocks.len());
    let mut columns = Vec::new();
    for (block, native) in config.blocks.iter().zip(natives) {
        let (frames, names) = with_deltas(block, native.frames);
        blocks.push(if native.pooled {
            frames
        } else {
            pool(&frames, block.pooling())
        });
        columns.extend(names);
    }
    let frames = blocks.iter().map(|b| b.nrows()).min().unwrap_or(0);
    if frames == 0 {
        return Err(FeatureError::TooShort {
            reason: format!(
                "{duration:.4} s of audio gives no feature frame (prosody needs more than 3 \
                 periods of the pitch floor and one time step)"
            ),
        });
    }
    let views: Vec<_> = blocks.iter().map(|b| b.slice(s![..frames, ..])).collect();
    let data = concatenate(Axis(1), &views)
        .expect("blocks share the frame count")
        .mapv(|v| v as f32);
    Ok(Features {
        data,
        fps: config.fps,
        columns,
    })
}

/// The feature vector of silence: what `config` computes on an all-zero signal. Models pad their
/// context windows with it at the start and end of a recording.
pub fn silence_vector(config: &FeatureConfig) -> Result<Vec<f32>> {
    let rate = config.sample_rate.unwrap_or(16_000);
    let audio = Audio::new(vec![0.0; rate as usize], rate);
    let f = extract(&audio, config)?;
    Ok(f.data.row(f.frames() / 2).to_vec())
}

/// Appends the block's deltas (if configured) and names every column.
fn with_deltas(block: &FeatureBlock, native: Array2<f64>) -> (Array2<f64>, Vec<String>) {
    let base: Vec<String> = match block {
        FeatureBlock::Prosody(_) => ["intensity", "d_intensity", "pitch", "d_pitch"]
            .map(String::from)
            .to_vec(),
        FeatureBlock::Pitch(_) => vec!["f0_hz".into()],
        FeatureBlock::Intensity(_) => vec!["intensity_db".into()],
        _ => (0..native.ncols())
            .map(|i| format!("{}_{i}", block.label()))
            .collect(),
    };
    let deltas = match block {
        FeatureBlock::Mfcc(c) => c.deltas,
        FeatureBlock::MelSpectrogram(c) => c.deltas,
        _ => None,
    };
    let Some(d) = deltas else {
        return (native, base);
    };
    let mut parts = vec![native];
    let mut names = base.clone();
    for order in 1..=d.order {
        let next = delta(parts.last().expect("non-empty"), d.width);
        let prefix = if order == 1 { "d" } else { "dd" };
        names.extend(base.iter().map(|b| format!("{prefix}_{b}")));
        parts.push(next);
    }
    let views: Vec<_> = parts.iter().map(|p| p.view()).collect();
    (
        concatenate(Axis(1), &views).expect("same frame count"),
        names,
    )
}
