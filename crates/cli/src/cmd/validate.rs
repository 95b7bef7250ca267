//! `wheelvib validate MEASURED.csv`: the model's acceleration ratio against a measured curve,
//! optionally fitting chosen parameters to it.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;
use wheelvib_analytics::validate::{FittedValue, model_ratio};
use wheelvib_analytics::{
    FitOptions, FitParam, GoodnessOfFit, MeasuredCurve, fit_parameters, goodness_of_fit,
};
use wheelvib_model::Params;

use crate::cmd::common::{analytics_error, emit, load_params};
use crate::plot::{Chart, Series, line_chart};

/// Appends one formatted line to a `String` (formatting into a `String` cannot fail).
macro_rules! outln {
    ($out:expr) => {
        $out.push('\n')
    };
    ($out:expr, $($arg:tt)*) => {{
        $out.push_str(&format!($($arg)*));
        $out.push('\n');
    }};
}

/// Arguments of `wheelvib validate`.
#[derive(Args, Debug)]
#[command(
    after_help = "MEASURED.csv has a header row with at least the columns freq_hz and ratio (the measured \
|a_num / a_den|, e.g. pelvis over seat as in the paper's Fig. 2); other columns are ignored, # starts a comment.\n\n\
Goodness of fit, with y the measured ratios, y^ the model's at the same frequencies and ybar the mean of y:\n\
  fit %  = 100 * (1 - ||y - y^|| / ||y - ybar||)   (normalised-RMSE fit, as in system identification)\n\
  R^2    = 1 - SS_res / SS_tot\n\
  RMSE   = sqrt(SS_res / n), and the largest absolute error.\n\
The paper's 89.7 % is not defined there and its measured curve is not published.\n\n\
--fit runs a bounded Nelder-Mead search on the logarithms of the chosen parameters minimising SS_res, \
starting from the base parameters (default bounds x0.1..x10 of the start; --bounds SPEC=LOW:HIGH to change). \
Example: wheelvib validate fig2.csv --fit pelvis_seat.k_n_m,pelvis_seat.c_n_s_m --plot fit.png"
)]
pub struct ValidateArgs {
    /// Measured curve (CSV with columns freq_hz,ratio).
    pub measured: PathBuf,
    /// Base model parameter file (TOML); default: the paper's values.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Numerator mass of the acceleration ratio.
    #[arg(long, default_value = "pelvis")]
    pub num: String,
    /// Denominator mass of the acceleration ratio.
    #[arg(long, default_value = "seat")]
    pub den: String,
    /// Parameters to fit, comma separated: <link>.k_n_m, <link>.c_n_s_m or <mass>.mass_kg.
    #[arg(long, value_delimiter = ',', value_name = "SPEC")]
    pub fit: Vec<String>,
    /// Bounds of a fitted parameter, SPEC=LOW:HIGH (repeatable).
    #[arg(long = "bounds", value_name = "SPEC=LOW:HIGH")]
    pub bounds: Vec<String>,
    /// Most model evaluations of the fit.
    #[arg(long, default_value_t = 4000)]
    pub max_evals: usize,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write a PNG overlay of the measured and modelled (and fitted) curves to this file.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Write the fitted parameters as a parameter file (TOML, for --params of other commands).
    #[arg(long, value_name = "FILE", requires = "fit")]
    pub write_params: Option<PathBuf>,
}

#[derive(Serialize)]
struct Output<'a> {
    measured: &'a Path,
    num: &'a str,
    den: &'a str,
    freq_hz: &'a [f64],
    measured_ratio: &'a [f64],
    model_ratio: &'a [f64],
    goodness_of_fit: GoodnessOfFit,
    #[serde(skip_serializing_if = "Option::is_none")]
    fit: Option<FitOutput<'a>>,
}

#[derive(Serialize)]
struct FitOutput<'a> {
    values: &'a [FittedValue],
    fitted_ratio: Vec<f64>,
    goodness_of_fit: GoodnessOfFit,
    evaluations: usize,
    converged: bool,
}

/// Runs `wheelvib validate`.
pub fn run(a: ValidateArgs) -> anyhow::Result<()> {
    let base = load_params(a.params.as_deref())?;
    let measured = MeasuredCurve::read(&a.measured).map_err(analytics_error)?;
    let model = model_ratio(&base, &measured.freq_hz, &a.num, &a.den).map_err(analytics_error)?;
    let gof = goodness_of_fit(&measured.ratio, &model).map_err(analytics_error)?;

    let mut specs = Vec::with_capacity(a.fit.len());
    for s in &a.fit {
        specs.push(FitParam::parse(s, &base).map_err(analytics_error)?);
    }
    for b in &a.bounds {
        let bad = || {
            crate::exit::bad_input(format!(
                "--bounds {b:?}: expected SPEC=LOW:HIGH, e.g. pelvis_seat.k_n_m=5000:100000"
            ))
        };
        let (spec, range) = b.split_once('=').ok_or_else(bad)?;
        let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
        let (lo, hi): (f64, f64) = (
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        );
        let Some(i) = specs.iter().position(|p| p.spec == spec) else {
            return Err(crate::exit::bad_input(format!(
                "--bounds {spec}: not among the --fit parameters"
            )));
        };
        specs[i] = specs[i]
            .clone()
            .with_bounds(lo, hi)
            .map_err(analytics_error)?;
    }
    let fit = if specs.is_empty() {
        None
    } else {
        let opts = FitOptions {
            max_evals: a.max_evals.max(10),
            ..FitOptions::default()
        };
        Some(
            fit_parameters(&base, &measured, &a.num, &a.den, &specs, &opts)
                .map_err(analytics_error)?,
        )
    };
    let fitted_ratio = match &fit {
        Some(f) => Some(
            model_ratio(&f.params, &measured.freq_hz, &a.num, &a.den).map_err(analytics_error)?,
        ),
        None => None,
    };

    if let Some(path) = &a.plot {
        plot(&a, &base, &measured, fit.as_ref().map(|f| &f.params), path)?;
        eprintln!("chart: {}", path.display());
    }
    if let (Some(path), Some(f)) = (&a.write_params, &fit) {
        let text = f.params.to_toml_string().map_err(anyhow::Error::new)?;
        std::fs::write(path, text)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        eprintln!("fitted parameters: {}", path.display());
    }

    if a.json {
        let out = Output {
            measured: &a.measured,
            num: &a.num,
            den: &a.den,
            freq_hz: &measured.freq_hz,
            measured_ratio: &measured.ratio,
            model_ratio: &model,
            goodness_of_fit: gof,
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
    outln!(
        out,
        "{} vs model |a_{} / a_{}| at {} frequencies ({:.3}-{:.3} Hz)",
        a.measured.display(),
        a.num,
        a.den,
        gof.n,
        measured.freq_hz.first().copied().unwrap_or(f64::NAN),
        measured.freq_hz.last().copied().unwrap_or(f64::NAN)
    );
    let line = |out: &mut String, what: &str, g: &GoodnessOfFit| {
        outln!(
            out,
            "  {what:<8} fit {:>7.2} %   R^2 {:>8.5}   RMSE {:.5}   max |error| {:.5}",
            g.fit_percent,
            g.r_squared,
            g.rmse,
            g.max_abs_error
        );
    };
    line(&mut out, "model", &gof);
    if let Some(f) = &fit {
        line(&mut out, "fitted", &f.after);
        outln!(
            out,
            "  fit: {} model evaluations, {}",
            f.evaluations,
            if f.converged {
                "converged"
            } else {
                "stopped at --max-evals"
            }
        );
        for v in &f.values {
            outln!(
                out,
                "  {:<24} {:>14.6} -> {:>14.6}   bounds [{:.6}, {:.6}]{}",
                v.spec,
                v.initial,
                v.fitted,
                v.lower,
                v.upper,
                if v.at_bound {
                    "   AT BOUND (the optimum may lie outside)"
                } else {
                    ""
                }
            );
        }
    }
    emit(&out)
}

fn plot(
    a: &ValidateArgs,
    base: &Params,
    m: &MeasuredCurve,
    fitted: Option<&Params>,
    path: &Path,
) -> anyhow::Result<()> {
    let (lo, hi) = (
        m.freq_hz.first().copied().unwrap_or(0.5),
        m.freq_hz.last().copied().unwrap_or(11.0),
    );
    let n = 400;
    let grid: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    let curve = |p: &Params| -> anyhow::Result<Vec<(f64, f64)>> {
        let r = model_ratio(p, &grid, &a.num, &a.den).map_err(analytics_error)?;
        Ok(grid.iter().copied().zip(r).collect())
    };
    let mut series = vec![
        Series {
            label: "measured".into(),
            points: m
                .freq_hz
                .iter()
                .copied()
                .zip(m.ratio.iter().copied())
                .collect(),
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
        "Acceleration ratio {} / {}: measured and model",
        a.num, a.den
    );
    let y_label = format!("|a_{} / a_{}| [-]", a.num, a.den);
    line_chart(
        path,
        &Chart {
            title: &title,
            x_label: "frequency [Hz]",
            y_label: &y_label,
            series,
            hlines: Vec::new(),
        },
    )
}
