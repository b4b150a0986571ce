//! WAV through hound, and the `fmt ` chunk of the WAVs hound does not read (for their messages).

use super::mix::MonoMixer;
use super::read_prefix;
use crate::error::Result;
use crate::limits::AudioLimits;
use crate::source::{SignalInfo, Sink};
use std::io::{BufReader, Read};
use std::path::Path;

/// The format tag and sample rate of a WAV file's `fmt ` chunk, if it can be found in the
/// first 4 KiB (for messages about WAVs that hound does not read).
pub(super) fn wav_fmt(path: &Path) -> Option<(u16, u32)> {
    let mut buf = [0u8; 4096];
    let n = read_prefix(path, &mut buf).ok()?;
    let buf = &buf[..n];
    let at = buf.windows(4).position(|w| w == b"fmt ")?;
    let field = buf.get(at + 8..at + 16)?;
    let mut tag = u16::from_le_bytes([field[0], field[1]]);
    let rate = u32::from_le_bytes([field[4], field[5], field[6], field[7]]);
    if tag == 0xFFFE {
        // WAVE_FORMAT_EXTENSIBLE: the real tag opens the sub-format GUID.
        let sub = buf.get(at + 32..at + 34)?;
        tag = u16::from_le_bytes([sub[0], sub[1]]);
    }
    Some((tag, rate))
}

/// Decodes a RIFF/WAVE file with hound into `sink`, giving the frame count; `Ok(None)` (before
/// anything reaches the sink) when hound does not support its layout.
pub(super) fn decode_wav(
    path: &Path,
    limits: &AudioLimits,
    sink: &mut dyn Sink,
) -> Result<Option<usize>> {
    let (file, malformed) = super::open(path)?;
    let reader = match hound::WavReader::new(BufReader::new(file)) {
        Ok(r) => r,
        // Layouts hound does not read (64-bit float, A-law, …) go to Symphonia.
        Err(hound::Error::Unsupported | hound::Error::FormatError(_)) => return Ok(None),
        // The file opened, so a read error in the header means it ends too early.
        Err(hound::Error::IoError(e)) => {
            return Err(malformed(format!("truncated WAV header ({e})")))
        }
        Err(e) => return Err(malformed(e.to_string())),
    };
    let spec = reader.spec();
    let channels = spec.channels as usize;
    if channels == 0 {
        return Err(malformed("the header declares zero channels".into()));
    }
    if spec.sample_rate == 0 {
        return Err(malformed(
            "the header declares a sample rate of 0 Hz".into(),
        ));
    }
    limits.check_layout(path, channels, spec.sample_rate)?;
    let frames = reader.duration() as usize;
    // Reserve no more than the file can hold: a header may declare gigabytes of data.
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0) as usize;
    let frame_bytes = channels * usize::from(spec.bits_per_sample).div_ceil(8).max(1);
    let holds = frames.min(file_len / frame_bytes);
    limits.check_frames(path, holds, spec.sample_rate)?;
    let supported = match spec.sample_format {
        hound::SampleFormat::Int => (1..=32).contains(&spec.bits_per_sample),
        hound::SampleFormat::Float => spec.bits_per_sample == 32,
    };
    if !supported {
        return Ok(None);
    }
    let info = SignalInfo {
        sample_rate: spec.sample_rate,
        source_rate: spec.sample_rate,
        source_channels: channels,
        frames_hint: holds,
    };
    let mut mono = MonoMixer::new(path, info, sink)?;
    let map_err = |e: hound::Error, done: usize| match e {
        hound::Error::IoError(_) => malformed(format!(
            "truncated: the data chunk declares {frames} frames, the file ends after {done}"
        )),
        e => malformed(e.to_string()),
    };
    match spec.sample_format {
        hound::SampleFormat::Int if spec.bits_per_sample == 16 => {
            // The common layout, read a block of bytes at a time: hound's reader takes each
            // sample through a generic, checked path (perf, the 62 s BEAT recording: 18 ns a
            // sample through hound, 3.5 ns this way, the same values). Decoding comes before
            // anything else can start.
            let declared = reader.len() as usize;
            let mut data = reader.into_inner();
            let mut block = vec![0u8; 1 << 16];
            let mut left = declared;
            while left > 0 {
                let want = (2 * left).min(block.len());
                let got = read_up_to(&mut data, &mut block[..want])
                    .map_err(|e| map_err(hound::Error::IoError(e), mono.frames()))?;
                mono.push_i16(&block[..got & !1])?;
                left -= got / 2;
                if got < want {
                    let done = mono.frames();
                    return Err(map_err(
                        hound::Error::IoError(std::io::ErrorKind::UnexpectedEof.into()),
                        done,
                    ));
                }
            }
        }
        hound::SampleFormat::Int => {
            let scale = 1.0 / (1u64 << (spec.bits_per_sample - 1)) as f64;
            for s in reader.into_samples::<i32>() {
                let done = mono.frames();
                mono.push(s.map_err(|e| map_err(e, done))? as f64 * scale)?;
            }
        }
        hound::SampleFormat::Float => {
            for s in reader.into_samples::<f32>() {
                let done = mono.frames();
                mono.push(s.map_err(|e| map_err(e, done))? as f64)?;
            }
        }
    }
    if !mono.is_whole_frames() {
        return Err(malformed(
            "the data chunk ends in the middle of a frame".into(),
        ));
    }
    mono.finish().map(Some)
}

/// Reads into `buf` until it is full or the input ends; the bytes read.
fn read_up_to(input: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match input.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}
