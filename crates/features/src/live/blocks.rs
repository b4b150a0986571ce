//! The blocks of a live extraction: each computes its frames as their samples arrive and queues
//! its output rows.

use super::rows::{Deltas, Output, Pooler};
use crate::config::{FeatureBlock, ProsodyConfig};
use crate::error::Result;
use crate::intensity::{IntensityPlan, IntensityTrack};
use crate::mel::MelPlan;
use crate::mfcc::MfccPlan;
use crate::pitch::{LivePitch, Settling};
use crate::prosody::{self, ProsodyRows, ProsodyTracks};
use ndarray::Array2;

/// The length a signal counts as while its end is not known: past any real one.
const OPEN: usize = 1 << 50;

/// Settling of the Praat blocks, in seconds.
#[derive(Debug, Clone, Copy)]
pub(super) struct Timing {
    pub hop_s: f64,
    pub margin_s: f64,
    pub history_s: f64,
}

pub(super) enum Block {
    Bounded(Box<Bounded>),
    Praat(Box<Praat>),
}

impl Block {
    pub fn plan(block: &FeatureBlock, rate: u32, timing: Timing) -> Result<Self> {
        let fs = f64::from(rate);
        let praat = |config: &ProsodyConfig, kind: Kind| -> Result<Self> {
            let dt = config.time_step;
            let frames = |s: f64| (s / dt).ceil() as usize;
            let settling = Settling {
                hop: (timing.hop_s / dt).round().max(1.0) as usize,
                margin: frames(timing.margin_s),
                history: frames(timing.history_s),
            };
            let pitch = match kind {
                Kind::Intensity => None,
                _ => Some(LivePitch::new(fs, dt, &config.pitch, settling)?),
            };
            let intensity = match kind {
                Kind::Pitch => None,
                _ => Some(LiveIntensity {
                    plan: IntensityPlan::live(fs, dt, &config.intensity)?,
                    db: Vec::new(),
                    from: 0,
                }),
            };
            let cols = if matches!(kind, Kind::Prosody) { 4 } else { 1 };
            // A pitch frame is final `margin` frames behind the newest, which is half a window
            // behind the audio; the interpolation reads the frame after the sample (pitch) or
            // two (intensity's cubic).
            let pitch_reach = settling.margin as f64 * dt + 1.5 / config.pitch.floor + dt;
            let intensity_reach = 3.2 / config.intensity.min_pitch + 2.0 * dt;
            let reach_s = match kind {
                Kind::Prosody => pitch_reach.max(intensity_reach),
                Kind::Pitch => pitch_reach,
                Kind::Intensity => intensity_reach,
            };
            Ok(Self::Praat(Box::new(Praat {
                config: config.clone(),
                kind,
                pitch,
                intensity,
                rows: ProsodyRows::new(dt),
                next: 0,
                pool: Pooler::new(config.pool, cols),
                out: Output::new(cols),
                rate: fs,
                reach_s,
            })))
        };
        Ok(match block {
            // A frame reads a window from its start (MFCC) or around its centre (mel); deltas
            // wait for `width` more frames.
            FeatureBlock::Mfcc(c) => Self::Bounded(Box::new(Bounded::new(
                Analysis::Mfcc(MfccPlan::new(c, rate)?),
                c.numcep,
                c.deltas,
                c.pool,
                c.winlen
                    + c.deltas
                        .map_or(0.0, |d| (d.order * d.width) as f64 * c.winstep),
            ))),
            FeatureBlock::MelSpectrogram(c) => Self::Bounded(Box::new(Bounded::new(
                Analysis::Mel(MelPlan::new(c, rate)?),
                c.n_mels,
                c.deltas,
                c.pool,
                0.5 * c.n_fft_s
                    + c.deltas
                        .map_or(0.0, |d| (d.order * d.width) as f64 * c.hop_s),
            ))),
            FeatureBlock::Prosody(c) => praat(c, Kind::Prosody)?,
            FeatureBlock::Pitch(c) => praat(c, Kind::Pitch)?,
            FeatureBlock::Intensity(c) => praat(c, Kind::Intensity)?,
        })
    }

    /// Seconds of audio after the end of an output frame that the block's row for it reads or
    /// waits for, at most.
    pub fn reach_s(&self) -> f64 {
        match self {
            Self::Bounded(b) => b.reach_s,
            Self::Praat(p) => p.reach_s,
        }
    }

    pub fn out(&mut self) -> &mut Output {
        match self {
            Self::Bounded(b) => &mut b.out,
            Self::Praat(p) => &mut p.out,
        }
    }

    /// The first sample a frame still to compute reads.
    pub fn needed_from(&self) -> usize {
        match self {
            Self::Bounded(b) => b.needed_from(),
            Self::Praat(p) => p.needed_from(),
        }
    }

    /// Computes every frame whose samples `segment` (the samples from `base` on) holds.
    pub fn advance(&mut self, segment: &[f32], base: usize) -> Result<()> {
        match self {
            Self::Bounded(b) => {
                b.advance(segment, base);
                Ok(())
            }
            Self::Praat(p) => p.advance(segment, base),
        }
    }

    /// The signal ends after `n` samples, which `segment` holds from `base` on: the remaining
    /// frames and rows. Errors as offline when the signal is too short for the analysis.
    pub fn finish(&mut self, segment: &[f32], base: usize, n: usize) -> Result<()> {
        match self {
            Self::Bounded(b) => {
                b.finish(segment, base, n);
                Ok(())
            }
            Self::Praat(p) => p.finish(segment, base, n),
        }
    }
}

/// Analyses of bounded support (MFCC, mel spectrogram): every frame is final as soon as its
/// samples are there.
pub(super) struct Bounded {
    analysis: Analysis,
    /// Next native frame.
    next: usize,
    deltas: Option<Deltas>,
    pool: Pooler,
    out: Output,
    reach_s: f64,
}

enum Analysis {
    Mfcc(MfccPlan),
    Mel(MelPlan),
}

impl Analysis {
    fn support(&self, f: usize, n: usize) -> std::ops::Range<usize> {
        match self {
            Self::Mfcc(p) => p.support(f, n),
            Self::Mel(p) => p.support(f, n),
        }
    }

    fn frame_count(&self, n: usize) -> usize {
        match self {
            Self::Mfcc(p) => p.frame_count(n),
            // Offline, an empty signal has no mel frame (padding alone would make one).
            Self::Mel(_) if n == 0 => 0,
            Self::Mel(p) => p.frame_count(n),
        }
    }

    fn compute(
        &self,
        seg: &[f32],
        base: usize,
        n: usize,
        f: std::ops::Range<usize>,
    ) -> Array2<f64> {
        match self {
            Self::Mfcc(p) => p.compute_range(seg, base, n, f),
            Self::Mel(p) => p.compute_range(seg, base, n, f),
        }
    }
}

impl Bounded {
    fn new(
        analysis: Analysis,
        cols: usize,
        deltas: Option<crate::config::DeltaConfig>,
        pooling: crate::config::Pooling,
        reach_s: f64,
    ) -> Self {
        let deltas = deltas.map(|d| Deltas::new(d, cols));
        let out_cols = deltas.as_ref().map_or(cols, Deltas::cols);
        Self {
            analysis,
            next: 0,
            deltas,
            pool: Pooler::new(pooling, out_cols),
            out: Output::new(out_cols),
            reach_s,
        }
    }

    fn needed_from(&self) -> usize {
        self.analysis.support(self.next, OPEN).start
    }

    fn advance(&mut self, segment: &[f32], base: usize) {
        let end = base + segment.len();
        // Frames a longer signal still has (a frame whose first samples are all it reads may
        // lie past the end of a signal that ends here).
        let limit = self.analysis.frame_count(end);
        let mut upto = self.next;
        while upto < limit && self.analysis.support(upto, OPEN).end <= end {
            upto += 1;
        }
        // Mel frames go through the FFT in pairs: never split one.
        if matches!(self.analysis, Analysis::Mel(_)) && upto % 2 == 1 {
            upto -= 1;
        }
        if upto > self.next {
            let rows = self.analysis.compute(segment, base, OPEN, self.next..upto);
            self.next = upto;
            self.take(&rows);
        }
    }

    fn finish(&mut self, segment: &[f32], base: usize, n: usize) {
        let total = self.analysis.frame_count(n);
        if total > self.next {
            let rows = self.analysis.compute(segment, base, n, self.next..total);
            self.next = total;
            self.take(&rows);
        }
        if let Some(d) = &mut self.deltas {
            let (pool, out) = (&mut self.pool, &mut self.out);
            d.finish(&mut |row| pool.push(row, out));
        }
        self.pool.finish(&mut self.out);
    }

    fn take(&mut self, rows: &Array2<f64>) {
        let (pool, out) = (&mut self.pool, &mut self.out);
        for row in rows.rows() {
            let row = row.as_slice().expect("rows of a standard matrix");
            match &mut self.deltas {
                None => pool.push(row, out),
                Some(d) => d.push(row, &mut |r| pool.push(r, out)),
            }
        }
    }
}

#[derive(Clone, Copy)]
enum Kind {
    Prosody,
    Pitch,
    Intensity,
}

/// Praat's pitch and intensity, sampled on the prosody grid.
pub(super) struct Praat {
    config: ProsodyConfig,
    kind: Kind,
    pitch: Option<LivePitch>,
    intensity: Option<LiveIntensity>,
    rows: ProsodyRows,
    /// Next sample of the prosody grid (time `next · time_step`).
    next: usize,
    pool: Pooler,
    out: Output,
    /// Samples per second analysed.
    rate: f64,
    reach_s: f64,
}

/// Intensity frames `from..from + db.len()`.
struct LiveIntensity {
    plan: IntensityPlan,
    db: Vec<f64>,
    from: usize,
}

impl LiveIntensity {
    fn computed(&self) -> usize {
        self.from + self.db.len()
    }

    fn advance(&mut self, segment: &[f32], base: usize, limit: usize) {
        let end = base + segment.len();
        let mut upto = self.computed();
        while upto < limit && self.plan.support(upto).end <= end {
            upto += 1;
        }
        let frames = self.plan.frames_range(segment, base, self.computed()..upto);
        self.db.extend(frames);
    }

    /// Where the interpolation at time `t` reads (the frame left of `t`).
    fn left_of(&self, t: f64) -> f64 {
        ((t - self.plan.frame_time(0)) / self.plan.time_step()).floor()
    }
}

impl Praat {
    fn needed_from(&self) -> usize {
        let pitch = self
            .pitch
            .as_ref()
            .map_or(usize::MAX, LivePitch::needed_from);
        let intensity = self
            .intensity
            .as_ref()
            .map_or(usize::MAX, |i| i.plan.support(i.computed()).start);
        pitch.min(intensity)
    }

    fn advance(&mut self, segment: &[f32], base: usize) -> Result<()> {
        if let Some(p) = &mut self.pitch {
            p.analyse_ready(segment, base)?;
        }
        if let Some(i) = &mut self.intensity {
            let limit = i.plan.frames_fitting(base + segment.len());
            i.advance(segment, base, limit);
        }
        self.sample(None);
        Ok(())
    }

    fn finish(&mut self, segment: &[f32], base: usize, n: usize) -> Result<()> {
        if let Some(p) = &mut self.pitch {
            p.finish(segment, base, n)?;
        }
        if let Some(i) = &mut self.intensity {
            i.plan.end_live(n)?;
            let frames = i.plan.frames();
            i.advance(segment, base, frames);
            i.db.truncate(frames.saturating_sub(i.from));
        }
        let duration = n as f64 / self.rate;
        let total = prosody::sample_times(duration, self.config.time_step).len();
        self.sample(Some(total));
        self.pool.finish(&mut self.out);
        Ok(())
    }

    /// Samples the grid as far as the tracks are final (to `total` samples at the end).
    fn sample(&mut self, total: Option<usize>) {
        let dt = self.config.time_step;
        let pitch_final = self.pitch.as_ref().map(|p| (p.settled(), p.time(0)));
        let intensity_final = self.intensity.as_ref().map(LiveIntensity::computed);
        let ready = |k: usize| -> bool {
            let t = k as f64 * dt;
            match total {
                Some(total) => k < total,
                None => {
                    // Praat's interpolation reads the two frames around t (pitch) and one
                    // more on each side (intensity's cubic).
                    let pitch_ok = pitch_final
                        .is_none_or(|(settled, t0)| ((t - t0) / dt).floor() + 1.0 < settled as f64);
                    let intensity_ok = match (&self.intensity, intensity_final) {
                        (Some(i), Some(computed)) => i.left_of(t) + 2.0 < computed as f64,
                        _ => true,
                    };
                    pitch_ok && intensity_ok
                }
            }
        };
        let mut upto = self.next;
        while ready(upto) {
            upto += 1;
        }
        if upto == self.next {
            return;
        }
        let pitch = self.pitch.as_mut().map(LivePitch::take_track);
        let intensity = self.intensity.as_mut().map(|i| IntensityTrack {
            t1: i.plan.frame_time(0),
            dt: i.plan.time_step(),
            first: i.from,
            db: std::mem::take(&mut i.db),
        });
        for k in self.next..upto {
            let t = k as f64 * dt;
            let row = match (self.kind, &pitch, &intensity) {
                (Kind::Prosody, Some(pitch), Some(intensity)) => self
                    .rows
                    .next(&ProsodyTracks { pitch, intensity }, t)
                    .to_vec(),
                (Kind::Pitch, Some(p), _) => vec![prosody::raw_pitch_at(p, t)],
                (Kind::Intensity, _, Some(i)) => vec![prosody::raw_intensity_at(i, t)],
                _ => unreachable!("planned with the tracks its kind needs"),
            };
            self.pool.push(&row, &mut self.out);
        }
        self.next = upto;
        // Give the tracks back, keeping what the samples to come read.
        let t = upto as f64 * dt;
        if let (Some(p), Some(track)) = (&mut self.pitch, pitch) {
            p.give_track(track);
            let left = ((t - p.time(0)) / dt).floor() - 1.0;
            p.forget_before(left.max(0.0) as usize);
        }
        if let (Some(i), Some(track)) = (&mut self.intensity, intensity) {
            i.db = track.db;
            let keep = (i.left_of(t) - 2.0).max(0.0) as usize;
            let drop = keep.saturating_sub(i.from).min(i.db.len());
            if drop > 0 && drop >= i.db.len() / 2 {
                i.db.drain(..drop);
                i.from += drop;
            }
        }
    }
}
