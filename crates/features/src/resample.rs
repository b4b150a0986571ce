//! Sample-rate conversion with rubato's FFT resampler, delay-compensated so that sample 0 stays
//! at time 0 and the output has `round(n · to / from)` samples.

use crate::audio::Audio;
use crate::error::{FeatureError, Result};
use crate::parallel;
use crate::source::{first_non_finite, SignalInfo, Sink, Source, Surveyed};
use rubato::{FftFixedInOut, Resampler};

/// Input chunk size asked of the resampler (it rounds to a multiple of the rates' ratio).
const CHUNK: usize = 4096;

/// Returns `audio` at `to` Hz (a clone when the rate already matches); refuses NaN and infinite
/// samples with [`FeatureError::NonFiniteSamples`].
pub fn resample(audio: &Audio, to: u32) -> Result<Audio> {
    // The FFT resampler cannot take NaN or infinities (they would fail deep inside it).
    crate::pitch::check_finite(&audio.samples)?;
    let from = audio.sample_rate;
    if from == to {
        return Ok(audio.clone());
    }
    let samples = StreamResampler::new(from, to)?
        .batched()
        .whole(&audio.samples)?;
    Ok(Audio {
        samples,
        sample_rate: to,
        source_channels: audio.source_channels,
    })
}

/// Output length for `n` input samples: `round(n · to / from)`.
fn output_len(n: usize, from: u32, to: u32) -> usize {
    ((n as f64) * to as f64 / from as f64).round() as usize
}

/// [`resample`] of a signal that arrives in pieces: the samples it hands on, all pieces taken
/// together, are exactly those of resampling the whole at once.
pub(crate) struct StreamResampler {
    from: u32,
    to: u32,
    r: FftFixedInOut<f64>,
    /// Chunks staged before they are resampled: 1 hands output on as soon as a chunk is in,
    /// more resample that many together, in pieces on the pool's threads ([`Self::batched`]).
    batch: usize,
    /// Resamplers of the pieces after the first, made when first needed.
    helpers: Vec<FftFixedInOut<f64>>,
    staged: Vec<f64>,
    /// The output of the staged chunks, in order.
    raw: Vec<f64>,
    out: Vec<f32>,
    /// Output samples still to drop for the filter's delay.
    delay_left: usize,
    taken: usize,
    /// Output samples handed on (after the delay).
    given: usize,
}

impl StreamResampler {
    /// Converts from `from` Hz to `to` Hz.
    pub fn new(from: u32, to: u32) -> Result<Self> {
        Self::with_chunk(from, to, CHUNK)
    }

    /// Converts from `from` Hz to `to` Hz in chunks of about `chunk` input samples (rounded up
    /// to a multiple of the rates' ratio): output comes once a chunk has arrived. The output
    /// equals [`new`](Self::new)'s to rounding, not bit for bit.
    pub fn with_chunk(from: u32, to: u32, chunk: usize) -> Result<Self> {
        let r = new_fft(from, to, chunk)?;
        let delay = r.output_delay();
        Ok(Self {
            from,
            to,
            batch: 1,
            helpers: Vec::new(),
            staged: Vec::with_capacity(r.input_frames_max()),
            raw: Vec::with_capacity(r.output_frames_max()),
            out: Vec::with_capacity(r.output_frames_max()),
            delay_left: delay,
            taken: 0,
            given: 0,
            r,
        })
    }

    /// Resamples about [`BATCH_SAMPLES`] input samples at a time (a whole number of chunks, one
    /// at least), cut into pieces that the threads of the pool in scope resample side by side:
    /// for a whole recording, whose output is not awaited chunk by chunk (a live stream keeps
    /// one chunk at a time). The output is the same, bit for bit.
    ///
    /// Each chunk's output is its own transform plus the tail of the previous chunk's, and
    /// nothing older (rubato's `FftFixedInOut` keeps only that tail between chunks), so a piece
    /// resampled by a fresh resampler that first takes the chunk before it, output unused,
    /// gives what one resampler going through every chunk gives there.
    pub fn batched(mut self) -> Self {
        self.batch = (BATCH_SAMPLES / self.r.input_frames_next()).max(1);
        self
    }

    /// Seconds a sample can wait in the resampler before its output is handed on, at most: a
    /// chunk of input, then the filter's delay.
    pub fn latency_s(&self) -> f64 {
        self.r.input_frames_max() as f64 / f64::from(self.from)
            + self.r.output_delay() as f64 / f64::from(self.to)
    }

    /// Takes the next input samples, handing on to `out` whatever output is complete.
    pub fn push(&mut self, mut x: &[f32], out: &mut dyn FnMut(&[f32]) -> Result<()>) -> Result<()> {
        self.taken += x.len();
        let full = self.r.input_frames_next() * self.batch;
        while !x.is_empty() {
            let need = full - self.staged.len();
            let (now, rest) = x.split_at(need.min(x.len()));
            self.staged.extend(now.iter().map(|&s| s as f64));
            x = rest;
            if self.staged.len() == full {
                self.process(usize::MAX, out)?;
            }
        }
        Ok(())
    }

    /// Ends the input: hands on the rest, so that `round(n · to / from)` samples were given in
    /// all for the `n` taken.
    pub fn finish(mut self, out: &mut dyn FnMut(&[f32]) -> Result<()>) -> Result<()> {
        self.end(out)
    }

    /// `x` resampled as a whole, as [`resample`] gives it; the resampler is then ready for the
    /// next signal, as if new (its filter and FFTs are planned once).
    pub fn whole(&mut self, x: &[f32]) -> Result<Vec<f32>> {
        let mut samples = Vec::with_capacity(output_len(x.len(), self.from, self.to));
        let mut keep = |y: &[f32]| {
            samples.extend_from_slice(y);
            Ok(())
        };
        let done = self.push(x, &mut keep).and_then(|()| self.end(&mut keep));
        self.reset();
        done.map(|()| samples)
    }

    /// Back to the state of a new resampler.
    fn reset(&mut self) {
        self.r.reset();
        self.staged.clear();
        self.raw.clear();
        self.delay_left = self.r.output_delay();
        self.taken = 0;
        self.given = 0;
    }

    /// [`finish`](Self::finish), leaving the resampler to be [`reset`](Self::reset).
    fn end(&mut self, out: &mut dyn FnMut(&[f32]) -> Result<()>) -> Result<()> {
        let expected = output_len(self.taken, self.from, self.to);
        // The whole chunks of a batch not yet full, as `push` resamples a full one.
        let chunk = self.r.input_frames_next();
        let whole = self.staged.len() / chunk * chunk;
        if whole > 0 && whole < self.staged.len() {
            let rest = self.staged.split_off(whole);
            self.process(usize::MAX, out)?;
            self.staged.extend_from_slice(&rest);
        } else if whole > 0 {
            self.process(usize::MAX, out)?;
        }
        debug_assert!(self.given <= expected, "pieces gave more than the whole");
        // As resampling the whole: chunks until the filter's delay and `expected` samples are out.
        while self.given < expected + self.delay_left {
            // Zeros after the end, as many chunks as the filter's delay needs.
            self.staged.resize(self.r.input_frames_next(), 0.0);
            self.process(expected, out)?;
        }
        Ok(())
    }

    /// Resamples the staged chunks (a whole number of them) and hands on their output, at most
    /// up to `limit` samples given.
    fn process(&mut self, limit: usize, out: &mut dyn FnMut(&[f32]) -> Result<()>) -> Result<()> {
        let (chunk_in, chunk_out) = (self.r.input_frames_next(), self.r.output_frames_next());
        let chunks = self.staged.len() / chunk_in;
        debug_assert_eq!(chunks * chunk_in, self.staged.len(), "whole chunks staged");
        self.raw.resize(chunks * chunk_out, 0.0);
        // Full batches only (a short recording's few chunks are not worth a second resampler),
        // two chunks a piece at least: each piece after the first resamples one chunk more.
        let pieces = if self.batch > 1 && chunks == self.batch {
            rayon::current_num_threads().min(chunks / 2).max(1)
        } else {
            1
        };
        let (from, to) = (self.from, self.to);
        let failed = |e: rubato::ResampleError| failure(from, to, e);
        if pieces == 1 {
            for (x, y) in self
                .staged
                .chunks_exact(chunk_in)
                .zip(self.raw.chunks_exact_mut(chunk_out))
            {
                self.r
                    .process_into_buffer(&[x], &mut [y], None)
                    .map_err(failed)?;
            }
        } else {
            while self.helpers.len() < pieces - 1 {
                self.helpers.push(new_fft(from, to, chunk_in)?);
            }
            let per = chunks.div_ceil(pieces);
            let staged = &self.staged;
            let jobs: Vec<_> = std::iter::once(&mut self.r)
                .chain(self.helpers.iter_mut())
                .zip(staged.chunks(per * chunk_in))
                .zip(self.raw.chunks_mut(per * chunk_out))
                .enumerate()
                .map(|(i, ((r, x), y))| {
                    let before =
                        (i > 0).then(|| &staged[i * per * chunk_in - chunk_in..][..chunk_in]);
                    (r, before, x, y)
                })
                .collect();
            let used = jobs.len();
            let done = parallel::map_each(jobs, |(r, before, x, y)| {
                if let Some(before) = before {
                    // The tail of the chunk before; its output is overwritten below.
                    r.reset();
                    r.process_into_buffer(&[before], &mut [&mut y[..chunk_out]], None)?;
                }
                for (x, y) in x.chunks_exact(chunk_in).zip(y.chunks_exact_mut(chunk_out)) {
                    r.process_into_buffer(&[x], &mut [y], None)?;
                }
                Ok(())
            });
            done.into_iter()
                .collect::<std::result::Result<(), _>>()
                .map_err(failed)?;
            // The resampler of the last piece holds the tail of the batch's last chunk.
            if used > 1 {
                std::mem::swap(&mut self.r, &mut self.helpers[used - 2]);
            }
        }
        self.staged.clear();
        let produced = &self.raw[..];
        let skip = self.delay_left.min(produced.len());
        self.delay_left -= skip;
        let room = limit.saturating_sub(self.given);
        let take = (produced.len() - skip).min(room);
        self.out.clear();
        self.out
            .extend(produced[skip..skip + take].iter().map(|&v| v as f32));
        self.given += take;
        if !self.out.is_empty() {
            out(&self.out)?;
        }
        Ok(())
    }
}

/// Input samples a [batched](StreamResampler::batched) resampler takes before it resamples
/// them: 24 chunks from 16 or 48 kHz (6.2 s at 16 kHz), 22 from 44.1 kHz. With two threads the
/// second piece resamples one chunk more (4 %). The batch's buffers are bounded by it whatever
/// the rates (a rate pair with a long chunk gets fewer chunks a batch).
const BATCH_SAMPLES: usize = 100_000;

/// rubato's FFT resampler from `from` to `to` Hz in chunks of about `chunk` input samples.
fn new_fft(from: u32, to: u32, chunk: usize) -> Result<FftFixedInOut<f64>> {
    FftFixedInOut::<f64>::new(from as usize, to as usize, chunk, 1)
        .map_err(|e| failure(from, to, e))
}

/// What rubato said, from `from` to `to` Hz, as this crate's error.
fn failure(from: u32, to: u32, reason: impl std::fmt::Display) -> FeatureError {
    FeatureError::Resample {
        from,
        to,
        reason: reason.to_string(),
    }
}

/// A source read at another rate: every pass resamples `inner` to `to` Hz as it goes (a pass
/// through when the rates match). [`SignalInfo::source_rate`] keeps the recording's rate.
pub struct Resampled<S> {
    inner: S,
    to: u32,
}

impl<S: Source> Resampled<S> {
    /// `inner` at `to` Hz.
    pub fn new(inner: S, to: u32) -> Self {
        Self { inner, to }
    }

    /// The source resampled.
    pub fn inner(&self) -> &S {
        &self.inner
    }
}

struct ResampleSink<'a> {
    to: u32,
    r: Option<StreamResampler>,
    out: &'a mut dyn Sink,
}

impl Sink for ResampleSink<'_> {
    fn begin(&mut self, info: SignalInfo) -> Result<()> {
        self.r = if info.sample_rate == self.to {
            None
        } else {
            Some(StreamResampler::new(info.sample_rate, self.to)?.batched())
        };
        self.out.begin(SignalInfo {
            sample_rate: self.to,
            frames_hint: output_len(info.frames_hint, info.sample_rate.max(1), self.to),
            ..info
        })
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        match &mut self.r {
            None => self.out.push(samples),
            Some(r) => {
                // As `resample` refuses them (the FFT resampler would fail deep inside).
                if let Some(i) = first_non_finite(samples) {
                    return Err(FeatureError::NonFiniteSamples { index: r.taken + i });
                }
                r.push(samples, &mut |y| self.out.push(y))
            }
        }
    }
}

impl<S: Source> Source for Resampled<S> {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        let mut rs = ResampleSink {
            to: self.to,
            r: None,
            out: sink,
        };
        self.inner.pass(&mut rs)?;
        match rs.r.take() {
            Some(r) => r.finish(&mut |y| rs.out.push(y)),
            None => Ok(()),
        }
    }

    fn release(&mut self) {
        self.inner.release();
    }

    fn memory(&self) -> usize {
        self.inner.memory()
    }

    /// What `inner` holds when it is already at the rate asked for (a pass through).
    fn held(&mut self) -> Option<(SignalInfo, &mut [f32])> {
        let to = self.to;
        self.inner.held().filter(|(info, _)| info.sample_rate == to)
    }

    /// What `inner` counted when it is already at the rate asked for (a pass through).
    fn surveyed(&self) -> Option<Surveyed> {
        self.inner
            .surveyed()
            .filter(|s| s.info.sample_rate == self.to)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_and_infinite_samples_are_refused_not_resampled() {
        let mut x = sine(200.0, 16_000, 0.5);
        x[1234] = f32::NAN;
        let err = resample(&Audio::new(x.clone(), 16_000), 44_100).unwrap_err();
        assert!(
            matches!(err, FeatureError::NonFiniteSamples { index: 1234 }),
            "{err}"
        );
        // Read as a source, in pieces, likewise.
        let audio = Audio::new(x.clone(), 16_000);
        let mut src = Resampled::new(crate::source::AudioSource::with_chunk(&audio, 1000), 44_100);
        let err = src.pass(&mut crate::source::Collect::new()).unwrap_err();
        assert!(
            matches!(err, FeatureError::NonFiniteSamples { index: 1234 }),
            "{err}"
        );
        x[1234] = 0.0;
        x[77] = f32::NEG_INFINITY;
        let err = resample(&Audio::new(x, 16_000), 44_100).unwrap_err();
        assert!(
            matches!(err, FeatureError::NonFiniteSamples { index: 77 }),
            "{err}"
        );
    }

    fn sine(freq: f64, rate: u32, secs: f64) -> Vec<f32> {
        let n = (secs * rate as f64) as usize;
        (0..n)
            .map(|i| {
                (2.0 * std::f64::consts::PI * freq * i as f64 / rate as f64).sin() as f32 * 0.5
            })
            .collect()
    }

    /// Rubato driven over the whole signal in one loop, zeros after the end: the reference.
    fn whole_at_once(x: &[f32], from: u32, to: u32) -> Vec<f32> {
        let mut r = FftFixedInOut::<f64>::new(from as usize, to as usize, CHUNK, 1).unwrap();
        let expected = output_len(x.len(), from, to);
        let delay = r.output_delay();
        let mut out = Vec::new();
        let mut outbuf = r.output_buffer_allocate(true);
        let mut pos = 0;
        while out.len() < expected + delay {
            let need = r.input_frames_next();
            let chunk: Vec<f64> = (pos..pos + need)
                .map(|i| x.get(i).map_or(0.0, |&s| s as f64))
                .collect();
            pos += need;
            let (_, written) = r.process_into_buffer(&[&chunk], &mut outbuf, None).unwrap();
            out.extend(outbuf[0][..written].iter().map(|&v| v as f32));
        }
        out.drain(..delay);
        out.truncate(expected);
        out
    }

    #[test]
    fn pieces_resample_exactly_as_the_whole() {
        for (from, to) in [(16000, 44100), (44100, 16000), (48000, 44100)] {
            for secs in [0.0, 0.0001, 0.31, 1.3] {
                let a = Audio::new(sine(440.0, from, secs), from);
                let whole = resample(&a, to).unwrap();
                assert_eq!(whole.samples, whole_at_once(&a.samples, from, to));
                for piece in [1usize, 100, 4095, 70_000] {
                    let mut got = Vec::new();
                    let mut r = StreamResampler::new(from, to).unwrap();
                    let mut keep = |y: &[f32]| {
                        got.extend_from_slice(y);
                        Ok(())
                    };
                    for p in a.samples.chunks(piece) {
                        r.push(p, &mut keep).unwrap();
                    }
                    r.finish(&mut keep).unwrap();
                    assert_eq!(got, whole.samples, "{from}->{to}, {secs} s in {piece}s");
                }
            }
        }
    }

    /// Batches cut into pieces on one to three threads, over several batches and part of one,
    /// pushed whole or in pieces: the samples of one resampler going through every chunk.
    #[test]
    fn batches_on_threads_resample_exactly_as_one_resampler() {
        for (from, to, secs) in [(16000, 44100, 14.1), (48000, 44100, 4.9)] {
            let x = sine(440.0, from, secs);
            let want = whole_at_once(&x, from, to);
            for threads in [1, 2, 3] {
                let pool = crate::parallel::test_pool(threads);
                pool.install(|| {
                    let whole = resample(&Audio::new(x.clone(), from), to).unwrap();
                    assert_eq!(whole.samples, want, "{from}->{to} on {threads} threads");
                    for piece in [999usize, 65_536] {
                        let mut got = Vec::new();
                        let mut r = StreamResampler::new(from, to).unwrap().batched();
                        let mut keep = |y: &[f32]| {
                            got.extend_from_slice(y);
                            Ok(())
                        };
                        for p in x.chunks(piece) {
                            r.push(p, &mut keep).unwrap();
                        }
                        r.finish(&mut keep).unwrap();
                        assert_eq!(got, want, "{from}->{to}, {threads} threads, {piece}s");
                    }
                });
            }
        }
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
