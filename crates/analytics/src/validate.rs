//! Model validation against a measured transmissibility curve, and parameter fitting.
//!
//! # Measured curve
//! CSV with a header row and at least the columns `freq_hz` (≥ 0, finite) and `ratio`
//! (finite): the measured |a_num / a_den| (e.g. pelvis over seat, the paper's Fig. 2). Other
//! columns are ignored, `#` starts a comment line. Points are sorted by frequency on load.
//!
//! # Goodness of fit
//! With y the measured ratios, ŷ the model's at the same frequencies and ȳ the mean of y:
//! - `fit_percent` = 100 · (1 − ‖y − ŷ‖₂ / ‖y − ȳ‖₂): the normalised-RMSE fit used in system
//!   identification (MATLAB's `compare`/`goodnessOfFit` "NRMSE" fit). 100 % is a perfect
//!   match, 0 % is no better than the constant ȳ, negative is worse. The paper reports an
//!   89.7 % "goodness-of-fit" without defining it; its measured curve is not published, so the
//!   figure cannot be recomputed (docs/model.md).
//! - `r_squared` = 1 − SS_res / SS_tot with SS_res = Σ (y − ŷ)², SS_tot = Σ (y − ȳ)².
//! - `rmse` = √(SS_res / n), `max_abs_error` = max |y − ŷ|.
//!
//! # Fitting
//! [`fit_parameters`] minimises SS_res over chosen parameters (link stiffness or damping, or a
//! mass) within bounds (default ×0.1 … ×10 of the starting value) with a Nelder–Mead simplex
//! on the logarithms of the parameters, each trial point clamped into the bounds, restarted
//! from its best point until a restart no longer improves (derivative-free, deterministic).

//!
//! # Transmissibility from raw data
//! [`spectral`] estimates |a_measured / a_drive| from two time series (H1 with Welch
//! averaging and coherence; settings in its docs). [`check_drive`] makes sure the comparison
//! is meaningful: the drive mass must separate the measured mass from the road (then the
//! measured mass's motion follows from the drive's alone, and the model's transmissibility is
//! the ratio of the full model's responses, [`model_ratio`] with `den` = the drive mass).
//! [`TransferEstimate::curve`] turns the coherent bins into a [`MeasuredCurve`] for
//! [`goodness_of_fit`] and [`fit_parameters`].
//!
//! # Reference curves
//! [`reference`](mod@reference) holds built-in curves of the seated human (ISO 5982:2001's seat-to-head
//! transmissibility) with their range of validity; the model is compared with them driven at
//! the seat ([`driven_ratio`]) and fitted with [`fit_parameters_to`].

pub mod reference;
pub mod spectral;

use std::path::Path;

use serde::Serialize;
use wheelvib_model::Params;

pub use self::reference::{REFERENCES, ReferenceCurve, driven_ratio, reference};
pub use self::spectral::{H1Welch, RecordingGrid, RecordingH1, TransferEstimate, WelchSettings};
use crate::AnalyticsError;

/// Checks that the motion of `measured` follows from that of `drive` alone: `drive` is a mass
/// that separates some masses from the road (else the model's error lists the ones that can
/// drive), and `measured` is one of them.
pub fn check_drive(params: &Params, drive: &str, measured: &str) -> Result<(), AnalyticsError> {
    let model = params.build()?;
    if model.mass_index(measured).is_none() {
        return Err(AnalyticsError::BadMeasured {
            origin: format!("--measured {measured}"),
            reason: format!(
                "not a mass of the model (masses: {})",
                model.mass_names().join(", ")
            ),
        });
    }
    let driven = model.driven_at(drive)?;
    if !driven.mass_names().iter().any(|m| m == measured) {
        return Err(AnalyticsError::BadMeasured {
            origin: format!("--measured {measured}"),
            reason: format!(
                "its motion does not follow from the {drive} acceleration alone: {drive} separates only {} from the road",
                driven.mass_names().join(", ")
            ),
        });
    }
    Ok(())
}

/// A measured ratio curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasuredCurve {
    /// Frequencies (Hz), ascending.
    pub freq_hz: Vec<f64>,
    /// Measured ratios.
    pub ratio: Vec<f64>,
}

impl MeasuredCurve {
    /// Parses CSV text (see the module docs); `origin` names it in errors.
    pub fn from_csv_str(text: &str, origin: &str) -> Result<Self, AnalyticsError> {
        let bad = |reason: String| AnalyticsError::BadMeasured {
            origin: origin.into(),
            reason,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let headers = rdr
            .headers()
            .map_err(|e| bad(format!("header: {e}")))?
            .clone();
        let find = |name: &str| {
            headers.iter().position(|h| h == name).ok_or_else(|| {
                bad(format!(
                    "no `{name}` column (columns: {}; expected freq_hz,ratio)",
                    headers.iter().collect::<Vec<_>>().join(",")
                ))
            })
        };
        let (fi, ri) = (find("freq_hz")?, find("ratio")?);
        let mut pts: Vec<(f64, f64)> = Vec::new();
        for (i, rec) in rdr.records().enumerate() {
            let row = i + 1;
            let rec = rec.map_err(|e| bad(format!("data row {row}: {e}")))?;
            let get = |idx: usize, name: &str| -> Result<f64, AnalyticsError> {
                let s = rec.get(idx).unwrap_or("");
                let v: f64 = s.parse().map_err(|_| {
                    bad(format!(
                        "data row {row}, column {name}: {s:?} is not a number"
                    ))
                })?;
                if !v.is_finite() {
                    return Err(bad(format!(
                        "data row {row}, column {name}: {s} is not finite"
                    )));
                }
                Ok(v)
            };
            let (f, r) = (get(fi, "freq_hz")?, get(ri, "ratio")?);
            if f < 0.0 {
                return Err(bad(format!(
                    "data row {row}, column freq_hz: {f} is negative"
                )));
            }
            pts.push((f, r));
        }
        if pts.len() < 2 {
            return Err(bad(format!("needs at least 2 points, found {}", pts.len())));
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Self {
            freq_hz: pts.iter().map(|p| p.0).collect(),
            ratio: pts.iter().map(|p| p.1).collect(),
        })
    }

    /// Reads a CSV file.
    pub fn read(path: &Path) -> Result<Self, AnalyticsError> {
        let text = std::fs::read_to_string(path).map_err(|error| AnalyticsError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_csv_str(&text, &path.display().to_string())
    }
}

/// Agreement between a measured and a modelled curve (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GoodnessOfFit {
    /// Points compared.
    pub n: usize,
    /// 100 · (1 − ‖y − ŷ‖ / ‖y − ȳ‖), percent.
    pub fit_percent: f64,
    /// 1 − SS_res / SS_tot.
    pub r_squared: f64,
    /// √(SS_res / n).
    pub rmse: f64,
    /// max |y − ŷ|.
    pub max_abs_error: f64,
    /// SS_res = Σ (y − ŷ)².
    pub ss_res: f64,
}

/// Goodness of fit of `model` to `measured` (same points, in the same order).
///
/// # Errors
/// [`AnalyticsError::BadMeasured`] for different lengths, fewer than 2 points, or a constant
/// measured curve (SS_tot = 0, the measures are undefined).
pub fn goodness_of_fit(measured: &[f64], model: &[f64]) -> Result<GoodnessOfFit, AnalyticsError> {
    let bad = |reason: String| AnalyticsError::BadMeasured {
        origin: "comparison".into(),
        reason,
    };
    if measured.len() != model.len() || measured.len() < 2 {
        return Err(bad(format!(
            "{} measured and {} model points (need equal, at least 2)",
            measured.len(),
            model.len()
        )));
    }
    let n = measured.len();
    let mean = measured.iter().sum::<f64>() / n as f64;
    let ss_tot: f64 = measured.iter().map(|y| (y - mean) * (y - mean)).sum();
    if ss_tot <= 0.0 {
        return Err(bad(
            "the measured ratio is constant; fit percentage and R² are undefined".into(),
        ));
    }
    let ss_res: f64 = measured
        .iter()
        .zip(model)
        .map(|(y, m)| (y - m) * (y - m))
        .sum();
    Ok(GoodnessOfFit {
        n,
        fit_percent: 100.0 * (1.0 - (ss_res / ss_tot).sqrt()),
        r_squared: 1.0 - ss_res / ss_tot,
        rmse: (ss_res / n as f64).sqrt(),
        max_abs_error: measured
            .iter()
            .zip(model)
            .map(|(y, m)| (y - m).abs())
            .fold(0.0, f64::max),
        ss_res,
    })
}

/// |a_num / a_den| of the model built from `params` at `freqs_hz` (both tyres on the same
/// road).
pub fn model_ratio(
    params: &Params,
    freqs_hz: &[f64],
    num: &str,
    den: &str,
) -> Result<Vec<f64>, AnalyticsError> {
    Ok(params.build()?.acceleration_ratio(freqs_hz, num, den)?)
}

/// Which value a fit parameter is.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamTarget {
    /// `<link>.k_n_m`.
    Stiffness(String),
    /// `<link>.c_n_s_m`.
    Damping(String),
    /// `<mass>.mass_kg`.
    Mass(String),
}

/// One parameter to fit, with its bounds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitParam {
    /// As written: `pelvis_seat.k_n_m`, `pelvis_seat.c_n_s_m`, `seat.mass_kg`.
    pub spec: String,
    /// The value it is.
    pub target: ParamTarget,
    /// Lower bound (> 0).
    pub lower: f64,
    /// Upper bound (≥ lower).
    pub upper: f64,
}

impl FitParam {
    /// Parses `<link>.k_n_m`, `<link>.c_n_s_m` or `<mass>.mass_kg`, checks the name exists in
    /// `base`, and sets the default bounds ×0.1 … ×10 of its value there.
    pub fn parse(spec: &str, base: &Params) -> Result<Self, AnalyticsError> {
        let bad = |reason: String| AnalyticsError::BadFitParam {
            spec: spec.into(),
            reason,
        };
        let (name, field) = spec
            .split_once('.')
            .ok_or_else(|| bad("expected <link>.k_n_m, <link>.c_n_s_m or <mass>.mass_kg".into()))?;
        let target = match field {
            "k_n_m" => ParamTarget::Stiffness(name.into()),
            "c_n_s_m" => ParamTarget::Damping(name.into()),
            "mass_kg" => ParamTarget::Mass(name.into()),
            other => {
                return Err(bad(format!(
                    "unknown field {other:?} (k_n_m, c_n_s_m or mass_kg)"
                )));
            }
        };
        let mut p = Self {
            spec: spec.into(),
            target,
            lower: 0.0,
            upper: 0.0,
        };
        let v = p.get(base).ok_or_else(|| {
            let (kind, names): (&str, Vec<&str>) = match p.target {
                ParamTarget::Mass(_) => {
                    ("mass", base.mass.iter().map(|m| m.name.as_str()).collect())
                }
                _ => ("link", base.link.iter().map(|l| l.name.as_str()).collect()),
            };
            bad(format!(
                "no {kind} named {name:?} (known: {})",
                names.join(", ")
            ))
        })?;
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(format!(
                "starting value {v} must be positive to fit in log space"
            )));
        }
        p.lower = v * 0.1;
        p.upper = v * 10.0;
        Ok(p)
    }

    /// Replaces the bounds.
    pub fn with_bounds(mut self, lower: f64, upper: f64) -> Result<Self, AnalyticsError> {
        if !(lower.is_finite() && upper.is_finite() && lower > 0.0 && upper >= lower) {
            return Err(AnalyticsError::BadFitParam {
                spec: self.spec,
                reason: format!("bounds {lower}..{upper} must be positive, finite and ordered"),
            });
        }
        self.lower = lower;
        self.upper = upper;
        Ok(self)
    }

    /// The parameter's value in `p`.
    pub fn get(&self, p: &Params) -> Option<f64> {
        match &self.target {
            ParamTarget::Stiffness(l) => p.link.iter().find(|x| &x.name == l).map(|x| x.k_n_m),
            ParamTarget::Damping(l) => p.link.iter().find(|x| &x.name == l).map(|x| x.c_n_s_m),
            ParamTarget::Mass(m) => p.mass.iter().find(|x| &x.name == m).map(|x| x.mass_kg),
        }
    }

    fn set(&self, p: &mut Params, v: f64) {
        match &self.target {
            ParamTarget::Stiffness(l) => p
                .link
                .iter_mut()
                .filter(|x| &x.name == l)
                .for_each(|x| x.k_n_m = v),
            ParamTarget::Damping(l) => p
                .link
                .iter_mut()
                .filter(|x| &x.name == l)
                .for_each(|x| x.c_n_s_m = v),
            ParamTarget::Mass(m) => p
                .mass
                .iter_mut()
                .filter(|x| &x.name == m)
                .for_each(|x| x.mass_kg = v),
        }
    }
}

/// Optimiser settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Most objective evaluations (each builds the model and solves every frequency).
    pub max_evals: usize,
    /// Stop when the simplex spans less than this in every log-parameter (relative size).
    pub x_tol: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            max_evals: 4000,
            x_tol: 1e-10,
        }
    }
}

/// One fitted value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FittedValue {
    /// As written.
    pub spec: String,
    /// Starting value.
    pub initial: f64,
    /// Fitted value.
    pub fitted: f64,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// The fitted value sits on a bound (within 1e-6 relative): the optimum may lie outside.
    pub at_bound: bool,
}

/// What a fit found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitResult {
    /// Per parameter.
    pub values: Vec<FittedValue>,
    /// Goodness of fit with the starting parameters.
    pub before: GoodnessOfFit,
    /// Goodness of fit with the fitted parameters.
    pub after: GoodnessOfFit,
    /// Objective evaluations used.
    pub evaluations: usize,
    /// The simplex shrank below `x_tol` (false: `max_evals` ran out).
    pub converged: bool,
    /// The fitted parameter set.
    #[serde(skip)]
    pub params: Params,
}

/// Fits `fit` (at least one parameter) of `base` to `measured` (see the module docs).
pub fn fit_parameters(
    base: &Params,
    measured: &MeasuredCurve,
    num: &str,
    den: &str,
    fit: &[FitParam],
    opts: &FitOptions,
) -> Result<FitResult, AnalyticsError> {
    fit_parameters_to(base, measured, fit, opts, &|p: &Params, f: &[f64]| {
        model_ratio(p, f, num, den)
    })
}

/// The model's curve at a set of frequencies, for [`fit_parameters_to`].
pub type ModelCurve<'a> = dyn Fn(&Params, &[f64]) -> Result<Vec<f64>, AnalyticsError> + 'a;

/// [`fit_parameters`] with any model curve: `curve(params, freqs)` is what is compared with
/// `measured` (e.g. [`driven_ratio`] for a reference curve).
pub fn fit_parameters_to(
    base: &Params,
    measured: &MeasuredCurve,
    fit: &[FitParam],
    opts: &FitOptions,
    curve: &ModelCurve<'_>,
) -> Result<FitResult, AnalyticsError> {
    if fit.is_empty() {
        return Err(AnalyticsError::BadFitParam {
            spec: String::new(),
            reason: "nothing to fit".into(),
        });
    }
    let initial: Vec<f64> = fit
        .iter()
        .map(|f| f.get(base).unwrap_or(f64::NAN).clamp(f.lower, f.upper))
        .collect();
    let before = goodness_of_fit(&measured.ratio, &curve(base, &measured.freq_hz)?)?;
    let lo: Vec<f64> = fit.iter().map(|f| f.lower.ln()).collect();
    let hi: Vec<f64> = fit.iter().map(|f| f.upper.ln()).collect();
    let with = |u: &[f64]| {
        let mut p = base.clone();
        for (f, &ui) in fit.iter().zip(u) {
            f.set(&mut p, ui.exp());
        }
        p
    };
    let objective = |u: &[f64]| -> f64 {
        match curve(&with(u), &measured.freq_hz) {
            Ok(m) => measured
                .ratio
                .iter()
                .zip(&m)
                .map(|(y, v)| (y - v) * (y - v))
                .sum(),
            Err(_) => f64::INFINITY,
        }
    };
    let u0: Vec<f64> = initial.iter().map(|v| v.ln()).collect();
    let mut evaluations = 0;
    let mut best = (u0.clone(), objective(&u0));
    evaluations += 1;
    let mut converged = false;
    // Restart from the best point until a restart no longer improves it.
    for _ in 0..8 {
        let (u, f, evals, conv) = nelder_mead(
            &objective,
            &best.0,
            &lo,
            &hi,
            opts.x_tol,
            opts.max_evals.saturating_sub(evaluations),
        );
        evaluations += evals;
        converged = conv;
        let improved = f < best.1 * (1.0 - 1e-9) || (best.1 > 0.0 && f == 0.0);
        if f <= best.1 {
            best = (u, f);
        }
        if !improved || evaluations >= opts.max_evals {
            break;
        }
    }
    let params = with(&best.0);
    let after = goodness_of_fit(&measured.ratio, &curve(&params, &measured.freq_hz)?)?;
    let values = fit
        .iter()
        .zip(&initial)
        .zip(&best.0)
        .map(|((f, &init), &u)| {
            let v = u.exp();
            let near = |b: f64| (v - b).abs() <= 1e-6 * b;
            FittedValue {
                spec: f.spec.clone(),
                initial: init,
                fitted: v,
                lower: f.lower,
                upper: f.upper,
                at_bound: near(f.lower) || near(f.upper),
            }
        })
        .collect();
    Ok(FitResult {
        values,
        before,
        after,
        evaluations,
        converged,
        params,
    })
}

/// Bounded Nelder–Mead (reflection 1, expansion 2, contraction ½, shrink ½), every point
/// clamped into `[lo, hi]`. Returns (best point, its value, evaluations, converged).
fn nelder_mead(
    f: &dyn Fn(&[f64]) -> f64,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    x_tol: f64,
    max_evals: usize,
) -> (Vec<f64>, f64, usize, bool) {
    let n = x0.len();
    let clamp = |x: Vec<f64>| -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(i, v)| v.clamp(lo[i], hi[i]))
            .collect()
    };
    let mut evals = 0;
    let eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        f(x)
    };
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let x0 = clamp(x0.to_vec());
    let f0 = eval(&x0, &mut evals);
    simplex.push((x0.clone(), f0));
    for i in 0..n {
        let span = (hi[i] - lo[i]).max(1e-12);
        let mut x = x0.clone();
        let step = 0.1 * span;
        x[i] = if x[i] + step <= hi[i] {
            x[i] + step
        } else {
            x[i] - step
        };
        let x = clamp(x);
        let fx = eval(&x, &mut evals);
        simplex.push((x, fx));
    }
    let mut converged = false;
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let size = (0..n)
            .map(|j| {
                let (mn, mx) = simplex
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                        (a.min(p.0[j]), b.max(p.0[j]))
                    });
                mx - mn
            })
            .fold(0.0, f64::max);
        if size < x_tol {
            converged = true;
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|p| p.0[j]).sum::<f64>() / n as f64)
            .collect();
        let worst = simplex[n].clone();
        let along = |t: f64| {
            clamp(
                (0..n)
                    .map(|j| centroid[j] + t * (worst.0[j] - centroid[j]))
                    .collect(),
            )
        };
        let xr = along(-1.0);
        let fr = eval(&xr, &mut evals);
        if fr < simplex[0].1 {
            let xe = along(-2.0);
            let fe = eval(&xe, &mut evals);
            simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (xr, fr);
        } else {
            let (xc, fc) = if fr < worst.1 {
                let x = along(-0.5);
                let fx = eval(&x, &mut evals);
                (x, fx)
            } else {
                let x = along(0.5);
                let fx = eval(&x, &mut evals);
                (x, fx)
            };
            if fc < worst.1.min(fr) {
                simplex[n] = (xc, fc);
            } else {
                let best = simplex[0].0.clone();
                for p in simplex.iter_mut().skip(1) {
                    let x = clamp((0..n).map(|j| best[j] + 0.5 * (p.0[j] - best[j])).collect());
                    let fx = eval(&x, &mut evals);
                    *p = (x, fx);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (x, fx) = simplex.swap_remove(0);
    (x, fx, evals, converged)
}

#[cfg(test)]
mod tests;
