//! Data-quality findings on a streamed recording: possible aliasing, repeated samples,
//! clipping, missing gravity and a wrong declared up axis.
//!
//! A [`QualityScan`] is fed row by row and keeps bounded state: per column a Welch
//! spectrum ([`Welch`], `O(nfft)`), compensated sums for the means, and the running
//! extremes with their counts; for the record, the previous row. [`QualityScan::findings`]
//! turns that state into [`Finding`]s.

use std::fmt;

use super::orient::{DeviceAxis, STANDARD_GRAVITY_M_S2, nearest_up_axis, tilt_deg};
use super::spectrum::{Welch, default_nfft};

/// The body's band of interest for the peak in the aliasing check, Hz.
pub const BODY_BAND_HZ: (f64, f64) = (0.5, 20.0);

/// Relative amplitude below which a column's variation is taken for rounding noise in the
/// aliasing check.
const ROUNDING_FLOOR: f64 = 1e-9;

/// What a [`Finding`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FindingKind {
    /// The top of the spectrum is not far below the body-band peak: energy above Nyquist
    /// may have folded into the band.
    PossibleAliasing,
    /// Many rows repeat the previous row exactly.
    RepeatedSamples,
    /// Many samples sit at a column's extreme value: the sensor saturated.
    Clipping,
    /// A triaxial sensor's mean magnitude is far from 1 g.
    GravityMissing,
    /// Gravity is far from a triaxial sensor's declared up axis.
    WrongAxis,
}

impl FindingKind {
    /// Stable snake-case name: `possible_aliasing`, `repeated_samples`, `clipping`,
    /// `gravity_missing`, `wrong_axis`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::PossibleAliasing => "possible_aliasing",
            Self::RepeatedSamples => "repeated_samples",
            Self::Clipping => "clipping",
            Self::GravityMissing => "gravity_missing",
            Self::WrongAxis => "wrong_axis",
        }
    }
}

impl FindingKind {
    /// The default threshold of the finding ([`QualityOptions::default`]), in the unit of
    /// [`Finding::value`]: dB margin, share, g, degrees.
    pub fn threshold(self) -> f64 {
        let o = QualityOptions::default();
        match self {
            Self::PossibleAliasing => o.alias_margin_db,
            Self::RepeatedSamples => o.repeated_share,
            Self::Clipping => o.clip_share,
            Self::GravityMissing => o.gravity_band_g.0,
            Self::WrongAxis => o.wrong_axis_deg,
        }
    }
}

impl fmt::Display for FindingKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One data-quality finding.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    /// What it is about.
    pub kind: FindingKind,
    /// The column (aliasing, clipping) or the triaxial sensor's name (gravity, axis);
    /// `None` for the whole record (repeated samples).
    pub column: Option<String>,
    /// The measured quantity: dB margin (aliasing), share of rows 0–1 (repeated samples),
    /// share of samples 0–1 at the extreme (clipping), mean magnitude in m/s² (gravity
    /// missing), angle in degrees (wrong axis).
    pub value: f64,
    /// One or two sentences for a field researcher: what was measured, what it means for
    /// the body's 0.5–20 Hz band, what to do.
    pub message: String,
}

/// Thresholds of [`QualityScan::findings`].
#[derive(Debug, Clone, PartialEq)]
pub struct QualityOptions {
    /// Aliasing fires when the top eighth's mean density is less than this many dB below
    /// the 0.5–20 Hz peak.
    pub alias_margin_db: f64,
    /// Fewest Welch segments for the aliasing check (fewer: no verdict).
    pub alias_min_segments: usize,
    /// Repeated samples fire above this share of rows (0–1).
    pub repeated_share: f64,
    /// Clipping fires above this share of samples at one extreme (0–1) …
    pub clip_share: f64,
    /// … and when at least this many samples sit there (guards short records, where one
    /// maximum sample is already a large share).
    pub clip_min_count: u64,
    /// Gravity is present when the mean magnitude lies in this band, in g.
    pub gravity_band_g: (f64, f64),
    /// Wrong axis fires above this angle between the declared up axis and gravity, degrees.
    pub wrong_axis_deg: f64,
}

impl Default for QualityOptions {
    fn default() -> Self {
        Self {
            alias_margin_db: 20.0,
            alias_min_segments: 2,
            repeated_share: 0.10,
            clip_share: 0.001,
            clip_min_count: 5,
            gravity_band_g: (0.85, 1.15),
            wrong_axis_deg: 30.0,
        }
    }
}

/// Why a scan could not be set up or fed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QualityError {
    /// The sampling rate is not a finite positive number.
    #[error("sampling rate {0} Hz is not a finite positive number")]
    BadRate(f64),
    /// No columns to scan.
    #[error("no acceleration columns to scan")]
    NoColumns,
    /// A row with the wrong number of values.
    #[error("row has {got} values but the scan has {expected} columns")]
    RowWidth {
        /// Columns of the scan.
        expected: usize,
        /// Values in the row.
        got: usize,
    },
    /// A triaxial sensor names a column index that does not exist.
    #[error("sensor {sensor}: column index {index} is out of range ({columns} columns)")]
    ColumnIndex {
        /// Sensor name.
        sensor: String,
        /// Offending index.
        index: usize,
        /// Columns of the scan.
        columns: usize,
    },
    /// A triaxial sensor uses one column twice.
    #[error("sensor {0}: its three columns must be different")]
    RepeatedColumn(String),
    /// Two triaxial sensors with one name.
    #[error("sensor {0} is already defined")]
    DuplicateSensor(String),
    /// A unit factor that is not finite and positive.
    #[error("sensor {sensor}: unit factor {factor} to m/s² is not a finite positive number")]
    BadUnit {
        /// Sensor name.
        sensor: String,
        /// The factor.
        factor: f64,
    },
}

/// Neumaier's compensated sum.
#[derive(Debug, Clone, Copy, Default)]
struct CompensatedSum {
    sum: f64,
    compensation: f64,
}

impl CompensatedSum {
    fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.compensation += (self.sum - t) + x;
        } else {
            self.compensation += (x - t) + self.sum;
        }
        self.sum = t;
    }

    fn total(&self) -> f64 {
        self.sum + self.compensation
    }
}

/// A running mean over finite samples.
#[derive(Debug, Clone, Copy, Default)]
struct MeanAcc {
    sum: CompensatedSum,
    count: u64,
}

impl MeanAcc {
    fn add(&mut self, x: f64) {
        self.sum.add(x);
        self.count += 1;
    }

    fn mean(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum.total() / self.count as f64)
    }
}

/// Running extremes of a column and how many samples sit exactly at each, in runs of two
/// or more consecutive samples (a saturated sensor holds its rail, while a smooth or
/// periodic signal touches its extreme once per peak), and how many sit at the next value
/// inside (a rail piles samples up; a quantised smooth peak spreads them over its top
/// levels about evenly).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClipStats {
    /// Finite samples seen.
    pub samples: u64,
    /// Largest value.
    pub max: f64,
    /// Samples exactly at `max` in runs of two or more.
    pub at_max: u64,
    /// Smallest value.
    pub min: f64,
    /// Samples exactly at `min` in runs of two or more.
    pub at_min: u64,
    /// Samples at the largest value below `max`.
    pub next_below_max: u64,
    /// Samples at the smallest value above `min`.
    pub next_above_min: u64,
    run_max: u64,
    run_min: u64,
    all_max: u64,
    all_min: u64,
    second_max: f64,
    second_min: f64,
}

/// One end of a column's range (the sign makes the minimum a maximum).
struct End<'a> {
    extreme: &'a mut f64,
    at: &'a mut u64,
    run: &'a mut u64,
    all: &'a mut u64,
    second: &'a mut f64,
    at_second: &'a mut u64,
}

impl End<'_> {
    fn add(self, x: f64) {
        if x > *self.extreme {
            *self.second = *self.extreme;
            *self.at_second = *self.all;
            *self.extreme = x;
            *self.at = 0;
            *self.all = 1;
            *self.run = 1;
            return;
        }
        if x == *self.extreme {
            *self.all += 1;
            *self.run += 1;
            *self.at += if *self.run == 2 {
                2
            } else {
                u64::from(*self.run > 2)
            };
            return;
        }
        *self.run = 0;
        if x > *self.second {
            *self.second = x;
            *self.at_second = 1;
        } else if x == *self.second {
            *self.at_second += 1;
        }
    }
}

impl ClipStats {
    fn new() -> Self {
        Self {
            samples: 0,
            max: f64::NEG_INFINITY,
            at_max: 0,
            min: f64::INFINITY,
            at_min: 0,
            next_below_max: 0,
            next_above_min: 0,
            run_max: 0,
            run_min: 0,
            all_max: 0,
            all_min: 0,
            second_max: f64::NEG_INFINITY,
            second_min: f64::NEG_INFINITY,
        }
    }

    fn add(&mut self, x: f64) {
        self.samples += 1;
        End {
            extreme: &mut self.max,
            at: &mut self.at_max,
            run: &mut self.run_max,
            all: &mut self.all_max,
            second: &mut self.second_max,
            at_second: &mut self.next_below_max,
        }
        .add(x);
        let mut neg_min = -self.min;
        End {
            extreme: &mut neg_min,
            at: &mut self.at_min,
            run: &mut self.run_min,
            all: &mut self.all_min,
            second: &mut self.second_min,
            at_second: &mut self.next_above_min,
        }
        .add(-x);
        self.min = -neg_min;
    }

    /// True when the samples at the maximum pile up: more than four times as many as at
    /// the next value below it.
    pub fn piled_at_max(&self) -> bool {
        self.at_max > 4 * self.next_below_max
    }

    /// True when the samples at the minimum pile up (see [`ClipStats::piled_at_max`]).
    pub fn piled_at_min(&self) -> bool {
        self.at_min > 4 * self.next_above_min
    }

    /// Share of samples at the maximum, 0–1 (0 before any sample).
    pub fn share_at_max(&self) -> f64 {
        share(self.at_max, self.samples)
    }

    /// Share of samples at the minimum, 0–1 (0 before any sample).
    pub fn share_at_min(&self) -> f64 {
        share(self.at_min, self.samples)
    }
}

#[derive(Debug, Clone)]
struct Column {
    name: String,
    welch: Welch,
    mean: MeanAcc,
    rest_mean: MeanAcc,
    clip: ClipStats,
    /// Factor to m/s² when the column belongs to a triaxial sensor.
    to_m_s2: Option<f64>,
}

#[derive(Debug, Clone)]
struct Sensor {
    name: String,
    columns: [usize; 3],
    to_m_s2: f64,
    declared_up: Option<DeviceAxis>,
}

/// Streaming data-quality scan of the acceleration columns of one recording.
///
/// Rows are pushed in time order; every value is the raw value of one acceleration
/// column, in any unit (a triaxial sensor's unit factor is given with
/// [`QualityScan::add_triaxial`]). Non-finite values are left out of the means and
/// extremes, and the Welch segment holding one is skipped.
#[derive(Debug, Clone)]
pub struct QualityScan {
    fs_hz: f64,
    columns: Vec<Column>,
    sensors: Vec<Sensor>,
    rest_s: Option<(f64, f64)>,
    rows: u64,
    repeated_rows: u64,
    rest_rows: u64,
    prev: Vec<f64>,
}

impl QualityScan {
    /// A scan of `columns` (their names, in row order) sampled at `fs_hz`.
    pub fn new(fs_hz: f64, columns: Vec<String>) -> Result<Self, QualityError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(QualityError::BadRate(fs_hz));
        }
        if columns.is_empty() {
            return Err(QualityError::NoColumns);
        }
        let nfft = default_nfft(fs_hz);
        let width = columns.len();
        let columns = columns
            .into_iter()
            .map(|name| {
                Welch::new(fs_hz, nfft)
                    .map(|welch| Column {
                        name,
                        welch,
                        mean: MeanAcc::default(),
                        rest_mean: MeanAcc::default(),
                        clip: ClipStats::new(),
                        to_m_s2: None,
                    })
                    .map_err(|_| QualityError::BadRate(fs_hz))
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            fs_hz,
            columns,
            sensors: Vec::new(),
            rest_s: None,
            rows: 0,
            repeated_rows: 0,
            rest_rows: 0,
            prev: Vec::with_capacity(width),
        })
    }

    /// Also averages the rows with time in `[t0_s, t1_s)` (seconds from the first row, or
    /// the times given to [`QualityScan::push_row_at`]); gravity and axis checks then use
    /// that rest mean when it holds samples. An empty or reversed interval holds none.
    pub fn with_rest(mut self, t0_s: f64, t1_s: f64) -> Self {
        self.rest_s = Some((t0_s, t1_s));
        self
    }

    /// Declares a triaxial sensor made of three columns (indices into the row, in sensor
    /// x, y, z order), whose values times `to_m_s2` are m/s², with an optional declared up
    /// axis (checked by `wrong_axis`).
    pub fn add_triaxial(
        &mut self,
        name: impl Into<String>,
        columns: [usize; 3],
        to_m_s2: f64,
        declared_up: Option<DeviceAxis>,
    ) -> Result<(), QualityError> {
        let name = name.into();
        if self.sensors.iter().any(|s| s.name == name) {
            return Err(QualityError::DuplicateSensor(name));
        }
        if let Some(&index) = columns.iter().find(|&&i| i >= self.columns.len()) {
            return Err(QualityError::ColumnIndex {
                sensor: name,
                index,
                columns: self.columns.len(),
            });
        }
        let [i, j, k] = columns;
        if i == j || j == k || i == k {
            return Err(QualityError::RepeatedColumn(name));
        }
        if !(to_m_s2.is_finite() && to_m_s2 > 0.0) {
            return Err(QualityError::BadUnit {
                sensor: name,
                factor: to_m_s2,
            });
        }
        for c in columns {
            self.columns[c].to_m_s2 = Some(to_m_s2);
        }
        self.sensors.push(Sensor {
            name,
            columns,
            to_m_s2,
            declared_up,
        });
        Ok(())
    }

    /// Adds the next row; its time is its index over `fs_hz` (seconds from the first row).
    pub fn push_row(&mut self, values: &[f64]) -> Result<(), QualityError> {
        let t_s = self.rows as f64 / self.fs_hz;
        self.push_row_at(t_s, values)
    }

    /// Adds the next row, taken at `t_s` seconds (used only for the rest interval).
    pub fn push_row_at(&mut self, t_s: f64, values: &[f64]) -> Result<(), QualityError> {
        if values.len() != self.columns.len() {
            return Err(QualityError::RowWidth {
                expected: self.columns.len(),
                got: values.len(),
            });
        }
        if self.rows > 0 && self.prev.as_slice() == values {
            self.repeated_rows += 1;
        }
        self.prev.clear();
        self.prev.extend_from_slice(values);
        self.rows += 1;
        let in_rest = self
            .rest_s
            .is_some_and(|(t0_s, t1_s)| t_s >= t0_s && t_s < t1_s);
        if in_rest {
            self.rest_rows += 1;
        }
        for (col, &x) in self.columns.iter_mut().zip(values) {
            col.welch.push(x);
            if x.is_finite() {
                col.mean.add(x);
                col.clip.add(x);
                if in_rest {
                    col.rest_mean.add(x);
                }
            }
        }
        Ok(())
    }

    /// Sampling rate, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// Column names, in row order.
    pub fn column_names(&self) -> impl Iterator<Item = &str> {
        self.columns.iter().map(|c| c.name.as_str())
    }

    /// Index of the column called `name`.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }

    /// Rows pushed.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Rows equal to their previous row on every column (exact equality).
    pub fn repeated_rows(&self) -> u64 {
        self.repeated_rows
    }

    /// Share of rows that repeat the previous row, 0–1 (the first row never does).
    pub fn repeated_share(&self) -> f64 {
        share(self.repeated_rows, self.rows)
    }

    /// Rate of new (non-repeated) samples, `fs·(1 − repeated share)`, Hz.
    pub fn effective_rate_hz(&self) -> f64 {
        self.fs_hz * (1.0 - self.repeated_share())
    }

    /// Rows inside the rest interval.
    pub fn rest_rows(&self) -> u64 {
        self.rest_rows
    }

    /// Mean of column `col`'s finite values, in its raw unit; `None` without any.
    pub fn mean(&self, col: usize) -> Option<f64> {
        self.columns.get(col).and_then(|c| c.mean.mean())
    }

    /// Mean of column `col` over the rest interval, raw unit; `None` without rest samples.
    pub fn rest_mean(&self, col: usize) -> Option<f64> {
        self.columns.get(col).and_then(|c| c.rest_mean.mean())
    }

    /// Running extremes of column `col`.
    pub fn clip_stats(&self, col: usize) -> Option<ClipStats> {
        self.columns.get(col).map(|c| c.clip)
    }

    /// Welch spectrum of column `col` (raw unit²/Hz).
    pub fn spectrum(&self, col: usize) -> Option<&Welch> {
        self.columns.get(col).map(|c| &c.welch)
    }

    /// How far, in dB, the mean density over the top eighth of the band below Nyquist,
    /// `[7/16·fs, fs/2)`, lies below the peak density in 0.5–20 Hz for column `col`.
    ///
    /// `None` when there is no segment yet, when the top eighth reaches into the body band
    /// (`7/16·fs ≤ 20 Hz`, i.e. `fs ≤ 45.7 Hz`), or when the column holds no power above
    /// rounding (spectral variance below `(1e-9·max|x|)²`, e.g. a constant column; the
    /// FFT's rounding noise is flat and would look like aliasing). `+∞` when the top
    /// eighth holds no power.
    pub fn alias_margin_db(&self, col: usize) -> Option<f64> {
        let c = self.columns.get(col)?;
        let w = &c.welch;
        let (lo_hz, hi_hz) = top_eighth_hz(self.fs_hz);
        if w.segments() == 0 || lo_hz <= BODY_BAND_HZ.1 {
            return None;
        }
        let d = w.density();
        let scale = c.clip.max.abs().max(c.clip.min.abs());
        let variance = d.iter().sum::<f64>() * w.df_hz();
        if variance <= (ROUNDING_FLOOR * scale).powi(2) {
            return None;
        }
        let peak = (0..d.len())
            .filter(|&k| (BODY_BAND_HZ.0..=BODY_BAND_HZ.1).contains(&w.freq_hz(k)))
            .map(|k| d[k])
            .fold(0.0, f64::max);
        let top: Vec<f64> = (0..d.len())
            .filter(|&k| (lo_hz..hi_hz).contains(&w.freq_hz(k)))
            .map(|k| d[k])
            .collect();
        if peak <= 0.0 || top.is_empty() {
            return None;
        }
        let top_mean = top.iter().sum::<f64>() / top.len() as f64;
        Some(10.0 * (peak / top_mean).log10())
    }

    /// Mean acceleration of the named triaxial sensor in m/s², sensor frame: over the rest
    /// interval when it holds samples on all three columns, else over the record.
    pub fn sensor_mean_m_s2(&self, name: &str) -> Option<[f64; 3]> {
        let s = self.sensors.iter().find(|s| s.name == name)?;
        self.sensor_mean(s)
    }

    fn sensor_mean(&self, s: &Sensor) -> Option<[f64; 3]> {
        let pick = |f: &dyn Fn(usize) -> Option<f64>| -> Option<[f64; 3]> {
            let [i, j, k] = s.columns;
            Some([f(i)?, f(j)?, f(k)?].map(|x| x * s.to_m_s2))
        };
        pick(&|c| self.rest_mean(c)).or_else(|| pick(&|c| self.mean(c)))
    }

    /// All findings, in this order: repeated samples (record), then per column in row
    /// order aliasing and clipping, then per triaxial sensor in declaration order gravity
    /// missing or (when gravity is present and an up axis is declared) wrong axis.
    pub fn findings(&self, opts: &QualityOptions) -> Vec<Finding> {
        let mut out = Vec::new();
        if let Some(f) = self.repeated_finding(opts) {
            out.push(f);
        }
        for col in 0..self.columns.len() {
            out.extend(self.aliasing_finding(col, opts));
            out.extend(self.clipping_finding(col, opts));
        }
        for s in &self.sensors {
            out.extend(self.sensor_finding(s, opts));
        }
        out
    }

    fn repeated_finding(&self, opts: &QualityOptions) -> Option<Finding> {
        let value = self.repeated_share();
        if value <= opts.repeated_share {
            return None;
        }
        let eff = self.effective_rate_hz();
        Some(Finding {
            kind: FindingKind::RepeatedSamples,
            column: None,
            value,
            message: format!(
                "{:.1} % of rows repeat the previous row exactly: the logger probably re-sent its last sample, so only about {} Hz of the nominal {} Hz are new data and the steps add false content to the 0.5–20 Hz band. Check the logger's rate setting, or resample from the true sample times.",
                100.0 * value,
                trim(eff, 1),
                trim(self.fs_hz, 1),
            ),
        })
    }

    fn aliasing_finding(&self, col: usize, opts: &QualityOptions) -> Option<Finding> {
        let c = &self.columns[col];
        if c.welch.segments() < opts.alias_min_segments {
            return None;
        }
        let margin_db = self.alias_margin_db(col)?;
        if margin_db >= opts.alias_margin_db {
            return None;
        }
        let (lo_hz, hi_hz) = top_eighth_hz(self.fs_hz);
        Some(Finding {
            kind: FindingKind::PossibleAliasing,
            column: Some(c.name.clone()),
            value: margin_db,
            message: format!(
                "{}: the spectrum's top eighth ({}–{} Hz) is {} its 0.5–20 Hz peak: content above the Nyquist frequency ({} Hz) may have folded into the body's band; record at a higher rate or with the logger's anti-alias filter on.",
                c.name,
                trim(lo_hz, 1),
                trim(hi_hz, 1),
                if margin_db >= 0.0 {
                    format!("only {margin_db:.1} dB below")
                } else {
                    format!("{:.1} dB above", -margin_db)
                },
                trim(hi_hz, 1),
            ),
        })
    }

    fn clipping_finding(&self, col: usize, opts: &QualityOptions) -> Option<Finding> {
        let c = &self.columns[col];
        let st = c.clip;
        if st.samples == 0 || st.max <= st.min {
            return None;
        }
        let fires =
            |count: u64| count >= opts.clip_min_count && share(count, st.samples) > opts.clip_share;
        let sides: Vec<(f64, u64)> = [
            (st.max, st.at_max, st.piled_at_max()),
            (st.min, st.at_min, st.piled_at_min()),
        ]
        .into_iter()
        .filter(|&(_, n, piled)| piled && fires(n))
        .map(|(v, n, _)| (v, n))
        .collect();
        if sides.is_empty() {
            return None;
        }
        let describe = |(v, n): (f64, u64)| {
            format!(
                "{:.1} % of samples sit at {}",
                100.0 * share(n, st.samples),
                self.describe_value(c, v)
            )
        };
        let what = sides
            .iter()
            .map(|&side| describe(side))
            .collect::<Vec<_>>()
            .join(" and ");
        let value = sides
            .iter()
            .map(|&(_, n)| share(n, st.samples))
            .fold(0.0, f64::max);
        Some(Finding {
            kind: FindingKind::Clipping,
            column: Some(c.name.clone()),
            value,
            message: format!(
                "{}: {what}: the sensor saturated; peaks and VDV are underestimated and the flattened tops spread false harmonics over the 0.5–20 Hz band. Use a sensor with a larger range or mount it where the shocks are smaller.",
                c.name
            ),
        })
    }

    /// `+19.6133 m/s² (2 g)` for a column with a known unit, else `+19.6133` in the
    /// column's own unit.
    fn describe_value(&self, c: &Column, raw: f64) -> String {
        match c.to_m_s2 {
            Some(k) => {
                let v = raw * k;
                format!("{v:+.4} m/s² ({} g)", trim(v / STANDARD_GRAVITY_M_S2, 2))
            }
            None => format!("{raw:+.4} (in the column's unit)"),
        }
    }

    fn sensor_finding(&self, s: &Sensor, opts: &QualityOptions) -> Option<Finding> {
        let mean = self.sensor_mean(s)?;
        let mag = mean[0].hypot(mean[1]).hypot(mean[2]);
        let g = mag / STANDARD_GRAVITY_M_S2;
        let (lo_g, hi_g) = opts.gravity_band_g;
        let fallback = match s.declared_up {
            Some(a) => format!("the declared up axis {a} is used instead"),
            None => "declare the up axis so it can be used instead".to_owned(),
        };
        if !(lo_g..=hi_g).contains(&g) {
            let clipped: Vec<&str> = s
                .columns
                .iter()
                .filter(|&&c| self.clipping_finding(c, opts).is_some())
                .map(|&c| self.columns[c].name.as_str())
                .collect();
            let message = if !clipped.is_empty() {
                format!(
                    "{}: the mean acceleration is {mag:.2} m/s² ({g:.2} g) instead of about 9.81, but {} clipped, which biases the mean: orientation cannot come from gravity, so {fallback}. Fix the saturation first (see the clipping finding); the 0.5–20 Hz levels of this record are unreliable.",
                    s.name,
                    clipped.join(", ")
                )
            } else if g < lo_g {
                format!(
                    "{}: the mean acceleration is only {mag:.2} m/s² ({g:.2} g) instead of about 9.81: the app probably removed gravity, so orientation cannot come from gravity and {fallback}. The 0.5–20 Hz analysis is unaffected as long as that axis is right; export the raw (gravity-included) signal if the app allows it.",
                    s.name
                )
            } else {
                format!(
                    "{}: the mean acceleration is {mag:.2} m/s² ({g:.2} g), far above 1 g: the unit factor is probably wrong (values in m/s² declared as g?), so every level in the 0.5–20 Hz band is off by the same factor and orientation cannot come from gravity; check the unit, meanwhile {fallback}.",
                    s.name
                )
            };
            return Some(Finding {
                kind: FindingKind::GravityMissing,
                column: Some(s.name.clone()),
                value: mag,
                message,
            });
        }
        let declared = s.declared_up?;
        let angle_deg = tilt_deg(mean, declared);
        if angle_deg.is_nan() || angle_deg <= opts.wrong_axis_deg {
            return None;
        }
        let (nearest, nearest_deg) = nearest_up_axis(mean);
        Some(Finding {
            kind: FindingKind::WrongAxis,
            column: Some(s.name.clone()),
            value: angle_deg,
            message: format!(
                "{}: gravity points {angle_deg:.0}° away from the declared up axis {declared}; the device axis nearest to up is {nearest} ({nearest_deg:.0}° off). With the declared axis the vertical 0.5–20 Hz vibration would be mixed into the horizontal ones: declare up as {nearest}, or let the orientation come from gravity.",
                s.name
            ),
        })
    }
}

/// `[7/16·fs, fs/2]`, Hz.
fn top_eighth_hz(fs_hz: f64) -> (f64, f64) {
    let nyquist_hz = fs_hz / 2.0;
    (7.0 / 8.0 * nyquist_hz, nyquist_hz)
}

fn share(count: u64, total: u64) -> f64 {
    if total == 0 {
        0.0
    } else {
        count as f64 / total as f64
    }
}

/// `x` with at most `decimals` decimals, trailing zeros dropped (`2`, `43.8`, `0.25`).
fn trim(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const G: f64 = STANDARD_GRAVITY_M_S2;

    use crate::quality::test_rng::Rng;

    fn names(n: usize) -> Vec<String> {
        ["x", "y", "z", "w"][..n]
            .iter()
            .map(|s| format!("seat_{s}"))
            .collect()
    }

    fn scan_1col(fs_hz: f64, xs: &[f64]) -> QualityScan {
        let mut q = QualityScan::new(fs_hz, names(1)).unwrap();
        for &x in xs {
            q.push_row(&[x]).unwrap();
        }
        q
    }

    fn kinds(f: &[Finding]) -> Vec<FindingKind> {
        f.iter().map(|f| f.kind).collect()
    }

    /// Hamming-windowed sinc low-pass, `taps` odd, cut-off `fc_hz` at `fs_hz`, unit DC gain.
    fn lowpass(taps: usize, fc_hz: f64, fs_hz: f64) -> Vec<f64> {
        let mid = (taps / 2) as f64;
        let wc = 2.0 * fc_hz / fs_hz;
        let mut h: Vec<f64> = (0..taps)
            .map(|i| {
                let t = i as f64 - mid;
                let sinc = if t == 0.0 {
                    wc
                } else {
                    (PI * wc * t).sin() / (PI * t)
                };
                let win = 0.54 - 0.46 * (2.0 * PI * i as f64 / (taps - 1) as f64).cos();
                sinc * win
            })
            .collect();
        let dc: f64 = h.iter().sum();
        h.iter_mut().for_each(|x| *x /= dc);
        h
    }

    /// Every `factor`-th sample of `x`, filtered by `h` first when given.
    fn decimate(x: &[f64], factor: usize, h: Option<&[f64]>) -> Vec<f64> {
        match h {
            None => x.iter().step_by(factor).copied().collect(),
            Some(h) => (h.len()..x.len())
                .step_by(factor)
                .map(|end| {
                    x[end - h.len()..end]
                        .iter()
                        .rev()
                        .zip(h)
                        .map(|(a, b)| a * b)
                        .sum()
                })
                .collect(),
        }
    }

    /// 60 s of white noise (±1 m/s²) on a 1 g offset at 1 kHz.
    fn broadband_1khz(seed: u64) -> Vec<f64> {
        let mut rng = Rng(seed);
        (0..60_000).map(|_| G + rng.uniform()).collect()
    }

    #[test]
    fn kind_names() {
        let all = [
            (FindingKind::PossibleAliasing, "possible_aliasing"),
            (FindingKind::RepeatedSamples, "repeated_samples"),
            (FindingKind::Clipping, "clipping"),
            (FindingKind::GravityMissing, "gravity_missing"),
            (FindingKind::WrongAxis, "wrong_axis"),
        ];
        for (k, s) in all {
            assert_eq!(k.as_str(), s);
            assert_eq!(k.to_string(), s);
        }
    }

    #[test]
    fn aliasing_fires_on_undecimated_broadband() {
        let x = decimate(&broadband_1khz(1), 10, None);
        let q = scan_1col(100.0, &x);
        let f = q.findings(&QualityOptions::default());
        assert_eq!(kinds(&f), vec![FindingKind::PossibleAliasing]);
        let margin = q.alias_margin_db(0).unwrap();
        assert!(margin < 10.0, "{margin}");
        assert_eq!(f[0].value, margin);
        assert!(
            f[0].message
                .starts_with("seat_x: the spectrum's top eighth (43.8–50 Hz) is only")
        );
        assert!(f[0].message.contains("Nyquist frequency (50 Hz)"));
    }

    #[test]
    fn aliasing_does_not_fire_after_an_anti_alias_filter() {
        let h = lowpass(1001, 0.4 * 100.0, 1000.0);
        let x = decimate(&broadband_1khz(1), 10, Some(&h));
        let q = scan_1col(100.0, &x);
        let margin = q.alias_margin_db(0).unwrap();
        assert!(margin > 30.0, "{margin}");
        assert!(q.findings(&QualityOptions::default()).is_empty());
    }

    #[test]
    fn aliasing_does_not_fire_on_a_band_limited_sine() {
        let mut rng = Rng(5);
        let x1k: Vec<f64> = (0..60_000)
            .map(|i| G + (2.0 * PI * 2.0 * i as f64 / 1000.0).sin() + 0.05 * rng.uniform())
            .collect();
        let h = lowpass(1001, 40.0, 1000.0);
        let q = scan_1col(100.0, &decimate(&x1k, 10, Some(&h)));
        assert!(q.alias_margin_db(0).unwrap() > 40.0);
        assert!(q.findings(&QualityOptions::default()).is_empty());
    }

    #[test]
    fn aliasing_needs_segments_and_a_rate_above_the_body_band() {
        let q = scan_1col(100.0, &vec![1.0; 100]);
        assert_eq!(q.alias_margin_db(0), None);
        let mut rng = Rng(2);
        let x: Vec<f64> = (0..4000).map(|_| rng.uniform()).collect();
        assert_eq!(scan_1col(40.0, &x).alias_margin_db(0), None);
    }

    #[test]
    fn repeated_rows_fire_with_the_effective_rate() {
        let fs = 200.0;
        let mut q = QualityScan::new(fs, names(3)).unwrap();
        let mut rng = Rng(3);
        let mut row = [0.0; 3];
        for i in 0..10_000 {
            // 3 of every 10 rows re-send the previous one.
            if !matches!(i % 10, 3 | 6 | 9) {
                row = [rng.uniform(), rng.uniform(), G + rng.uniform()];
            }
            q.push_row(&row).unwrap();
        }
        assert_eq!(q.repeated_rows(), 3000);
        assert!((q.repeated_share() - 0.3).abs() < 1e-12);
        assert!((q.effective_rate_hz() - 0.7 * fs).abs() < 1e-9);
        let f = q.findings(&QualityOptions::default());
        let rep: Vec<_> = f
            .iter()
            .filter(|f| f.kind == FindingKind::RepeatedSamples)
            .collect();
        assert_eq!(rep.len(), 1);
        assert_eq!(rep[0].column, None);
        assert!((rep[0].value - 0.3).abs() < 1e-12);
        assert!(rep[0].message.contains("30.0 %"), "{}", rep[0].message);
        assert!(rep[0].message.contains("140 Hz of the nominal 200 Hz"));
    }

    #[test]
    fn few_repeats_do_not_fire() {
        let mut q = QualityScan::new(100.0, names(2)).unwrap();
        let mut rng = Rng(4);
        let mut row = [0.0; 2];
        for i in 0..1000 {
            if i % 20 != 7 {
                row = [rng.uniform(), rng.uniform()];
            }
            q.push_row(&row).unwrap();
        }
        assert_eq!(q.repeated_rows(), 50);
        assert!(
            !kinds(&q.findings(&QualityOptions::default())).contains(&FindingKind::RepeatedSamples)
        );
    }

    fn sine_triaxial(amp_m_s2: f64, clip_m_s2: f64) -> QualityScan {
        let fs = 200.0;
        let mut q = QualityScan::new(fs, names(3)).unwrap();
        q.add_triaxial("seat", [0, 1, 2], 1.0, Some(DeviceAxis::PosZ))
            .unwrap();
        let mut rng = Rng(9);
        for i in 0..12_000 {
            let t = i as f64 / fs;
            let v = G + amp_m_s2 * (2.0 * PI * 2.0 * t).sin() + 0.01 * rng.uniform();
            let row = [
                0.1 * (2.0 * PI * 1.1 * t).sin() + 1e-4 * rng.uniform(),
                0.1 * (2.0 * PI * 1.7 * t).sin() + 1e-4 * rng.uniform(),
                v.clamp(-clip_m_s2, clip_m_s2),
            ];
            q.push_row(&row).unwrap();
        }
        q
    }

    #[test]
    fn single_touches_of_the_extreme_are_not_clipping() {
        // An exactly periodic sine hits its (repeating) maximum once per period: 1 % of
        // the samples, but never twice in a row.
        let mut q = QualityScan::new(200.0, names(1)).unwrap();
        for i in 0..6000 {
            let t = i as f64 / 200.0;
            q.push_row(&[(2.0 * PI * 2.0 * t).sin()]).unwrap();
        }
        let st = q.clip_stats(0).unwrap();
        assert_eq!((st.at_max, st.at_min), (0, 0));
        assert!(!kinds(&q.findings(&QualityOptions::default())).contains(&FindingKind::Clipping));
    }

    #[test]
    fn quantised_smooth_peaks_are_not_clipping() {
        // 0.1·sin at 500 Hz printed to 4 decimals: its peaks hold 0.1000 for several
        // samples in a row, but no more there than at 0.0999.
        let mut q = QualityScan::new(500.0, names(1)).unwrap();
        for i in 0..15_000 {
            let t = i as f64 / 500.0;
            let v = (0.1 * (2.0 * PI * 1.3 * t).sin() * 1e4).round() / 1e4;
            q.push_row(&[v]).unwrap();
        }
        let st = q.clip_stats(0).unwrap();
        assert!(st.at_max > 0 && !st.piled_at_max(), "{st:?}");
        assert!(!kinds(&q.findings(&QualityOptions::default())).contains(&FindingKind::Clipping));
    }

    #[test]
    fn clipping_fires_on_a_clipped_sine() {
        let two_g = 2.0 * G;
        let q = sine_triaxial(3.0 * G, two_g);
        let st = q.clip_stats(2).unwrap();
        assert_eq!(st.max, two_g);
        assert_eq!(st.min, -two_g);
        let all = q.findings(&QualityOptions::default());
        let f: Vec<_> = all
            .iter()
            .filter(|f| f.kind == FindingKind::Clipping)
            .collect();
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].column.as_deref(), Some("seat_z"));
        assert!(f[0].value > 0.1);
        assert!(
            f[0].message.contains("sit at +19.6133 m/s² (2 g)"),
            "{}",
            f[0].message
        );
        // The trough of G + 3G·sin touches −2 g once per period, exactly: no flat run, so
        // that side is not called clipped.
        assert!(
            !f[0].message.contains("-19.6133 m/s² (-2 g)"),
            "{}",
            f[0].message
        );
        assert!(f[0].message.contains("VDV"));
        // The clipped mean is not 1 g, and the gravity finding says why.
        let grav = all
            .iter()
            .find(|f| f.kind == FindingKind::GravityMissing)
            .unwrap();
        assert!(grav.message.contains("seat_z clipped"), "{}", grav.message);
    }

    #[test]
    fn clipping_does_not_fire_on_a_clean_sine_or_a_constant() {
        let q = sine_triaxial(3.0 * G, f64::INFINITY);
        assert_eq!(q.findings(&QualityOptions::default()), vec![]);
        let q = scan_1col(100.0, &vec![G; 1000]);
        let f = q.findings(&QualityOptions::default());
        assert_eq!(kinds(&f), vec![FindingKind::RepeatedSamples]);
    }

    #[test]
    fn clipping_in_a_raw_unit() {
        let xs: Vec<f64> = (0..2000)
            .map(|i| (0.05 * i as f64).sin().clamp(-0.8, 0.8))
            .collect();
        let f = scan_1col(100.0, &xs).findings(&QualityOptions::default());
        let c = f.iter().find(|f| f.kind == FindingKind::Clipping).unwrap();
        assert!(
            c.message.contains("+0.8000 (in the column's unit)"),
            "{}",
            c.message
        );
    }

    fn triaxial(mean: [f64; 3], declared: Option<DeviceAxis>, seed: u64) -> QualityScan {
        let mut q = QualityScan::new(100.0, names(3)).unwrap();
        q.add_triaxial("seat", [0, 1, 2], 1.0, declared).unwrap();
        let mut rng = Rng(seed);
        // Vibration below 10 Hz plus a little white noise: no aliasing, no clipping.
        for i in 0..6000 {
            let t = i as f64 / 100.0;
            let wave = |f: f64, a: f64| a * (2.0 * PI * f * t).sin();
            let row = [
                mean[0] + wave(1.1, 0.3) + 1e-3 * rng.uniform(),
                mean[1] + wave(1.7, 0.3) + 1e-3 * rng.uniform(),
                mean[2] + wave(3.0, 1.0) + 1e-3 * rng.uniform(),
            ];
            q.push_row(&row).unwrap();
        }
        q
    }

    #[test]
    fn gravity_missing_fires_on_a_mean_zero_signal_only() {
        let q = triaxial([0.0; 3], Some(DeviceAxis::PosZ), 1);
        let f = q.findings(&QualityOptions::default());
        assert_eq!(kinds(&f), vec![FindingKind::GravityMissing]);
        assert!(f[0].value < 0.1);
        assert!(f[0].message.contains("removed gravity"));
        assert!(f[0].message.contains("declared up axis +z is used instead"));
        let q = triaxial([0.0, 0.0, G], Some(DeviceAxis::PosZ), 1);
        assert!(q.findings(&QualityOptions::default()).is_empty());
        let m = q.sensor_mean_m_s2("seat").unwrap();
        assert!((m[2] - G).abs() < 0.01);
    }

    #[test]
    fn gravity_far_above_one_g_blames_the_unit() {
        let mut q = QualityScan::new(100.0, names(3)).unwrap();
        q.add_triaxial("seat", [0, 1, 2], G, None).unwrap();
        let mut rng = Rng(6);
        for _ in 0..100 {
            q.push_row(&[0.0, 0.0, G + 1e-3 * rng.uniform()]).unwrap();
        }
        let f = q.findings(&QualityOptions::default());
        assert_eq!(kinds(&f), vec![FindingKind::GravityMissing]);
        assert!(f[0].message.contains("unit factor"));
    }

    #[test]
    fn wrong_axis_fires_when_z_down_is_declared_up() {
        let q = triaxial([0.0, 0.0, -G], Some(DeviceAxis::PosZ), 2);
        let f = q.findings(&QualityOptions::default());
        assert_eq!(kinds(&f), vec![FindingKind::WrongAxis]);
        assert!(f[0].value > 179.0);
        assert!(f[0].message.contains("declared up axis +z"));
        assert!(
            f[0].message.contains("nearest to up is -z"),
            "{}",
            f[0].message
        );
        // Declared correctly, or tilted by less than 30°: nothing.
        let q = triaxial([0.0, 0.0, -G], Some(DeviceAxis::NegZ), 2);
        assert!(q.findings(&QualityOptions::default()).is_empty());
        let t = 20_f64.to_radians();
        let q = triaxial([0.0, G * t.sin(), G * t.cos()], Some(DeviceAxis::PosZ), 2);
        assert!(q.findings(&QualityOptions::default()).is_empty());
    }

    #[test]
    fn rest_interval_mean_is_used_for_gravity() {
        // First 10 s at rest z-up, then the device is tipped over; only the rest counts.
        let mut q = QualityScan::new(100.0, names(3))
            .unwrap()
            .with_rest(0.0, 10.0);
        q.add_triaxial("seat", [0, 1, 2], G, Some(DeviceAxis::PosZ))
            .unwrap();
        let mut rng = Rng(8);
        for i in 0..6000 {
            let t_s = i as f64 / 100.0;
            let up_g = if t_s < 10.0 { 1.0 } else { -1.0 };
            let wave = 0.01 * (2.0 * PI * 1.3 * t_s).sin();
            let mut noise = || 1e-4 * rng.uniform();
            let row = [wave + noise(), wave + noise(), up_g + wave + noise()];
            q.push_row_at(t_s, &row).unwrap();
        }
        assert_eq!(q.rest_rows(), 1000);
        assert!((q.rest_mean(2).unwrap() - 1.0).abs() < 1e-4);
        assert!((q.mean(2).unwrap() - (-4.0 / 6.0)).abs() < 1e-4);
        let m = q.sensor_mean_m_s2("seat").unwrap();
        assert!((m[2] - G).abs() < 1e-3 && m[0].abs() < 1e-3);
        assert!(q.findings(&QualityOptions::default()).is_empty());
        // Without the rest interval the tipped-over part cancels most of gravity.
        let f = QualityScan::findings(
            &{
                let mut q2 = QualityScan::new(100.0, names(3)).unwrap();
                q2.add_triaxial("seat", [0, 1, 2], G, Some(DeviceAxis::PosZ))
                    .unwrap();
                for i in 0..6000 {
                    let up_g = if i < 1000 { 1.0 } else { -1.0 };
                    q2.push_row(&[1e-3 * (i % 7) as f64, 1e-3 * (i % 5) as f64, up_g])
                        .unwrap();
                }
                q2
            },
            &QualityOptions::default(),
        );
        assert!(kinds(&f).contains(&FindingKind::GravityMissing));
    }

    #[test]
    fn compensated_mean_keeps_what_a_naive_sum_loses() {
        let mut acc = MeanAcc::default();
        let mut naive = 0.0;
        let xs = std::iter::once(1e16)
            .chain(std::iter::repeat_n(1.0, 1000))
            .chain(std::iter::once(-1e16));
        for x in xs {
            acc.add(x);
            naive += x;
        }
        assert_eq!(naive, 0.0);
        assert!((acc.mean().unwrap() - 1000.0 / 1002.0).abs() < 1e-15);
    }

    #[test]
    fn setup_and_row_errors() {
        assert_eq!(
            QualityScan::new(0.0, names(1)).unwrap_err(),
            QualityError::BadRate(0.0)
        );
        assert_eq!(
            QualityScan::new(100.0, vec![]).unwrap_err(),
            QualityError::NoColumns
        );
        let mut q = QualityScan::new(100.0, names(3)).unwrap();
        assert!(matches!(
            q.add_triaxial("a", [0, 1, 3], 1.0, None),
            Err(QualityError::ColumnIndex { index: 3, .. })
        ));
        assert!(matches!(
            q.add_triaxial("a", [0, 1, 1], 1.0, None),
            Err(QualityError::RepeatedColumn(_))
        ));
        assert!(matches!(
            q.add_triaxial("a", [0, 1, 2], 0.0, None),
            Err(QualityError::BadUnit { .. })
        ));
        q.add_triaxial("a", [0, 1, 2], 1.0, None).unwrap();
        assert!(matches!(
            q.add_triaxial("a", [0, 1, 2], 1.0, None),
            Err(QualityError::DuplicateSensor(_))
        ));
        assert_eq!(
            q.push_row(&[1.0, 2.0]).unwrap_err(),
            QualityError::RowWidth {
                expected: 3,
                got: 2
            }
        );
        assert_eq!(q.column_index("seat_y"), Some(1));
        assert_eq!(q.column_names().collect::<Vec<_>>(), names(3));
    }

    #[test]
    fn non_finite_values_are_left_out() {
        let mut q = QualityScan::new(100.0, names(1)).unwrap();
        for i in 0..100 {
            let x = if i == 50 { f64::NAN } else { 2.0 };
            q.push_row(&[x]).unwrap();
        }
        assert_eq!(q.mean(0), Some(2.0));
        assert_eq!(q.clip_stats(0).unwrap().samples, 99);
    }

    #[test]
    fn trim_formats() {
        assert_eq!(trim(2.0, 2), "2");
        assert_eq!(trim(43.75, 1), "43.8");
        assert_eq!(trim(140.0, 1), "140");
        assert_eq!(trim(-2.0, 2), "-2");
    }
}
