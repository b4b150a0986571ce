//! Every container and codec Symphonia knows (WAV, FLAC, MP3, Ogg Vorbis, MP4/AAC, MKV, …), and
//! the WAV layouts hound does not read.

use super::mix::MonoMixer;
use super::panics::catching_panics;
use crate::error::{FeatureError, Result};
use crate::limits::AudioLimits;
use crate::source::{SignalInfo, Sink};
use ::symphonia::core::audio::SampleBuffer;
use ::symphonia::core::codecs::{DecoderOptions, CODEC_TYPE_NULL};
use ::symphonia::core::errors::Error as SymError;
use ::symphonia::core::formats::FormatOptions;
use ::symphonia::core::io::MediaSourceStream;
use ::symphonia::core::meta::MetadataOptions;
use ::symphonia::core::probe::Hint;
use std::path::Path;

/// [`decode_symphonia`], with a panic inside Symphonia (it asserts on some damaged headers, e.g.
/// a sample rate of 0) turned into a malformed-audio error naming the file.
pub(super) fn decode_guarded(
    path: &Path,
    limits: &AudioLimits,
    sink: &mut dyn Sink,
) -> Result<usize> {
    catching_panics(path, || decode_symphonia(path, limits, sink))
}

/// Decodes any container/codec Symphonia knows (WAV, FLAC, MP3, Ogg Vorbis, MP4/AAC, MKV, …).
fn decode_symphonia(path: &Path, limits: &AudioLimits, sink: &mut dyn Sink) -> Result<usize> {
    let (file, malformed) = super::open(path)?;
    let mss = MediaSourceStream::new(Box::new(file), Default::default());
    // Gapless: trim encoder delay and padding (MP3, AAC) so sample 0 is the recording's first.
    let format_opts = FormatOptions {
        enable_gapless: true,
        ..Default::default()
    };
    let probed = symphonia::default::get_probe()
        .format(&Hint::new(), mss, &format_opts, &MetadataOptions::default())
        .map_err(|e| match e {
            SymError::Unsupported(_) => FeatureError::UnsupportedFormat {
                path: path.into(),
                reason: "no known audio format signature in the content".into(),
            },
            SymError::IoError(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                malformed("the file ends inside its header".into())
            }
            e => malformed(e.to_string()),
        })?;
    let mut format = probed.format;
    let track = format
        .tracks()
        .iter()
        .find(|t| t.codec_params.codec != CODEC_TYPE_NULL)
        .ok_or_else(|| malformed("no audio track".into()))?;
    let track_id = track.id;
    let params = track.codec_params.clone();
    let mut decoder = symphonia::default::get_codecs()
        .make(&params, &DecoderOptions::default())
        .map_err(|e| FeatureError::UnsupportedCodec {
            path: path.into(),
            codec: format!("{} ({e})", codec_name(params.codec)),
        })?;
    let mut sample_rate = params.sample_rate.unwrap_or(0);
    let mut channels = params.channels.map_or(0, |c| c.count());
    limits.check_layout(path, channels, sample_rate)?;
    // A declared length is only a hint (it may lie either way): refuse it when it is beyond
    // the limit, but reserve no more than the file's size could hold.
    let declared = params.n_frames.unwrap_or(0) as usize;
    if sample_rate > 0 {
        limits.check_frames(path, declared, sample_rate)?;
    }
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0) as usize;
    let mut max_frames = usize::MAX;
    let mut mono: Option<MonoMixer> = None;
    let mut sink = Some(sink);
    let mut buf: Option<SampleBuffer<f32>> = None;
    let (mut good, mut bad) = (0usize, 0usize);
    loop {
        let packet = match format.next_packet() {
            Ok(p) => p,
            Err(SymError::IoError(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(SymError::ResetRequired) => break,
            Err(e) => return Err(malformed(e.to_string())),
        };
        if packet.track_id() != track_id {
            continue;
        }
        let decoded = match decoder.decode(&packet) {
            Ok(d) => d,
            // A damaged packet: skip it as players do, but fail if nothing decodes at all.
            Err(SymError::DecodeError(_)) => {
                bad += 1;
                continue;
            }
            Err(SymError::IoError(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(malformed(e.to_string())),
        };
        good += 1;
        let spec = *decoded.spec();
        let ch = spec.channels.count();
        if ch == 0 {
            return Err(malformed("a packet has zero channels".into()));
        }
        if mono.is_none() {
            channels = ch;
            sample_rate = spec.rate;
            limits.check_layout(path, channels, sample_rate)?;
            max_frames = limits.max_frames(sample_rate);
            let info = SignalInfo {
                sample_rate,
                source_rate: sample_rate,
                source_channels: ch,
                frames_hint: declared.min(file_len.saturating_mul(16)).min(max_frames),
            };
            let sink = sink.take().expect("the first packet takes the sink");
            mono = Some(MonoMixer::new(path, info, sink)?);
        } else if ch != channels || spec.rate != sample_rate {
            return Err(malformed(
                "the channel layout or rate changes mid-stream".into(),
            ));
        }
        let needed = decoded.capacity();
        if buf.as_ref().is_none_or(|b| b.capacity() < needed) {
            buf = Some(SampleBuffer::new(needed as u64, spec));
        }
        let b = buf.as_mut().expect("allocated above");
        b.copy_interleaved_ref(decoded);
        let m = mono.as_mut().expect("created above");
        for &s in b.samples() {
            m.push(s as f64)?;
        }
        if m.frames() > max_frames {
            limits.check_frames(path, m.frames(), sample_rate)?;
        }
    }
    let Some(mono) = mono else {
        return Err(if bad > 0 {
            malformed(format!("none of its {bad} packets could be decoded"))
        } else {
            FeatureError::NoSamples { path: path.into() }
        });
    };
    if bad > good {
        return Err(malformed(format!(
            "{bad} of {} packets could not be decoded",
            bad + good
        )));
    }
    if sample_rate == 0 {
        return Err(malformed(
            "the stream declares a sample rate of 0 Hz".into(),
        ));
    }
    mono.finish()
}

fn codec_name(codec: ::symphonia::core::codecs::CodecType) -> String {
    ::symphonia::default::get_codecs()
        .get_codec(codec)
        .map_or_else(|| format!("codec id {codec}"), |d| d.short_name.to_string())
}
