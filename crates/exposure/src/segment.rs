//! Exposure metrics per segment of a ride (surface, obstacle, rest), streaming.
//!
//! A field-trial review cuts a record into segments. The weighting filters run over the
//! **whole** record and are never restarted (a segment's first samples carry the filter's
//! memory of what came before, as they did on the ride); only the integration of the
//! metrics restarts at a segment's start. [`SegmentMeters`] takes the weighted samples of
//! every location block by block (the same values each location's [`crate::ExposureMeter`]
//! accumulates) and yields one [`SegmentRow`] per segment and location. [`detect`] finds
//! `rest`, `shock` and `ride` segments automatically ([`AutoSegmenter`]).
//!
//! # Definitions
//!
//! - **Sample membership.** Sample `i` (from 0, the record's first sample) lies at
//!   `i / fs`. A [`Segment`] covers the samples with `start_s ≤ i / fs < end_s`: its first
//!   sample is the smallest `i` with `i ≥ start_s · fs`, its end (exclusive) the smallest
//!   `i` with `i ≥ end_s · fs`. A border `x = t · fs` within `max(1e-6, 16 ε |x|)` samples of
//!   a whole number `k` (ε the `f64` machine epsilon) counts as exactly `k`, so that a border
//!   written in decimal seconds (`0.3`, or `0.1 + 0.2`) at 1 kHz lands on sample 300 and not
//!   on 301; [`Segment::sample_range`] applies the rule. Segments may overlap, leave gaps
//!   and be given in any order.
//! - **Order.** Segments are kept in the order of their first sample, ties in the order
//!   given; rows come in that segment order, then in location order.
//! - **Metrics** of a segment of `n` samples `y` (m/s², weighted), `Δt = 1 / fs`, as
//!   [`crate::ExposureMeter`] computes them over the same samples (bit for bit):
//!   `a_w = √(Σ y² / n)`; `VDV = (Σ y⁴ Δt)^¼`; `energy = Σ y² Δt` (= `a_w² T`, m²/s³, so
//!   energies of segments that tile a record add up to the record's); `peak = max |y|`;
//!   `crest factor = peak / a_w` (0 when `a_w` is 0); `duration = n Δt`.
//! - **MTVV restarts** at the segment's start: it is the maximum of the linear running
//!   r.m.s. (τ = 1 s, window `N = round(τ fs)` samples, [`crate::window_len`]) whose
//!   integration begins at the segment's first sample, the samples before it counting as
//!   zero. A segment shorter than τ therefore reports `√(Σ y² / N)`, below its `a_w`.
//! - **Peak channel.** With [`SegmentMeters::with_peak_channel`] an unweighted channel (e.g.
//!   the abdomen–pelvis strain) is fed by [`SegmentMeters::push_peak`] and every row of a
//!   segment carries `peak_strain = max |value|` over the segment's samples; `None` without
//!   a peak channel or for a segment none of whose samples got a value.
//! - **Empty segment** (no sample in range, e.g. `start_s == end_s`, or both borders between
//!   the same two samples): `sample_count` 0, `duration_s` 0 and every metric 0 (as an empty
//!   [`crate::ExposureMeter`]), `peak_strain` `None`; never NaN.
//! - **Cut at the end.** A segment whose end lies past the record's last sample is cut at
//!   the record's end when [`SegmentMeters::finish`] is called: its rows cover the samples
//!   up to the end, carry `end_s` = the record's end `n_record / fs` (or `start_s` if that
//!   is later) and `cut_at_end: true`, so the caller can say so. A segment ending exactly at
//!   the record's end is not cut.
//!
//! # Streaming
//! Segments are sorted by their first sample; a segment becomes active when the samples
//! reach its start and is finished (its rows built, its buffers freed) once they pass its
//! end. A block touching no segment costs a comparison, whatever its length. The state is a
//! τ-long window per active segment and location; [`SegmentMeters::drain_finished`] hands
//! out rows as soon as the segment and every earlier one is finished, so an hours-long
//! record with many segments keeps little. Block sizes never change a result: every sample
//! is added in order, alone.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::alarm::SpinalRow;
use crate::shock::{APPLIES_ABOVE_M_S2, DZ_FACTOR, ShockTrace};
use crate::window_len;

pub mod detect;

pub use detect::{AutoLabel, AutoSegmenter, SegmentDetector, SegmentSettings};

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;

/// Errors of segment metrics and automatic segmentation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentError {
    /// The sampling rate is not a positive finite number.
    #[error("sampling rate {0} Hz is not a positive finite number")]
    InvalidSampleRate(f64),
    /// A segment's borders are not usable.
    #[error("segment {label:?} from {start_s} s to {end_s} s: {reason}")]
    BadSegment {
        /// The segment's label.
        label: String,
        /// Start given (s).
        start_s: f64,
        /// End given (s).
        end_s: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// A segmentation setting is out of range.
    #[error("segmentation setting {key} = {value}: {reason}")]
    InvalidSetting {
        /// Key as in the settings file.
        key: &'static str,
        /// Value given.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// No location to meter.
    #[error("segment metrics need at least one location")]
    NoLocations,
    /// The detection location is not among the locations.
    #[error("segmentation location {location:?} is not among the locations ({known})")]
    UnknownLocation {
        /// Name given.
        location: String,
        /// The locations, comma separated.
        known: String,
    },
    /// Wrong number of weighted channels for the locations.
    #[error("expected weighted samples for {expected} locations, got {got}")]
    LocationCount {
        /// Locations the meters were built with.
        expected: usize,
        /// Channels given.
        got: usize,
    },
    /// The channels of one block differ in length.
    #[error("location {location}: expected {expected} samples in the block, got {got}")]
    LengthMismatch {
        /// The location whose block differs from the first location's.
        location: String,
        /// Length of the first location's block.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A block does not start where the previous one ended.
    #[error("{what} block starts at sample {got}, expected sample {expected}")]
    OutOfOrder {
        /// `weighted` or `peak`.
        what: &'static str,
        /// The next sample index expected.
        expected: u64,
        /// The block's first index.
        got: u64,
    },
    /// The peak channel ran ahead of the weighted samples.
    #[error(
        "peak block up to sample {end} runs ahead of the weighted samples ({weighted} pushed): \
         push the weighted block first"
    )]
    PeakAhead {
        /// End (exclusive) of the peak block.
        end: u64,
        /// Weighted samples pushed so far.
        weighted: u64,
    },
    /// `push_peak` without [`SegmentMeters::with_peak_channel`].
    #[error("peak values pushed, but the meters were built without a peak channel")]
    NoPeakChannel,
    /// `push_shock` without [`SegmentMeters::with_shock_channel`].
    #[error("a shock trace pushed, but the meters were built without a shock channel")]
    NoShockChannel,
    /// The shock trace's two channels differ in length.
    #[error("shock trace with {peaks} peak values and {seat} seat values")]
    ShockLengths {
        /// Peak values given.
        peaks: usize,
        /// Seat values given.
        seat: usize,
    },
}

impl SegmentError {
    /// True when the user's segments, settings or location names are at fault; false for a
    /// caller's misuse of the streaming API (counts, lengths, order).
    pub fn is_bad_input(&self) -> bool {
        match self {
            SegmentError::InvalidSampleRate(_)
            | SegmentError::BadSegment { .. }
            | SegmentError::InvalidSetting { .. }
            | SegmentError::NoLocations
            | SegmentError::UnknownLocation { .. } => true,
            SegmentError::LocationCount { .. }
            | SegmentError::LengthMismatch { .. }
            | SegmentError::OutOfOrder { .. }
            | SegmentError::PeakAhead { .. }
            | SegmentError::NoPeakChannel
            | SegmentError::NoShockChannel
            | SegmentError::ShockLengths { .. } => false,
        }
    }
}

/// One segment of a record: a label, its borders and free-form tags (surface, obstacle,
/// ...). Times are seconds from the record's first sample; membership is defined in the
/// [module documentation](self).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Name of the segment (`gravel`, `kerb_3`, `rest`, ...).
    pub label: String,
    /// Start (s): the first sample covered is the first at or after it.
    pub start_s: f64,
    /// End (s, exclusive): the last sample covered is the last before it.
    pub end_s: f64,
    /// `(key, value)` pairs carried to the segment's rows unchanged.
    #[serde(default)]
    pub tags: Vec<(String, String)>,
}

impl Segment {
    /// A segment without tags.
    pub fn new(label: impl Into<String>, start_s: f64, end_s: f64) -> Self {
        Self {
            label: label.into(),
            start_s,
            end_s,
            tags: Vec::new(),
        }
    }

    /// The segment with one more tag.
    #[must_use]
    pub fn with_tag(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.tags.push((key.into(), value.into()));
        self
    }

    /// The sample indices covered at `fs_hz`, `first..end` (empty for an empty segment), by
    /// the rounding rule of the [module documentation](self). Not cut at any record's end.
    pub fn sample_range(&self, fs_hz: f64) -> Range<u64> {
        let first = border_sample(self.start_s, fs_hz);
        let end = border_sample(self.end_s, fs_hz).max(first);
        first..end
    }

    /// Checks the borders: finite, `start_s ≥ 0`, `end_s ≥ start_s`.
    ///
    /// # Errors
    /// [`SegmentError::BadSegment`] naming the segment.
    pub fn check(&self) -> Result<(), SegmentError> {
        let bad = |reason| SegmentError::BadSegment {
            label: self.label.clone(),
            start_s: self.start_s,
            end_s: self.end_s,
            reason,
        };
        if !(self.start_s.is_finite() && self.end_s.is_finite()) {
            return Err(bad("the start and the end must be finite numbers"));
        }
        if self.start_s < 0.0 {
            return Err(bad(
                "the start must not be before the record's first sample (0 s)",
            ));
        }
        if self.end_s < self.start_s {
            return Err(bad("the end must not be before the start"));
        }
        Ok(())
    }
}

/// The smallest sample index `i` with `i ≥ t_s · fs_hz`, a border within
/// `max(1e-6, 16 ε |x|)` samples of a whole number counting as that number; 0 for a
/// negative time.
fn border_sample(t_s: f64, fs_hz: f64) -> u64 {
    let x = t_s * fs_hz;
    let whole = x.round();
    let tol = (16.0 * f64::EPSILON * x.abs()).max(1e-6);
    let k = if (x - whole).abs() <= tol {
        whole
    } else {
        x.ceil()
    };
    if k > 0.0 { k as u64 } else { 0 }
}

/// The columns of the `segments` table before its tag columns, in order: the fields of
/// [`SegmentRow`] but its tags (the sink writes them, the analytics read them back, an
/// events file may not name a tag after one).
pub const SEGMENT_COLUMNS: [&str; 20] = [
    "label",
    "start_s",
    "end_s",
    "duration_s",
    "location",
    "sample_count",
    "aw_m_s2",
    "mtvv_m_s2",
    "vdv_m_s1_75",
    "crest_factor",
    "peak_m_s2",
    "energy_m2_s3",
    "peak_strain",
    "cut_at_end",
    "dz_m_s2",
    "dzd_m_s2",
    "sd_mpa",
    "r_factor",
    "p_injury",
    "iso2631_5_applies",
];

/// One segment's exposure at one location (a row of a per-segment table).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SegmentRow {
    /// The segment's label.
    pub label: String,
    /// The segment's start as given (s).
    pub start_s: f64,
    /// The segment's end as given, or the record's end for a segment cut there (s).
    pub end_s: f64,
    /// Duration of the samples covered, `sample_count / fs` (s).
    pub duration_s: f64,
    /// Mass name (`seat`, `pelvis`, `head`, ...).
    pub location: String,
    /// The segment's tags.
    #[serde(default)]
    pub tags: Vec<(String, String)>,
    /// Samples covered.
    pub sample_count: u64,
    /// Weighted r.m.s. acceleration a_w over the segment (m/s²).
    pub aw_m_s2: f64,
    /// Maximum transient vibration value, τ = 1 s, integration restarted at the segment's
    /// start (m/s²).
    pub mtvv_m_s2: f64,
    /// Vibration dose value of the segment (m/s^1.75).
    pub vdv_m_s1_75: f64,
    /// Crest factor peak |a_w| / a_w (0 when a_w is 0).
    pub crest_factor: f64,
    /// Peak |a_w| (m/s²).
    pub peak_m_s2: f64,
    /// `∫ a_w² dt = a_w² T` over the segment (m²/s³).
    pub energy_m2_s3: f64,
    /// Peak |value| of the peak channel (e.g. abdomen–pelvis strain) over the segment;
    /// `None` without a peak channel or value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_strain: Option<f64>,
    /// The segment reached past the record's last sample and was cut at its end.
    #[serde(default)]
    pub cut_at_end: bool,
    /// ISO 2631-5 over the segment, on the shock channel's location
    /// ([`SegmentMeters::with_shock_channel`]): `Dz` of the peaks inside it and `applies`
    /// from its conditioned seat values; `Dzd` (NaN here) and what follows from it are for
    /// the caller to fill with [`crate::shock::spinal_row`] over `duration_s`. `None` on
    /// other locations or without a shock channel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spinal: Option<SpinalRow>,
}

/// One segment's sums of the shock channel: `Σ Az⁶` of the peaks inside it (in sample
/// order, from 0, as [`crate::shock::SpinalDoseMeter`] sums the record's) and the largest
/// conditioned seat magnitude.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct ShockAcc {
    sum6: f64,
    max_seat: f64,
}

impl ShockAcc {
    #[inline]
    pub(crate) fn push(&mut self, peaks: &[f64], seat_abs: &[f64]) {
        for &p in peaks {
            if p > 0.0 {
                self.sum6 += p.powi(6);
            }
        }
        for &v in seat_abs {
            self.max_seat = larger(self.max_seat, v);
        }
    }

    pub(crate) fn row(&self) -> SpinalRow {
        SpinalRow {
            dz_m_s2: DZ_FACTOR * self.sum6.powf(1.0 / 6.0),
            dzd_m_s2: f64::NAN,
            applies: self.max_seat > APPLIES_ABOVE_M_S2,
            ..SpinalRow::default()
        }
    }
}

/// The shock channel of a set of meters: its location and the trace samples pushed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ShockChannel {
    pub(crate) location: usize,
    pub(crate) n: u64,
}

impl ShockChannel {
    /// The channel on `location` of `locations`.
    pub(crate) fn on(locations: &[String], location: &str) -> Result<Self, SegmentError> {
        let k = locations
            .iter()
            .position(|l| l == location)
            .ok_or_else(|| SegmentError::UnknownLocation {
                location: location.to_string(),
                known: locations.join(", "),
            })?;
        Ok(Self { location: k, n: 0 })
    }

    /// Checks a trace against the samples pushed so far (`weighted` of them); returns its
    /// end.
    pub(crate) fn check(&self, trace: &ShockTrace, weighted: u64) -> Result<u64, SegmentError> {
        let (peaks, seat) = (trace.peak_m_s2.len(), trace.seat_abs_m_s2.len());
        if peaks != seat {
            return Err(SegmentError::ShockLengths { peaks, seat });
        }
        if trace.first != self.n {
            return Err(SegmentError::OutOfOrder {
                what: "shock",
                expected: self.n,
                got: trace.first,
            });
        }
        let end = trace.first + peaks as u64;
        if end > weighted {
            return Err(SegmentError::PeakAhead { end, weighted });
        }
        Ok(end)
    }
}

/// The larger of `m` and `v` (as the meter's running maxima: values are never NaN).
#[inline(always)]
fn larger(m: f64, v: f64) -> f64 {
    if v > m { v } else { m }
}

/// The running sums of one segment at one location: the arithmetic of
/// [`crate::ExposureMeter`] without the filter and the exponential r.m.s., so that a
/// segment's metrics are the meter's over the same samples, bit for bit.
#[derive(Debug, Clone)]
pub(crate) struct Acc {
    n: u64,
    sum2: f64,
    sum4: f64,
    peak: f64,
    window: Vec<f64>,
    win_pos: usize,
    win_sum: f64,
    max_win_sum: f64,
}

impl Acc {
    pub(crate) fn new(n_win: usize) -> Self {
        Self {
            n: 0,
            sum2: 0.0,
            sum4: 0.0,
            peak: 0.0,
            window: vec![0.0; n_win.max(1)],
            win_pos: 0,
            win_sum: 0.0,
            max_win_sum: 0.0,
        }
    }

    /// Adds weighted samples in order.
    #[inline]
    pub(crate) fn push(&mut self, ys: &[f64]) {
        let (mut n, mut sum2, mut sum4, mut peak) = (self.n, self.sum2, self.sum4, self.peak);
        let (mut win_pos, mut win_sum, mut max_win_sum) =
            (self.win_pos, self.win_sum, self.max_win_sum);
        let window = &mut self.window[..];
        for &y in ys {
            debug_assert!(y.is_finite(), "non-finite weighted sample {y}");
            let y2 = y * y;
            n += 1;
            sum2 += y2;
            sum4 += y2 * y2;
            peak = larger(peak, y.abs());
            win_sum += y2 - window[win_pos];
            window[win_pos] = y2;
            win_pos += 1;
            if win_pos == window.len() {
                win_pos = 0;
                win_sum = window.iter().sum();
            }
            max_win_sum = larger(max_win_sum, win_sum);
        }
        (self.n, self.sum2, self.sum4, self.peak) = (n, sum2, sum4, peak);
        (self.win_pos, self.win_sum, self.max_win_sum) = (win_pos, win_sum, max_win_sum);
    }

    /// The row of these sums (label, borders and location set by the caller).
    pub(crate) fn row(&self, dt_s: f64) -> SegmentRow {
        let aw = if self.n == 0 {
            0.0
        } else {
            (self.sum2 / self.n as f64).sqrt()
        };
        SegmentRow {
            duration_s: self.n as f64 * dt_s,
            sample_count: self.n,
            aw_m_s2: aw,
            mtvv_m_s2: (self.max_win_sum.max(0.0) / self.window.len() as f64).sqrt(),
            vdv_m_s1_75: (self.sum4 * dt_s).powf(0.25),
            crest_factor: if aw > 0.0 { self.peak / aw } else { 0.0 },
            peak_m_s2: self.peak,
            energy_m2_s3: self.sum2 * dt_s,
            ..SegmentRow::default()
        }
    }
}

/// The max |value| of `values` folded into `peak`.
pub(crate) fn fold_peak(peak: Option<f64>, values: &[f64]) -> Option<f64> {
    values.iter().fold(peak, |m, v| {
        debug_assert!(v.is_finite(), "non-finite peak-channel value {v}");
        Some(larger(m.unwrap_or(0.0), v.abs()))
    })
}

/// The rows of one segment, one per location: `end` is its end (s) and whether the record
/// cut it there.
pub(crate) fn segment_rows(
    seg: &Segment,
    (end_s, cut_at_end): (f64, bool),
    locations: &[String],
    accs: &[Acc],
    peak: Option<f64>,
    shock: Option<(usize, &ShockAcc)>,
    dt_s: f64,
) -> Vec<SegmentRow> {
    locations
        .iter()
        .zip(accs)
        .enumerate()
        .map(|(k, (loc, acc))| SegmentRow {
            label: seg.label.clone(),
            start_s: seg.start_s,
            end_s,
            location: loc.clone(),
            tags: seg.tags.clone(),
            peak_strain: peak,
            cut_at_end,
            spinal: shock.filter(|(at, _)| *at == k).map(|(_, s)| s.row()),
            ..acc.row(dt_s)
        })
        .collect()
}

/// Checks a sampling rate.
pub(crate) fn check_fs(fs_hz: f64) -> Result<(), SegmentError> {
    if fs_hz.is_finite() && fs_hz > 0.0 {
        Ok(())
    } else {
        Err(SegmentError::InvalidSampleRate(fs_hz))
    }
}

/// Checks one block: a channel per location, all of one length; returns that length.
pub(crate) fn check_block(
    locations: &[String],
    weighted: &[&[f64]],
) -> Result<usize, SegmentError> {
    if weighted.len() != locations.len() {
        return Err(SegmentError::LocationCount {
            expected: locations.len(),
            got: weighted.len(),
        });
    }
    let len = weighted.first().map_or(0, |w| w.len());
    for (loc, w) in locations.iter().zip(weighted) {
        if w.len() != len {
            return Err(SegmentError::LengthMismatch {
                location: loc.clone(),
                expected: len,
                got: w.len(),
            });
        }
    }
    Ok(len)
}

/// A segment with its sample range.
#[derive(Debug, Clone)]
struct Planned {
    seg: Segment,
    first: u64,
    end: u64,
}

/// A segment being accumulated.
#[derive(Debug, Clone)]
struct Active {
    /// Index into the planned segments.
    plan: usize,
    /// Per location.
    accs: Vec<Acc>,
    peak: Option<f64>,
    shock: ShockAcc,
}

/// Per-segment exposure of every location of a record, fed block by block with the
/// weighted samples (see the [module documentation](self) for every definition).
///
/// ```
/// use wheelvib_exposure::segment::{Segment, SegmentMeters};
/// let fs_hz = 100.0;
/// let segments = vec![Segment::new("gravel", 0.0, 2.0), Segment::new("kerb", 1.5, 2.5)];
/// let mut meters = SegmentMeters::new(segments, fs_hz, &["seat", "head"]).unwrap();
/// let seat = vec![1.0; 300];
/// let head = vec![0.5; 300];
/// meters.push(0, &[&seat, &head]).unwrap();
/// let rows = meters.finish();
/// assert_eq!(rows.len(), 4); // gravel seat, gravel head, kerb seat, kerb head
/// assert_eq!(rows[0].sample_count, 200);
/// assert_eq!(rows[1].aw_m_s2, 0.5);
/// ```
#[derive(Debug, Clone)]
pub struct SegmentMeters {
    locations: Vec<String>,
    fs_hz: f64,
    dt_s: f64,
    n_win: usize,
    /// Sorted by first sample (stable).
    plans: Vec<Planned>,
    /// Planned segments not yet active: `plans[next..]`.
    next: usize,
    active: Vec<Active>,
    /// Finished rows by planned segment, until handed out.
    done: Vec<Option<Vec<SegmentRow>>>,
    /// Planned segments whose rows were handed out: `plans[..emitted]`.
    emitted: usize,
    /// Weighted samples pushed.
    n: u64,
    /// Peak-channel values pushed, with a peak channel.
    n_peak: Option<u64>,
    /// With a shock channel: its location and the trace samples pushed.
    shock: Option<ShockChannel>,
}

impl SegmentMeters {
    /// Meters for `segments` (any order, overlapping or not) at `fs_hz` for `locations`
    /// (in the order [`SegmentMeters::push`] takes their samples).
    ///
    /// # Errors
    /// [`SegmentError::InvalidSampleRate`], [`SegmentError::NoLocations`], or
    /// [`SegmentError::BadSegment`] for the first segment [`Segment::check`] refuses.
    pub fn new(
        segments: Vec<Segment>,
        fs_hz: f64,
        locations: &[&str],
    ) -> Result<Self, SegmentError> {
        check_fs(fs_hz)?;
        if locations.is_empty() {
            return Err(SegmentError::NoLocations);
        }
        let mut plans = Vec::with_capacity(segments.len());
        for seg in segments {
            seg.check()?;
            let r = seg.sample_range(fs_hz);
            plans.push(Planned {
                seg,
                first: r.start,
                end: r.end,
            });
        }
        plans.sort_by_key(|p| p.first);
        let done = vec![None; plans.len()];
        Ok(Self {
            locations: locations.iter().map(|s| s.to_string()).collect(),
            fs_hz,
            dt_s: 1.0 / fs_hz,
            n_win: window_len(fs_hz),
            plans,
            next: 0,
            active: Vec::new(),
            done,
            emitted: 0,
            n: 0,
            n_peak: None,
            shock: None,
        })
    }

    /// The meters with a peak channel, fed by [`SegmentMeters::push_peak`]: a segment is
    /// then finished only once both its weighted samples and its peak values are in.
    #[must_use]
    pub fn with_peak_channel(mut self) -> Self {
        self.n_peak = Some(0);
        self
    }

    /// The meters taking their first block at sample `first_index` instead of 0, for
    /// segments that all start there or later (a segment opened while the record streams,
    /// as a distance segment is): the samples before it are nobody's.
    #[must_use]
    pub fn starting_at(mut self, first_index: u64) -> Self {
        self.n = first_index;
        if self.n_peak.is_some() {
            self.n_peak = Some(first_index);
        }
        if let Some(c) = self.shock.as_mut() {
            c.n = first_index;
        }
        self
    }

    /// The meters with a shock channel on `location` (the seat's vertical acceleration),
    /// fed by [`SegmentMeters::push_shock`] with the trace of a
    /// [`crate::shock::SpinalDoseMeter`] over the whole record: that location's rows then
    /// carry the segment's ISO 2631-5 dose ([`SegmentRow::spinal`]), and a segment is
    /// finished only once the trace has passed its end. Call before
    /// [`SegmentMeters::starting_at`].
    ///
    /// # Errors
    /// [`SegmentError::UnknownLocation`].
    pub fn with_shock_channel(mut self, location: &str) -> Result<Self, SegmentError> {
        self.shock = Some(ShockChannel::on(&self.locations, location)?);
        Ok(self)
    }

    /// Feeds the shock channel: the next piece of the dose meter's trace
    /// ([`crate::shock::SpinalDoseMeter::take_trace`]); it may lag the weighted samples but
    /// not run ahead of them. A peak counts in the segments holding the sample where it
    /// lies.
    ///
    /// # Errors
    /// [`SegmentError::NoShockChannel`], [`SegmentError::ShockLengths`],
    /// [`SegmentError::OutOfOrder`] or [`SegmentError::PeakAhead`]; nothing is consumed
    /// then.
    pub fn push_shock(&mut self, trace: &ShockTrace) -> Result<(), SegmentError> {
        let Some(ch) = self.shock else {
            return Err(SegmentError::NoShockChannel);
        };
        let b = ch.check(trace, self.n)?;
        let a = trace.first;
        for act in &mut self.active {
            let p = &self.plans[act.plan];
            let (lo, hi) = (p.first.max(a), p.end.min(b));
            if lo < hi {
                let r = (lo - a) as usize..(hi - a) as usize;
                act.shock
                    .push(&trace.peak_m_s2[r.clone()], &trace.seat_abs_m_s2[r]);
            }
        }
        self.shock = Some(ShockChannel { n: b, ..ch });
        self.retire(false);
        Ok(())
    }

    /// Ends every segment not yet finished at sample `end` (at the latest; never before
    /// the samples already pushed), without cutting it: a segment whose end is decided
    /// while the record streams (a distance segment) then finishes once its lagging
    /// channels (peak, shock) have reached `end`, with its `end_s` at `end / fs` when that
    /// is earlier than the one given.
    pub fn end_at(&mut self, end: u64) {
        let end = end.max(self.n);
        for (p, done) in self.plans.iter_mut().zip(&self.done).skip(self.emitted) {
            if done.is_none() && p.end > end {
                p.end = end.max(p.first);
                p.seg.end_s = p.seg.start_s.max(end as f64 / self.fs_hz);
            }
        }
        self.retire(false);
    }

    /// The segments in segment order (by first sample, ties as given).
    pub fn segments(&self) -> impl Iterator<Item = &Segment> {
        self.plans.iter().map(|p| &p.seg)
    }

    /// Location names, in order.
    pub fn locations(&self) -> &[String] {
        &self.locations
    }

    /// Sampling rate (Hz).
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// Weighted samples pushed so far (the next block's `first_index`).
    pub fn sample_count(&self) -> u64 {
        self.n
    }

    /// Feeds one block: `weighted[k]` holds location `k`'s weighted samples (m/s²) from
    /// absolute sample `first_index`, the weighting filter having run over the whole record
    /// from its first sample. Blocks follow each other without gap or overlap; any length,
    /// 0 included.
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
        let (a, b) = (first_index, first_index + len as u64);
        while self.next < self.plans.len() && self.plans[self.next].first < b {
            self.active.push(Active {
                plan: self.next,
                accs: vec![Acc::new(self.n_win); self.locations.len()],
                peak: None,
                shock: ShockAcc::default(),
            });
            self.next += 1;
        }
        for act in &mut self.active {
            let p = &self.plans[act.plan];
            let (lo, hi) = (p.first.max(a), p.end.min(b));
            if lo < hi {
                let range = (lo - a) as usize..(hi - a) as usize;
                for (acc, w) in act.accs.iter_mut().zip(weighted) {
                    acc.push(&w[range.clone()]);
                }
            }
        }
        self.n = b;
        self.retire(false);
        Ok(())
    }

    /// Feeds the peak channel's values (e.g. abdomen–pelvis strain) from absolute sample
    /// `first_index`; blocks follow each other without gap and may not run ahead of the
    /// weighted samples already pushed (push a block's weighted samples first).
    ///
    /// # Errors
    /// [`SegmentError::NoPeakChannel`], [`SegmentError::OutOfOrder`] or
    /// [`SegmentError::PeakAhead`]; nothing is consumed then.
    pub fn push_peak(&mut self, first_index: u64, values: &[f64]) -> Result<(), SegmentError> {
        let Some(n_peak) = self.n_peak else {
            return Err(SegmentError::NoPeakChannel);
        };
        if first_index != n_peak {
            return Err(SegmentError::OutOfOrder {
                what: "peak",
                expected: n_peak,
                got: first_index,
            });
        }
        let (a, b) = (first_index, first_index + values.len() as u64);
        if b > self.n {
            return Err(SegmentError::PeakAhead {
                end: b,
                weighted: self.n,
            });
        }
        // Every segment starting before `b` is active: the weighted samples reached `b`.
        for act in &mut self.active {
            let p = &self.plans[act.plan];
            let (lo, hi) = (p.first.max(a), p.end.min(b));
            if lo < hi {
                act.peak = fold_peak(act.peak, &values[(lo - a) as usize..(hi - a) as usize]);
            }
        }
        self.n_peak = Some(b);
        self.retire(false);
        Ok(())
    }

    /// Builds the rows of the active segments that are finished (all of them at the
    /// record's end).
    fn retire(&mut self, at_end: bool) {
        let fed = self.n_peak.map_or(self.n, |p| p.min(self.n));
        let fed = self.shock.map_or(fed, |c| c.n.min(fed));
        let mut k = 0;
        while k < self.active.len() {
            let p = &self.plans[self.active[k].plan];
            if !(at_end || p.end <= fed) {
                k += 1;
                continue;
            }
            let act = self.active.swap_remove(k);
            let p = &self.plans[act.plan];
            let cut = p.end > self.n;
            let end_s = if cut {
                p.seg.start_s.max(self.n as f64 / self.fs_hz)
            } else {
                p.seg.end_s
            };
            self.done[act.plan] = Some(segment_rows(
                &p.seg,
                (end_s, cut),
                &self.locations,
                &act.accs,
                act.peak,
                self.shock.map(|c| (c.location, &act.shock)),
                self.dt_s,
            ));
        }
    }

    /// The rows of the segments finished so far whose earlier segments (in segment order)
    /// are all finished too, in segment then location order; each row is handed out once.
    /// Rows drained while streaming followed by those of [`SegmentMeters::finish`] are the
    /// rows `finish` alone would return.
    pub fn drain_finished(&mut self) -> Vec<SegmentRow> {
        let mut out = Vec::new();
        while self.emitted < self.done.len() {
            let Some(rows) = self.done[self.emitted].take() else {
                break;
            };
            out.extend(rows);
            self.emitted += 1;
        }
        out
    }

    /// Ends the record at the samples pushed: cuts the segments reaching past it (rows
    /// marked `cut_at_end`) and returns every row not yet drained, in segment then location
    /// order.
    pub fn finish(mut self) -> Vec<SegmentRow> {
        while self.next < self.plans.len() {
            self.active.push(Active {
                plan: self.next,
                accs: vec![Acc::new(self.n_win); self.locations.len()],
                peak: None,
                shock: ShockAcc::default(),
            });
            self.next += 1;
        }
        self.retire(true);
        self.drain_finished()
    }
}
