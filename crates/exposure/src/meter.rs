//! Streaming exposure metrics of one location (ISO 2631-1:1997 §6).
//!
//! Every metric is updated sample by sample, so feeding a record in windows of any length
//! gives exactly the same numbers as feeding it at once; the `*_batch` functions in the crate
//! root are the batch definitions the tests compare with.
//!
//! Running r.m.s. (τ = 1 s):
//! - linear (ISO 2631-1 eq. 1): an exact sliding window of `N = round(τ fs)` samples,
//!   `a_w(t0) = sqrt(Σ_{last N} a_w² / N)`; before `N` samples have been seen the missing
//!   samples count as zero (the integral starts at the record's start). The window sum is
//!   updated incrementally and recomputed exactly every `N` samples, so rounding cannot drift.
//! - exponential (ISO 2631-1 eq. 2, ISO 8041-1 discrete form):
//!   `m[n] = α m[n-1] + (1 - α) a_w[n]²`, `α = e^{-Δt/τ}`, running value `sqrt(m[n])`.
//!
//! MTVV is the maximum of the **linear** running r.m.s. ([`ExposureMeter::mtvv_m_s2`]); the
//! maximum of the exponential one is [`ExposureMeter::mtvv_exp_m_s2`].

use crate::alarm::{ExposureRow, RunningExposure};
use crate::weighting::{Weighting, WeightingFilter};
use crate::{ExposureError, RUNNING_RMS_TAU_S};

/// ISO 2631-1 §6.2.1 / §6.3 indicators that the basic r.m.s. method may underestimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Flags {
    /// Crest factor (peak / a_w) above 9 (ISO 2631-1 §6.2.1).
    pub crest_factor_gt_9: bool,
    /// MTVV / a_w above 1.5 (ISO 2631-1 §6.3.3, eq. 4).
    pub mtvv_ratio_gt_1_5: bool,
    /// VDV / (a_w T^¼) above 1.75 (ISO 2631-1 §6.3.3, eq. 5).
    pub vdv_ratio_gt_1_75: bool,
}

impl Flags {
    /// True when any indicator is set.
    pub fn any(&self) -> bool {
        self.crest_factor_gt_9 || self.mtvv_ratio_gt_1_5 || self.vdv_ratio_gt_1_75
    }
}

/// The larger of a running maximum `m` and a new value `v`: `v` if `v > m`, else `m`.
/// Unlike `f64::max` it needs no NaN handling (one compare-and-select per sample). The
/// result is the same: the values here are never NaN (the inputs are checked finite) and
/// never −0 (absolute values and sums of squares), and a NaN `v` would be skipped by both.
#[inline(always)]
fn larger(m: f64, v: f64) -> f64 {
    if v > m { v } else { m }
}

/// A meter's running sums after some sample: what its VDV and a_w are computed from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sums {
    /// Samples in.
    pub n: u64,
    /// `Σ a_w²`.
    pub sum2: f64,
    /// `Σ a_w⁴`.
    pub sum4: f64,
}

/// One meter's running sums while a block goes in, kept out of the meter (in registers):
/// the one place the per-sample arithmetic is written, for one meter
/// ([`ExposureMeter::accumulate_block_with`]) and for several side by side
/// ([`ExposureMeter::accumulate_blocks`]), so both give the same bits.
#[derive(Clone, Copy)]
struct Running {
    sum2: f64,
    sum4: f64,
    peak: f64,
    win_sum: f64,
    max_win_sum: f64,
    exp_alpha: f64,
    exp_ms: f64,
    max_exp_ms: f64,
}

impl Running {
    #[inline(always)]
    fn load(m: &ExposureMeter) -> Self {
        Self {
            sum2: m.sum2,
            sum4: m.sum4,
            peak: m.peak,
            win_sum: m.win_sum,
            max_win_sum: m.max_win_sum,
            exp_alpha: m.exp_alpha,
            exp_ms: m.exp_ms,
            max_exp_ms: m.max_exp_ms,
        }
    }

    /// Back into `m`, with its sample count `n` and sliding-window position `win_pos`.
    #[inline(always)]
    fn store(self, m: &mut ExposureMeter, n: u64, win_pos: usize) {
        (m.n, m.sum2, m.sum4, m.peak) = (n, self.sum2, self.sum4, self.peak);
        (m.win_pos, m.win_sum, m.max_win_sum) = (win_pos, self.win_sum, self.max_win_sum);
        (m.exp_ms, m.max_exp_ms) = (self.exp_ms, self.max_exp_ms);
    }

    /// Weighted sample `y` into the sums and into the sliding window's current `slot`
    /// (the linear running r.m.s.: exact sliding window, resummed by the caller once per
    /// wrap); returns `y²` for [`Running::settle`].
    #[inline(always)]
    fn take(&mut self, y: f64, slot: &mut f64) -> f64 {
        let y2 = y * y;
        self.sum2 += y2;
        self.sum4 += y2 * y2;
        self.peak = larger(self.peak, y.abs());
        self.win_sum += y2 - *slot;
        *slot = y2;
        y2
    }

    /// The rest of the sample (`y2` = `y²`), once the window's wrap is handled: the
    /// running maxima and the exponential running r.m.s.
    #[inline(always)]
    fn settle(&mut self, y2: f64) {
        self.max_win_sum = larger(self.max_win_sum, self.win_sum);
        self.exp_ms = self.exp_alpha * self.exp_ms + (1.0 - self.exp_alpha) * y2;
        self.max_exp_ms = larger(self.max_exp_ms, self.exp_ms);
    }
}

impl Sums {
    /// `a_w²` (0 before any sample).
    #[inline]
    pub(crate) fn aw2(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum2 / self.n as f64
        }
    }

    /// VDV `(Σ a_w⁴ dt)^¼` (m/s^1.75).
    #[inline]
    pub(crate) fn vdv_m_s1_75(&self, dt_s: f64) -> f64 {
        (self.sum4 * dt_s).powf(0.25)
    }

    /// A(8) if the ride went on at this a_w for `daily_exposure_s` (m/s²).
    #[inline]
    pub(crate) fn projected_a8_m_s2(&self, daily_exposure_s: f64) -> f64 {
        crate::a8_m_s2(self.aw2().sqrt(), daily_exposure_s)
    }
}

/// Streaming weighting and exposure metrics for one location.
#[derive(Debug, Clone)]
pub struct ExposureMeter {
    location: String,
    filter: WeightingFilter,
    dt_s: f64,
    n: u64,
    sum2: f64,
    sum4: f64,
    peak: f64,
    /// Sliding window of a_w² for the linear running r.m.s.
    window: Vec<f64>,
    win_pos: usize,
    win_sum: f64,
    max_win_sum: f64,
    exp_alpha: f64,
    exp_ms: f64,
    max_exp_ms: f64,
}

impl ExposureMeter {
    /// Meter for `location` with weighting `w` at `fs_hz`.
    ///
    /// # Errors
    /// As [`WeightingFilter::new`].
    pub fn new(location: &str, w: Weighting, fs_hz: f64) -> Result<Self, ExposureError> {
        let filter = WeightingFilter::new(w, fs_hz)?;
        Ok(Self::with_filter(location, filter))
    }

    /// Meter for `location` with `w` at `fs_hz` over the band the rate carries
    /// ([`WeightingFilter::band_limited`]): the [`ExposureMeter::new`] meter at and above
    /// [`Weighting::min_fs_hz`]; below it, rows carry the lowered band limit.
    ///
    /// # Errors
    /// As [`WeightingFilter::band_limited`].
    pub fn band_limited(location: &str, w: Weighting, fs_hz: f64) -> Result<Self, ExposureError> {
        let filter = WeightingFilter::band_limited(w, fs_hz)?;
        Ok(Self::with_filter(location, filter))
    }

    /// Meter around an existing (e.g. differently designed) filter.
    pub fn with_filter(location: &str, filter: WeightingFilter) -> Self {
        let fs_hz = filter.fs_hz();
        let dt_s = 1.0 / fs_hz;
        let n_win = window_len(fs_hz);
        Self {
            location: location.to_string(),
            filter,
            dt_s,
            n: 0,
            sum2: 0.0,
            sum4: 0.0,
            peak: 0.0,
            window: vec![0.0; n_win],
            win_pos: 0,
            win_sum: 0.0,
            max_win_sum: 0.0,
            exp_alpha: (-dt_s / RUNNING_RMS_TAU_S).exp(),
            exp_ms: 0.0,
            max_exp_ms: 0.0,
        }
    }

    /// Adds one unweighted acceleration sample (m/s²); returns the weighted sample.
    #[inline]
    pub fn push_one(&mut self, acc_m_s2: f64) -> f64 {
        debug_assert!(acc_m_s2.is_finite(), "non-finite acceleration {acc_m_s2}");
        let y = self.filter.step(acc_m_s2);
        self.accumulate(y);
        y
    }

    /// Adds one weighted sample `y` (the output of this meter's own filter, stepped by
    /// the caller, as [`crate::weighting::process_many`] does for several meters at once).
    #[inline]
    pub(crate) fn accumulate(&mut self, y: f64) {
        self.accumulate_block(std::slice::from_ref(&y));
    }

    /// Adds weighted samples `ys` (as [`ExposureMeter::accumulate`] each in turn), with the
    /// running sums in registers for the whole block.
    #[inline]
    pub(crate) fn accumulate_block(&mut self, ys: &[f64]) {
        self.accumulate_block_with(ys, |_, _| {});
    }

    /// [`ExposureMeter::accumulate_block`], calling `after(i, sums)` once sample `i` of `ys`
    /// is in: what the exposure alarms watch, sample by sample, without the meter's state
    /// leaving the registers.
    #[inline(always)]
    pub(crate) fn accumulate_block_with(&mut self, ys: &[f64], mut after: impl FnMut(usize, Sums)) {
        let mut r = Running::load(self);
        let (mut n, mut win_pos) = (self.n, self.win_pos);
        let window = &mut self.window[..];
        for (i, &y) in ys.iter().enumerate() {
            n += 1;
            let y2 = r.take(y, &mut window[win_pos]);
            win_pos += 1;
            if win_pos == window.len() {
                win_pos = 0;
                r.win_sum = window.iter().sum();
            }
            r.settle(y2);
            after(
                i,
                Sums {
                    n,
                    sum2: r.sum2,
                    sum4: r.sum4,
                },
            );
        }
        r.store(self, n, win_pos);
    }

    /// The weighting filter, for callers that step several meters' filters together.
    pub(crate) fn filter_mut(&mut self) -> &mut WeightingFilter {
        &mut self.filter
    }

    /// [`ExposureMeter::accumulate_block`] for `K` meters side by side: `ys[k]` into
    /// `meters[k]`. Each meter's running sums are a chain of dependent adds and
    /// multiplies; stepped together, the meters' chains overlap instead of running one
    /// after the other. Every meter does the operations of
    /// [`ExposureMeter::accumulate_block`] in the same order ([`Running`]), so its sums are
    /// the same bit for bit. The meters must have seen the same number of samples at the
    /// same rate (one stream's meters: the sliding windows then wrap together); otherwise,
    /// or with blocks of different lengths, they accumulate one after the other.
    // The lanes index the meters' states and blocks by meter and sample.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn accumulate_blocks<const K: usize>(
        meters: &mut [&mut ExposureMeter; K],
        ys: [&[f64]; K],
    ) {
        let len = ys[0].len();
        let first = &meters[0];
        let together = ys.iter().all(|y| y.len() == len)
            && meters.iter().all(|m| {
                m.n == first.n && m.win_pos == first.win_pos && m.window.len() == first.window.len()
            });
        if !together {
            for (m, y) in meters.iter_mut().zip(ys) {
                m.accumulate_block(y);
            }
            return;
        }
        let mut r: [Running; K] = std::array::from_fn(|k| Running::load(meters[k]));
        let (mut n, mut win_pos, win_len) = (first.n, first.win_pos, first.window.len());
        let windows = meters.each_mut().map(|m| &mut m.window[..]);
        for i in 0..len {
            n += 1;
            let mut y2 = [0.0; K];
            for k in 0..K {
                y2[k] = r[k].take(ys[k][i], &mut windows[k][win_pos]);
            }
            win_pos += 1;
            if win_pos == win_len {
                win_pos = 0;
                // Each window's exact sum, as `iter().sum()` adds it (in slot order from
                // -0.0), the meters' sums side by side: K chains of additions that overlap
                // instead of running one after the other.
                let mut sums = [-0.0; K];
                for j in 0..win_len {
                    for k in 0..K {
                        sums[k] += windows[k][j];
                    }
                }
                for k in 0..K {
                    r[k].win_sum = sums[k];
                }
            }
            for k in 0..K {
                r[k].settle(y2[k]);
            }
        }
        for (k, m) in meters.iter_mut().enumerate() {
            r[k].store(m, n, win_pos);
        }
    }

    /// Adds unweighted acceleration samples (m/s²), streaming.
    pub fn push(&mut self, acc_m_s2: &[f64]) {
        for &x in acc_m_s2 {
            self.push_one(x);
        }
    }

    /// Location name.
    pub fn location(&self) -> &str {
        &self.location
    }

    /// Weighting used.
    pub fn weighting(&self) -> Weighting {
        self.filter.weighting()
    }

    /// Sampling rate (Hz).
    pub fn fs_hz(&self) -> f64 {
        self.filter.fs_hz()
    }

    /// Samples seen.
    pub fn sample_count(&self) -> u64 {
        self.n
    }

    /// Duration so far, `n / fs` (s).
    pub fn duration_s(&self) -> f64 {
        self.n as f64 * self.dt_s
    }

    /// Weighted r.m.s. acceleration a_w so far (m/s²); 0 before any sample.
    pub fn aw_m_s2(&self) -> f64 {
        self.aw2().sqrt()
    }

    /// Vibration dose value `(∫ a_w⁴ dt)^¼` so far (m/s^1.75). It never decreases, so it is
    /// also the running VDV the alarms watch.
    pub fn vdv_m_s1_75(&self) -> f64 {
        self.sums().vdv_m_s1_75(self.dt_s)
    }

    /// Running VDV (same as [`ExposureMeter::vdv_m_s1_75`]).
    pub fn running_vdv_m_s1_75(&self) -> f64 {
        self.vdv_m_s1_75()
    }

    /// MTVV: maximum linear running r.m.s., τ = 1 s (m/s²).
    pub fn mtvv_m_s2(&self) -> f64 {
        (self.max_win_sum.max(0.0) / self.window.len() as f64).sqrt()
    }

    /// Maximum of the exponential running r.m.s., τ = 1 s (m/s²).
    pub fn mtvv_exp_m_s2(&self) -> f64 {
        self.max_exp_ms.sqrt()
    }

    /// Current linear running r.m.s. (m/s²).
    pub fn running_rms_linear_m_s2(&self) -> f64 {
        (self.win_sum.max(0.0) / self.window.len() as f64).sqrt()
    }

    /// Current exponential running r.m.s. (m/s²).
    pub fn running_rms_exp_m_s2(&self) -> f64 {
        self.exp_ms.sqrt()
    }

    /// Peak |a_w| so far (m/s²).
    pub fn peak_m_s2(&self) -> f64 {
        self.peak
    }

    /// Crest factor peak |a_w| / a_w; 0 while a_w is 0.
    pub fn crest_factor(&self) -> f64 {
        let aw = self.aw_m_s2();
        if aw > 0.0 { self.peak / aw } else { 0.0 }
    }

    /// Partial daily exposure `A(8) = a_w √(T / 8 h)` of this record (m/s², k = 1).
    pub fn a8_m_s2(&self) -> f64 {
        crate::a8_m_s2(self.aw_m_s2(), self.duration_s())
    }

    /// A(8) if the ride went on like this for `daily_exposure_s`:
    /// `a_w(so far) · √(daily_exposure_s / 8 h)` (m/s²). With the default 8 h it is a_w.
    pub fn projected_a8_m_s2(&self, daily_exposure_s: f64) -> f64 {
        self.sums().projected_a8_m_s2(daily_exposure_s)
    }

    /// Motion sickness dose value `(∫ a_w² dt)^½` (m/s^1.5; meaningful with Wf, ISO 2631-1
    /// §9.2.2).
    pub fn msdv(&self) -> f64 {
        (self.sum2 * self.dt_s).sqrt()
    }

    /// `∫ a_w² dt` so far (m²/s³).
    pub fn energy_m2_s3(&self) -> f64 {
        self.sum2 * self.dt_s
    }

    /// `∫ a_w⁴ dt` so far (m⁴/s⁷).
    pub fn dose4_m4_s7(&self) -> f64 {
        self.sum4 * self.dt_s
    }

    /// `a_w²` so far (0 before any sample).
    #[inline]
    pub(crate) fn aw2(&self) -> f64 {
        self.sums().aw2()
    }

    /// The running sums.
    fn sums(&self) -> Sums {
        Sums {
            n: self.n,
            sum2: self.sum2,
            sum4: self.sum4,
        }
    }

    /// Sample period (s).
    pub(crate) fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The ISO 2631-1 indicators that r.m.s. alone is not enough.
    pub fn flags(&self) -> Flags {
        flags(
            self.aw_m_s2(),
            self.peak,
            self.mtvv_m_s2(),
            self.vdv_m_s1_75(),
            self.duration_s(),
        )
    }

    /// The `exposure` table row of this location.
    ///
    /// As a vertical-only location with `k = 1`: `av_m_s2` is a_w, `vdv_total_m_s1_75` the
    /// VDV and the basis axis z; [`crate::triaxial::fold`] sets them for other factors and
    /// axes.
    pub fn row(&self) -> ExposureRow {
        let flags = self.flags();
        ExposureRow {
            location: self.location.clone(),
            duration_s: self.duration_s(),
            aw_m_s2: self.aw_m_s2(),
            mtvv_m_s2: self.mtvv_m_s2(),
            vdv_m_s1_75: self.vdv_m_s1_75(),
            crest_factor: self.crest_factor(),
            a8_m_s2: self.a8_m_s2(),
            source: crate::alarm::ExposureSource::Model,
            band_limit_hz: self.filter.band_limit_hz(),
            av_m_s2: self.aw_m_s2(),
            vdv_total_m_s1_75: self.vdv_m_s1_75(),
            vdv_required: flags.mtvv_ratio_gt_1_5 || flags.vdv_ratio_gt_1_75,
            ..ExposureRow::default()
        }
    }

    /// The running exposure at `t_s` (the time of the last sample pushed), with the
    /// projected A(8) over `daily_exposure_s`.
    pub fn running(&self, t_s: f64, daily_exposure_s: f64) -> RunningExposure {
        RunningExposure {
            t_s,
            running_rms_m_s2: self.running_rms_linear_m_s2(),
            projected_a8_m_s2: self.projected_a8_m_s2(daily_exposure_s),
            row: self.row(),
        }
    }

    /// Starts over (filter state and all sums cleared).
    pub fn reset(&mut self) {
        self.filter.reset();
        self.n = 0;
        self.sum2 = 0.0;
        self.sum4 = 0.0;
        self.peak = 0.0;
        self.window.fill(0.0);
        self.win_pos = 0;
        self.win_sum = 0.0;
        self.max_win_sum = 0.0;
        self.exp_ms = 0.0;
        self.max_exp_ms = 0.0;
    }
}

/// The weighted energy `Σ a_w²` of one channel and nothing else: what the MSDV (with Wf)
/// and a record's a_w need, at the cost of the filter alone ([`ExposureMeter`] also keeps
/// the running r.m.s., MTVV, VDV and peak). Samples are summed one by one in order, so any
/// chunking gives the same bits.
#[derive(Debug, Clone)]
pub struct EnergyMeter {
    filter: WeightingFilter,
    n: u64,
    sum2: f64,
    buf: Vec<f64>,
}

impl EnergyMeter {
    /// A meter with `w` at `fs_hz` over the band the rate carries (as
    /// [`ExposureMeter::band_limited`]).
    ///
    /// # Errors
    /// As [`WeightingFilter::band_limited`].
    pub fn band_limited(w: Weighting, fs_hz: f64) -> Result<Self, ExposureError> {
        Ok(Self {
            filter: WeightingFilter::band_limited(w, fs_hz)?,
            n: 0,
            sum2: 0.0,
            buf: Vec::new(),
        })
    }

    /// Feeds unweighted acceleration (m/s²).
    pub fn push(&mut self, acc_m_s2: &[f64]) {
        let mut buf = std::mem::take(&mut self.buf);
        buf.resize(acc_m_s2.len(), 0.0);
        self.filter.process(acc_m_s2, &mut buf);
        self.accumulate_block(&buf);
        self.buf = buf;
    }

    /// Adds a block the meter's own filter has weighted (the exposure tracker filters
    /// its energy meters beside its locations' meters).
    pub(crate) fn accumulate_block(&mut self, weighted: &[f64]) {
        for v in weighted {
            self.sum2 += v * v;
        }
        self.n += weighted.len() as u64;
    }

    pub(crate) fn filter_mut(&mut self) -> &mut WeightingFilter {
        &mut self.filter
    }

    /// `a_w = √(Σ a_w² / n)` (m/s²; 0 before any sample).
    pub fn aw_m_s2(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.sum2 / self.n as f64).sqrt()
        }
    }

    /// `(∫ a_w² dt)^½` (m/s^1.5): the MSDV with Wf (ISO 2631-1 §9.2.2).
    pub fn msdv_m_s1_5(&self) -> f64 {
        (self.sum2 / self.filter.fs_hz()).sqrt()
    }
}

/// Samples in the τ = 1 s linear running window: `round(τ fs)`, at least 1.
pub fn window_len(fs_hz: f64) -> usize {
    ((RUNNING_RMS_TAU_S * fs_hz).round() as usize).max(1)
}

/// The flags from the metric values (all false when `aw` is 0).
pub(crate) fn flags(aw: f64, peak: f64, mtvv: f64, vdv: f64, duration_s: f64) -> Flags {
    if aw <= 0.0 || duration_s <= 0.0 {
        return Flags::default();
    }
    Flags {
        crest_factor_gt_9: peak / aw > 9.0,
        mtvv_ratio_gt_1_5: mtvv / aw > 1.5,
        vdv_ratio_gt_1_75: vdv / (aw * duration_s.powf(0.25)) > 1.75,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn rel(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            (a - b).abs() / a.abs().max(b.abs())
        }
    }

    /// Broadband noise plus a sine plus a few shocks.
    fn test_record(rng: &mut StdRng, n: usize, fs_hz: f64) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 / fs_hz;
                let shock = if i % 1777 == 0 { 25.0 } else { 0.0 };
                rng.random_range(-1.0..1.0) + 0.8 * (TAU_F * 3.1 * t).sin() + shock
            })
            .collect()
    }

    const TAU_F: f64 = std::f64::consts::TAU;

    fn random_chunks(rng: &mut StdRng, n: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let mut left = n;
        while left > 0 {
            let c = match rng.random_range(0..4) {
                0 => 0,
                1 => 1,
                2 => rng.random_range(1..50),
                _ => rng.random_range(1..3000),
            }
            .min(left);
            out.push(c);
            left -= c;
        }
        out
    }

    #[test]
    fn streaming_in_random_chunks_equals_batch_definitions() {
        let mut rng = StdRng::seed_from_u64(7);
        for (w, fs_hz, n) in [
            (Weighting::Wk, 500.0, 10_000),
            (Weighting::Wd, 400.0, 9_000),
            (Weighting::Wf, 10.0, 3_000),
            (Weighting::Wf, 5_000.0, 40_000),
        ] {
            let x = test_record(&mut rng, n, fs_hz);
            let aw = weighted_batch(w, fs_hz, &x).unwrap();
            let exp_max = running_rms_exp_batch(&aw, fs_hz)
                .into_iter()
                .fold(0.0, f64::max);
            for _ in 0..4 {
                let mut m = ExposureMeter::new("seat", w, fs_hz).unwrap();
                let mut at = 0;
                for c in random_chunks(&mut rng, n) {
                    m.push(&x[at..at + c]);
                    at += c;
                }
                let pairs = [
                    ("aw", m.aw_m_s2(), aw_batch(&aw)),
                    ("vdv", m.vdv_m_s1_75(), vdv_batch(&aw, fs_hz)),
                    ("mtvv", m.mtvv_m_s2(), mtvv_batch(&aw, fs_hz)),
                    ("mtvv_exp", m.mtvv_exp_m_s2(), exp_max),
                    ("crest", m.crest_factor(), crest_factor_batch(&aw)),
                    ("peak", m.peak_m_s2(), peak_batch(&aw)),
                    ("msdv", m.msdv(), msdv_batch(&aw, fs_hz)),
                    ("a8", m.a8_m_s2(), a8_m_s2(aw_batch(&aw), n as f64 / fs_hz)),
                    ("duration", m.duration_s(), n as f64 / fs_hz),
                ];
                for (name, s, b) in pairs {
                    assert!(rel(s, b) < 1e-12, "{w} {name}: streaming {s} batch {b}");
                }
                assert_eq!(m.flags(), flags_batch(&aw, fs_hz));
                let last = running_rms_linear_batch(&aw, fs_hz)[n - 1];
                assert!(rel(m.running_rms_linear_m_s2(), last) < 1e-12);
            }
        }
    }

    #[test]
    fn linear_running_rms_equals_the_naive_window_sum() {
        let mut rng = StdRng::seed_from_u64(11);
        let fs_hz = 250.0;
        let x = test_record(&mut rng, 3000, fs_hz);
        let fast = running_rms_linear_batch(&x, fs_hz);
        let n_win = window_len(fs_hz);
        assert_eq!(n_win, 250);
        let max = fast.iter().cloned().fold(0.0, f64::max);
        for (i, &f) in fast.iter().enumerate() {
            let lo = (i + 1).saturating_sub(n_win);
            let naive = (x[lo..=i].iter().map(|a| a * a).sum::<f64>() / n_win as f64).sqrt();
            assert!(
                (f - naive).abs() < 1e-12 * max,
                "sample {i}: {f} vs {naive}"
            );
        }
    }

    /// Random-phase multisine on exact DFT bins of a 60 s record: its exact a_w is
    /// `√(Σ (A_k |W(f_k)|)² / 2)` with the analog weighting.
    fn multisine(fs_hz: f64, seed: u64) -> (Vec<f64>, f64) {
        let n = (60.0 * fs_hz) as usize;
        let table: Vec<f64> = (0..n)
            .map(|i| (TAU_F * i as f64 / n as f64).sin())
            .collect();
        let mut rng = StdRng::seed_from_u64(seed);
        let mut x = vec![0.0; n];
        let mut exact2 = 0.0;
        // Bins from 0.5 Hz to 80 Hz every 0.05 Hz (bin spacing 1/60 Hz).
        for k in (30..=4800).step_by(3) {
            let f_hz = k as f64 / 60.0;
            let amp = rng.random_range(0.02..0.06);
            let phase = rng.random_range(0..n);
            for (i, xi) in x.iter_mut().enumerate() {
                *xi += amp * table[(k * i + phase) % n];
            }
            exact2 += (amp * Weighting::Wk.analog_magnitude(f_hz)).powi(2) / 2.0;
        }
        (x, exact2.sqrt())
    }

    #[test]
    fn broadband_aw_matches_exact_frequency_domain_value_within_1_percent() {
        for fs_hz in [250.0, 400.0, 1000.0] {
            let (x, exact) = multisine(fs_hz, 3);
            // Steady state: the record is periodic, so run one period to settle the filter.
            let mut f = WeightingFilter::new(Weighting::Wk, fs_hz).unwrap();
            let mut y = vec![0.0; x.len()];
            f.process(&x, &mut y);
            f.process(&x, &mut y);
            let steady = aw_batch(&y);
            assert!(rel(steady, exact) < 0.01, "fs {fs_hz}: {steady} vs {exact}");
            // From rest, through the meter (start-up transient included).
            let mut m = ExposureMeter::new("seat", Weighting::Wk, fs_hz).unwrap();
            m.push(&x);
            assert!(
                rel(m.aw_m_s2(), exact) < 0.01,
                "fs {fs_hz}: {} vs {exact}",
                m.aw_m_s2()
            );
        }
    }

    #[test]
    fn pure_sine_gives_weighting_times_amplitude_over_root_two() {
        let fs_hz = 1000.0;
        for f_hz in [1.0, 2.0, 4.0, 6.3, 8.0, 16.0, 31.5, 63.0] {
            let amp = 2.0;
            let n = (10.0 * fs_hz) as usize; // 10 s: integer number of periods for all f
            let x: Vec<f64> = (0..2 * n)
                .map(|i| amp * (TAU_F * f_hz * i as f64 / fs_hz).sin())
                .collect();
            let y = weighted_batch(Weighting::Wk, fs_hz, &x).unwrap();
            let aw = aw_batch(&y[n..]);
            let expect = Weighting::Wk.analog_magnitude(f_hz) * amp / 2f64.sqrt();
            assert!(rel(aw, expect) < 2e-3, "{f_hz} Hz: {aw} vs {expect}");
        }
    }

    #[test]
    fn combined_partials_equal_the_whole_record() {
        let mut rng = StdRng::seed_from_u64(5);
        let fs_hz = 400.0;
        let aw = weighted_batch(Weighting::Wk, fs_hz, &test_record(&mut rng, 8000, fs_hz)).unwrap();
        let (a, b) = aw.split_at(3000);
        let t = |v: &[f64]| v.len() as f64 / fs_hz;
        let whole_a8 = a8_m_s2(aw_batch(&aw), t(&aw));
        let parts_a8 = combine_a8(&[a8_m_s2(aw_batch(a), t(a)), a8_m_s2(aw_batch(b), t(b))]);
        assert!(rel(whole_a8, parts_a8) < 1e-12);
        let parts_vdv = combine_vdv(&[vdv_batch(a, fs_hz), vdv_batch(b, fs_hz)]);
        assert!(rel(vdv_batch(&aw, fs_hz), parts_vdv) < 1e-12);
        assert!(rel(combine_a8(&[0.3, 0.4]), 0.5) < 1e-15);
        assert!(rel(combine_vdv(&[1.0, 1.0]), 2f64.powf(0.25)) < 1e-15);
        assert_eq!(combine_a8(&[]), 0.0);
        // A(8) of an 8 h record is its a_w; of a 2 h record, half.
        assert_eq!(a8_m_s2(0.8, 28_800.0), 0.8);
        assert!(rel(a8_m_s2(0.8, 7_200.0), 0.4) < 1e-15);
    }

    #[test]
    fn flags_and_crest_factor() {
        let fs_hz = 500.0;
        let sine: Vec<f64> = (0..20_000)
            .map(|i| (TAU_F * 5.0 * i as f64 / fs_hz).sin())
            .collect();
        let mut m = ExposureMeter::new("seat", Weighting::Wk, fs_hz).unwrap();
        m.push(&sine);
        assert!(!m.flags().any(), "{:?}", m.flags());
        assert!(
            (m.crest_factor() - 2f64.sqrt()).abs() < 0.05,
            "{}",
            m.crest_factor()
        );
        // Quiet record with one big shock: every indicator trips.
        let mut shock = vec![0.01; 20_000];
        for (i, s) in shock.iter_mut().enumerate() {
            *s *= (TAU_F * 5.0 * i as f64 / fs_hz).sin();
        }
        shock[10_000] = 200.0;
        let mut m = ExposureMeter::new("seat", Weighting::Wk, fs_hz).unwrap();
        m.push(&shock);
        let f = m.flags();
        assert!(
            f.crest_factor_gt_9 && f.mtvv_ratio_gt_1_5 && f.vdv_ratio_gt_1_75,
            "{f:?}"
        );
        // Empty meter: zeros, no flags, no NaN.
        let m = ExposureMeter::new("seat", Weighting::Wk, fs_hz).unwrap();
        let row = m.row();
        assert_eq!(
            (row.aw_m_s2, row.crest_factor, row.vdv_m_s1_75),
            (0.0, 0.0, 0.0)
        );
        assert!(!m.flags().any());
    }

    #[test]
    fn reset_starts_over_and_row_carries_location() {
        let fs_hz = 300.0;
        let x = bench_signal(3000, fs_hz);
        let mut m = ExposureMeter::new("pelvis", Weighting::Wk, fs_hz).unwrap();
        m.push(&x);
        let first = m.row();
        m.reset();
        m.push(&x);
        assert_eq!(m.row(), first);
        assert_eq!(first.location, "pelvis");
        assert_eq!(first.duration_s, 10.0);
        assert!(bench_ns_per_sample(1000, fs_hz).unwrap() > 0.0);
    }

    /// A Wf filter brought to steady state on `amp · sin(2π f t)`, then a meter around it fed
    /// whole periods more in uneven chunks: every metric against its closed form for a sine
    /// of amplitude `|Wf(f)| · amp`, at rates from 10 Hz to 20 kHz.
    #[test]
    fn wf_metrics_of_a_steady_sine_are_right_at_every_rate() {
        let (f_hz, amp): (f64, f64) = (0.2, 1.5);
        for fs_hz in [10.0f64, 250.0, 1000.0, 5000.0, 20_000.0] {
            // A whole number of samples per period, so sums over whole periods are exact.
            let per_period = (fs_hz / f_hz).round() as usize;
            let sine = |i: usize| amp * (TAU_F * (i % per_period) as f64 / per_period as f64).sin();
            // 60 s: 21 time constants of Wf's slowest pole.
            let n_settle = 300 * per_period / 25;
            let n = 20 * per_period;
            let mut filter = WeightingFilter::new(Weighting::Wf, fs_hz).unwrap();
            let settle: Vec<f64> = (0..n_settle).map(sine).collect();
            filter.process(&settle, &mut vec![0.0; n_settle]);
            let mut m = ExposureMeter::with_filter("head", filter);
            let x: Vec<f64> = (n_settle..n_settle + n).map(sine).collect();
            for chunk in x.chunks(7919) {
                m.push(chunk);
            }

            let g = Weighting::Wf.analog_magnitude(f_hz) * amp;
            let t_s = n as f64 / fs_hz;
            let wt = TAU_F * f_hz / fs_hz;
            // Linear running r.m.s.: the largest mean of sin² over a window of N samples.
            let n_win = window_len(fs_hz) as f64;
            let mtvv = g * (0.5 + (n_win * wt).sin().abs() / (2.0 * n_win * wt.sin())).sqrt();
            // Exponential running mean square: g²/2 (1 + |(1 − α) / (1 − α e^{−j2ωT})|) at most.
            let alpha = (-1.0 / fs_hz).exp();
            let ripple = (1.0 - alpha)
                / ((1.0 - alpha * (2.0 * wt).cos()).powi(2) + (alpha * (2.0 * wt).sin()).powi(2))
                    .sqrt();
            let expect = [
                ("aw", m.aw_m_s2(), g / 2f64.sqrt()),
                ("msdv", m.msdv(), g / 2f64.sqrt() * t_s.sqrt()),
                ("vdv", m.vdv_m_s1_75(), g * (3.0 * t_s / 8.0).powf(0.25)),
                ("mtvv", m.mtvv_m_s2(), mtvv),
                (
                    "mtvv_exp",
                    m.mtvv_exp_m_s2(),
                    g * (0.5 * (1.0 + ripple)).sqrt(),
                ),
                (
                    "a8",
                    m.a8_m_s2(),
                    g / 2f64.sqrt() * (t_s / A8_REFERENCE_S).sqrt(),
                ),
            ];
            for (name, got, want) in expect {
                // 2e-3 is 0.017 dB: the weighting's own error is under 0.001 here.
                assert!(rel(got, want) < 2e-3, "fs {fs_hz} {name}: {got} vs {want}");
            }
            // The peak of the sampled sine is within cos(π / samples per period) of g.
            let peak_tol = 1.0 - (std::f64::consts::PI / per_period as f64).cos() + 2e-3;
            assert!(rel(m.peak_m_s2(), g) < peak_tol, "fs {fs_hz} peak");
            assert!((m.crest_factor() - 2f64.sqrt()).abs() < 2.0 * peak_tol);
            assert_eq!(m.duration_s(), t_s);
        }
    }

    #[test]
    fn wf_msdv_of_a_sine() {
        let fs_hz = 10.0;
        let f_hz = 0.2;
        let n = 6000; // 600 s, 120 periods
        let x: Vec<f64> = (0..2 * n)
            .map(|i| (TAU_F * f_hz * i as f64 / fs_hz).sin())
            .collect();
        let y = weighted_batch(Weighting::Wf, fs_hz, &x).unwrap();
        let msdv = msdv_batch(&y[n..], fs_hz);
        let expect = Weighting::Wf.analog_magnitude(f_hz) / 2f64.sqrt() * (600f64).sqrt();
        assert!(rel(msdv, expect) < 5e-3, "{msdv} vs {expect}");
    }

    /// The energy meter's a_w and MSDV equal the batch definitions over the filter's output,
    /// in any chunking, and its MSDV is the Wf one of a steady sine: `|Wf| A/√2 · √T`.
    #[test]
    fn energy_meter_matches_the_batch_definitions() {
        let fs_hz = 200.0;
        let f_hz = 0.2;
        let n = (600.0 * fs_hz) as usize;
        let x: Vec<f64> = (0..n)
            .map(|i| (std::f64::consts::TAU * f_hz * i as f64 / fs_hz).sin())
            .collect();
        let mut whole = EnergyMeter::band_limited(Weighting::Wf, fs_hz).unwrap();
        whole.push(&x);
        let mut parts = EnergyMeter::band_limited(Weighting::Wf, fs_hz).unwrap();
        for c in x.chunks(777) {
            parts.push(c);
        }
        assert_eq!(whole.msdv_m_s1_5().to_bits(), parts.msdv_m_s1_5().to_bits());
        let y = weighted_batch(Weighting::Wf, fs_hz, &x).unwrap();
        assert!(rel(whole.msdv_m_s1_5(), msdv_batch(&y, fs_hz)) < 1e-12);
        assert!(rel(whole.aw_m_s2(), aw_batch(&y)) < 1e-12);
        let expect = Weighting::Wf.analog_magnitude(f_hz) / 2f64.sqrt() * 600f64.sqrt();
        assert!(
            rel(whole.msdv_m_s1_5(), expect) < 5e-3,
            "{} vs {expect}",
            whole.msdv_m_s1_5()
        );
    }

    /// One to four meters side by side, fed in uneven blocks that make the sliding windows
    /// wrap inside a block: each meter's sums, window and metrics equal the meter's alone,
    /// bit for bit; meters that have seen different counts still come out right (one
    /// after the other).
    #[test]
    fn meters_side_by_side_equal_each_meter_alone() {
        fn check<const K: usize>(skew: bool) {
            let n = 4321;
            let fs_hz = 1000.0;
            let ys: Vec<Vec<f64>> = (0..K)
                .map(|k| {
                    (0..n)
                        .map(|i| ((i * (k + 3)) as f64 * 0.013).sin() * (1.0 + k as f64) + 0.1)
                        .collect()
                })
                .collect();
            let fresh = || ExposureMeter::new("seat", Weighting::Wk, fs_hz).unwrap();
            let mut alone: [ExposureMeter; K] = std::array::from_fn(|_| fresh());
            let mut together: [ExposureMeter; K] = std::array::from_fn(|_| fresh());
            if skew {
                alone[0].accumulate_block(&[0.5, -0.25]);
                together[0].accumulate_block(&[0.5, -0.25]);
            }
            for (m, y) in alone.iter_mut().zip(&ys) {
                m.accumulate_block(y);
            }
            let mut at = 0;
            for block in [1, 998, 7, 1500, 1815] {
                let part: [&[f64]; K] = std::array::from_fn(|k| &ys[k][at..at + block]);
                let mut group = together.each_mut();
                ExposureMeter::accumulate_blocks(&mut group, part);
                at += block;
            }
            assert_eq!(at, n);
            let bits = |m: &ExposureMeter| {
                let sums = [
                    m.sum2,
                    m.sum4,
                    m.peak,
                    m.win_sum,
                    m.max_win_sum,
                    m.exp_ms,
                    m.max_exp_ms,
                ];
                let window = m.window.iter().copied();
                (
                    m.n,
                    m.win_pos,
                    sums.into_iter()
                        .chain(window)
                        .map(f64::to_bits)
                        .collect::<Vec<_>>(),
                )
            };
            for (a, b) in alone.iter().zip(&together) {
                assert_eq!(bits(a), bits(b), "{K} meters, skew {skew}");
                assert_eq!(format!("{:?}", a.row()), format!("{:?}", b.row()));
            }
        }
        for skew in [false, true] {
            check::<1>(skew);
            check::<2>(skew);
            check::<3>(skew);
            check::<4>(skew);
        }
    }
}
