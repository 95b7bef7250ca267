//! `wheelvib exposure DIR`: long-term exposure analytics over Parquet outputs.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::cmd::common::{classify, emit};
use wheelvib_analytics::report::{DayExposure, ExposureReport};
use wheelvib_analytics::{Date, ReportOptions, exposure_report};

use crate::plot::{Chart, HLine, Series, line_chart};

/// Arguments of `wheelvib exposure`.
#[derive(Args, Debug)]
#[command(
    after_help = "Reads DIR/exposure (required), DIR/windows and DIR/alarms, the hive-partitioned Parquet \
tables that `wheelvib simulate --out DIR` and `wheelvib run` write, with lazy scans (the response table is \
never read). Per chair and day: daily A(8) = sqrt(sum of the records' partial A(8)^2), total VDV = \
(sum of VDV^4)^(1/4), status against the EU 2002/44/EC action/limit values (A(8) 0.5/1.15 m/s^2, \
VDV 9.1/21 m/s^1.75), time above them, alarm counts and peak strain; per chair, the least-squares trend of \
daily A(8) and VDV.\n\n\
Day of a trial, first rule that applies: --trial-date TRIAL=YYYY-MM-DD; the Parquet metadata key \
wheelvib.start_utc; a trial name starting with YYYY-MM-DD or YYYYMMDD (e.g. 2026-03-01_am). Other trials \
are reported as undated and left out of the trends. See docs/analytics.md for every definition."
)]
pub struct ExposureArgs {
    /// Results folder (as given to `wheelvib simulate --out`).
    pub dir: PathBuf,
    /// Print the whole report as one JSON object.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,
    /// Print the per-chair-per-day table as CSV.
    #[arg(long)]
    pub csv: bool,
    /// Exposure location: a mass name of the `exposure` table.
    #[arg(long, default_value = "seat")]
    pub location: String,
    /// Day of a trial: TRIAL=YYYY-MM-DD (an RFC 3339 start time such as 2026-03-01T08:00:00Z also works;
    /// its date part is used). Repeatable; overrides every other rule.
    #[arg(
        long = "trial-date",
        visible_alias = "start",
        value_name = "TRIAL=DATE"
    )]
    pub trial_dates: Vec<String>,
    /// Do not read trial dates from the `wheelvib.start_utc` file metadata.
    #[arg(long)]
    pub no_metadata_dates: bool,
    /// Do not take trial dates from the start of trial names.
    #[arg(long)]
    pub no_name_dates: bool,
    /// Write PNG charts of daily A(8) (to FILE) and daily VDV (to FILE with `_vdv` before the
    /// extension) per chair, with the EU action and limit lines.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Instead of the daily report, aggregate the `segments` table over every recording and
    /// day by this column: `label`, or a tag of the events files (`surface`, `speed`, ...).
    /// Per group and location: segments, recordings, total duration, a_w = sqrt(sum a_w^2 T /
    /// sum T), VDV = (sum VDV^4)^(1/4), the highest MTVV, crest factor and peak strain
    /// (--location picks one location; --json and --csv as for the report).
    #[arg(long, value_name = "COLUMN")]
    pub by: Option<String>,
    /// Write every segment with GPS positions as a GeoJSON LineString (RFC 7946: longitude
    /// first) with its metrics as properties, for QGIS or geojson.io.
    #[arg(long, value_name = "FILE")]
    pub geojson: Option<PathBuf>,
}

/// Runs `wheelvib exposure`.
pub fn run(a: ExposureArgs) -> anyhow::Result<()> {
    if a.by.is_some() || a.geojson.is_some() {
        return segments(&a);
    }
    let mut opts = ReportOptions {
        location: a.location.clone(),
        ..ReportOptions::default()
    };
    opts.day_of.from_metadata = !a.no_metadata_dates;
    opts.day_of.from_name = !a.no_name_dates;
    for td in &a.trial_dates {
        let (trial, date) = td.split_once('=').ok_or_else(|| {
            crate::exit::bad_input(format!("--trial-date {td:?}: expected TRIAL=YYYY-MM-DD"))
        })?;
        let d = Date::parse(date, &format!("--trial-date {trial}")).map_err(classify)?;
        opts.day_of.trial_dates.insert(trial.to_string(), d);
    }
    if !a.dir.is_dir() {
        return Err(crate::exit::bad_input(format!(
            "{} is not a folder",
            a.dir.display()
        )));
    }
    let report = exposure_report(&a.dir, &opts).map_err(classify)?;
    for t in &opts.day_of.trial_dates {
        if !report.trials.iter().any(|x| &x.trial == t.0) {
            eprintln!(
                "note: --trial-date {}: no such trial in {}",
                t.0,
                a.dir.display()
            );
        }
    }
    if !report.undated_trials.is_empty() {
        eprintln!(
            "note: {} trial(s) have no date ({}{}); they are grouped as `undated` and left out of the trends \
             (give --trial-date TRIAL=YYYY-MM-DD)",
            report.undated_trials.len(),
            report
                .undated_trials
                .iter()
                .take(5)
                .cloned()
                .collect::<Vec<_>>()
                .join(", "),
            if report.undated_trials.len() > 5 {
                ", ..."
            } else {
                ""
            }
        );
    }
    for t in &report.missing_tables {
        eprintln!(
            "note: no `{t}` table in {}: the values that need it are left empty",
            a.dir.display()
        );
    }
    if let Some(path) = &a.plot {
        plot(&report, path)?;
    }
    if a.json {
        emit(&(serde_json::to_string_pretty(&report)? + "\n"))
    } else if a.csv {
        emit(&report.days_csv())
    } else {
        emit(&table(&report))
    }
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map(f).unwrap_or_else(|| "-".into())
}

fn table(r: &ExposureReport) -> String {
    let mut out = String::new();
    let th = r.thresholds;
    outln!(
        out,
        "Exposure at `{}` in {} (EU 2002/44/EC: A(8) action {} / limit {} m/s^2, VDV action {} / limit {} m/s^1.75)",
        r.location,
        r.dir.display(),
        th.a8_action_m_s2,
        th.a8_limit_m_s2,
        th.vdv_action_m_s1_75,
        th.vdv_limit_m_s1_75
    );
    outln!(out);
    outln!(
        out,
        "{:<10} {:<10} {:>6} {:>8} {:>9} {:>7} {:>10} {:>7} {:>10} {:>10} {:>7} {:>8}",
        "chair",
        "day",
        "trials",
        "hours",
        "A(8)",
        "",
        "VDV",
        "",
        "t>A8act h",
        "t>VDVact h",
        "alarms",
        "strain"
    );
    for d in &r.days {
        day_row(&mut out, d);
    }
    outln!(out);
    outln!(
        out,
        "{:<10} {:>5} {:<10} {:<10} {:>14} {:>14} {:>9} {:>11} {:>11}",
        "chair",
        "days",
        "first",
        "last",
        "A(8)/day",
        "VDV/day",
        "max A(8)",
        "A8>act/lim",
        "VDV>act/lim"
    );
    for t in &r.trends {
        outln!(
            out,
            "{:<10} {:>5} {:<10} {:<10} {:>14} {:>14} {:>9.3} {:>11} {:>11}",
            t.chair,
            t.days,
            t.first_day
                .map(|d| d.to_string())
                .unwrap_or_else(|| "-".into()),
            t.last_day
                .map(|d| d.to_string())
                .unwrap_or_else(|| "-".into()),
            opt(t.a8_slope_m_s2_per_day, |v| format!("{v:+.4}")),
            opt(t.vdv_slope_m_s1_75_per_day, |v| format!("{v:+.4}")),
            t.max_a8_m_s2,
            format!("{}/{}", t.days_above_a8_action, t.days_above_a8_limit),
            format!("{}/{}", t.days_above_vdv_action, t.days_above_vdv_limit),
        );
    }
    out
}

fn day_row(out: &mut String, d: &DayExposure) {
    let alarms: u64 = d.alarms.values().sum();
    outln!(
        out,
        "{:<10} {:<10} {:>6} {:>8.3} {:>9.4} {:>7} {:>10.3} {:>7} {:>10} {:>10} {:>7} {:>8}",
        d.chair,
        d.day
            .map(|d| d.to_string())
            .unwrap_or_else(|| "undated".into()),
        d.trials.len(),
        d.duration_s / 3600.0,
        d.a8_m_s2,
        d.a8_status.as_str(),
        d.vdv_m_s1_75,
        d.vdv_status.as_str(),
        opt(d.time_above.map(|t| t.a8_action_s), |v| format!(
            "{:.3}",
            v / 3600.0
        )),
        opt(d.time_above.map(|t| t.vdv_action_s), |v| format!(
            "{:.3}",
            v / 3600.0
        )),
        alarms,
        opt(d.peak_strain, |v| format!("{v:.4}")),
    );
}

fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_else(|| "png".into());
    path.with_file_name(format!("{stem}{suffix}.{ext}"))
}

fn plot(r: &ExposureReport, path: &Path) -> anyhow::Result<()> {
    let Some(first) = r.days.iter().filter_map(|d| d.day).min() else {
        eprintln!("note: no dated days, no chart written");
        return Ok(());
    };
    let x_label = format!("day (0 = {first})");
    let series = |value: &dyn Fn(&DayExposure) -> f64| -> Vec<Series> {
        let mut chairs: Vec<&str> = r.days.iter().map(|d| d.chair.as_str()).collect();
        chairs.dedup();
        chairs
            .into_iter()
            .map(|c| Series {
                label: format!("chair {c}"),
                points: r
                    .days
                    .iter()
                    .filter(|d| d.chair == c)
                    .filter_map(|d| {
                        d.day.map(|day| {
                            (
                                (day.days_since_epoch() - first.days_since_epoch()) as f64,
                                value(d),
                            )
                        })
                    })
                    .collect(),
                dashed: false,
            })
            .filter(|s| !s.points.is_empty())
            // Daily values are discrete: markers (every point drawn up to 60 days), a line beyond.
            .map(|s| Series {
                dashed: s.points.len() <= 60,
                ..s
            })
            .collect()
    };
    let th = r.thresholds;
    let title_a8 = format!("Daily exposure A(8) at {}", r.location);
    line_chart(
        path,
        &Chart {
            title: &title_a8,
            x_label: &x_label,
            y_label: "A(8) [m/s^2]",
            series: series(&|d| d.a8_m_s2),
            hlines: vec![
                HLine {
                    label: format!("EU action value {} m/s^2", th.a8_action_m_s2),
                    y: th.a8_action_m_s2,
                },
                HLine {
                    label: format!("EU limit value {} m/s^2", th.a8_limit_m_s2),
                    y: th.a8_limit_m_s2,
                },
            ],
        },
    )?;
    let vdv_path = with_suffix(path, "_vdv");
    let title_vdv = format!("Daily VDV at {}", r.location);
    line_chart(
        &vdv_path,
        &Chart {
            title: &title_vdv,
            x_label: &x_label,
            y_label: "VDV [m/s^1.75]",
            series: series(&|d| d.vdv_m_s1_75),
            hlines: vec![
                HLine {
                    label: format!("EU action value {} m/s^1.75", th.vdv_action_m_s1_75),
                    y: th.vdv_action_m_s1_75,
                },
                HLine {
                    label: format!("EU limit value {} m/s^1.75", th.vdv_limit_m_s1_75),
                    y: th.vdv_limit_m_s1_75,
                },
            ],
        },
    )?;
    eprintln!("charts: {} and {}", path.display(), vdv_path.display());
    Ok(())
}

/// `--by COLUMN` and `--geojson FILE`: the segments table across recordings.
fn segments(a: &ExposureArgs) -> anyhow::Result<()> {
    use wheelvib_analytics::segments::{aggregate, groups_csv, read_segments};
    if !a.dir.is_dir() {
        return Err(crate::exit::bad_input(format!(
            "{} is not a folder",
            a.dir.display()
        )));
    }
    if let Some(path) = &a.geojson {
        let opts = wheelvib_analytics::review::ReviewOptions::default();
        let review = wheelvib_analytics::review::build_review(&a.dir, &opts).map_err(classify)?;
        let features: Vec<wheelvib_html::RouteSegment> = review
            .recordings
            .iter()
            .flat_map(|r| r.route_segments(&a.location))
            .filter(|s| !s.lat_lon_deg.is_empty())
            .collect();
        let text = wheelvib_html::segments_geojson(&features)
            .map_err(wheelvib_analytics::AnalyticsError::from)
            .map_err(classify)?;
        crate::cmd::report::write_text(path, ".geojson", &text)?;
        eprintln!(
            "wrote {}: {} segment(s) with positions at {}",
            path.display(),
            features.len(),
            a.location
        );
        if a.by.is_none() {
            return Ok(());
        }
    }
    let Some(by) = &a.by else { return Ok(()) };
    let rows = read_segments(&a.dir, |_, _| true).map_err(classify)?;
    let groups = aggregate(&rows, by, Some(&a.location)).map_err(classify)?;
    if groups.is_empty() {
        return Err(crate::exit::bad_input(format!(
            "no segment rows at location {:?} in {}",
            a.location,
            a.dir.display()
        )));
    }
    if a.json {
        return emit(&(serde_json::to_string_pretty(&groups)? + "\n"));
    }
    if a.csv {
        return emit(&groups_csv(by, &groups));
    }
    let mut t = format!(
        "{:<24} {:>8} {:>10} {:>11} {:>9} {:>13} {:>9} {:>11} {:>9}\n",
        by,
        "segments",
        "recordings",
        "duration_s",
        "aw_m_s2",
        "vdv_m_s1_75",
        "mtvv_max",
        "peak_strain",
        "dz_m_s2"
    );
    for g in &groups {
        t.push_str(&format!(
            "{:<24} {:>8} {:>10} {:>11.1} {:>9.3} {:>13.3} {:>9.3} {:>11} {:>9}\n",
            g.group,
            g.segments,
            g.recordings,
            g.duration_s,
            g.aw_m_s2,
            g.vdv_m_s1_75,
            g.mtvv_max_m_s2,
            g.peak_strain
                .map_or_else(|| "-".to_string(), |s| format!("{s:.4}")),
            g.dz_m_s2
                .map_or_else(|| "-".to_string(), |s| format!("{s:.2}"))
        ));
    }
    emit(&t)
}
