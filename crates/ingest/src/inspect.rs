//! `wheelvib inspect`: what a recording is, read without solving it.
//!
//! Without a map, [`inspect`] detects the CSV dialect, guesses every column's role (time and
//! its unit, acceleration axis and unit, gyro, GPS, other) from the header, a units row and
//! the first rows' values, and builds the map that reads the file ([`Inspection::map_toml`]).
//! With a map (or a file already in the `t_s` / `<mass>_acc_*` layout) it uses that. Then it
//! reads the whole file through the acceleration reader (time scan and data pass, as a run
//! does) and reports the sampling, each three-axis sensor's gravity vector and tilt, and
//! the data-quality findings.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;

use crate::logger::{AccelUnitGuess, Axis, ColumnStats, Role, guess_roles};
use crate::map::{MapTime, Orientation, RecordingMap, map_error};
use crate::quality::{Finding, nearest_up_axis, tilt_deg};
use crate::reader::mapped::{MappedHeader, detect_file};
use crate::{AccelReadOptions, IngestError, RecordingKind};

/// Rows read to guess the columns' roles.
const SAMPLE_ROWS: usize = 4096;

/// What [`inspect`] is told beyond the file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InspectOptions {
    /// A map to read the file with (none: guess one).
    pub map: Option<Arc<RecordingMap>>,
    /// The mass a guessed map puts the file's single accelerometer on (default `seat`).
    pub mount: Option<String>,
    /// The model's masses (checked against the map).
    pub masses: Vec<String>,
    /// A file without a time column: its rate (Hz).
    pub rate_hz: Option<f64>,
    /// The rest interval gravity is taken over (else the whole record).
    pub rest_s: Option<(f64, f64)>,
}

/// The detected CSV dialect.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DialectReport {
    /// Field delimiter.
    pub delimiter: String,
    /// Decimal mark.
    pub decimal: String,
    /// Encoding.
    pub encoding: String,
    /// Lines skipped before the header.
    pub skip_lines: usize,
    /// Comment prefix.
    pub comment: Option<String>,
    /// Whether the file has a header row.
    pub header: bool,
    /// Whether a units row follows the header.
    pub units_row: bool,
    /// Whether every line ends with the delimiter.
    pub trailing_delimiter: bool,
    /// Why, one sentence per decision.
    pub reasons: Vec<String>,
}

/// One column's guessed role.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColumnReport {
    /// The column's name.
    pub name: String,
    /// Its units-row entry.
    pub unit_row: Option<String>,
    /// `time`, `accel`, `gyro`, `latitude`, `longitude`, `speed`, `other`.
    pub role: String,
    /// The axis (`x`, `y`, `z`, `vertical`) of an accel or gyro column.
    pub axis: Option<String>,
    /// The unit guessed (`m/s2`, `g`, `mg`, or a time unit).
    pub unit: Option<String>,
    /// Mean of the first rows' values (numeric columns).
    pub mean: Option<f64>,
    /// Why.
    pub reason: String,
}

/// The sampling.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SamplingReport {
    /// Data rows used (rows repeating the previous time excluded).
    pub rows: u64,
    /// First to last time (s).
    pub duration_s: f64,
    /// Median rate (Hz).
    pub median_rate_hz: f64,
    /// Root-mean-square deviation of the steps from the median (s).
    pub jitter_rms_s: f64,
    /// Shortest step (s).
    pub min_step_s: f64,
    /// Longest step that is not a gap (s).
    pub max_step_s: f64,
    /// Steps over 3 periods (gaps).
    pub gaps: u64,
    /// Rows dropped because they repeat the previous row's time.
    pub duplicate_times: u64,
    /// Share of rows that repeat the previous row on every sensor column.
    pub repeated_row_share: f64,
    /// The rate the sensor really delivered: the median rate × (1 − the repeated share).
    pub effective_rate_hz: f64,
    /// The record's start (RFC 3339, UTC), when the time says it.
    pub start_utc: Option<String>,
}

/// A three-axis sensor's gravity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorReport {
    /// The sensor's name in the map.
    pub name: String,
    /// Its mass.
    pub mass: String,
    /// Its columns.
    pub columns: Vec<String>,
    /// Its orientation in the map.
    pub orientation: String,
    /// Mean device-frame acceleration (m/s²).
    pub gravity_m_s2: Option<[f64; 3]>,
    /// Its magnitude (g).
    pub gravity_g: Option<f64>,
    /// The device axis nearest to up, and the angle to it (degrees).
    pub nearest_up: Option<(String, f64)>,
    /// The angle between the axis the map takes as up and the measured gravity (degrees).
    pub tilt_deg: Option<f64>,
}

/// Everything [`inspect`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inspection {
    /// The file.
    pub file: PathBuf,
    /// `mapped` (read through a map: given or guessed) or `canonical` (`t_s` + `<mass>_acc_*`).
    pub layout: String,
    /// Whether the map was given or guessed.
    pub map_given: bool,
    /// The CSV dialect (mapped files).
    pub dialect: Option<DialectReport>,
    /// Each column's role.
    pub columns: Vec<ColumnReport>,
    /// The sampling.
    pub sampling: SamplingReport,
    /// Three-axis sensors.
    pub sensors: Vec<SensorReport>,
    /// Data-quality findings.
    pub findings: Vec<FindingReport>,
    /// The map that reads the file (TOML), for `--write-map`.
    pub map_toml: Option<String>,
    /// Notes (what was assumed).
    pub notes: Vec<String>,
}

/// A finding, for reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FindingReport {
    /// `possible_aliasing`, `repeated_samples`, `clipping`, `gravity_missing`, `wrong_axis`.
    pub kind: String,
    /// The column or sensor.
    pub column: Option<String>,
    /// The measured quantity (dB margin, share, magnitude in g, angle).
    pub value: f64,
    /// What it means.
    pub message: String,
}

impl From<&Finding> for FindingReport {
    fn from(f: &Finding) -> Self {
        Self {
            kind: f.kind.as_str().into(),
            column: f.column.clone(),
            value: f.value,
            message: f.message.clone(),
        }
    }
}

/// Reads `path` without solving it (see the module docs).
pub fn inspect(path: &Path, opts: &InspectOptions) -> Result<Inspection, IngestError> {
    let mut notes = Vec::new();
    // The header read once: whether it is the canonical acceleration layout, and its road
    // columns (a road profile is not inspect's to read).
    let detected = opts
        .map
        .is_none()
        .then(|| crate::reader::detect_with_road(path).ok())
        .flatten();
    let canonical = matches!(detected, Some((RecordingKind::Acceleration { .. }, _)));
    let (map, map_given, dialect, columns) = if canonical {
        (None, false, None, Vec::new())
    } else if let Some(map) = &opts.map {
        let head = detect_file(path, Some(map))?;
        let columns = column_reports(path, &head, &map.csv)?;
        (
            Some(map.clone()),
            true,
            Some(dialect_report(&head)),
            columns,
        )
    } else {
        if let Some((_, road)) = &detected
            && !road.is_empty()
        {
            return Err(IngestError::Logger {
                path: path.into(),
                row: None,
                line: None,
                column: None,
                message: format!(
                    "a road profile ({}), not an accelerometer record: `wheelvib simulate` \
                     reads it as it is; `inspect` reads accelerometer records",
                    road.join(", ")
                ),
            });
        }
        if is_parquet(path) {
            return Err(IngestError::Logger {
                path: path.into(),
                row: None,
                line: None,
                column: None,
                message: "a Parquet recording is read by its column names: t_s and \
                          <mass>_acc_m_s2 / <mass>_acc_g (or t_s and road columns)"
                    .into(),
            });
        }
        let head = detect_file(path, None)?;
        let columns = column_reports(path, &head, &Default::default())?;
        let text = guess_map(path, &head, &columns, opts, &mut notes)?;
        let map = RecordingMap::parse(Path::new("(guessed map)"), &text)?;
        (
            Some(Arc::new(map)),
            false,
            Some(dialect_report(&head)),
            columns,
        )
    };
    let read = AccelReadOptions {
        masses: opts.masses.clone(),
        rest_s: opts.rest_s,
        map: map.clone(),
        quality: true,
        ..AccelReadOptions::default()
    };
    let summary = crate::validate_accel(path, &read)?;
    let timing = &summary.source;
    let mut sensors = Vec::new();
    if let Some(m) = &map {
        for s in m.sensors.iter().filter(|s| s.triaxial()) {
            let g = summary
                .sensor_means
                .iter()
                .find(|(n, _)| *n == s.name)
                .map(|(_, v)| *v);
            let up = match &s.orientation {
                Orientation::Axis { up, .. } => Some(*up),
                _ => None,
            };
            let gravity = timing
                .frames
                .iter()
                .find(|f| f.sensor == s.name)
                .and_then(|f| f.gravity_m_s2)
                .or(g);
            sensors.push(SensorReport {
                name: s.name.clone(),
                mass: s.mass.clone(),
                columns: s.columns.clone(),
                orientation: s.orientation.describe(),
                gravity_m_s2: gravity,
                gravity_g: gravity.map(|v| {
                    v.iter().map(|x| x * x).sum::<f64>().sqrt()
                        / wheelvib_wire::STANDARD_GRAVITY_M_S2
                }),
                nearest_up: gravity.map(|v| {
                    let (a, deg) = nearest_up_axis(v);
                    (a.as_str().to_string(), deg)
                }),
                tilt_deg: match (gravity, up) {
                    (Some(v), Some(up)) => Some(tilt_deg(v, up)),
                    (Some(v), None) => Some(nearest_up_axis(v).1),
                    _ => None,
                },
            });
        }
    }
    let start_utc = timing.start_unix_ns.map(format_utc);
    Ok(Inspection {
        file: path.into(),
        layout: if canonical { "canonical" } else { "mapped" }.into(),
        map_given,
        dialect,
        columns,
        sampling: SamplingReport {
            rows: timing.rows,
            duration_s: timing.last_t_s - timing.first_t_s,
            median_rate_hz: timing.median_rate_hz,
            jitter_rms_s: timing.jitter_rms_s,
            min_step_s: timing.min_period_s,
            max_step_s: timing.max_period_s,
            gaps: timing.long_steps,
            duplicate_times: timing.duplicate_times,
            repeated_row_share: summary.repeated_share,
            effective_rate_hz: timing.median_rate_hz * (1.0 - summary.repeated_share),
            start_utc,
        },
        sensors,
        findings: summary.findings.iter().map(FindingReport::from).collect(),
        map_toml: map.as_ref().map(|m| map_to_toml(m)),
        notes,
    })
}

fn is_parquet(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "parquet" | "pq"))
}

fn byte_name(b: u8) -> String {
    match b {
        b'\t' => "tab".into(),
        b' ' => "space".into(),
        b => (b as char).to_string(),
    }
}

fn dialect_report(head: &MappedHeader) -> DialectReport {
    let d = &head.detected.dialect;
    DialectReport {
        delimiter: byte_name(d.delimiter),
        decimal: byte_name(d.decimal),
        encoding: d.encoding.as_str().into(),
        skip_lines: d.skip_lines,
        comment: d.comment.map(byte_name),
        header: d.header,
        units_row: d.units_row,
        trailing_delimiter: d.trailing_delimiter,
        reasons: head.detected.reasons.clone(),
    }
}

/// Statistics of the first rows, and each column's guessed role.
fn column_reports(
    path: &Path,
    head: &MappedHeader,
    _fixed: &crate::logger::DialectOverrides,
) -> Result<Vec<ColumnReport>, IngestError> {
    let file = std::fs::File::open(path).map_err(|source| IngestError::Io {
        path: path.into(),
        source,
    })?;
    let mut csv =
        crate::logger::LoggerCsv::new(std::io::BufReader::new(file), &head.detected.dialect)
            .map_err(|e| logger_err(path, e.to_string()))?;
    let n = head.raw_header.len();
    let decimal = head.detected.dialect.decimal;
    let mut stats: Vec<ColumnStats> = (0..n)
        .map(|_| ColumnStats {
            numeric: true,
            mean: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            first_text: None,
        })
        .collect();
    let mut counts = vec![0u64; n];
    let mut firsts: Vec<Vec<f64>> = vec![Vec::new(); n];
    for _ in 0..SAMPLE_ROWS {
        let Some(rec) = csv
            .read_record()
            .map_err(|e| logger_err(path, e.to_string()))?
        else {
            break;
        };
        for (i, s) in stats.iter_mut().enumerate() {
            let raw = rec.get(i).unwrap_or_default();
            if s.first_text.is_none() {
                s.first_text = Some(String::from_utf8_lossy(raw).trim().to_string());
            }
            match crate::logger::parse_number(raw, decimal) {
                Ok(v) => {
                    counts[i] += 1;
                    s.mean += v;
                    s.min = s.min.min(v);
                    s.max = s.max.max(v);
                    if firsts[i].len() < SAMPLE_ROWS {
                        firsts[i].push(v);
                    }
                }
                Err(_) => s.numeric = false,
            }
        }
    }
    for (s, c) in stats.iter_mut().zip(&counts) {
        if *c > 0 {
            s.mean /= *c as f64;
        } else {
            s.numeric = false;
        }
    }
    let guesses = guess_roles(&head.raw_header, head.units.as_deref(), &stats);
    let mut out = Vec::with_capacity(n);
    for (i, g) in guesses.into_iter().enumerate() {
        let (role, axis, unit) = match &g.role {
            Role::Time => {
                let (unit, why) =
                    time_unit_guess(&head.raw_header[i], head, i, &stats[i], &firsts[i]);
                out.push(ColumnReport {
                    name: head.raw_header[i].clone(),
                    unit_row: head.units.as_ref().and_then(|u| u.get(i).cloned()),
                    role: "time".into(),
                    axis: None,
                    unit,
                    mean: stats[i].numeric.then_some(stats[i].mean),
                    reason: format!("{}; {why}", g.reason),
                });
                continue;
            }
            Role::Accel { axis, unit } => ("accel", Some(axis_name(*axis)), accel_unit(*unit)),
            Role::Gyro { axis } => ("gyro", Some(axis_name(*axis)), None),
            Role::Latitude => ("latitude", None, Some("deg".to_string())),
            Role::Longitude => ("longitude", None, Some("deg".to_string())),
            Role::Speed => ("speed", None, Some("m/s".to_string())),
            Role::Other => ("other", None, None),
        };
        out.push(ColumnReport {
            name: head.raw_header[i].clone(),
            unit_row: head.units.as_ref().and_then(|u| u.get(i).cloned()),
            role: role.into(),
            axis: axis.map(str::to_string),
            unit,
            mean: stats[i].numeric.then_some(stats[i].mean),
            reason: g.reason,
        });
    }
    Ok(out)
}

fn logger_err(path: &Path, message: String) -> IngestError {
    IngestError::Logger {
        path: path.into(),
        row: None,
        line: None,
        column: None,
        message,
    }
}

fn axis_name(a: Axis) -> &'static str {
    match a {
        Axis::X => "x",
        Axis::Y => "y",
        Axis::Z => "z",
        Axis::Vertical => "vertical",
    }
}

fn accel_unit(u: AccelUnitGuess) -> Option<String> {
    match u {
        AccelUnitGuess::MPerS2 => Some("m/s2".into()),
        AccelUnitGuess::G => Some("g".into()),
        AccelUnitGuess::Mg => Some("mg".into()),
        AccelUnitGuess::Unknown => None,
    }
}

/// A time column's unit (and, for text, its format) as `unit` or `unit|format`.
fn time_unit_guess(
    name: &str,
    head: &MappedHeader,
    i: usize,
    stats: &ColumnStats,
    values: &[f64],
) -> (Option<String>, String) {
    if !stats.numeric {
        let sample = stats.first_text.clone().unwrap_or_default();
        return match crate::logger::detect_format(&[sample.as_str()]) {
            Some((unit, f)) => (
                Some(format!("{}|{}", unit.as_str(), f.as_str())),
                format!(
                    "text times like {sample:?}: {} {:?}",
                    unit.as_str(),
                    f.as_str()
                ),
            ),
            None => (
                None,
                format!("text times like {sample:?} in no format known"),
            ),
        };
    }
    let mut steps: Vec<f64> = values.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let median = steps.get(steps.len() / 2).copied().unwrap_or(0.0);
    let first = values.first().copied().unwrap_or(0.0);
    let second = values.get(1).copied().unwrap_or(first);
    let hint = head
        .units
        .as_ref()
        .and_then(|u| u.get(i))
        .map(String::as_str);
    let (unit, why) = crate::logger::guess_numeric_unit(name, hint, first, second, median);
    (Some(unit.as_str().into()), why)
}

fn toml_str(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// The map a guess makes (TOML text).
fn guess_map(
    path: &Path,
    head: &MappedHeader,
    columns: &[ColumnReport],
    opts: &InspectOptions,
    notes: &mut Vec<String>,
) -> Result<String, IngestError> {
    let mut t = String::from("# Recording map written by `wheelvib inspect`: check every line.\n");
    let _ = writeln!(t, "# File: {}\n", path.display());
    t.push_str("[time]\n");
    match columns.iter().find(|c| c.role == "time") {
        Some(c) => {
            let unit = c.unit.clone().ok_or_else(|| {
                logger_err(
                    path,
                    format!(
                        "cannot tell the unit of the time column {:?}: {}",
                        c.name, c.reason
                    ),
                )
            })?;
            let _ = writeln!(t, "column = {}", toml_str(&c.name));
            match unit.split_once('|') {
                Some((u, f)) => {
                    let _ = writeln!(t, "unit = {}\nformat = {}", toml_str(u), toml_str(f));
                }
                None => {
                    let _ = writeln!(t, "unit = {}", toml_str(&unit));
                }
            }
            let _ = writeln!(t, "# {}", c.reason.replace('\n', " "));
        }
        None => match opts.rate_hz {
            Some(r) => {
                let _ = writeln!(t, "rate_hz = {r}");
                notes.push(format!("no time column: {r} Hz as given"));
            }
            None => {
                return Err(logger_err(
                    path,
                    "no time column found: give the logger's rate with --rate-hz HZ (or name \
                     the time column in a map)"
                        .into(),
                ));
            }
        },
    }
    let d = &head.detected.dialect;
    t.push_str("\n[csv]\n");
    let _ = writeln!(t, "delimiter = {}", toml_str(&byte_name(d.delimiter)));
    let _ = writeln!(t, "decimal = {}", toml_str(&byte_name(d.decimal)));
    let _ = writeln!(t, "encoding = {}", toml_str(d.encoding.as_str()));
    let _ = writeln!(t, "skip_lines = {}", d.skip_lines);
    if let Some(c) = d.comment {
        let _ = writeln!(t, "comment = {}", toml_str(&byte_name(c)));
    }
    let _ = writeln!(t, "units_row = {}", d.units_row);
    if !d.header {
        let names: Vec<String> = head.raw_header.iter().map(|n| toml_str(n)).collect();
        let _ = writeln!(t, "header = false\nnames = [{}]", names.join(", "));
    }
    // Accelerometer columns: x, y, z make a three-axis sensor; else the vertical one. A file
    // whose columns say nothing (no header) but hold one or three numeric columns beside
    // the time is taken as one vertical or three axes, its unit from the values.
    let mut guessed: Vec<ColumnReport> = Vec::new();
    if !columns.iter().any(|c| c.role == "accel") {
        let other: Vec<&ColumnReport> = columns
            .iter()
            .filter(|c| c.role == "other" && c.mean.is_some())
            .collect();
        let unit = |m: f64| {
            let m = m.abs();
            if (700.0..1300.0).contains(&m) {
                "mg"
            } else if (0.5..2.0).contains(&m) {
                "g"
            } else {
                "m/s2"
            }
        };
        let axes: &[&str] = match other.len() {
            1 => &["vertical"],
            3 => &["x", "y", "z"],
            _ => &[],
        };
        let z_mean = other.last().and_then(|c| c.mean).unwrap_or(0.0);
        for (c, a) in other.iter().zip(axes) {
            notes.push(format!(
                "column {:?} says nothing of what it holds: taken as acceleration {a} in {} \
                 (from its values)",
                c.name,
                unit(z_mean)
            ));
            guessed.push(ColumnReport {
                role: "accel".into(),
                axis: Some((*a).into()),
                unit: Some(unit(z_mean).into()),
                ..(*c).clone()
            });
        }
    }
    let acc: Vec<&ColumnReport> = columns
        .iter()
        .filter(|c| c.role == "accel")
        .chain(&guessed)
        .collect();
    let axis = |a: &str| acc.iter().find(|c| c.axis.as_deref() == Some(a)).copied();
    let mass = opts.mount.clone().unwrap_or_else(|| "seat".into());
    if opts.mount.is_none() {
        notes.push(
            "the accelerometer is put on the seat (the ISO 2631-1 seat pad): give --mount MASS \
             for another mass"
                .into(),
        );
    }
    let unit_of = |c: &ColumnReport| c.unit.clone().unwrap_or_else(|| "m/s2".into());
    t.push_str("\n[sensors.accel]\n");
    let _ = writeln!(t, "mass = {}", toml_str(&mass));
    match (axis("x"), axis("y"), axis("z")) {
        (Some(x), Some(y), Some(z)) => {
            let _ = writeln!(
                t,
                "columns = [{}, {}, {}]\nunit = {}",
                toml_str(&x.name),
                toml_str(&y.name),
                toml_str(&z.name),
                toml_str(&unit_of(z))
            );
            let orientation = gravity_orientation([x, y, z], &unit_of(z));
            let _ = writeln!(t, "{orientation}");
        }
        _ => {
            let v = axis("vertical")
                .or_else(|| axis("z"))
                .or_else(|| acc.first().copied())
                .ok_or_else(|| {
                    logger_err(
                        path,
                        format!(
                            "no accelerometer column recognised among {}: write a map naming \
                             them ([sensors.<name>] columns = [...])",
                            head.raw_header.join(", ")
                        ),
                    )
                })?;
            let _ = writeln!(
                t,
                "columns = [{}]\nunit = {}",
                toml_str(&v.name),
                toml_str(&unit_of(v))
            );
            notes.push(format!(
                "one accelerometer column ({}): read as vertical, up positive",
                v.name
            ));
        }
    }
    let gps: Vec<(&str, &ColumnReport)> = ["latitude", "longitude", "speed"]
        .iter()
        .filter_map(|r| columns.iter().find(|c| c.role == *r).map(|c| (*r, c)))
        .collect();
    if !gps.is_empty() {
        t.push_str("\n[gps]\n");
        for (role, c) in gps {
            let key = match role {
                "latitude" => "lat",
                "longitude" => "lon",
                _ => "speed",
            };
            let _ = writeln!(t, "{key} = {}", toml_str(&c.name));
        }
    }
    Ok(t)
}

/// `orientation = "gravity"` when the first rows' mean (the columns' statistics, already
/// read for their roles) is near 1 g, else the z axis with a note (gravity removed: the
/// orientation cannot come from it).
fn gravity_orientation(axes: [&ColumnReport; 3], unit: &str) -> String {
    let scale = crate::map::MapUnit::parse(unit).map_or(1.0, |u| u.to_m_s2());
    let g = axes
        .iter()
        .map(|c| c.mean.unwrap_or(0.0) * scale)
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt()
        / wheelvib_wire::STANDARD_GRAVITY_M_S2;
    if (0.85..=1.15).contains(&g) {
        "orientation = \"gravity\"  # the mean acceleration onto +z".into()
    } else {
        format!(
            "orientation = \"z\"  # ASSUMED: the first rows' mean is {g:.3} g, so gravity was \
             probably removed and cannot give the orientation: set the device axis that points up"
        )
    }
}

/// A map as TOML (what `--write-map` writes for a given map: the same settings).
pub fn map_to_toml(m: &RecordingMap) -> String {
    let mut t = String::new();
    t.push_str("[time]\n");
    match &m.time {
        MapTime::Rate { rate_hz } => {
            let _ = writeln!(t, "rate_hz = {rate_hz}");
        }
        MapTime::Column {
            column,
            unit,
            format_text,
            ..
        } => {
            let _ = writeln!(
                t,
                "column = {}\nunit = {}",
                toml_str(column),
                toml_str(unit.as_str())
            );
            if let Some(f) = format_text {
                let _ = writeln!(t, "format = {}", toml_str(f));
            }
        }
    }
    if let Some(s) = &m.start_utc {
        let _ = writeln!(t, "start_utc = {}", toml_str(s));
    }
    let c = &m.csv;
    let mut csv = String::new();
    if let Some(d) = c.delimiter {
        let _ = writeln!(csv, "delimiter = {}", toml_str(&byte_name(d)));
    }
    if let Some(d) = c.decimal {
        let _ = writeln!(csv, "decimal = {}", toml_str(&byte_name(d)));
    }
    if let Some(e) = c.encoding {
        let _ = writeln!(csv, "encoding = {}", toml_str(e.as_str()));
    }
    if let Some(n) = c.skip_lines {
        let _ = writeln!(csv, "skip_lines = {n}");
    }
    if let Some(Some(cm)) = c.comment {
        let _ = writeln!(csv, "comment = {}", toml_str(&byte_name(cm)));
    }
    if let Some(u) = c.units_row {
        let _ = writeln!(csv, "units_row = {u}");
    }
    if let Some(names) = &m.names {
        let names: Vec<String> = names.iter().map(|n| toml_str(n)).collect();
        let _ = writeln!(csv, "header = false\nnames = [{}]", names.join(", "));
    } else if let Some(h) = c.header {
        let _ = writeln!(csv, "header = {h}");
    }
    if !csv.is_empty() {
        let _ = write!(t, "\n[csv]\n{csv}");
    }
    for s in &m.sensors {
        let _ = writeln!(t, "\n[sensors.{}]", s.name);
        let cols: Vec<String> = s.columns.iter().map(|c| toml_str(c)).collect();
        let _ = writeln!(
            t,
            "mass = {}\ncolumns = [{}]\nunit = {}",
            toml_str(&s.mass),
            cols.join(", "),
            toml_str(s.unit.as_str())
        );
        let forward = match &s.orientation {
            Orientation::Vertical => None,
            Orientation::Axis { up, forward } => {
                let _ = writeln!(t, "orientation = {}", toml_str(up.as_str()));
                *forward
            }
            Orientation::Gravity { forward } => {
                t.push_str("orientation = \"gravity\"\n");
                *forward
            }
            Orientation::Matrix(r) => {
                let rows: Vec<String> =
                    r.m.iter()
                        .map(|row| format!("[{}, {}, {}]", row[0], row[1], row[2]))
                        .collect();
                let _ = writeln!(t, "orientation = [{}]", rows.join(", "));
                None
            }
        };
        if let Some(f) = forward {
            let _ = writeln!(t, "forward = {}", toml_str(f.as_str()));
        }
    }
    let gps = m.gps.columns();
    if !gps.is_empty() {
        t.push_str("\n[gps]\n");
        for (k, c) in gps {
            let _ = writeln!(t, "{} = {}", k.trim_start_matches("gps."), toml_str(c));
        }
    }
    t
}

/// RFC 3339 UTC of nanoseconds since the Unix epoch (millisecond precision).
pub fn format_utc(ns: i64) -> String {
    let secs = ns.div_euclid(1_000_000_000);
    let ms = ns.rem_euclid(1_000_000_000) / 1_000_000;
    let days = secs.div_euclid(86_400);
    let sod = secs.rem_euclid(86_400);
    // Civil from days (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{ms:03}Z",
        sod / 3600,
        sod / 60 % 60,
        sod % 60
    )
}

/// Refuses a map written by `--write-map` over an existing file.
pub fn refuse_overwrite(path: &Path) -> Result<(), IngestError> {
    if path.exists() {
        return Err(map_error(
            path,
            "-",
            path.display().to_string(),
            "exists already: inspect does not overwrite a map (remove it first)",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A road profile (CSV or Parquet) is named as one, with the command that reads it,
    /// instead of failing on a guessed map (a CSV's `speed_m_s` taken for a GPS speed).
    #[test]
    fn a_road_profile_is_named_as_one() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("road.csv");
        std::fs::write(&csv, "t_s,road_m,speed_m_s\n0,0,1\n0.001,0.001,1\n").unwrap();
        let pq = dir.path().join("road.parquet");
        let (t, y, v) = ([0.0, 0.001], [0.0, 0.001], [1.0, 1.0]);
        crate::write_columns(&pq, &[("t_s", &t), ("front_m", &y), ("rear_m", &v)]).unwrap();
        for (path, cols) in [(&csv, "road_m"), (&pq, "front_m, rear_m")] {
            let e = inspect(path, &InspectOptions::default())
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("a road profile ({cols})")), "{e}");
            assert!(e.contains("wheelvib simulate"), "{e}");
        }
    }

    #[test]
    fn utc_formats() {
        assert_eq!(format_utc(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(
            format_utc(1_560_871_000_125_000_000),
            "2019-06-18T15:16:40.125Z"
        );
    }
}
