//! Audio decoding: WAV through `hound`, everything else (and the WAV layouts hound does not
//! read, such as 64-bit float) through Symphonia. The format is detected from the content, never
//! from the file name. Channels are averaged to mono in floating point while decoding, so only
//! the mono signal is ever held in memory.
//!
//! Inside, one module per backend: `wav` reads RIFF/WAVE through hound, `symphonia` every other
//! format, `panics` turns a panic inside a decoder into an error, and `mix` averages the channels
//! to mono and hands the signal on in chunks.

mod mix;
mod panics;
mod symphonia;
mod wav;

use crate::audio::Audio;
use crate::error::{FeatureError, Result};
use crate::limits::AudioLimits;
use crate::metadata_check;
use crate::source::{Collect, Kept, SignalInfo, Sink, Source};
use std::fs::File;
use std::io::Read;
use std::path::Path;

pub use panics::{in_decoder, silence_caught_decoder_panics};

use self::symphonia::decode_guarded;
use wav::{decode_wav, wav_fmt};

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
/// [`FileSource::with_memory`] samples is kept from the first pass and replayed ([`Kept`]):
/// short files are decoded once, long ones never held whole.
pub struct FileSource {
    kept: Kept<Decoded>,
}

/// The file itself, decoded on every pass.
struct Decoded {
    path: std::path::PathBuf,
    limits: AudioLimits,
}

impl Source for Decoded {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        decode_into(&self.path, &self.limits, sink)
    }
}

impl FileSource {
    /// Samples kept for replay by default (64 MiB as f32: 6 min at 44.1 kHz).
    pub const DEFAULT_MEMORY: usize = Kept::<Decoded>::DEFAULT_MEMORY;

    /// Reads `path` within `limits`.
    pub fn new(path: impl AsRef<Path>, limits: &AudioLimits) -> Self {
        let file = Decoded {
            path: path.as_ref().to_path_buf(),
            limits: *limits,
        };
        Self {
            kept: Kept::new(file),
        }
    }

    /// Keeps a recording of at most `samples` samples in memory after the first pass (0: decode
    /// every pass).
    pub fn with_memory(self, samples: usize) -> Self {
        let Decoded { path, limits } = self.kept.into_inner();
        Self {
            kept: Kept::with_memory(Decoded { path, limits }, samples),
        }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.kept.inner().path
    }

    /// How many times the file has been decoded.
    pub fn decodes(&self) -> usize {
        self.kept.inner_passes()
    }
}

impl Source for FileSource {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        self.kept.pass(sink)
    }

    fn release(&mut self) {
        self.kept.release();
    }

    fn memory(&self) -> usize {
        self.kept.memory()
    }

    fn held(&mut self) -> Option<(SignalInfo, &mut [f32])> {
        self.kept.held()
    }
}

/// Opens `path` for a decoder, and the error a decoder gives for what it cannot read in it.
pub(super) fn open(path: &Path) -> Result<(File, impl Fn(String) -> FeatureError + '_)> {
    let file = File::open(path).map_err(|source| FeatureError::Io {
        path: path.into(),
        source,
    })?;
    let malformed = move |reason: String| FeatureError::Malformed {
        path: path.into(),
        reason,
    };
    Ok((file, malformed))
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
