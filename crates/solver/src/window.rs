//! The window length of the per-window summaries: the one check of a `window_s` setting and
//! the one rule that turns it into a number of samples (pipeline stages, `simulate`,
//! `cushions` and every pipeline file go through these).

use crate::SolverError;

/// `window_s` (s) if it is a usable window length: positive and finite.
pub fn check_window_s(window_s: f64) -> Result<f64, SolverError> {
    if window_s.is_finite() && window_s > 0.0 {
        Ok(window_s)
    } else {
        Err(SolverError::BadWindow { window_s })
    }
}

/// Samples per window of `window_s` at sample period `dt_s`: the nearest whole number, and
/// at least one.
pub fn window_rows(window_s: f64, dt_s: f64) -> usize {
    ((window_s / dt_s).round() as usize).max(1)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn window_lengths() {
        assert_eq!(check_window_s(0.5).unwrap(), 0.5);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = check_window_s(bad).unwrap_err();
            assert!(matches!(e, SolverError::BadWindow { .. }), "{bad}");
            assert!(e.to_string().contains(&bad.to_string()), "{e}");
        }
        assert_eq!(window_rows(1.0, 1e-3), 1000);
        assert_eq!(window_rows(0.37, 1e-3), 370);
        assert_eq!(window_rows(0.0015, 1e-3), 2, "half a sample rounds up");
        assert_eq!(window_rows(0.0004, 1e-3), 1, "at least one sample");
        assert_eq!(window_rows(1.0, 1.0 / 3.0), 3);
    }
}
