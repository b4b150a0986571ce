//! Channels averaged to mono as samples decode, handed on a chunk at a time.

use super::panics::outside_decoder;
use crate::error::{FeatureError, Result};
use crate::source::{SignalInfo, Sink, CHUNK};
use std::path::Path;

/// Averages interleaved channels to mono in f64 as samples arrive, and hands the mono signal
/// to a sink a chunk at a time, refusing NaN and infinite samples.
pub(super) struct MonoMixer<'a> {
    path: &'a Path,
    channels: usize,
    acc: f64,
    k: usize,
    chunk: Vec<f32>,
    done: usize,
    sink: &'a mut dyn Sink,
}

impl<'a> MonoMixer<'a> {
    pub(super) fn new(path: &'a Path, info: SignalInfo, sink: &'a mut dyn Sink) -> Result<Self> {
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
    pub(super) fn push(&mut self, s: f64) -> Result<()> {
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

    pub(super) fn frames(&self) -> usize {
        self.done + self.chunk.len()
    }

    pub(super) fn is_whole_frames(&self) -> bool {
        self.k == 0
    }

    /// Hands over what is left; the number of frames in all.
    pub(super) fn finish(mut self) -> Result<usize> {
        if !self.chunk.is_empty() {
            self.flush()?;
        }
        Ok(self.done)
    }
}
