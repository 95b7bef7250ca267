//! Per-window summaries and the cheap frequency estimate behind the `windows` table's
//! `<link>_dominant_freq_hz` columns: Rice's r.m.s. frequency ([`rms_freq_hz`]), not a
//! spectral peak (the columns keep their public name).

use crate::kernel::{Madd, Plain};
use crate::{ResponseChunk, WindowSummary};

/// Rice's r.m.s. frequency of a uniformly sampled signal, Hz (the spectral r.m.s.
/// frequency, which equals Rice's zero-crossing rate of a Gaussian signal):
/// `f = asin(sqrt(ρ) / 2) / (π dt)` with `ρ = mean((x_k − x_{k−1})²) / var(x)`.
///
/// For a pure sine of any amplitude, offset and phase over whole periods this is its
/// frequency exactly (the `asin` undoes the sampling of the difference; a partial period at
/// the window's end biases it slightly); for a mixture it is the r.m.s. frequency
/// of the spectrum (the square root of the power-weighted mean of f²), which equals the
/// mean zero-crossing rate of a Gaussian signal and leans towards the components carrying
/// the most velocity. One vectorised pass; no hysteresis or thresholds. Returns 0 for a
/// constant signal or fewer than three samples.
pub fn rms_freq_hz(dt_s: f64, x: &[f64]) -> f64 {
    let st = Stats::of(x);
    st.rms_freq_hz(dt_s)
}

/// One-pass statistics of a window: peak |x| with the index of its first occurrence, and
/// the sums behind the r.m.s. frequency.
#[derive(Clone, Copy, Debug)]
struct Stats {
    peak: f64,
    /// First index where `|x| == peak` (0 for an empty or all-NaN window).
    peak_at: usize,
    n: usize,
    sum_d: f64,
    sum_d2: f64,
    sum_diff2: f64,
}

/// Interleaved lanes of the window statistics.
const LANES: usize = 16;

impl Stats {
    fn of(x: &[f64]) -> Self {
        Self::of_with::<Plain>(x)
    }

    /// Sums and peak over `L` interleaved lanes (lane `l` takes `k ≡ l + 1 mod L`), the
    /// lanes combined pairwise, then the remainder in order. Each lane keeps the first
    /// index of its own peak (strictly greater replaces), so the first occurrence overall is
    /// the smallest such index among the lanes that reach the overall peak.
    ///
    /// Three passes over `x` (peak; mean and mean square; squared differences), each with
    /// few enough accumulators to stay in the 16 vector registers of AVX2: every lane's
    /// operations and their order are those of one pass doing all three.
    #[inline(always)]
    fn of_with<M: Madd>(x: &[f64]) -> Self {
        let (peak, peak_at) = Self::peak_of(x);
        let (sum_d, sum_d2) = Self::sums_d::<M>(x);
        Stats {
            peak,
            peak_at,
            n: x.len(),
            sum_d,
            sum_d2,
            sum_diff2: Self::sum_diff2::<M>(x),
        }
    }

    /// Lanes over `k = 1..=body` (whole chunks of `L`), and `body`.
    #[inline(always)]
    fn body(x: &[f64]) -> (&[f64], &[f64], usize) {
        let diffs = x.len().saturating_sub(1);
        let body = diffs / LANES * LANES;
        let cur = x.get(1..1 + body).unwrap_or(&[]);
        let prev = x.get(..body).unwrap_or(&[]);
        (cur, prev, body)
    }

    /// Peak |x| and the first index where it occurs.
    #[inline(always)]
    fn peak_of(x: &[f64]) -> (f64, usize) {
        const L: usize = LANES;
        let (cur_all, _, body) = Self::body(x);
        let mut peak = [0.0f64; L];
        // The chunk of each lane's peak as a double (exact below 2^53): lane `l` of chunk
        // `c` is sample `1 + l + L c`.
        let mut at = [0.0f64; L];
        let mut chunk = 0.0f64;
        for cur in cur_all.chunks_exact(L) {
            for l in 0..L {
                let a = cur[l].abs();
                let up = a > peak[l];
                at[l] = if up { chunk } else { at[l] };
                peak[l] = if up { a } else { peak[l] };
            }
            chunk += 1.0;
        }
        let x0 = x.first().copied().unwrap_or(0.0);
        let (mut best, mut best_at) = (x0.abs(), 0);
        // `x0` wins ties (index 0); a NaN `x0` never compares greater, like the lanes.
        if best.is_nan() {
            best = 0.0;
        }
        for l in 0..L {
            let at_l = 1 + l + L * at[l] as usize;
            if peak[l] > best || (peak[l] == best && peak[l] > 0.0 && at_l < best_at) {
                best = peak[l];
                best_at = at_l;
            }
        }
        for (k, v) in x.iter().enumerate().skip(1 + body) {
            if v.abs() > best {
                best = v.abs();
                best_at = k;
            }
        }
        (best, best_at)
    }

    /// `Σ (x_k − x_0)` and `Σ (x_k − x_0)²` over `k ≥ 1`.
    #[inline(always)]
    fn sums_d<M: Madd>(x: &[f64]) -> (f64, f64) {
        const L: usize = LANES;
        let (cur_all, _, body) = Self::body(x);
        let x0 = x.first().copied().unwrap_or(0.0);
        let mut sd = [0.0f64; L];
        let mut sd2 = [0.0f64; L];
        for cur in cur_all.chunks_exact(L) {
            for l in 0..L {
                let d = cur[l] - x0;
                sd[l] += d;
                sd2[l] = M::madd(d, d, sd2[l]);
            }
        }
        let (mut sum_d, mut sum_d2) = (tree_sum(&sd), tree_sum(&sd2));
        for v in x.iter().skip(1 + body) {
            let d = v - x0;
            sum_d += d;
            sum_d2 = M::madd(d, d, sum_d2);
        }
        (sum_d, sum_d2)
    }

    /// `Σ (x_k − x_{k−1})²` over `k ≥ 1`.
    #[inline(always)]
    fn sum_diff2<M: Madd>(x: &[f64]) -> f64 {
        const L: usize = LANES;
        let (cur_all, prev_all, body) = Self::body(x);
        let mut sdf = [0.0f64; L];
        for (cur, prev) in cur_all.chunks_exact(L).zip(prev_all.chunks_exact(L)) {
            for l in 0..L {
                let df = cur[l] - prev[l];
                sdf[l] = M::madd(df, df, sdf[l]);
            }
        }
        let mut sum = tree_sum(&sdf);
        for w in x.windows(2).skip(body) {
            let df = w[1] - w[0];
            sum = M::madd(df, df, sum);
        }
        sum
    }

    fn rms_freq_hz(&self, dt_s: f64) -> f64 {
        if self.n < 3 {
            return 0.0;
        }
        let n = self.n as f64;
        let var = self.sum_d2 / n - (self.sum_d / n).powi(2);
        let msd = self.sum_diff2 / (n - 1.0);
        if !(var > 0.0 && msd > 0.0) {
            return 0.0;
        }
        let rho = (msd / var).min(4.0);
        (rho.sqrt() / 2.0).asin() / (std::f64::consts::PI * dt_s)
    }
}

/// Peak |x| and the time of its first occurrence.
pub fn peak_abs(t_s: &[f64], x: &[f64]) -> (f64, f64) {
    let mut best = (0.0, t_s.first().copied().unwrap_or(f64::NAN));
    for (&t, &v) in t_s.iter().zip(x) {
        if v.abs() > best.0 {
            best = (v.abs(), t);
        }
    }
    best
}

/// Pairwise sum of 16 lanes in a fixed order.
#[inline(always)]
fn tree_sum(v: &[f64; 16]) -> f64 {
    let h: [f64; 8] = std::array::from_fn(|i| v[i] + v[i + 8]);
    let q: [f64; 4] = std::array::from_fn(|i| h[i] + h[i + 4]);
    (q[0] + q[2]) + (q[1] + q[3])
}

#[inline(always)]
pub(crate) fn summarize<M: Madd>(chunk: &ResponseChunk, window: u64) -> WindowSummary {
    let schema = &chunk.schema;
    let t = chunk.t_s();
    let nl = schema.n_links();
    let mut link_peak_rel_m = Vec::with_capacity(nl);
    let mut link_peak_t_s = Vec::with_capacity(nl);
    let mut link_dominant_freq_hz = Vec::with_capacity(nl);
    let dt_s = if t.len() > 1 {
        (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64
    } else {
        0.0
    };
    for j in 0..nl {
        if !schema.is_solved(schema.col_link(j)) {
            link_peak_rel_m.push(f64::NAN);
            link_peak_t_s.push(f64::NAN);
            link_dominant_freq_hz.push(f64::NAN);
            continue;
        }
        let col = chunk.column(schema.col_link(j));
        let st = Stats::of_with::<M>(col);
        link_peak_rel_m.push(st.peak);
        link_peak_t_s.push(t.get(st.peak_at).copied().unwrap_or(f64::NAN));
        link_dominant_freq_hz.push(st.rms_freq_hz(dt_s));
    }
    let strain = chunk.strain();
    let abdomen_pelvis_peak_strain = if strain.first().is_some_and(|v| v.is_nan()) {
        f64::NAN
    } else {
        Stats::peak_of(strain).0
    };
    WindowSummary {
        window,
        t_start_s: t.first().copied().unwrap_or(f64::NAN),
        t_end_s: t.last().copied().unwrap_or(f64::NAN),
        link_peak_rel_m,
        link_peak_t_s,
        link_dominant_freq_hz,
        abdomen_pelvis_peak_strain,
        measured: Vec::new(),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn rms_frequency_of_a_sine_is_exact() {
        let dt = 1e-3;
        for n in [3usize, 4, 5, 101, 2000, 2003] {
            for f in [1.3, 2.0, 7.5, 40.0, 300.0] {
                let x: Vec<f64> = (0..n)
                    .map(|i| {
                        0.3 + 2.0 * (2.0 * std::f64::consts::PI * f * i as f64 * dt + 0.4).sin()
                    })
                    .collect();
                let est = rms_freq_hz(dt, &x);
                if n == 2000 {
                    // Whole periods (all but 1.3 Hz): exact up to one sample's share; a
                    // partial period (1.3 Hz: 2.6 periods) biases by a few per cent.
                    let tol = if f == 1.3 { 0.03 } else { 1e-3 };
                    assert!((est - f).abs() < tol * f, "{n} {f}: {est}");
                }
                assert!(est.is_finite() && est >= 0.0);
                let st = Stats::of(&x);
                let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert_eq!(st.peak, peak, "peak over lanes and remainder");
            }
        }
        assert_eq!(rms_freq_hz(dt, &[1.0; 2000]), 0.0);
        assert_eq!(rms_freq_hz(dt, &[1.0, 2.0]), 0.0);
    }

    /// Peak and its first index against a plain scan: ties within and across lanes, the
    /// remainder, a peak at index 0, all zeros, NaN and an empty window.
    #[test]
    fn peak_index_is_the_first_occurrence() {
        let naive = |x: &[f64]| {
            let mut best = (0.0, 0);
            for (k, v) in x.iter().enumerate() {
                if v.abs() > best.0 {
                    best = (v.abs(), k);
                }
            }
            best
        };
        let mut cases: Vec<Vec<f64>> = vec![vec![], vec![0.0; 40], vec![-3.0, 1.0, 3.0]];
        for n in [2usize, 16, 17, 18, 33, 100, 1000] {
            for at in [0, 1, n / 3, n / 2, n - 1] {
                for twin in [
                    None,
                    Some(n - 1),
                    Some(n / 2 + 1),
                    Some(at.saturating_sub(1)),
                ] {
                    let mut x: Vec<f64> = (0..n).map(|k| ((k * 7919) % 97) as f64 * 0.01).collect();
                    x[at] = -2.0;
                    if let Some(j) = twin {
                        x[j.min(n - 1)] = 2.0;
                    }
                    cases.push(x);
                }
            }
        }
        let mut with_nan: Vec<f64> = (0..50).map(|k| k as f64).collect();
        with_nan[20] = f64::NAN;
        cases.push(with_nan);
        for x in &cases {
            let st = Stats::of(x);
            assert_eq!((st.peak, st.peak_at), naive(x), "{x:?}");
        }
        assert_eq!(rms_freq_hz(1e-3, &[]), 0.0);
    }

    #[test]
    fn peak_first_occurrence() {
        let t = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(peak_abs(&t, &[0.0, -2.0, 2.0, 1.0]), (2.0, 1.0));
    }
}
