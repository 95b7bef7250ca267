//! `wheelvib validate MEASURED.csv`: the model's acceleration ratio against a measured curve,
//! optionally fitting chosen parameters to it. `wheelvib validate REC --drive MASS --measured
//! MASS`: the same from an acceleration recording, the curve estimated from the two time
//! series (H1 with Welch averaging and coherence). `wheelvib validate --reference NAME`: the
//! model against a built-in reference curve of the seated human (ISO 5982), in `reference.rs`.

mod reference;

pub use reference::summary_line;

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;
use wheelvib_analytics::validate::{FittedValue, model_ratio};
use wheelvib_analytics::validate::{
    RecordingGrid, RecordingH1, TransferEstimate, WelchSettings, check_drive,
};
use wheelvib_analytics::{
    FitOptions, FitParam, FitResult, GoodnessOfFit, MeasuredCurve, fit_parameters, goodness_of_fit,
};
use wheelvib_ingest::{AccelReadOptions, open_accel_timed, validate_accel};
use wheelvib_model::Params;
use wheelvib_wire::Road;

use crate::cmd::common::{Progress, classify, emit, load_params};
use crate::plot::{Chart, HLine, Series, line_chart, line_charts};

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
Example: wheelvib validate fig2.csv --fit pelvis_seat.k_n_m,pelvis_seat.c_n_s_m --plot fit.png\n\n\
From raw data (--drive): REC is an acceleration recording (t_s, then <mass>_acc_m_s2 or <mass>_acc_g \
columns; docs/inputs.md), resampled onto a uniform grid. The transmissibility |a_measured / a_drive| is \
estimated with H1 = S_xy / S_xx (x = the drive channel, y = the measured one), Welch-averaged over \
segments overlapping by 50 %, each with its mean removed (so gravity and bias do not matter) and a Hann \
window; segments never span a gap. Segment length: the longest power of two up to ~16 s that still gives \
8 segments (short segments flatten the resonance and read as extra damping), or --segment-s. Bins from \
--f-min-hz to --f-max-hz (0.5-11 Hz) whose coherence |S_xy|^2 / (S_xx S_yy) is under --min-coherence \
(0.8) are excluded and reported. The model's transmissibility is the ratio of its responses at the two \
masses, exact when the drive mass separates the measured one from the road (seat: head to pelvis). \
Example: wheelvib validate trial.csv --drive seat --measured pelvis --fit pelvis_seat.k_n_m,pelvis_seat.c_n_s_m --plot h1.png\n\n\
Against a reference curve (--reference, no input file): iso5982-seat-to-head is ISO 5982:2001 Annex C, the mean \
seat-to-head transmissibility of seated adults (49-93 kg, erect, no backrest, 1-5 m/s^2 r.m.s.), valid 0.5-20 Hz. \
The model is driven at the seat as with --drive seat (head to pelvis solved relative to the seat) and |a_head / a_seat| \
is compared on a 0.1 Hz grid over the valid band, with the same goodness of fit; --fit accepts the links and masses \
of that seat-driven occupant. Example: wheelvib validate --reference iso5982-seat-to-head \
--fit pelvis_seat.k_n_m,back_torso.k_n_m,back_torso.c_n_s_m --plot iso.png"
)]
pub struct ValidateArgs {
    /// Measured curve (CSV with columns freq_hz,ratio), or with --drive an acceleration
    /// recording (CSV or Parquet); not with --reference.
    #[arg(required_unless_present = "reference", conflicts_with = "reference")]
    pub measured: Option<PathBuf>,
    /// Compare with a built-in reference curve instead of a file: iso5982-seat-to-head
    /// (ISO 5982:2001 Annex C, mean seat-to-head transmissibility, 0.5-20 Hz).
    #[arg(long, value_name = "NAME", conflicts_with_all = ["drive", "num", "den"])]
    pub reference: Option<String>,
    /// Base model parameter file (TOML); default: the paper's values.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Numerator mass of the acceleration ratio.
    #[arg(long, default_value = "pelvis", conflicts_with = "drive")]
    pub num: String,
    /// Denominator mass of the acceleration ratio.
    #[arg(long, default_value = "seat", conflicts_with = "drive")]
    pub den: String,
    /// The input is an acceleration recording; this mass's channel is the drive (the
    /// denominator), e.g. `seat` for a seat pad.
    #[arg(long, value_name = "MASS")]
    pub drive: Option<String>,
    /// With --drive: the measured channel compared (the numerator) [default: the
    /// recording's only other channel].
    #[arg(long = "measured", value_name = "MASS", requires = "drive")]
    pub measured_mass: Option<String>,
    /// With --drive: segment length of the Welch average (s, rounded up to a power of two
    /// of samples) [default: automatic, up to ~16 s].
    #[arg(long, value_name = "S", requires = "drive")]
    pub segment_s: Option<f64>,
    /// With --drive: bins with a coherence under this are excluded.
    #[arg(long, default_value_t = wheelvib_analytics::validate::spectral::DEFAULT_MIN_COHERENCE, requires = "drive")]
    pub min_coherence: f64,
    /// With --drive: lowest frequency compared (Hz).
    #[arg(long, default_value_t = wheelvib_analytics::validate::spectral::DEFAULT_F_MIN_HZ, requires = "drive")]
    pub f_min_hz: f64,
    /// With --drive: highest frequency compared (Hz).
    #[arg(long, default_value_t = wheelvib_analytics::validate::spectral::DEFAULT_F_MAX_HZ, requires = "drive")]
    pub f_max_hz: f64,
    /// With --drive: grid rate of the recording (Hz) [default: its median sampling rate].
    #[arg(long, value_name = "HZ", requires = "drive")]
    pub resample_hz: Option<f64>,
    /// With --drive: read the recording through this recording map (TOML; docs/inputs.md).
    #[arg(long, value_name = "FILE", requires = "drive")]
    pub map: Option<PathBuf>,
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
pub(super) struct FitOutput<'a> {
    values: &'a [FittedValue],
    fitted_ratio: Vec<f64>,
    goodness_of_fit: GoodnessOfFit,
    evaluations: usize,
    converged: bool,
}

/// Runs `wheelvib validate`.
pub fn run(a: ValidateArgs) -> anyhow::Result<()> {
    if let Some(name) = &a.reference {
        return reference::run(&a, name);
    }
    let measured_path = input_path(&a)?;
    if a.drive.is_some() {
        return run_recording(&a, measured_path);
    }
    let base = load_params(a.params.as_deref())?;
    let measured = MeasuredCurve::read(measured_path).map_err(classify)?;
    let model = model_ratio(&base, &measured.freq_hz, &a.num, &a.den).map_err(classify)?;
    let gof = goodness_of_fit(&measured.ratio, &model).map_err(classify)?;

    let specs = fit_specs(&a, &base)?;
    let fit = if specs.is_empty() {
        None
    } else {
        let opts = FitOptions {
            max_evals: a.max_evals.max(10),
            ..FitOptions::default()
        };
        Some(fit_parameters(&base, &measured, &a.num, &a.den, &specs, &opts).map_err(classify)?)
    };
    let fitted_ratio = match &fit {
        Some(f) => {
            Some(model_ratio(&f.params, &measured.freq_hz, &a.num, &a.den).map_err(classify)?)
        }
        None => None,
    };

    if let Some(path) = &a.plot {
        plot(&a, &base, &measured, fit.as_ref().map(|f| &f.params), path)?;
        eprintln!("chart: {}", path.display());
    }
    write_fitted(&a, fit.as_ref())?;

    if a.json {
        let out = Output {
            measured: measured_path,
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
        measured_path.display(),
        a.num,
        a.den,
        gof.n,
        measured.freq_hz.first().copied().unwrap_or(f64::NAN),
        measured.freq_hz.last().copied().unwrap_or(f64::NAN)
    );
    fit_lines(&mut out, &gof, fit.as_ref());
    emit(&out)
}

/// The input file (required unless --reference; clap enforces it, this is the fallback).
fn input_path(a: &ValidateArgs) -> anyhow::Result<&Path> {
    a.measured.as_deref().ok_or_else(|| {
        crate::exit::bad_input("give a measured curve or recording, or --reference NAME")
    })
}

/// The --fit parameters with their --bounds.
pub(super) fn fit_specs(a: &ValidateArgs, base: &Params) -> anyhow::Result<Vec<FitParam>> {
    let mut specs = Vec::with_capacity(a.fit.len());
    for s in &a.fit {
        specs.push(FitParam::parse(s, base).map_err(classify)?);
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
        specs[i] = specs[i].clone().with_bounds(lo, hi).map_err(classify)?;
    }
    Ok(specs)
}

/// `--write-params`: the fitted parameter set as a TOML file.
pub(super) fn write_fitted(a: &ValidateArgs, fit: Option<&FitResult>) -> anyhow::Result<()> {
    if let (Some(path), Some(f)) = (&a.write_params, fit) {
        let text = f.params.to_toml_string().map_err(anyhow::Error::new)?;
        std::fs::write(path, text)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        eprintln!("fitted parameters: {}", path.display());
    }
    Ok(())
}

/// The goodness-of-fit lines, and the fitted values.
pub(super) fn fit_lines(out: &mut String, gof: &GoodnessOfFit, fit: Option<&FitResult>) {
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
    line(out, "model", gof);
    if let Some(f) = fit {
        line(out, "fitted", &f.after);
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
        let r = model_ratio(p, &grid, &a.num, &a.den).map_err(classify)?;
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

/// What the recording mode prints as JSON: the curve mode's keys (`num` = the measured
/// mass, `den` = the drive mass, `freq_hz` / `measured_ratio` = the coherent bins of the
/// estimate), plus the estimator, the coherence and the excluded bins.
#[derive(Serialize)]
struct RecordingOutput<'a> {
    #[serde(flatten)]
    curve: Output<'a>,
    mode: &'static str,
    drive: &'a str,
    measured_mass: &'a str,
    phase_rad: Vec<f64>,
    coherence: Vec<f64>,
    excluded: Excluded,
    estimator: Estimator,
    recording: RecordingInfo,
}

#[derive(Serialize)]
struct Excluded {
    freq_hz: Vec<f64>,
    coherence: Vec<f64>,
    measured_ratio: Vec<f64>,
}

#[derive(Serialize)]
struct Estimator {
    method: &'static str,
    window: &'static str,
    detrend: &'static str,
    #[serde(flatten)]
    settings: WelchSettings,
    segment_s: f64,
    resolution_hz: f64,
    segments: usize,
}

#[derive(Serialize)]
struct RecordingInfo {
    grid_rows: u64,
    dt_s: f64,
    source_median_rate_hz: f64,
    source_jitter_rms_s: f64,
    resampling: String,
    gaps: usize,
}

/// `wheelvib validate REC --drive MASS [--measured MASS]`.
fn run_recording(a: &ValidateArgs, measured_path: &Path) -> anyhow::Result<()> {
    let Some(drive) = a.drive.as_deref() else {
        return Err(crate::exit::bad_input("--drive MASS is required here"));
    };
    let base = load_params(a.params.as_deref())?;
    let opts = AccelReadOptions {
        chunk_rows: wheelvib_ingest::READ_CHUNK_ROWS,
        masses: base.mass.iter().map(|m| m.name.clone()).collect(),
        drive: Some(drive.to_string()),
        resample_hz: a.resample_hz,
        map: wheelvib_pipeline::load_map(a.map.as_deref()).map_err(crate::cmd::common::classify)?,
        ..AccelReadOptions::default()
    };
    let progress = Progress::samples(0, "reading and resampling");
    let summary = validate_accel(measured_path, &opts).map_err(classify)?;
    let channels: Vec<&str> = summary
        .channels
        .iter()
        .map(|c| c.info.mass.as_str())
        .collect();
    let measured_mass = match &a.measured_mass {
        Some(m) if channels.contains(&m.as_str()) => m.clone(),
        Some(m) => {
            return Err(crate::exit::bad_input(format!(
                "{}: no column for the measured mass `{m}`: expected `{m}_acc_m_s2` or `{m}_acc_g` (channels: {})",
                measured_path.display(),
                channels.join(", ")
            )));
        }
        None => {
            let others: Vec<&str> = channels.iter().copied().filter(|c| *c != drive).collect();
            match others.as_slice() {
                [one] => (*one).to_string(),
                _ => {
                    return Err(crate::exit::bad_input(format!(
                        "{}: choose the measured channel with --measured ({})",
                        measured_path.display(),
                        if others.is_empty() {
                            "the recording has none besides the drive".to_string()
                        } else {
                            format!("one of {}", others.join(", "))
                        }
                    )));
                }
            }
        }
    };
    if measured_mass == drive {
        return Err(crate::exit::bad_input(format!(
            "--measured {measured_mass} is the drive mass; compare another channel"
        )));
    }
    check_drive(&base, drive, &measured_mass).map_err(classify)?;
    let fs_hz = 1.0 / summary.dt_s;
    let grid = RecordingGrid {
        dt_s: summary.dt_s,
        t0_s: summary.t0_s,
        t_end_s: summary.t_end_s,
        gaps_s: summary
            .gaps
            .iter()
            .map(|g| (g.t_before_s, g.t_after_s))
            .collect(),
    };
    let mut settings = match a.segment_s {
        Some(s) => WelchSettings::new(fs_hz, s),
        None => WelchSettings::auto(fs_hz, &grid.stretches()),
    }
    .map_err(classify)?;
    settings.f_min_hz = a.f_min_hz;
    settings.f_max_hz = a.f_max_hz;
    settings.min_coherence = a.min_coherence;
    let mut h1 = RecordingH1::new(settings, &grid).map_err(classify)?;

    // The drive (x) and measured (y) channels, stretch by stretch.
    let xi = channels.iter().position(|c| *c == drive);
    let yi = channels.iter().position(|c| *c == measured_mass.as_str());
    let (Some(xi), Some(yi)) = (xi, yi) else {
        return Err(crate::exit::bad_input("channels changed between passes"));
    };
    progress.set_length(summary.rows);
    let reader = open_accel_timed(measured_path, &opts, &summary.source).map_err(classify)?;
    let mut done = 0u64;
    for chunk in reader {
        let chunk = chunk.map_err(classify)?;
        let Road::Acceleration { channels } = &chunk.road else {
            continue;
        };
        h1.push(&chunk.t_s, &channels[xi].acc_m_s2, &channels[yi].acc_m_s2);
        done += chunk.t_s.len() as u64;
        progress.set(done);
    }
    progress.finish();
    let est = h1.finish().map_err(|e| classify(named(e, measured_path)))?;
    let curve = est.curve().map_err(|e| classify(named(e, measured_path)))?;
    let model = model_ratio(&base, &curve.freq_hz, &measured_mass, drive).map_err(classify)?;
    let gof = goodness_of_fit(&curve.ratio, &model).map_err(classify)?;
    let specs = fit_specs(a, &base)?;
    let fit = if specs.is_empty() {
        None
    } else {
        let opts = FitOptions {
            max_evals: a.max_evals.max(10),
            ..FitOptions::default()
        };
        Some(
            fit_parameters(&base, &curve, &measured_mass, drive, &specs, &opts)
                .map_err(classify)?,
        )
    };
    let fitted_ratio = match &fit {
        Some(f) => {
            Some(model_ratio(&f.params, &curve.freq_hz, &measured_mass, drive).map_err(classify)?)
        }
        None => None,
    };
    let used = est.used();
    let pick = |v: &[f64], keep: bool| -> Vec<f64> {
        v.iter()
            .zip(&used)
            .filter(|(_, u)| **u == keep)
            .map(|(x, _)| *x)
            .collect()
    };
    if let Some(path) = &a.plot {
        plot_recording(
            &base,
            &est,
            (&measured_mass, drive),
            fit.as_ref().map(|f| &f.params),
            path,
        )?;
        eprintln!("chart: {}", path.display());
    }
    write_fitted(a, fit.as_ref())?;
    let excluded = Excluded {
        freq_hz: pick(&est.freq_hz, false),
        coherence: pick(&est.coherence, false),
        measured_ratio: pick(&est.magnitude, false),
    };
    if a.json {
        let out = RecordingOutput {
            curve: Output {
                measured: measured_path,
                num: &measured_mass,
                den: drive,
                freq_hz: &curve.freq_hz,
                measured_ratio: &curve.ratio,
                model_ratio: &model,
                goodness_of_fit: gof,
                fit: fit.as_ref().zip(fitted_ratio).map(|(f, r)| FitOutput {
                    values: &f.values,
                    fitted_ratio: r,
                    goodness_of_fit: f.after,
                    evaluations: f.evaluations,
                    converged: f.converged,
                }),
            },
            mode: "recording",
            drive,
            measured_mass: &measured_mass,
            phase_rad: pick(&est.phase_rad, true),
            coherence: pick(&est.coherence, true),
            excluded,
            estimator: Estimator {
                method: "H1 = S_xy / S_xx, Welch average",
                window: "hann (periodic)",
                detrend: "segment mean removed",
                settings: est.settings,
                segment_s: est.settings.segment_s(),
                resolution_hz: est.settings.resolution_hz(),
                segments: est.segments,
            },
            recording: RecordingInfo {
                grid_rows: summary.rows,
                dt_s: summary.dt_s,
                source_median_rate_hz: summary.source.median_rate_hz,
                source_jitter_rms_s: summary.source.jitter_rms_s,
                resampling: summary.resampling.to_string(),
                gaps: summary.gaps.len(),
            },
        };
        return emit(&(serde_json::to_string_pretty(&out)? + "\n"));
    }
    let mut out = String::new();
    outln!(
        out,
        "{}: H1 estimate of |a_{measured_mass} / a_{drive}| vs the model at {} of {} bins ({:.3}-{:.3} Hz)",
        measured_path.display(),
        curve.freq_hz.len(),
        est.freq_hz.len(),
        est.settings.f_min_hz,
        est.settings.f_max_hz
    );
    outln!(
        out,
        "  estimator: {} segments of {:.3} s ({} samples at {:.3} Hz, resolution {:.4} Hz), Hann window, 50 % overlap, segment mean removed",
        est.segments,
        est.settings.segment_s(),
        est.settings.segment_samples,
        fs_hz,
        est.settings.resolution_hz()
    );
    outln!(
        out,
        "  recording: {} grid samples, source {:.3} Hz median (jitter r.m.s. {:.3} ms), {}{}",
        summary.rows,
        summary.source.median_rate_hz,
        summary.source.jitter_rms_s * 1e3,
        summary.resampling,
        if summary.gaps.is_empty() {
            String::new()
        } else {
            format!(", {} gap(s)", summary.gaps.len())
        }
    );
    if excluded.freq_hz.is_empty() {
        outln!(
            out,
            "  every bin has a coherence of at least {}",
            est.settings.min_coherence
        );
    } else {
        outln!(
            out,
            "  excluded (coherence < {}): {} bin(s): {}",
            est.settings.min_coherence,
            excluded.freq_hz.len(),
            ranges(&excluded.freq_hz, est.settings.resolution_hz())
        );
    }
    fit_lines(&mut out, &gof, fit.as_ref());
    emit(&out)
}

/// A transfer-estimate error names the recording.
fn named(e: wheelvib_analytics::AnalyticsError, path: &Path) -> wheelvib_analytics::AnalyticsError {
    match e {
        wheelvib_analytics::AnalyticsError::BadMeasured { reason, .. } => {
            wheelvib_analytics::AnalyticsError::BadMeasured {
                origin: path.display().to_string(),
                reason,
            }
        }
        other => other,
    }
}

/// Frequencies as runs: `0.49-0.73, 9.5 Hz`.
fn ranges(freqs: &[f64], step: f64) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < freqs.len() {
        let mut j = i;
        while j + 1 < freqs.len() && freqs[j + 1] - freqs[j] < 1.5 * step {
            j += 1;
        }
        parts.push(if i == j {
            format!("{:.3}", freqs[i])
        } else {
            format!("{:.3}-{:.3}", freqs[i], freqs[j])
        });
        i = j + 1;
    }
    format!("{} Hz", parts.join(", "))
}

/// The measured estimate against the model before and after the fit, and its coherence.
fn plot_recording(
    base: &Params,
    est: &TransferEstimate,
    (num, den): (&str, &str),
    fitted: Option<&Params>,
    path: &Path,
) -> anyhow::Result<()> {
    let (lo, hi) = (est.settings.f_min_hz, est.settings.f_max_hz);
    let n = 400;
    let grid: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    let curve = |p: &Params| -> anyhow::Result<Vec<(f64, f64)>> {
        let r = model_ratio(p, &grid, num, den).map_err(classify)?;
        Ok(grid.iter().copied().zip(r).collect())
    };
    let used = est.used();
    let points = |keep: bool, v: &[f64]| -> Vec<(f64, f64)> {
        est.freq_hz
            .iter()
            .zip(v)
            .zip(&used)
            .filter(|(_, u)| **u == keep)
            .map(|((f, v), _)| (*f, *v))
            .collect()
    };
    let mut series = vec![
        Series {
            label: format!("measured H1 (coherence >= {})", est.settings.min_coherence),
            points: points(true, &est.magnitude),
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
    let excluded = points(false, &est.magnitude);
    if !excluded.is_empty() {
        series.push(Series {
            label: "measured, excluded (low coherence)".into(),
            points: excluded,
            dashed: true,
        });
    }
    let title = format!("Transmissibility {num} / {den}: H1 estimate and model");
    let y_label = format!("|a_{num} / a_{den}| [-]");
    let coherence_title = format!(
        "Coherence {num}-{den}: {} segments of {:.2} s, bins under {} excluded",
        est.segments,
        est.settings.segment_s(),
        est.settings.min_coherence
    );
    line_charts(
        path,
        &[
            Chart {
                title: &title,
                x_label: "frequency [Hz]",
                y_label: &y_label,
                series,
                hlines: Vec::new(),
            },
            Chart {
                title: &coherence_title,
                x_label: "frequency [Hz]",
                y_label: "coherence [-]",
                series: vec![Series {
                    label: "coherence".into(),
                    points: est
                        .freq_hz
                        .iter()
                        .copied()
                        .zip(est.coherence.iter().copied())
                        .collect(),
                    dashed: false,
                }],
                hlines: vec![HLine {
                    label: format!("threshold {}", est.settings.min_coherence),
                    y: est.settings.min_coherence,
                }],
            },
        ],
        480,
    )
}
