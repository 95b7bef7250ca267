//! A results folder gathered into the trial review of `wheelvib-html`
//! (`wheelvib report OUT_DIR --html FILE`).
//!
//! One recording per stream of the `exposure` table (required), optionally only the
//! streams of one trial. Per recording:
//! - **metrics**: its `exposure` rows (a_w, MTVV, VDV, crest factor, A(8)); the peak
//!   abdomen–pelvis strain over its windows goes on the `pelvis` row (the strain is that
//!   link's), or on the first row without a `pelvis` location;
//! - **segments**: its `segments` rows with their tags;
//! - **alarms**: its `alarms` rows (the location, where an alarm has one, starts its
//!   message);
//! - **windows**: per window of the `windows` table, its end, the peak strain (0 where the
//!   model does not solve it), and, for a recording with a measured channel beside the
//!   model, the first such channel's measured and model r.m.s. (`<mass>_measured_rms_m_s2`,
//!   `<mass>_model_rms_m_s2`);
//! - **route**: from the GPS fixes of the `response` table (`lat_deg`, `lon_deg`; rows
//!   without a fix, or at exactly 0, 0, are not positions), one position per window,
//!   interpolated at its end between the fixes around it, coloured by the window's r.m.s.
//!   of the measured channel, or of the model's where nothing is measured; none without GPS
//!   columns.
//!
//! The settings are those of the first recording's run (`wheelvib.run_settings`), the
//! parameter set is named by its hash, and its ISO 5982 fit is computed from the
//! parameters the outputs carry (`wheelvib.params_toml`).

use std::fs::File;
use std::path::{Path, PathBuf};

use polars::prelude::*;
use wheelvib_html::{
    AlarmRow, Iso5982Fit, MetricRow, ParameterSet, RecordingReview, Review, RoutePoint, SegmentRow,
    StrainLevels, WindowPoint,
};

use crate::AnalyticsError;
use crate::segments::read_segments;
use crate::tables::{f64s, read_streams, strs};

/// What [`build_review`] gathers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReviewOptions {
    /// Only this trial's recordings.
    pub trial: Option<String>,
    /// The page's title (default: the folder's name).
    pub title: Option<String>,
    /// The software version printed on the page.
    pub software_version: String,
}

fn pl(table: &'static str) -> impl Fn(PolarsError) -> AnalyticsError {
    move |error| AnalyticsError::Polars { table, error }
}

/// The review of the results folder `dir` (see the module docs).
///
/// # Errors
/// [`AnalyticsError::MissingTable`] without an `exposure` table (or without any stream of
/// `--trial`); I/O and polars failures.
pub fn build_review(dir: &Path, opts: &ReviewOptions) -> Result<Review, AnalyticsError> {
    let keep = |t: &str, _: &str| opts.trial.as_deref().is_none_or(|x| x == t);
    let exposure = read_streams(dir, "exposure", keep)?;
    if exposure.is_empty() {
        return Err(AnalyticsError::MissingTable {
            dir: dir.to_path_buf(),
            table: "exposure",
        });
    }
    let segments = match read_segments(dir, keep) {
        Ok(s) => s,
        Err(AnalyticsError::MissingTable { .. }) => Vec::new(),
        Err(e) => return Err(e),
    };
    let windows = read_streams(dir, "windows", keep)?;
    let alarms = read_streams(dir, "alarms", keep)?;
    let mut recordings = Vec::new();
    for e in &exposure {
        let id = (e.trial.as_str(), e.chair.as_str());
        let of = |tables: &[crate::tables::StreamTable]| {
            tables
                .iter()
                .find(|t| (t.trial.as_str(), t.chair.as_str()) == id)
                .map(|t| t.frame.clone())
        };
        let win = of(&windows);
        let win_points = win.as_ref().map(window_points).unwrap_or_default();
        let peak_strain = win_points
            .iter()
            .map(|w| w.peak_strain)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
        let mut metrics = metric_rows(&e.frame);
        let strain_row = metrics
            .iter()
            .position(|m| m.location == "pelvis")
            .or(if metrics.is_empty() { None } else { Some(0) });
        if let (Some(k), Some(s)) = (strain_row, peak_strain) {
            metrics[k].peak_strain = Some(s);
        }
        let duration_s = f64s(&e.frame, "duration_s")
            .and_then(|d| d.into_iter().find(|v| v.is_finite()))
            .unwrap_or(0.0);
        let segs = segments
            .iter()
            .filter(|s| (s.trial.as_str(), s.chair.as_str()) == id)
            .map(|s| SegmentRow {
                label: s.label.clone(),
                start_s: s.start_s,
                end_s: s.end_s,
                location: s.location.clone(),
                aw_m_s2: s.aw_m_s2,
                mtvv_m_s2: s.mtvv_m_s2,
                vdv_m_s1_75: s.vdv_m_s1_75,
                crest_factor: s.crest_factor,
                peak_strain: s.peak_strain,
                dz_m_s2: s.dz_m_s2,
                tags: s
                    .tags
                    .iter()
                    .filter(|(_, v)| !v.is_empty())
                    .cloned()
                    .collect(),
            })
            .collect();
        let route = route_points(dir, &e.trial, &e.chair, &win_points)?;
        recordings.push(RecordingReview {
            trial: e.trial.clone(),
            chair: e.chair.clone(),
            duration_s,
            metrics,
            segments: segs,
            alarms: of(&alarms).as_ref().map(alarm_rows).unwrap_or_default(),
            windows: win_points,
            route,
        });
    }
    let first = first_part(
        &dir.join("exposure"),
        &exposure[0].trial,
        &exposure[0].chair,
    );
    let meta = |key: &str| -> Result<Option<String>, AnalyticsError> {
        match &first {
            Some(f) => kv(f, key),
            None => Ok(None),
        }
    };
    let settings = meta("wheelvib.run_settings")?
        .map(|t| settings_pairs(&t))
        .unwrap_or_default();
    let hash = meta("wheelvib.params_hash")?.unwrap_or_default();
    let iso5982_fit = meta("wheelvib.params_toml")?
        .and_then(|t| wheelvib_model::Params::from_toml_str(&t).ok())
        .and_then(|p| iso5982(&p));
    Ok(Review {
        title: opts.title.clone().unwrap_or_else(|| default_title(dir)),
        software_version: opts.software_version.clone(),
        settings,
        parameter_set: ParameterSet {
            name: match hash.strip_prefix("blake3:") {
                Some(h) => format!("parameters {}", &h[..h.len().min(12)]),
                None => "the run's parameters (in the outputs' wheelvib.params_toml)".into(),
            },
            iso5982_fit,
        },
        strain_levels: StrainLevels::default(),
        recordings,
    })
}

/// The folder's name, or its parent's when it is the `parquet` folder of a run.
fn default_title(dir: &Path) -> String {
    let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
    match name(dir) {
        Some(n) if n == "parquet" => dir.parent().and_then(name).unwrap_or(n),
        Some(n) => n,
        None => dir.display().to_string(),
    }
}

fn metric_rows(df: &DataFrame) -> Vec<MetricRow> {
    let n = df.height();
    let num = |c: &str| f64s(df, c).unwrap_or_else(|| vec![f64::NAN; n]);
    let loc = strs(df, "location").unwrap_or_else(|| vec![String::new(); n]);
    let source = strs(df, "source").unwrap_or_else(|| vec![String::new(); n]);
    let (aw, mtvv, vdv, cf, a8) = (
        num("aw_m_s2"),
        num("mtvv_m_s2"),
        num("vdv_m_s1_75"),
        num("crest_factor"),
        num("a8_m_s2"),
    );
    (0..n)
        .filter(|&i| aw[i].is_finite() && mtvv[i].is_finite() && vdv[i].is_finite())
        .map(|i| MetricRow {
            location: if source[i] == "measured" {
                format!("{} (measured)", loc[i])
            } else {
                loc[i].clone()
            },
            aw_m_s2: aw[i],
            mtvv_m_s2: mtvv[i],
            vdv_m_s1_75: vdv[i],
            crest_factor: if cf[i].is_finite() { cf[i] } else { 0.0 },
            a8_m_s2: if a8[i].is_finite() { a8[i] } else { 0.0 },
            peak_strain: None,
        })
        .collect()
}

fn window_points(df: &DataFrame) -> Vec<WindowPoint> {
    let n = df.height();
    let t = f64s(df, "t_end_s").unwrap_or_else(|| vec![f64::NAN; n]);
    let strain = f64s(df, "abdomen_pelvis_peak_strain").unwrap_or_else(|| vec![0.0; n]);
    // The first measured channel beside the model.
    let names: Vec<String> = df
        .get_column_names()
        .into_iter()
        .map(|c| c.to_string())
        .collect();
    let pair = names.iter().find_map(|c| {
        let mass = c.strip_suffix("_measured_rms_m_s2")?;
        let model = format!("{mass}_model_rms_m_s2");
        names.contains(&model).then(|| (c.clone(), model))
    });
    let (measured, model) = match &pair {
        Some((m, p)) => (f64s(df, m), f64s(df, p)),
        None => (None, None),
    };
    (0..n)
        .filter(|&i| t[i].is_finite())
        .map(|i| {
            let predicted = model.as_ref().map_or(0.0, |m| m[i]);
            let measured = measured.as_ref().map(|m| m[i]).filter(|v| v.is_finite());
            WindowPoint {
                t_end_s: t[i],
                measured_rms_m_s2: measured.filter(|_| predicted.is_finite()),
                predicted_rms_m_s2: if predicted.is_finite() {
                    predicted
                } else {
                    0.0
                },
                peak_strain: if strain[i].is_finite() {
                    strain[i]
                } else {
                    0.0
                },
            }
        })
        .collect()
}

fn alarm_rows(df: &DataFrame) -> Vec<AlarmRow> {
    let n = df.height();
    let t = f64s(df, "t_s").unwrap_or_else(|| vec![f64::NAN; n]);
    let value = f64s(df, "value").unwrap_or_else(|| vec![f64::NAN; n]);
    let text = |c: &str| strs(df, c).unwrap_or_else(|| vec![String::new(); n]);
    let (kind, level, message) = (text("kind"), text("level"), text("message"));
    (0..n)
        .filter(|&i| t[i].is_finite())
        .map(|i| AlarmRow {
            t_s: t[i],
            kind: kind[i].clone(),
            level: level[i].clone(),
            location: String::new(),
            value: value[i],
            message: message[i].clone(),
        })
        .collect()
}

/// One fix per window from the `response` table's GPS columns (see the module docs).
fn route_points(
    dir: &Path,
    trial: &str,
    chair: &str,
    windows: &[WindowPoint],
) -> Result<Vec<RoutePoint>, AnalyticsError> {
    let Some(part) = first_part(&dir.join("response"), trial, chair) else {
        return Ok(Vec::new());
    };
    let f = File::open(&part).map_err(|error| AnalyticsError::Io {
        path: part.clone(),
        error,
    })?;
    let schema = ParquetReader::new(f).schema().map_err(pl("response"))?;
    if !(schema.contains("lat_deg") && schema.contains("lon_deg")) {
        return Ok(Vec::new());
    }
    let mut df: Option<DataFrame> = None;
    for p in stream_parts(&dir.join("response"), trial, chair) {
        let f = File::open(&p).map_err(|error| AnalyticsError::Io {
            path: p.clone(),
            error,
        })?;
        let part = ParquetReader::new(f)
            .with_columns(Some(vec!["t_s".into(), "lat_deg".into(), "lon_deg".into()]))
            .finish()
            .map_err(pl("response"))?;
        df = Some(match df {
            None => part,
            Some(mut acc) => {
                acc.vstack_mut(&part).map_err(pl("response"))?;
                acc
            }
        });
    }
    let Some(df) = df else {
        return Ok(Vec::new());
    };
    let (Some(t), Some(lat), Some(lon)) =
        (f64s(&df, "t_s"), f64s(&df, "lat_deg"), f64s(&df, "lon_deg"))
    else {
        return Ok(Vec::new());
    };
    // The fixes, each at the time it first appears (the response table holds a fix until
    // the next one).
    let mut fixes: Vec<(f64, f64, f64)> = Vec::new();
    for k in 0..t.len() {
        let fix = lat[k].is_finite()
            && lon[k].is_finite()
            && !(lat[k] == 0.0 && lon[k] == 0.0)
            && lat[k].abs() <= 90.0
            && lon[k].abs() <= 180.0;
        if fix && fixes.last().is_none_or(|f| (f.1, f.2) != (lat[k], lon[k])) {
            fixes.push((t[k], lat[k], lon[k]));
        }
    }
    Ok(windows
        .iter()
        .filter_map(|w| {
            let (t_s, lat_deg, lon_deg) = position_at(&fixes, w.t_end_s)?;
            Some(RoutePoint {
                t_s,
                lat_deg,
                lon_deg,
                aw_m_s2: w.measured_rms_m_s2.unwrap_or(w.predicted_rms_m_s2),
            })
        })
        .collect())
}

/// The position at `t_s`, interpolated linearly between the fixes around it (held after
/// the last; none before the first).
fn position_at(fixes: &[(f64, f64, f64)], t_s: f64) -> Option<(f64, f64, f64)> {
    let k = fixes.partition_point(|f| f.0 <= t_s);
    let a = fixes.get(k.checked_sub(1)?)?;
    Some(match fixes.get(k) {
        Some(b) if b.0 > a.0 => {
            let u = (t_s - a.0) / (b.0 - a.0);
            (t_s, a.1 + u * (b.1 - a.1), a.2 + u * (b.2 - a.2))
        }
        _ => (t_s, a.1, a.2),
    })
}

/// The first part of a stream's table, if any.
fn first_part(table_dir: &Path, trial: &str, chair: &str) -> Option<PathBuf> {
    stream_parts(table_dir, trial, chair).into_iter().next()
}

/// The parts of a stream's table, in name order.
fn stream_parts(table_dir: &Path, trial: &str, chair: &str) -> Vec<PathBuf> {
    crate::tables::parts_in(
        &table_dir
            .join(format!("trial={trial}"))
            .join(format!("chair={chair}")),
    )
}

fn kv(file: &Path, key: &str) -> Result<Option<String>, AnalyticsError> {
    let f = File::open(file).map_err(|error| AnalyticsError::Io {
        path: file.to_path_buf(),
        error,
    })?;
    let mut reader = ParquetReader::new(f);
    let meta = reader.get_metadata().map_err(pl("exposure"))?;
    Ok(meta
        .key_value_metadata
        .as_ref()
        .and_then(|kv| kv.iter().find(|k| k.key == key))
        .and_then(|k| k.value.clone()))
}

/// The run settings' TOML as `(section.key, value)` pairs, in their order.
fn settings_pairs(toml_text: &str) -> Vec<(String, String)> {
    let mut section = String::new();
    let mut out = Vec::new();
    for line in toml_text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if let Some(s) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = format!("{}.", s.trim_matches(['[', ']']));
            continue;
        }
        if let Some((k, v)) = line.split_once('=') {
            out.push((
                format!("{section}{}", k.trim()),
                v.trim().trim_matches('"').to_string(),
            ));
        }
    }
    out
}

/// The parameters' fit to ISO 5982's seat-to-head curve.
fn iso5982(params: &wheelvib_model::Params) -> Option<Iso5982Fit> {
    let r = crate::validate::reference("iso5982-seat-to-head").ok()?;
    let c = r.compare(params).ok()?;
    let g = &c.goodness_of_fit;
    let curve = r.curve();
    let ref_rms =
        (curve.ratio.iter().map(|v| v * v).sum::<f64>() / curve.ratio.len().max(1) as f64).sqrt();
    Some(Iso5982Fit {
        f_min_hz: r.f_min_hz,
        f_max_hz: r.f_max_hz,
        fit_pct: g.fit_percent,
        r_squared: g.r_squared,
        rms_error_pct: if ref_rms > 0.0 {
            100.0 * g.rmse / ref_rms
        } else {
            0.0
        },
        max_abs_error: g.max_abs_error,
        within_band: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_flatten_sections() {
        let p = settings_pairs(
            "drive = \"seat\"\n\n[solver]\nwindow_s = 1.0\n[alarms]\nstrain_warning = 0.1\n",
        );
        assert_eq!(
            p,
            [
                ("drive".to_string(), "seat".to_string()),
                ("solver.window_s".into(), "1.0".into()),
                ("alarms.strain_warning".into(), "0.1".into())
            ]
        );
    }

    #[test]
    fn positions_are_interpolated_between_fixes() {
        let fixes = [(1.0, 47.0, 8.0), (3.0, 47.2, 8.4)];
        assert_eq!(position_at(&fixes, 0.5), None);
        let (t, lat, lon) = position_at(&fixes, 2.5).unwrap();
        assert_eq!(t, 2.5);
        assert!((lat - 47.15).abs() < 1e-12 && (lon - 8.3).abs() < 1e-12);
        assert_eq!(position_at(&fixes, 9.0), Some((9.0, 47.2, 8.4)));
    }

    #[test]
    fn the_paper_parameters_have_an_iso5982_fit() {
        let f = iso5982(&wheelvib_model::Params::paper()).unwrap();
        assert_eq!((f.f_min_hz, f.f_max_hz), (0.5, 20.0));
        assert!(f.fit_pct.is_finite() && f.rms_error_pct > 0.0);
    }
}
