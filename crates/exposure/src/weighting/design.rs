//! Turning the analog sections into digital biquads: matched poles, numerators fitted to
//! the whole weighting in a basis that stays well conditioned at any rate (see the parent
//! module's docs for the method and why), and the bilinear transforms kept for comparison.

use std::f64::consts::{PI, TAU};

use num_complex::Complex64 as Cx;

use super::{Biquad, Weighting};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum SectionKind {
    /// `s² / (...)`: double zero at DC, kept exactly at z = 1.
    HighPass,
    /// Any other second-order section.
    General,
}

/// `H(s) = (b0 + b1 s + b2 s²) / (a0 + a1 s + a2 s²)`.
#[derive(Debug, Clone, Copy)]
pub(super) struct AnalogSection {
    pub(super) b: [f64; 3],
    pub(super) a: [f64; 3],
    /// Frequency used for prewarping.
    pub(super) f_char_hz: f64,
    pub(super) kind: SectionKind,
}

impl AnalogSection {
    pub(super) fn eval(&self, s: Cx) -> Cx {
        let s2 = s * s;
        let num = Cx::new(self.b[0], 0.0) + s.scale(self.b[1]) + s2.scale(self.b[2]);
        let den = Cx::new(self.a[0], 0.0) + s.scale(self.a[1]) + s2.scale(self.a[2]);
        num / den
    }

    pub(super) fn mag2(&self, f_hz: f64) -> f64 {
        self.eval(Cx::new(0.0, TAU * f_hz)).norm_sqr()
    }

    /// Bilinear transform with `s = c (1 - z⁻¹) / (1 + z⁻¹)`.
    pub(super) fn bilinear(&self, c: f64) -> Biquad {
        let map = |p: [f64; 3]| {
            [
                p[0] + p[1] * c + p[2] * c * c,
                2.0 * p[0] - 2.0 * p[2] * c * c,
                p[0] - p[1] * c + p[2] * c * c,
            ]
        };
        let nb = map(self.b);
        let na = map(self.a);
        Biquad::from_coeffs(
            [nb[0] / na[0], nb[1] / na[0], nb[2] / na[0]],
            [na[1] / na[0], na[2] / na[0]],
        )
    }

    /// The analog poles (roots of `a2 s² + a1 s + a0`) mapped by `z = e^{sT}`: the digital
    /// denominator `1 + a1 z⁻¹ + a2 z⁻²` as `[a1, a2]`.
    fn matched_poles(&self, dt_s: f64) -> [f64; 2] {
        let [a0, a1, a2] = self.a;
        let disc = a1 * a1 - 4.0 * a2 * a0;
        if disc < 0.0 {
            let re = -a1 / (2.0 * a2);
            let im = (-disc).sqrt() / (2.0 * a2);
            let r = (re * dt_s).exp();
            [-2.0 * r * (im * dt_s).cos(), r * r]
        } else {
            let sq = disc.sqrt();
            let p1 = (-a1 + sq) / (2.0 * a2);
            let p2 = (-a1 - sq) / (2.0 * a2);
            [
                -((p1 * dt_s).exp() + (p2 * dt_s).exp()),
                ((p1 + p2) * dt_s).exp(),
            ]
        }
    }
}

/// `a + b` and its rounding error (Knuth's TwoSum).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `|c0 + c1 z⁻¹ + c2 z⁻²|²` on the unit circle at `u = sin²(ω/2)`:
/// `P(1)² + 4 ((c0 − c2)² − P(1) (c0 + c2)) u + 16 c0 c2 u²`.
///
/// Written this way it keeps its relative accuracy when `ω ≪ 1` and `P(1)` is tiny (poles
/// and zeros near `z = 1`), where summing `c0 + c1 e^{-jω} + c2 e^{-2jω}` cancels.
pub(super) fn poly_mag2_u(c: [f64; 3], u: f64) -> f64 {
    let (t, e1) = two_sum(c[0], c[2]);
    let (s, e2) = two_sum(t, c[1]);
    let p1 = s + (e1 + e2);
    let d = c[0] - c[2];
    let lin = 4.0 * (d * d - p1 * (c[0] + c[2]));
    // Never negative, also where rounding would make a zero of P (|P|² ≈ 0) slightly so.
    (p1 * p1 + u * (lin + 16.0 * c[0] * c[2] * u)).max(0.0)
}

/// The numerator `[b0, b1, b2]` whose squared magnitude is `s0² + c1 u + c2 u²`, with
/// `N(1) = s0 ≥ 0` and `N(−1) ≥ 0` (zeros inside or on the unit circle). Parameters that no
/// real numerator can reach are clipped to the nearest one that can.
pub(super) fn numerator_from_u(s0: f64, c1: f64, c2: f64) -> [f64; 3] {
    // |N|² = s0² + 4 (s1² − s0 m) u + 4 (m² − s1²) u², m = b0 + b2, s1 = b0 − b2.
    let m = 0.5 * (s0 + (s0 * s0 + c1 + c2).max(0.0).sqrt());
    let s1 = (0.25 * c1 + s0 * m).max(0.0).sqrt();
    [0.5 * (m + s1), s0 - m, 0.5 * (m - s1)]
}

/// Least squares `min Σ (c1 x1ᵢ + c2 x2ᵢ − yᵢ)²` by modified Gram–Schmidt on the columns
/// scaled to unit length (well conditioned whatever the columns' magnitudes).
pub(super) fn least_squares_2(x1: &[f64], x2: &[f64], y: &[f64]) -> (f64, f64) {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
    let n1 = dot(x1, x1).sqrt();
    if !(n1 > 0.0 && n1.is_finite()) {
        return (0.0, 0.0);
    }
    // q1 = x1 / n1 and v = x2 − r12 q1, formed on the fly rather than stored.
    let r12 = dot(x1, x2) / n1;
    let v = |i: usize| x2[i] - r12 * (x1[i] / n1);
    let r22 = (0..x1.len()).map(|i| v(i) * v(i)).sum::<f64>().sqrt();
    let z1 = dot(x1, y) / n1;
    // Only the first column when the second adds nothing to it.
    if !(r22 > 1e-12 * dot(x2, x2).sqrt() && r22.is_finite()) {
        return (z1 / n1, 0.0);
    }
    let z2 = (0..x1.len())
        .map(|i| v(i) * (y[i] - z1 * (x1[i] / n1)))
        .sum::<f64>()
        / r22;
    let c2 = z2 / r22;
    ((z1 - r12 * c2) / n1, c2)
}

/// Points of the matched design's least-squares grid.
const FIT_POINTS: usize = 64;

/// Rounds of the section-by-section cascade fit (coordinate descent: each round lowers the
/// error; the tests hold what eight reach).
const FIT_ROUNDS: usize = 8;

/// Matched poles and cascade-fitted numerators for `w` with its band-limiting low-pass
/// corner at `f2_hz` (the ISO value, or a lowered band limit) at `fs_hz` (gain not
/// included).
pub(super) fn matched_design(w: Weighting, f2_hz: f64, fs_hz: f64) -> Vec<Biquad> {
    type Grid = [f64; FIT_POINTS];
    let dt_s = 1.0 / fs_hz;
    let gain2 = w.params().gain * w.params().gain;
    let analog = w.sections_with_f2(f2_hz);
    let ns = analog.len();
    let (f_lo_hz, f_top_hz) = w.range_above_hz_with_f2(0.01, f2_hz);
    let f_hi_hz = f_top_hz.min(0.25 * fs_hz);
    let ratio = (f_hi_hz / f_lo_hz).powf(1.0 / (FIT_POINTS - 1) as f64);

    // On the grid: u, each section's analog |H_k|², the target |W|², the matched
    // denominators' |D_k|².
    let poles: Vec<[f64; 2]> = analog.iter().map(|s| s.matched_poles(dt_s)).collect();
    let mut u: Grid = [0.0; FIT_POINTS];
    let mut own = [[0.0; FIT_POINTS]; 4];
    let mut den2 = [[0.0; FIT_POINTS]; 4];
    let mut target: Grid = [0.0; FIT_POINTS];
    for i in 0..FIT_POINTS {
        let f_hz = f_lo_hz * ratio.powi(i as i32);
        u[i] = (PI * f_hz * dt_s).sin().powi(2);
        target[i] = gain2;
        for k in 0..ns {
            own[k][i] = analog[k].mag2(f_hz);
            den2[k][i] = poly_mag2_u([1.0, poles[k][0], poles[k][1]], u[i]);
            target[i] *= own[k][i];
        }
    }

    // Section k's numerator such that |N_k|² · rest ≈ 1 on the grid, where rest is what
    // the rest of the cascade contributes, relative to the target.
    let fit = |k: usize, rest: &Grid| -> [f64; 3] {
        let sec = &analog[k];
        match sec.kind {
            SectionKind::HighPass => {
                // |g (1 − z⁻¹)²|² = 16 g² u².
                let (mut sx, mut sxx) = (0.0, 0.0);
                for i in 0..FIT_POINTS {
                    let x = 16.0 * u[i] * u[i] * rest[i];
                    sx += x;
                    sxx += x * x;
                }
                let g = (sx / sxx).max(0.0).sqrt();
                [g, -2.0 * g, g]
            }
            SectionKind::General => {
                // DC gain held exact: N(1) = |H(0)| · D(1).
                let [a1, a2] = poles[k];
                let s0 = (sec.b[0] / sec.a[0]).abs() * ((1.0 + a1) + a2);
                let (mut x1, mut x2, mut y): (Grid, Grid, Grid) =
                    ([0.0; FIT_POINTS], [0.0; FIT_POINTS], [0.0; FIT_POINTS]);
                for i in 0..FIT_POINTS {
                    x1[i] = u[i] * rest[i];
                    x2[i] = x1[i] * u[i];
                    y[i] = 1.0 - s0 * s0 * rest[i];
                }
                let (c1, c2) = least_squares_2(&x1, &x2, &y);
                numerator_from_u(s0, c1, c2)
            }
        }
    };

    // Start from each section fitted to its own analog factor, then refit each in turn
    // against the whole weighting.
    let mut nums = [[1.0, 0.0, 0.0]; 4];
    let mut h2 = [[0.0; FIT_POINTS]; 4];
    let mut rest: Grid = [0.0; FIT_POINTS];
    for k in 0..ns {
        for i in 0..FIT_POINTS {
            rest[i] = 1.0 / (den2[k][i] * own[k][i]);
        }
        nums[k] = fit(k, &rest);
        for i in 0..FIT_POINTS {
            h2[k][i] = poly_mag2_u(nums[k], u[i]) / den2[k][i];
        }
    }
    for _ in 0..FIT_ROUNDS {
        for k in 0..ns {
            for i in 0..FIT_POINTS {
                let others: f64 = (0..ns).filter(|&j| j != k).map(|j| h2[j][i]).product();
                rest[i] = gain2 * others / (den2[k][i] * target[i]);
            }
            nums[k] = fit(k, &rest);
            for i in 0..FIT_POINTS {
                h2[k][i] = poly_mag2_u(nums[k], u[i]) / den2[k][i];
            }
        }
    }
    nums[..ns]
        .iter()
        .zip(&poles)
        .map(|(&b, &a)| Biquad::from_coeffs(b, a))
        .collect()
}
