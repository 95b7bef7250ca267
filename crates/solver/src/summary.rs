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

impl Stats {
    fn of(x: &[f64]) -> Self {
        Self::of_with::<Plain>(x)
    }

    /// Sums and peak over `L` interleaved lanes (lane `l` takes `k ≡ l + 1 mod L`), the
    /// lanes combined pairwise, then the remainder in order. Each lane keeps the first
    /// index of its own peak (strictly greater replaces), so the first occurrence overall is
    /// the smallest such index among the lanes that reach the overall peak.
    #[inline(always)]
    fn of_with<M: Madd>(x: &[f64]) -> Self {
        const L: usize = 16;
        let x0 = x.first().copied().unwrap_or(0.0);
        let mut peak = [0.0f64; L];
        let mut at = [0.0f64; L];
        let mut sd = [0.0f64; L];
        let mut sd2 = [0.0f64; L];
        let mut sdf = [0.0f64; L];
        let diffs = x.len().saturating_sub(1);
        let body = diffs / L * L;
        // Lanes over k = 1..=body; differences x[k] - x[k-1].
        let cur_all = x.get(1..1 + body).unwrap_or(&[]);
        // Each lane's sample index as a double (exact below 2^53), stepped by L per chunk:
        // cheaper than converting an integer index every chunk.
        let mut idx: [f64; L] = std::array::from_fn(|l| (1 + l) as f64);
        for (cur, prev) in cur_all.chunks_exact(L).zip(x[..body].chunks_exact(L)) {
            for l in 0..L {
                let d = cur[l] - x0;
                let df = cur[l] - prev[l];
                let a = cur[l].abs();
                let up = a > peak[l];
                at[l] = if up { idx[l] } else { at[l] };
                idx[l] += L as f64;
                peak[l] = if up { a } else { peak[l] };
                sd[l] += d;
                sd2[l] = M::madd(d, d, sd2[l]);
                sdf[l] = M::madd(df, df, sdf[l]);
            }
        }
        let mut st = Stats {
            peak: x0.abs(),
            peak_at: 0,
            n: x.len(),
            sum_d: tree_sum(&sd),
            sum_d2: tree_sum(&sd2),
            sum_diff2: tree_sum(&sdf),
        };
        // `x0` wins ties (index 0); a NaN `x0` never compares greater, like the lanes.
        if st.peak.is_nan() {
            st.peak = 0.0;
        }
        for l in 0..L {
            let at_l = at[l] as usize;
            if peak[l] > st.peak || (peak[l] == st.peak && peak[l] > 0.0 && at_l < st.peak_at) {
                st.peak = peak[l];
                st.peak_at = at_l;
            }
        }
        for k in 1 + body..x.len() {
            let d = x[k] - x0;
            let df = x[k] - x[k - 1];
            if x[k].abs() > st.peak {
                st.peak = x[k].abs();
                st.peak_at = k;
            }
            st.sum_d += d;
            st.sum_d2 = M::madd(d, d, st.sum_d2);
            st.sum_diff2 = M::madd(df, df, st.sum_diff2);
        }
        st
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
        Stats::of_with::<M>(strain).peak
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
