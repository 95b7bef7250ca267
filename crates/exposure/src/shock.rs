//! ISO 2631-5:2018 multiple-shock evaluation: the spinal acceleration dose `Dz`, the daily
//! dose `Dzd`, the compressive stress dose `Sd` (Clause 5) and the risk factor `R` of
//! Annex C, computed streaming from the vertical seat acceleration.
//!
//! # Chain (each stage streaming, one sample in, one out)
//! 1. **Conditioning**: a 2nd-order Butterworth high-pass at [`HIGH_PASS_HZ`] (0.01 Hz) and
//!    a 4th-order Butterworth low-pass at [`LOW_PASS_HZ`] (80 Hz), each a bilinear
//!    transform prewarped at its corner (one biquad for the high-pass, two for the
//!    low-pass, Q = 1/√2 and Q = 1/(2 cos π/8), 1/(2 cos 3π/8)).
//! 2. **Seat-to-spine response** (Formula 1):
//!    `H(s) = K (s² + 2ζ0 ω0 s + ω0²) / Π_{i=1..6} (s² + 2ζi ωi s + ωi²)` with
//!    [`SPINE_ZERO`] and [`SPINE_POLES`], `K = Π ωi² / ω0²` so that `H(0) = 1`. This
//!    static-gain-1 normalisation gives `|H(j2π·2 Hz)| = 1.0555` and
//!    `|H(j2π·5 Hz)| = 1.5425`, the 1.06 and 1.54 the standard quotes, so no other
//!    normalisation is needed. Digital form: six biquads, the zero pair sharing the first
//!    section with the (31 rad/s, 0.21) pole pair, each section a bilinear transform
//!    prewarped at its own pole frequency ωi (DC gain exactly 1).
//! 3. **Peaks**: one positive peak per positive half-cycle of the spine response `Az`,
//!    the largest sample between an upward zero crossing (previous sample ≤ 0, this
//!    one positive) and the next downward one (sample ≤ 0). A half-cycle still open at the end of
//!    the data pushed so far is not counted ([`positive_half_cycle_peaks`]).
//! 4. **Dose** (Formula 2): `Dz = 1.07 (Σ Az_i⁶)^{1/6}` (m/s²); Formula 3:
//!    `Dzd = Dz (td / tm)^{1/6}`; Formula 4: `Sd = mz Dzd` (MPa), `mz` = 0.029 (male) /
//!    0.025 (female) MPa per m/s².
//! 5. **Risk** (Annex C, Formula C.3): `R = (Σ_{i=1..n} (Sd N^{1/6} / (Sui − c))⁶)^{1/6}`,
//!    with the strength line (Formula C.4) `Sui = 6.75 − s (b + i)` MPa, `s` = 0.052
//!    (male) / 0.039 (female) MPa per year, and `c` = [`STATIC_STRESS_MPA`] = 0.25 MPa, the
//!    static compressive stress of the seated posture. This pair (slope 0.052, c = 0.25)
//!    is the one that reproduces the Annex C worked example (R = 1.22); the 2004 line
//!    (slope 0.066) gives 1.36 with c = 0.25 and 1.28 with c = 0.
//! 6. **Probability of injury** (Formula C.5): a Weibull curve `P = 1 − exp(−(R/α)^β)`
//!    ([`InjuryCurve`]) with Table C.1's α, β by sex ([`InjuryCurve::table_c1`]: male
//!    1.613, 2.799; female 0.959, 3.709), or a caller's own. The built-in pair reproduces
//!    the worked example's P = 0.37 at R = 1.22, and Table C.2's R at 10 %, 50 % and 90 %
//!    (male 0.72, 1.42, 2.17; female 0.52, 0.87, 1.20) to 0.01 (tests).
//!
//! # Accuracy of the digital seat-to-spine filter (tests)
//! At 1 kHz the magnitude of the digital cascade is within 0.32 % of the analog `|H|`
//! from 0.5 to 50 Hz (1 % is reached at 54 Hz; at 80 Hz, where `|H|` has fallen to
//! 0.0056, it is 10 % low), within 0.085 % of the peak `|H|` (1.6) in absolute terms over
//! 0.5–80 Hz, and the complex error is under 1 % of the peak `|H|` over 0.5–80 Hz. The
//! error falls as `fs⁻²`: at 5 kHz the magnitude is within 0.012 % to 40 Hz and 0.43 % at
//! 80 Hz. At the lowest rate, 200 Hz, it is within 1 % only up to 15 Hz.
//!
//! # Sampling-rate limits
//! [`SpinalDoseMeter::new`] accepts [`SHOCK_MIN_FS_HZ`] = 200 Hz to [`SHOCK_MAX_FS_HZ`] =
//! 100 kHz and refuses other rates naming the rate. The 80 Hz low-pass needs
//! `fs > 160 Hz` to exist at all; the floor is 2.5 × 80 Hz, the same 2.5 × band-limit rule
//! as the ISO 2631-1 weightings ([`crate::weighting`]). The ceiling keeps the 0.01 Hz
//! high-pass representable: at 100 kHz its poles sit 9·10⁻⁷ from `z = 1`, still many
//! digits above double-precision rounding.
//!
//! # Speed
//! The nine sections of stages 1 and 2 step together as a skewed pipeline, one section
//! per vector lane (`Cascade`): section `s` works on sample `t − s` while the others work
//! on theirs, so a sample costs about one section's recurrence instead of nine in a row.
//! The operations per section are those of the plain cascade, in the same order, so the
//! outputs are the same bits (tested); the accessors carry the last eight samples still in
//! the pipeline through it before they answer. With AVX2 the three vectors and their
//! states stay in registers for a block (`Cascade::run_avx2`); the portable loop is the
//! same steps. Figures: `docs/performance.md` (`cargo bench -p wheelvib-exposure --bench
//! exposure -- spinal`).
//!
//! # Applicability
//! ISO 2631-5 applies where the vibration contains shocks; the meter records whether some
//! sample of the conditioned seat acceleration exceeds [`APPLIES_ABOVE_M_S2`] (9.81 m/s²,
//! 1 g) in magnitude ([`SpinalDoseMeter::applies`]). The dose is computed either way.

use std::f64::consts::{FRAC_1_SQRT_2, PI, TAU};

use num_complex::Complex64 as Cx;

use crate::ExposureError;

/// Lowest sampling rate of [`SpinalDoseMeter`] (Hz): 2.5 × [`LOW_PASS_HZ`].
pub const SHOCK_MIN_FS_HZ: f64 = 200.0;

/// Highest sampling rate of [`SpinalDoseMeter`] (Hz).
pub const SHOCK_MAX_FS_HZ: f64 = 100_000.0;

/// Corner of the 2nd-order Butterworth conditioning high-pass (Hz), ISO 2631-5 Clause 5.
pub const HIGH_PASS_HZ: f64 = 0.01;

/// Corner of the 4th-order Butterworth conditioning low-pass (Hz), ISO 2631-5 Clause 5.
pub const LOW_PASS_HZ: f64 = 80.0;

/// Zero pair of Formula 1, `(ω0 rad/s, ζ0)`.
pub const SPINE_ZERO: (f64, f64) = (34.0, 0.35);

/// Pole pairs of Formula 1, `(ωi rad/s, ζi)`, i = 1..6.
pub const SPINE_POLES: [(f64, f64); 6] = [
    (31.0, 0.21),
    (230.0, 0.88),
    (260.0, 0.80),
    (320.0, 0.40),
    (380.0, 0.75),
    (420.0, 0.65),
];

/// Factor of Formula 2, `Dz = 1.07 (Σ Az_i⁶)^{1/6}`.
pub const DZ_FACTOR: f64 = 1.07;

/// Seat acceleration (m/s², magnitude) above which the method applies: 1 g.
pub const APPLIES_ABOVE_M_S2: f64 = 9.81;

/// Static compressive stress `c` of Formula C.3 (MPa).
pub const STATIC_STRESS_MPA: f64 = 0.25;

/// Intercept of the ultimate-strength line, Formula C.4 (MPa at age 0).
pub const STRENGTH_INTERCEPT_MPA: f64 = 6.75;

/// Sex of the occupant: sets `mz` and the slope of the strength line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sex {
    /// Male: `mz` = 0.029 MPa/(m/s²), strength slope 0.052 MPa/year.
    Male,
    /// Female: `mz` = 0.025 MPa/(m/s²), strength slope 0.039 MPa/year.
    Female,
}

impl Sex {
    /// `mz` of Formula 4 (MPa per m/s²).
    pub fn mz_mpa_per_m_s2(self) -> f64 {
        match self {
            Sex::Male => 0.029,
            Sex::Female => 0.025,
        }
    }

    /// Age slope of the ultimate-strength line, Formula C.4 (MPa per year).
    pub fn strength_slope_mpa_per_year(self) -> f64 {
        match self {
            Sex::Male => 0.052,
            Sex::Female => 0.039,
        }
    }

    /// Ultimate strength `Su = 6.75 − slope · age` (MPa) at `age_years`.
    pub fn ultimate_strength_mpa(self, age_years: f64) -> f64 {
        STRENGTH_INTERCEPT_MPA - self.strength_slope_mpa_per_year() * age_years
    }
}

/// The exposed person and exposure history of Annex C.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Occupant {
    /// Sex (sets `mz` and the strength line).
    pub sex: Sex,
    /// Age `b` at the start of the exposure (years, ≥ 0).
    pub age_start_years: f64,
    /// Number `n` of years of exposure (≥ 1).
    pub years: u32,
    /// Number `N` of exposure days per year (0 < N ≤ 366).
    pub days_per_year: f64,
}

fn bad(field: &'static str, value: f64, reason: &'static str) -> ExposureError {
    ExposureError::InvalidShockSetting {
        field,
        value,
        reason,
    }
}

impl Occupant {
    /// Checks every field.
    ///
    /// # Errors
    /// [`ExposureError::InvalidShockSetting`] naming the field and its value: a negative or
    /// non-finite age, zero years, days per year outside (0, 366], or an exposure reaching
    /// an age where the strength line falls to the static stress `c`.
    pub fn validate(&self) -> Result<(), ExposureError> {
        if !(self.age_start_years.is_finite() && self.age_start_years >= 0.0) {
            return Err(bad(
                "age_start_years",
                self.age_start_years,
                "must be a finite number of years >= 0",
            ));
        }
        if self.years == 0 {
            return Err(bad("years", 0.0, "must be at least 1"));
        }
        if !(self.days_per_year > 0.0 && self.days_per_year <= 366.0) {
            return Err(bad(
                "days_per_year",
                self.days_per_year,
                "must be in (0, 366]",
            ));
        }
        let end_age = self.age_start_years + f64::from(self.years);
        if self.sex.ultimate_strength_mpa(end_age) - STATIC_STRESS_MPA <= 0.0 {
            return Err(bad(
                "age_start_years + years",
                end_age,
                "the ultimate-strength line (Formula C.4) falls below the static stress there",
            ));
        }
        Ok(())
    }
}

/// Weibull injury-probability curve `P = 1 − exp(−(R/α)^β)` of Annex C.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InjuryCurve {
    /// Scale α (R at which P = 1 − 1/e).
    pub alpha: f64,
    /// Shape β.
    pub beta: f64,
}

impl InjuryCurve {
    /// A curve with scale `alpha` and shape `beta`.
    ///
    /// # Errors
    /// [`ExposureError::InvalidShockSetting`] if either is not a positive finite number.
    pub fn new(alpha: f64, beta: f64) -> Result<Self, ExposureError> {
        if !(alpha.is_finite() && alpha > 0.0) {
            return Err(bad("alpha", alpha, "must be a positive finite number"));
        }
        if !(beta.is_finite() && beta > 0.0) {
            return Err(bad("beta", beta, "must be a positive finite number"));
        }
        Ok(Self { alpha, beta })
    }

    /// The curve of ISO 2631-5:2018 Table C.1 for `sex`: α 1.613, β 2.799 (male) and
    /// α 0.959, β 3.709 (female).
    pub fn table_c1(sex: Sex) -> Self {
        match sex {
            Sex::Male => Self {
                alpha: 1.613,
                beta: 2.799,
            },
            Sex::Female => Self {
                alpha: 0.959,
                beta: 3.709,
            },
        }
    }

    /// Probability of injury at risk factor `r` (0 for `r ≤ 0`).
    pub fn probability(&self, r: f64) -> f64 {
        if r <= 0.0 {
            return 0.0;
        }
        -(-(r / self.alpha).powf(self.beta)).exp_m1()
    }
}

/// The ISO 2631-5 results of one record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpinalDose {
    /// Acceleration dose `Dz` over the record (m/s², Formula 2).
    pub dz_m_s2: f64,
    /// Daily acceleration dose `Dzd` (m/s², Formula 3).
    pub dzd_m_s2: f64,
    /// Daily compressive stress dose `Sd` (MPa, Formula 4).
    pub sd_mpa: f64,
    /// Risk factor `R` (Formula C.3).
    pub r_factor: f64,
    /// Probability of injury from the caller's [`InjuryCurve`]; `None` without one.
    pub p_injury: Option<f64>,
    /// Whether some conditioned seat acceleration exceeded [`APPLIES_ABOVE_M_S2`].
    pub applies: bool,
}

/// `Dz = 1.07 (Σ Az_i⁶)^{1/6}` (m/s², Formula 2) from the positive peaks `Az_i` (m/s²).
pub fn dz_from_peaks_m_s2(peaks_m_s2: &[f64]) -> f64 {
    DZ_FACTOR
        * peaks_m_s2
            .iter()
            .map(|p| p.powi(6))
            .sum::<f64>()
            .powf(1.0 / 6.0)
}

/// `Dzd = Dz (td / tm)^{1/6}` (m/s², Formula 3) for a daily exposure `td` and a measured
/// duration `tm` (both s).
///
/// # Errors
/// [`ExposureError::InvalidShockSetting`] if either duration is not positive and finite.
pub fn dzd_m_s2(
    dz_m_s2: f64,
    daily_exposure_s: f64,
    measured_s: f64,
) -> Result<f64, ExposureError> {
    if !(daily_exposure_s.is_finite() && daily_exposure_s > 0.0) {
        return Err(bad(
            "daily_exposure_s",
            daily_exposure_s,
            "must be a positive finite duration",
        ));
    }
    if !(measured_s.is_finite() && measured_s > 0.0) {
        return Err(bad(
            "measured_s",
            measured_s,
            "must be a positive finite duration (no samples pushed?)",
        ));
    }
    Ok(dz_m_s2 * (daily_exposure_s / measured_s).powf(1.0 / 6.0))
}

/// `Sd = mz Dzd` (MPa, Formula 4).
pub fn sd_mpa(dzd_m_s2: f64, sex: Sex) -> f64 {
    sex.mz_mpa_per_m_s2() * dzd_m_s2
}

/// The `exposure` table's ISO 2631-5 columns of a dose `Dz` measured over `measured_s`
/// ([`SpinalDoseMeter::row`]; a segment's, over its duration): `Dzd` NaN for a duration
/// or daily exposure that is not positive, `Sd` and `R` for a valid `occupant`, `P` with a
/// `curve` too.
pub fn spinal_row(
    dz_m_s2: f64,
    applies: bool,
    measured_s: f64,
    occupant: Option<&Occupant>,
    curve: Option<&InjuryCurve>,
    daily_exposure_s: f64,
) -> crate::alarm::SpinalRow {
    let dzd = dzd_m_s2(dz_m_s2, daily_exposure_s, measured_s).unwrap_or(f64::NAN);
    let occupant = occupant.filter(|o| o.validate().is_ok());
    let sd = occupant.map(|o| sd_mpa(dzd, o.sex));
    let r = occupant.zip(sd).and_then(|(o, sd)| r_factor(sd, o).ok());
    crate::alarm::SpinalRow {
        dz_m_s2,
        dzd_m_s2: dzd,
        sd_mpa: sd,
        r_factor: r,
        p_injury: curve.zip(r).map(|(c, r)| c.probability(r)),
        applies,
    }
}

/// Guidance levels of the daily compressive stress dose (MPa): below the first a low, above
/// the second a high probability of an adverse health effect (the 2004 edition of
/// ISO 2631-5, Annex C, for its `Sed`). The 2018 edition judges by `R` and `P` instead;
/// the dashboard draws these two as reference lines on the running `Dz`.
pub const SD_GUIDANCE_MPA: [f64; 2] = [0.5, 0.8];

/// The `Dz` (m/s²) at which a record like the one measured so far (`measured_s`, exposed
/// `daily_exposure_s` a day) reaches the daily dose `Sd = target_sd_mpa`: the inverse of
/// Formulas 3 and 4, `Dz = Sd / (mz (td / tm)^{1/6})`. As `tm` grows the level rises: a
/// longer record needs a larger dose for the same day. NaN for a duration or `mz` that is
/// not positive and finite.
pub fn dz_for_daily_sd_m_s2(
    target_sd_mpa: f64,
    mz_mpa_per_m_s2: f64,
    daily_exposure_s: f64,
    measured_s: f64,
) -> f64 {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !(ok(mz_mpa_per_m_s2) && ok(daily_exposure_s) && ok(measured_s)) {
        return f64::NAN;
    }
    target_sd_mpa / (mz_mpa_per_m_s2 * (daily_exposure_s / measured_s).powf(1.0 / 6.0))
}

/// Risk factor `R = (Σ_{i=1..n} (Sd N^{1/6} / (Sui − c))⁶)^{1/6}` (Formula C.3).
///
/// # Errors
/// As [`Occupant::validate`].
pub fn r_factor(sd_mpa: f64, occupant: &Occupant) -> Result<f64, ExposureError> {
    occupant.validate()?;
    let load = sd_mpa * occupant.days_per_year.powf(1.0 / 6.0);
    let sum: f64 = (1..=occupant.years)
        .map(|i| {
            let su = occupant
                .sex
                .ultimate_strength_mpa(occupant.age_start_years + f64::from(i));
            (load / (su - STATIC_STRESS_MPA)).powi(6)
        })
        .sum();
    Ok(sum.powf(1.0 / 6.0))
}

/// The positive peaks of a record: the largest sample of each positive half-cycle, from an
/// upward zero crossing to the next downward one; the record is taken to start at rest
/// (an initial positive run counts) and a half-cycle still open at its end is dropped.
pub fn positive_half_cycle_peaks(az_m_s2: &[f64]) -> Vec<f64> {
    let mut det = PeakDetector::default();
    let mut out = Vec::new();
    for &a in az_m_s2 {
        if let Some(p) = det.step(a) {
            out.push(p);
        }
    }
    out
}

/// The analog seat-to-spine response `H(j 2π f)` of Formula 1, `(re, im)`, `H(0) = 1`.
pub fn spine_response_analog(f_hz: f64) -> (f64, f64) {
    let h = spine_analog_cx(f_hz);
    (h.re, h.im)
}

/// `|H(j 2π f)|` of Formula 1.
pub fn spine_magnitude_analog(f_hz: f64) -> f64 {
    spine_analog_cx(f_hz).norm()
}

fn spine_analog_cx(f_hz: f64) -> Cx {
    let s = Cx::new(0.0, TAU * f_hz);
    let quad = |w: f64, z: f64| (s * s + s * (2.0 * z * w) + w * w) / (w * w);
    let (w0, z0) = SPINE_ZERO;
    SPINE_POLES
        .iter()
        .fold(quad(w0, z0), |acc, &(w, z)| acc / quad(w, z))
}

/// Samples [`SpinalDoseMeter::push`] filters per pass (two buffers of this many on the
/// stack).
const PASS: usize = 256;

/// One positive-half-cycle peak detector (streaming form of
/// [`positive_half_cycle_peaks`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct PeakDetector {
    /// Inside a positive half-cycle.
    positive: bool,
    /// Largest sample of the current half-cycle.
    max: f64,
}

impl PeakDetector {
    #[inline]
    fn step(&mut self, a: f64) -> Option<f64> {
        if a > 0.0 {
            if self.positive {
                self.max = self.max.max(a);
            } else {
                self.positive = true;
                self.max = a;
            }
            None
        } else if self.positive {
            self.positive = false;
            Some(self.max)
        } else {
            None
        }
    }
}

/// One digital second-order section, transposed direct form II.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    s: [f64; 2],
}

impl Biquad {
    /// Bilinear transform of `(b0 + b1 s + b2 s²) / (a0 + a1 s + a2 s²)` prewarped at
    /// `w_rad_s` (exact response there) for sampling rate `fs_hz`.
    fn bilinear(b: [f64; 3], a: [f64; 3], w_rad_s: f64, fs_hz: f64) -> Self {
        let k = w_rad_s / (w_rad_s / (2.0 * fs_hz)).tan();
        let k2 = k * k;
        let map = |c: [f64; 3]| {
            [
                c[2] * k2 + c[1] * k + c[0],
                2.0 * (c[0] - c[2] * k2),
                c[2] * k2 - c[1] * k + c[0],
            ]
        };
        let (bd, ad) = (map(b), map(a));
        Self {
            b: [bd[0] / ad[0], bd[1] / ad[0], bd[2] / ad[0]],
            a: [ad[1] / ad[0], ad[2] / ad[0]],
            s: [0.0; 2],
        }
    }

    /// One sample through the section (the tests' plain cascade; the meter steps its
    /// sections together in [`Cascade`]).
    #[cfg(test)]
    fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.s[0];
        self.s[0] = self.b[1] * x - self.a[0] * y + self.s[1];
        self.s[1] = self.b[2] * x - self.a[1] * y;
        y
    }

    /// Response at `z⁻¹ = zi`.
    fn response(&self, zi: Cx) -> Cx {
        let num = Cx::from(self.b[0]) + zi * (self.b[1] + zi * self.b[2]);
        let den = Cx::ONE + zi * (self.a[0] + zi * self.a[1]);
        num / den
    }
}

/// The conditioning stage: 0.01 Hz high-pass and 80 Hz low-pass.
#[derive(Debug, Clone, PartialEq)]
struct Conditioner {
    sections: [Biquad; 3],
}

impl Conditioner {
    fn new(fs_hz: f64) -> Self {
        let wh = TAU * HIGH_PASS_HZ;
        let wl = TAU * LOW_PASS_HZ;
        let lp = |q: f64| Biquad::bilinear([wl * wl, 0.0, 0.0], [wl * wl, wl / q, 1.0], wl, fs_hz);
        Self {
            sections: [
                Biquad::bilinear(
                    [0.0, 0.0, 1.0],
                    [wh * wh, wh / FRAC_1_SQRT_2, 1.0],
                    wh,
                    fs_hz,
                ),
                lp(1.0 / (2.0 * (PI / 8.0).cos())),
                lp(1.0 / (2.0 * (3.0 * PI / 8.0).cos())),
            ],
        }
    }

    /// One sample through the three sections (the tests' batch reference).
    #[cfg(test)]
    fn step(&mut self, x: f64) -> f64 {
        self.sections.iter_mut().fold(x, |v, s| s.step(v))
    }
}

/// The digital seat-to-spine filter of Formula 1: six bilinear sections.
#[derive(Debug, Clone, PartialEq)]
struct SpineFilter {
    sections: [Biquad; 6],
}

impl SpineFilter {
    fn new(fs_hz: f64) -> Self {
        let (w0, z0) = SPINE_ZERO;
        let sections = std::array::from_fn(|i| {
            let (w, z) = SPINE_POLES[i];
            // Unit DC gain per section: numerator scaled to its pole pair's ω².
            let b = if i == 0 {
                let g = (w * w) / (w0 * w0);
                [w0 * w0 * g, 2.0 * z0 * w0 * g, g]
            } else {
                [w * w, 0.0, 0.0]
            };
            Biquad::bilinear(b, [w * w, 2.0 * z * w, 1.0], w, fs_hz)
        });
        Self { sections }
    }

    fn response(&self, f_hz: f64, fs_hz: f64) -> Cx {
        let zi = Cx::from_polar(1.0, -TAU * f_hz / fs_hz);
        self.sections
            .iter()
            .fold(Cx::ONE, |acc, s| acc * s.response(zi))
    }
}

/// Vectors of the cascade: section `s` sits in vector `s % 3`, lane `s / 3`.
const CASCADE_VECTORS: usize = 3;
/// Lanes of a vector (four `f64` fill 256 bits); lane 3 is unused (zero coefficients).
const CASCADE_LANES: usize = 4;

/// The nine sections (three conditioning, six seat-to-spine) as a skewed pipeline: at
/// each step section `s` takes sample `t − s`, the output section `s − 1` gave at the
/// step before. All nine then step at once, side by side in vector lanes, instead of one
/// after the other; each section still sees the samples in order and does the
/// operations of [`Biquad::step`] in the same order (plain multiplies and adds, never
/// fused), so every output equals the plain cascade's bit for bit. The price is a lag:
/// a step gives the conditioned seat acceleration of sample `t − 2` and `Az` of sample
/// `t − 8`.
///
/// Section `s` in vector `s % 3` and lane `s / 3` means that vectors 1 and 2 take
/// vectors 0 and 1 lane for lane, and only vector 0 takes a shifted vector (vector 2's
/// lanes moved up by one, the new sample in lane 0).
#[derive(Debug, Clone, PartialEq)]
struct Cascade {
    /// `coef[v][c][l]`: coefficient `c` (`b0 b1 b2 a1 a2`) of section `3 l + v`.
    coef: [[[f64; CASCADE_LANES]; 5]; CASCADE_VECTORS],
    s1: [[f64; CASCADE_LANES]; CASCADE_VECTORS],
    s2: [[f64; CASCADE_LANES]; CASCADE_VECTORS],
    /// Every section's output at the last step.
    y: [[f64; CASCADE_LANES]; CASCADE_VECTORS],
}

impl Cascade {
    /// Steps from a sample entering to its `Az` leaving (the spine's last section, 8).
    const LAG: usize = 8;
    /// Steps from a sample entering to its conditioned value leaving (section 2).
    const SEAT_LAG: usize = 2;

    /// The conditioning's three sections, then the spine's six, at rest.
    fn new(cond: &Conditioner, spine: &SpineFilter) -> Self {
        let mut c = Self {
            coef: [[[0.0; CASCADE_LANES]; 5]; CASCADE_VECTORS],
            s1: [[0.0; CASCADE_LANES]; CASCADE_VECTORS],
            s2: [[0.0; CASCADE_LANES]; CASCADE_VECTORS],
            y: [[0.0; CASCADE_LANES]; CASCADE_VECTORS],
        };
        for (s, b) in cond.sections.iter().chain(&spine.sections).enumerate() {
            let (v, l) = (s % CASCADE_VECTORS, s / CASCADE_VECTORS);
            for (k, x) in [b.b[0], b.b[1], b.b[2], b.a[0], b.a[1]]
                .into_iter()
                .enumerate()
            {
                c.coef[v][k][l] = x;
            }
        }
        c
    }

    /// One step: sample `x` enters; returns the conditioned seat acceleration of the
    /// sample [`Cascade::SEAT_LAG`] steps back and `Az` of the one [`Cascade::LAG`] back.
    #[inline(always)]
    // The lane loop indexes the state arrays by vector and lane, as the filter lanes do.
    #[allow(clippy::needless_range_loop)]
    fn step(&mut self, x: f64) -> (f64, f64) {
        let [y0, y1, y2] = self.y;
        let inputs = [[x, y2[0], y2[1], y2[2]], y0, y1];
        for v in 0..CASCADE_VECTORS {
            let [b0, b1, b2, a1, a2] = self.coef[v];
            let (s1, s2, y) = (&mut self.s1[v], &mut self.s2[v], &mut self.y[v]);
            let i = inputs[v];
            for l in 0..CASCADE_LANES {
                let out = b0[l] * i[l] + s1[l];
                s1[l] = b1[l] * i[l] - a1[l] * out + s2[l];
                s2[l] = b2[l] * i[l] - a2[l] * out;
                y[l] = out;
            }
        }
        (self.y[2][0], self.y[2][2])
    }

    /// Steps over `x`, writing each step's two outputs ([`Cascade::step`]), with the
    /// widest vectors the processor has. The three slices have one length.
    fn run(&mut self, x: &[f64], seat: &mut [f64], az: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, the only feature `run_avx2` enables.
            #[allow(unsafe_code)]
            unsafe {
                self.run_avx2(x, seat, az)
            };
            return;
        }
        self.run_portable(x, seat, az);
    }

    /// [`Cascade::run_portable`] written with AVX2 vectors, one per vector of the cascade,
    /// so that the nine sections' states stay in registers for the block (the compiler kept
    /// some of them on the stack, and each step waited for them there). Every lane does the
    /// plain multiplies, subtractions and additions of [`Cascade::step`] in its order, so
    /// the outputs and the state are the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    // The lane loop indexes the vectors' states by vector, as `step` does.
    #[allow(clippy::needless_range_loop)]
    fn run_avx2(&mut self, x: &[f64], seat: &mut [f64], az: &mut [f64]) {
        use std::arch::x86_64::{
            __m256d, _mm_cvtsd_f64, _mm256_add_pd, _mm256_blend_pd, _mm256_castpd256_pd128,
            _mm256_extractf128_pd, _mm256_mul_pd, _mm256_permute4x64_pd, _mm256_set1_pd,
            _mm256_sub_pd,
        };

        use crate::avx::{load4, store4};
        let coef: [[__m256d; 5]; CASCADE_VECTORS] =
            std::array::from_fn(|v| self.coef[v].each_ref().map(|c| load4(c)));
        let mut s1: [__m256d; CASCADE_VECTORS] = std::array::from_fn(|v| load4(&self.s1[v]));
        let mut s2: [__m256d; CASCADE_VECTORS] = std::array::from_fn(|v| load4(&self.s2[v]));
        let mut y: [__m256d; CASCADE_VECTORS] = std::array::from_fn(|v| load4(&self.y[v]));
        for ((&xi, s), a) in x.iter().zip(seat).zip(az) {
            // Vector 0 takes the new sample, then vector 2's lanes 0..=2 (`[x, y2[0],
            // y2[1], y2[2]]`); vectors 1 and 2 take vectors 0 and 1 lane for lane.
            let up = _mm256_permute4x64_pd::<0b10_01_00_00>(y[2]);
            let inputs = [
                _mm256_blend_pd::<0b0001>(up, _mm256_set1_pd(xi)),
                y[0],
                y[1],
            ];
            for v in 0..CASCADE_VECTORS {
                let [b0, b1, b2, a1, a2] = coef[v];
                let i = inputs[v];
                let out = _mm256_add_pd(_mm256_mul_pd(b0, i), s1[v]);
                s1[v] = _mm256_add_pd(
                    _mm256_sub_pd(_mm256_mul_pd(b1, i), _mm256_mul_pd(a1, out)),
                    s2[v],
                );
                s2[v] = _mm256_sub_pd(_mm256_mul_pd(b2, i), _mm256_mul_pd(a2, out));
                y[v] = out;
            }
            // Lanes 0 and 2 of vector 2: sections 2 and 8.
            *s = _mm_cvtsd_f64(_mm256_castpd256_pd128(y[2]));
            *a = _mm_cvtsd_f64(_mm256_extractf128_pd::<1>(y[2]));
        }
        for v in 0..CASCADE_VECTORS {
            store4(s1[v], &mut self.s1[v]);
            store4(s2[v], &mut self.s2[v]);
            store4(y[v], &mut self.y[v]);
        }
    }

    #[inline(always)]
    fn run_portable(&mut self, x: &[f64], seat: &mut [f64], az: &mut [f64]) {
        // The state in locals for the block, back at the end.
        let mut c = self.clone();
        for ((&xi, s), a) in x.iter().zip(seat).zip(az) {
            (*s, *a) = c.step(xi);
        }
        *self = c;
    }
}

/// Streaming ISO 2631-5 spinal-dose meter for one vertical seat-acceleration channel.
///
/// ```
/// use wheelvib_exposure::shock::{Occupant, Sex, SpinalDoseMeter};
/// let fs_hz = 1000.0;
/// let mut m = SpinalDoseMeter::new(fs_hz).unwrap();
/// // one 40 m/s², 80 ms half-sine bump in 2 s
/// let acc: Vec<f64> = (0..2000)
///     .map(|i| {
///         let t = i as f64 / fs_hz - 0.5;
///         if (0.0..0.08).contains(&t) { 40.0 * (std::f64::consts::PI * t / 0.08).sin() } else { 0.0 }
///     })
///     .collect();
/// m.push(&acc);
/// assert!(m.applies());
/// let occ = Occupant { sex: Sex::Male, age_start_years: 20.0, years: 20, days_per_year: 120.0 };
/// let dose = m.report(&occ, 3600.0, None).unwrap();
/// assert!(dose.dz_m_s2 > 40.0 && dose.r_factor > 0.0);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SpinalDoseMeter {
    fs_hz: f64,
    /// The seat-to-spine filter's design (for its response; the samples go through
    /// `cascade`).
    spine: SpineFilter,
    cascade: Cascade,
    tally: Tally,
    samples: u64,
    /// With [`SpinalDoseMeter::with_trace`]: each sample's peak and conditioned seat value.
    trace: Option<Box<Trace>>,
}

/// What a traced meter ([`SpinalDoseMeter::with_trace`]) hands out per record sample,
/// for per-segment doses: the peaks of `Az` placed at the sample where each half-cycle's
/// maximum lies, and the magnitude of the conditioned seat acceleration.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShockTrace {
    /// Record sample of `peak_m_s2[0]` and `seat_abs_m_s2[0]` (from 0).
    pub first: u64,
    /// Per sample: the positive `Az` peak whose half-cycle has its maximum there (its first
    /// occurrence), else 0. Summing `p⁶` over every sample gives the meter's `Σ Az_i⁶`, in
    /// the same order.
    pub peak_m_s2: Vec<f64>,
    /// Per sample: |conditioned seat acceleration| (the `applies` test).
    pub seat_abs_m_s2: Vec<f64>,
}

/// The trace being built: values from record sample `first` on, final up to
/// [`Trace::complete`].
#[derive(Debug, Clone, PartialEq, Default)]
struct Trace {
    first: u64,
    peak: Vec<f64>,
    seat: Vec<f64>,
    /// Cascade steps taken (the record sample of step `k`'s `Az` is `k − LAG`).
    steps: u64,
    /// The open positive half-cycle: its first sample, and where its maximum lies.
    open: Option<(u64, u64, f64)>,
}

impl Trace {
    /// One cascade step's outputs: `seat` of sample `steps − SEAT_LAG`, `az` of sample
    /// `steps − LAG` (none before the record's first sample).
    #[inline]
    fn step(&mut self, seat: f64, az: f64) {
        let k = self.steps;
        self.steps += 1;
        if k >= Cascade::SEAT_LAG as u64 {
            self.seat.push(seat.abs());
        }
        if k < Cascade::LAG as u64 {
            return;
        }
        let j = k - Cascade::LAG as u64;
        self.peak.push(0.0);
        // As `PeakDetector::step`, with where the maximum lies.
        if az > 0.0 {
            match &mut self.open {
                Some((_, at, max)) => {
                    if az > *max {
                        (*at, *max) = (j, az);
                    }
                }
                None => self.open = Some((j, j, az)),
            }
        } else if let Some((_, at, max)) = self.open.take()
            && let Some(p) = self.peak.get_mut((at - self.first) as usize)
        {
            *p = max;
        }
    }

    /// Samples before this one are final: their `Az` is out, and no open half-cycle holds
    /// them.
    fn complete(&self) -> u64 {
        let az_out = self.steps.saturating_sub(Cascade::LAG as u64);
        self.open.map_or(az_out, |(start, _, _)| start.min(az_out))
    }

    /// Hands out the samples before `end`.
    fn take(&mut self, end: u64) -> ShockTrace {
        let n = (end.saturating_sub(self.first) as usize)
            .min(self.peak.len())
            .min(self.seat.len());
        let out = ShockTrace {
            first: self.first,
            peak_m_s2: self.peak.drain(..n).collect(),
            seat_abs_m_s2: self.seat.drain(..n).collect(),
        };
        self.first += n as u64;
        out
    }
}

/// What the peaks and the conditioned seat acceleration have given so far.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Tally {
    peaks: PeakDetector,
    sum6_m6_s12: f64,
    peak_count: u64,
    max_peak_m_s2: f64,
    max_seat_abs_m_s2: f64,
}

impl Tally {
    #[inline]
    fn seat(&mut self, v: f64) {
        self.max_seat_abs_m_s2 = self.max_seat_abs_m_s2.max(v.abs());
    }

    /// [`Tally::seat`] of every value of `vs`, in eight running maxima. The largest `|v|`
    /// does not depend on the order it is taken in (`max` is exact; a NaN is passed over
    /// either way), so the result is the same as one value at a time.
    fn seat_block(&mut self, vs: &[f64]) {
        const LANES: usize = 8;
        let mut m = [self.max_seat_abs_m_s2; LANES];
        let chunks = vs.chunks_exact(LANES);
        let rest = chunks.remainder();
        for c in chunks {
            for (m, v) in m.iter_mut().zip(c) {
                *m = m.max(v.abs());
            }
        }
        self.max_seat_abs_m_s2 = m.into_iter().fold(f64::NEG_INFINITY, f64::max);
        for &v in rest {
            self.seat(v);
        }
    }

    /// `Dz` (m/s², Formula 2) over the peaks tallied.
    fn dz_m_s2(&self) -> f64 {
        DZ_FACTOR * self.sum6_m6_s12.powf(1.0 / 6.0)
    }

    /// Whether some conditioned seat acceleration exceeded [`APPLIES_ABOVE_M_S2`].
    fn applies(&self) -> bool {
        self.max_seat_abs_m_s2 > APPLIES_ABOVE_M_S2
    }

    #[inline]
    fn az(&mut self, a: f64) {
        if let Some(p) = self.peaks.step(a) {
            self.sum6_m6_s12 += p.powi(6);
            self.peak_count += 1;
            self.max_peak_m_s2 = self.max_peak_m_s2.max(p);
        }
    }
}

impl SpinalDoseMeter {
    /// A meter at `fs_hz`, filters at rest.
    ///
    /// # Errors
    /// [`ExposureError::InvalidSampleRate`] for a non-finite or non-positive rate,
    /// [`ExposureError::ShockSampleRate`] outside [`SHOCK_MIN_FS_HZ`]–[`SHOCK_MAX_FS_HZ`].
    pub fn new(fs_hz: f64) -> Result<Self, ExposureError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(ExposureError::InvalidSampleRate(fs_hz));
        }
        if !(SHOCK_MIN_FS_HZ..=SHOCK_MAX_FS_HZ).contains(&fs_hz) {
            return Err(ExposureError::ShockSampleRate {
                fs_hz,
                min_fs_hz: SHOCK_MIN_FS_HZ,
                max_fs_hz: SHOCK_MAX_FS_HZ,
            });
        }
        let spine = SpineFilter::new(fs_hz);
        Ok(Self {
            fs_hz,
            cascade: Cascade::new(&Conditioner::new(fs_hz), &spine),
            spine,
            tally: Tally::default(),
            samples: 0,
            trace: None,
        })
    }

    /// The meter also tracing each sample's peak and conditioned seat value
    /// ([`SpinalDoseMeter::take_trace`]), for per-segment doses. The dose is unchanged.
    #[must_use]
    pub fn with_trace(mut self) -> Self {
        self.trace = Some(Box::default());
        self
    }

    /// With a trace: the samples whose values are final since the last call (empty
    /// otherwise). A sample is final once its `Az` has left the filters and no positive
    /// half-cycle still open covers it, so the trace lags the samples pushed by the filter
    /// delay (8 samples) and the open half-cycle. Concatenated, the traces cover the record
    /// from sample 0 without gap or overlap.
    pub fn take_trace(&mut self) -> ShockTrace {
        match self.trace.as_deref_mut() {
            Some(t) => {
                let end = t.complete();
                t.take(end)
            }
            None => ShockTrace::default(),
        }
    }

    /// With a trace: the rest of it, up to the last sample pushed, as the dose counts the
    /// record's end ([`SpinalDoseMeter::dz_m_s2`]: the filters' last outputs in, a
    /// half-cycle still open at the end no peak). The meter's dose is unchanged.
    pub fn finish_trace(&mut self) -> ShockTrace {
        let Some(t) = self.trace.as_deref_mut() else {
            return ShockTrace::default();
        };
        let mut c = self.cascade.clone();
        for _ in 0..Cascade::LAG {
            let (seat, az) = c.step(0.0);
            t.step(seat, az);
        }
        t.open = None;
        t.take(self.samples)
    }

    /// Sampling rate (Hz).
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// Feeds vertical seat acceleration (m/s²); any chunking gives the same results.
    pub fn push(&mut self, acc_m_s2: &[f64]) {
        let mut seat = [0.0; PASS];
        let mut az = [0.0; PASS];
        for block in acc_m_s2.chunks(PASS) {
            debug_assert!(
                block.iter().all(|x| x.is_finite()),
                "non-finite seat acceleration"
            );
            let n = block.len();
            self.cascade.run(block, &mut seat[..n], &mut az[..n]);
            // The first steps of a stream give the samples before it: exact zeros, which
            // neither the maximum nor the peaks count.
            self.tally.seat_block(&seat[..n]);
            for &a in &az[..n] {
                self.tally.az(a);
            }
            if let Some(t) = self.trace.as_deref_mut() {
                for (&v, &a) in seat[..n].iter().zip(&az[..n]) {
                    t.step(v, a);
                }
            }
        }
        self.samples += acc_m_s2.len() as u64;
    }

    /// The tally with the samples still inside the cascade (the last [`Cascade::LAG`]
    /// ones) carried through it, the meter itself unchanged.
    fn settled(&self) -> Tally {
        let mut c = self.cascade.clone();
        let mut t = self.tally;
        for k in 0..Cascade::LAG {
            let (seat, az) = c.step(0.0);
            if k < Cascade::LAG - Cascade::SEAT_LAG {
                t.seat(seat);
            }
            t.az(az);
        }
        t
    }

    /// `Dz` (m/s², Formula 2) over the closed half-cycles so far.
    pub fn dz_m_s2(&self) -> f64 {
        self.settled().dz_m_s2()
    }

    /// Number of positive peaks of `Az` counted so far.
    pub fn peak_count(&self) -> u64 {
        self.settled().peak_count
    }

    /// Largest positive peak of `Az` so far (m/s²; 0 before the first).
    pub fn max_peak_m_s2(&self) -> f64 {
        self.settled().max_peak_m_s2
    }

    /// Largest magnitude of the conditioned seat acceleration so far (m/s²).
    pub fn max_seat_abs_m_s2(&self) -> f64 {
        self.settled().max_seat_abs_m_s2
    }

    /// Whether the method applies: some conditioned seat acceleration above
    /// [`APPLIES_ABOVE_M_S2`] in magnitude.
    pub fn applies(&self) -> bool {
        self.settled().applies()
    }

    /// Measured duration `tm` = samples / fs (s).
    pub fn measured_s(&self) -> f64 {
        self.samples as f64 / self.fs_hz
    }

    /// Response `(re, im)` of the digital seat-to-spine filter at `f_hz` (the designed
    /// response [`SpinalDoseMeter::push`] applies, conditioning not included).
    pub fn spine_response_digital(&self, f_hz: f64) -> (f64, f64) {
        let h = self.spine.response(f_hz, self.fs_hz);
        (h.re, h.im)
    }

    /// The `exposure` table's ISO 2631-5 columns: `Dz` and `Dzd` always, `Sd` and `R` for
    /// a valid `occupant`, `P` with a `curve` too. A daily exposure or duration that is not
    /// positive leaves `Dzd` (and what follows from it) NaN; an invalid occupant leaves
    /// `Sd` and `R` out (the pipeline checks the occupant when its settings are read).
    pub fn row(
        &self,
        occupant: Option<&Occupant>,
        curve: Option<&InjuryCurve>,
        daily_exposure_s: f64,
    ) -> crate::alarm::SpinalRow {
        let t = self.settled();
        spinal_row(
            t.dz_m_s2(),
            t.applies(),
            self.measured_s(),
            occupant,
            curve,
            daily_exposure_s,
        )
    }

    /// The dose, risk factor and (given a curve) probability of injury for `occupant`
    /// exposed `daily_exposure_s` a day to vibration like the record pushed so far.
    ///
    /// # Errors
    /// As [`dzd_m_s2`] (no samples yet, bad daily exposure) and [`Occupant::validate`].
    pub fn report(
        &self,
        occupant: &Occupant,
        daily_exposure_s: f64,
        curve: Option<&InjuryCurve>,
    ) -> Result<SpinalDose, ExposureError> {
        let t = self.settled();
        let dz = t.dz_m_s2();
        let dzd = dzd_m_s2(dz, daily_exposure_s, self.measured_s())?;
        let sd = sd_mpa(dzd, occupant.sex);
        let r = r_factor(sd, occupant)?;
        Ok(SpinalDose {
            dz_m_s2: dz,
            dzd_m_s2: dzd,
            sd_mpa: sd,
            r_factor: r,
            p_injury: curve.map(|c| c.probability(r)),
            applies: t.applies(),
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
