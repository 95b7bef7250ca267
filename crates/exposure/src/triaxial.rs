//! Triaxial exposure (ISO 2631-1:1997 §7.2, EU 2002/44/EC Art. 2): per-axis weightings and
//! multiplying factors, the vector sum, the total VDV and the Directive's daily-exposure
//! basis, folded into one `exposure` row per location.
//!
//! For a seated person and health, ISO 2631-1 §7.2.3 weights the horizontal axes x
//! (fore-aft) and y (lateral) with Wd and the vertical axis z with Wk, and multiplies them
//! by `k = 1.4, 1.4, 1.0` before they are compared or combined:
//!
//! - vector sum `a_v = √(k_x² a_wx² + k_y² a_wy² + k_z² a_wz²)` (§6.5, eq. 10);
//! - total VDV `VDV_total = ((k_x VDV_x)⁴ + (k_y VDV_y)⁴ + (k_z VDV_z)⁴)^¼` (§6.5, §8.2.3
//!   note);
//! - daily exposure on the Directive basis (2002/44/EC Art. 2(a)): the highest of
//!   `1.4 a_wx`, `1.4 a_wy` and `a_wz`, scaled to 8 h: `A(8) = max_j(k_j a_wj) √(T / 8 h)`;
//!   the axis it comes from is named (`a8_basis_axis`). A tie goes to z, then x.
//!
//! A location with only a vertical channel (every model location, and a one-axis sensor)
//! has null x and y; its vector sum is `k_z a_wz` and its basis axis is z, so with the
//! default `k_z = 1` its row reads exactly as before.

use crate::ExposureError;
use crate::alarm::ExposureRow;
pub use crate::axis::Axis;
use crate::weighting::Weighting;

/// The frequency weighting and multiplying factor `k` of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisWeighting {
    /// Frequency weighting of the axis.
    pub weighting: Weighting,
    /// Multiplying factor `k` (> 0).
    pub k: f64,
}

/// Weighting and `k` of each axis at a location.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFactors {
    /// Fore-aft.
    pub x: AxisWeighting,
    /// Lateral.
    pub y: AxisWeighting,
    /// Vertical.
    pub z: AxisWeighting,
}

impl Default for AxisFactors {
    /// Seated, health (ISO 2631-1 §7.2.3, Table 1): Wd with k = 1.4 on x and y, Wk with
    /// k = 1 on z.
    fn default() -> Self {
        Self::SEATED_HEALTH
    }
}

impl AxisFactors {
    /// Seated, health (ISO 2631-1 §7.2.3): Wd k = 1.4 on x and y, Wk k = 1 on z.
    pub const SEATED_HEALTH: AxisFactors = AxisFactors {
        x: AxisWeighting {
            weighting: Weighting::Wd,
            k: 1.4,
        },
        y: AxisWeighting {
            weighting: Weighting::Wd,
            k: 1.4,
        },
        z: AxisWeighting {
            weighting: Weighting::Wk,
            k: 1.0,
        },
    };

    /// The setting of one axis.
    pub fn axis(&self, a: Axis) -> AxisWeighting {
        match a {
            Axis::X => self.x,
            Axis::Y => self.y,
            Axis::Z => self.z,
        }
    }

    /// `[k_x, k_y, k_z]`.
    pub fn k(&self) -> [f64; 3] {
        [self.x.k, self.y.k, self.z.k]
    }

    /// Checks every `k`.
    ///
    /// # Errors
    /// [`ExposureError::InvalidConfig`] naming the axis (`k_x`, `k_y`, `k_z`) for a `k` that is not a positive
    /// finite number.
    pub fn validate(&self) -> Result<(), ExposureError> {
        for (a, field) in Axis::ALL.into_iter().zip(["k_x", "k_y", "k_z"]) {
            let k = self.axis(a).k;
            if !(k.is_finite() && k > 0.0) {
                return Err(ExposureError::InvalidConfig {
                    field,
                    reason: format!("{k}: a multiplying factor must be a positive finite number"),
                });
            }
        }
        Ok(())
    }
}

/// `a_v = √(Σ k_j² a_wj²)` over the axes present (m/s²; ISO 2631-1 eq. 10).
pub fn vector_sum_m_s2(k: [f64; 3], aw_m_s2: [Option<f64>; 3]) -> f64 {
    k.iter()
        .zip(aw_m_s2)
        .filter_map(|(k, a)| a.map(|a| (k * a).powi(2)))
        .sum::<f64>()
        .sqrt()
}

/// `VDV_total = (Σ (k_j VDV_j)⁴)^¼` over the axes present (m/s^1.75).
pub fn total_vdv_m_s1_75(k: [f64; 3], vdv_m_s1_75: [Option<f64>; 3]) -> f64 {
    k.iter()
        .zip(vdv_m_s1_75)
        .filter_map(|(k, v)| v.map(|v| (k * v).powi(4)))
        .sum::<f64>()
        .powf(0.25)
}

/// The Directive's basis: the axis with the highest `k_j a_wj`, and that value (m/s²).
/// A tie goes to z, then x; an absent axis never wins. With no axis present, z and 0.
pub fn directive_basis(k: [f64; 3], aw_m_s2: [Option<f64>; 3]) -> (Axis, f64) {
    // z first so that it wins ties, then x, then y.
    [(Axis::Z, 2), (Axis::X, 0), (Axis::Y, 1)]
        .into_iter()
        .filter_map(|(axis, j)| aw_m_s2[j].map(|a| (axis, k[j] * a)))
        .fold(None, |best: Option<(Axis, f64)>, (axis, v)| match best {
            Some((_, b)) if b >= v => best,
            _ => Some((axis, v)),
        })
        .unwrap_or((Axis::Z, 0.0))
}

/// ISO 2631-1 §6.3.3: the basic r.m.s. method underestimates where `MTVV / a_w > 1.5`
/// (eq. 4) or `VDV / (a_w T^¼) > 1.75` (eq. 5); the VDV must then be used. False for a
/// zero `a_w` or duration.
pub fn vdv_required(aw_m_s2: f64, mtvv_m_s2: f64, vdv_m_s1_75: f64, duration_s: f64) -> bool {
    if !(aw_m_s2 > 0.0 && duration_s > 0.0) {
        return false;
    }
    mtvv_m_s2 / aw_m_s2 > 1.5 || vdv_m_s1_75 / (aw_m_s2 * duration_s.powf(0.25)) > 1.75
}

/// Fills a row's triaxial columns from its own (vertical) metrics and, when given, the
/// horizontal rows of the same location: the per-axis values, the vector sum, the total
/// VDV, the Directive basis and A(8) on it, and the §6.3.3 flag over every axis present.
pub fn fold(
    mut z: ExposureRow,
    x: Option<&ExposureRow>,
    y: Option<&ExposureRow>,
    factors: &AxisFactors,
) -> ExposureRow {
    let k = factors.k();
    z.aw_x_m_s2 = x.map(|r| r.aw_m_s2);
    z.aw_y_m_s2 = y.map(|r| r.aw_m_s2);
    z.mtvv_x_m_s2 = x.map(|r| r.mtvv_m_s2);
    z.mtvv_y_m_s2 = y.map(|r| r.mtvv_m_s2);
    z.vdv_x_m_s1_75 = x.map(|r| r.vdv_m_s1_75);
    z.vdv_y_m_s1_75 = y.map(|r| r.vdv_m_s1_75);
    z.crest_factor_x = x.map(|r| r.crest_factor);
    z.crest_factor_y = y.map(|r| r.crest_factor);
    let aw = [z.aw_x_m_s2, z.aw_y_m_s2, Some(z.aw_m_s2)];
    let vdv = [z.vdv_x_m_s1_75, z.vdv_y_m_s1_75, Some(z.vdv_m_s1_75)];
    z.av_m_s2 = vector_sum_m_s2(k, aw);
    z.vdv_total_m_s1_75 = total_vdv_m_s1_75(k, vdv);
    let (axis, basis) = directive_basis(k, aw);
    z.a8_basis_axis = axis;
    z.a8_m_s2 = crate::a8_m_s2(basis, z.duration_s);
    z.vdv_required = std::iter::once(&z)
        .chain(x)
        .chain(y)
        .any(|r| vdv_required(r.aw_m_s2, r.mtvv_m_s2, r.vdv_m_s1_75, r.duration_s));
    if z.band_limit_hz.is_none() {
        z.band_limit_hz = x.or(y).and_then(|r| r.band_limit_hz);
    }
    z
}

/// The location of a horizontal channel `<mass>_x` / `<mass>_y`, and its axis.
pub fn horizontal_of(location: &str) -> Option<(&str, Axis)> {
    if let Some(base) = location.strip_suffix("_x") {
        return Some((base, Axis::X));
    }
    location.strip_suffix("_y").map(|base| (base, Axis::Y))
}

/// Folds the rows of horizontal channels (`<mass>_x`, `<mass>_y`) into the row of their
/// mass with the same source (a measured three-axis sensor's vertical row), and fills the
/// triaxial columns of every row ([`fold`]) with the factors `factors_at` gives for its
/// location (the mass, for a horizontal channel). A horizontal row with no vertical row to
/// go to is kept as it is, with its own metrics as a one-axis location. Order is kept.
pub fn fold_rows(
    rows: Vec<ExposureRow>,
    factors_at: impl Fn(&str) -> AxisFactors,
) -> Vec<ExposureRow> {
    let is_target = |rows: &[ExposureRow], r: &ExposureRow| {
        horizontal_of(&r.location).is_some_and(|(base, _)| {
            rows.iter()
                .any(|v| v.location == base && v.source == r.source)
        })
    };
    let find = |rows: &[ExposureRow], base: &str, axis: Axis, src| {
        rows.iter()
            .find(|r| r.source == src && horizontal_of(&r.location) == Some((base, axis)))
            .cloned()
    };
    let mut out = Vec::with_capacity(rows.len());
    for r in &rows {
        if is_target(&rows, r) {
            continue;
        }
        if let Some((base, _)) = horizontal_of(&r.location) {
            // A horizontal channel whose mass has no row: its own one-axis row.
            out.push(fold(r.clone(), None, None, &factors_at(base)));
            continue;
        }
        let x = find(&rows, &r.location, Axis::X, r.source);
        let y = find(&rows, &r.location, Axis::Y, r.source);
        out.push(fold(
            r.clone(),
            x.as_ref(),
            y.as_ref(),
            &factors_at(&r.location),
        ));
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::alarm::ExposureSource;

    fn row(location: &str, aw: f64, mtvv: f64, vdv: f64, source: ExposureSource) -> ExposureRow {
        ExposureRow {
            location: location.into(),
            duration_s: 3600.0,
            aw_m_s2: aw,
            mtvv_m_s2: mtvv,
            vdv_m_s1_75: vdv,
            crest_factor: mtvv / aw,
            a8_m_s2: crate::a8_m_s2(aw, 3600.0),
            source,
            ..ExposureRow::default()
        }
    }

    /// Hand-computed: per-axis a_w 0.35, 0.28, 0.62 with k = 1.4, 1.4, 1 →
    /// a_v = √(0.49² + 0.392² + 0.62²) = √(0.2401 + 0.153664 + 0.3844) = √0.778164 = 0.88214;
    /// basis max(0.49, 0.392, 0.62) = 0.62 on z.
    #[test]
    fn vector_sum_and_basis_by_hand() {
        let k = AxisFactors::SEATED_HEALTH.k();
        let aw = [Some(0.35), Some(0.28), Some(0.62)];
        let av = vector_sum_m_s2(k, aw);
        assert!((av - 0.778164f64.sqrt()).abs() < 1e-12, "{av}");
        assert!((av - 0.882).abs() < 5e-4);
        assert_eq!(directive_basis(k, aw), (Axis::Z, 0.62));
        // x wins once 1.4 a_wx passes a_wz: 1.4 × 0.5 = 0.7 > 0.62.
        let (axis, v) = directive_basis(k, [Some(0.5), Some(0.28), Some(0.62)]);
        assert_eq!(axis, Axis::X);
        assert!((v - 0.7).abs() < 1e-12);
        // y over x when larger.
        assert_eq!(
            directive_basis(k, [Some(0.1), Some(0.5), Some(0.62)]).0,
            Axis::Y
        );
        // Ties go to z: 1.4 × (0.62 / 1.4) = 0.62.
        assert_eq!(
            directive_basis([1.4, 1.4, 1.0], [Some(0.5), None, Some(0.7)]).0,
            Axis::Z
        );
        // Vertical only: a_v = k_z a_wz.
        assert_eq!(vector_sum_m_s2(k, [None, None, Some(0.62)]), 0.62);
    }

    /// (Σ (k VDV)⁴)^¼ for VDV 2, 1, 3 with k 1.4, 1.4, 1: 2.8⁴ + 1.4⁴ + 3⁴ = 61.4656 +
    /// 3.8416 + 81 = 146.3072.
    #[test]
    fn total_vdv_by_hand() {
        let v = total_vdv_m_s1_75([1.4, 1.4, 1.0], [Some(2.0), Some(1.0), Some(3.0)]);
        assert!((v - 146.3072f64.powf(0.25)).abs() < 1e-12, "{v}");
        assert_eq!(
            total_vdv_m_s1_75([1.4, 1.4, 1.0], [None, None, Some(3.0)]),
            3.0
        );
    }

    #[test]
    fn the_6_3_3_check() {
        // MTVV / a_w = 1.6 > 1.5.
        assert!(vdv_required(1.0, 1.6, 1.0, 16.0));
        // VDV / (a_w T^¼) = 3.6 / (1 × 2) = 1.8 > 1.75.
        assert!(vdv_required(1.0, 1.0, 3.6, 16.0));
        assert!(!vdv_required(1.0, 1.5, 3.5, 16.0));
        assert!(!vdv_required(0.0, 1.0, 1.0, 16.0));
    }

    #[test]
    fn rows_fold_into_their_mass() {
        let m = ExposureSource::Measured;
        let rows = vec![
            row("seat", 0.62, 0.9, 5.0, m),
            row("head", 0.3, 0.4, 2.0, ExposureSource::Model),
            row("seat_x", 0.35, 0.6, 3.0, m),
            row("seat_y", 0.28, 0.3, 2.0, m),
            row("frame_x", 0.2, 0.2, 1.0, m),
        ];
        let out = fold_rows(rows, |_| AxisFactors::default());
        let names: Vec<&str> = out.iter().map(|r| r.location.as_str()).collect();
        assert_eq!(names, ["seat", "head", "frame_x"]);
        let seat = &out[0];
        assert_eq!(seat.aw_x_m_s2, Some(0.35));
        assert_eq!(seat.aw_y_m_s2, Some(0.28));
        assert_eq!(seat.mtvv_x_m_s2, Some(0.6));
        assert_eq!(seat.vdv_y_m_s1_75, Some(2.0));
        assert_eq!(seat.crest_factor_x, Some(0.6 / 0.35));
        assert_eq!(seat.crest_factor_y, Some(0.3 / 0.28));
        assert!((seat.av_m_s2 - 0.778164f64.sqrt()).abs() < 1e-12);
        assert_eq!(seat.a8_basis_axis, Axis::Z);
        assert!((seat.a8_m_s2 - crate::a8_m_s2(0.62, 3600.0)).abs() < 1e-15);
        // MTVV/a_w of x is 0.6 / 0.35 = 1.71 > 1.5.
        assert!(seat.vdv_required);
        // The model row keeps null x and y and reads as before.
        let head = &out[1];
        assert_eq!(head.aw_x_m_s2, None);
        assert_eq!(head.crest_factor_x, None);
        assert_eq!(head.av_m_s2, 0.3);
        assert_eq!(head.a8_m_s2, crate::a8_m_s2(0.3, 3600.0));
        assert!(!head.vdv_required);
    }

    #[test]
    fn bad_k_is_named() {
        let mut f = AxisFactors::default();
        f.y.k = 0.0;
        let e = f.validate().unwrap_err().to_string();
        assert!(e.contains("k_y: 0"), "{e}");
        f.y.k = f64::NAN;
        assert!(f.validate().is_err());
        assert!(AxisFactors::default().validate().is_ok());
    }
}
