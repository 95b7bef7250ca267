//! Built-in reference curves of the seated human body, to put the model next to.
//!
//! # ISO 5982:2001, Annex C: seat-to-head transmissibility
//! The mean modulus of the vertical seat-to-head transmissibility of seated adults, written
//! in the standard's Annex C as a rational function of `s = j·f` (f in Hz, **not** ω):
//!
//! ```text
//! |H(f)| = | K · Π_{i=1..3} (s² + A_i s + B_i) / Π_{i=1..4} (s² + C_i s + D_i) |,  s = j f
//! K = 275;  A = (13.16, 4.24, 3.62),  B = (149.65, 38.0, 9.83)
//!           C = (28.21, 10.69, 3.67, 3.78),  D = (324, 121, 30.25, 12.96)
//! ```
//!
//! 1.00 at 0 Hz (K·ΠB/ΠD = 1.0002), 1.47 at 4 and 5 Hz (largest, 1.50, at 4.48 Hz), 0.96 at
//! 10 Hz, 0.50 at 20 Hz. Valid from 0.5 to 20 Hz, for adults of 49–93 kg seated erect
//! without a backrest, under vertical vibration of 1–5 m/s² r.m.s. (the conditions of the
//! data behind it). Outside them it is not a reference: a backrest, another posture, a
//! child or a much stronger or weaker vibration moves the resonance.
//!
//! The standard also gives the seated body's driving-point apparent mass and mechanical
//! impedance as ranges of values; wheelvib does not carry them: no public source of their
//! coefficients was found that could be checked, and a curve nobody can check is not a
//! reference.
//!
//! # Comparing the model
//! The model is driven at the reference's drive mass (`seat`) as `--drive seat` does
//! ([`wheelvib_model::Model::driven_at`]): the seat-driven sub-model (head to pelvis, the
//! `pelvis_seat` link to a base that moves with the seat), and its transmissibility
//! `|H_head / H_seat|` is [`driven_ratio`]. The comparison grid is
//! [`ReferenceCurve::grid_hz`]: uniform 0.1 Hz steps over the valid band, so the goodness
//! of fit weighs every part of the band by its width.

use serde::Serialize;
use wheelvib_model::{Complex, Params, RoadWeights};

use super::MeasuredCurve;
use crate::AnalyticsError;

/// A reference transmissibility curve given as a rational function of `s = j·f` (f in Hz).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReferenceCurve {
    /// The name `--reference` takes.
    pub name: &'static str,
    /// What the curve is and where it comes from.
    pub title: &'static str,
    /// The mass whose motion is the output (numerator).
    pub num: &'static str,
    /// The mass driven (denominator): the model is driven there.
    pub drive: &'static str,
    /// Lowest frequency of validity, Hz.
    pub f_min_hz: f64,
    /// Highest frequency of validity, Hz.
    pub f_max_hz: f64,
    /// The subjects and conditions the curve holds for.
    pub conditions: &'static str,
    /// Gain K.
    pub gain: f64,
    /// Numerator factors `s² + a s + b`, as `(a, b)`.
    pub numerator: &'static [(f64, f64)],
    /// Denominator factors `s² + c s + d`, as `(c, d)`.
    pub denominator: &'static [(f64, f64)],
}

/// ISO 5982:2001 Annex C, mean seat-to-head transmissibility.
pub const ISO5982_SEAT_TO_HEAD: ReferenceCurve = ReferenceCurve {
    name: "iso5982-seat-to-head",
    title: "ISO 5982:2001 Annex C: mean seat-to-head transmissibility of seated adults",
    num: "head",
    drive: "seat",
    f_min_hz: 0.5,
    f_max_hz: 20.0,
    conditions: "adults of 49-93 kg, seated erect without a backrest, \
vertical vibration of 1-5 m/s^2 r.m.s., 0.5-20 Hz",
    gain: 275.0,
    numerator: &[(13.16, 149.65), (4.24, 38.0), (3.62, 9.83)],
    denominator: &[(28.21, 324.0), (10.69, 121.0), (3.67, 30.25), (3.78, 12.96)],
};

/// Every built-in reference curve.
pub const REFERENCES: [ReferenceCurve; 1] = [ISO5982_SEAT_TO_HEAD];

/// Step of the comparison grid over the valid band, Hz.
pub const GRID_STEP_HZ: f64 = 0.1;

/// The built-in reference named `name`; the error lists the valid names.
pub fn reference(name: &str) -> Result<&'static ReferenceCurve, AnalyticsError> {
    REFERENCES
        .iter()
        .find(|r| r.name == name)
        .ok_or_else(|| AnalyticsError::UnknownReference {
            name: name.into(),
            known: REFERENCES
                .iter()
                .map(|r| r.name)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

impl ReferenceCurve {
    /// The complex value of the rational function at `f_hz` (s = j·f).
    pub fn complex_at(&self, f_hz: f64) -> Complex<f64> {
        let s = Complex::new(0.0, f_hz);
        let factor = |(a, b): &(f64, f64)| s * s + s * *a + *b;
        let num = self
            .numerator
            .iter()
            .fold(Complex::new(self.gain, 0.0), |p, q| p * factor(q));
        let den = self
            .denominator
            .iter()
            .fold(Complex::new(1.0, 0.0), |p, q| p * factor(q));
        num / den
    }

    /// The transmissibility modulus at `f_hz`.
    pub fn magnitude_at(&self, f_hz: f64) -> f64 {
        self.complex_at(f_hz).norm()
    }

    /// The comparison grid: `f_min_hz, f_min_hz + 0.1, …, f_max_hz`.
    pub fn grid_hz(&self) -> Vec<f64> {
        let n = ((self.f_max_hz - self.f_min_hz) / GRID_STEP_HZ).round() as usize;
        (0..=n)
            .map(|i| self.f_min_hz + i as f64 * GRID_STEP_HZ)
            .collect()
    }

    /// The curve on [`ReferenceCurve::grid_hz`], as a curve for [`super::goodness_of_fit`]
    /// and [`super::fit_parameters_to`].
    pub fn curve(&self) -> MeasuredCurve {
        let freq_hz = self.grid_hz();
        let ratio = freq_hz.iter().map(|&f| self.magnitude_at(f)).collect();
        MeasuredCurve { freq_hz, ratio }
    }

    /// The model's curve to compare with this one: [`driven_ratio`] at the drive mass.
    pub fn model_curve(
        &self,
        params: &Params,
        freqs_hz: &[f64],
    ) -> Result<Vec<f64>, AnalyticsError> {
        driven_ratio(params, self.drive, self.num, freqs_hz)
    }
}

/// `|H_num / H_drive|` of the sub-model driven at `drive` ([`wheelvib_model::Model::driven_at`]):
/// the absolute motion of `num` per unit motion of the drive mass.
pub fn driven_ratio(
    params: &Params,
    drive: &str,
    num: &str,
    freqs_hz: &[f64],
) -> Result<Vec<f64>, AnalyticsError> {
    let driven = params.build()?.driven_at(drive)?;
    let i = driven
        .mass_index(num)
        .ok_or_else(|| AnalyticsError::BadMeasured {
            origin: format!("reference output {num}"),
            reason: format!(
                "not among the masses the {drive} drives ({})",
                driven.mass_names().join(", ")
            ),
        })?;
    Ok(driven
        .frequency_response(freqs_hz, RoadWeights::SameRoad)?
        .disp_transmissibility(i))
}

/// Where a curve is largest: (frequency Hz, value). Refines the grid's largest point with a
/// parabola through it and its neighbours (the grid's own point at an end of the band).
pub fn peak(freqs_hz: &[f64], values: &[f64]) -> Option<(f64, f64)> {
    let (i, _) = values
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    let at = |j: usize| Some((*freqs_hz.get(j)?, *values.get(j)?));
    let here = at(i)?;
    if i == 0 || i + 1 >= values.len().min(freqs_hz.len()) {
        return Some(here);
    }
    let ((f0, y0), (f1, y1), (f2, y2)) = (at(i - 1)?, here, at(i + 1)?);
    let denom = y0 - 2.0 * y1 + y2;
    let h = f1 - f0;
    if denom >= 0.0 || (f2 - f1 - h).abs() > 1e-9 * h.abs().max(1.0) {
        return Some(here);
    }
    let t = 0.5 * (y0 - y2) / denom;
    Some((f1 + t * h, y1 - 0.25 * (y0 - y2) * t))
}

/// A curve's largest value and where it is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// Frequency of the peak, Hz.
    pub freq_hz: f64,
    /// The curve's value there.
    pub value: f64,
}

/// A parameter set next to a reference curve, over the reference's valid band.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The reference's peak.
    pub reference_peak: Peak,
    /// The model's peak in the valid band.
    pub model_peak: Peak,
    /// Goodness of fit of the model to the reference ([`super::goodness_of_fit`]).
    pub goodness_of_fit: super::GoodnessOfFit,
}

impl ReferenceCurve {
    /// Compares the model built from `params` with this reference on [`ReferenceCurve::grid_hz`].
    pub fn compare(&self, params: &Params) -> Result<Comparison, AnalyticsError> {
        let r = self.curve();
        let m = self.model_curve(params, &r.freq_hz)?;
        let peak_of = |v: &[f64]| {
            peak(&r.freq_hz, v)
                .map(|(freq_hz, value)| Peak { freq_hz, value })
                .ok_or_else(|| AnalyticsError::BadMeasured {
                    origin: self.name.into(),
                    reason: "empty comparison grid".into(),
                })
        };
        Ok(Comparison {
            reference_peak: peak_of(&r.ratio)?,
            model_peak: peak_of(&m)?,
            goodness_of_fit: super::goodness_of_fit(&r.ratio, &m)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};

    use super::*;

    #[test]
    fn iso5982_equals_the_annex_c_formula() {
        let r = reference("iso5982-seat-to-head").unwrap();
        // K·ΠB/ΠD at 0 Hz, written out.
        let static_gain = 275.0 * 149.65 * 38.0 * 9.83 / (324.0 * 121.0 * 30.25 * 12.96);
        assert!((r.magnitude_at(0.0) - static_gain).abs() < 1e-12);
        for (f, want) in [
            (0.0, 1.00),
            (4.0, 1.47),
            (5.0, 1.47),
            (10.0, 0.96),
            (20.0, 0.50),
        ] {
            let got = r.magnitude_at(f);
            assert!((got - want).abs() <= 0.01, "{f} Hz: {got} vs {want}");
        }
        // The formula term by term at 4 Hz (s = j·4): an independent evaluation.
        let s = Complex::new(0.0, 4.0);
        let q = |a: f64, b: f64| s * s + s * a + b;
        let h = q(13.16, 149.65) * q(4.24, 38.0) * q(3.62, 9.83) * 275.0
            / (q(28.21, 324.0) * q(10.69, 121.0) * q(3.67, 30.25) * q(3.78, 12.96));
        assert!((r.complex_at(4.0) - h).norm() < 1e-12);
        let g = r.grid_hz();
        assert_eq!(g.len(), 196);
        assert!((g[0] - 0.5).abs() < 1e-12 && (g[195] - 20.0).abs() < 1e-12);
        let (fp, vp) = peak(&g, &r.curve().ratio).unwrap();
        assert!(
            (fp - 4.48).abs() < 0.02 && (vp - 1.5018).abs() < 1e-3,
            "{fp} {vp}"
        );
    }

    #[test]
    fn unknown_reference_lists_the_names() {
        let e = reference("iso5982").unwrap_err();
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("iso5982-seat-to-head"), "{e}");
    }

    /// Independent of `Model::driven_at`: the seat-driven occupant in absolute coordinates
    /// with the seat as a moving base, `(K − ω²M + jωC) Y = (k_ps + jω c_ps) e_pelvis · Y_seat`,
    /// assembled here from the parameter list.
    fn head_over_seat_direct(p: &Params, f_hz: f64) -> f64 {
        let body = [
            "head",
            "back",
            "torso",
            "thorax",
            "diaphragm",
            "abdomen",
            "pelvis",
        ];
        let idx = |n: &str| body.iter().position(|b| *b == n);
        let n = body.len();
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let mut z = DMatrix::<Complex<f64>>::zeros(n, n);
        let mut rhs = DVector::<Complex<f64>>::zeros(n);
        for m in &p.mass {
            if let Some(i) = idx(&m.name) {
                z[(i, i)] -= Complex::new(w * w * m.mass_kg, 0.0);
            }
        }
        for l in &p.link {
            let y = Complex::new(l.k_n_m, w * l.c_n_s_m);
            match (idx(&l.a), idx(&l.b)) {
                (Some(i), Some(j)) => {
                    z[(i, i)] += y;
                    z[(j, j)] += y;
                    z[(i, j)] -= y;
                    z[(j, i)] -= y;
                }
                (Some(i), None) | (None, Some(i)) => {
                    assert!(l.a == "seat" || l.b == "seat", "{}", l.name);
                    z[(i, i)] += y;
                    rhs[i] += y;
                }
                (None, None) => {}
            }
        }
        let y = z.lu().solve(&rhs).unwrap();
        y[0].norm()
    }

    #[test]
    fn model_curve_is_the_seat_driven_head_transmissibility() {
        let r = &ISO5982_SEAT_TO_HEAD;
        let mut fitted = Params::paper();
        for l in &mut fitted.link {
            if l.name == "pelvis_seat" || l.name == "back_pelvis" {
                l.k_n_m *= 2.5;
                l.c_n_s_m *= 0.7;
            }
        }
        for p in [Params::paper(), fitted] {
            let g = r.grid_hz();
            let m = r.model_curve(&p, &g).unwrap();
            for (f, v) in g.iter().zip(&m) {
                let want = head_over_seat_direct(&p, *f);
                assert!(
                    (v - want).abs() <= 1e-9 * want.max(1.0),
                    "{f} Hz: {v} vs {want}"
                );
            }
        }
        // The paper's set: 2.15 at 2 Hz, 0.45 at 5 Hz, 0.12 at 10 Hz (the issue's figures).
        let m = r.model_curve(&Params::paper(), &[2.0, 5.0, 10.0]).unwrap();
        for (got, want) in m.iter().zip([2.15, 0.45, 0.12]) {
            assert!((got - want).abs() < 0.01, "{got} vs {want}");
        }
    }
}
