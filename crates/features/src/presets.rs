//! Named feature sets: the paper's settings (SPEC.md §3) and the authors' `trinity-demo` model
//! (SPEC.md §8).

use crate::config::{
    FeatureBlock, FeatureConfig, MelConfig, MfccConfig, PadMode, Pooling, ProsodyConfig,
    SampleScale,
};
use crate::error::{FeatureError, Result};

/// Every preset name with a one-line description, in display order.
pub const PRESETS: &[(&str, &str)] = &[
    ("mfcc", "26 MFCCs, 20 ms window, 10 ms hop, mean of 5 frames (paper)"),
    ("spectrogram", "64 log mel bands 20-8000 Hz, 5 ms hop, ~46 ms window, mean of 10 (paper)"),
    ("prosody", "intensity, Δintensity, log-F0, ΔF0 from Praat at 5 ms, mean of 10 (paper)"),
    ("mfcc+prosody", "MFCC then prosody (paper)"),
    ("spectrogram+prosody", "spectrogram then prosody (paper)"),
    ("mfcc+spectrogram", "MFCC then spectrogram (paper)"),
    ("all", "MFCC, spectrogram, prosody (paper)"),
    (
        "trinity-demo",
        "the authors' English model: MFCC 66.7/16.7 ms nfft 512 every 3rd frame + prosody at 5.56 ms, mean of 9",
    ),
];

/// A python_speech_features MFCC block (26 cepstra, 26 filters, nfft 512) on int16-scale
/// samples, as the original code fed it `scipy.io.wavfile` data.
fn mfcc_block(winlen: f64, winstep: f64, pool: Pooling) -> FeatureBlock {
    FeatureBlock::Mfcc(MfccConfig {
        winlen,
        winstep,
        numcep: 26,
        nfilt: 26,
        nfft: 512,
        lowfreq: 0.0,
        highfreq: None,
        preemph: 0.97,
        ceplifter: 22,
        append_energy: true,
        sample_scale: SampleScale::Int16,
        deltas: None,
        pool,
    })
}

/// The paper's MFCC block: 20 ms windows every 10 ms, block means of 5.
pub fn paper_mfcc() -> FeatureBlock {
    mfcc_block(0.02, 0.01, Pooling::mean(5))
}

/// The paper's spectrogram block: librosa's default 2048-sample window at 44.1 kHz (46 ms),
/// 5 ms hop, 64 mel bands between 20 and 8000 Hz, natural log.
pub fn paper_spectrogram() -> FeatureBlock {
    FeatureBlock::MelSpectrogram(MelConfig {
        n_fft_s: 2048.0 / 44100.0,
        hop_s: 0.005,
        n_mels: 64,
        fmin: 20.0,
        fmax: Some(8000.0),
        power: 2.0,
        center: true,
        pad_mode: PadMode::Reflect,
        log_offset: 1e-10,
        sample_scale: SampleScale::Unit,
        deltas: None,
        pool: Pooling::mean(10),
    })
}

/// The paper's prosody block: Praat pitch and intensity every 5 ms, block means of 10.
pub fn paper_prosody() -> FeatureBlock {
    FeatureBlock::Prosody(ProsodyConfig {
        time_step: 0.005,
        pitch: Default::default(),
        intensity: Default::default(),
        pool: Pooling::mean(10),
    })
}

/// The `trinity-demo` MFCC block (SPEC.md §8): 60 fps MFCCs with frames truncated to nfft 512,
/// decimated by 3.
pub fn trinity_mfcc() -> FeatureBlock {
    mfcc_block(0.066_666_666_7, 0.016_666_666_7, Pooling::decimate(3))
}

/// The `trinity-demo` prosody block: Praat at 1/180 s, block means of 9.
pub fn trinity_prosody() -> FeatureBlock {
    FeatureBlock::Prosody(ProsodyConfig {
        time_step: 0.005_555_555_6,
        pitch: Default::default(),
        intensity: Default::default(),
        pool: Pooling::mean(9),
    })
}

/// The configuration a preset names.
pub fn preset(name: &str) -> Result<FeatureConfig> {
    let blocks = match name {
        "mfcc" => vec![paper_mfcc()],
        "spectrogram" => vec![paper_spectrogram()],
        "prosody" => vec![paper_prosody()],
        "mfcc+prosody" => vec![paper_mfcc(), paper_prosody()],
        "spectrogram+prosody" => vec![paper_spectrogram(), paper_prosody()],
        "mfcc+spectrogram" => vec![paper_mfcc(), paper_spectrogram()],
        "all" => vec![paper_mfcc(), paper_spectrogram(), paper_prosody()],
        "trinity-demo" => vec![trinity_mfcc(), trinity_prosody()],
        _ => {
            return Err(FeatureError::UnknownPreset {
                name: name.to_string(),
                known: PRESETS
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })
        }
    };
    // Every preset analyses its input at the rate of the data its models were trained on, so a
    // model sees the same band whatever the file's rate and every frame step is a whole number
    // of samples: the paper's Japanese recordings were 16 kHz, the Trinity data 44.1 kHz.
    let sample_rate = Some(if name == "trinity-demo" {
        44_100
    } else {
        16_000
    });
    Ok(FeatureConfig {
        sample_rate,
        fps: 20.0,
        blocks,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_is_valid_and_has_the_papers_dimensions() {
        let dims: Vec<(&str, usize)> = vec![
            ("mfcc", 26),
            ("spectrogram", 64),
            ("prosody", 4),
            ("mfcc+prosody", 30),
            ("spectrogram+prosody", 68),
            ("mfcc+spectrogram", 90),
            ("all", 94),
            ("trinity-demo", 30),
        ];
        assert_eq!(dims.len(), PRESETS.len());
        for (name, d) in dims {
            let cfg = preset(name).unwrap();
            cfg.validate().unwrap();
            assert_eq!(cfg.dims(), d, "{name}");
            let back = FeatureConfig::from_json(&cfg.to_json()).unwrap();
            assert_eq!(back, cfg, "{name} JSON round trip");
        }
    }

    #[test]
    fn unknown_preset_lists_the_known_ones() {
        let e = preset("mfc").unwrap_err().to_string();
        assert!(e.contains("'mfc'") && e.contains("trinity-demo"), "{e}");
    }
}
