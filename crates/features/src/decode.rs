//! Audio decoding: WAV through `hound`, everything else (and the WAV layouts hound does not
//! read, such as 64-bit float) through Symphonia. The format is detected from the content, never
//! from the file name. Channels are averaged to mono in floating point while decoding, so only
//! the mono signal is ever held in memory.

use crate::audio::Audio;
use crate::error::{FeatureError, Result};
use crate::limits::AudioLimits;
use crate::metadata_check;
use crate::source::{Collect, SignalInfo, Sink, Source, Tee, CHUNK};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;
use symphonia::core::audio::SampleBuffer;
use symphonia::core::codecs::{DecoderOptions, CODEC_TYPE_NULL};
use symphonia::core::errors::Error as SymError;
use symphonia::core::formats::FormatOptions;
use symphonia::core::io::MediaSourceStream;
use symphonia::core::meta::MetadataOptions;
use symphonia::core::probe::Hint;

/// Decodes the audio file at `path` to mono, within the default [`AudioLimits`].
pub fn decode_file(path: impl AsRef<Path>) -> Result<Audio> {
    decode_file_with(path, &AudioLimits::DEFAULT)
}

/// Decodes the audio file at `path` to mono; a file beyond `limits` is refused, checked against
/// its header before anything is allocated and against the samples as they decode.
pub fn decode_file_with(path: impl AsRef<Path>, limits: &AudioLimits) -> Result<Audio> {
    let path = path.as_ref();
    let mut all = Collect::new();
    decode_into(path, limits, &mut all)?;
    all.finish()
        .ok_or_else(|| FeatureError::NoSamples { path: path.into() })
}

/// Decodes the audio file at `path` to mono into `sink`, chunk by chunk, so that only a chunk
/// of the signal is held at a time; the checks and errors are those of [`decode_file_with`]. An
/// error can come after some chunks were handed over: the pass as a whole failed.
pub fn decode_into(
    path: impl AsRef<Path>,
    limits: &AudioLimits,
    sink: &mut dyn Sink,
) -> Result<()> {
    let path = path.as_ref();
    let io = |source| FeatureError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut head = [0u8; 12];
    let got = read_prefix(path, &mut head).map_err(io)?;
    if got == 0 {
        return Err(FeatureError::EmptyFile {
            path: path.to_path_buf(),
        });
    }
    let frames = if got == 12 && &head[0..4] == b"RIFF" && &head[8..12] == b"WAVE" {
        match decode_wav(path, limits, sink)? {
            Some(frames) => frames,
            None if wav_fmt(path).is_some_and(|(_, rate)| rate == 0) => {
                return Err(FeatureError::Malformed {
                    path: path.into(),
                    reason: "the header declares a sample rate of 0 Hz".into(),
                })
            }
            None => {
                decode_guarded(path, limits, sink).map_err(|e| match (e, wav_fmt(path)) {
                    // Neither decoder reads this WAV: name its codec rather than the container.
                    (FeatureError::UnsupportedFormat { .. }, Some((tag, _))) => {
                        FeatureError::UnsupportedCodec {
                            path: path.into(),
                            codec: format!("WAV format tag 0x{tag:04x}"),
                        }
                    }
                    (e, _) => e,
                })?
            }
        }
    } else {
        metadata_check::check(path)?;
        decode_guarded(path, limits, sink)?
    };
    if frames == 0 {
        return Err(FeatureError::NoSamples {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// A file decoded afresh for every pass, except that a recording of at most
/// [`FileSource::with_memory`] samples is kept from the first pass and replayed: short files are
/// decoded once, long ones never held whole.
pub struct FileSource {
    path: std::path::PathBuf,
    limits: AudioLimits,
    keep: usize,
    kept: Option<Audio>,
    passes: usize,
}

impl FileSource {
    /// Samples kept for replay by default (64 MiB as f32: 6 min at 44.1 kHz).
    pub const DEFAULT_MEMORY: usize = 16 << 20;

    /// Reads `path` within `limits`.
    pub fn new(path: impl AsRef<Path>, limits: &AudioLimits) -> Self {
        Self {
            path: path.as_ref().to_path_buf(),
            limits: *limits,
            keep: Self::DEFAULT_MEMORY,
            kept: None,
            passes: 0,
        }
    }

    /// Keeps a recording of at most `samples` samples in memory after the first pass (0: decode
    /// every pass).
    pub fn with_memory(mut self, samples: usize) -> Self {
        self.keep = samples;
        self
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How many times the file has been decoded.
    pub fn decodes(&self) -> usize {
        self.passes
    }
}

impl Source for FileSource {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        if let Some(audio) = &self.kept {
            return crate::source::replay(audio, CHUNK, sink);
        }
        self.passes += 1;
        if self.passes > 1 || self.keep == 0 {
            return decode_into(&self.path, &self.limits, sink);
        }
        let mut keep = Collect::at_most(self.keep);
        decode_into(
            &self.path,
            &self.limits,
            &mut Tee {
                first: sink,
                second: &mut keep,
            },
        )?;
        self.kept = keep.finish();
        Ok(())
    }
}

/// The format tag and sample rate of a WAV file's `fmt ` chunk, if it can be found in the
/// first 4 KiB (for messages about WAVs that hound does not read).
fn wav_fmt(path: &Path) -> Option<(u16, u32)> {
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

fn read_prefix(path: &Path, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut f = File::open(path)?;
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Refuses a stream whose channel count or rate is beyond `limits`.
fn check_layout(path: &Path, channels: usize, rate: u32, limits: &AudioLimits) -> Result<()> {
    if channels > limits.max_channels {
        return Err(FeatureError::Limit {
            path: path.into(),
            what: format!("{channels} channels"),
            setting: "max-channels",
            limit: limits.max_channels.to_string(),
        });
    }
    if rate > limits.max_sample_rate {
        return Err(FeatureError::Limit {
            path: path.into(),
            what: format!("a sample rate of {rate} Hz"),
            setting: "max-sample-rate",
            limit: format!("{} Hz", limits.max_sample_rate),
        });
    }
    Ok(())
}

/// Refuses `frames` mono frames at `rate` when they last longer than `limits` allow.
fn check_frames(path: &Path, frames: usize, rate: u32, limits: &AudioLimits) -> Result<()> {
    if frames > limits.max_frames(rate) {
        return Err(FeatureError::Limit {
            path: path.into(),
            what: format!("{:.1} s of audio", frames as f64 / f64::from(rate.max(1))),
            setting: "max-audio-seconds",
            limit: format!("{} s", limits.max_seconds),
        });
    }
    Ok(())
}

/// Decodes a RIFF/WAVE file with hound into `sink`, giving the frame count; `Ok(None)` (before
/// anything reaches the sink) when hound does not support its layout.
fn decode_wav(path: &Path, limits: &AudioLimits, sink: &mut dyn Sink) -> Result<Option<usize>> {
    let file = File::open(path).map_err(|source| FeatureError::Io {
        path: path.into(),
        source,
    })?;
    let malformed = |reason: String| FeatureError::Malformed {
        path: path.into(),
        reason,
    };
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
    check_layout(path, channels, spec.sample_rate, limits)?;
    let frames = reader.duration() as usize;
    // Reserve no more than the file can hold: a header may declare gigabytes of data.
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0) as usize;
    let frame_bytes = channels * usize::from(spec.bits_per_sample).div_ceil(8).max(1);
    let holds = frames.min(file_len / frame_bytes);
    check_frames(path, holds, spec.sample_rate, limits)?;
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

/// [`decode_symphonia`], with a panic inside Symphonia (it asserts on some damaged headers, e.g.
/// a sample rate of 0) turned into a malformed-audio error naming the file.
fn decode_guarded(path: &Path, limits: &AudioLimits, sink: &mut dyn Sink) -> Result<usize> {
    catching_panics(path, || decode_symphonia(path, limits, sink))
}

thread_local! {
    /// Whether this thread is inside [`catching_panics`] (its panics are caught and reported).
    static DECODING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `decode`, turning a panic into [`FeatureError::Malformed`] for `path`. A panic in the
/// sink it feeds ([`outside_decoder`]) is not the decoder's and goes on unwinding.
fn catching_panics<T>(path: &Path, decode: impl FnOnce() -> Result<T>) -> Result<T> {
    let was = DECODING.replace(true);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode));
    let in_decoder = DECODING.replace(was);
    r.unwrap_or_else(|payload| {
        if !in_decoder {
            std::panic::resume_unwind(payload);
        }
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "an internal error".into());
        Err(FeatureError::Malformed {
            path: path.into(),
            reason: format!("the decoder cannot read it ({what})"),
        })
    })
}

/// Runs `f` (the sink's code) with the decoding mark off, so that its panics are its own.
fn outside_decoder<T>(f: impl FnOnce() -> T) -> T {
    let was = DECODING.replace(false);
    let r = f();
    DECODING.set(was);
    r
}

/// Whether the current thread is decoding, so that a panic now is one [`decode_file`] catches
/// and reports as an error (Symphonia asserts on some damaged headers).
pub fn in_decoder() -> bool {
    DECODING.get()
}

/// Keeps the panics [`decode_file`] catches out of standard error: wraps the process's panic hook
/// so that it stays silent for panics while decoding and runs as before for every other. Call
/// once at start-up (the CLI does).
pub fn silence_caught_decoder_panics() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !in_decoder() {
            previous(info);
        }
    }));
}

/// Decodes any container/codec Symphonia knows (WAV, FLAC, MP3, Ogg Vorbis, MP4/AAC, MKV, …).
fn decode_symphonia(path: &Path, limits: &AudioLimits, sink: &mut dyn Sink) -> Result<usize> {
    let file = File::open(path).map_err(|source| FeatureError::Io {
        path: path.into(),
        source,
    })?;
    let malformed = |reason: String| FeatureError::Malformed {
        path: path.into(),
        reason,
    };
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
    check_layout(path, channels, sample_rate, limits)?;
    // A declared length is only a hint (it may lie either way): refuse it when it is beyond
    // the limit, but reserve no more than the file's size could hold.
    let declared = params.n_frames.unwrap_or(0) as usize;
    if sample_rate > 0 {
        check_frames(path, declared, sample_rate, limits)?;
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
            check_layout(path, channels, sample_rate, limits)?;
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
            check_frames(path, m.frames(), sample_rate, limits)?;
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

fn codec_name(codec: symphonia::core::codecs::CodecType) -> String {
    symphonia::default::get_codecs()
        .get_codec(codec)
        .map_or_else(|| format!("codec id {codec}"), |d| d.short_name.to_string())
}

/// Averages interleaved channels to mono in f64 as samples arrive, and hands the mono signal
/// to a sink a chunk at a time, refusing NaN and infinite samples.
struct MonoMixer<'a> {
    path: &'a Path,
    channels: usize,
    acc: f64,
    k: usize,
    chunk: Vec<f32>,
    done: usize,
    sink: &'a mut dyn Sink,
}

impl<'a> MonoMixer<'a> {
    fn new(path: &'a Path, info: SignalInfo, sink: &'a mut dyn Sink) -> Result<Self> {
        outside_decoder(|| sink.begin(info))?;
        Ok(Self {
            path,
            channels: info.source_channels,
            acc: 0.0,
            k: 0,
            chunk: Vec::with_capacity(CHUNK),
            done: 0,
            sink,
        })
    }

    #[inline]
    fn push(&mut self, s: f64) -> Result<()> {
        self.acc += s;
        self.k += 1;
        if self.k == self.channels {
            self.chunk.push((self.acc / self.channels as f64) as f32);
            self.acc = 0.0;
            self.k = 0;
            if self.chunk.len() == CHUNK {
                self.flush()?;
            }
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        if let Some(at) = self.chunk.iter().position(|s| !s.is_finite()) {
            return Err(FeatureError::NonFinite {
                path: self.path.to_path_buf(),
                index: self.done + at,
            });
        }
        let (sink, chunk) = (&mut self.sink, &self.chunk);
        outside_decoder(|| sink.push(chunk))?;
        self.done += self.chunk.len();
        self.chunk.clear();
        Ok(())
    }

    fn frames(&self) -> usize {
        self.done + self.chunk.len()
    }

    fn is_whole_frames(&self) -> bool {
        self.k == 0
    }

    /// Hands over what is left; the number of frames in all.
    fn finish(mut self) -> Result<usize> {
        if !self.chunk.is_empty() {
            self.flush()?;
        }
        Ok(self.done)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_decoder_panic_becomes_a_malformed_audio_error() {
        let path = Path::new("x.mkv");
        let r: Result<()> = catching_panics(path, || panic!("TimeBase cannot have 0 denominator"));
        let msg = r.unwrap_err().to_string();
        assert_eq!(
            msg,
            "x.mkv: malformed audio: the decoder cannot read it (TimeBase cannot have 0 denominator)"
        );
        let r: Result<u8> = catching_panics(path, || panic!("{} channels", 3));
        assert!(r.unwrap_err().to_string().contains("(3 channels)"));
        assert_eq!(catching_panics(path, || Ok(5)).unwrap(), 5);
    }

    #[test]
    fn a_panic_in_the_sink_is_not_taken_for_the_decoders() {
        let outer = std::panic::catch_unwind(|| {
            let _: Result<()> = catching_panics(Path::new("x.mp3"), || {
                outside_decoder(|| panic!("a bug in the analysis"))
            });
        });
        let payload = outer.expect_err("the sink's panic goes on unwinding");
        assert_eq!(
            payload.downcast_ref::<&str>(),
            Some(&"a bug in the analysis")
        );
        assert!(!in_decoder());
    }

    #[test]
    fn the_decoding_flag_is_set_only_inside_and_cleared_after_a_panic() {
        assert!(!in_decoder());
        let inside = catching_panics(Path::new("x"), || Ok(in_decoder())).unwrap();
        assert!(inside);
        let _ = catching_panics(Path::new("x"), || -> Result<()> { panic!("boom") });
        assert!(!in_decoder());
    }
}
