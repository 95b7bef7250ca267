//! Irregularly sampled channels onto a uniform grid (pure, streaming, bounded memory).
//!
//! Accelerometer loggers and phone apps stamp samples with jittered or irregular times. The
//! solver needs a uniform grid, and it treats its input as linear between samples, so the
//! interpolant here is the same first-order hold:
//!
//! 1. **Grid.** Period `h` = the source's median period ([`PeriodHistogram`]) or a rate the
//!    caller chooses. Within a segment the grid is `t_first + k·h` (computed, never
//!    accumulated), up to the segment's last sample.
//! 2. **Same rate or faster** (`h ≤ h_source`): each grid value is the straight line between
//!    the two source samples around it. A source sample within [`SNAP_REL_TOL`] of a period
//!    of its grid point is taken as it is, so an already uniform record passes through with
//!    its values unchanged, bit for bit.
//! 3. **Slower** (`h > h_source`, anti-aliasing): the straight lines are first sampled on a
//!    grid `d` times finer than the output (`d` = `h / h_source` rounded, at least 2: about
//!    the source rate, and enough that anything this sampling folds over lands above the
//!    filter's stop band, since `d ≥ (h / h_source + 1) / 2`), that signal is low-pass filtered with a linear-phase windowed-sinc FIR
//!    (Blackman window, [`lowpass_taps`]) centred on each output point, and every `d`-th
//!    filtered value is the output. Cut-off (−6 dB) at [`AA_CUTOFF_OF_RATE`] × the output
//!    rate (0.9 × its Nyquist frequency); pass band flat to 0.1 % up to 0.4 × the output
//!    rate, stop band below −70 dB from 0.5 × the output rate (tested). The filter is
//!    centred (symmetric taps, evaluated on both sides of each output point), so it is
//!    **zero-phase: no delay**. Its gain at 0 Hz is 1 (taps normalised), so the offset
//!    (gravity, bias) passes unchanged. At a segment's ends the signal is extended by its
//!    first and last value.
//! 4. **Gaps.** A step longer than [`GAP_FACTOR`] × the larger of the source's median period
//!    and the grid period is a gap: nothing is interpolated across it. The segment before
//!    it ends at its last grid point; the grid restarts at the first sample after it. The
//!    gap is reported ([`GapInfo`]) and, in the output, shows as a time step of more than
//!    1.5 periods, which the pipeline reports as `input_gap`.

use crate::reader::GapInfo;

/// A step longer than this many periods (the larger of the source's median period and the
/// grid period) is a gap.
pub const GAP_FACTOR: f64 = 3.0;
/// A source sample within this fraction of a period of a grid point is taken as it is.
pub const SNAP_REL_TOL: f64 = 1e-6;
/// Anti-aliasing cut-off (−6 dB) as a fraction of the output rate.
pub const AA_CUTOFF_OF_RATE: f64 = 0.45;
/// Half-length of the anti-aliasing filter per unit of the factor `d` (taps = 2·⌈27.5·d⌉+1,
/// a Blackman transition band of 0.1 × the output rate).
pub const AA_HALF_TAPS_PER_FACTOR: f64 = 27.5;

/// How a source period maps onto the output grid.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPlan {
    /// Output period (s).
    pub period_s: f64,
    /// Intermediate grid factor `d` (1: no anti-aliasing).
    pub factor: usize,
    /// A step longer than this (s) is a gap.
    pub gap_s: f64,
    /// Anti-aliasing taps (empty when `factor` is 1).
    pub taps: Vec<f64>,
}

impl GridPlan {
    /// The plan for a source with median period `source_period_s` resampled to
    /// `period_s`. Both must be positive and finite.
    pub fn new(source_period_s: f64, period_s: f64) -> Self {
        let ratio = period_s / source_period_s;
        let factor = if ratio > 1.0 + SNAP_REL_TOL {
            ratio.round().max(2.0) as usize
        } else {
            1
        };
        Self {
            period_s,
            factor,
            gap_s: GAP_FACTOR * source_period_s.max(period_s),
            taps: if factor > 1 {
                lowpass_taps(factor)
            } else {
                Vec::new()
            },
        }
    }

    /// Anti-aliasing cut-off (Hz), when the rate goes down.
    pub fn cutoff_hz(&self) -> Option<f64> {
        (self.factor > 1).then(|| AA_CUTOFF_OF_RATE / self.period_s)
    }
}

/// Linear-phase low-pass taps for an intermediate grid `factor` times the output rate:
/// a Blackman-windowed sinc with cut-off [`AA_CUTOFF_OF_RATE`] / `factor` cycles per
/// intermediate sample, `2M + 1` taps with `M = ⌈`[`AA_HALF_TAPS_PER_FACTOR`]` · factor⌉`,
/// symmetric, summing to 1.
pub fn lowpass_taps(factor: usize) -> Vec<f64> {
    let factor = factor.max(1);
    let m = (AA_HALF_TAPS_PER_FACTOR * factor as f64).ceil() as i64;
    let fc = AA_CUTOFF_OF_RATE / factor as f64;
    let pi = std::f64::consts::PI;
    let mut taps: Vec<f64> = (-m..=m)
        .map(|j| {
            let x = j as f64;
            let sinc = if j == 0 {
                2.0 * fc
            } else {
                (2.0 * pi * fc * x).sin() / (pi * x)
            };
            let w = 0.42 + 0.5 * (pi * x / m as f64).cos() + 0.08 * (2.0 * pi * x / m as f64).cos();
            sinc * w
        })
        .collect();
    let sum: f64 = taps.iter().sum();
    taps.iter_mut().for_each(|t| *t /= sum);
    taps
}

/// One contiguous run of source samples (no gap inside).
#[derive(Debug, Clone)]
struct Segment {
    /// First sample time: grid point 0.
    t0: f64,
    prev_t: f64,
    prev_x: Vec<f64>,
    /// Next intermediate (or, with factor 1, output) index to produce.
    next_j: u64,
    /// Intermediate values per channel from index `base` (factor > 1 only).
    buf: Vec<Vec<f64>>,
    base: u64,
    /// Next output index (factor > 1 only).
    next_k: u64,
    /// Time of the last output (s).
    last_out_t: f64,
}

/// Streaming resampler of `channels` channels sharing one time column (see the module docs).
#[derive(Debug, Clone)]
pub struct Resampler {
    plan: GridPlan,
    channels: usize,
    seg: Option<Segment>,
    out_t: Vec<f64>,
    out: Vec<Vec<f64>>,
    gaps: Vec<GapInfo>,
    pushed: u64,
    produced: u64,
    snapped: u64,
    scratch: Vec<f64>,
}

impl Resampler {
    /// A resampler following `plan`.
    pub fn new(plan: GridPlan, channels: usize) -> Self {
        Self {
            plan,
            channels,
            seg: None,
            out_t: Vec::new(),
            out: vec![Vec::new(); channels],
            gaps: Vec::new(),
            pushed: 0,
            produced: 0,
            snapped: 0,
            scratch: vec![0.0; channels],
        }
    }

    /// The plan.
    pub fn plan(&self) -> &GridPlan {
        &self.plan
    }

    /// Adds the next source sample: strictly later than the previous one (the caller
    /// checks), `x` one value per channel; `row` is its 1-based row in the source, for gap
    /// reports.
    pub fn push(&mut self, row: u64, t: f64, x: &[f64]) {
        self.pushed += 1;
        let gap = self.seg.as_ref().map(|s| t - s.prev_t > self.plan.gap_s);
        match gap {
            None => self.start(t, x),
            Some(true) => {
                // The segment's last grid points first (with anti-aliasing they come out
                // only now), then the gap from the last of them.
                if self.plan.factor > 1 {
                    self.filter_ready(true);
                }
                let t_before_s = self.seg.as_ref().map_or(t, |s| s.last_out_t);
                self.seg = None;
                let missing = ((t - t_before_s) / self.plan.period_s).round() - 1.0;
                self.gaps.push(GapInfo {
                    row,
                    t_before_s,
                    t_after_s: t,
                    missing_samples: missing.max(0.0) as u64,
                });
                self.start(t, x);
            }
            Some(false) => self.advance(t, x),
        }
    }

    /// Ends the input: the last segment's remaining grid points are produced.
    pub fn finish(&mut self) {
        self.end_segment();
    }

    /// Output samples ready to [`Resampler::take`].
    pub fn ready(&self) -> usize {
        self.out_t.len()
    }

    /// Takes up to `n` output samples: times and one vector per channel.
    pub fn take(&mut self, n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
        let n = n.min(self.out_t.len());
        let t: Vec<f64> = self.out_t.drain(..n).collect();
        let x = self
            .out
            .iter_mut()
            .map(|c| c.drain(..n).collect())
            .collect();
        (t, x)
    }

    /// Gaps met so far.
    pub fn gaps(&self) -> &[GapInfo] {
        &self.gaps
    }

    /// Source samples pushed.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Output samples produced.
    pub fn produced(&self) -> u64 {
        self.produced
    }

    /// True when every output so far is a source sample taken as it is, one for one (an
    /// already uniform record at the grid rate).
    pub fn unchanged(&self) -> bool {
        self.plan.factor == 1 && self.snapped == self.produced && self.produced == self.pushed
    }

    fn start(&mut self, t: f64, x: &[f64]) {
        self.seg = Some(Segment {
            t0: t,
            prev_t: t,
            prev_x: x.to_vec(),
            next_j: 0,
            buf: vec![Vec::new(); self.channels],
            base: 0,
            next_k: 0,
            last_out_t: t,
        });
        // Grid point 0 is the first sample itself.
        self.scratch.copy_from_slice(x);
        self.snapped += u64::from(self.plan.factor == 1);
        self.emit_intermediate();
    }

    /// The first-order hold between the previous sample and (t, x), sampled at every grid
    /// point up to t.
    fn advance(&mut self, t: f64, x: &[f64]) {
        let h = self.plan.period_s / self.plan.factor as f64;
        let tol = SNAP_REL_TOL * h;
        loop {
            let Some(seg) = self.seg.as_ref() else { return };
            let u = seg.t0 + seg.next_j as f64 * h;
            if u > t + tol {
                break;
            }
            let (t_a, t_b) = (seg.prev_t, t);
            if u - t_a <= tol {
                self.scratch.copy_from_slice(&seg.prev_x);
                self.snapped += 1;
            } else if t_b - u <= tol {
                self.scratch.copy_from_slice(x);
                self.snapped += 1;
            } else {
                let w = (u - t_a) / (t_b - t_a);
                for ((s, a), b) in self.scratch.iter_mut().zip(&seg.prev_x).zip(x) {
                    *s = a + (b - a) * w;
                }
            }
            self.emit_intermediate();
        }
        if let Some(seg) = self.seg.as_mut() {
            seg.prev_t = t;
            seg.prev_x.copy_from_slice(x);
        }
    }

    /// Hands the value in `scratch` at the segment's next intermediate index on.
    fn emit_intermediate(&mut self) {
        let Some(seg) = self.seg.as_mut() else { return };
        let j = seg.next_j;
        seg.next_j += 1;
        if self.plan.factor == 1 {
            let t = seg.t0 + j as f64 * self.plan.period_s;
            seg.last_out_t = t;
            self.out_t.push(t);
            for (o, v) in self.out.iter_mut().zip(&self.scratch) {
                o.push(*v);
            }
            self.produced += 1;
            return;
        }
        for (b, v) in seg.buf.iter_mut().zip(&self.scratch) {
            b.push(*v);
        }
        self.filter_ready(false);
    }

    /// Produces every output whose filter window is complete (or, at the segment's end,
    /// every output up to its last intermediate point, extending the edge value).
    fn filter_ready(&mut self, at_end: bool) {
        let d = self.plan.factor as u64;
        let m = (self.plan.taps.len() / 2) as u64;
        let Some(seg) = self.seg.as_mut() else { return };
        if seg.next_j == 0 {
            return;
        }
        let last = seg.next_j - 1;
        loop {
            let c = seg.next_k * d;
            let complete = c + m <= last;
            if !(complete || (at_end && c <= last)) {
                break;
            }
            let lo = c as i64 - m as i64;
            let hi = c + m;
            for (ch, buf) in seg.buf.iter().enumerate() {
                let y = if lo >= seg.base as i64 && hi <= last {
                    let start = (lo as u64 - seg.base) as usize;
                    let window = &buf[start..start + self.plan.taps.len()];
                    dot(window, &self.plan.taps)
                } else {
                    let mut acc = 0.0;
                    for (i, tap) in self.plan.taps.iter().enumerate() {
                        let idx = (lo + i as i64).clamp(0, last as i64) as u64;
                        // Left of the buffer only happens before any trimming (base 0).
                        let at = idx.saturating_sub(seg.base) as usize;
                        acc += tap * buf[at.min(buf.len() - 1)];
                    }
                    acc
                };
                self.out[ch].push(y);
            }
            let t = seg.t0 + seg.next_k as f64 * self.plan.period_s;
            seg.last_out_t = t;
            self.out_t.push(t);
            self.produced += 1;
            seg.next_k += 1;
        }
        // Drop intermediate values no later window needs.
        let keep_from = (seg.next_k * d).saturating_sub(m);
        if keep_from > seg.base + 4096 {
            let cut = (keep_from - seg.base) as usize;
            for b in &mut seg.buf {
                b.drain(..cut);
            }
            seg.base = keep_from;
        }
    }

    fn end_segment(&mut self) {
        if self.plan.factor > 1 {
            self.filter_ready(true);
        }
        self.seg = None;
    }
}

/// Σ a·b in four independent lanes (a fixed order: deterministic).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0f64; 4];
    let (ca, ra) = a.as_chunks::<4>();
    let (cb, rb) = b.as_chunks::<4>();
    for (x, y) in ca.iter().zip(cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// Most distinct bins a [`PeriodHistogram`] keeps before it halves its resolution.
pub const MAX_PERIOD_BINS: usize = 1 << 16;

/// Sampling periods counted in bins of a resolution of 1 ns (coarsened by halves if more
/// than [`MAX_PERIOD_BINS`] distinct values occur), for the median period and the jitter in
/// bounded memory.
#[derive(Debug, Clone)]
pub struct PeriodHistogram {
    quantum_ns: u64,
    bins: std::collections::BTreeMap<u64, u64>,
    last: Option<(u64, u64)>,
    count: u64,
}

impl Default for PeriodHistogram {
    fn default() -> Self {
        Self {
            quantum_ns: 1,
            bins: std::collections::BTreeMap::new(),
            last: None,
            count: 0,
        }
    }
}

impl PeriodHistogram {
    /// An empty histogram.
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts one period (s, positive).
    #[inline]
    pub fn push(&mut self, period_s: f64) {
        let key = (period_s * 1e9 / self.quantum_ns as f64).round() as u64;
        self.count += 1;
        match &mut self.last {
            Some((k, n)) if *k == key => *n += 1,
            _ => {
                self.flush_last();
                self.last = Some((key, 1));
            }
        }
    }

    fn flush_last(&mut self) {
        if let Some((k, n)) = self.last.take() {
            *self.bins.entry(k).or_insert(0) += n;
            if self.bins.len() > MAX_PERIOD_BINS {
                self.quantum_ns *= 2;
                let old = std::mem::take(&mut self.bins);
                for (k, n) in old {
                    *self.bins.entry(k.div_ceil(2)).or_insert(0) += n;
                }
            }
        }
    }

    fn all(&self) -> std::collections::BTreeMap<u64, u64> {
        let mut bins = self.bins.clone();
        if let Some((k, n)) = self.last {
            *bins.entry(k).or_insert(0) += n;
        }
        bins
    }

    /// Periods counted.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The bin width (s).
    pub fn resolution_s(&self) -> f64 {
        self.quantum_ns as f64 / 1e9
    }

    /// The (lower) median period (s), to the bin width; `None` when empty.
    pub fn median_s(&self) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let target = (self.count - 1) / 2;
        let mut seen = 0u64;
        for (k, n) in self.all() {
            seen += n;
            if seen > target {
                return Some((k * self.quantum_ns) as f64 / 1e9);
            }
        }
        None
    }

    /// Over the periods up to `limit_s`: the root-mean-square deviation from `center_s`,
    /// the smallest and the largest period (s), and how many there are.
    pub fn spread_s(&self, center_s: f64, limit_s: f64) -> (f64, f64, f64, u64) {
        let (mut ss, mut n, mut lo, mut hi) = (0.0, 0u64, f64::INFINITY, 0.0f64);
        for (k, c) in self.all() {
            let p = (k * self.quantum_ns) as f64 / 1e9;
            if p > limit_s {
                break;
            }
            ss += c as f64 * (p - center_s) * (p - center_s);
            n += c;
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let rms = if n > 0 { (ss / n as f64).sqrt() } else { 0.0 };
        (rms, lo, hi, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(plan: GridPlan, t: &[f64], x: &[f64]) -> (Vec<f64>, Vec<f64>, Resampler) {
        let mut r = Resampler::new(plan, 1);
        for (i, (&t, &x)) in t.iter().zip(x).enumerate() {
            r.push(i as u64 + 1, t, &[x]);
        }
        r.finish();
        let n = r.ready();
        let (ot, mut ox) = r.take(n);
        (ot, ox.remove(0), r)
    }

    /// A uniform record at the grid rate comes out with its values bit for bit.
    #[test]
    fn uniform_input_passes_through() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 1e-3).collect();
        let x: Vec<f64> = t.iter().map(|t| 9.81 + (40.0 * t).sin()).collect();
        let (ot, ox, r) = run(GridPlan::new(1e-3, 1e-3), &t, &x);
        assert_eq!(ox, x);
        assert_eq!(ot.len(), t.len());
        for (a, b) in ot.iter().zip(&t) {
            assert!((a - b).abs() < 1e-15);
        }
        assert!(r.unchanged());
        assert!(r.gaps().is_empty());
    }

    /// Jittered times, a signal that is linear in time: the first-order hold is exact.
    #[test]
    fn linear_signal_is_exact_under_jitter() {
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let t: Vec<f64> = (0..5000).map(|i| i as f64 * 1e-2 + 3e-3 * rnd()).collect();
        let f = |t: f64| 9.80665 + 2.5 * t;
        let x: Vec<f64> = t.iter().map(|&t| f(t)).collect();
        let (ot, ox, r) = run(GridPlan::new(1e-2, 1e-2), &t, &x);
        assert!(!r.unchanged());
        assert!(ot.windows(2).all(|w| (w[1] - w[0] - 1e-2).abs() < 1e-12));
        for (t, x) in ot.iter().zip(&ox) {
            assert!((x - f(*t)).abs() < 1e-12, "{t}: {x} vs {}", f(*t));
        }
        assert!(*ot.last().unwrap() <= *t.last().unwrap() + 1e-8);
    }

    /// The anti-aliasing filter: flat pass band, deep stop band, unit DC gain, symmetric.
    #[test]
    fn lowpass_response() {
        for d in [2usize, 3, 5, 10, 50] {
            let taps = lowpass_taps(d);
            let m = taps.len() / 2;
            assert_eq!(taps.len(), 2 * (27.5 * d as f64).ceil() as usize + 1);
            for i in 0..m {
                assert_eq!(taps[i], taps[taps.len() - 1 - i]);
            }
            assert!((taps.iter().sum::<f64>() - 1.0).abs() < 1e-14);
            // |H(f)| with f in cycles per intermediate sample; the output rate is 1/d.
            let gain = |f: f64| {
                let (mut re, mut im) = (0.0, 0.0);
                for (i, tap) in taps.iter().enumerate() {
                    let w = 2.0 * std::f64::consts::PI * f * (i as f64 - m as f64);
                    re += tap * w.cos();
                    im += tap * w.sin();
                }
                (re * re + im * im).sqrt()
            };
            let out = 1.0 / d as f64;
            for i in 0..=100 {
                let f = 0.4 * out * i as f64 / 100.0;
                assert!((gain(f) - 1.0).abs() < 1e-3, "d {d}: pass {f}: {}", gain(f));
            }
            let cut = gain(AA_CUTOFF_OF_RATE * out);
            assert!((cut - 0.5).abs() < 0.05, "d {d}: -6 dB point {cut}");
            for i in 0..=400 {
                let f = 0.5 * out + (0.5 - 0.5 * out) * i as f64 / 400.0;
                assert!(
                    gain(f) < 10f64.powf(-70.0 / 20.0),
                    "d {d}: stop {f}: {}",
                    gain(f)
                );
            }
        }
    }

    /// Going down in rate: a tone in the pass band keeps its amplitude and phase (no delay);
    /// a tone above the new Nyquist frequency is gone instead of aliased; the mean stays.
    #[test]
    fn downsampling_is_zero_phase_and_anti_aliased() {
        let fs = 1000.0;
        let t: Vec<f64> = (0..20_000).map(|i| i as f64 / fs).collect();
        let pass = |t: f64| 9.80665 + (2.0 * std::f64::consts::PI * 5.0 * t).sin();
        let alias = |t: f64| 0.5 * (2.0 * std::f64::consts::PI * 140.0 * t).sin();
        let x: Vec<f64> = t.iter().map(|&t| pass(t) + alias(t)).collect();
        let plan = GridPlan::new(1.0 / fs, 1.0 / 200.0);
        assert_eq!(plan.factor, 5);
        assert!((plan.cutoff_hz().unwrap() - 90.0).abs() < 1e-9);
        let (ot, ox, r) = run(plan, &t, &x);
        assert!(!r.unchanged());
        assert_eq!(ot.len(), 4000);
        // Away from the ends (half a filter), the output is the 5 Hz tone alone.
        let m = r.plan().taps.len() / 2 / 5 + 2;
        let mut worst: f64 = 0.0;
        for (t, x) in ot.iter().zip(&ox).skip(m).take(ot.len() - 2 * m) {
            worst = worst.max((x - pass(*t)).abs());
        }
        assert!(worst < 2e-3, "largest error {worst}");
        let mean = crate::offset::record_mean(&ox).unwrap();
        assert!((mean - 9.80665).abs() < 1e-3, "{mean}");
    }

    /// A step over 3 periods is a gap: nothing in it, the grid restarts on the next sample.
    #[test]
    fn gaps_split_the_grid() {
        let mut t: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        t.extend((0..100).map(|i| 1.5 + 0.003 + i as f64 * 0.01));
        let x: Vec<f64> = t.iter().map(|t| 2.0 * t).collect();
        let (ot, ox, r) = run(GridPlan::new(0.01, 0.01), &t, &x);
        assert_eq!(r.gaps().len(), 1);
        let g = r.gaps()[0];
        assert_eq!(g.row, 101);
        assert!((g.t_before_s - 0.99).abs() < 1e-12);
        assert_eq!(g.t_after_s, 1.503);
        assert_eq!(g.missing_samples, 50);
        assert_eq!(ot.len(), 200);
        assert!(ot.iter().all(|t| *t <= 0.99 + 1e-9 || *t >= 1.503));
        assert_eq!(ot[100], 1.503);
        for (t, x) in ot.iter().zip(&ox) {
            assert!((x - 2.0 * t).abs() < 1e-12);
        }
        // Going down in rate: the gap starts after the last output of the segment.
        let (ot, _, r) = run(GridPlan::new(0.01, 0.05), &t, &x);
        assert_eq!(r.gaps().len(), 1);
        let g = r.gaps()[0];
        let last_before = ot.iter().copied().filter(|t| *t < 1.0).fold(0.0, f64::max);
        assert_eq!(g.t_before_s, last_before);
        assert!((g.t_before_s - 0.95).abs() < 1e-12, "{}", g.t_before_s);
        assert_eq!(g.t_after_s, 1.503);
        // A step of 2.5 periods is not a gap: it is interpolated.
        let t2 = [0.0, 0.01, 0.035, 0.045];
        let (ot, _, r) = run(GridPlan::new(0.01, 0.01), &t2, &[0.0, 1.0, 2.0, 3.0]);
        assert!(r.gaps().is_empty());
        assert_eq!(ot.len(), 5);
    }

    #[test]
    fn period_histogram_median_and_spread() {
        let mut h = PeriodHistogram::new();
        for p in [1e-3, 1e-3, 1.1e-3, 0.9e-3, 1e-3, 5.0] {
            h.push(p);
        }
        assert_eq!(h.median_s(), Some(1e-3));
        let (rms, lo, hi, n) = h.spread_s(1e-3, 3e-3);
        assert_eq!(n, 5);
        assert!((rms - (2.0f64 * 1e-8 / 5.0).sqrt()).abs() < 1e-12);
        assert!((lo - 0.9e-3).abs() < 1e-15 && (hi - 1.1e-3).abs() < 1e-15);
        // Many distinct periods: the resolution coarsens, memory stays bounded.
        let mut h = PeriodHistogram::new();
        for i in 0..300_000u64 {
            h.push(1e-3 + (i % 200_000) as f64 * 1e-9);
        }
        assert!(h.resolution_s() > 1e-9);
        assert!(h.bins.len() <= MAX_PERIOD_BINS + 1);
        let med = h.median_s().unwrap();
        assert!((med - 1.075e-3).abs() < 2e-8, "{med}");
    }
}
