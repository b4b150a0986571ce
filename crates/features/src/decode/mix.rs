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

    /// Pushes little-endian 16-bit PCM samples (`bytes` holds whole samples), as
    /// [`push`](Self::push) of each one's value over 32 768 would, whole frames a block at a
    /// time: the values are multiples of 2⁻¹⁵ of magnitude at most 1, so a frame's sum is exact in
    /// any order and only its division by the channel count and the conversion to f32 round,
    /// as they do sample by sample.
    pub(super) fn push_i16(&mut self, bytes: &[u8]) -> Result<()> {
        debug_assert!(bytes.len().is_multiple_of(2), "whole samples");
        let value = |pair: &[u8]| f64::from(i16::from_le_bytes([pair[0], pair[1]])) / 32_768.0;
        // A frame a block boundary cut in two is finished sample by sample.
        let mut at = 0;
        while self.k != 0 && at < bytes.len() {
            self.push(value(&bytes[at..at + 2]))?;
            at += 2;
        }
        let channels = self.channels;
        let frame_bytes = 2 * channels;
        let left = &bytes[at..];
        let (frames, tail) = left.split_at(left.len() / frame_bytes * frame_bytes);
        let mut rest = frames;
        while !rest.is_empty() {
            let room = CHUNK - self.chunk.len();
            let (now, later) = rest.split_at((frame_bytes * room).min(rest.len()));
            self.chunk
                .extend(now.chunks_exact(frame_bytes).map(|frame| {
                    let sum = frame.chunks_exact(2).map(value).fold(0.0, |acc, v| acc + v);
                    (sum / channels as f64) as f32
                }));
            rest = later;
            if self.chunk.len() == CHUNK {
                self.flush()?;
            }
        }
        for pair in tail.chunks_exact(2) {
            self.push(value(pair))?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::Collect;

    /// The signal a mixer hands on for 16-bit `bytes` of `channels` channels, pushed through
    /// `push_i16` in blocks of `block` bytes, or sample by sample through `push` (`None`).
    fn mixed(bytes: &[u8], channels: usize, block: Option<usize>) -> Vec<f32> {
        let info = SignalInfo {
            sample_rate: 16_000,
            source_rate: 16_000,
            source_channels: channels,
            frames_hint: 0,
        };
        let mut out = Collect::new();
        let path = Path::new("test.wav");
        let mut mono = MonoMixer::new(path, info, &mut out).unwrap();
        match block {
            Some(block) => {
                for piece in bytes.chunks(block) {
                    mono.push_i16(piece).unwrap();
                }
            }
            None => {
                for pair in bytes.chunks_exact(2) {
                    let v = i16::from_le_bytes([pair[0], pair[1]]);
                    mono.push(f64::from(v) / 32_768.0).unwrap();
                }
            }
        }
        mono.finish().unwrap();
        out.finish().unwrap().samples
    }

    #[test]
    fn blocks_of_16_bit_samples_mix_as_samples_pushed_one_by_one() {
        // Every 16-bit value, the extremes and zero among them, then a pseudo-random tail: more
        // than two chunks, in blocks that end off a chunk's boundary.
        let mut values: Vec<i16> = (i16::MIN..=i16::MAX).collect();
        let mut state = 12_345u32;
        values.extend((0..3 * CHUNK).map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 16) as i16
        }));
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        for channels in [1, 2, 3] {
            let one_by_one = mixed(&bytes, channels, None);
            assert_eq!(one_by_one.len(), values.len() / channels);
            for block in [2, 1000, 1 << 16, 3 * CHUNK + 6] {
                let blocks = mixed(&bytes, channels, Some(block));
                let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&blocks), bits(&one_by_one), "{channels} ch, {block} B");
            }
        }
    }
}
