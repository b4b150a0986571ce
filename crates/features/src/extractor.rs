//! [`Extractor`]: the feature pipeline planned once for a configuration and an input rate, then
//! run on as many signals as needed (many recordings at one rate; live audio goes to a
//! [`LiveExtractor`](crate::LiveExtractor) instead, which computes each frame once).

use crate::audio::Audio;
use crate::config::{FeatureBlock, FeatureConfig, ProsodyConfig};
use crate::error::{FeatureError, Result};
use crate::extract::{assemble, Features, Native};
use crate::intensity::IntensityPlan;
use crate::mel::MelPlan;
use crate::mfcc::MfccPlan;
use crate::pitch::PitchPlan;
use crate::prosody::{self, ProsodyTracks};
use crate::resample::StreamResampler;
use ndarray::Array2;

/// The features of a [`FeatureConfig`], planned once for audio at one sample rate.
///
/// [`Extractor::new`] checks the configuration and plans every part of the analysis that does
/// not depend on the signal's length: the resampler's filter, the FFTs, windows, mel and MFCC
/// filterbanks, the DCT matrix, the pitch tracker's window and its autocorrelation, the intensity
/// window. [`Extractor::extract`] then gives exactly what [`extract()`](crate::extract()) gives,
/// bit for bit, reusing the plans and the pitch tracker's scratch memory; only what depends on
/// the length is placed per call (Praat's frame grids are centred on the recording).
///
/// An extractor is [`Send`]: a server can hold one per worker.
///
/// ```
/// use gesture_features::{extract, preset, Audio, Extractor};
///
/// let config = preset("mfcc+prosody")?;
/// let mut extractor = Extractor::new(&config, 16_000)?;
/// // Two stretches of a 150 Hz tone, one and a half and two seconds long.
/// let tone: Vec<f32> = (0..32_000)
///     .map(|i| 0.3 * (2.0 * std::f32::consts::PI * 150.0 * i as f32 / 16_000.0).sin())
///     .collect();
/// for stretch in [&tone[..24_000], &tone[..]] {
///     let audio = Audio::new(stretch.to_vec(), 16_000);
///     let features = extractor.extract(&audio)?;
///     assert_eq!(features, extract(&audio, &config)?);
/// }
/// # Ok::<(), gesture_features::FeatureError>(())
/// ```
pub struct Extractor {
    config: FeatureConfig,
    /// Rate of the audio given.
    input_rate: u32,
    /// Rate of the analysis (the configuration's, or the input's when it names none).
    rate: u32,
    /// From the input rate to the analysis rate, when they differ.
    resampler: Option<StreamResampler>,
    blocks: Vec<BlockPlan>,
}

/// One block of the configuration, planned.
enum BlockPlan {
    Mfcc(MfccPlan),
    Mel(MelPlan),
    Prosody {
        config: ProsodyConfig,
        pitch: Box<PitchPlan>,
        intensity: IntensityPlan,
    },
    Pitch {
        config: ProsodyConfig,
        pitch: Box<PitchPlan>,
    },
    Intensity {
        config: ProsodyConfig,
        intensity: IntensityPlan,
    },
}

// A server moves an extractor into the task that uses it.
const _: () = {
    const fn send<T: Send>() {}
    send::<Extractor>()
};

impl Extractor {
    /// Plans the features `config` describes for audio at `sample_rate` Hz (resampled to the
    /// configuration's rate when it names another).
    ///
    /// Errors when the configuration is invalid ([`FeatureError::Config`]), cannot analyse audio
    /// at its rate ([`FeatureError::UnsupportedRate`]), or `sample_rate` is 0
    /// ([`FeatureError::BadSampleRate`]).
    pub fn new(config: &FeatureConfig, sample_rate: u32) -> Result<Self> {
        config.validate()?;
        if sample_rate == 0 {
            return Err(FeatureError::BadSampleRate { rate: 0.0 });
        }
        let (rate, resampler) = match config.sample_rate {
            Some(to) if to != sample_rate => (to, Some(StreamResampler::new(sample_rate, to)?)),
            _ => (sample_rate, None),
        };
        let blocks = config
            .blocks
            .iter()
            .map(|block| BlockPlan::new(block, rate))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            config: config.clone(),
            input_rate: sample_rate,
            rate,
            resampler,
            blocks,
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

    /// The features of `audio`, as [`extract()`](crate::extract()) computes them.
    ///
    /// Errors with [`FeatureError::WrongSampleRate`] when `audio` is not at
    /// [`sample_rate`](Self::sample_rate), and otherwise as `extract()`:
    /// [`FeatureError::TooShort`] when the audio yields no frame,
    /// [`FeatureError::NonFiniteSamples`] for a NaN or infinite sample (checked before any
    /// analysis or resampling reads them, whatever the features).
    pub fn extract(&mut self, audio: &Audio) -> Result<Features> {
        if audio.sample_rate != self.input_rate {
            return Err(FeatureError::WrongSampleRate {
                expected: self.input_rate,
                got: audio.sample_rate,
            });
        }
        self.extract_samples(&audio.samples)
    }

    /// The features of `samples` (mono, in [-1, 1]) at [`sample_rate`](Self::sample_rate):
    /// [`extract`](Self::extract) without wrapping them in an [`Audio`].
    pub fn extract_samples(&mut self, samples: &[f32]) -> Result<Features> {
        crate::pitch::check_finite(samples)?;
        let resampled;
        let x = match &mut self.resampler {
            Some(r) => {
                resampled = r.whole(samples)?;
                &resampled[..]
            }
            None => samples,
        };
        if x.is_empty() {
            return Err(FeatureError::TooShort {
                reason: "the audio has no samples".into(),
            });
        }
        let duration = x.len() as f64 / f64::from(self.rate);
        // The blocks side by side on the pool's threads (and their frames too).
        let blocks: Vec<&mut BlockPlan> = self.blocks.iter_mut().collect();
        let natives = crate::parallel::map_each(blocks, |block| {
            block.frames(x, duration).map(|frames| Native {
                frames,
                pooled: false,
            })
        })
        .into_iter()
        .collect::<Result<Vec<_>>>()?;
        assemble(&self.config, natives, duration)
    }
}

impl std::fmt::Debug for Extractor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Extractor")
            .field("sample_rate", &self.input_rate)
            .field("analysis_rate", &self.rate)
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl BlockPlan {
    /// Plans `block` at `rate` Hz.
    fn new(block: &FeatureBlock, rate: u32) -> Result<Self> {
        let fs = f64::from(rate);
        let pitch = |c: &ProsodyConfig| -> Result<Box<PitchPlan>> {
            PitchPlan::for_rate(fs, c.time_step, &c.pitch).map(Box::new)
        };
        let intensity = |c: &ProsodyConfig| IntensityPlan::for_rate(fs, c.time_step, &c.intensity);
        Ok(match block {
            FeatureBlock::Mfcc(c) => Self::Mfcc(MfccPlan::new(c, rate)?),
            FeatureBlock::MelSpectrogram(c) => Self::Mel(MelPlan::new(c, rate)?),
            FeatureBlock::Prosody(c) => Self::Prosody {
                config: c.clone(),
                pitch: pitch(c)?,
                intensity: intensity(c)?,
            },
            FeatureBlock::Pitch(c) => Self::Pitch {
                config: c.clone(),
                pitch: pitch(c)?,
            },
            FeatureBlock::Intensity(c) => Self::Intensity {
                config: c.clone(),
                intensity: intensity(c)?,
            },
        })
    }

    /// The block's frames at its native rate for the samples `x`, lasting `duration` seconds.
    fn frames(&mut self, x: &[f32], duration: f64) -> Result<Array2<f64>> {
        Ok(match self {
            Self::Mfcc(plan) => plan.compute(x),
            Self::Mel(plan) => plan.compute(x),
            Self::Prosody {
                config,
                pitch,
                intensity,
            } => {
                let (pitch, intensity) =
                    rayon::join(|| pitch.track_of(x), || intensity.track_of(x));
                let (pitch, intensity) = (pitch?, intensity?);
                let tracks = ProsodyTracks {
                    pitch: &pitch,
                    intensity: &intensity,
                };
                prosody::prosody_of(&tracks, duration, config)
            }
            Self::Pitch { config, pitch } => {
                prosody::raw_pitch_of(&pitch.track_of(x)?, duration, config)
            }
            Self::Intensity { config, intensity } => {
                prosody::raw_intensity_of(&intensity.track_of(x)?, duration, config)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::preset;

    #[test]
    fn audio_at_another_rate_is_refused() {
        let mut e = Extractor::new(&preset("mfcc").unwrap(), 16_000).unwrap();
        let err = e.extract(&Audio::new(vec![0.0; 8_000], 8_000)).unwrap_err();
        assert!(
            matches!(
                err,
                FeatureError::WrongSampleRate {
                    expected: 16_000,
                    got: 8_000
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn a_rate_of_zero_is_refused_when_planning() {
        let err = Extractor::new(&preset("prosody").unwrap(), 0).unwrap_err();
        assert!(matches!(err, FeatureError::BadSampleRate { .. }), "{err}");
    }
}
