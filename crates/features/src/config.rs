//! The feature configuration: every parameter of a feature set, serde-serialisable so that a model
//! bundle carries exactly the settings its network was trained with.

use crate::error::{FeatureError, Result};
use crate::intensity::IntensityConfig;
use crate::pitch::PitchConfig;
use serde::{Deserialize, Serialize};

/// A whole feature set: optional resampling, then blocks computed on the same audio, pooled to
/// `fps`, concatenated in order and cut to the shortest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureConfig {
    /// Resample the decoded mono audio to this rate (Hz) before any analysis; `None` (the
    /// default) analyses the file at its own rate.
    #[serde(default)]
    pub sample_rate: Option<u32>,
    /// Output frame rate in frames per second (20 for every model of the paper). Each block's
    /// native rate divided by its pooling factor must equal it.
    pub fps: f64,
    /// The blocks, concatenated column-wise in this order.
    pub blocks: Vec<FeatureBlock>,
}

/// One block of columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FeatureBlock {
    /// MFCCs with python_speech_features 0.6 semantics.
    Mfcc(MfccConfig),
    /// Log mel spectrogram with librosa semantics.
    MelSpectrogram(MelConfig),
    /// The paper's four prosodic features: intensity, Δintensity, log-F0, ΔF0 (normalised as in
    /// Chiu & Marsella 2011).
    Prosody(ProsodyConfig),
    /// Raw F0 in Hz (0 where unvoiced) on the prosody grid: for inspection and parity tests.
    Pitch(ProsodyConfig),
    /// Raw intensity in dB on the prosody grid: for inspection and parity tests.
    Intensity(ProsodyConfig),
}

/// How samples are scaled before analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleScale {
    /// Samples in [-1, 1] (default; what librosa and Praat see).
    #[default]
    Unit,
    /// Samples × 32768, as `scipy.io.wavfile.read` gives 16-bit files (what the original MFCC
    /// code saw). Raises MFCC c0 by 2·ln 32768 ≈ 20.79.
    Int16,
}

impl SampleScale {
    /// The factor applied to samples in [-1, 1].
    pub fn factor(self) -> f64 {
        match self {
            SampleScale::Unit => 1.0,
            SampleScale::Int16 => 32768.0,
        }
    }
}

/// Reduction of a block's native frame rate to the output rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pooling {
    /// How frames are combined.
    pub mode: PoolMode,
    /// Number of native frames per output frame (1 = no pooling).
    pub factor: usize,
}

/// Combination of the native frames of one output frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoolMode {
    /// Mean of each block of `factor` frames (the paper). A trailing partial block is averaged
    /// over the frames it has.
    Mean,
    /// Keep frames 0, factor, 2·factor, … (the released `trinity-demo` MFCC code).
    Decimate,
}

impl Pooling {
    /// No pooling: the block's native rate is the output rate.
    pub const NONE: Pooling = Pooling {
        mode: PoolMode::Decimate,
        factor: 1,
    };
    /// Block means of `factor` frames.
    pub fn mean(factor: usize) -> Self {
        Pooling {
            mode: PoolMode::Mean,
            factor,
        }
    }
    /// Decimation by `factor`.
    pub fn decimate(factor: usize) -> Self {
        Pooling {
            mode: PoolMode::Decimate,
            factor,
        }
    }
}

/// Delta (regression) features appended after a block's own columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeltaConfig {
    /// 1 appends Δ, 2 appends Δ and ΔΔ.
    pub order: usize,
    /// Regression half-width N of python_speech_features' `delta` (2 is customary).
    pub width: usize,
}

/// MFCC parameters, named as python_speech_features names them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MfccConfig {
    /// Analysis window length in seconds.
    pub winlen: f64,
    /// Step between windows in seconds.
    pub winstep: f64,
    /// Number of cepstra kept.
    pub numcep: usize,
    /// Number of mel filters (default 26).
    #[serde(default = "default_nfilt")]
    pub nfilt: usize,
    /// FFT size (default 512); longer frames are truncated to it, as numpy's `rfft(x, n)` does.
    #[serde(default = "default_nfft")]
    pub nfft: usize,
    /// Lowest filter edge in Hz (default 0).
    #[serde(default)]
    pub lowfreq: f64,
    /// Highest filter edge in Hz (default: half the sample rate).
    #[serde(default)]
    pub highfreq: Option<f64>,
    /// Pre-emphasis coefficient (default 0.97; 0 disables).
    #[serde(default = "default_preemph")]
    pub preemph: f64,
    /// Cepstral lifter L (default 22; 0 disables).
    #[serde(default = "default_ceplifter")]
    pub ceplifter: usize,
    /// Replace c0 by the log frame energy (default true).
    #[serde(default = "default_true")]
    pub append_energy: bool,
    /// Sample scale (default `unit`).
    #[serde(default)]
    pub sample_scale: SampleScale,
    /// Optional deltas.
    #[serde(default)]
    pub deltas: Option<DeltaConfig>,
    /// Pooling to the output rate.
    pub pool: Pooling,
}

/// Log mel spectrogram parameters (librosa names, lengths in seconds so one configuration serves
/// any sample rate; each is rounded to whole samples).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MelConfig {
    /// FFT and window length in seconds (librosa's default 2048 samples is 2048/22050 s at
    /// 22.05 kHz, 2048/44100 s at 44.1 kHz).
    pub n_fft_s: f64,
    /// Hop length in seconds.
    pub hop_s: f64,
    /// Number of mel bands.
    pub n_mels: usize,
    /// Lowest band edge in Hz.
    pub fmin: f64,
    /// Highest band edge in Hz (default: half the sample rate).
    #[serde(default)]
    pub fmax: Option<f64>,
    /// Exponent of the magnitude (default 2: power).
    #[serde(default = "default_power")]
    pub power: f64,
    /// Pad the signal by half a window on each side (default true, as librosa's `center`).
    #[serde(default = "default_true")]
    pub center: bool,
    /// How the centred signal is padded (default `reflect`).
    #[serde(default)]
    pub pad_mode: PadMode,
    /// Offset inside the logarithm: `ln(S + log_offset)` (default 1e-10).
    #[serde(default = "default_log_offset")]
    pub log_offset: f64,
    /// Sample scale (default `unit`).
    #[serde(default)]
    pub sample_scale: SampleScale,
    /// Optional deltas.
    #[serde(default)]
    pub deltas: Option<DeltaConfig>,
    /// Pooling to the output rate.
    pub pool: Pooling,
}

/// Padding of a centred STFT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PadMode {
    /// Mirror the signal without repeating the edge sample (numpy `reflect`).
    #[default]
    Reflect,
    /// Zeros (librosa ≥ 0.10's default).
    Constant,
}

/// Prosody parameters: the Praat analyses and the sampling grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProsodyConfig {
    /// Time step Δ of the analyses and of the sampling grid `t = 0, Δ, 2Δ, … < duration − Δ`.
    pub time_step: f64,
    /// Pitch analysis parameters (Praat defaults).
    #[serde(default)]
    pub pitch: PitchConfig,
    /// Intensity analysis parameters (Praat defaults).
    #[serde(default)]
    pub intensity: IntensityConfig,
    /// Pooling to the output rate.
    pub pool: Pooling,
}

fn default_nfilt() -> usize {
    26
}
fn default_nfft() -> usize {
    512
}
fn default_preemph() -> f64 {
    0.97
}
fn default_ceplifter() -> usize {
    22
}
fn default_true() -> bool {
    true
}
fn default_power() -> f64 {
    2.0
}
fn default_log_offset() -> f64 {
    1e-10
}

impl FeatureBlock {
    /// Number of columns this block contributes.
    pub fn dims(&self) -> usize {
        let with_deltas =
            |base: usize, d: &Option<DeltaConfig>| base * (1 + d.map_or(0, |d| d.order));
        match self {
            FeatureBlock::Mfcc(c) => with_deltas(c.numcep, &c.deltas),
            FeatureBlock::MelSpectrogram(c) => with_deltas(c.n_mels, &c.deltas),
            FeatureBlock::Prosody(_) => 4,
            FeatureBlock::Pitch(_) | FeatureBlock::Intensity(_) => 1,
        }
    }

    /// The block's pooling.
    pub fn pooling(&self) -> Pooling {
        match self {
            FeatureBlock::Mfcc(c) => c.pool,
            FeatureBlock::MelSpectrogram(c) => c.pool,
            FeatureBlock::Prosody(c) | FeatureBlock::Pitch(c) | FeatureBlock::Intensity(c) => {
                c.pool
            }
        }
    }

    /// The block's native frame step in seconds.
    pub fn native_step(&self) -> f64 {
        match self {
            FeatureBlock::Mfcc(c) => c.winstep,
            FeatureBlock::MelSpectrogram(c) => c.hop_s,
            FeatureBlock::Prosody(c) | FeatureBlock::Pitch(c) | FeatureBlock::Intensity(c) => {
                c.time_step
            }
        }
    }

    /// Short name used in column labels.
    pub fn label(&self) -> &'static str {
        match self {
            FeatureBlock::Mfcc(_) => "mfcc",
            FeatureBlock::MelSpectrogram(_) => "mel",
            FeatureBlock::Prosody(_) => "prosody",
            FeatureBlock::Pitch(_) => "pitch",
            FeatureBlock::Intensity(_) => "intensity",
        }
    }
}

impl FeatureConfig {
    /// Total number of columns.
    pub fn dims(&self) -> usize {
        self.blocks.iter().map(FeatureBlock::dims).sum()
    }

    /// Parses a configuration from JSON and validates it.
    pub fn from_json(text: &str) -> Result<Self> {
        let cfg: FeatureConfig =
            serde_json::from_str(text).map_err(|e| FeatureError::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Serialises the configuration as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a FeatureConfig always serialises")
    }

    /// Checks every parameter for sense: positive lengths, pooled rates equal to `fps`, filter
    /// edges in order.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(FeatureError::Config(m));
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad(format!("fps must be positive, got {}", self.fps));
        }
        if self.blocks.is_empty() {
            return bad("no feature blocks".into());
        }
        if let Some(sr) = self.sample_rate {
            if !(1000..=768_000).contains(&sr) {
                return bad(format!("sample_rate {sr} Hz is outside 1000..=768000"));
            }
        }
        for (i, b) in self.blocks.iter().enumerate() {
            let name = format!("block {i} ({})", b.label());
            let pool = b.pooling();
            if pool.factor == 0 {
                return bad(format!("{name}: pooling factor must be at least 1"));
            }
            let step = b.native_step();
            if !(step.is_finite() && step > 0.0) {
                return bad(format!("{name}: frame step must be positive, got {step}"));
            }
            let pooled_fps = 1.0 / (step * pool.factor as f64);
            if (pooled_fps - self.fps).abs() > 1e-3 * self.fps {
                return bad(format!(
                    "{name}: frame step {step} s pooled by {} gives {pooled_fps:.4} fps, not {}",
                    pool.factor, self.fps
                ));
            }
            if let Some(d) = match b {
                FeatureBlock::Mfcc(c) => c.deltas,
                FeatureBlock::MelSpectrogram(c) => c.deltas,
                _ => None,
            } {
                if d.order == 0 || d.order > 2 || d.width == 0 {
                    return bad(format!("{name}: deltas need order 1 or 2 and width ≥ 1"));
                }
            }
            match b {
                FeatureBlock::Mfcc(c) => {
                    if !(c.winlen > 0.0 && c.winlen.is_finite()) {
                        return bad(format!("{name}: winlen must be positive"));
                    }
                    if c.numcep == 0 || c.nfilt == 0 || c.numcep > c.nfilt {
                        return bad(format!(
                            "{name}: need 1 ≤ numcep ≤ nfilt, got numcep {} nfilt {}",
                            c.numcep, c.nfilt
                        ));
                    }
                    if c.nfft < 2 {
                        return bad(format!("{name}: nfft must be at least 2"));
                    }
                    if let Some(h) = c.highfreq {
                        if h <= c.lowfreq {
                            return bad(format!("{name}: highfreq must exceed lowfreq"));
                        }
                    }
                }
                FeatureBlock::MelSpectrogram(c) => {
                    if !(c.n_fft_s > 0.0 && c.n_fft_s.is_finite()) || c.n_mels == 0 {
                        return bad(format!("{name}: need n_fft_s > 0 and n_mels ≥ 1"));
                    }
                    if c.fmin < 0.0 || c.fmax.is_some_and(|f| f <= c.fmin) {
                        return bad(format!("{name}: need 0 ≤ fmin < fmax"));
                    }
                    if c.log_offset.is_nan() || c.log_offset <= 0.0 {
                        return bad(format!("{name}: log_offset must be positive"));
                    }
                }
                FeatureBlock::Prosody(c) | FeatureBlock::Pitch(c) | FeatureBlock::Intensity(c) => {
                    let p = &c.pitch;
                    if !(p.floor > 0.0 && p.ceiling > p.floor) || p.max_candidates < 2 {
                        return bad(format!(
                            "{name}: need 0 < pitch floor < ceiling and at least 2 candidates"
                        ));
                    }
                    if c.intensity.min_pitch.is_nan() || c.intensity.min_pitch <= 0.0 {
                        return bad(format!("{name}: intensity min_pitch must be positive"));
                    }
                }
            }
        }
        Ok(())
    }
}
