//! Acceleration recordings (CSV and Parquet): accelerometers at masses, resampled onto a
//! uniform grid.
//!
//! # Columns
//! `t_s` (strictly increasing; jittered or irregular spacing is fine), then one column per
//! sensor: `<mass>_acc_m_s2`, or `<mass>_acc_g` (× [`STANDARD_GRAVITY_M_S2`] = 9.80665).
//! Readings are vertical, up positive, and may include gravity and a sensor bias: they are
//! read and passed on as recorded (in m/s²); the stage removes the offset (see
//! [`crate::offset`]). Channel order is the file's column order. Other columns are ignored
//! with a note. Refused, naming file, row and column: a missing, non-numeric or non-finite
//! value, a time that does not increase, road columns next to acceleration columns, a
//! `<x>_acc_*` column whose `x` is not a mass of the model, one mass in g and in m/s², a
//! drive mass without a column, a sampling rate under the caller's minimum.
//!
//! # Passes
//! [`open_accel`] first scans the time column alone ([`scan_timing`]: the median period,
//! the jitter) because the grid must be known before the first value is resampled; then
//! the reader streams chunks of the resampled grid ([`crate::resample`]). [`validate_accel`]
//! reads the whole file that way and returns an [`AccelSummary`]: per channel the record
//! mean of the resampled values and, with `rest_s`, the mean over that interval; the source
//! rate and jitter; the grid and how it was resampled; the gaps. A caller that validated a
//! file opens it again with [`open_accel_timed`] and the summary's timing, skipping the
//! time scan. Memory stays bounded: blocks of rows, the resampler's filter window, a
//! histogram of periods.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use wheelvib_wire::{
    AccelChannel, AccelUnit, ExcitationChunk, Gps, ROAD_COLUMNS, Road, STANDARD_GRAVITY_M_S2,
    parse_acc_column,
};

use crate::IngestError;
use crate::map::{Orientation, RecordingMap, map_error};
use crate::offset::MeanAccumulator;
use crate::quality::{Finding, FindingKind, QualityOptions, QualityScan};
use crate::reader::mapped::SensorFrame;
use crate::reader::{
    Columns, DEFAULT_CHUNK_ROWS, GapInfo, IncreasingTime, READ_CHUNK_ROWS, Source, TimeRule,
    check_header,
};
use crate::resample::{GAP_FACTOR, GridPlan, PeriodHistogram, Resampler};

/// Source rows read per block: a one-pass read's chunk size.
const BLOCK_ROWS: usize = READ_CHUNK_ROWS;

/// The lowest sampling rate the caller accepts, and why (both appear in the error).
#[derive(Debug, Clone, PartialEq)]
pub struct MinRate {
    /// Lowest rate (Hz).
    pub hz: f64,
    /// Why, in words (e.g. "the model's highest natural frequency is 42 Hz").
    pub reason: String,
}

/// Options of the acceleration reader.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelReadOptions {
    /// Grid rows per chunk (at least 2).
    pub chunk_rows: usize,
    /// The model's mass names: every `<mass>_acc_*` column must name one (empty: any).
    pub masses: Vec<String>,
    /// The drive mass, whose column must be present.
    pub drive: Option<String>,
    /// Grid rate (Hz); `None`: the source's median rate.
    pub resample_hz: Option<f64>,
    /// Refuse a source (or grid) rate below this.
    pub min_rate: Option<MinRate>,
    /// A rest interval `(start_s, end_s)` whose mean the summary reports per channel.
    pub rest_s: Option<(f64, f64)>,
    /// A logger's file: read through this recording map.
    pub map: Option<Arc<RecordingMap>>,
    /// Run the data-quality scan ([`crate::quality`]) while reading (the summary's
    /// findings); [`validate_accel`] turns it on.
    pub quality: bool,
}

impl Default for AccelReadOptions {
    fn default() -> Self {
        Self {
            chunk_rows: DEFAULT_CHUNK_ROWS,
            masses: Vec::new(),
            drive: None,
            resample_hz: None,
            min_rate: None,
            rest_s: None,
            map: None,
            quality: false,
        }
    }
}

/// The source's sampling, from its time column alone ([`scan_timing`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SourceTiming {
    /// Data rows.
    pub rows: u64,
    /// First time (s).
    pub first_t_s: f64,
    /// Last time (s).
    pub last_t_s: f64,
    /// Median period (s), to `period_resolution_s`.
    pub median_period_s: f64,
    /// 1 / `median_period_s` (Hz).
    pub median_rate_hz: f64,
    /// Root-mean-square deviation of the periods from the median (s), periods longer
    /// than [`GAP_FACTOR`] × the median left out.
    pub jitter_rms_s: f64,
    /// Shortest period (s).
    pub min_period_s: f64,
    /// Longest period that is not over [`GAP_FACTOR`] × the median (s).
    pub max_period_s: f64,
    /// Periods over [`GAP_FACTOR`] × the median.
    pub long_steps: u64,
    /// Bin width of the period statistics (s): 1 ns unless very many distinct periods
    /// made it coarser.
    pub period_resolution_s: f64,
    /// Rows dropped because they repeat the previous row's time (mapped files).
    pub duplicate_times: u64,
    /// The record's absolute start (ns since the Unix epoch), when its time says it.
    pub start_unix_ns: Option<i64>,
    /// The rotations of mapped three-axis sensors whose orientation comes from gravity.
    pub frames: Vec<SensorFrame>,
}

/// How the grid was made from the source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Resampling {
    /// The source was already uniform at the grid rate (every time within 1e-6 of a
    /// period of its grid point): values passed on unchanged.
    Unchanged,
    /// Linear interpolation (first-order hold) at the same or a higher rate.
    Linear,
    /// Lower rate: linear interpolation onto a grid `factor` times the output rate,
    /// zero-phase windowed-sinc low-pass (`taps` taps, cut-off `cutoff_hz`), every
    /// `factor`-th value kept.
    AntiAliased {
        /// Intermediate grid factor.
        factor: usize,
        /// Cut-off (−6 dB) (Hz).
        cutoff_hz: f64,
        /// Filter length.
        taps: usize,
    },
}

impl std::fmt::Display for Resampling {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Resampling::Unchanged => write!(f, "uniform already, values unchanged"),
            Resampling::Linear => write!(f, "linear interpolation"),
            Resampling::AntiAliased {
                factor,
                cutoff_hz,
                taps,
            } => write!(
                f,
                "anti-aliased: linear interpolation at {factor}x the rate, zero-phase low-pass at {cutoff_hz:.4} Hz ({taps} taps)"
            ),
        }
    }
}

/// One acceleration column.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// The mass.
    pub mass: String,
    /// The column as named in the file.
    pub column: String,
    /// Its unit in the file (values are passed on in m/s²).
    pub unit: AccelUnit,
}

/// Per channel results of a validation pass.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSummary {
    /// The column.
    pub info: ChannelInfo,
    /// Mean of the resampled values over the whole record (m/s²), by
    /// [`MeanAccumulator`] in time order.
    pub mean_m_s2: f64,
    /// Mean over the rest interval (m/s²), when one was given.
    pub rest_mean_m_s2: Option<f64>,
}

/// What [`validate_accel`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelSummary {
    /// The file.
    pub path: PathBuf,
    /// The source's sampling.
    pub source: SourceTiming,
    /// Grid period (s).
    pub dt_s: f64,
    /// How the grid was made.
    pub resampling: Resampling,
    /// Grid samples.
    pub rows: u64,
    /// First grid time (s).
    pub t0_s: f64,
    /// Last grid time (s).
    pub t_end_s: f64,
    /// Channels, in column order.
    pub channels: Vec<ChannelSummary>,
    /// The rest interval, when given.
    pub rest_s: Option<(f64, f64)>,
    /// Grid samples in the rest interval.
    pub rest_samples: u64,
    /// A step longer than this is a gap (s).
    pub gap_threshold_s: f64,
    /// Gaps: nothing interpolated across them; the grid restarts after each.
    pub gaps: Vec<GapInfo>,
    /// Columns present but not used (ignored, with a note).
    pub ignored_columns: Vec<String>,
    /// Data-quality findings (with [`AccelReadOptions::quality`]).
    pub findings: Vec<Finding>,
    /// Share of source rows repeating the previous row on every column (with the scan).
    pub repeated_share: f64,
    /// Mean device-frame acceleration of each mapped three-axis sensor (m/s², over the
    /// rest interval when given), by sensor name (with the scan).
    pub sensor_means: Vec<(String, [f64; 3])>,
}

impl AccelSummary {
    /// A one-line note about ignored columns, if any.
    pub fn ignored_note(&self) -> Option<String> {
        (!self.ignored_columns.is_empty()).then(|| {
            format!(
                "ignoring unknown column(s): {}",
                self.ignored_columns.join(", ")
            )
        })
    }

    /// The channel of `mass`.
    pub fn channel(&self, mass: &str) -> Option<&ChannelSummary> {
        self.channels.iter().find(|c| c.info.mass == mass)
    }
}

/// The acceleration columns of a header, checked against the options.
struct Layout {
    channels: Vec<ChannelInfo>,
    columns: Columns,
    ignored: Vec<String>,
}

fn resolve(path: &Path, header: &[String], opts: &AccelReadOptions) -> Result<Layout, IngestError> {
    check_header(path, header)?;
    let mut channels: Vec<ChannelInfo> = Vec::new();
    let mut ignored = Vec::new();
    for h in header {
        let Some((mass, unit)) = parse_acc_column(h) else {
            if h != "t_s" {
                ignored.push(h.clone());
            }
            continue;
        };
        let base = horizontal_base(mass).unwrap_or(mass);
        if !opts.masses.is_empty() && !opts.masses.iter().any(|m| m == base) {
            return Err(IngestError::UnknownMass {
                path: path.into(),
                column: h.clone(),
                mass: mass.into(),
                known: opts.masses.clone(),
            });
        }
        if let Some(first) = channels.iter().find(|c| c.mass == mass) {
            return Err(IngestError::DuplicateChannel {
                path: path.into(),
                mass: mass.into(),
                first: first.column.clone(),
                second: h.clone(),
            });
        }
        channels.push(ChannelInfo {
            mass: mass.into(),
            column: h.clone(),
            unit,
        });
    }
    if channels.is_empty() {
        let road = header
            .iter()
            .any(|h| ROAD_COLUMNS[..3].contains(&h.as_str()));
        return Err(IngestError::MissingColumn {
            path: path.into(),
            column: if road {
                "<mass>_acc_m_s2 or <mass>_acc_g (this file is a road recording)".into()
            } else {
                "<mass>_acc_m_s2 or <mass>_acc_g".into()
            },
            found: header.to_vec(),
        });
    }
    if let Some(drive) = &opts.drive
        && !channels.iter().any(|c| &c.mass == drive)
    {
        return Err(IngestError::MissingDriveColumn {
            path: path.into(),
            mass: drive.clone(),
            found: header.to_vec(),
        });
    }
    let names: Vec<&str> = channels.iter().map(|c| c.column.as_str()).collect();
    let columns = Columns::find(header, &names);
    Ok(Layout {
        channels,
        columns,
        ignored,
    })
}

/// The mass of a horizontal channel `<mass>_x` / `<mass>_y`.
pub fn horizontal_base(channel: &str) -> Option<&str> {
    channel
        .strip_suffix("_x")
        .or_else(|| channel.strip_suffix("_y"))
}

/// Opens the file's source: through the map when there is one.
fn open_source(
    path: &Path,
    opts: &AccelReadOptions,
    frames: &[SensorFrame],
) -> Result<Source, IngestError> {
    match &opts.map {
        Some(map) => {
            map.check_masses(&opts.masses)?;
            Source::open_mapped(path, map, frames)
        }
        None => Source::open(path),
    }
}

/// The rotation of each `gravity` sensor from the means a scan collected.
fn gravity_frames(
    map: &RecordingMap,
    means: &[Option<([f64; 3], u64)>],
    rest_s: Option<(f64, f64)>,
) -> Result<Vec<SensorFrame>, IngestError> {
    let mut frames = Vec::new();
    for (s, m) in map.sensors.iter().zip(means) {
        let (Orientation::Gravity { forward }, Some((mean, n))) = (&s.orientation, m) else {
            continue;
        };
        let key = format!("sensors.{}.orientation", s.name);
        if *n == 0 {
            return Err(map_error(
                &map.path,
                key,
                "gravity",
                "no sample in the rest interval to take gravity from",
            ));
        }
        let g = STANDARD_GRAVITY_M_S2;
        let mag = mean.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(0.85 * g..=1.15 * g).contains(&mag) {
            let over = match rest_s {
                Some((a, b)) => format!("over the rest interval {a}–{b} s"),
                None => "over the whole record".into(),
            };
            return Err(map_error(
                &map.path,
                key,
                "gravity",
                format!(
                    "the mean acceleration {over} is {:.3} g, far from 1 g: the logger or app \
                     probably removed gravity (or the unit is wrong), so the orientation cannot \
                     come from gravity; declare the device axis that points up instead, e.g. \
                     orientation = \"z\" or \"-z\"",
                    mag / g
                ),
            ));
        }
        let r = crate::quality::gravity_rotation(*mean, *forward).map_err(|e| {
            map_error(
                &map.path,
                format!("sensors.{}.forward", s.name),
                "-",
                e.to_string(),
            )
        })?;
        frames.push(SensorFrame {
            sensor: s.name.clone(),
            chair_from_sensor: r,
            gravity_m_s2: Some(*mean),
        });
    }
    Ok(frames)
}

fn bad_option(name: &'static str, value: String, reason: &'static str) -> IngestError {
    IngestError::BadReadOption {
        name,
        value,
        reason,
    }
}

fn check_options(opts: &AccelReadOptions) -> Result<(), IngestError> {
    if let Some(hz) = opts.resample_hz
        && !(hz.is_finite() && hz > 0.0)
    {
        return Err(bad_option(
            "resample_hz",
            hz.to_string(),
            "must be a positive rate in Hz",
        ));
    }
    if let Some((a, b)) = opts.rest_s
        && !(a.is_finite() && b.is_finite() && a < b)
    {
        return Err(bad_option(
            "rest_s",
            format!("{a}:{b}"),
            "must be START:END in seconds with START < END",
        ));
    }
    if let Some(m) = &opts.min_rate
        && !(m.hz.is_finite() && m.hz >= 0.0)
    {
        return Err(bad_option(
            "min_rate_hz",
            m.hz.to_string(),
            "must be a rate in Hz >= 0",
        ));
    }
    Ok(())
}

/// The time column with its period histogram.
struct ScanTime {
    inner: IncreasingTime,
    hist: PeriodHistogram,
}

impl TimeRule for ScanTime {
    fn rows(&self) -> u64 {
        self.inner.rows
    }

    #[inline]
    fn check(
        &mut self,
        path: &Path,
        row: u64,
        line: Option<u64>,
        t_s: f64,
    ) -> Result<(), IngestError> {
        let prev = self.inner.last_t_s;
        self.inner.check(path, row, line, t_s)?;
        if row > 1 {
            self.hist.push(t_s - prev);
        }
        Ok(())
    }
}

/// Reads the time column of an acceleration recording alone and describes its sampling.
/// Checks the header as [`open_accel`] does, every time value and that time increases.
pub fn scan_timing(path: &Path, opts: &AccelReadOptions) -> Result<SourceTiming, IngestError> {
    check_options(opts)?;
    let mut source = open_source(path, opts, &[])?;
    if let Source::Mapped(m) = &mut source
        && m.needs_gravity()
    {
        m.collect_means(opts.rest_s);
    }
    let layout = resolve(path, source.header(), opts)?;
    let columns = Columns {
        t: layout.columns.t,
        data: Vec::new(),
    };
    let mut time = ScanTime {
        inner: IncreasingTime::default(),
        hist: PeriodHistogram::new(),
    };
    let mut t = Vec::with_capacity(BLOCK_ROWS);
    loop {
        t.clear();
        source.read(path, &columns, BLOCK_ROWS, &mut time, &mut t, &mut [])?;
        if t.is_empty() {
            break;
        }
    }
    match time.inner.rows {
        0 => {
            return Err(IngestError::Empty {
                path: path.into(),
                what: "no data rows",
            });
        }
        1 => {
            return Err(IngestError::TooShort {
                path: path.into(),
                rows: 1,
            });
        }
        _ => {}
    }
    let (duplicate_times, start_unix_ns, frames) = match (&source, &opts.map) {
        (Source::Mapped(m), Some(map)) => (
            m.duplicate_times(),
            m.start_unix_ns(),
            gravity_frames(map, &m.gravity_means(), opts.rest_s)?,
        ),
        _ => (0, None, Vec::new()),
    };
    let median = time.hist.median_s().unwrap_or(f64::NAN);
    // A period under the histogram's resolution rounds to 0: never a zero median.
    let median = median.max(time.hist.resolution_s());
    let (jitter, lo, hi, regular) = time.hist.spread_s(median, GAP_FACTOR * median);
    Ok(SourceTiming {
        rows: time.inner.rows,
        first_t_s: time.inner.first_t_s,
        last_t_s: time.inner.last_t_s,
        median_period_s: median,
        median_rate_hz: 1.0 / median,
        jitter_rms_s: jitter,
        min_period_s: lo,
        max_period_s: hi,
        long_steps: time.hist.count() - regular,
        period_resolution_s: time.hist.resolution_s(),
        duplicate_times,
        start_unix_ns,
        frames,
    })
}

/// Opens an acceleration recording: checks the header and the options, scans the time
/// column ([`scan_timing`]), refuses a rate under `opts.min_rate` or a rest interval
/// outside the record, then returns a reader of the resampled grid.
pub fn open_accel(path: &Path, opts: &AccelReadOptions) -> Result<AccelReader, IngestError> {
    let timing = scan_timing(path, opts)?;
    open_accel_timed(path, opts, &timing)
}

/// [`open_accel`] with the timing of an earlier scan or validation of the same file
/// (e.g. [`AccelSummary::source`]), so the time column is not scanned again.
pub fn open_accel_timed(
    path: &Path,
    opts: &AccelReadOptions,
    timing: &SourceTiming,
) -> Result<AccelReader, IngestError> {
    check_options(opts)?;
    let mut source = open_source(path, opts, &timing.frames)?;
    let mut layout = resolve(path, source.header(), opts)?;
    let period_s = opts
        .resample_hz
        .map_or(timing.median_period_s, |hz| 1.0 / hz);
    if let Some(min) = &opts.min_rate {
        for (what, hz) in [
            ("sampling rate (median)", timing.median_rate_hz),
            ("resampling rate", 1.0 / period_s),
        ] {
            if hz < min.hz {
                return Err(IngestError::RateTooLow {
                    path: path.into(),
                    what,
                    rate_hz: hz,
                    min_hz: min.hz,
                    reason: min.reason.clone(),
                });
            }
        }
    }
    if let Some((a, b)) = opts.rest_s {
        let tol = 0.5 * period_s;
        if a < timing.first_t_s - tol || b > timing.last_t_s + tol {
            return Err(IngestError::RestOutside {
                path: path.into(),
                start_s: a,
                end_s: b,
                first_t_s: timing.first_t_s,
                last_t_s: timing.last_t_s,
            });
        }
    }
    let plan = GridPlan::new(timing.median_period_s, period_s);
    let n = layout.channels.len();
    let quality = if opts.quality {
        match (&mut source, &opts.map) {
            (Source::Mapped(m), Some(map)) => {
                if let Some(scan) = map_quality_scan(map, timing) {
                    m.with_quality(scan);
                }
                None
            }
            _ => QualityScan::new(
                timing.median_rate_hz,
                layout.channels.iter().map(|c| c.mass.clone()).collect(),
            )
            .ok(),
        }
    } else {
        None
    };
    let gps = match &mut source {
        Source::Mapped(m) if m.has_gps() => Some(GpsHold::new(m.has_gps_speed())),
        // A Parquet file's `lat_deg`/`lon_deg` columns (no longer ignored).
        Source::Parquet(p) => p.enable_gps().then(|| {
            layout.ignored.retain(|c| {
                ![
                    wheelvib_wire::GPS_LAT_COLUMN,
                    wheelvib_wire::GPS_LON_COLUMN,
                    wheelvib_wire::GPS_SPEED_COLUMN,
                ]
                .contains(&c.as_str())
            });
            GpsHold::new(p.has_gps_speed())
        }),
        _ => None,
    };
    let scale = layout
        .channels
        .iter()
        .map(|c| match c.unit {
            AccelUnit::MetrePerSecond2 => 1.0,
            AccelUnit::StandardGravity => STANDARD_GRAVITY_M_S2,
        })
        .collect();
    Ok(AccelReader {
        path: path.into(),
        source,
        layout,
        scale,
        timing: timing.clone(),
        resampler: Resampler::new(plan, n),
        time: IncreasingTime::default(),
        chunk_rows: opts.chunk_rows.max(2),
        rest_s: opts.rest_s,
        means: vec![MeanAccumulator::new(); n],
        rest: vec![MeanAccumulator::new(); n],
        rows: 0,
        t0_s: f64::NAN,
        t_end_s: f64::NAN,
        eof: false,
        done: false,
        block_t: Vec::with_capacity(BLOCK_ROWS),
        block: vec![Vec::with_capacity(BLOCK_ROWS); n],
        quality,
        gps,
    })
}

/// The quality scan of a mapped file: every sensor column (device frame, m/s²), its
/// three-axis sensors with their declared up axis.
fn map_quality_scan(map: &RecordingMap, timing: &SourceTiming) -> Option<QualityScan> {
    let mut names = Vec::new();
    for s in &map.sensors {
        for c in &s.columns {
            names.push(format!("{}:{c}", s.name));
        }
    }
    let mut scan = QualityScan::new(timing.median_rate_hz, names).ok()?;
    let mut at = 0;
    for s in &map.sensors {
        if s.triaxial() {
            let up = match &s.orientation {
                Orientation::Axis { up, .. } => Some(*up),
                _ => None,
            };
            scan.add_triaxial(&s.name, [at, at + 1, at + 2], 1.0, up)
                .ok()?;
        }
        at += s.columns.len();
    }
    Some(scan)
}

/// Validates a whole acceleration recording (see the module docs) and summarises it.
/// Refuses a rest interval that holds no grid sample.
pub fn validate_accel(path: &Path, opts: &AccelReadOptions) -> Result<AccelSummary, IngestError> {
    let mut reader = open_accel(
        path,
        &AccelReadOptions {
            chunk_rows: opts.chunk_rows.max(READ_CHUNK_ROWS),
            quality: true,
            ..opts.clone()
        },
    )?;
    for chunk in reader.by_ref() {
        chunk?;
    }
    let summary = reader.summary();
    if let Some((a, b)) = summary.rest_s
        && summary.rest_samples == 0
    {
        return Err(IngestError::RestEmpty {
            path: path.into(),
            start_s: a,
            end_s: b,
        });
    }
    Ok(summary)
}

/// A streaming reader of an acceleration recording: an iterator of chunks of the
/// resampled grid ([`Road::Acceleration`], values in m/s² as recorded).
pub struct AccelReader {
    path: PathBuf,
    source: Source,
    layout: Layout,
    scale: Vec<f64>,
    timing: SourceTiming,
    resampler: Resampler,
    time: IncreasingTime,
    chunk_rows: usize,
    rest_s: Option<(f64, f64)>,
    means: Vec<MeanAccumulator>,
    rest: Vec<MeanAccumulator>,
    rows: u64,
    t0_s: f64,
    t_end_s: f64,
    eof: bool,
    done: bool,
    block_t: Vec<f64>,
    block: Vec<Vec<f64>>,
    quality: Option<QualityScan>,
    gps: Option<GpsHold>,
}

/// A mapped recording's GPS fixes on their way onto the grid: each grid sample gets the
/// last fix at or before its time (NaN before the first fix). Fixes wait here only until
/// the grid passes them (a block of rows at most).
#[derive(Debug)]
struct GpsHold {
    pending: std::collections::VecDeque<(f64, [f64; 3])>,
    current: [f64; 3],
    speed: bool,
}

impl GpsHold {
    /// Grid and source times agree to this (s).
    const TOLERANCE_S: f64 = 1e-9;

    fn new(speed: bool) -> Self {
        Self {
            pending: Default::default(),
            current: [f64::NAN; 3],
            speed,
        }
    }

    /// The positions at the grid times `t_s` (increasing, after any taken before).
    fn take(&mut self, t_s: &[f64]) -> Gps {
        let mut cols = [
            Vec::with_capacity(t_s.len()),
            Vec::with_capacity(t_s.len()),
            Vec::with_capacity(if self.speed { t_s.len() } else { 0 }),
        ];
        for &t in t_s {
            while let Some(&(tf, fix)) = self.pending.front() {
                if tf > t + Self::TOLERANCE_S {
                    break;
                }
                self.current = fix;
                self.pending.pop_front();
            }
            cols[0].push(self.current[0]);
            cols[1].push(self.current[1]);
            if self.speed {
                cols[2].push(self.current[2]);
            }
        }
        let [lat_deg, lon_deg, speed] = cols;
        Gps {
            lat_deg,
            lon_deg,
            speed_m_s: self.speed.then_some(speed),
        }
    }
}

impl std::fmt::Debug for AccelReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AccelReader")
            .field("path", &self.path)
            .field("channels", &self.layout.channels)
            .field("dt_s", &self.dt_s())
            .finish()
    }
}

impl AccelReader {
    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Grid period (s).
    pub fn dt_s(&self) -> f64 {
        self.resampler.plan().period_s
    }

    /// The channels, in column order (the order of every chunk's channels).
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.layout.channels
    }

    /// The source's sampling.
    pub fn timing(&self) -> &SourceTiming {
        &self.timing
    }

    /// Columns present but not used.
    pub fn ignored_columns(&self) -> &[String] {
        &self.layout.ignored
    }

    /// Changes the grid rows per chunk for the chunks still to come (at least 2).
    pub fn set_chunk_rows(&mut self, chunk_rows: usize) {
        self.chunk_rows = chunk_rows.max(2);
    }

    /// How the grid is made from the source.
    pub fn resampling(&self) -> Resampling {
        let plan = self.resampler.plan();
        if plan.factor > 1 {
            Resampling::AntiAliased {
                factor: plan.factor,
                cutoff_hz: plan.cutoff_hz().unwrap_or(f64::NAN),
                taps: plan.taps.len(),
            }
        } else if self.resampler.unchanged() {
            Resampling::Unchanged
        } else {
            Resampling::Linear
        }
    }

    /// Summary of what was read so far (complete once the iterator is exhausted).
    pub fn summary(&self) -> AccelSummary {
        AccelSummary {
            path: self.path.clone(),
            source: self.timing.clone(),
            dt_s: self.dt_s(),
            resampling: self.resampling(),
            rows: self.rows,
            t0_s: self.t0_s,
            t_end_s: self.t_end_s,
            channels: self
                .layout
                .channels
                .iter()
                .zip(self.means.iter().zip(&self.rest))
                .map(|(info, (m, r))| ChannelSummary {
                    info: info.clone(),
                    mean_m_s2: m.mean().unwrap_or(f64::NAN),
                    rest_mean_m_s2: self.rest_s.and(r.mean()),
                })
                .collect(),
            rest_s: self.rest_s,
            rest_samples: self.rest.first().map_or(0, MeanAccumulator::count),
            gap_threshold_s: self.resampler.plan().gap_s,
            gaps: self.resampler.gaps().to_vec(),
            ignored_columns: self.layout.ignored.clone(),
            findings: self.findings(),
            repeated_share: self.scan().map_or(0.0, QualityScan::repeated_share),
            sensor_means: match (&self.source, self.scan()) {
                (Source::Mapped(m), Some(q)) => m
                    .sensor_names()
                    .iter()
                    .filter_map(|n| Some((n.clone(), q.sensor_mean_m_s2(n)?)))
                    .collect(),
                _ => Vec::new(),
            },
        }
    }

    fn scan(&self) -> Option<&QualityScan> {
        match &self.source {
            Source::Mapped(m) => m.quality(),
            _ => self.quality.as_ref(),
        }
    }

    /// The data-quality findings so far (none unless the scan runs).
    pub fn findings(&self) -> Vec<Finding> {
        let scan = self.scan();
        let mut out = scan.map_or_else(Vec::new, |q| q.findings(&QualityOptions::default()));
        if self.timing.duplicate_times > 0 {
            let total = self.timing.rows + self.timing.duplicate_times;
            let share = self.timing.duplicate_times as f64 / total as f64;
            out.push(Finding {
                kind: FindingKind::RepeatedSamples,
                column: None,
                value: share,
                message: format!(
                    "{} of {total} rows ({:.1} %) repeat the previous row's time and were \
                     dropped: the logger re-sent them",
                    self.timing.duplicate_times,
                    100.0 * share
                ),
            });
        }
        out
    }

    /// Reads the next block of source rows into the resampler; false at the end.
    fn fill(&mut self) -> Result<bool, IngestError> {
        self.block_t.clear();
        self.block.iter_mut().for_each(Vec::clear);
        let first_row = self.time.rows + 1;
        self.source.read(
            &self.path,
            &self.layout.columns,
            BLOCK_ROWS,
            &mut self.time,
            &mut self.block_t,
            &mut self.block,
        )?;
        match (&mut self.source, &mut self.gps) {
            (Source::Mapped(m), Some(g)) => g.pending.extend(m.drain_gps()),
            (Source::Parquet(p), Some(g)) => g.pending.extend(p.drain_gps()),
            _ => {}
        }
        if self.block_t.is_empty() {
            return Ok(false);
        }
        let mut x = vec![0.0; self.block.len()];
        for (i, &t) in self.block_t.iter().enumerate() {
            for ((x, col), s) in x.iter_mut().zip(&self.block).zip(&self.scale) {
                *x = col[i] * s;
            }
            if let Some(q) = &mut self.quality {
                // The row has one value per channel, as the scan was built.
                let _ = q.push_row_at(t, &x);
            }
            self.resampler.push(first_row + i as u64, t, &x);
        }
        Ok(true)
    }

    fn emit(&mut self, n: usize) -> ExcitationChunk {
        let (t_s, values) = self.resampler.take(n);
        for (m, v) in self.means.iter_mut().zip(&values) {
            m.push_slice(v);
        }
        if let Some((a, b)) = self.rest_s {
            let lo = t_s.partition_point(|t| *t < a);
            let hi = t_s.partition_point(|t| *t <= b);
            for (r, v) in self.rest.iter_mut().zip(&values) {
                r.push_slice(&v[lo..hi.max(lo)]);
            }
        }
        if self.rows == 0 {
            self.t0_s = t_s.first().copied().unwrap_or(f64::NAN);
        }
        self.rows += t_s.len() as u64;
        self.t_end_s = t_s.last().copied().unwrap_or(self.t_end_s);
        let channels = self
            .layout
            .channels
            .iter()
            .zip(values)
            .map(|(c, acc_m_s2)| AccelChannel {
                mass: c.mass.clone(),
                acc_m_s2,
            })
            .collect();
        let gps = self.gps.as_mut().map(|g| g.take(&t_s));
        ExcitationChunk {
            t_s,
            road: Road::Acceleration { channels },
            gps,
        }
    }
}

impl Iterator for AccelReader {
    type Item = Result<ExcitationChunk, IngestError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        loop {
            if self.resampler.ready() >= self.chunk_rows {
                return Some(Ok(self.emit(self.chunk_rows)));
            }
            if self.eof {
                let n = self.resampler.ready();
                if n == 0 {
                    self.done = true;
                    return None;
                }
                return Some(Ok(self.emit(n)));
            }
            match self.fill() {
                Ok(true) => {}
                Ok(false) => {
                    self.eof = true;
                    self.resampler.finish();
                    if self.time.rows != self.timing.rows {
                        // The file changed since its timing was scanned.
                        self.done = true;
                        return Some(Err(IngestError::Changed {
                            path: self.path.clone(),
                            rows: self.time.rows,
                            expected: self.timing.rows,
                        }));
                    }
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
    }
}
