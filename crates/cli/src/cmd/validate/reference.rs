//! `wheelvib validate --reference NAME`: the model, driven at the reference's drive mass,
//! against a built-in reference curve of the seated human (ISO 5982), with the curve mode's
//! goodness of fit, plot and bounded fit.

use std::path::Path;

use serde::Serialize;
use wheelvib_analytics::validate::reference::{self as refs, Peak, peak};
use wheelvib_analytics::{
    FitOptions, GoodnessOfFit, ReferenceCurve, fit_parameters_to, goodness_of_fit,
};
use wheelvib_model::Params;

use super::{FitOutput, ValidateArgs, fit_lines, fit_specs, write_fitted};
use crate::cmd::common::{classify, emit, load_params};
use crate::plot::{Band, Chart, HLine, Series, line_chart_with_band};

#[derive(Serialize)]
struct ReferenceInfo<'a> {
    name: &'a str,
    title: &'a str,
    conditions: &'a str,
    f_min_hz: f64,
    f_max_hz: f64,
    formula: &'static str,
    gain: f64,
    numerator: &'a [(f64, f64)],
    denominator: &'a [(f64, f64)],
}

#[derive(Serialize)]
struct Peaks {
    reference: Peak,
    model: Peak,
    #[serde(skip_serializing_if = "Option::is_none")]
    fitted: Option<Peak>,
}

/// The curve mode's keys (`measured_ratio` = the reference on the grid, also as
/// `reference_ratio`), plus the reference, the drive and the peaks.
#[derive(Serialize)]
struct Output<'a> {
    mode: &'static str,
    reference: ReferenceInfo<'a>,
    num: &'a str,
    den: &'a str,
    drive: &'a str,
    freq_hz: &'a [f64],
    reference_ratio: &'a [f64],
    measured_ratio: &'a [f64],
    model_ratio: &'a [f64],
    goodness_of_fit: GoodnessOfFit,
    peaks: Peaks,
    #[serde(skip_serializing_if = "Option::is_none")]
    fit: Option<FitOutput<'a>>,
}

/// Runs the reference mode.
pub(super) fn run(a: &ValidateArgs, name: &str) -> anyhow::Result<()> {
    let r = refs::reference(name).map_err(classify)?;
    let base = load_params(a.params.as_deref())?;
    let curve = r.curve();
    let model = r.model_curve(&base, &curve.freq_hz).map_err(classify)?;
    let gof = goodness_of_fit(&curve.ratio, &model).map_err(classify)?;
    check_specs(r, &base, &a.fit)?;
    let specs = fit_specs(a, &base)?;
    let fit = if specs.is_empty() {
        None
    } else {
        let opts = FitOptions {
            max_evals: a.max_evals.max(10),
            ..FitOptions::default()
        };
        Some(
            fit_parameters_to(&base, &curve, &specs, &opts, &|p: &Params, f: &[f64]| {
                r.model_curve(p, f)
            })
            .map_err(classify)?,
        )
    };
    let fitted_ratio = match &fit {
        Some(f) => Some(r.model_curve(&f.params, &curve.freq_hz).map_err(classify)?),
        None => None,
    };
    let peak_of =
        |v: &[f64]| peak(&curve.freq_hz, v).map(|(freq_hz, value)| Peak { freq_hz, value });
    let (Some(ref_peak), Some(model_peak)) = (peak_of(&curve.ratio), peak_of(&model)) else {
        return Err(anyhow::anyhow!("empty comparison grid"));
    };
    let fitted_peak = fitted_ratio.as_deref().and_then(peak_of);

    if let Some(path) = &a.plot {
        plot(r, &base, fit.as_ref().map(|f| &f.params), path)?;
        eprintln!("chart: {}", path.display());
    }
    write_fitted(a, fit.as_ref())?;

    if a.json {
        let out = Output {
            mode: "reference",
            reference: ReferenceInfo {
                name: r.name,
                title: r.title,
                conditions: r.conditions,
                f_min_hz: r.f_min_hz,
                f_max_hz: r.f_max_hz,
                formula: "K * prod(s^2 + a s + b) / prod(s^2 + c s + d), s = j f (f in Hz)",
                gain: r.gain,
                numerator: r.numerator,
                denominator: r.denominator,
            },
            num: r.num,
            den: r.drive,
            drive: r.drive,
            freq_hz: &curve.freq_hz,
            reference_ratio: &curve.ratio,
            measured_ratio: &curve.ratio,
            model_ratio: &model,
            goodness_of_fit: gof,
            peaks: Peaks {
                reference: ref_peak,
                model: model_peak,
                fitted: fitted_peak,
            },
            fit: fit.as_ref().zip(fitted_ratio).map(|(f, r)| FitOutput {
                values: &f.values,
                fitted_ratio: r,
                goodness_of_fit: f.after,
                evaluations: f.evaluations,
                converged: f.converged,
            }),
        };
        return emit(&(serde_json::to_string_pretty(&out)? + "\n"));
    }
    let mut out = String::new();
    outln!(out, "{}", r.title);
    outln!(out, "  valid for: {}", r.conditions);
    outln!(
        out,
        "  vs model |a_{} / a_{}|, driven at the {} (as --drive {}: {} solved relative to it), at {} frequencies ({:.1}-{:.1} Hz, step {} Hz)",
        r.num,
        r.drive,
        r.drive,
        r.drive,
        driven_masses(r, &base).join(", "),
        gof.n,
        r.f_min_hz,
        r.f_max_hz,
        refs::GRID_STEP_HZ
    );
    let peak_line = |out: &mut String, what: &str, p: &Peak| {
        outln!(
            out,
            "  {what:<9} peak {:>6.3} at {:>6.2} Hz",
            p.value,
            p.freq_hz
        );
    };
    peak_line(&mut out, "reference", &ref_peak);
    peak_line(&mut out, "model", &model_peak);
    if let Some(p) = &fitted_peak {
        peak_line(&mut out, "fitted", p);
    }
    fit_lines(&mut out, &gof, fit.as_ref());
    emit(&out)
}

/// The masses of the sub-model driven at the reference's drive mass (empty if it cannot
/// be built: the comparison has already failed then).
fn driven_masses(r: &ReferenceCurve, p: &Params) -> Vec<String> {
    p.build()
        .and_then(|m| m.driven_at(r.drive))
        .map(|d| d.mass_names().to_vec())
        .unwrap_or_default()
}

/// A fitted parameter must act on the driven occupant: a link of the sub-model driven at
/// the reference's drive mass, or one of its masses. Anything else (the tyres, the frame, a
/// name that does not exist) cannot change the curve; the error lists what can.
fn check_specs(r: &ReferenceCurve, base: &Params, specs: &[String]) -> anyhow::Result<()> {
    let driven = base
        .build()
        .and_then(|m| m.driven_at(r.drive))
        .map_err(|e| classify(wheelvib_analytics::AnalyticsError::from(e)))?;
    for spec in specs {
        let (name, field) = spec.split_once('.').unwrap_or((spec.as_str(), ""));
        let (ok, kind, known) = if field == "mass_kg" {
            (
                driven.mass_names().iter().any(|n| n == name),
                "mass",
                driven.mass_names().join(", "),
            )
        } else {
            (
                driven.link_names().iter().any(|n| n == name),
                "link",
                driven.link_names().join(", "),
            )
        };
        if !ok {
            return Err(crate::exit::bad_input(format!(
                "--fit {spec}: {name:?} is not a {kind} of the occupant driven at the {} \
(the {} curve depends only on the {kind}s {known}; fields: <link>.k_n_m, <link>.c_n_s_m, <mass>.mass_kg)",
                r.drive, r.name
            )));
        }
    }
    Ok(())
}

/// The reference over its valid band (outlined), the model before and after the fit over a
/// wider band.
fn plot(
    r: &ReferenceCurve,
    base: &Params,
    fitted: Option<&Params>,
    path: &Path,
) -> anyhow::Result<()> {
    let (lo, hi) = (0.1, r.f_max_hz * 1.25);
    let n = 500;
    let grid: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    let curve = |p: &Params| -> anyhow::Result<Vec<(f64, f64)>> {
        let v = r.model_curve(p, &grid).map_err(classify)?;
        Ok(grid.iter().copied().zip(v).collect())
    };
    let band: Vec<f64> = grid
        .iter()
        .copied()
        .filter(|f| (r.f_min_hz..=r.f_max_hz).contains(f))
        .collect();
    let mut series = vec![
        Series {
            label: format!(
                "ISO 5982:2001 Annex C, mean ({}-{} Hz)",
                r.f_min_hz, r.f_max_hz
            ),
            points: band.iter().map(|&f| (f, r.magnitude_at(f))).collect(),
            dashed: true,
        },
        Series {
            label: "model".into(),
            points: curve(base)?,
            dashed: false,
        },
    ];
    if let Some(p) = fitted {
        series.push(Series {
            label: "fitted model".into(),
            points: curve(p)?,
            dashed: false,
        });
    }
    let title = format!(
        "|a_{} / a_{}|: ISO 5982:2001 and the model driven at the {}",
        r.num, r.drive, r.drive
    );
    let y_label = format!("|a_{} / a_{}| [-]", r.num, r.drive);
    line_chart_with_band(
        path,
        &Chart {
            title: &title,
            x_label: "frequency [Hz]",
            y_label: &y_label,
            series,
            hlines: vec![HLine {
                label: "ratio 1".into(),
                y: 1.0,
            }],
        },
        &Band {
            label: format!(
                "ISO 5982 valid band {}-{} Hz ({})",
                r.f_min_hz, r.f_max_hz, "49-93 kg, erect, no backrest, 1-5 m/s2"
            ),
            lo: r.f_min_hz,
            hi: r.f_max_hz,
        },
    )
}

/// The one-line comparison `wheelvib model` and `wheelvib paper` print.
pub fn summary_line(p: &Params) -> anyhow::Result<String> {
    let r = &refs::ISO5982_SEAT_TO_HEAD;
    let c = r.compare(p).map_err(classify)?;
    Ok(format!(
        "ISO 5982 seat-to-head ({}-{} Hz): model peak {:.2} at {:.2} Hz (reference {:.2} at {:.2} Hz), goodness of fit {:.1} % (wheelvib validate --reference {})",
        r.f_min_hz,
        r.f_max_hz,
        c.model_peak.value,
        c.model_peak.freq_hz,
        c.reference_peak.value,
        c.reference_peak.freq_hz,
        c.goodness_of_fit.fit_percent,
        r.name
    ))
}
