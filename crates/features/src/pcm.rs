//! Raw PCM (what a live source or a WebSocket sends): interleaved little-endian samples turned
//! into mono `f32` exactly as a decoded file's samples are (scaled to [-1, 1) in `f64`, channels
//! averaged in `f64`, then rounded to `f32`).

use crate::error::{FeatureError, Result};

/// How samples are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PcmEncoding {
    /// Signed 16-bit integers, little-endian.
    S16le,
    /// 32-bit floats, little-endian.
    F32le,
}

impl PcmEncoding {
    /// Bytes of one sample.
    pub fn sample_bytes(self) -> usize {
        match self {
            PcmEncoding::S16le => 2,
            PcmEncoding::F32le => 4,
        }
    }
}

impl std::str::FromStr for PcmEncoding {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "s16le" => Ok(PcmEncoding::S16le),
            "f32le" => Ok(PcmEncoding::F32le),
            other => Err(format!("unknown PCM encoding '{other}' (s16le or f32le)")),
        }
    }
}

/// The mono samples of `bytes`: whole frames of `channels` interleaved samples in `encoding`.
/// Refuses a byte count that is not a whole number of frames and, for floats, NaN or infinity.
pub fn mono(bytes: &[u8], encoding: PcmEncoding, channels: usize) -> Result<Vec<f32>> {
    let frame = encoding.sample_bytes() * channels;
    if channels == 0 || !bytes.len().is_multiple_of(frame) {
        return Err(FeatureError::Config(format!(
            "{} bytes are not whole frames of {channels} channel(s) of {} bytes",
            bytes.len(),
            encoding.sample_bytes()
        )));
    }
    let sample = |b: &[u8]| -> f64 {
        match encoding {
            PcmEncoding::S16le => f64::from(i16::from_le_bytes([b[0], b[1]])) / 32768.0,
            PcmEncoding::F32le => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        }
    };
    let mut out = Vec::with_capacity(bytes.len() / frame);
    for (i, f) in bytes.chunks_exact(frame).enumerate() {
        let sum: f64 = f
            .chunks_exact(encoding.sample_bytes())
            .fold(0.0, |acc, b| acc + sample(b));
        let v = (sum / channels as f64) as f32;
        if !v.is_finite() {
            return Err(FeatureError::NonFiniteSamples { index: i });
        }
        out.push(v);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_averaged_and_checked() {
        let s16: Vec<u8> = [16384i16, -16384, 32767, 1]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert_eq!(
            mono(&s16, PcmEncoding::S16le, 2).expect("2 frames"),
            [0.0, 32768.0 / 65536.0]
        );
        assert_eq!(mono(&s16, PcmEncoding::S16le, 1).expect("4 frames")[0], 0.5);
        assert!(
            mono(&s16[..3], PcmEncoding::S16le, 1).is_err(),
            "half a sample"
        );
        assert!(mono(&s16, PcmEncoding::S16le, 0).is_err(), "no channels");
        let nan: Vec<u8> = [0.25f32, f32::NAN]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert!(matches!(
            mono(&nan, PcmEncoding::F32le, 1),
            Err(FeatureError::NonFiniteSamples { index: 1 })
        ));
        assert_eq!("f32le".parse(), Ok(PcmEncoding::F32le));
        assert!("u8".parse::<PcmEncoding>().is_err());
    }
}
