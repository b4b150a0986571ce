//! Feature extraction in two passes over a [`Source`], holding only a short stretch of a long
//! signal (a short one, up to [`crate::source::KEPT_SAMPLES`] samples, is kept from the first
//! pass so that it is decoded and resampled once): the first pass finds its length (every
//! analysis's frame grid depends on it) and whether it has a non-finite sample; the second keeps
//! a window of samples and computes each frame as soon as the samples it reads have arrived, and
//! finds the global peak (which only scales Praat's pitch frames' local peaks for the path
//! finder, at the end). A source that has counted its signal already (the band floor's planning
//! pass) is read once. The features equal [`crate::extract()`]'s on the whole signal, bit for
//! bit.

use crate::config::{FeatureBlock, FeatureConfig, ProsodyConfig};
use crate::config::{PoolMode, Pooling};
use crate::error::{FeatureError, Result};
use crate::extract::{assemble, Features, Native};
use crate::intensity::IntensityPlan;
use crate::mel::MelPlan;
use crate::mfcc::MfccPlan;
use crate::pitch::{PeakTracker, PitchPlan};
use crate::pool::pooled_len;
use crate::prosody::{self, ProsodyTracks};
use crate::resample::Resampled;
use crate::source::{first_non_finite, Kept, SignalInfo, Sink, Source, Surveyed};
use ndarray::Array2;
use std::ops::Range;

/// Computes the features `config` describes on the signal `source` gives (resampled to the
/// configuration's rate as it is read), reading it twice (once if it has
/// [counted](Source::surveyed) its signal); also what the source said of itself.
/// Memory holds a few analysis windows of samples, the features, and Praat's pitch candidates
/// (and the signal itself when it has at most [`crate::source::KEPT_SAMPLES`] samples).
pub fn extract_from(
    source: &mut dyn Source,
    config: &FeatureConfig,
) -> Result<(Features, SignalInfo)> {
    config.validate()?;
    let source: Box<dyn Source + '_> = match config.sample_rate {
        Some(sr) => Box::new(Resampled::new(source, sr)),
        None => Box::new(source),
    };
    let needs_peak = config
        .blocks
        .iter()
        .any(|b| matches!(b, FeatureBlock::Prosody(_) | FeatureBlock::Pitch(_)));
    // A count a stage made already (the band floor's planning pass) spares the survey where it
    // plans what the survey would: samples, none of them non-finite as counted (otherwise the
    // survey finds what to report). A sample the floor made infinite is refused as it comes.
    let counted = source
        .surveyed()
        .filter(|s| s.n > 0 && s.non_finite.is_none())
        .and_then(|s| Some((s, plan(config, &s).ok()?)));
    let (signal, blocks, check, mut source) = match counted {
        // One pass: nothing to keep for another.
        Some((s, blocks)) => (s, blocks, true, source),
        None => {
            // Both passes read the same samples: for a short recording, decode and resample
            // them once.
            let mut kept = Kept::new(source);
            let s = survey(&mut kept)?;
            let kept: Box<dyn Source + '_> = Box::new(kept);
            (s, plan(config, &s)?, false, kept)
        }
    };
    let (info, n) = (signal.info, signal.n);
    let mut frames = Frames {
        n,
        buffer: Vec::new(),
        base: 0,
        blocks,
        peak: needs_peak.then(PeakTracker::default),
        check,
    };
    source.pass(&mut frames)?;
    if frames.base + frames.buffer.len() != n {
        return Err(FeatureError::Unstable {
            reason: format!(
                "{n} samples on the first pass, {} on the second",
                frames.base + frames.buffer.len()
            ),
        });
    }
    frames.advance(0)?;
    let duration = n as f64 / f64::from(info.sample_rate);
    let peak = frames.peak.as_ref().map_or(0.0, PeakTracker::peak);
    let natives = frames
        .blocks
        .into_iter()
        .map(|b| b.finish(duration, peak))
        .collect::<Vec<_>>();
    Ok((assemble(config, natives, duration)?, info))
}

/// The first pass: what begins it and the samples; a NaN or infinite sample is refused, as
/// [`crate::extract()`] refuses it, whatever the blocks.
fn survey(source: &mut dyn Source) -> Result<Surveyed> {
    let mut survey = Survey::default();
    source.pass(&mut survey)?;
    let info = survey
        .info
        .filter(|_| survey.n > 0)
        .ok_or_else(|| FeatureError::TooShort {
            reason: "the audio has no samples".into(),
        })?;
    if let Some(index) = survey.non_finite {
        return Err(FeatureError::NonFiniteSamples { index });
    }
    Ok(Surveyed {
        info,
        n: survey.n,
        non_finite: None,
    })
}

/// Every block's analysis of the signal `s` describes, with the errors [`crate::extract()`]
/// gives.
fn plan(config: &FeatureConfig, s: &Surveyed) -> Result<Vec<BlockPass>> {
    config
        .blocks
        .iter()
        .map(|b| BlockPass::plan(b, s.n, s.info.sample_rate))
        .collect()
}

impl<T: Source + ?Sized> Source for &mut T {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        (**self).pass(sink)
    }
    fn release(&mut self) {
        (**self).release();
    }

    fn memory(&self) -> usize {
        (**self).memory()
    }

    fn held(&mut self) -> Option<(SignalInfo, &mut [f32])> {
        (**self).held()
    }

    fn surveyed(&self) -> Option<Surveyed> {
        (**self).surveyed()
    }
}

impl<T: Source + ?Sized> Source for Box<T> {
    fn pass(&mut self, sink: &mut dyn Sink) -> Result<()> {
        (**self).pass(sink)
    }
    fn release(&mut self) {
        (**self).release();
    }

    fn memory(&self) -> usize {
        (**self).memory()
    }

    fn held(&mut self) -> Option<(SignalInfo, &mut [f32])> {
        (**self).held()
    }

    fn surveyed(&self) -> Option<Surveyed> {
        (**self).surveyed()
    }
}

/// The first pass: length and the first non-finite sample.
#[derive(Default)]
struct Survey {
    info: Option<SignalInfo>,
    n: usize,
    non_finite: Option<usize>,
}

impl Sink for Survey {
    fn begin(&mut self, info: SignalInfo) -> Result<()> {
        self.info = Some(info);
        Ok(())
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        if self.non_finite.is_none() {
            self.non_finite = first_non_finite(samples).map(|i| self.n + i);
        }
        self.n += samples.len();
        Ok(())
    }
}

/// One block's analysis during the second pass.
enum BlockPass {
    Mfcc {
        plan: MfccPlan,
        rows: FrameRows,
    },
    Mel {
        plan: MelPlan,
        rows: FrameRows,
    },
    /// Praat's analyses: pitch and/or intensity, then the block's columns from the tracks.
    Praat {
        config: ProsodyConfig,
        pitch: Option<(Box<PitchPlan>, usize)>,
        intensity: Option<(IntensityPlan, Vec<f64>)>,
        kind: PraatKind,
    },
}

#[derive(Clone, Copy)]
enum PraatKind {
    Prosody,
    Pitch,
    Intensity,
}

/// Rows computed so far, flat, and the next native frame to compute. A block without deltas
/// is pooled as its rows arrive ([`crate::pool::pool`]'s arithmetic: the first row of each
/// group, or the group's sum in order divided by its size), so its native rows are never all
/// held: an hour of 60 fps MFCCs is 45 MB.
struct FrameRows {
    data: Vec<f64>,
    cols: usize,
    next: usize,
    total: usize,
    pooling: Option<Pooling>,
    sum: Vec<f64>,
    in_group: usize,
}

impl FrameRows {
    fn new(cols: usize, total: usize, deltas: bool, pooling: Pooling) -> Self {
        // A single column is summed by ndarray in another order: leave that to `pool`.
        let pooling = (!deltas && cols >= 2 && pooling.factor > 1).then_some(pooling);
        let kept = pooling.map_or(total, |p| pooled_len(total, p));
        Self {
            data: Vec::with_capacity(cols * kept),
            cols,
            next: 0,
            total,
            pooling,
            sum: vec![0.0; cols],
            in_group: 0,
        }
    }

    fn push(&mut self, rows: Array2<f64>) {
        debug_assert_eq!(rows.ncols(), self.cols);
        let first = self.next;
        self.next += rows.nrows();
        let Some(p) = self.pooling else {
            self.data.extend(rows.iter());
            return;
        };
        for (j, row) in rows.rows().into_iter().enumerate() {
            match p.mode {
                PoolMode::Decimate => {
                    if (first + j).is_multiple_of(p.factor) {
                        self.data.extend(row.iter());
                    }
                }
                PoolMode::Mean => {
                    for (s, &v) in self.sum.iter_mut().zip(row.iter()) {
                        *s += v;
                    }
                    self.in_group += 1;
                    if self.in_group == p.factor {
                        self.end_group();
                    }
                }
            }
        }
    }

    fn end_group(&mut self) {
        let k = self.in_group as f64;
        self.data.extend(self.sum.iter().map(|&s| s / k));
        self.sum.fill(0.0);
        self.in_group = 0;
    }

    fn finish(mut self) -> Native {
        if self.in_group > 0 {
            self.end_group();
        }
        let rows = self.data.len() / self.cols.max(1);
        Native {
            frames: Array2::from_shape_vec((rows, self.cols), self.data).expect("whole rows"),
            pooled: self.pooling.is_some(),
        }
    }
}

impl BlockPass {
    /// Plans `block` for `n` samples at `rate`, with the errors [`crate::extract()`] gives.
    fn plan(block: &FeatureBlock, n: usize, rate: u32) -> Result<Self> {
        let fs = f64::from(rate);
        let praat = |config: &ProsodyConfig, kind: PraatKind| -> Result<Self> {
            let pitch = match kind {
                PraatKind::Intensity => None,
                _ => {
                    let plan = PitchPlan::new(n, fs, config.time_step, &config.pitch)?;
                    Some((Box::new(plan), 0))
                }
            };
            let intensity = match kind {
                PraatKind::Pitch => None,
                _ => {
                    let plan = IntensityPlan::new(n, fs, config.time_step, &config.intensity)?;
                    let frames = plan.frames();
                    Some((plan, Vec::with_capacity(frames)))
                }
            };
            Ok(Self::Praat {
                config: config.clone(),
                pitch,
                intensity,
                kind,
            })
        };
        Ok(match block {
            FeatureBlock::Mfcc(c) => {
                let plan = MfccPlan::new(c, rate)?;
                let total = plan.frame_count(n);
                Self::Mfcc {
                    rows: FrameRows::new(c.numcep, total, c.deltas.is_some(), c.pool),
                    plan,
                }
            }
            FeatureBlock::MelSpectrogram(c) => {
                let plan = MelPlan::new(c, rate)?;
                let total = plan.frame_count(n);
                Self::Mel {
                    rows: FrameRows::new(c.n_mels, total, c.deltas.is_some(), c.pool),
                    plan,
                }
            }
            FeatureBlock::Prosody(c) => praat(c, PraatKind::Prosody)?,
            FeatureBlock::Pitch(c) => praat(c, PraatKind::Pitch)?,
            FeatureBlock::Intensity(c) => praat(c, PraatKind::Intensity)?,
        })
    }

    /// The first sample any frame still to compute reads (`n` when all are done).
    fn needed_from(&self, n: usize) -> usize {
        let mut from = n;
        match self {
            Self::Mfcc { plan, rows } if rows.next < rows.total => {
                from = plan.support(rows.next, n).start;
            }
            Self::Mel { plan, rows } if rows.next < rows.total => {
                from = plan.support(rows.next, n).start;
            }
            Self::Praat {
                pitch, intensity, ..
            } => {
                if let Some((p, next)) = pitch {
                    if *next < p.frames() {
                        from = from.min(p.support(*next).start);
                    }
                }
                if let Some((i, db)) = intensity {
                    if db.len() < i.frames() {
                        from = from.min(i.support(db.len()).start);
                    }
                }
            }
            _ => {}
        }
        from
    }

    /// Computes every frame whose samples `buffer` (the samples from `base` on) holds.
    fn advance(&mut self, buffer: &[f32], base: usize, n: usize) -> Result<()> {
        let end = base + buffer.len();
        match self {
            Self::Mfcc { plan, rows } => {
                let ready = ready(rows.next..rows.total, |f| plan.support(f, n).end <= end);
                if !ready.is_empty() {
                    rows.push(plan.compute_range(buffer, base, n, ready));
                }
            }
            Self::Mel { plan, rows } => {
                let mut ready = ready(rows.next..rows.total, |f| plan.support(f, n).end <= end);
                // Frames go through the FFT in pairs: never split one.
                if ready.end < rows.total && ready.end % 2 == 1 {
                    ready.end -= 1;
                }
                if !ready.is_empty() {
                    rows.push(plan.compute_range(buffer, base, n, ready));
                }
            }
            Self::Praat {
                pitch, intensity, ..
            } => {
                let pitch = || -> Result<()> {
                    if let Some((p, next)) = pitch {
                        let r = ready(*next..p.frames(), |i| p.support(i).end <= end);
                        *next = r.end;
                        p.analyse_range(buffer, base, r)?;
                    }
                    Ok(())
                };
                let intensity = || {
                    if let Some((i, db)) = intensity {
                        let r = ready(db.len()..i.frames(), |f| i.support(f).end <= end);
                        db.extend(i.frames_range(buffer, base, r));
                    }
                };
                rayon::join(pitch, intensity).0?;
            }
        }
        Ok(())
    }

    /// The block's frames, as [`crate::extract()`] computes them (native, or pooled already),
    /// for a signal whose global peak is `peak` ([`PeakTracker`]).
    fn finish(self, duration: f64, peak: f64) -> Native {
        let frames = match self {
            Self::Mfcc { rows, .. } | Self::Mel { rows, .. } => return rows.finish(),
            Self::Praat {
                config,
                pitch,
                intensity,
                kind,
            } => {
                let pitch = pitch.map(|(p, _)| p.finish(peak));
                let intensity = intensity.map(|(plan, db)| plan.track(db));
                match (kind, pitch, intensity) {
                    (PraatKind::Prosody, Some(pitch), Some(intensity)) => {
                        let tracks = ProsodyTracks {
                            pitch: &pitch,
                            intensity: &intensity,
                        };
                        prosody::prosody_of(&tracks, duration, &config)
                    }
                    (PraatKind::Pitch, Some(pitch), _) => {
                        prosody::raw_pitch_of(&pitch, duration, &config)
                    }
                    (PraatKind::Intensity, _, Some(intensity)) => {
                        prosody::raw_intensity_of(&intensity, duration, &config)
                    }
                    _ => unreachable!("planned with the tracks its kind needs"),
                }
            }
        };
        Native {
            frames,
            pooled: false,
        }
    }
}

/// The frames from `range.start` on whose support has arrived (supports move forward with the
/// frame index).
fn ready(range: Range<usize>, arrived: impl Fn(usize) -> bool) -> Range<usize> {
    let mut end = range.start;
    while end < range.end && arrived(end) {
        end += 1;
    }
    range.start..end
}

/// The second pass: a window of the signal, the blocks computing frames from it, and the
/// global peak so far.
struct Frames {
    n: usize,
    buffer: Vec<f32>,
    base: usize,
    blocks: Vec<BlockPass>,
    peak: Option<PeakTracker>,
    /// Whether a non-finite sample is refused here (no survey looked for one).
    check: bool,
}

impl Frames {
    /// Computes every frame the samples so far allow, and takes the last `fresh` of them into
    /// the peak.
    fn advance(&mut self, fresh: usize) -> Result<()> {
        // The blocks side by side on the pool's threads (and their frames too), the peak's
        // in-order sum beside them.
        let (buffer, base, n) = (&self.buffer[..], self.base, self.n);
        let mut jobs: Vec<Job<'_>> = self.blocks.iter_mut().map(Job::Block).collect();
        if let Some(peak) = self.peak.as_mut().filter(|_| fresh > 0) {
            jobs.push(Job::Peak(peak, &buffer[buffer.len() - fresh..]));
        }
        crate::parallel::map_each(jobs, |job| match job {
            Job::Block(b) => b.advance(buffer, base, n),
            Job::Peak(peak, samples) => {
                peak.push(samples);
                Ok(())
            }
        })
        .into_iter()
        .collect::<Result<()>>()?;
        // Let go of the samples no frame still needs, once there are enough to be worth moving.
        // A frame may start past what has arrived (a hop longer than the window): keep nothing.
        let end = self.base + self.buffer.len();
        let keep = self
            .blocks
            .iter()
            .map(|b| b.needed_from(self.n))
            .min()
            .unwrap_or(self.n)
            .clamp(self.base, end);
        let drop = keep - self.base;
        if drop > 0 && drop >= self.buffer.len() / 2 {
            self.buffer.drain(..drop);
            self.base = keep;
        }
        Ok(())
    }
}

/// A piece of the work on the samples that have arrived.
enum Job<'a> {
    Block(&'a mut BlockPass),
    /// The peak, and the samples new to it.
    Peak(&'a mut PeakTracker, &'a [f32]),
}

impl Sink for Frames {
    fn begin(&mut self, _: SignalInfo) -> Result<()> {
        Ok(())
    }

    fn push(&mut self, samples: &[f32]) -> Result<()> {
        if self.base + self.buffer.len() + samples.len() > self.n {
            return Err(FeatureError::Unstable {
                reason: format!("more than the {} samples of the first pass", self.n),
            });
        }
        if self.check {
            if let Some(i) = first_non_finite(samples) {
                return Err(FeatureError::NonFiniteSamples {
                    index: self.base + self.buffer.len() + i,
                });
            }
        }
        self.buffer.extend_from_slice(samples);
        self.advance(samples.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_survey_finds_the_first_non_finite_sample_across_pieces() {
        for (bad, at) in [
            (f32::NAN, 70_000),
            (f32::INFINITY, 0),
            (f32::NEG_INFINITY, 99_999),
        ] {
            let mut x: Vec<f32> = (0..100_000).map(|i| (i as f32 * 0.01).sin()).collect();
            x[at] = bad;
            // More bad samples after the first: one in the same scan chunk, one further on.
            for later in [at + 3, at + 5_000] {
                if let Some(v) = x.get_mut(later) {
                    *v = f32::NAN;
                }
            }
            let mut survey = Survey::default();
            for piece in x.chunks(4_093) {
                survey.push(piece).expect("a survey takes every piece");
            }
            assert_eq!(survey.non_finite, Some(at), "{bad} at {at}");
            assert_eq!(survey.n, x.len());
        }
        let mut clean = Survey::default();
        clean.push(&[0.5; 1000]).expect("a piece");
        assert_eq!(clean.non_finite, None);
    }
}
