//! Sample-rate conversion with rubato's FFT resampler, delay-compensated so that sample 0 stays
//! at time 0 and the output has `round(n · to / from)` samples.

use crate::audio::Audio;
use crate::error::{FeatureError, Result};
use rubato::{FftFixedInOut, Resampler};

/// Input chunk size asked of the resampler (it rounds to a multiple of the rates' ratio).
const CHUNK: usize = 4096;

/// Returns `audio` at `to` Hz (a clone when the rate already matches).
pub fn resample(audio: &Audio, to: u32) -> Result<Audio> {
    let from = audio.sample_rate;
    if from == to {
        return Ok(audio.clone());
    }
    let err = |reason: String| FeatureError::Resample { from, to, reason };
    let mut r = FftFixedInOut::<f64>::new(from as usize, to as usize, CHUNK, 1)
        .map_err(|e| err(e.to_string()))?;
    let n = audio.samples.len();
    let expected = ((n as f64) * to as f64 / from as f64).round() as usize;
    let delay = r.output_delay();
    let mut out: Vec<f32> = Vec::with_capacity(expected + delay + r.output_frames_max());
    let mut inbuf = [vec![0f64; r.input_frames_max()]];
    let mut outbuf = r.output_buffer_allocate(true);
    let mut pos = 0;
    while out.len() < expected + delay {
        let need = r.input_frames_next();
        let take = need.min(n.saturating_sub(pos));
        for (dst, src) in inbuf[0][..need].iter_mut().zip(
            audio.samples[pos..pos + take]
                .iter()
                .map(|&s| s as f64)
                .chain(std::iter::repeat(0.0)),
        ) {
            *dst = src;
        }
        pos += take;
        let (_, written) = r
            .process_into_buffer(&[&inbuf[0][..need]], &mut outbuf, None)
            .map_err(|e| err(e.to_string()))?;
        out.extend(outbuf[0][..written].iter().map(|&v| v as f32));
    }
    out.drain(..delay);
    out.truncate(expected);
    Ok(Audio {
        samples: out,
        sample_rate: to,
        source_channels: audio.source_channels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(freq: f64, rate: u32, secs: f64) -> Vec<f32> {
        let n = (secs * rate as f64) as usize;
        (0..n)
            .map(|i| {
                (2.0 * std::f64::consts::PI * freq * i as f64 / rate as f64).sin() as f32 * 0.5
            })
            .collect()
    }

    #[test]
    fn resampling_keeps_duration_and_phase() {
        for (from, to) in [
            (16000, 44100),
            (44100, 16000),
            (48000, 44100),
            (22050, 16000),
        ] {
            let a = Audio::new(sine(440.0, from, 1.3), from);
            let b = resample(&a, to).unwrap();
            let expect = (a.samples.len() as f64 * to as f64 / from as f64).round() as usize;
            assert_eq!(b.samples.len(), expect, "{from}->{to}");
            // Away from the edges the output is the same sine sampled at the new rate.
            let reference = sine(440.0, to, 1.3);
            let lo = to as usize / 10;
            let hi = b.samples.len() - to as usize / 10;
            let err = (lo..hi)
                .map(|i| (b.samples[i] - reference[i]).abs())
                .fold(0.0f32, f32::max);
            assert!(err < 2e-3, "{from}->{to}: max error {err}");
        }
    }
}
