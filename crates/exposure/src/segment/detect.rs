//! Automatic segmentation of a ride into `rest`, `shock` and `ride`, streaming.
//!
//! The detection channel is a weighted acceleration (m/s², normally the seat's, the same
//! samples its [`crate::ExposureMeter`] accumulates), `y[i]` at `i / fs`. With
//! `N = round(τ fs)` ([`crate::window_len`], τ = 1 s), `P = round(shock_pad_s · fs)` and
//! `M = max(1, round(rest_min_s · fs))`:
//!
//! 1. **Quiet.** A *full window* is `N` consecutive samples inside the record; it is quiet
//!    when its r.m.s. `√(Σ y² / N)` is below `rest_rms_m_s2` (strictly). A sample is quiet
//!    when some quiet full window contains it. (This places a rest's borders where the
//!    signal changes, not a window later: a rest reaches into the neighbouring ride only by
//!    the few samples whose energy stays under `N · rest_rms_m_s2²`; a record shorter than
//!    `N` samples has no quiet sample.)
//! 2. **Shock.** A sample is a hit when `|y| > shock_peak_m_s2`. Every sample within `P`
//!    samples of a hit (`[h − P, h + P]`, cut at the record's ends) is shock, so pads that
//!    overlap or touch merge into one shock.
//! 3. **Rest.** A *rest run* is a maximal run of samples each quiet or shock. A run of at
//!    least `M` samples is a rest; its quiet samples outside shocks are labelled `rest`.
//!    Shock samples in it (a bump while standing still) do not break it: they take the
//!    label `shock` and split the rest around them, and the pieces stay `rest` whatever
//!    their length. A shorter run is ride.
//! 4. **Labels.** Shock takes precedence over rest, rest over ride: every sample gets one
//!    label, and maximal runs of one label are the segments, time-ordered, tiling the
//!    record from sample 0 to its end without gap or overlap. A segment from sample `a` to
//!    `b` (exclusive) has `start_s = a / fs`, `end_s = b / fs` (which the membership rule of
//!    [`super`] maps back to exactly `a..b`), its label (`rest`, `shock`, `ride`) and no
//!    tags.
//!
//! # Defaults ([`SegmentSettings`])
//! - `rest_rms_m_s2 = 0.1`: far below the ISO 2631-1 Annex C "not uncomfortable" band
//!   (< 0.315 m/s²) that any ride on a real surface exceeds, and well above the noise floor
//!   of a seat accelerometer on a chair standing still.
//! - `rest_min_s = 5`: five running-r.m.s. windows; the pauses between pushes and the
//!   hesitations of a ride are shorter and stay ride.
//! - `shock_peak_m_s2 = 5`: a crest factor of 10 over a ride at the EU 2002/44/EC action
//!   value (a_w = 0.5 m/s²), beyond the crest factor 9 where ISO 2631-1 §6.2.1 says the
//!   r.m.s. method no longer suffices.
//! - `shock_pad_s = 0.5`: τ/2 either side of the shock, so a shock segment holds the whole
//!   1 s running-r.m.s. window centred on it and its MTVV sees the shock in full.
//!
//! # Delay
//! A sample's label is known once `max(N − 1, P)` later samples are in (its quiet windows,
//! the pads of later hits), plus, inside a rest run still shorter than `M`, until the run
//! reaches `M` samples or ends: at most `D = M − 1 + max(N − 1, P)` samples
//! ([`SegmentDetector::max_delay_samples`]), i.e. `rest_min_s + max(τ, shock_pad_s)`.
//! [`AutoSegmenter`] holds each location's weighted samples for at most that long, then
//! accumulates them into the segment their final label puts them in, so its memory is
//! bounded on a record of any length. Labels, segments and rows do not depend on how the
//! samples are split into blocks.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::{
    Acc, Segment, SegmentError, SegmentRow, ShockAcc, ShockChannel, check_block, check_fs,
    fold_peak, segment_rows,
};
use crate::shock::ShockTrace;
use crate::window_len;

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;

/// Settings of the automatic segmentation (as a settings table: unknown keys refused,
/// missing keys take the defaults listed in the [module documentation](self)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentSettings {
    /// A full 1 s window of the detection channel with an r.m.s. below this is quiet
    /// (m/s², default 0.1).
    pub rest_rms_m_s2: f64,
    /// A run of quiet (or shock) samples at least this long is a rest (s, default 5).
    pub rest_min_s: f64,
    /// A sample with |weighted acceleration| above this is a shock (m/s², default 5).
    pub shock_peak_m_s2: f64,
    /// A shock covers this long before and after each sample above `shock_peak_m_s2`
    /// (s, default 0.5).
    pub shock_pad_s: f64,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        Self {
            rest_rms_m_s2: 0.1,
            rest_min_s: 5.0,
            shock_peak_m_s2: 5.0,
            shock_pad_s: 0.5,
        }
    }
}

impl SegmentSettings {
    /// Checks that every value is a positive finite number.
    ///
    /// # Errors
    /// [`SegmentError::InvalidSetting`] naming the first bad key.
    pub fn check(&self) -> Result<(), SegmentError> {
        let keys = [
            ("rest_rms_m_s2", self.rest_rms_m_s2),
            ("rest_min_s", self.rest_min_s),
            ("shock_peak_m_s2", self.shock_peak_m_s2),
            ("shock_pad_s", self.shock_pad_s),
        ];
        for (key, value) in keys {
            if !(value.is_finite() && value > 0.0) {
                return Err(SegmentError::InvalidSetting {
                    key,
                    value,
                    reason: "must be a positive finite number",
                });
            }
        }
        Ok(())
    }
}

/// The label of an automatic segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutoLabel {
    /// Standing still: quiet for at least `rest_min_s`.
    Rest,
    /// Around a peak above `shock_peak_m_s2`.
    Shock,
    /// Everything else.
    Ride,
}

impl AutoLabel {
    /// The spelling in segment labels: `rest`, `shock`, `ride`.
    pub fn as_str(self) -> &'static str {
        match self {
            AutoLabel::Rest => "rest",
            AutoLabel::Shock => "shock",
            AutoLabel::Ride => "ride",
        }
    }
}

/// A queue of run-length encoded values.
#[derive(Debug, Clone)]
struct Runs<T> {
    q: VecDeque<(T, u64)>,
}

impl<T> Default for Runs<T> {
    fn default() -> Self {
        Self { q: VecDeque::new() }
    }
}

impl<T: Copy + PartialEq> Runs<T> {
    fn push(&mut self, v: T, len: u64) {
        if len == 0 {
            return;
        }
        if let Some(back) = self.q.back_mut()
            && back.0 == v
        {
            back.1 += len;
        } else {
            self.q.push_back((v, len));
        }
    }

    fn front(&self) -> Option<(T, u64)> {
        self.q.front().copied()
    }

    /// Removes `len` samples (at most the front run's) from the front.
    fn consume(&mut self, len: u64) {
        if let Some(front) = self.q.front_mut() {
            front.1 -= len.min(front.1);
            if front.1 == 0 {
                self.q.pop_front();
            }
        }
    }

    fn pop(&mut self) -> Option<(T, u64)> {
        self.q.pop_front()
    }
}

/// The detector's state machine: samples in, final labels out (run-length encoded, in
/// order), as the [module documentation](self) defines them.
#[derive(Debug, Clone)]
struct LabelCore {
    rest_rms_m_s2: f64,
    shock_peak_m_s2: f64,
    n_win: usize,
    rest_min: u64,
    pad: u64,
    /// Samples in.
    n: u64,
    /// Sliding window of y² (the meter's arithmetic: resummed once per wrap).
    window: Vec<f64>,
    win_pos: usize,
    win_sum: f64,
    /// Quiet flags decided for `[cursor, quiet_next)`.
    quiet_next: u64,
    quiet: Runs<bool>,
    /// Latest hit so far.
    last_hit: Option<u64>,
    /// Shock flags decided for `[cursor, shock_next)`.
    shock_next: u64,
    shock: Runs<bool>,
    /// Samples passed to the labelling.
    cursor: u64,
    /// Samples of the current rest run, counted up to `rest_min`.
    run_len: u64,
    /// The current run has reached `rest_min`.
    run_rest: bool,
    /// Shock flags of the current run's samples while it is shorter than `rest_min`.
    pending: Runs<bool>,
    /// Final labels of `[decided − out.len, decided)`.
    out: Runs<AutoLabel>,
    decided: u64,
}

impl LabelCore {
    fn new(settings: &SegmentSettings, fs_hz: f64) -> Result<Self, SegmentError> {
        check_fs(fs_hz)?;
        settings.check()?;
        let n_win = window_len(fs_hz);
        Ok(Self {
            rest_rms_m_s2: settings.rest_rms_m_s2,
            shock_peak_m_s2: settings.shock_peak_m_s2,
            n_win,
            rest_min: ((settings.rest_min_s * fs_hz).round() as u64).max(1),
            pad: (settings.shock_pad_s * fs_hz).round() as u64,
            n: 0,
            window: vec![0.0; n_win],
            win_pos: 0,
            win_sum: 0.0,
            quiet_next: 0,
            quiet: Runs::default(),
            last_hit: None,
            shock_next: 0,
            shock: Runs::default(),
            cursor: 0,
            run_len: 0,
            run_rest: false,
            pending: Runs::default(),
            out: Runs::default(),
            decided: 0,
        })
    }

    fn max_delay_samples(&self) -> u64 {
        self.rest_min - 1 + (self.n_win as u64 - 1).max(self.pad)
    }

    fn push(&mut self, ys: &[f64]) {
        for &y in ys {
            self.step(y);
        }
        self.combine();
    }

    #[inline]
    fn step(&mut self, y: f64) {
        debug_assert!(y.is_finite(), "non-finite detection sample {y}");
        let i = self.n;
        let y2 = y * y;
        self.win_sum += y2 - self.window[self.win_pos];
        self.window[self.win_pos] = y2;
        self.win_pos += 1;
        if self.win_pos == self.window.len() {
            self.win_pos = 0;
            self.win_sum = self.window.iter().sum();
        }
        let n_win = self.n_win as u64;
        if i + 1 >= n_win {
            // The full window [lo, i] is complete.
            let lo = i + 1 - n_win;
            let rms = (self.win_sum.max(0.0) / self.n_win as f64).sqrt();
            if rms < self.rest_rms_m_s2 {
                let from = self.quiet_next.max(lo);
                self.quiet.push(false, from - self.quiet_next);
                self.quiet.push(true, i + 1 - from);
                self.quiet_next = i + 1;
            } else if lo >= self.quiet_next {
                // The last window containing `lo` is loud: `lo` is not quiet.
                self.quiet.push(false, lo + 1 - self.quiet_next);
                self.quiet_next = lo + 1;
            }
        }
        if y.abs() > self.shock_peak_m_s2 {
            self.last_hit = Some(i);
        }
        if i >= self.pad {
            // Every hit that can pad sample `j` is in.
            let j = i - self.pad;
            let pad = self.pad;
            self.shock
                .push(self.last_hit.is_some_and(|h| h + pad >= j), 1);
            self.shock_next = j + 1;
        }
        self.n = i + 1;
    }

    /// Labels the samples whose quiet and shock flags are both decided.
    fn combine(&mut self) {
        let upto = self.quiet_next.min(self.shock_next);
        while self.cursor < upto {
            let (Some((q, lq)), Some((s, ls))) = (self.quiet.front(), self.shock.front()) else {
                break;
            };
            let len = lq.min(ls).min(upto - self.cursor);
            self.quiet.consume(len);
            self.shock.consume(len);
            self.label(q, s, len);
            self.cursor += len;
        }
    }

    fn emit(&mut self, label: AutoLabel, len: u64) {
        self.out.push(label, len);
        self.decided += len;
    }

    /// Labels `len` samples with the same quiet and shock flags.
    fn label(&mut self, quiet: bool, shock: bool, mut len: u64) {
        if !(quiet || shock) {
            self.close_run();
            self.emit(AutoLabel::Ride, len);
            return;
        }
        if !self.run_rest {
            let k = len.min(self.rest_min - self.run_len);
            self.pending.push(shock, k);
            self.run_len += k;
            len -= k;
            if self.run_len < self.rest_min {
                return;
            }
            self.run_rest = true;
            while let Some((s, l)) = self.pending.pop() {
                self.emit(if s { AutoLabel::Shock } else { AutoLabel::Rest }, l);
            }
        }
        self.emit(
            if shock {
                AutoLabel::Shock
            } else {
                AutoLabel::Rest
            },
            len,
        );
    }

    /// Ends the current rest run: if it stayed shorter than `rest_min`, it is ride (and
    /// shock where padded).
    fn close_run(&mut self) {
        while let Some((s, l)) = self.pending.pop() {
            self.emit(if s { AutoLabel::Shock } else { AutoLabel::Ride }, l);
        }
        self.run_len = 0;
        self.run_rest = false;
    }

    /// The record ends: every sample gets its label.
    fn finish(&mut self) {
        let n = self.n;
        // No window or hit is still to come.
        self.quiet.push(false, n - self.quiet_next);
        self.quiet_next = n;
        let until = self
            .last_hit
            .map_or(0, |h| h + self.pad + 1)
            .max(self.shock_next)
            .min(n);
        self.shock.push(true, until - self.shock_next);
        self.shock.push(false, n - until);
        self.shock_next = n;
        self.combine();
        self.close_run();
    }
}

/// Streaming automatic segmentation of a detection channel (see the
/// [module documentation](self) for the rules).
///
/// ```
/// use wheelvib_exposure::segment::{SegmentDetector, SegmentSettings};
/// let fs_hz = 100.0;
/// let mut det = SegmentDetector::new(&SegmentSettings::default(), fs_hz).unwrap();
/// // 10 s still, then 10 s of a 2 m/s² square wave.
/// let y: Vec<f64> = (0..2000)
///     .map(|i| if i < 1000 { 0.0 } else if i % 2 == 0 { 2.0 } else { -2.0 })
///     .collect();
/// det.push(&y);
/// let segs = det.finish();
/// let labels: Vec<&str> = segs.iter().map(|s| s.label.as_str()).collect();
/// assert_eq!(labels, ["rest", "ride"]);
/// assert_eq!(segs[0].end_s, 10.0);
/// ```
#[derive(Debug, Clone)]
pub struct SegmentDetector {
    core: LabelCore,
    fs_hz: f64,
    /// Label, first sample and end of the segment being extended.
    open: Option<(AutoLabel, u64, u64)>,
    finished: Vec<Segment>,
}

impl SegmentDetector {
    /// A detector at `fs_hz`.
    ///
    /// # Errors
    /// [`SegmentError::InvalidSampleRate`] or [`SegmentError::InvalidSetting`].
    pub fn new(settings: &SegmentSettings, fs_hz: f64) -> Result<Self, SegmentError> {
        Ok(Self {
            core: LabelCore::new(settings, fs_hz)?,
            fs_hz,
            open: None,
            finished: Vec::new(),
        })
    }

    /// Feeds the next block of the detection channel (weighted acceleration, m/s²).
    pub fn push(&mut self, weighted_m_s2: &[f64]) {
        self.core.push(weighted_m_s2);
        self.absorb();
    }

    /// Samples pushed so far.
    pub fn sample_count(&self) -> u64 {
        self.core.n
    }

    /// Samples whose label is final.
    pub fn decided_samples(&self) -> u64 {
        self.core.decided
    }

    /// The most samples by which the final labels lag the samples pushed (the `D` of the
    /// [module documentation](self)).
    pub fn max_delay_samples(&self) -> u64 {
        self.core.max_delay_samples()
    }

    fn absorb(&mut self) {
        while let Some((label, len)) = self.core.out.pop() {
            match &mut self.open {
                Some((l, _, end)) if *l == label => *end += len,
                _ => {
                    let start = self.open.map_or(0, |(_, _, end)| end);
                    self.close();
                    self.open = Some((label, start, start + len));
                }
            }
        }
    }

    fn close(&mut self) {
        if let Some((label, first, end)) = self.open.take() {
            self.finished.push(Segment::new(
                label.as_str(),
                first as f64 / self.fs_hz,
                end as f64 / self.fs_hz,
            ));
        }
    }

    /// The segments whose end is known, in time order; each is handed out once.
    pub fn drain_segments(&mut self) -> Vec<Segment> {
        std::mem::take(&mut self.finished)
    }

    /// Ends the record: the remaining segments (the last ends at the record's end).
    /// Segments drained while streaming followed by these tile the record.
    pub fn finish(mut self) -> Vec<Segment> {
        self.core.finish();
        self.absorb();
        self.close();
        self.finished
    }
}

/// The automatic segment being accumulated.
#[derive(Debug, Clone)]
struct OpenSegment {
    label: AutoLabel,
    first: u64,
    end: u64,
    accs: Vec<Acc>,
    peak: Option<f64>,
    shock: ShockAcc,
}

/// Automatic segmentation and per-segment metrics together, streaming: the detector runs
/// on one location's weighted samples, every location's weighted samples wait in a delay
/// line of at most [`AutoSegmenter::max_delay_samples`] until their label is final, then go
/// into the metrics of their segment ([`super::SegmentMeters`]' definitions; the segments
/// tile the record, so none is ever cut at the end).
#[derive(Debug, Clone)]
pub struct AutoSegmenter {
    core: LabelCore,
    locations: Vec<String>,
    detect: usize,
    fs_hz: f64,
    dt_s: f64,
    n_win: usize,
    /// Weighted samples pushed.
    n: u64,
    /// Samples accumulated into segments.
    fed: u64,
    /// Per location, the samples `[fed, n)`.
    buf: Vec<VecDeque<f64>>,
    /// With a peak channel: its values `[fed, n_peak)` and `n_peak`.
    peak: Option<(VecDeque<f64>, u64)>,
    /// With a shock channel: the channel, and its peak and seat values `[fed, n)`.
    shock: Option<(ShockChannel, VecDeque<f64>, VecDeque<f64>)>,
    open: Option<OpenSegment>,
    rows: Vec<SegmentRow>,
}

impl AutoSegmenter {
    /// Segmentation at `fs_hz` on the weighted samples of `detect_location`, with metrics
    /// for every one of `locations` (in the order [`AutoSegmenter::push`] takes them).
    ///
    /// # Errors
    /// [`SegmentError::InvalidSampleRate`], [`SegmentError::InvalidSetting`],
    /// [`SegmentError::NoLocations`] or [`SegmentError::UnknownLocation`].
    pub fn new(
        settings: &SegmentSettings,
        fs_hz: f64,
        locations: &[&str],
        detect_location: &str,
    ) -> Result<Self, SegmentError> {
        let core = LabelCore::new(settings, fs_hz)?;
        if locations.is_empty() {
            return Err(SegmentError::NoLocations);
        }
        let detect = locations
            .iter()
            .position(|l| *l == detect_location)
            .ok_or_else(|| SegmentError::UnknownLocation {
                location: detect_location.to_string(),
                known: locations.join(", "),
            })?;
        Ok(Self {
            core,
            locations: locations.iter().map(|s| s.to_string()).collect(),
            detect,
            fs_hz,
            dt_s: 1.0 / fs_hz,
            n_win: window_len(fs_hz),
            n: 0,
            fed: 0,
            buf: vec![VecDeque::new(); locations.len()],
            peak: None,
            shock: None,
            open: None,
            rows: Vec::new(),
        })
    }

    /// The segmenter with a peak channel fed by [`AutoSegmenter::push_peak`] (rows carry
    /// `peak_strain`); samples then wait for their peak values too.
    #[must_use]
    pub fn with_peak_channel(mut self) -> Self {
        self.peak = Some((VecDeque::new(), 0));
        self
    }

    /// The segmenter with a shock channel on `location`, fed by
    /// [`AutoSegmenter::push_shock`] (as [`super::SegmentMeters::with_shock_channel`]).
    ///
    /// # Errors
    /// [`SegmentError::UnknownLocation`].
    pub fn with_shock_channel(mut self, location: &str) -> Result<Self, SegmentError> {
        let ch = ShockChannel::on(&self.locations, location)?;
        self.shock = Some((ch, VecDeque::new(), VecDeque::new()));
        Ok(self)
    }

    /// Feeds the shock channel (as [`super::SegmentMeters::push_shock`]).
    ///
    /// # Errors
    /// [`SegmentError::NoShockChannel`], [`SegmentError::ShockLengths`],
    /// [`SegmentError::OutOfOrder`] or [`SegmentError::PeakAhead`]; nothing is consumed
    /// then.
    pub fn push_shock(&mut self, trace: &ShockTrace) -> Result<(), SegmentError> {
        let Some((ch, peaks, seat)) = &mut self.shock else {
            return Err(SegmentError::NoShockChannel);
        };
        ch.n = ch.check(trace, self.n)?;
        peaks.extend(&trace.peak_m_s2);
        seat.extend(&trace.seat_abs_m_s2);
        self.feed(false);
        Ok(())
    }

    /// Location names, in order.
    pub fn locations(&self) -> &[String] {
        &self.locations
    }

    /// Weighted samples pushed so far (the next block's `first_index`).
    pub fn sample_count(&self) -> u64 {
        self.n
    }

    /// Samples per location held in the delay line now.
    pub fn buffered_samples(&self) -> u64 {
        self.n - self.fed
    }

    /// The most samples the delay line holds per location, when the peak channel (if any)
    /// keeps up ([`SegmentDetector::max_delay_samples`]).
    pub fn max_delay_samples(&self) -> u64 {
        self.core.max_delay_samples()
    }

    /// Feeds one block of every location's weighted samples from absolute sample
    /// `first_index` (as [`super::SegmentMeters::push`]).
    ///
    /// # Errors
    /// [`SegmentError::LocationCount`], [`SegmentError::LengthMismatch`] or
    /// [`SegmentError::OutOfOrder`]; nothing is consumed then.
    pub fn push(&mut self, first_index: u64, weighted: &[&[f64]]) -> Result<(), SegmentError> {
        let len = check_block(&self.locations, weighted)?;
        if first_index != self.n {
            return Err(SegmentError::OutOfOrder {
                what: "weighted",
                expected: self.n,
                got: first_index,
            });
        }
        self.core.push(weighted[self.detect]);
        for (b, w) in self.buf.iter_mut().zip(weighted) {
            b.extend(w.iter());
        }
        self.n += len as u64;
        self.feed(false);
        Ok(())
    }

    /// Feeds the peak channel from absolute sample `first_index` (as
    /// [`super::SegmentMeters::push_peak`]).
    ///
    /// # Errors
    /// [`SegmentError::NoPeakChannel`], [`SegmentError::OutOfOrder`] or
    /// [`SegmentError::PeakAhead`]; nothing is consumed then.
    pub fn push_peak(&mut self, first_index: u64, values: &[f64]) -> Result<(), SegmentError> {
        let Some((buf, n_peak)) = &mut self.peak else {
            return Err(SegmentError::NoPeakChannel);
        };
        if first_index != *n_peak {
            return Err(SegmentError::OutOfOrder {
                what: "peak",
                expected: *n_peak,
                got: first_index,
            });
        }
        let end = first_index + values.len() as u64;
        if end > self.n {
            return Err(SegmentError::PeakAhead {
                end,
                weighted: self.n,
            });
        }
        buf.extend(values);
        *n_peak = end;
        self.feed(false);
        Ok(())
    }

    /// Accumulates the samples whose label is final (and, with a peak channel, whose peak
    /// value is in; at the end, all of them).
    fn feed(&mut self, at_end: bool) {
        let mut limit = self.core.decided;
        if let Some((_, n_peak)) = &self.peak
            && !at_end
        {
            limit = limit.min(*n_peak);
        }
        if let Some((ch, _, _)) = &self.shock
            && !at_end
        {
            limit = limit.min(ch.n);
        }
        while self.fed < limit {
            let Some((label, len)) = self.core.out.front() else {
                break;
            };
            let take = len.min(limit - self.fed);
            self.core.out.consume(take);
            self.feed_run(label, take);
        }
    }

    fn feed_run(&mut self, label: AutoLabel, len: u64) {
        if self.open.as_ref().is_none_or(|o| o.label != label) {
            self.close();
            self.open = Some(OpenSegment {
                label,
                first: self.fed,
                end: self.fed,
                accs: vec![Acc::new(self.n_win); self.locations.len()],
                peak: None,
                shock: ShockAcc::default(),
            });
        }
        let Some(open) = &mut self.open else {
            return;
        };
        let len_us = len as usize;
        for (acc, b) in open.accs.iter_mut().zip(&mut self.buf) {
            let (front, back) = b.as_slices();
            let k = len_us.min(front.len());
            acc.push(&front[..k]);
            acc.push(&back[..len_us - k]);
            b.drain(..len_us);
        }
        if let Some((buf, _)) = &mut self.peak {
            let m = len_us.min(buf.len());
            let (front, back) = buf.as_slices();
            let k = m.min(front.len());
            open.peak = fold_peak(fold_peak(open.peak, &front[..k]), &back[..m - k]);
            buf.drain(..m);
        }
        if let Some((_, peaks, seat)) = &mut self.shock {
            let m = len_us.min(peaks.len()).min(seat.len());
            let (pf, pb) = peaks.as_slices();
            let (sf, sb) = seat.as_slices();
            // The two queues hold the same samples, though not split alike.
            let p: Vec<f64> = pf.iter().chain(pb).take(m).copied().collect();
            let v: Vec<f64> = sf.iter().chain(sb).take(m).copied().collect();
            open.shock.push(&p, &v);
            peaks.drain(..m);
            seat.drain(..m);
        }
        open.end += len;
        self.fed += len;
    }

    fn close(&mut self) {
        if let Some(open) = self.open.take() {
            let seg = Segment::new(
                open.label.as_str(),
                open.first as f64 / self.fs_hz,
                open.end as f64 / self.fs_hz,
            );
            self.rows.extend(segment_rows(
                &seg,
                (seg.end_s, false),
                &self.locations,
                &open.accs,
                open.peak,
                self.shock
                    .as_ref()
                    .map(|(ch, _, _)| (ch.location, &open.shock)),
                self.dt_s,
            ));
        }
    }

    /// The rows of the segments finished so far, in segment then location order; each row
    /// is handed out once.
    pub fn drain_finished(&mut self) -> Vec<SegmentRow> {
        std::mem::take(&mut self.rows)
    }

    /// Ends the record: labels the samples still in the delay line and returns every row
    /// not yet drained (the last segment's included).
    pub fn finish(mut self) -> Vec<SegmentRow> {
        self.core.finish();
        self.feed(true);
        self.close();
        self.rows
    }
}
