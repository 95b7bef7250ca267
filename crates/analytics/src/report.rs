//! Long-term exposure: per chair per day over a folder of Parquet results.
//!
//! # What is read
//! Lazy polars scans of `DIR/exposure/**/*.parquet`, `DIR/alarms/**/*.parquet` and
//! `DIR/windows/**/*.parquet` with hive partitioning (`trial=<t>/chair=<c>` folders become
//! the string columns `trial` and `chair`). Only the columns used are read and every table is
//! aggregated per (trial, chair) inside polars before anything is collected, so memory grows
//! with the number of trials, never with the number of samples. The `response` table is not
//! read. `exposure` is required; `windows` (peak strain, record end) and `alarms` are optional
//! (a results folder written by `wheelvib record` has neither `windows` nor `exposure`).
//!
//! # Definitions
//! - **Day of a trial** ([`DayRule`]), first rule that applies: an explicit date for the trial
//!   (`--trial-date TRIAL=YYYY-MM-DD`); the file metadata key `wheelvib.start_utc` of the
//!   stream's first `exposure` part, or else of the trial's first `exposure` part that has
//!   it (RFC 3339, its date part; `wheelvib simulate` writes it from a manifest's
//!   `start_utc` or `--start-utc`); a trial name that starts with
//!   `YYYY-MM-DD` or `YYYYMMDD`. Trials matching none are reported as *undated*: they form one
//!   pseudo-day per chair (`day = null`) and are left out of the trends.
//! - **Daily A(8)** of a chair = √(Σ A_i(8)²) over the `a8_m_s2` partial exposures of every
//!   record of that chair on that day at the report location (default `seat`), EU 2002/44/EC
//!   Annex B. **Daily VDV** = (Σ VDV_i⁴)^¼ over the same rows, ISO 2631-1 §6.3.2.
//! - **Time above** the A(8) / VDV action and limit values: for each record, the time from the
//!   first `a8` / `vdv` alarm at level `warning` (action) or `critical` (limit) raised for the
//!   report location (message prefix `<location>: `) to the record's end (the largest
//!   `t_end_s` of its windows), summed over the day's records. The running VDV only grows, so
//!   for VDV this is exactly the time the record's running VDV spent above the value. The
//!   projected A(8) may fall back below a value after crossing it, so for A(8) it is an upper
//!   bound. It compares each record on its own with the values, not the day's accumulated
//!   dose (the daily values are compared in `a8_status` / `vdv_status`). `None` without a
//!   `windows` table.
//! - **Alarm counts**: every alarm row of the day's records (all locations), keyed
//!   `<kind>.<level>` (`strain.critical`, `vdv.warning`, ...).
//! - **Peak strain**: max of `abdomen_pelvis_peak_strain` (already |strain|) over the windows.
//! - **Trend** per chair: ordinary least-squares slope of daily A(8) (and VDV) against the day
//!   number, per day; `None` with fewer than two dated days.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::{AnalyticsError, Date};

mod read;

use read::{Key, read_alarms, read_exposure, read_windows, start_from_metadata};

/// EU 2002/44/EC whole-body values the days are compared with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Thresholds {
    /// Daily exposure action value A(8), 0.5 m/s² (Art. 3(1)(b)).
    pub a8_action_m_s2: f64,
    /// Daily exposure limit value A(8), 1.15 m/s² (Art. 3(1)(a)).
    pub a8_limit_m_s2: f64,
    /// VDV action value, 9.1 m/s^1.75 (Art. 3(1)(b)).
    pub vdv_action_m_s1_75: f64,
    /// VDV limit value, 21 m/s^1.75 (Art. 3(1)(a)).
    pub vdv_limit_m_s1_75: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            a8_action_m_s2: 0.5,
            a8_limit_m_s2: 1.15,
            vdv_action_m_s1_75: 9.1,
            vdv_limit_m_s1_75: 21.0,
        }
    }
}

/// How a trial gets its day (see the module docs for the order).
#[derive(Debug, Clone, PartialEq)]
pub struct DayRule {
    /// Explicit dates by trial name (`--trial-date TRIAL=YYYY-MM-DD`).
    pub trial_dates: BTreeMap<String, Date>,
    /// Read `wheelvib.start_utc` from the stream's (else the trial's) `exposure` parts.
    pub from_metadata: bool,
    /// Take a leading `YYYY-MM-DD` / `YYYYMMDD` of the trial name.
    pub from_name: bool,
}

impl Default for DayRule {
    fn default() -> Self {
        Self {
            trial_dates: BTreeMap::new(),
            from_metadata: true,
            from_name: true,
        }
    }
}

/// Settings of [`exposure_report`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReportOptions {
    /// Exposure location (a mass name of the `exposure` table), default `seat`.
    pub location: String,
    /// How trials are assigned to days.
    pub day_of: DayRule,
    /// Values the days are compared with.
    pub thresholds: Thresholds,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            location: "seat".into(),
            day_of: DayRule::default(),
            thresholds: Thresholds::default(),
        }
    }
}

/// Where a trial's day came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DateSource {
    /// An explicit `--trial-date`.
    Flag,
    /// File metadata `wheelvib.start_utc`.
    Metadata,
    /// The trial name's leading date.
    TrialName,
    /// No rule applied.
    Undated,
}

/// A value against its action and limit values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// At or below the action value.
    Below,
    /// Above the action value, at or below the limit value.
    AboveAction,
    /// Above the limit value.
    AboveLimit,
}

impl Status {
    fn of(v: f64, action: f64, limit: f64) -> Self {
        if v > limit {
            Status::AboveLimit
        } else if v > action {
            Status::AboveAction
        } else {
            Status::Below
        }
    }
    /// JSON/CSV spelling: `below`, `above_action`, `above_limit`.
    pub fn key(self) -> &'static str {
        match self {
            Status::Below => "below",
            Status::AboveAction => "above_action",
            Status::AboveLimit => "above_limit",
        }
    }
    /// Table spelling: `below`, `ACTION`, `LIMIT`.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Below => "below",
            Status::AboveAction => "ACTION",
            Status::AboveLimit => "LIMIT",
        }
    }
}

/// Seconds above the action and limit values (see the module docs for the definition).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct TimeAbove {
    /// Above the A(8) action value (s).
    pub a8_action_s: f64,
    /// Above the A(8) limit value (s).
    pub a8_limit_s: f64,
    /// Above the VDV action value (s).
    pub vdv_action_s: f64,
    /// Above the VDV limit value (s).
    pub vdv_limit_s: f64,
}

impl TimeAbove {
    fn add(&mut self, o: &TimeAbove) {
        self.a8_action_s += o.a8_action_s;
        self.a8_limit_s += o.a8_limit_s;
        self.vdv_action_s += o.vdv_action_s;
        self.vdv_limit_s += o.vdv_limit_s;
    }
}

/// One (trial, chair) at the report location.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialExposure {
    /// Trial name.
    pub trial: String,
    /// Chair name.
    pub chair: String,
    /// The trial's day, if known.
    pub day: Option<Date>,
    /// Where the day came from.
    pub date_source: DateSource,
    /// `exposure` rows combined (normally 1).
    pub records: u64,
    /// Total duration (s).
    pub duration_s: f64,
    /// √(Σ A_i(8)²) of this trial's rows (m/s²).
    pub a8_m_s2: f64,
    /// (Σ VDV_i⁴)^¼ of this trial's rows (m/s^1.75).
    pub vdv_m_s1_75: f64,
    /// Peak |abdomen–pelvis strain| (no `windows` table: `None`).
    pub peak_strain: Option<f64>,
    /// Time above the values (no `windows` table: `None`).
    pub time_above: Option<TimeAbove>,
    /// Alarm counts by `<kind>.<level>`.
    pub alarms: BTreeMap<String, u64>,
}

/// One chair on one day.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DayExposure {
    /// Chair name.
    pub chair: String,
    /// The day (`None`: the chair's undated trials).
    pub day: Option<Date>,
    /// Trials of that chair on that day.
    pub trials: Vec<String>,
    /// Total exposure duration (s).
    pub duration_s: f64,
    /// Daily exposure A(8) = √(Σ A_i(8)²) (m/s²).
    pub a8_m_s2: f64,
    /// Total VDV = (Σ VDV_i⁴)^¼ (m/s^1.75).
    pub vdv_m_s1_75: f64,
    /// A(8) against the action and limit values.
    pub a8_status: Status,
    /// VDV against the action and limit values.
    pub vdv_status: Status,
    /// Summed time above the values (`None` when any trial of the day lacks windows).
    pub time_above: Option<TimeAbove>,
    /// Alarm counts by `<kind>.<level>`.
    pub alarms: BTreeMap<String, u64>,
    /// Peak |abdomen–pelvis strain| of the day (`None` without windows).
    pub peak_strain: Option<f64>,
}

/// Per chair across its dated days.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChairTrend {
    /// Chair name.
    pub chair: String,
    /// Dated days.
    pub days: usize,
    /// First dated day.
    pub first_day: Option<Date>,
    /// Last dated day.
    pub last_day: Option<Date>,
    /// Least-squares slope of daily A(8) against the day number (m/s² per day).
    pub a8_slope_m_s2_per_day: Option<f64>,
    /// Least-squares slope of daily VDV against the day number (m/s^1.75 per day).
    pub vdv_slope_m_s1_75_per_day: Option<f64>,
    /// Mean daily A(8) (m/s²).
    pub mean_a8_m_s2: f64,
    /// Largest daily A(8) (m/s²).
    pub max_a8_m_s2: f64,
    /// Largest daily VDV (m/s^1.75).
    pub max_vdv_m_s1_75: f64,
    /// Days with A(8) above the action value (including those above the limit).
    pub days_above_a8_action: usize,
    /// Days with A(8) above the limit value.
    pub days_above_a8_limit: usize,
    /// Days with VDV above the action value (including those above the limit).
    pub days_above_vdv_action: usize,
    /// Days with VDV above the limit value.
    pub days_above_vdv_limit: usize,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExposureReport {
    /// The results folder.
    pub dir: PathBuf,
    /// Exposure location used.
    pub location: String,
    /// Values compared with.
    pub thresholds: Thresholds,
    /// Per trial and chair, sorted by chair, day, trial.
    pub trials: Vec<TrialExposure>,
    /// Per chair and day, sorted by chair then day (undated last).
    pub days: Vec<DayExposure>,
    /// Per chair.
    pub trends: Vec<ChairTrend>,
    /// Trials no day rule applied to.
    pub undated_trials: Vec<String>,
    /// Optional tables that were absent (`windows`, `alarms`).
    pub missing_tables: Vec<String>,
}

/// Ordinary least-squares slope of `y` against `x`; `None` with fewer than two distinct `x`.
pub fn ls_slope(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len().min(y.len());
    if n < 2 {
        return None;
    }
    let mx = x[..n].iter().sum::<f64>() / n as f64;
    let my = y[..n].iter().sum::<f64>() / n as f64;
    let sxx: f64 = x[..n].iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x[..n]
        .iter()
        .zip(&y[..n])
        .map(|(a, b)| (a - mx) * (b - my))
        .sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Builds the long-term exposure report of the results folder `dir` (see the module docs).
///
/// # Errors
/// [`AnalyticsError::MissingTable`] without an `exposure` table,
/// [`AnalyticsError::NoLocation`] when no row has the location, I/O and polars errors.
pub fn exposure_report(dir: &Path, opts: &ReportOptions) -> Result<ExposureReport, AnalyticsError> {
    let exposure = read_exposure(dir, &opts.location)?;
    let windows = read_windows(dir)?;
    let alarms = read_alarms(dir, &opts.location)?;
    let mut missing_tables = Vec::new();
    if windows.is_none() {
        missing_tables.push("windows".to_string());
    }
    if alarms.is_none() {
        missing_tables.push("alarms".to_string());
    }

    // Day of every (trial, chair): a flag for the trial, the stream's own start time (or
    // the trial's), the trial's name.
    let mut day_of: BTreeMap<Key, (Option<Date>, DateSource)> = BTreeMap::new();
    for (t, c) in exposure.keys() {
        let rule = &opts.day_of;
        let found = if let Some(d) = rule.trial_dates.get(t) {
            (Some(*d), DateSource::Flag)
        } else if let Some(d) = if rule.from_metadata {
            start_from_metadata(dir, t, c)?
        } else {
            None
        } {
            (Some(d), DateSource::Metadata)
        } else if let Some(d) = rule.from_name.then(|| Date::from_name_prefix(t)).flatten() {
            (Some(d), DateSource::TrialName)
        } else {
            (None, DateSource::Undated)
        };
        day_of.insert((t.clone(), c.clone()), found);
    }
    let undated_trials: Vec<String> = day_of
        .iter()
        .filter(|(_, (d, _))| d.is_none())
        .map(|((t, _), _)| t.clone())
        .collect::<BTreeSet<String>>()
        .into_iter()
        .collect();

    // Per trial.
    let mut trials = Vec::with_capacity(exposure.len());
    for ((trial, chair), e) in &exposure {
        let key = (trial.clone(), chair.clone());
        let (day, date_source) = day_of
            .get(&key)
            .copied()
            .unwrap_or((None, DateSource::Undated));
        let win = windows.as_ref().and_then(|w| w.get(&key));
        let al = alarms.as_ref().and_then(|a| a.get(&key));
        let time_above = win.map(|w| {
            let since = |kind: &str, level: &str| {
                al.and_then(|a| a.first.get(&(kind.to_string(), level.to_string())))
                    .map_or(0.0, |t0| (w.end_s - t0).max(0.0))
            };
            TimeAbove {
                a8_action_s: since("a8", "warning"),
                a8_limit_s: since("a8", "critical"),
                vdv_action_s: since("vdv", "warning"),
                vdv_limit_s: since("vdv", "critical"),
            }
        });
        trials.push(TrialExposure {
            trial: trial.clone(),
            chair: chair.clone(),
            day,
            date_source,
            records: e.records,
            duration_s: e.duration_s,
            a8_m_s2: e.a8_sq.sqrt(),
            vdv_m_s1_75: e.vdv_4.powf(0.25),
            peak_strain: win.map(|w| w.peak_strain),
            time_above,
            alarms: al.map(|a| a.counts.clone()).unwrap_or_default(),
        });
    }
    // Undated (None) after every dated day.
    let day_key = |d: &Option<Date>| (d.is_none(), *d);
    trials.sort_by(|a, b| {
        a.chair
            .cmp(&b.chair)
            .then(day_key(&a.day).cmp(&day_key(&b.day)))
            .then(a.trial.cmp(&b.trial))
    });

    // Per chair per day, from the per-trial sums (Σ A², Σ VDV⁴ are additive).
    let th = opts.thresholds;
    let mut days: Vec<DayExposure> = Vec::new();
    let mut i = 0;
    while i < trials.len() {
        let mut j = i;
        while j < trials.len()
            && trials[j].chair == trials[i].chair
            && trials[j].day == trials[i].day
        {
            j += 1;
        }
        let group = &trials[i..j];
        let a8 = group
            .iter()
            .map(|t| t.a8_m_s2 * t.a8_m_s2)
            .sum::<f64>()
            .sqrt();
        let vdv = group
            .iter()
            .map(|t| t.vdv_m_s1_75.powi(4))
            .sum::<f64>()
            .powf(0.25);
        let mut alarms: BTreeMap<String, u64> = BTreeMap::new();
        for t in group {
            for (k, n) in &t.alarms {
                *alarms.entry(k.clone()).or_default() += n;
            }
        }
        let time_above = group.iter().try_fold(TimeAbove::default(), |mut acc, t| {
            t.time_above.map(|ta| {
                acc.add(&ta);
                acc
            })
        });
        let peak_strain = group
            .iter()
            .map(|t| t.peak_strain)
            .try_fold(f64::NEG_INFINITY, |m, p| p.map(|p| m.max(p)));
        days.push(DayExposure {
            chair: trials[i].chair.clone(),
            day: trials[i].day,
            trials: group.iter().map(|t| t.trial.clone()).collect(),
            duration_s: group.iter().map(|t| t.duration_s).sum(),
            a8_m_s2: a8,
            vdv_m_s1_75: vdv,
            a8_status: Status::of(a8, th.a8_action_m_s2, th.a8_limit_m_s2),
            vdv_status: Status::of(vdv, th.vdv_action_m_s1_75, th.vdv_limit_m_s1_75),
            time_above,
            alarms,
            peak_strain,
        });
        i = j;
    }

    // Trends per chair over dated days.
    let chairs: BTreeSet<&str> = days.iter().map(|d| d.chair.as_str()).collect();
    let trends = chairs
        .into_iter()
        .map(|chair| {
            let dated: Vec<&DayExposure> = days
                .iter()
                .filter(|d| d.chair == chair && d.day.is_some())
                .collect();
            let x: Vec<f64> = dated
                .iter()
                .filter_map(|d| d.day)
                .map(|d| d.days_since_epoch() as f64)
                .collect();
            let a8: Vec<f64> = dated.iter().map(|d| d.a8_m_s2).collect();
            let vdv: Vec<f64> = dated.iter().map(|d| d.vdv_m_s1_75).collect();
            let count = |f: &dyn Fn(&DayExposure) -> bool| dated.iter().filter(|d| f(d)).count();
            ChairTrend {
                chair: chair.to_string(),
                days: dated.len(),
                first_day: dated.first().and_then(|d| d.day),
                last_day: dated.last().and_then(|d| d.day),
                a8_slope_m_s2_per_day: ls_slope(&x, &a8),
                vdv_slope_m_s1_75_per_day: ls_slope(&x, &vdv),
                mean_a8_m_s2: if a8.is_empty() {
                    0.0
                } else {
                    a8.iter().sum::<f64>() / a8.len() as f64
                },
                max_a8_m_s2: a8.iter().copied().fold(0.0, f64::max),
                max_vdv_m_s1_75: vdv.iter().copied().fold(0.0, f64::max),
                days_above_a8_action: count(&|d| d.a8_status >= Status::AboveAction),
                days_above_a8_limit: count(&|d| d.a8_status == Status::AboveLimit),
                days_above_vdv_action: count(&|d| d.vdv_status >= Status::AboveAction),
                days_above_vdv_limit: count(&|d| d.vdv_status == Status::AboveLimit),
            }
        })
        .collect();

    Ok(ExposureReport {
        dir: dir.to_path_buf(),
        location: opts.location.clone(),
        thresholds: th,
        trials,
        days,
        trends,
        undated_trials,
        missing_tables,
    })
}

impl ExposureReport {
    /// The per-chair-per-day table as CSV (header row; empty fields for unknown values).
    pub fn days_csv(&self) -> String {
        let opt = |v: Option<f64>| v.map(|v| format!("{v:?}")).unwrap_or_default();
        let kinds: BTreeSet<&String> = self.days.iter().flat_map(|d| d.alarms.keys()).collect();
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header: Vec<String> = [
            "chair",
            "day",
            "trials",
            "duration_s",
            "a8_m_s2",
            "vdv_m_s1_75",
            "a8_status",
            "vdv_status",
            "time_above_a8_action_s",
            "time_above_a8_limit_s",
            "time_above_vdv_action_s",
            "time_above_vdv_limit_s",
            "peak_strain",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        header.extend(kinds.iter().map(|k| format!("alarms_{k}")));
        let mut rows = vec![header];
        for d in &self.days {
            let ta = d.time_above;
            let mut row = vec![
                d.chair.clone(),
                d.day.map(|d| d.to_string()).unwrap_or_default(),
                d.trials.len().to_string(),
                format!("{:?}", d.duration_s),
                format!("{:?}", d.a8_m_s2),
                format!("{:?}", d.vdv_m_s1_75),
                d.a8_status.key().to_string(),
                d.vdv_status.key().to_string(),
                opt(ta.map(|t| t.a8_action_s)),
                opt(ta.map(|t| t.a8_limit_s)),
                opt(ta.map(|t| t.vdv_action_s)),
                opt(ta.map(|t| t.vdv_limit_s)),
                opt(d.peak_strain),
            ];
            row.extend(
                kinds
                    .iter()
                    .map(|k| d.alarms.get(*k).copied().unwrap_or(0).to_string()),
            );
            rows.push(row);
        }
        for r in rows {
            // Writing to a Vec cannot fail; a failure would only drop the row.
            let _ = w.write_record(&r);
        }
        String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests;
