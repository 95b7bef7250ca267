//! A logger's file read through a [`RecordingMap`]: the logger's dialect, time and
//! columns in, the acceleration layout out.
//!
//! The source presents the canonical header: `t_s`, then per sensor `<mass>_acc_m_s2`
//! (the vertical, up positive, in the chair's frame) and, for a three-axis sensor,
//! `<mass>_x_acc_m_s2` and `<mass>_y_acc_m_s2` (forward and left). Each record is parsed
//! (decimal point or comma), its time converted ([`TimeConverter`]: seconds relative to
//! the first sample for absolute times, so epoch nanoseconds keep their precision), its
//! accelerations scaled to m/s² and rotated by `chair_from_sensor`. A row that repeats the
//! previous row's time exactly is dropped and counted (loggers re-send rows); a time that
//! goes backwards is refused naming the map's time key.
//!
//! While reading it can also accumulate, per three-axis sensor, the mean of the device-
//! frame readings (over a rest interval, or the whole record): the gravity that
//! `orientation = "gravity"` turns onto +z. And it feeds the data-quality scan with the
//! raw readings.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use super::csv::Columns;
use super::time::TimeRule;
use crate::IngestError;
use crate::logger::{
    Detected, Dialect, FieldError, LoggerCsv, TimeConverter, TimeUnit, detect, parse_number,
};
use crate::map::{MapTime, Orientation, RecordingMap, Resolved, map_error};
use crate::offset::MeanAccumulator;
use crate::quality::{QualityScan, Rotation};

/// Bytes of a file's head read to detect its dialect.
pub const DETECT_BYTES: usize = 64 << 10;

/// A sensor's rotation, once known.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    /// The sensor's name in the map.
    pub sensor: String,
    /// `chair_from_sensor`.
    pub chair_from_sensor: Rotation,
    /// Mean device-frame reading the rotation was found from (m/s²), for `gravity`.
    pub gravity_m_s2: Option<[f64; 3]>,
}

/// The detected dialect and header of a mapped file.
#[derive(Debug, Clone, PartialEq)]
pub struct MappedHeader {
    /// The dialect (detected, and what the map fixed).
    pub detected: Detected,
    /// The file's column names (or the map's `[csv] names`).
    pub raw_header: Vec<String>,
    /// The units row, when there is one.
    pub units: Option<Vec<String>>,
}

/// Reads the head of `path` and detects its dialect, applying what the map fixes.
pub fn detect_file(path: &Path, map: Option<&RecordingMap>) -> Result<MappedHeader, IngestError> {
    let overrides = map.map(|m| m.csv.clone()).unwrap_or_default();
    let mut head = Vec::with_capacity(DETECT_BYTES);
    File::open(path)
        .and_then(|f| f.take(DETECT_BYTES as u64).read_to_end(&mut head))
        .map_err(|source| IngestError::Io {
            path: path.into(),
            source,
        })?;
    let detected = detect(&head, &overrides).map_err(|e| IngestError::Logger {
        path: path.into(),
        row: None,
        line: None,
        column: None,
        message: e.to_string(),
    })?;
    let csv = open_csv(path, &detected.dialect)?;
    let mut raw_header = csv.header().to_vec();
    if let Some(names) = map.and_then(|m| m.names.as_ref()) {
        if names.len() != raw_header.len() {
            return Err(map_error(
                map.map_or(Path::new("-"), |m| m.path.as_path()),
                "csv.names",
                names.join(","),
                format!(
                    "{} names for the {} columns of {}",
                    names.len(),
                    raw_header.len(),
                    path.display()
                ),
            ));
        }
        raw_header = names.clone();
    }
    Ok(MappedHeader {
        units: csv.units().map(<[String]>::to_vec),
        detected,
        raw_header,
    })
}

fn open_csv(path: &Path, dialect: &Dialect) -> Result<LoggerCsv<BufReader<File>>, IngestError> {
    let file = File::open(path).map_err(|source| IngestError::Io {
        path: path.into(),
        source,
    })?;
    LoggerCsv::new(BufReader::with_capacity(1 << 16, file), dialect).map_err(|e| {
        IngestError::Logger {
            path: path.into(),
            row: None,
            line: None,
            column: None,
            message: e.to_string(),
        }
    })
}

/// One output column: which sensor and which chair component (0 x, 1 y, 2 z).
#[derive(Debug, Clone, Copy)]
struct OutCol {
    sensor: usize,
    component: usize,
}

struct SensorPlan {
    raw: Vec<usize>,
    scale: f64,
    rotation: Option<Rotation>,
    gravity: bool,
    sums: [MeanAccumulator; 3],
}

/// A logger file read through a map (see the module docs).
pub(crate) struct MappedSource {
    csv: LoggerCsv<BufReader<File>>,
    map_path: PathBuf,
    decimal: u8,
    /// The canonical header.
    pub header: Vec<String>,
    raw_header: Vec<String>,
    time_col: Option<usize>,
    time_unit: Option<TimeUnit>,
    conv: TimeConverter,
    sensors: Vec<SensorPlan>,
    out: Vec<OutCol>,
    raw_rows: u64,
    duplicate_times: u64,
    prev_t_s: f64,
    row_buf: Vec<f64>,
    raw_buf: Vec<f64>,
    rest_s: Option<(f64, f64)>,
    collect_means: bool,
    quality: Option<QualityScan>,
    sensor_names: Vec<String>,
    /// The GPS columns (latitude, longitude, then the speed if mapped).
    gps_cols: Vec<usize>,
    /// The fixes read since the last [`MappedSource::drain_gps`]: time and
    /// `[lat_deg, lon_deg, speed_m_s]` (speed NaN when not mapped).
    gps_fixes: Vec<(f64, [f64; 3])>,
}

/// The canonical channel names of a map's sensors (without the unit suffix): per sensor
/// its mass, and `<mass>_x`, `<mass>_y` for a three-axis one.
pub fn channel_names(map: &RecordingMap) -> Vec<String> {
    let mut out = Vec::new();
    for s in &map.sensors {
        out.push(s.mass.clone());
        if s.triaxial() {
            out.push(format!("{}_x", s.mass));
            out.push(format!("{}_y", s.mass));
        }
    }
    out
}

impl MappedSource {
    /// Opens `path` through `map`; `frames` are the rotations of a scan (a `gravity`
    /// sensor without one is read unrotated: only a scan may do that, and it reads
    /// nothing but means).
    pub fn open(
        path: &Path,
        map: &RecordingMap,
        frames: &[SensorFrame],
    ) -> Result<Self, IngestError> {
        let head = detect_file(path, Some(map))?;
        let resolved: Resolved = map.resolve(path, &head.raw_header)?;
        let csv = open_csv(path, &head.detected.dialect)?;
        let (conv, time_unit) = match &map.time {
            MapTime::Rate { rate_hz } => (
                TimeConverter::fixed_rate(*rate_hz).map_err(|e| {
                    map_error(
                        &map.path,
                        "time.rate_hz",
                        rate_hz.to_string(),
                        e.to_string(),
                    )
                })?,
                None,
            ),
            MapTime::Column { unit, format, .. } => {
                let unit_err = |e: crate::logger::TimeError| {
                    map_error(&map.path, "time.unit", unit.as_str(), e.to_string())
                };
                let mut c = TimeConverter::new(*unit, format.clone()).map_err(unit_err)?;
                if let (Some(start), true) = (&map.start_utc, *unit == TimeUnit::TimeOfDay) {
                    let date_err = || {
                        map_error(
                            &map.path,
                            "time.start_utc",
                            start,
                            "not a date YYYY-MM-DD[T…]",
                        )
                    };
                    let ymd: Vec<&str> = start.get(..10).unwrap_or("").split('-').collect();
                    let (Some(y), Some(m), Some(d)) = (
                        ymd.first().and_then(|v| v.parse::<i32>().ok()),
                        ymd.get(1).and_then(|v| v.parse::<u32>().ok()),
                        ymd.get(2).and_then(|v| v.parse::<u32>().ok()),
                    ) else {
                        return Err(date_err());
                    };
                    c = c.with_date(y, m, d).map_err(|_| date_err())?;
                }
                (c, Some(*unit))
            }
        };
        let mut sensors = Vec::with_capacity(map.sensors.len());
        let mut out = Vec::new();
        let mut header = vec!["t_s".to_string()];
        for (i, (s, raw)) in map.sensors.iter().zip(resolved.sensors).enumerate() {
            let known = frames
                .iter()
                .find(|f| f.sensor == s.name)
                .map(|f| f.chair_from_sensor);
            let (rotation, gravity) = match &s.orientation {
                Orientation::Vertical => (None, false),
                Orientation::Axis { up, forward } => (
                    Some(
                        crate::quality::up_axis_rotation(*up, *forward).map_err(|e| {
                            map_error(
                                &map.path,
                                format!("sensors.{}.orientation", s.name),
                                up.as_str(),
                                e.to_string(),
                            )
                        })?,
                    ),
                    false,
                ),
                Orientation::Matrix(r) => (Some(*r), false),
                Orientation::Gravity { .. } => (known.or_else(|| Some(Rotation::identity())), true),
            };
            header.push(format!("{}_acc_m_s2", s.mass));
            out.push(OutCol {
                sensor: i,
                component: 2,
            });
            if s.triaxial() {
                for (axis, component) in [("x", 0), ("y", 1)] {
                    header.push(format!("{}_{axis}_acc_m_s2", s.mass));
                    out.push(OutCol {
                        sensor: i,
                        component,
                    });
                }
            }
            sensors.push(SensorPlan {
                raw,
                scale: s.unit.to_m_s2(),
                rotation,
                gravity,
                sums: [MeanAccumulator::new(); 3],
            });
        }
        let decimal = head.detected.dialect.decimal;
        Ok(Self {
            csv,
            map_path: map.path.clone(),
            decimal,
            row_buf: vec![0.0; header.len() - 1],
            raw_buf: Vec::new(),
            header,
            raw_header: head.raw_header,
            time_col: resolved.time,
            time_unit,
            conv,
            sensors,
            out,
            raw_rows: 0,
            duplicate_times: 0,
            prev_t_s: f64::NAN,
            rest_s: None,
            collect_means: false,
            quality: None,
            sensor_names: map.sensors.iter().map(|s| s.name.clone()).collect(),
            gps_cols: resolved.gps,
            gps_fixes: Vec::new(),
        })
    }

    /// Makes the reads a time scan that also accumulates the device-frame means of the
    /// `gravity` sensors (over `rest_s` if given): they parse those sensors' axes and
    /// nothing else, whatever columns are asked for (the scan asks for none).
    pub fn collect_means(&mut self, rest_s: Option<(f64, f64)>) {
        self.collect_means = true;
        self.rest_s = rest_s;
    }

    /// Feed `scan` with every sensor column's readings (m/s², device frame).
    pub fn with_quality(&mut self, scan: QualityScan) {
        self.quality = Some(scan);
    }

    /// The quality scan, once read.
    pub fn quality(&self) -> Option<&QualityScan> {
        self.quality.as_ref()
    }

    /// Rows dropped because they repeat the previous row's time.
    pub fn duplicate_times(&self) -> u64 {
        self.duplicate_times
    }

    /// The absolute start of the record, when its time says it (epoch, date-time, or time
    /// of day with `start_utc`): nanoseconds since the Unix epoch.
    pub fn start_unix_ns(&self) -> Option<i64> {
        self.conv.start_unix_ns()
    }

    /// The device-frame means of the three-axis sensors (m/s²), with the samples they hold,
    /// in map order (`None` for other sensors); only the `gravity` ones are accumulated
    /// ([`MappedSource::collect_means`]).
    pub fn gravity_means(&self) -> Vec<Option<([f64; 3], u64)>> {
        self.sensors
            .iter()
            .map(|s| {
                (s.raw.len() == 3).then(|| {
                    (
                        [0, 1, 2].map(|k| s.sums[k].mean().unwrap_or(f64::NAN)),
                        s.sums[0].count(),
                    )
                })
            })
            .collect()
    }

    /// True when the map names GPS columns.
    pub fn has_gps(&self) -> bool {
        !self.gps_cols.is_empty()
    }

    /// True when the map names a GPS speed column.
    pub fn has_gps_speed(&self) -> bool {
        self.gps_cols.len() == 3
    }

    /// The GPS fixes read since the last call, in time order: `(t_s, [lat_deg, lon_deg,
    /// speed_m_s])`. Rows without a fix (an empty cell, or exactly 0, 0 as phone apps write
    /// before the first fix) are not fixes.
    pub fn drain_gps(&mut self) -> std::vec::Drain<'_, (f64, [f64; 3])> {
        self.gps_fixes.drain(..)
    }

    /// The sensors' names, in map order.
    pub fn sensor_names(&self) -> &[String] {
        &self.sensor_names
    }

    /// True when some sensor's rotation comes from gravity.
    pub fn needs_gravity(&self) -> bool {
        self.sensors.iter().any(|s| s.gravity)
    }

    fn logger_err(
        &self,
        path: &Path,
        line: Option<u64>,
        column: usize,
        message: String,
    ) -> IngestError {
        IngestError::Logger {
            path: path.into(),
            row: Some(self.raw_rows),
            line,
            column: self.raw_header.get(column).cloned(),
            message,
        }
    }

    /// Reads up to `n` more rows (see [`super::Source::read`]).
    pub fn read(
        &mut self,
        path: &Path,
        columns: &Columns,
        n: usize,
        time: &mut impl TimeRule,
        t: &mut Vec<f64>,
        data: &mut [Vec<f64>],
    ) -> Result<(), IngestError> {
        let start = t.len();
        // A time scan that takes the gravity means reads nothing else: it parses only the
        // three axes of the `gravity` sensors ([`MappedSource::collect_means`]).
        let means_only = self.collect_means;
        let want_values = !means_only && (!columns.data.is_empty() || self.quality.is_some());
        while t.len() - start < n {
            let rec = match self.csv.read_record() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    return Err(IngestError::Logger {
                        path: path.into(),
                        row: Some(self.raw_rows + 1),
                        line: None,
                        column: None,
                        message: e.to_string(),
                    });
                }
            };
            self.raw_rows += 1;
            let line = Some(rec.line());
            if rec.len() < self.raw_header.len() {
                return Err(IngestError::TruncatedRow {
                    path: path.into(),
                    row: self.raw_rows,
                    line,
                    found: rec.len(),
                    expected: self.raw_header.len(),
                    column: self.raw_header.get(rec.len()).cloned(),
                });
            }
            let field_err = |e: FieldError, column: usize, raw: &[u8]| -> IngestError {
                let name = self.raw_header.get(column).cloned().unwrap_or_default();
                super::number::field_error(e, path, self.raw_rows, line, name, raw)
            };
            let t_field = self
                .time_col
                .map_or(&b""[..], |i| rec.get(i).unwrap_or_default());
            let t_s = match self.conv.push(t_field, self.decimal) {
                Ok(v) => v,
                Err(e) => {
                    let col = self.time_col.unwrap_or(0);
                    return Err(self.logger_err(path, line, col, e.to_string()));
                }
            };
            if t_s == self.prev_t_s {
                self.duplicate_times += 1;
                continue;
            }
            if t_s < self.prev_t_s {
                let (key, value) = match (&self.time_unit, self.time_col) {
                    (Some(u), Some(c)) => (
                        "time.unit",
                        format!(
                            "{} (column `{}`)",
                            u.as_str(),
                            self.raw_header.get(c).cloned().unwrap_or_default()
                        ),
                    ),
                    _ => ("time", "-".to_string()),
                };
                return Err(map_error(
                    &self.map_path,
                    key,
                    value,
                    format!(
                        "makes time run backwards in {}: row {} (line {}) is at {} s, after {} s",
                        path.display(),
                        self.raw_rows,
                        rec.line(),
                        t_s,
                        self.prev_t_s
                    ),
                ));
            }
            if means_only && self.rest_s.is_none_or(|(a, b)| t_s >= a && t_s <= b) {
                for s in self
                    .sensors
                    .iter_mut()
                    .filter(|s| s.gravity && s.raw.len() == 3)
                {
                    for (sum, &c) in s.sums.iter_mut().zip(&s.raw) {
                        let raw = rec.get(c).unwrap_or_default();
                        let v = parse_number(raw, self.decimal)
                            .map_err(|e| field_err(e, c, raw))?
                            * s.scale;
                        sum.push(v);
                    }
                }
            }
            if want_values {
                self.raw_buf.clear();
                for (si, s) in self.sensors.iter_mut().enumerate() {
                    let mut v = [0.0; 3];
                    for (k, &c) in s.raw.iter().enumerate() {
                        let raw = rec.get(c).unwrap_or_default();
                        v[k] = parse_number(raw, self.decimal).map_err(|e| field_err(e, c, raw))?
                            * s.scale;
                    }
                    self.raw_buf.extend_from_slice(&v[..s.raw.len()]);
                    let chair = match (&s.rotation, s.raw.len()) {
                        (Some(r), 3) => r.apply(v),
                        _ => [0.0, 0.0, v[0]],
                    };
                    for (j, o) in self.out.iter().enumerate() {
                        if o.sensor == si {
                            self.row_buf[j] = chair[o.component];
                        }
                    }
                }
                if let Some(q) = &mut self.quality {
                    // The row has one value per sensor column, as the scan was built.
                    let _ = q.push_row_at(t_s, &self.raw_buf);
                }
            }
            if want_values
                && !self.gps_cols.is_empty()
                && let Some(fix) = gps_fix(
                    &GpsRow {
                        cols: &self.gps_cols,
                        decimal: self.decimal,
                        header: &self.raw_header,
                        path,
                        row: self.raw_rows,
                        line,
                    },
                    &rec,
                )?
            {
                self.gps_fixes.push((t_s, fix));
            }
            for (col, &i) in data.iter_mut().zip(&columns.data) {
                col.push(self.row_buf[i - 1]);
            }
            time.check(path, time.rows() + 1, line, t_s)?;
            self.prev_t_s = t_s;
            t.push(t_s);
        }
        Ok(())
    }
}

/// Where a row's GPS cells are, for [`gps_fix`].
struct GpsRow<'a> {
    cols: &'a [usize],
    decimal: u8,
    header: &'a [String],
    path: &'a Path,
    row: u64,
    line: Option<u64>,
}

/// The row's GPS fix, checked: `None` for a row without one (an empty latitude or
/// longitude cell, or exactly 0, 0). Kept out of line: inlined into the row loop it slowed
/// every mapped read, GPS or not, by 10-20 % (`cargo bench -p wheelvib-ingest --bench map`).
#[inline(never)]
fn gps_fix(
    at: &GpsRow<'_>,
    rec: &crate::logger::RecordRef<'_>,
) -> Result<Option<[f64; 3]>, IngestError> {
    let name = |c: usize| at.header.get(c).cloned().unwrap_or_default();
    let mut v = [f64::NAN; 3];
    for (k, &c) in at.cols.iter().enumerate() {
        let raw = rec.get(c).unwrap_or_default();
        if raw.iter().all(u8::is_ascii_whitespace) {
            if k < 2 {
                return Ok(None);
            }
            continue;
        }
        v[k] = parse_number(raw, at.decimal)
            .map_err(|e| super::number::field_error(e, at.path, at.row, at.line, name(c), raw))?;
    }
    if v[0] == 0.0 && v[1] == 0.0 {
        return Ok(None);
    }
    check_fix(&v).map_err(|(k, message)| IngestError::Logger {
        path: at.path.into(),
        row: Some(at.row),
        line: at.line,
        column: Some(name(at.cols[k])),
        message,
    })?;
    Ok(Some(v))
}

/// Checks a fix `[lat_deg, lon_deg, speed_m_s]` (speed NaN when there is none): on a bad
/// value, its index and what is wrong. Every reader of GPS columns (a map's `[gps]`, a
/// Parquet file's `lat_deg`/`lon_deg`) refuses the same values with the same words.
pub(super) fn check_fix(v: &[f64; 3]) -> Result<(), (usize, String)> {
    for (k, limit, what) in [
        (0, 90.0, "a latitude lies in [-90, 90] degrees"),
        (1, 180.0, "a longitude lies in [-180, 180] degrees"),
    ] {
        if v[k].is_nan() || v[k].abs() > limit {
            return Err((k, format!("GPS value {}: {what}", v[k])));
        }
    }
    if v[2] < 0.0 || v[2].is_infinite() {
        return Err((
            2,
            format!("GPS speed {} m/s: a speed is finite and not negative", v[2]),
        ));
    }
    Ok(())
}
