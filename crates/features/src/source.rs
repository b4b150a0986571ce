//! Signals read chunk by chunk, from the start, as many times as an analysis needs: a long
//! recording is analysed in passes (its length and peak first, then its frames) without ever
//! being held whole. Decoding ([`crate::decode::FileSource`]), resampling
//! ([`crate::resample::Resampled`]) and the band floor ([`crate::bandfill::BandFilled`]) are
//! sources; [`crate::passes::extract_from`] reads one.

use crate::audio::Audio;
use crate::error::Result;

/// Samples a pass hands over at a time when it chooses the size.
pub const CHUNK: usize = 1 << 16;

/// Samples a [`Kept`] stage holds at most unless its source says otherwise (64 MiB as f32:
/// 6 min at 44.1 kHz).
pub const KEPT_SAMPLES: usize = 16 << 20;

/// What a sink learns before the first chunk of a pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignalInfo {
    /// Rate of the samples that follow.
    pub sample_rate: u32,
    /// Rate of the recording before any resampling.
    pub source_rate: u32,
    /// Channels of the recording before mixing to mono.
    pub source_channels: usize,
    /// How many samples are likely to follow (a hint for reserving, never trusted as a length).
    pub frames_hint: usize,
}

/// What a pass that read a whole signal counted: a later reader need not count it again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Surveyed {
    /// What the pass began with (every pass begins so).
    pub info: SignalInfo,
    /// Samples in the signal.
    pub n: usize,
    /// Index of the first NaN or infinite sample, if any.
    pub non_finite: Option<usize>,
}

/// Index of the first NaN or infinite value of `x`. A scan without an early exit per value (it
/// vectorises) finds whether a piece has one; only then is that piece searched.
pub(crate) fn first_non_finite(x: &[f32]) -> Option<usize> {
    const PIECE: usize = 256;
    let bad = |piece: &[f32]| piece.iter().fold(false, |bad, s| bad | !s.is_finite());
    let (k, piece) = x.chunks(PIECE).enumerate().find(|(_, p)| bad(p))?;
    piece
        .iter()
        .position(|s| !s.is_finite())
        .map(|i| k * PIECE + i)
}

/// Receives a mono signal chunk by chunk.
pub trait Sink {
    /// Called once, before the first chunk.
    fn begin(&mut self, info: SignalInfo) -> Result<()>;
    /// The next samples, in order.
    fn push(&mut self, samples: &[f32]) -> Result<()>;
}

/// A mono signal that can be read from its start as often as needed.
pub trait Source {
    /// Reads the whole signal into `sink`: [`Sink::begin`] once, then every sample in order
    /// through [`Sink::push`]. Every pass gives the same samples.
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()>;

    /// Says that the signal will not be read again through this source: a stage that kept
    /// samples for replay ([`Kept`]) lets go of them, and passes the word on to what it reads.
    fn release(&mut self) {}

    /// Samples a stage reading this source may keep for replay ([`Kept::new`]): a budget set
    /// where the signal comes from ([`crate::FileSource::with_memory`]) and passed on by the
    /// stages after it, so that a recording too long to keep is streamed by every stage.
    fn memory(&self) -> usize {
        KEPT_SAMPLES
    }

    /// The whole signal and what its passes begin with, when this source holds it in memory
    /// and replays it (a [`Kept`] after its first pass): a stage reading it need not keep a
    /// copy of its own, and the stage that owns it may change the samples in place, once, for
    /// every later pass (the band floor is added so). `None` for a source that computes or
    /// decodes its passes.
    fn held(&mut self) -> Option<(SignalInfo, &mut [f32])> {
        None
    }

    /// The count a pass of this source's own has already made of the signal its passes give
    /// (the band floor's planning pass reads it whole), so that a reader can skip a pass that
    /// would only count it. `None` for a source that has not read its signal through.
    fn surveyed(&self) -> Option<Surveyed> {
        None
    }
}

/// A source whose first pass, when it gives at most [`Kept::with_memory`] samples, is kept and
/// replayed for every later pass: the stages before it (decoding, resampling, the band floor)
/// run once for a short recording, and afresh every pass for a long one, which is never held
/// whole. Once it has a copy it [releases](Source::release) the source it reads.
pub struct Kept<S> {
    inner: S,
    budget: usize,
    kept: Option<(SignalInfo, Vec<f32>)>,
    passes: usize,
}

impl<S: Source> Kept<S> {
    /// Samples kept by default ([`KEPT_SAMPLES`]).
    pub const DEFAULT_MEMORY: usize = KEPT_SAMPLES;

    /// Keeps a first pass of `inner` of at most [`inner.memory()`](Source::memory) samples
    /// ([`DEFAULT_MEMORY`](Self::DEFAULT_MEMORY) unless its source says otherwise).
    pub fn new(inner: S) -> Self {
        let budget = inner.memory();
        Self::with_memory(inner, budget)
    }

    /// Keeps a first pass of `inner` of at most `samples` samples (0: keep nothing).
    pub fn with_memory(inner: S, samples: usize) -> Self {
        Self {
            inner,
            budget: samples,
            kept: None,
            passes: 0,
        }
    }

    /// The source read.
    pub fn inner(&self) -> &S {
        &self.inner
    }

    /// The source read, given back (with nothing kept).
    pub fn into_inner(self) -> S {
        self.inner
    }

    /// How many passes have been read from the inner source.
    pub fn inner_passes(&self) -> usize {
        self.passes
    }
}

impl<S: Source> Source for Kept<S> {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        if let Some((info, samples)) = &self.kept {
            return hand_over(*info, samples, CHUNK, sink);
        }
        self.passes += 1;
        // A source that already holds its signal replays it: a copy here would only copy it.
        if self.inner.held().is_some() {
            return self.inner.pass(sink);
        }
        if self.passes > 1 || self.budget == 0 {
            return self.inner.pass(sink);
        }
        let mut keep = Collect::at_most(self.budget);
        let mut info = None;
        self.inner.pass(&mut Tee {
            first: sink,
            second: &mut Noted {
                info: &mut info,
                inner: &mut keep,
            },
        })?;
        if let (Some(info), Some(audio)) = (info, keep.finish()) {
            self.kept = Some((info, audio.samples));
            self.inner.release();
        }
        Ok(())
    }

    fn release(&mut self) {
        self.kept = None;
        self.inner.release();
    }

    fn memory(&self) -> usize {
        self.budget
    }

    fn held(&mut self) -> Option<(SignalInfo, &mut [f32])> {
        match &mut self.kept {
            Some((info, samples)) => Some((*info, samples)),
            None => self.inner.held(),
        }
    }

    fn surveyed(&self) -> Option<Surveyed> {
        self.inner.surveyed()
    }
}

/// Passes every call on, noting what [`Sink::begin`] said.
struct Noted<'a> {
    info: &'a mut Option<SignalInfo>,
    inner: &'a mut dyn Sink,
}

impl Sink for Noted<'_> {
    fn begin(&mut self, info: SignalInfo) -> Result<()> {
        *self.info = Some(info);
        self.inner.begin(info)
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        self.inner.push(samples)
    }
}

/// Decoded audio in memory as a source, handed over in chunks of `chunk` samples.
pub struct AudioSource<'a> {
    audio: &'a Audio,
    chunk: usize,
}

impl<'a> AudioSource<'a> {
    /// Reads `audio` in chunks of [`CHUNK`] samples.
    pub fn new(audio: &'a Audio) -> Self {
        Self::with_chunk(audio, CHUNK)
    }

    /// Reads `audio` in chunks of `chunk` samples (at least 1): small chunks test the passes.
    pub fn with_chunk(audio: &'a Audio, chunk: usize) -> Self {
        Self {
            audio,
            chunk: chunk.max(1),
        }
    }
}

impl Source for AudioSource<'_> {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        let info = SignalInfo {
            sample_rate: self.audio.sample_rate,
            source_rate: self.audio.sample_rate,
            source_channels: self.audio.source_channels,
            frames_hint: self.audio.samples.len(),
        };
        hand_over(info, &self.audio.samples, self.chunk, sink)
    }
}

/// Hands `samples` to `sink` as one pass: `info`, then chunks of `chunk` samples.
fn hand_over(info: SignalInfo, samples: &[f32], chunk: usize, sink: &mut dyn Sink) -> Result<()> {
    sink.begin(info)?;
    for piece in samples.chunks(chunk) {
        sink.push(piece)?;
    }
    Ok(())
}

/// A sink that keeps everything: the whole signal as [`Audio`].
#[derive(Debug, Default)]
pub struct Collect {
    audio: Option<Audio>,
    /// Stop keeping samples beyond this many (`None`: keep all).
    budget: Option<usize>,
    over: bool,
}

impl Collect {
    /// Keeps every sample.
    pub fn new() -> Self {
        Self::default()
    }

    /// Keeps at most `samples` samples: beyond that it lets go of what it holds and
    /// [`Collect::finish`] gives `None`.
    pub fn at_most(samples: usize) -> Self {
        Self {
            budget: Some(samples),
            ..Self::default()
        }
    }

    /// The signal received, unless nothing began or the budget was exceeded.
    pub fn finish(self) -> Option<Audio> {
        self.audio.filter(|_| !self.over)
    }
}

impl Sink for Collect {
    fn begin(&mut self, info: SignalInfo) -> Result<()> {
        let reserve = self
            .budget
            .map_or(info.frames_hint, |b| info.frames_hint.min(b));
        self.audio = Some(Audio {
            samples: Vec::with_capacity(reserve),
            sample_rate: info.sample_rate,
            source_channels: info.source_channels,
        });
        self.over = false;
        Ok(())
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        if self.over {
            return Ok(());
        }
        let Some(audio) = self.audio.as_mut() else {
            return Ok(());
        };
        if self
            .budget
            .is_some_and(|b| audio.samples.len() + samples.len() > b)
        {
            self.over = true;
            audio.samples = Vec::new();
            return Ok(());
        }
        audio.samples.extend_from_slice(samples);
        Ok(())
    }
}

/// Passes every call on to two sinks.
pub(crate) struct Tee<'a, 'b> {
    pub first: &'a mut dyn Sink,
    pub second: &'b mut dyn Sink,
}

impl Sink for Tee<'_, '_> {
    fn begin(&mut self, info: SignalInfo) -> Result<()> {
        self.first.begin(info)?;
        self.second.begin(info)
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        self.first.push(samples)?;
        self.second.push(samples)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_source_replays_in_chunks_and_collects_back() {
        let audio = Audio::new((0..10).map(|i| i as f32).collect(), 8000);
        let mut src = AudioSource::with_chunk(&audio, 3);
        let mut all = Collect::new();
        src.pass(&mut all).unwrap();
        assert_eq!(all.finish().unwrap(), audio);
        let mut small = Collect::at_most(9);
        src.pass(&mut small).unwrap();
        assert!(small.finish().is_none());
        let mut enough = Collect::at_most(10);
        src.pass(&mut enough).unwrap();
        assert_eq!(enough.finish().unwrap(), audio);
    }
}
