//! Pitch of a signal that arrives in pieces, for streaming, at the cost of analysing each frame
//! once.
//!
//! Offline, three things depend on the whole recording (SPEC §3.3): the frame grid is centred on
//! it, the voicing scale is its global peak, and the Viterbi path runs over all of its frames. A
//! live track fixes what it cannot know: frame 0 is centred half a window after the first
//! sample (the grid offline tracks have when the window fits a whole number of steps), the
//! global peak is the peak of what has arrived so far, and every [`LivePitch::hop`] frames the
//! path is searched again over the frames not yet final and [`LivePitch::history`] frames before
//! them; frames more than [`LivePitch::margin`] frames before the newest one are then final.
//! Each frame's candidates are computed once, when its samples have arrived, and kept until no
//! search needs them. Where the frames become final depends only on the signal, never on the
//! pieces it came in.

use super::frames::{Candidate, Candidates, FrameAnalyser, FrameSlot};
use super::{path, PitchConfig, PitchTrack};
use crate::error::Result;

/// When a live track's path is searched and its frames become final, in frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Settling {
    /// Frames analysed between two searches of the path.
    pub hop: usize,
    /// Frames at the end of a search that stay open for the next one.
    pub margin: usize,
    /// Final frames before the first open one that a search starts from.
    pub history: usize,
}

/// Praat's pitch of a live signal; see the module documentation.
pub(crate) struct LivePitch {
    analyser: FrameAnalyser,
    config: PitchConfig,
    time_step: f64,
    /// Centre of frame 0 in seconds (first sample at `dx / 2`).
    t1: f64,
    settling: Settling,
    /// Candidates of the kept frames `kept_from..analysed`, `capacity` slots a frame.
    candidates: Vec<Candidate>,
    counts: Vec<usize>,
    local_peaks: Vec<f64>,
    kept_from: usize,
    analysed: usize,
    /// The frame being analysed.
    scratch: Vec<Candidate>,
    /// The window a search runs over, refilled for each.
    window: Candidates,
    /// Final F0 of frames `f0_from..f0_from + f0.len()` (= `settled`).
    f0: Vec<f64>,
    f0_from: usize,
    /// Analysed frames at the last search.
    searched: usize,
    /// Largest absolute deviation from the mean of samples `0..peak_upto`.
    peak: super::PeakTracker,
    peak_upto: usize,
}

impl LivePitch {
    /// Plans a live track at `sample_rate` with frames every `time_step` seconds.
    pub fn new(
        sample_rate: f64,
        time_step: f64,
        config: &PitchConfig,
        settling: Settling,
    ) -> Result<Self> {
        super::check_input("pitch", &[], sample_rate, time_step)?;
        config.validate()?;
        let mut analyser = FrameAnalyser::new(sample_rate, config)?;
        // Frames are analysed only once their samples have arrived: no end to clip at.
        analyser.set_signal(usize::MAX / 4);
        let capacity = config.max_candidates;
        Ok(Self {
            analyser,
            config: config.clone(),
            time_step,
            // Three periods of the floor make a window.
            t1: 1.5 / config.floor,
            settling: Settling {
                hop: settling.hop.max(1),
                ..settling
            },
            candidates: Vec::new(),
            counts: Vec::new(),
            local_peaks: Vec::new(),
            kept_from: 0,
            analysed: 0,
            scratch: vec![Candidate::default(); capacity],
            window: Candidates::new(0, capacity),
            f0: Vec::new(),
            f0_from: 0,
            searched: 0,
            peak: super::PeakTracker::default(),
            peak_upto: 0,
        })
    }

    /// Centre time of frame `i` in seconds.
    pub fn time(&self, i: usize) -> f64 {
        self.t1 + i as f64 * self.time_step
    }

    /// Frames whose F0 is final.
    pub fn settled(&self) -> usize {
        self.f0_from + self.f0.len()
    }

    /// Frames that a signal of `n` samples holds whole (Praat's count for its length), or
    /// [`FeatureError::TooShort`](crate::FeatureError::TooShort) as offline when none.
    pub fn frames_in(&self, n: usize) -> Result<usize> {
        super::grid(n, self.analyser.sample_rate(), self.time_step, &self.config).map(|g| g.0)
    }

    /// The first sample still to be read: by a frame still to analyse, or for the peak.
    pub fn needed_from(&self) -> usize {
        let frame = self.analyser.support(self.time(self.analysed)).start;
        frame.min(self.peak_upto)
    }

    /// Analyses every frame whose samples `segment` (the samples from `base` on) holds,
    /// searching the path at every hop.
    pub fn analyse_ready(&mut self, segment: &[f32], base: usize) -> Result<()> {
        let end = base + segment.len();
        let limit = self.frames_in(end).unwrap_or(0);
        while self.analysed < limit && self.analyser.support(self.time(self.analysed)).end <= end {
            self.analyse_next(segment, base)?;
        }
        Ok(())
    }

    /// Ends the signal after `n` samples, which `segment` holds from `base` on: analyses the
    /// frames left (samples past the end read as zeros, as offline), searches the path through
    /// them and makes every frame final.
    pub fn finish(&mut self, segment: &[f32], base: usize, n: usize) -> Result<()> {
        self.analyser.set_signal(n);
        let frames = self.frames_in(n)?;
        while self.analysed < frames {
            self.analyse_next(segment, base)?;
        }
        self.observe_until(segment, base, n);
        self.search(self.analysed);
        Ok(())
    }

    fn analyse_next(&mut self, segment: &[f32], base: usize) -> Result<()> {
        let t = self.time(self.analysed);
        let (mut count, mut local_peak) = (1, 0.0);
        self.analyser.analyse(
            segment,
            base,
            t,
            FrameSlot::new(&mut self.scratch, &mut count, &mut local_peak),
        )?;
        let stride = self.scratch.len();
        self.candidates.extend_from_slice(&self.scratch[..count]);
        let padded = self.candidates.len() + stride - count;
        self.candidates.resize(padded, Candidate::default());
        self.counts.push(count);
        self.local_peaks.push(local_peak);
        self.analysed += 1;
        if self.analysed - self.searched >= self.settling.hop {
            // The peak of exactly the samples the frames so far read, whatever the pieces.
            let end = self.analyser.support(t).end;
            self.observe_until(segment, base, end);
            let open = self.analysed.saturating_sub(self.settling.margin);
            self.search(open);
        }
        Ok(())
    }

    /// Adds samples `peak_upto..end` (those `segment` holds from `base` on) to the peak.
    fn observe_until(&mut self, segment: &[f32], base: usize, end: usize) {
        let end = end.min(base + segment.len());
        if end > self.peak_upto {
            self.peak.push(&segment[self.peak_upto - base..end - base]);
            self.peak_upto = end;
        }
    }

    /// Searches the path over the kept frames and makes final those before `settle_to`.
    fn search(&mut self, settle_to: usize) {
        self.searched = self.analysed;
        let settled = self.settled();
        if settle_to <= settled {
            return;
        }
        let from = settled
            .saturating_sub(self.settling.history)
            .max(self.kept_from);
        let global = self.peak.peak();
        let stride = self.scratch.len();
        self.window.clear(self.analysed - from);
        for i in from..self.analysed {
            let k = i - self.kept_from;
            let list = &self.candidates[k * stride..k * stride + self.counts[k]];
            self.window.push_copy(list, self.local_peaks[k]);
        }
        let f0 = path::best_path(&self.window, global, self.time_step, &self.config);
        self.f0
            .extend_from_slice(&f0[settled - from..settle_to - from]);
        // Candidates no later search reads.
        let keep = settle_to.saturating_sub(self.settling.history);
        if keep > self.kept_from && keep - self.kept_from >= self.counts.len() / 2 {
            let drop = keep - self.kept_from;
            self.candidates.drain(..drop * stride);
            self.counts.drain(..drop);
            self.local_peaks.drain(..drop);
            self.kept_from = keep;
        }
    }

    /// Drops final F0 values before frame `i`.
    pub fn forget_before(&mut self, i: usize) {
        let i = i.min(self.settled());
        if i > self.f0_from && i - self.f0_from >= self.f0.len() / 2 {
            self.f0.drain(..i - self.f0_from);
            self.f0_from = i;
        }
    }

    /// The final frames kept, as a track to sample (Praat's interpolation), lent until
    /// [`give_track`](Self::give_track) returns it.
    pub fn take_track(&mut self) -> PitchTrack {
        PitchTrack {
            t1: self.t1,
            dt: self.time_step,
            first: self.f0_from,
            f0: std::mem::take(&mut self.f0),
        }
    }

    /// Returns the track [`take_track`](Self::take_track) lent.
    pub fn give_track(&mut self, track: PitchTrack) {
        self.f0 = track.f0;
    }
}
