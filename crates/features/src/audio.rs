//! Decoded audio: mono samples in [-1, 1] at a known rate.

/// Mono audio, samples in [-1, 1] (channels already averaged in floating point).
#[derive(Debug, Clone, PartialEq)]
pub struct Audio {
    /// The samples.
    pub samples: Vec<f32>,
    /// Samples per second.
    pub sample_rate: u32,
    /// Number of channels of the source before mixing to mono (1 when synthesised).
    pub source_channels: usize,
}

impl Audio {
    /// Wraps mono samples.
    pub fn new(samples: Vec<f32>, sample_rate: u32) -> Self {
        Self {
            samples,
            sample_rate,
            source_channels: 1,
        }
    }

    /// Duration in seconds (`samples / rate`, as Praat and librosa count it).
    pub fn duration(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate as f64
    }
}
