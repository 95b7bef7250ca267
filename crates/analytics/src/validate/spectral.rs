//! Transmissibility from two time series: the H1 estimator with Welch averaging.
//!
//! With `x` the drive (input) signal and `y` the measured (output) one, both on one uniform
//! grid at `fs` Hz:
//!
//! - The record is cut into **segments** of `N` samples (a power of two), overlapping by
//!   [`DEFAULT_OVERLAP`] = 50 %. A segment never spans a gap of the record. By default
//!   ([`WelchSettings::auto`]) `N` is the longest power of two, up to the one nearest
//!   [`MAX_AUTO_SEGMENT_S`] = 16 s, that still gives [`AUTO_MIN_SEGMENTS`] = 8 segments:
//!   long segments because the window's leakage flattens a resonance (with Hann, the peak of
//!   |H|² drops by about `(1.5 / T)² / (3 B_r²)` for segments of `T` s and a resonance
//!   `B_r` Hz wide: ~1 % at 16 s for the occupant's resonance near 3 Hz, 13 % at 4 s, which
//!   a fit reads as too much damping), and enough of them to average the random error down.
//!   `--segment-s` sets the length instead.
//! - Each segment has its mean removed (this also removes gravity and bias) and is
//!   multiplied by a periodic **Hann window** `w[n] = ½ − ½ cos(2π n / N)`; then its DFT
//!   `X_k`, `Y_k` is taken.
//! - Averaged over the segments: `S_xx = Σ |X_k|²`, `S_yy = Σ |Y_k|²`,
//!   `S_xy = Σ conj(X_k) Y_k` (the common scale factors cancel in what follows).
//! - **H1** = `S_xy / S_xx` (unbiased by noise on the output `y`; noise on the input biases
//!   it low by `S_xx / (S_xx + S_nn)`), its magnitude the transmissibility |a_y / a_x| and
//!   its argument the phase.
//! - **Coherence** `γ² = |S_xy|² / (S_xx S_yy)`, between 0 and 1: the fraction of the
//!   output's power that is linearly explained by the input. A bin whose coherence is
//!   under [`DEFAULT_MIN_COHERENCE`] = 0.8 is excluded from the comparison and the fit, and
//!   reported (noise, a nonlinearity or a second input dominates there). With `n_d`
//!   segments the random error of |H1| is about `√(1 − γ²) / (γ √(2 n_d))` (Bendat and
//!   Piersol), 6 % at γ² = 0.8 with 20 segments; at least [`MIN_SEGMENTS`] are required.
//! - **Frequency range**: the bins from [`DEFAULT_F_MIN_HZ`] = 0.5 Hz to
//!   [`DEFAULT_F_MAX_HZ`] = 11 Hz (the paper's Fig. 2 range) are kept.

use num_complex::Complex64;

use super::MeasuredCurve;
use crate::AnalyticsError;

/// Longest segment the automatic choice takes (s; the nearest power of two of samples).
pub const MAX_AUTO_SEGMENT_S: f64 = 16.0;
/// Segments the automatic choice keeps at least, when the record allows.
pub const AUTO_MIN_SEGMENTS: usize = 8;
/// Default segment overlap (fraction).
pub const DEFAULT_OVERLAP: f64 = 0.5;
/// Bins with a coherence under this are excluded (default).
pub const DEFAULT_MIN_COHERENCE: f64 = 0.8;
/// Lowest frequency compared (Hz, default).
pub const DEFAULT_F_MIN_HZ: f64 = 0.5;
/// Highest frequency compared (Hz, default).
pub const DEFAULT_F_MAX_HZ: f64 = 11.0;
/// Fewest segments averaged.
pub const MIN_SEGMENTS: usize = 4;

/// Settings of the estimator (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WelchSettings {
    /// Sampling rate (Hz).
    pub fs_hz: f64,
    /// Samples per segment (a power of two).
    pub segment_samples: usize,
    /// Overlap of consecutive segments (fraction, 0 ≤ overlap < 1).
    pub overlap: f64,
    /// Lowest frequency kept (Hz).
    pub f_min_hz: f64,
    /// Highest frequency kept (Hz).
    pub f_max_hz: f64,
    /// Bins with a coherence under this are excluded.
    pub min_coherence: f64,
}

impl WelchSettings {
    /// The defaults at `fs_hz`, with segments of at least `segment_s` seconds (rounded up to
    /// a power-of-two number of samples).
    pub fn new(fs_hz: f64, segment_s: f64) -> Result<Self, AnalyticsError> {
        let bad = |reason: String| AnalyticsError::BadMeasured {
            origin: "transfer estimate".into(),
            reason,
        };
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(bad(format!("sampling rate {fs_hz} Hz must be positive")));
        }
        if !(segment_s.is_finite() && segment_s > 0.0 && segment_s * fs_hz <= (1u64 << 24) as f64) {
            return Err(bad(format!(
                "segment length {segment_s} s must be positive and at most 2^24 samples"
            )));
        }
        let n = ((segment_s * fs_hz).ceil() as usize)
            .max(8)
            .next_power_of_two();
        Ok(Self {
            fs_hz,
            segment_samples: n,
            overlap: DEFAULT_OVERLAP,
            f_min_hz: DEFAULT_F_MIN_HZ,
            f_max_hz: DEFAULT_F_MAX_HZ,
            min_coherence: DEFAULT_MIN_COHERENCE,
        })
    }

    /// The defaults at `fs_hz` with the segment length chosen from the record: the longest
    /// power of two up to the one nearest [`MAX_AUTO_SEGMENT_S`] that gives at least
    /// [`AUTO_MIN_SEGMENTS`] segments over `stretches` (the lengths in samples of the
    /// record's stretches without a gap), or the shortest (8 samples) if none does.
    pub fn auto(fs_hz: f64, stretches: &[usize]) -> Result<Self, AnalyticsError> {
        let mut s = Self::new(fs_hz, MAX_AUTO_SEGMENT_S)?;
        // The power of two nearest to 16 s.
        let mut n = 1usize << ((MAX_AUTO_SEGMENT_S * fs_hz).log2().round().clamp(3.0, 24.0) as u32);
        let count = |n: usize| -> usize {
            let step = (n / 2).max(1);
            stretches
                .iter()
                .filter(|&&l| l >= n)
                .map(|&l| (l - n) / step + 1)
                .sum()
        };
        while n > 8 && count(n) < AUTO_MIN_SEGMENTS {
            n /= 2;
        }
        s.segment_samples = n.max(8);
        Ok(s)
    }

    /// Segment duration (s).
    pub fn segment_s(&self) -> f64 {
        self.segment_samples as f64 / self.fs_hz
    }

    /// Frequency resolution (Hz).
    pub fn resolution_hz(&self) -> f64 {
        self.fs_hz / self.segment_samples as f64
    }
}

/// An in-place iterative radix-2 FFT of one power-of-two length.
#[derive(Debug, Clone)]
struct Fft {
    n: usize,
    twiddles: Vec<Complex64>,
}

impl Fft {
    fn new(n: usize) -> Self {
        let twiddles = (0..n / 2)
            .map(|k| Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * k as f64 / n as f64))
            .collect();
        Self { n, twiddles }
    }

    /// `X_k = Σ x_n e^{−2πi kn/N}`.
    fn process(&self, buf: &mut [Complex64]) {
        let n = self.n;
        let bits = n.trailing_zeros();
        for i in 0..n {
            let j = i.reverse_bits() >> (usize::BITS - bits);
            if j > i {
                buf.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let stride = n / len;
            for start in (0..n).step_by(len) {
                for k in 0..len / 2 {
                    let w = self.twiddles[k * stride];
                    let a = buf[start + k];
                    let b = buf[start + k + len / 2] * w;
                    buf[start + k] = a + b;
                    buf[start + k + len / 2] = a - b;
                }
            }
            len *= 2;
        }
    }
}

/// Welch-averaged spectra of two signals, fed in contiguous stretches.
#[derive(Debug, Clone)]
pub struct H1Welch {
    s: WelchSettings,
    fft: Fft,
    window: Vec<f64>,
    step: usize,
    k_lo: usize,
    k_hi: usize,
    bx: Vec<f64>,
    by: Vec<f64>,
    sxx: Vec<f64>,
    syy: Vec<f64>,
    sxy: Vec<Complex64>,
    segments: usize,
    scratch: Vec<Complex64>,
}

impl H1Welch {
    /// An estimator with `settings`.
    pub fn new(settings: WelchSettings) -> Result<Self, AnalyticsError> {
        let bad = |reason: String| AnalyticsError::BadMeasured {
            origin: "transfer estimate".into(),
            reason,
        };
        let n = settings.segment_samples;
        if !n.is_power_of_two() || n < 8 {
            return Err(bad(format!(
                "segment of {n} samples: use a power of two >= 8"
            )));
        }
        if !(0.0..0.95).contains(&settings.overlap) {
            return Err(bad(format!(
                "overlap {} must be at least 0 and under 0.95",
                settings.overlap
            )));
        }
        if !(0.0..=1.0).contains(&settings.min_coherence) {
            return Err(bad(format!(
                "coherence threshold {} must lie in 0..1",
                settings.min_coherence
            )));
        }
        let res = settings.resolution_hz();
        let k_lo = ((settings.f_min_hz / res).ceil() as usize).max(1);
        let k_hi = ((settings.f_max_hz / res).floor() as usize).min(n / 2);
        if !(settings.f_min_hz.is_finite() && settings.f_max_hz.is_finite()) || k_hi < k_lo {
            return Err(bad(format!(
                "frequency range {}..{} Hz holds no bin of {res:.4} Hz (segments of {:.3} s, {} Hz Nyquist)",
                settings.f_min_hz,
                settings.f_max_hz,
                settings.segment_s(),
                settings.fs_hz / 2.0
            )));
        }
        let window = (0..n)
            .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
            .collect();
        let step = ((n as f64 * (1.0 - settings.overlap)).round() as usize).clamp(1, n);
        let bins = k_hi - k_lo + 1;
        Ok(Self {
            s: settings,
            fft: Fft::new(n),
            window,
            step,
            k_lo,
            k_hi,
            bx: Vec::with_capacity(2 * n),
            by: Vec::with_capacity(2 * n),
            sxx: vec![0.0; bins],
            syy: vec![0.0; bins],
            sxy: vec![Complex64::new(0.0, 0.0); bins],
            segments: 0,
            scratch: vec![Complex64::new(0.0, 0.0); n],
        })
    }

    /// The settings.
    pub fn settings(&self) -> &WelchSettings {
        &self.s
    }

    /// Appends samples that follow the previous ones without a gap (`x` the drive, `y` the
    /// measured signal, equal lengths; extra samples of the longer are ignored).
    pub fn push(&mut self, x: &[f64], y: &[f64]) {
        let n = x.len().min(y.len());
        self.bx.extend_from_slice(&x[..n]);
        self.by.extend_from_slice(&y[..n]);
        let len = self.s.segment_samples;
        let mut start = 0;
        while self.bx.len() - start >= len {
            self.segment(start);
            start += self.step;
        }
        self.bx.drain(..start);
        self.by.drain(..start);
    }

    /// A gap: the samples since the last complete segment are dropped, the next segment
    /// starts with the next sample.
    pub fn restart(&mut self) {
        self.bx.clear();
        self.by.clear();
    }

    /// Segments averaged so far.
    pub fn segments(&self) -> usize {
        self.segments
    }

    fn segment(&mut self, start: usize) {
        let n = self.s.segment_samples;
        let x = &self.bx[start..start + n];
        let y = &self.by[start..start + n];
        let mx = x.iter().sum::<f64>() / n as f64;
        let my = y.iter().sum::<f64>() / n as f64;
        for (i, z) in self.scratch.iter_mut().enumerate() {
            let w = self.window[i];
            *z = Complex64::new((x[i] - mx) * w, (y[i] - my) * w);
        }
        self.fft.process(&mut self.scratch);
        // Two real transforms from one complex one: Z = X + iY.
        for k in self.k_lo..=self.k_hi {
            let zk = self.scratch[k];
            let zn = self.scratch[(n - k) % n].conj();
            let xk = (zk + zn) * 0.5;
            let yk = (zk - zn) * Complex64::new(0.0, -0.5);
            let b = k - self.k_lo;
            self.sxx[b] += xk.norm_sqr();
            self.syy[b] += yk.norm_sqr();
            self.sxy[b] += xk.conj() * yk;
        }
        self.segments += 1;
    }

    /// The estimate over the segments averaged; refused with fewer than [`MIN_SEGMENTS`].
    pub fn finish(&self) -> Result<TransferEstimate, AnalyticsError> {
        if self.segments < MIN_SEGMENTS {
            return Err(AnalyticsError::BadMeasured {
                origin: "transfer estimate".into(),
                reason: format!(
                    "only {} segment(s) of {:.3} s without a gap; the estimate averages at least {MIN_SEGMENTS} (a longer record, or a shorter --segment-s)",
                    self.segments,
                    self.s.segment_s()
                ),
            });
        }
        let res = self.s.resolution_hz();
        let mut e = TransferEstimate {
            settings: self.s,
            segments: self.segments,
            freq_hz: Vec::new(),
            magnitude: Vec::new(),
            phase_rad: Vec::new(),
            coherence: Vec::new(),
        };
        for (b, k) in (self.k_lo..=self.k_hi).enumerate() {
            let (sxx, syy, sxy) = (self.sxx[b], self.syy[b], self.sxy[b]);
            let h = if sxx > 0.0 {
                sxy / sxx
            } else {
                Complex64::new(f64::NAN, f64::NAN)
            };
            let coh = if sxx > 0.0 && syy > 0.0 {
                (sxy.norm_sqr() / (sxx * syy)).min(1.0)
            } else {
                0.0
            };
            e.freq_hz.push(k as f64 * res);
            e.magnitude.push(h.norm());
            e.phase_rad.push(h.arg());
            e.coherence.push(coh);
        }
        Ok(e)
    }
}

/// The H1 transmissibility estimate at every bin of the range (see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TransferEstimate {
    /// The settings used.
    pub settings: WelchSettings,
    /// Segments averaged.
    pub segments: usize,
    /// Bin frequencies (Hz).
    pub freq_hz: Vec<f64>,
    /// |H1|.
    pub magnitude: Vec<f64>,
    /// arg H1 (rad).
    pub phase_rad: Vec<f64>,
    /// Coherence γ².
    pub coherence: Vec<f64>,
}

impl TransferEstimate {
    /// True for the bins kept (coherence at least the threshold, a finite estimate).
    pub fn used(&self) -> Vec<bool> {
        self.coherence
            .iter()
            .zip(&self.magnitude)
            .map(|(c, m)| *c >= self.settings.min_coherence && m.is_finite())
            .collect()
    }

    /// The kept bins as a measured curve (for [`super::goodness_of_fit`] and the fit);
    /// refused when fewer than 2 bins are kept.
    pub fn curve(&self) -> Result<MeasuredCurve, AnalyticsError> {
        let used = self.used();
        let pick = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .zip(&used)
                .filter(|(_, u)| **u)
                .map(|(x, _)| *x)
                .collect()
        };
        let c = MeasuredCurve {
            freq_hz: pick(&self.freq_hz),
            ratio: pick(&self.magnitude),
        };
        if c.freq_hz.len() < 2 {
            return Err(AnalyticsError::BadMeasured {
                origin: "transfer estimate".into(),
                reason: format!(
                    "{} of {} bins in {}..{} Hz have a coherence of at least {} (the signals are hardly related there; check the channels, or lower --min-coherence)",
                    c.freq_hz.len(),
                    self.freq_hz.len(),
                    self.settings.f_min_hz,
                    self.settings.f_max_hz,
                    self.settings.min_coherence
                ),
            });
        }
        Ok(c)
    }
}

/// A recording's uniform grid and the gaps across which its reader restarted it (the
/// reader's own gap list: `wheelvib_ingest::AccelSummary::gaps`, so there is one gap rule).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingGrid {
    /// Grid interval (s).
    pub dt_s: f64,
    /// First grid time (s).
    pub t0_s: f64,
    /// Last grid time (s).
    pub t_end_s: f64,
    /// Each gap as (last grid time before it, first grid time after it), in order (s).
    pub gaps_s: Vec<(f64, f64)>,
}

impl RecordingGrid {
    /// Lengths (grid samples) of the stretches between gaps, for [`WelchSettings::auto`].
    pub fn stretches(&self) -> Vec<usize> {
        let mut edges = vec![self.t0_s];
        for (before, after) in &self.gaps_s {
            edges.push(*before);
            edges.push(*after);
        }
        edges.push(self.t_end_s);
        edges
            .chunks(2)
            .map(|w| ((w[1] - w[0]) / self.dt_s).round().max(0.0) as usize + 1)
            .collect()
    }
}

/// [`H1Welch`] over a whole recording read chunk by chunk: no segment spans one of the
/// grid's gaps (the estimator restarts at the first sample after each).
#[derive(Debug, Clone)]
pub struct RecordingH1 {
    h1: H1Welch,
    /// Midpoints of the gaps, in order: a sample past one starts a new stretch.
    restarts_s: Vec<f64>,
    next: usize,
}

impl RecordingH1 {
    /// An estimator with `settings` over `grid`.
    pub fn new(settings: WelchSettings, grid: &RecordingGrid) -> Result<Self, AnalyticsError> {
        Ok(Self {
            h1: H1Welch::new(settings)?,
            restarts_s: grid.gaps_s.iter().map(|(b, a)| 0.5 * (b + a)).collect(),
            next: 0,
        })
    }

    /// Appends grid samples in time order (`x` the drive, `y` the measured signal, the same
    /// length as `t_s`).
    pub fn push(&mut self, t_s: &[f64], x: &[f64], y: &[f64]) {
        let mut start = 0;
        while let Some(&restart) = self.restarts_s.get(self.next) {
            let Some(i) = t_s[start..].iter().position(|t| *t > restart) else {
                break;
            };
            let i = start + i;
            self.h1.push(&x[start..i], &y[start..i]);
            self.h1.restart();
            self.next += 1;
            start = i;
        }
        self.h1.push(&x[start..], &y[start..]);
    }

    /// The settings.
    pub fn settings(&self) -> &WelchSettings {
        self.h1.settings()
    }

    /// The estimate ([`H1Welch::finish`]).
    pub fn finish(&self) -> Result<TransferEstimate, AnalyticsError> {
        self.h1.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recording read in chunks of any size gives the estimate of its stretches fed one
    /// by one with a restart between them.
    #[test]
    fn a_recording_restarts_at_each_gap_whatever_the_chunks() {
        let fs = 100.0;
        let dt = 1.0 / fs;
        // Three stretches of 3000, 2000 and 2500 samples, gaps of 0.5 s and 2 s.
        let lens = [3000usize, 2000, 2500];
        let mut t = Vec::new();
        let mut t0 = 0.0;
        let mut gaps = Vec::new();
        for (k, n) in lens.iter().enumerate() {
            if k > 0 {
                let before = *t.last().unwrap();
                t0 = before + if k == 1 { 0.5 } else { 2.0 };
                gaps.push((before, t0));
            }
            t.extend((0..*n).map(|i| t0 + i as f64 * dt));
        }
        let x: Vec<f64> = (0..t.len())
            .map(|i| (i as f64 * 0.31).sin() + (i as f64 * 0.05).cos())
            .collect();
        let y: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(i, v)| 1.5 * v + 0.1 * (i as f64 * 0.7).sin())
            .collect();
        let grid = RecordingGrid {
            dt_s: dt,
            t0_s: t[0],
            t_end_s: *t.last().unwrap(),
            gaps_s: gaps,
        };
        assert_eq!(grid.stretches(), lens.to_vec());
        let settings = WelchSettings::new(fs, 2.56).unwrap();
        let mut expect = H1Welch::new(settings).unwrap();
        let mut at = 0;
        for n in lens {
            expect.push(&x[at..at + n], &y[at..at + n]);
            expect.restart();
            at += n;
        }
        let expect = expect.finish().unwrap();
        for chunk in [7usize, 1000, 2999, 3001, 8192] {
            let mut h1 = RecordingH1::new(settings, &grid).unwrap();
            for ((t, x), y) in t.chunks(chunk).zip(x.chunks(chunk)).zip(y.chunks(chunk)) {
                h1.push(t, x, y);
            }
            assert_eq!(h1.finish().unwrap(), expect, "chunks of {chunk}");
        }
        // Without the restarts segments would span the gaps: more of them.
        let mut joined = H1Welch::new(settings).unwrap();
        joined.push(&x, &y);
        assert!(joined.segments() > expect.segments);
    }

    #[test]
    fn fft_equals_the_dft() {
        let n = 64;
        let x: Vec<Complex64> = (0..n)
            .map(|i| Complex64::new((i as f64 * 0.37).sin(), (i as f64 * 1.3).cos() - 0.2))
            .collect();
        let mut y = x.clone();
        Fft::new(n).process(&mut y);
        for (k, yk) in y.iter().enumerate() {
            let want: Complex64 = x
                .iter()
                .enumerate()
                .map(|(j, xj)| {
                    xj * Complex64::from_polar(
                        1.0,
                        -2.0 * std::f64::consts::PI * (k * j) as f64 / n as f64,
                    )
                })
                .sum();
            assert!((yk - want).norm() < 1e-12, "bin {k}");
        }
    }

    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    /// y = a known FIR filter of x (white noise): H1 gives its frequency response, the
    /// coherence is 1; noise on the output lowers the coherence, not |H1|.
    #[test]
    fn h1_recovers_a_known_filter() {
        let fs = 100.0;
        let mut s = 1u64;
        let x: Vec<f64> = (0..40_000).map(|_| lcg(&mut s)).collect();
        // y[n] = 0.5 x[n] + 0.3 x[n-1] - 0.2 x[n-2] + 9.81
        let y: Vec<f64> = (0..x.len())
            .map(|i| {
                let at = |d: usize| if i >= d { x[i - d] } else { 0.0 };
                0.5 * at(0) + 0.3 * at(1) - 0.2 * at(2) + 9.81
            })
            .collect();
        let mut settings = WelchSettings::new(fs, 2.56).unwrap();
        settings.f_min_hz = 0.0;
        // The filter has a zero at 50 Hz (0.5 - 0.3 - 0.2): stay below it.
        settings.f_max_hz = 45.0;
        assert_eq!(settings.segment_samples, 256);
        let mut h = H1Welch::new(settings).unwrap();
        for (a, b) in x.chunks(777).zip(y.chunks(777)) {
            h.push(a, b);
        }
        let e = h.finish().unwrap();
        assert_eq!(e.segments, (40_000 - 256) / 128 + 1);
        for (i, f) in e.freq_hz.iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * f / fs;
            let want = Complex64::new(0.5, 0.0)
                + Complex64::from_polar(0.3, -w)
                + Complex64::from_polar(-0.2, -2.0 * w);
            // Window leakage of a short FIR is tiny: a few parts in 1e3.
            assert!((e.magnitude[i] - want.norm()).abs() < 5e-3, "{f} Hz");
            assert!(e.coherence[i] > 0.99, "{f} Hz: {}", e.coherence[i]);
        }
        // Output noise as large as the signal: coherence near 1/2, |H1| unbiased.
        let mut s = 2u64;
        let yn: Vec<f64> = y.iter().map(|v| v + 0.5 * lcg(&mut s)).collect();
        let mut h = H1Welch::new(settings).unwrap();
        h.push(&x, &yn);
        let e = h.finish().unwrap();
        let mean_coh = e.coherence.iter().sum::<f64>() / e.coherence.len() as f64;
        assert!(mean_coh < 0.8 && mean_coh > 0.2, "{mean_coh}");
        let used = e.used();
        assert!(used.iter().filter(|u| !**u).count() > 0);
    }

    #[test]
    fn automatic_segments_are_long_but_many() {
        // 240 s at 500 Hz: 16 s (8192 samples) gives 28 segments.
        assert_eq!(
            WelchSettings::auto(500.0, &[120_000])
                .unwrap()
                .segment_samples,
            8192
        );
        // 30 s at 1 kHz: 16 s gives 2, 8 s gives 6, 4 s (4096) gives 13.
        assert_eq!(
            WelchSettings::auto(1000.0, &[30_001])
                .unwrap()
                .segment_samples,
            4096
        );
        // Stretches between gaps count separately.
        let split = WelchSettings::auto(1000.0, &[15_000, 15_000]).unwrap();
        assert_eq!(split.segment_samples, 4096);
        assert_eq!(
            WelchSettings::auto(100.0, &[50]).unwrap().segment_samples,
            8
        );
    }

    #[test]
    fn short_records_and_gaps_are_refused() {
        let settings = WelchSettings::new(100.0, 4.0).unwrap();
        assert_eq!(settings.segment_samples, 512);
        let mut h = H1Welch::new(settings).unwrap();
        let x = vec![1.0; 1000];
        // Two stretches of 1000 samples with a gap between: 2 + 2 segments.
        h.push(&x, &x);
        h.restart();
        h.push(&x, &x);
        assert_eq!(h.segments(), 4);
        h.restart();
        h.push(&x[..300], &x[..300]);
        assert_eq!(h.segments(), 4);
        let mut h = H1Welch::new(settings).unwrap();
        h.push(&x, &x);
        let e = h.finish().unwrap_err();
        assert!(e.to_string().contains("only 2 segment"), "{e}");
    }
}
