//! ISO 2631-1 / ISO 8041-1 frequency weightings: the exact analog definitions and streaming
//! digital filters designed from them for any sampling rate the crate accepts.
//!
//! # Analog definition (ISO 2631-1:1997 Annex A, ISO 8041-1:2017)
//! `W(s) = K · H_h(s) · H_l(s) · H_t(s) · H_s(s)`, with `ω_i = 2π f_i`:
//! - band-limiting high-pass `H_h = s² / (s² + s ω1/Q1 + ω1²)`, `Q1 = 1/√2`;
//! - band-limiting low-pass `H_l = ω2² / (s² + s ω2/Q1 + ω2²)`;
//! - acceleration–velocity transition `H_t = (1 + s/ω3) / (1 + s/(Q4 ω4) + s²/ω4²)`
//!   (`f3 = ∞` drops the numerator term);
//! - upward step `H_s = (s² + s ω5/Q5 + ω5²) / (s² + s ω6/Q6 + ω6²)` (absent for Wd, Wc, We).
//!
//! # Digital design ([`Design::Matched`], the default)
//! Each analog factor becomes one second-order section (transposed direct form II), so
//! filtering costs the same at every rate: four biquads per sample.
//!
//! - **Poles: matched**, `z = e^{sT}`. They are exact at every rate and always inside the
//!   unit circle, so the filter cannot be unstable.
//! - **Numerators: fitted to the whole weighting.** With M. Vicanek's parametrisation
//!   ("Matched second order digital filters", 2016) the squared magnitude of a biquad
//!   numerator is linear in three parameters. Here it is written as a polynomial in
//!   `u = sin²(π f / fs)`, `|N|² = N(1)² + c1 u + c2 u²`. Each section keeps the analog DC
//!   gain exactly (the high-pass keeps its double zero at `z = 1`), and the free parameters
//!   of all sections are fitted together (section by section in turn, eight rounds) by
//!   least squares on the relative error of `|W|²` on a log grid. The grid covers the
//!   region where ISO 8041-1 accuracy is asked of this crate: from where the weighting
//!   rises above −40 dB to where it falls below −40 dB again or to `fs/4`, whichever is
//!   lower. Covering that whole region is what brings the error near `fs/4` at the lowest
//!   rates, where the band-limiting low-pass is close to Nyquist, under 0.1 dB (the crate's
//!   earlier fit of each section up to f2 was 0.13 dB off there); fitting the cascade
//!   rather than each section alone lowers it tenfold more, to about 0.003 dB.
//! - **Why this basis.** Vicanek's own basis `(φ0, φ1, φ2)` has `φ2 = 4φ1(1 − φ1)`: when a
//!   section's frequencies are tiny against `fs` (Wf's 0.08–0.63 Hz at kilohertz rates,
//!   `φ1 ≈ 10⁻⁹` at 5 kHz), φ1 and φ2 are almost collinear and the least-squares system
//!   loses every digit (the crate's earlier design returned NaN for Wf at 10 kHz). In
//!   `(u, u²)`, with the columns scaled and solved by Gram–Schmidt, the fit is well
//!   conditioned at every rate. The numerator is rebuilt from `(N(1), c1, c2)` through
//!   `N(1)`, `b0 + b2` and `b0 − b2`, and magnitudes are evaluated in the same `u` form
//!   ([`WeightingFilter::digital_response`]), so nothing cancels catastrophically when
//!   `f ≪ fs`.
//!
//! Accuracy, from the tests (`digital_response` on a dense grid, and the measured gain of
//! [`WeightingFilter::process`] on steady sines at the ISO 8041-1 Annex B frequencies): the
//! requirement is ±0.1 dB of the analog weighting wherever it is above −40 dB and
//! `f < fs/4`; every weighting meets it within 0.01 dB at every rate from
//! [`Weighting::min_fs_hz`] to [`MAX_FS_HZ`] (worst about 0.004 dB, at `fs/4` at the lowest
//! rates), and `process` delivers the designed response to within 0.002 dB. Between `fs/4`
//! and Nyquist no accuracy is asked; the response stays within a factor two of the analog
//! one up to the Nyquist frequency or 4 f2, whichever is lower.
//!
//! Why the cascade is not run at a decimated rate for Wf, as some motion-sickness meters do:
//! with the design above the full-rate filter is already accurate, costs the same four
//! biquads as every other weighting, and keeps [`WeightingFilter::step`] one sample in, one
//! sample out, which the streaming meters rely on.
//!
//! [`Design::Bilinear`] and [`Design::PrewarpedBilinear`] are kept for comparison only: they
//! are far off near the band edge at low rates and lose precision at high rates.
//!
//! # Sampling-rate limits
//! [`WeightingFilter::new`] refuses `fs_hz < 2.5 · f2` (250 Hz for Wk, Wd, Wc, We, Wb;
//! 1.575 Hz for Wf) with [`ExposureError::SampleRateTooLow`]: below that the upper band
//! limit is not represented and the weighted value would be silently biased.
//!
//! # Band-limited design (opt-in)
//! [`WeightingFilter::band_limited`] accepts rates below `2.5 · f2` by designing the same
//! cascade with the band-limiting low-pass corner lowered to `f2' = fs / 2.5` (40 Hz at
//! 100 Hz, 80 Hz at 200 Hz), reported by [`WeightingFilter::band_limit_hz`]; at and above
//! `2.5 · f2` it returns the [`WeightingFilter::new`] filter bit for bit. Its floor is
//! `2.5 ×` [`MIN_BAND_LIMIT_HZ`] = 20 Hz ([`ExposureError::BandLimitTooLow`] below; Wf is
//! never lowered). Against its own target ([`WeightingFilter::target_magnitude`]) it meets
//! the requirement above within 0.007 dB (Wk 0.0053 dB) from 20 to 250 Hz; against the ISO
//! weighting it differs by the lowered corner, `−10 lg[(1 + (f/f2')⁴)/(1 + (f/f2)⁴)]`,
//! under 0.1 dB up to `0.39 f2'`. Values computed with it are not ISO 8041-conforming and
//! the crate's rows say so ([`crate::ExposureRow::band_limit_hz`]). It refuses
//! `fs_hz > MAX_FS_HZ` (1 MHz) with [`ExposureError::SampleRateTooHigh`]: the error of
//! double-precision biquad coefficients grows as `fs²` (Wf, whose poles are lowest, is
//! 0.002 dB off at 1 MHz and 0.03 dB at 10 MHz), and the tests stop at 1 MHz.

use std::f64::consts::{FRAC_1_SQRT_2, PI, TAU};
use std::fmt;
use std::str::FromStr;

use num_complex::Complex64 as Cx;

use crate::ExposureError;

mod design;
mod lanes;
#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;

use design::{AnalogSection, SectionKind, poly_mag2_u};
pub(crate) use lanes::process_many;

/// Highest sampling rate [`WeightingFilter::new`] accepts (Hz).
pub const MAX_FS_HZ: f64 = 1_000_000.0;

/// Lowest band-limiting corner [`WeightingFilter::band_limited`] lowers f2 to (Hz): the top
/// of the 4–8 Hz region where Wk weights most and where the seated body's principal
/// vertical resonances lie. Below it the weighted value would miss the band it is about.
pub const MIN_BAND_LIMIT_HZ: f64 = 8.0;

/// One of the ISO 2631-1 / ISO 8041-1 frequency weightings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Weighting {
    /// Vertical (z) whole-body vibration, seated/standing/recumbent (ISO 2631-1 §6.4, Table 1).
    Wk,
    /// Horizontal (x, y) whole-body vibration.
    Wd,
    /// Seat-back (x) vibration.
    Wc,
    /// Rotational vibration.
    We,
    /// Motion sickness (vertical, 0.1–0.5 Hz).
    Wf,
    /// BS 6841 / ISO 8041 vertical weighting (gain 1.024).
    Wb,
}

/// Parameters of a weighting (Hz, quality factors, gain), as in ISO 8041-1 Table 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightingParams {
    /// Band-limiting high-pass corner (Hz).
    pub f1_hz: f64,
    /// Band-limiting low-pass corner (Hz).
    pub f2_hz: f64,
    /// a–v transition zero (Hz); `f64::INFINITY` when absent.
    pub f3_hz: f64,
    /// a–v transition pole frequency (Hz).
    pub f4_hz: f64,
    /// a–v transition quality factor.
    pub q4: f64,
    /// Upward step `(f5_hz, q5, f6_hz, q6)`, absent for Wd, Wc, We.
    pub step: Option<(f64, f64, f64, f64)>,
    /// Overall gain K.
    pub gain: f64,
}

impl Weighting {
    /// All weightings, in declaration order.
    pub const ALL: [Weighting; 6] = [
        Weighting::Wk,
        Weighting::Wd,
        Weighting::Wc,
        Weighting::We,
        Weighting::Wf,
        Weighting::Wb,
    ];

    /// Lower-case name (`wk`, `wd`, ...), as accepted by [`FromStr`].
    pub fn as_str(self) -> &'static str {
        match self {
            Weighting::Wk => "wk",
            Weighting::Wd => "wd",
            Weighting::Wc => "wc",
            Weighting::We => "we",
            Weighting::Wf => "wf",
            Weighting::Wb => "wb",
        }
    }

    /// The ISO 8041-1 parameters of this weighting.
    pub fn params(self) -> WeightingParams {
        let (f1_hz, f2_hz) = (0.4, 100.0);
        let no_step = |f3_hz: f64, f4_hz: f64, q4: f64| WeightingParams {
            f1_hz,
            f2_hz,
            f3_hz,
            f4_hz,
            q4,
            step: None,
            gain: 1.0,
        };
        match self {
            Weighting::Wk => WeightingParams {
                f1_hz,
                f2_hz,
                f3_hz: 12.5,
                f4_hz: 12.5,
                q4: 0.63,
                step: Some((2.37, 0.91, 3.35, 0.91)),
                gain: 1.0,
            },
            Weighting::Wd => no_step(2.0, 2.0, 0.63),
            Weighting::Wc => no_step(8.0, 8.0, 0.63),
            Weighting::We => no_step(1.0, 1.0, 0.63),
            Weighting::Wf => WeightingParams {
                f1_hz: 0.08,
                f2_hz: 0.63,
                f3_hz: f64::INFINITY,
                f4_hz: 0.25,
                q4: 0.86,
                step: Some((0.0625, 0.80, 0.1, 0.80)),
                gain: 1.0,
            },
            Weighting::Wb => WeightingParams {
                f1_hz,
                f2_hz,
                f3_hz: 16.0,
                f4_hz: 16.0,
                q4: 0.55,
                step: Some((2.5, 0.9, 4.0, 0.95)),
                gain: 1.024,
            },
        }
    }

    /// Lowest sampling rate [`WeightingFilter::new`] accepts: 2.5 × f2.
    pub fn min_fs_hz(self) -> f64 {
        2.5 * self.params().f2_hz
    }

    /// Lowest sampling rate [`WeightingFilter::band_limited`] accepts:
    /// 2.5 × min(f2, [`MIN_BAND_LIMIT_HZ`]), i.e. 20 Hz for Wk, Wd, Wc, We, Wb (band limit
    /// 8 Hz) and [`Weighting::min_fs_hz`] for Wf, whose band is never lowered.
    pub fn min_band_limited_fs_hz(self) -> f64 {
        2.5 * self.params().f2_hz.min(MIN_BAND_LIMIT_HZ)
    }

    /// The band-limiting low-pass corner [`WeightingFilter::band_limited`] uses at `fs_hz`
    /// when it is below the ISO value: `Some(fs_hz / 2.5)` for `fs_hz < 2.5 f2`, `None` at
    /// and above [`Weighting::min_fs_hz`] (the full band, the ISO design unchanged).
    pub fn band_limit_hz(self, fs_hz: f64) -> Option<f64> {
        (fs_hz < self.min_fs_hz()).then_some(fs_hz / 2.5)
    }

    /// The frequency range `(lo, hi)` (Hz) from where `|W|` first rises to `floor` to where
    /// it last falls below it (to about 1e-12 relative), found on the analog response
    /// between `10⁻⁶ f1` and `10⁶ f2` (`floor` below the weighting's peak).
    pub fn range_above_hz(self, floor: f64) -> (f64, f64) {
        self.range_above_hz_with_f2(floor, self.params().f2_hz)
    }

    /// [`Weighting::range_above_hz`] of the weighting with its band limit at `f2_hz`.
    pub(crate) fn range_above_hz_with_f2(self, floor: f64, f2_hz: f64) -> (f64, f64) {
        let p = WeightingParams {
            f2_hz,
            ..self.params()
        };
        let sections = self.sections_with_f2(f2_hz);
        let floor2 = floor * floor / (p.gain * p.gain);
        let above = |f: f64| sections.iter().map(|s| s.mag2(f)).product::<f64>() >= floor2;
        // A scan in one-third-octave steps (the weightings are smooth), then bisection
        // between the grid points either side of the first and the last crossing.
        let step = 2f64.powf(1.0 / 3.0);
        let (f_min, f_max) = (1e-6 * p.f1_hz, 1e6 * p.f2_hz);
        let n = ((f_max / f_min).ln() / step.ln()).ceil() as i32;
        let grid = |i: i32| f_min * step.powi(i);
        let first = (0..=n).find(|&i| above(grid(i))).unwrap_or(0);
        let last = (0..=n).rev().find(|&i| above(grid(i))).unwrap_or(n);
        let bisect = |mut out: f64, mut inside: f64| {
            for _ in 0..48 {
                let mid = (out * inside).sqrt();
                if above(mid) {
                    inside = mid;
                } else {
                    out = mid;
                }
            }
            inside
        };
        (
            bisect(grid(first - 1), grid(first)),
            bisect(grid(last + 1), grid(last)),
        )
    }

    /// The analog sections of this weighting (gain not included).
    #[cfg(test)]
    fn sections(self) -> Vec<AnalogSection> {
        self.sections_with_f2(self.params().f2_hz)
    }

    /// The analog sections with the band-limiting low-pass corner at `f2_hz` (the ISO value
    /// or a lowered band limit, see [`WeightingFilter::band_limited`]).
    fn sections_with_f2(self, f2_hz: f64) -> Vec<AnalogSection> {
        let p = WeightingParams {
            f2_hz,
            ..self.params()
        };
        let w1 = TAU * p.f1_hz;
        let w2 = TAU * p.f2_hz;
        let w4 = TAU * p.f4_hz;
        let q1 = FRAC_1_SQRT_2;
        let mut out = vec![
            AnalogSection {
                b: [0.0, 0.0, 1.0],
                a: [w1 * w1, w1 / q1, 1.0],
                f_char_hz: p.f1_hz,
                kind: SectionKind::HighPass,
            },
            AnalogSection {
                b: [w2 * w2, 0.0, 0.0],
                a: [w2 * w2, w2 / q1, 1.0],
                f_char_hz: p.f2_hz,
                kind: SectionKind::General,
            },
        ];
        let b1_t = if p.f3_hz.is_finite() {
            1.0 / (TAU * p.f3_hz)
        } else {
            0.0
        };
        out.push(AnalogSection {
            b: [1.0, b1_t, 0.0],
            a: [1.0, 1.0 / (p.q4 * w4), 1.0 / (w4 * w4)],
            f_char_hz: p.f4_hz,
            kind: SectionKind::General,
        });
        if let Some((f5, q5, f6, q6)) = p.step {
            let (w5, w6) = (TAU * f5, TAU * f6);
            out.push(AnalogSection {
                b: [w5 * w5, w5 / q5, 1.0],
                a: [w6 * w6, w6 / q6, 1.0],
                f_char_hz: f6,
                kind: SectionKind::General,
            });
        }
        out
    }

    /// Exact analog response `W(j 2π f)` as `(re, im)`.
    pub fn analog_complex(self, f_hz: f64) -> (f64, f64) {
        self.analog_complex_with_f2(f_hz, self.params().f2_hz)
    }

    /// Exact analog response of the weighting with its band-limiting low-pass corner at
    /// `f2_hz` instead of the ISO value, as `(re, im)`.
    fn analog_complex_with_f2(self, f_hz: f64, f2_hz: f64) -> (f64, f64) {
        let s = Cx::new(0.0, TAU * f_hz);
        let h = self
            .sections_with_f2(f2_hz)
            .iter()
            .fold(Cx::ONE, |acc, sec| acc * sec.eval(s))
            .scale(self.params().gain);
        (h.re, h.im)
    }

    /// Exact analog response at `f_hz`: `(magnitude, phase_rad)`.
    pub fn analog_response(self, f_hz: f64) -> (f64, f64) {
        let (re, im) = self.analog_complex(f_hz);
        Cx::new(re, im).to_polar()
    }

    /// Analog magnitude `|W(j 2π f)|`.
    pub fn analog_magnitude(self, f_hz: f64) -> f64 {
        self.analog_response(f_hz).0
    }
}

impl fmt::Display for Weighting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Weighting {
    type Err = ExposureError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Weighting::ALL
            .into_iter()
            .find(|w| w.as_str().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| ExposureError::UnknownWeighting(s.to_string()))
    }
}

/// One band of the base-ten one-third-octave series (IEC 61260-1), as ISO 8041-1 Annex B
/// tabulates the weightings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThirdOctaveBand {
    /// Band number `n`: the exact centre is `10^(n/10)` Hz (`n = 0` is 1 Hz).
    pub n: i32,
    /// Nominal centre frequency (Hz), as printed in the standards (0.1, 0.125, 0.16, ...).
    pub nominal_hz: f64,
    /// Exact centre frequency `10^(n/10)` (Hz).
    pub centre_hz: f64,
}

/// The one-third-octave bands whose exact centres lie in `[lo_hz, hi_hz]`, in increasing
/// order (empty when the range holds none or is not a finite positive range).
pub fn third_octave_bands(lo_hz: f64, hi_hz: f64) -> Vec<ThirdOctaveBand> {
    const MANTISSA: [f64; 10] = [1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0];
    if !(lo_hz > 0.0 && hi_hz >= lo_hz && hi_hz.is_finite()) {
        return Vec::new();
    }
    // A tolerance of 1e-9 (relative) so that a bound given as an exact centre is included.
    let first = (10.0 * lo_hz.log10() - 1e-8).ceil() as i32;
    let last = (10.0 * hi_hz.log10() + 1e-8).floor() as i32;
    (first..=last)
        .map(|n| ThirdOctaveBand {
            n,
            // Divided rather than multiplied by a negative power of ten, so that the nominal
            // values come out as printed (0.16, not 0.16000000000000003).
            nominal_hz: {
                let (mantissa, decade) = (MANTISSA[n.rem_euclid(10) as usize], n.div_euclid(10));
                if decade < 0 {
                    mantissa / 10f64.powi(-decade)
                } else {
                    mantissa * 10f64.powi(decade)
                }
            },
            centre_hz: 10f64.powf(f64::from(n) / 10.0),
        })
        .collect()
}

/// How the analog sections are turned into digital biquads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Design {
    /// Matched poles, numerators fitted to the whole weighting (default; see the module
    /// docs).
    #[default]
    Matched,
    /// Bilinear transform, each section prewarped at its characteristic frequency (for
    /// comparison only).
    PrewarpedBilinear,
    /// Plain bilinear transform `s = 2 fs (1 - z⁻¹)/(1 + z⁻¹)` (for comparison only).
    Bilinear,
}

/// Refuses a rate that is not a positive finite number or is above [`MAX_FS_HZ`].
fn check_rate(fs_hz: f64) -> Result<(), ExposureError> {
    if !fs_hz.is_finite() || fs_hz <= 0.0 {
        return Err(ExposureError::InvalidSampleRate(fs_hz));
    }
    if fs_hz > MAX_FS_HZ {
        return Err(ExposureError::SampleRateTooHigh {
            fs_hz,
            max_fs_hz: MAX_FS_HZ,
        });
    }
    Ok(())
}

/// One digital second-order section, transposed direct form II.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Biquad {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    s1: f64,
    s2: f64,
}

impl Biquad {
    fn from_coeffs(b: [f64; 3], a: [f64; 2]) -> Self {
        Self {
            b0: b[0],
            b1: b[1],
            b2: b[2],
            a1: a[0],
            a2: a[1],
            s1: 0.0,
            s2: 0.0,
        }
    }

    #[inline(always)]
    fn step(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.s1;
        self.s1 = self.b1 * x - self.a1 * y + self.s2;
        self.s2 = self.b2 * x - self.a2 * y;
        y
    }

    /// `|H|²` at `u = sin²(ω/2)`.
    fn mag2_u(&self, u: f64) -> f64 {
        poly_mag2_u([self.b0, self.b1, self.b2], u) / poly_mag2_u([1.0, self.a1, self.a2], u)
    }
}

/// Streaming digital weighting filter: a cascade of biquads designed for one sampling rate.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightingFilter {
    weighting: Weighting,
    fs_hz: f64,
    design: Design,
    /// The lowered band-limiting corner (Hz) of a band-limited filter; `None` at full band.
    band_limit_hz: Option<f64>,
    /// Up to four sections; unused ones are identities (`b0 = 1`).
    sections: [Biquad; 4],
    n_sections: usize,
}

impl WeightingFilter {
    /// Filter for `w` at `fs_hz` with the default [`Design::Matched`].
    ///
    /// # Errors
    /// [`ExposureError::InvalidSampleRate`] for a non-finite or non-positive rate,
    /// [`ExposureError::SampleRateTooLow`] below [`Weighting::min_fs_hz`],
    /// [`ExposureError::SampleRateTooHigh`] above [`MAX_FS_HZ`].
    pub fn new(w: Weighting, fs_hz: f64) -> Result<Self, ExposureError> {
        Self::with_design(w, fs_hz, Design::Matched)
    }

    /// Filter for `w` at `fs_hz` with an explicit design method.
    ///
    /// # Errors
    /// As [`WeightingFilter::new`].
    pub fn with_design(w: Weighting, fs_hz: f64, design: Design) -> Result<Self, ExposureError> {
        check_rate(fs_hz)?;
        if fs_hz < w.min_fs_hz() {
            return Err(ExposureError::SampleRateTooLow {
                weighting: w.as_str(),
                fs_hz,
                min_fs_hz: w.min_fs_hz(),
            });
        }
        Ok(Self::designed(w, fs_hz, design, None))
    }

    /// Filter for `w` at `fs_hz` over the band the rate carries (opt-in; see the module
    /// docs, "Band-limited design"): at and above [`Weighting::min_fs_hz`] exactly the
    /// filter of [`WeightingFilter::new`], bit for bit, with
    /// [`WeightingFilter::band_limit_hz`] `None`; below it the same cascade with the
    /// band-limiting low-pass corner lowered from f2 to `f2' = fs_hz / 2.5` (40 Hz at
    /// 100 Hz, 80 Hz at 200 Hz), reported by [`WeightingFilter::band_limit_hz`].
    ///
    /// Such a filter does not conform to ISO 8041-1 (it weights only `f1…f2'`): a value
    /// computed with it must be marked as such (the `exposure` table's `band_limit_hz`).
    ///
    /// # Errors
    /// [`ExposureError::InvalidSampleRate`] for a non-finite or non-positive rate,
    /// [`ExposureError::BandLimitTooLow`] below [`Weighting::min_band_limited_fs_hz`]
    /// (20 Hz for all but Wf), [`ExposureError::SampleRateTooHigh`] above [`MAX_FS_HZ`].
    pub fn band_limited(w: Weighting, fs_hz: f64) -> Result<Self, ExposureError> {
        check_rate(fs_hz)?;
        if fs_hz < w.min_band_limited_fs_hz() {
            return Err(ExposureError::BandLimitTooLow {
                weighting: w.as_str(),
                fs_hz,
                min_fs_hz: w.min_band_limited_fs_hz(),
                min_band_limit_hz: w.min_band_limited_fs_hz() / 2.5,
            });
        }
        Ok(Self::designed(
            w,
            fs_hz,
            Design::Matched,
            w.band_limit_hz(fs_hz),
        ))
    }

    /// The cascade for `w` at an accepted `fs_hz`, its band-limiting corner at
    /// `band_limit_hz` or, for `None`, at the ISO f2.
    fn designed(w: Weighting, fs_hz: f64, design: Design, band_limit_hz: Option<f64>) -> Self {
        let f2_hz = band_limit_hz.unwrap_or(w.params().f2_hz);
        let analog = w.sections_with_f2(f2_hz);
        let mut designed: Vec<Biquad> = match design {
            Design::Matched => design::matched_design(w, f2_hz, fs_hz),
            Design::Bilinear => analog.iter().map(|s| s.bilinear(2.0 * fs_hz)).collect(),
            Design::PrewarpedBilinear => analog
                .iter()
                .map(|s| {
                    let wc = TAU * s.f_char_hz;
                    s.bilinear(wc / (wc / (2.0 * fs_hz)).tan())
                })
                .collect(),
        };
        let gain = w.params().gain;
        designed[0].b0 *= gain;
        designed[0].b1 *= gain;
        designed[0].b2 *= gain;
        let identity = Biquad::from_coeffs([1.0, 0.0, 0.0], [0.0, 0.0]);
        let mut sections = [identity; 4];
        sections[..designed.len()].copy_from_slice(&designed);
        Self {
            weighting: w,
            fs_hz,
            design,
            band_limit_hz,
            sections,
            n_sections: designed.len(),
        }
    }

    /// The lowered band-limiting corner f2' (Hz) of a [`WeightingFilter::band_limited`]
    /// filter below [`Weighting::min_fs_hz`]; `None` for the full ISO band.
    pub fn band_limit_hz(&self) -> Option<f64> {
        self.band_limit_hz
    }

    /// The analog response this filter was designed to: the weighting's, with the band
    /// limit lowered to [`WeightingFilter::band_limit_hz`] if there is one (magnitude).
    pub fn target_magnitude(&self, f_hz: f64) -> f64 {
        let f2_hz = self.band_limit_hz.unwrap_or(self.weighting.params().f2_hz);
        let (re, im) = self.weighting.analog_complex_with_f2(f_hz, f2_hz);
        re.hypot(im)
    }

    /// The weighting this filter implements.
    pub fn weighting(&self) -> Weighting {
        self.weighting
    }

    /// Sampling rate the coefficients were designed for (Hz).
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// The design method used.
    pub fn design(&self) -> Design {
        self.design
    }

    /// Filters one sample.
    #[inline(always)]
    pub fn step(&mut self, x: f64) -> f64 {
        let [s0, s1, s2, s3] = &mut self.sections;
        let y = s1.step(s0.step(x));
        let y = s2.step(y);
        // Wd, Wc, We have three sections; the identity fourth costs one multiply.
        s3.step(y)
    }

    /// Filters `x` into `out` (streaming: state carries over between calls).
    /// Processes `min(x.len(), out.len())` samples.
    pub fn process(&mut self, x: &[f64], out: &mut [f64]) {
        for (o, &xi) in out.iter_mut().zip(x) {
            *o = self.step(xi);
        }
    }

    /// Magnitude of the digital filter's response at `f_hz`.
    pub fn digital_response(&self, f_hz: f64) -> f64 {
        let u = (PI * f_hz / self.fs_hz).sin().powi(2);
        self.sections[..self.n_sections]
            .iter()
            .map(|s| s.mag2_u(u))
            .product::<f64>()
            .sqrt()
    }

    /// Clears the filter state (as if no sample had been seen).
    pub fn reset(&mut self) {
        for s in &mut self.sections {
            s.s1 = 0.0;
            s.s2 = 0.0;
        }
    }
}
