//! Pipeline files (`pipelines/*.toml`): the one place a run's settings enter.
//!
//! Unknown keys are refused everywhere. Relative input paths (`source.file`,
//! `model.params`, the certificates of `[zenoh.tls]`) are resolved against the pipeline
//! file's folder; output paths
//! (`sinks.*`) against the working directory, so a run writes where it is started.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use wheelvib_exposure::AlarmConfig;
use wheelvib_ingest::Speed;
use wheelvib_net::ZenohSettings;
use wheelvib_sink::{Decimation, DecimationMode, ParquetCompression, ParquetOptions, TableSet};

use crate::PipelineError;

/// A whole pipeline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    /// Where excitation comes from.
    pub source: SourceConfig,
    /// The Zenoh session of this process.
    #[serde(default)]
    pub zenoh: ZenohSettings,
    /// Model parameters.
    #[serde(default)]
    pub model: ModelConfig,
    /// Solver settings.
    #[serde(default)]
    pub solver: SolverConfig,
    /// Exposure metrics.
    #[serde(default)]
    pub exposure: ExposureConfig,
    /// `[occupant]`: ISO 2631-5 risk factor and probability (optional).
    #[serde(default)]
    pub occupant: Option<OccupantConfig>,
    /// Alarm thresholds.
    #[serde(default)]
    pub alarms: AlarmConfig,
    /// `[segments]`: automatic rest/shock/ride segments and their thresholds.
    #[serde(default)]
    pub segments: SegmentsSection,
    /// Outputs.
    #[serde(default)]
    pub sinks: SinksConfig,
    /// Exit once every stream seen has ended and every sink has flushed.
    #[serde(default)]
    pub exit_on_eos: bool,
    /// Exit once this many streams have ended (for runs that know how many chairs to
    /// expect: with `exit_on_eos` alone, a stream that ends before another one has started
    /// ends the run).
    #[serde(default)]
    pub expect_streams: Option<usize>,
}

/// Kind of source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    /// A recorded file replayed over the process's own Zenoh session.
    Replay,
    /// Live excitation from other Zenoh nodes.
    Live,
}

/// `[source]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceConfig {
    /// `replay` or `live`.
    pub kind: SourceKind,
    /// Replay: the recording (CSV or Parquet).
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// Replay: trial name (default: the file stem).
    #[serde(default)]
    pub trial: Option<String>,
    /// Replay: chair name (default `0`).
    #[serde(default)]
    pub chair: Option<String>,
    /// Replay: `max` or `0` (as fast as the solver takes it, lossless) or a factor of real
    /// time, as a string (`"max"`, `"2.5"`). A bad value is refused when the file is read.
    #[serde(default = "default_speed", deserialize_with = "de_speed")]
    pub speed: Speed,
    /// Replay: rows per Zenoh sample.
    #[serde(default = "default_chunk_rows")]
    pub chunk_rows: usize,
    /// Live: key expressions to subscribe to (default `wheelvib/*/*/excitation`).
    #[serde(default = "default_key_exprs")]
    pub key_exprs: Vec<String>,
    /// Live: out-of-order chunks held per stream before refusing.
    #[serde(default = "default_reorder")]
    pub reorder_chunks: usize,
    /// Live: recover chunks missed while the route was down from the publisher's cache
    /// (publishers with a cache, e.g. `wheelvib replay`), keeping a hole open for at most
    /// this long (s) of waiting while the publisher is reachable and answering (time spent
    /// working through other data, waiting on a query's answer or cut off from the
    /// publisher does not count; docs/live-streams.md, the give-up rule); the chunks behind
    /// a hole are held meanwhile. 0 = no recovery (holes are gaps).
    #[serde(default = "default_recovery_window_s")]
    pub recovery_window_s: f64,
    /// Live: how long one recovery query waits for the publisher's answer (s); a query
    /// that ends without the missing chunks is sent again while the window lasts.
    #[serde(default = "default_recovery_query_timeout_s")]
    pub recovery_query_timeout_s: f64,
    /// What drives the model: `road` (the default: road columns under the tyres) or a mass
    /// name (`seat`, `suspension`, …) whose measured vertical acceleration
    /// (`<mass>_acc_m_s2` / `<mass>_acc_g`) drives the part of the model it separates from
    /// the road; every other acceleration column is a measured channel.
    #[serde(default)]
    pub drive: Drive,
    /// Acceleration input: remove each channel's mean over this rest interval `[from, to]`
    /// (s, on the recording's time axis) instead of the record's mean. A live stream is held
    /// until `to`; with the record mean it is held until its end.
    #[serde(default)]
    pub rest_s: Option<[f64; 2]>,
    /// Acceleration file (replay): resample onto a uniform grid at this rate (Hz) instead of
    /// the median sampling period.
    #[serde(default)]
    pub resample_hz: Option<f64>,
    /// A logger's file (replay, simulate): read through this recording map (TOML; see
    /// docs/inputs.md). Relative to the working directory.
    #[serde(default)]
    pub map: Option<PathBuf>,
    /// An events file (CSV `start_s,end_s,label` or `start_utc,end_utc,label`, other
    /// columns tags; docs/inputs.md, "Events"): each event is a segment of the recording,
    /// with rows in the `segments` table. Relative to the pipeline file.
    #[serde(default)]
    pub events: Option<PathBuf>,
}

/// `[segments]`: automatic segmentation of each stream into rests, shocks and rides
/// (docs/outputs.md, "segments"). Off unless `detect` names a label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentsSection {
    /// The automatic segments written: any of `rest`, `shock`, `ride` (the detector tiles
    /// the record with all three; rows of the others are not written). Empty: none.
    #[serde(default)]
    pub detect: Vec<String>,
    /// A rest: the 1 s running r.m.s. of the weighted seat acceleration stays below this
    /// (m/s²) ...
    #[serde(default = "default_rest_rms_m_s2")]
    pub rest_rms_m_s2: f64,
    /// ... for at least this long (s).
    #[serde(default = "default_rest_min_s")]
    pub rest_min_s: f64,
    /// A shock: the weighted seat acceleration's magnitude exceeds this (m/s²) ...
    #[serde(default = "default_shock_peak_m_s2")]
    pub shock_peak_m_s2: f64,
    /// ... and its segment reaches this far either side (s).
    #[serde(default = "default_shock_pad_s")]
    pub shock_pad_s: f64,
    /// Distance segments: cut the record each time the chair has travelled this far (m)
    /// along its GPS fixes (label `distance`, tags `from_m`, `to_m`); streams without GPS
    /// get none.
    #[serde(default)]
    pub segment_m: Option<f64>,
}

fn default_rest_rms_m_s2() -> f64 {
    wheelvib_exposure::segment::SegmentSettings::default().rest_rms_m_s2
}
fn default_rest_min_s() -> f64 {
    wheelvib_exposure::segment::SegmentSettings::default().rest_min_s
}
fn default_shock_peak_m_s2() -> f64 {
    wheelvib_exposure::segment::SegmentSettings::default().shock_peak_m_s2
}
fn default_shock_pad_s() -> f64 {
    wheelvib_exposure::segment::SegmentSettings::default().shock_pad_s
}

impl Default for SegmentsSection {
    fn default() -> Self {
        Self {
            detect: Vec::new(),
            rest_rms_m_s2: default_rest_rms_m_s2(),
            rest_min_s: default_rest_min_s(),
            shock_peak_m_s2: default_shock_peak_m_s2(),
            shock_pad_s: default_shock_pad_s(),
            segment_m: None,
        }
    }
}

impl SegmentsSection {
    /// True when no automatic segment is asked for and every threshold is the default
    /// (the run settings then leave the section out).
    pub fn is_off(&self) -> bool {
        *self == Self::default()
    }

    /// The detector's thresholds.
    pub fn settings(&self) -> wheelvib_exposure::segment::SegmentSettings {
        wheelvib_exposure::segment::SegmentSettings {
            rest_rms_m_s2: self.rest_rms_m_s2,
            rest_min_s: self.rest_min_s,
            shock_peak_m_s2: self.shock_peak_m_s2,
            shock_pad_s: self.shock_pad_s,
        }
    }

    /// The labels of `detect`, or why one is not a label.
    pub fn labels(&self) -> Result<Vec<wheelvib_exposure::segment::AutoLabel>, String> {
        use wheelvib_exposure::segment::AutoLabel;
        let mut out = Vec::new();
        for d in &self.detect {
            let label = match d.trim() {
                "rest" => AutoLabel::Rest,
                "shock" => AutoLabel::Shock,
                "ride" => AutoLabel::Ride,
                other => {
                    return Err(format!(
                        "segments.detect: unknown segment kind {other:?} (the kinds are rest, shock, ride)"
                    ));
                }
            };
            if !out.contains(&label) {
                out.push(label);
            }
        }
        Ok(out)
    }

    /// The automatic segmentation asked for (checked by [`PipelineFile::check_settings`]).
    pub fn auto(
        &self,
    ) -> Option<(
        wheelvib_exposure::segment::SegmentSettings,
        Vec<wheelvib_exposure::segment::AutoLabel>,
    )> {
        let labels = self.labels().ok()?;
        (!labels.is_empty()).then(|| (self.settings(), labels))
    }

    fn check(&self) -> Result<(), String> {
        self.labels()?;
        if let Some(m) = self.segment_m
            && !(m.is_finite() && m > 0.0)
        {
            return Err(format!(
                "segments.segment_m must be a positive number of metres, got {m}"
            ));
        }
        self.settings()
            .check()
            .map_err(|e| format!("segments: {e}"))
    }
}

/// What drives the model (`[source] drive`, `--drive`): `road`, or the name of a mass
/// whose measured acceleration drives the part of the model it separates from the road.
/// Written and read as that one string.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Drive {
    /// Road columns under the tyres: the full model.
    #[default]
    Road,
    /// A mass's measured vertical acceleration.
    Mass(String),
}

impl Drive {
    /// The drive mass, `None` for the road.
    pub fn mass(&self) -> Option<&str> {
        match self {
            Drive::Road => None,
            Drive::Mass(m) => Some(m),
        }
    }

    /// True for the road drive.
    pub fn is_road(&self) -> bool {
        matches!(self, Drive::Road)
    }
}

impl std::str::FromStr for Drive {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "road" => Ok(Drive::Road),
            "" => Err("source.drive must be `road` or a mass name".into()),
            m => Ok(Drive::Mass(m.to_string())),
        }
    }
}

impl TryFrom<String> for Drive {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<Drive> for String {
    fn from(d: Drive) -> String {
        d.to_string()
    }
}

impl std::fmt::Display for Drive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.mass().unwrap_or("road"))
    }
}

fn default_speed() -> Speed {
    Speed::Max
}

/// `speed` through [`Speed`]'s own parser, the key named in the error.
fn de_speed<'de, D: Deserializer<'de>>(d: D) -> Result<Speed, D::Error> {
    Speed::deserialize(d).map_err(|e| serde::de::Error::custom(format!("source.speed: {e}")))
}
fn default_chunk_rows() -> usize {
    1000
}
fn default_key_exprs() -> Vec<String> {
    vec!["wheelvib/*/*/excitation".into()]
}
fn default_reorder() -> usize {
    16
}
fn default_recovery_window_s() -> f64 {
    wheelvib_net::recovery::DEFAULT_RECOVERY_WINDOW.as_secs_f64()
}
fn default_recovery_query_timeout_s() -> f64 {
    wheelvib_net::recovery::DEFAULT_QUERY_TIMEOUT.as_secs_f64()
}

/// `[model]`
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// A parameter file (TOML, as `wheelvib model --params`); default: the paper's values.
    #[serde(default)]
    pub params: Option<PathBuf>,
}

/// Initial state of every stream's solver.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialStateConfig {
    /// Static equilibrium on the first road sample (the default of `docs/model.md`).
    #[default]
    Equilibrium,
    /// At rest at zero.
    Rest,
}

/// `[solver]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverConfig {
    /// Window length (s): one `windows` row per window. Does not change the response.
    #[serde(default = "default_window_s")]
    pub window_s: f64,
    /// Initial state.
    #[serde(default)]
    pub initial_state: InitialStateConfig,
}

fn default_window_s() -> f64 {
    1.0
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            window_s: default_window_s(),
            initial_state: InitialStateConfig::default(),
        }
    }
}

/// `[exposure]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExposureConfig {
    /// Masses whose absolute acceleration gets ISO 2631-1 Wk metrics.
    #[serde(default = "default_locations")]
    pub locations: Vec<String>,
    /// Masses whose running VDV and projected A(8) raise alarms (EU 2002/44/EC values
    /// apply at the seat).
    #[serde(default = "default_alarm_locations")]
    pub alarm_locations: Vec<String>,
    /// Fore-aft axis at every location (default Wd, k = 1.4: seated, health).
    #[serde(default = "default_axis_x")]
    pub x: AxisSetting,
    /// Lateral axis (default Wd, k = 1.4).
    #[serde(default = "default_axis_x")]
    pub y: AxisSetting,
    /// Vertical axis (default Wk, k = 1).
    #[serde(default = "default_axis_z")]
    pub z: AxisSetting,
    /// Per location (`[exposure.at.<mass>]`), axes that differ from the ones above.
    #[serde(default)]
    pub at: std::collections::BTreeMap<String, AxesAt>,
    /// One-third-octave spectra of the seat and the measured channels (the `spectra`
    /// table); `false` skips them.
    #[serde(default = "default_true")]
    pub spectra: bool,
}

fn default_true() -> bool {
    true
}

/// One axis's frequency weighting and multiplying factor (`{ weighting = "wd", k = 1.4 }`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSetting {
    /// ISO 2631-1 weighting: `wk`, `wd`, `wc`, `we`, `wf` or `wb`.
    pub weighting: String,
    /// Multiplying factor k (> 0).
    pub k: f64,
}

/// `[exposure.at.<mass>]`: the axes of one location that differ from `[exposure]`'s.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxesAt {
    /// Fore-aft.
    pub x: Option<AxisSetting>,
    /// Lateral.
    pub y: Option<AxisSetting>,
    /// Vertical.
    pub z: Option<AxisSetting>,
}

fn default_axis_x() -> AxisSetting {
    AxisSetting {
        weighting: "wd".into(),
        k: 1.4,
    }
}

fn default_axis_z() -> AxisSetting {
    AxisSetting {
        weighting: "wk".into(),
        k: 1.0,
    }
}

impl AxisSetting {
    /// The weighting and factor, or what is wrong, naming `key`.
    fn resolve(&self, key: &str) -> Result<wheelvib_exposure::AxisWeighting, String> {
        let weighting = self
            .weighting
            .parse::<wheelvib_exposure::Weighting>()
            .map_err(|_| {
                format!(
                    "{key}.weighting = {:?}: unknown weighting (wk, wd, wc, we, wf or wb)",
                    self.weighting
                )
            })?;
        if !(self.k.is_finite() && self.k > 0.0) {
            return Err(format!(
                "{key}.k = {}: a multiplying factor must be a positive number",
                self.k
            ));
        }
        Ok(wheelvib_exposure::AxisWeighting {
            weighting,
            k: self.k,
        })
    }
}

impl ExposureConfig {
    /// The axes at every location, and per location where `[exposure.at]` says so.
    ///
    /// # Errors
    /// The message names the key and the value: an unknown weighting, a k that is not
    /// positive, a location that is no mass of the model.
    pub fn axes(
        &self,
    ) -> Result<
        (
            wheelvib_exposure::AxisFactors,
            Vec<(String, wheelvib_exposure::AxisFactors)>,
        ),
        String,
    > {
        let base = wheelvib_exposure::AxisFactors {
            x: self.x.resolve("exposure.x")?,
            y: self.y.resolve("exposure.y")?,
            z: self.z.resolve("exposure.z")?,
        };
        let mut at = Vec::new();
        for (loc, a) in &self.at {
            if !wheelvib_model::MASS_NAMES.contains(&loc.as_str()) {
                return Err(format!(
                    "exposure.at.{loc}: unknown location {loc:?} (a mass name: {})",
                    wheelvib_model::MASS_NAMES.join(", ")
                ));
            }
            let one = |s: &Option<AxisSetting>, axis: &str, dflt| match s {
                Some(s) => s.resolve(&format!("exposure.at.{loc}.{axis}")),
                None => Ok(dflt),
            };
            at.push((
                loc.clone(),
                wheelvib_exposure::AxisFactors {
                    x: one(&a.x, "x", base.x)?,
                    y: one(&a.y, "y", base.y)?,
                    z: one(&a.z, "z", base.z)?,
                },
            ));
        }
        Ok((base, at))
    }
}

/// `[occupant]`: the exposed person of ISO 2631-5:2018 Annex C.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OccupantConfig {
    /// `male` or `female`: sets mz (0.029 / 0.025 MPa per m/s²) and the strength line's
    /// slope (0.052 / 0.039 MPa a year).
    pub sex: String,
    /// Age at the start of the exposure (years, >= 0).
    pub age_years: f64,
    /// Years of exposure (>= 1).
    pub years: u32,
    /// Exposure days a year (0 < N <= 366).
    #[serde(default = "default_days_per_year")]
    pub days_per_year: f64,
    /// Scale α of the Weibull curve of the probability of injury (with `weibull_beta`);
    /// without them the curve is Table C.1's for the occupant's sex.
    pub weibull_alpha: Option<f64>,
    /// Shape β of that curve.
    pub weibull_beta: Option<f64>,
}

fn default_days_per_year() -> f64 {
    240.0
}

impl OccupantConfig {
    /// The occupant and the injury curve, or what is wrong, naming the key.
    ///
    /// # Errors
    /// A message naming the `[occupant]` key and its value.
    pub fn resolve(
        &self,
    ) -> Result<
        (
            wheelvib_exposure::shock::Occupant,
            wheelvib_exposure::shock::InjuryCurve,
        ),
        String,
    > {
        use wheelvib_exposure::shock::{InjuryCurve, Occupant, Sex};
        let sex = match self.sex.trim().to_ascii_lowercase().as_str() {
            "male" | "m" => Sex::Male,
            "female" | "f" => Sex::Female,
            _ => {
                return Err(format!(
                    "occupant.sex = {:?}: must be \"male\" or \"female\"",
                    self.sex
                ));
            }
        };
        if !(self.age_years.is_finite() && self.age_years >= 0.0) {
            return Err(format!(
                "occupant.age_years = {}: must be a number of years >= 0",
                self.age_years
            ));
        }
        if self.years == 0 {
            return Err("occupant.years = 0: must be at least 1".into());
        }
        let o = Occupant {
            sex,
            age_start_years: self.age_years,
            years: self.years,
            days_per_year: self.days_per_year,
        };
        o.validate().map_err(|e| format!("occupant: {e}"))?;
        let curve = match (self.weibull_alpha, self.weibull_beta) {
            (None, None) => InjuryCurve::table_c1(sex),
            (Some(a), Some(b)) => InjuryCurve::new(a, b)
                .map_err(|e| format!("occupant.weibull_alpha/weibull_beta = {a}/{b}: {e}"))?,
            _ => {
                return Err(
                    "occupant: weibull_alpha and weibull_beta go together (give both or neither)"
                        .into(),
                );
            }
        };
        Ok((o, curve))
    }
}

fn default_alarm_locations() -> Vec<String> {
    vec!["seat".into()]
}

fn default_locations() -> Vec<String> {
    vec!["seat".into(), "head".into(), "pelvis".into()]
}

impl Default for ExposureConfig {
    fn default() -> Self {
        Self {
            locations: default_locations(),
            alarm_locations: default_alarm_locations(),
            x: default_axis_x(),
            y: default_axis_x(),
            z: default_axis_z(),
            at: Default::default(),
            spectra: true,
        }
    }
}

/// What to do when a sink fails.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnErrorConfig {
    /// Stop the run with the sink's error.
    #[default]
    Stop,
    /// Drop the sink, count it, warn, carry on with the others.
    Drop,
}

/// `[sinks]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinksConfig {
    /// Parquet output folder (hive layout); none = no Parquet.
    #[serde(default)]
    pub parquet_dir: Option<PathBuf>,
    /// `.rrd` file; none = no file.
    #[serde(default)]
    pub rrd: Option<PathBuf>,
    /// Live Rerun viewer URL (e.g. `rerun+http://127.0.0.1:9876/proxy`).
    #[serde(default)]
    pub rerun_connect: Option<String>,
    /// Dashboard rate for Rerun scalars (Hz); Parquet is always full rate.
    #[serde(default = "default_decimate")]
    pub rerun_hz: f64,
    /// Publish responses and alarms on Zenoh.
    #[serde(default)]
    pub zenoh_results: bool,
    /// Zenoh results: seconds of data each publisher keeps for subscribers to recover
    /// (as `wheelvib replay --cache-s`; 0 keeps only the last chunk: losses are still
    /// detected, hardly anything recovered).
    #[serde(default = "default_results_cache_s")]
    pub zenoh_results_cache_s: f64,
    /// Zenoh results: at most this many MiB of payloads kept per publisher (as `wheelvib
    /// replay --cache-mib`).
    #[serde(default = "default_results_cache_mib")]
    pub zenoh_results_cache_mib: f64,
    /// Zenoh results: after a stream's end, how long (s) its caches are kept for a
    /// recorder that has not confirmed the end yet (`wheelvib/<trial>/<chair>/recorded`);
    /// a node exiting at the end of its streams waits for those confirmations up to this
    /// long. 0: let go at once.
    #[serde(default = "default_results_linger_s")]
    pub zenoh_results_linger_s: f64,
    /// Sink failure policy.
    #[serde(default)]
    pub on_error: OnErrorConfig,
    /// Live viewer (`rerun_connect`): how long connecting, handing over data, flushing and
    /// closing may each wait before the viewer counts as gone (s); at most 1 s once Ctrl-C
    /// or SIGTERM was received.
    #[serde(default = "default_rerun_timeout_s")]
    pub rerun_timeout_s: f64,
    /// Parquet tables written (default: all four: `response`, `windows`, `alarms`,
    /// `exposure`).
    #[serde(default, serialize_with = "ser_tables", deserialize_with = "de_tables")]
    pub parquet_tables: TableSet,
    /// Page compression of every Parquet table: `none`, `zstd` (level 1), `zstd(N)` or
    /// `lz4`. Default: the response table uncompressed, the others zstd level 1.
    #[serde(default, serialize_with = "ser_parsed", deserialize_with = "de_parsed")]
    pub parquet_compression: Option<ParquetCompression>,
    /// Write the Parquet `response` table at this rate (Hz) instead of every sample.
    #[serde(default)]
    pub parquet_response_hz: Option<f64>,
    /// What a decimated response row holds: `peak` (per bucket, every column's value of
    /// largest magnitude, the default) or `sample` (the bucket's first sample).
    #[serde(default, serialize_with = "ser_mode", deserialize_with = "de_mode")]
    pub parquet_response_decimation: DecimationMode,
}

impl SinksConfig {
    /// The Zenoh results publishers' recovery cache. There is always one: at 0 it keeps
    /// only the last chunk, but the samples are still numbered, so a subscriber still knows
    /// what it missed (nothing is silently missing).
    pub fn results_cache(&self) -> wheelvib_net::CacheOptions {
        wheelvib_net::CacheOptions {
            cache_s: self.zenoh_results_cache_s,
            max_bytes: (self.zenoh_results_cache_mib * 1048576.0) as u64,
            ..wheelvib_net::CacheOptions::default()
        }
    }

    /// The Parquet sink's options: the one place the `[sinks] parquet_*` keys (and the
    /// `simulate` flags that set them) become [`ParquetOptions`].
    pub fn parquet_options(&self) -> ParquetOptions {
        let d = ParquetOptions::default();
        ParquetOptions {
            tables: self.parquet_tables,
            response_compression: self.parquet_compression.unwrap_or(d.response_compression),
            table_compression: self.parquet_compression.unwrap_or(d.table_compression),
            response_decimation: self.parquet_response_hz.map(|hz| Decimation {
                hz,
                mode: self.parquet_response_decimation,
            }),
            ..d
        }
    }
}

fn ser_tables<S: Serializer>(t: &TableSet, s: S) -> Result<S::Ok, S::Error> {
    let names: Vec<&str> = t.iter().map(|t| t.as_str()).collect();
    names.serialize(s)
}

fn de_tables<'de, D: Deserializer<'de>>(d: D) -> Result<TableSet, D::Error> {
    let names = Vec::<String>::deserialize(d)?;
    names.join(",").parse().map_err(serde::de::Error::custom)
}

fn ser_parsed<S: Serializer>(c: &Option<ParquetCompression>, s: S) -> Result<S::Ok, S::Error> {
    c.map(|c| c.label()).serialize(s)
}

fn de_parsed<'de, D: Deserializer<'de>>(d: D) -> Result<Option<ParquetCompression>, D::Error> {
    Option::<String>::deserialize(d)?
        .map(|s| s.parse().map_err(serde::de::Error::custom))
        .transpose()
}

fn ser_mode<S: Serializer>(m: &DecimationMode, s: S) -> Result<S::Ok, S::Error> {
    m.as_str().serialize(s)
}

fn de_mode<'de, D: Deserializer<'de>>(d: D) -> Result<DecimationMode, D::Error> {
    String::deserialize(d)?
        .parse()
        .map_err(serde::de::Error::custom)
}

fn default_decimate() -> f64 {
    100.0
}

fn default_rerun_timeout_s() -> f64 {
    5.0
}

fn default_results_cache_s() -> f64 {
    wheelvib_net::recovery::DEFAULT_CACHE_S
}

fn default_results_linger_s() -> f64 {
    wheelvib_sink::zenoh_sink::DEFAULT_LINGER.as_secs_f64()
}

fn default_results_cache_mib() -> f64 {
    (wheelvib_net::recovery::DEFAULT_CACHE_BYTES >> 20) as f64
}

impl Default for SinksConfig {
    fn default() -> Self {
        Self {
            parquet_dir: None,
            rrd: None,
            rerun_connect: None,
            rerun_hz: default_decimate(),
            zenoh_results: false,
            zenoh_results_cache_s: default_results_cache_s(),
            zenoh_results_cache_mib: default_results_cache_mib(),
            zenoh_results_linger_s: default_results_linger_s(),
            on_error: OnErrorConfig::default(),
            parquet_tables: TableSet::all(),
            parquet_compression: None,
            parquet_response_hz: None,
            parquet_response_decimation: DecimationMode::default(),
            rerun_timeout_s: default_rerun_timeout_s(),
        }
    }
}

impl PipelineFile {
    /// Parses a pipeline file's text. `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, PipelineError> {
        let file: PipelineFile = toml::from_str(text).map_err(|e| PipelineError::Config {
            path: origin.into(),
            message: e.message().to_string(),
        })?;
        file.validate(origin)?;
        Ok(file)
    }

    /// Reads, parses and validates a pipeline file, resolving its relative input paths.
    pub fn load(path: &Path) -> Result<Self, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|e| PipelineError::Config {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let mut file = Self::from_toml_str(&text, &path.display().to_string())?;
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        file.resolve_inputs(base);
        Ok(file)
    }

    /// Applies a metrics file's text (`simulate --metrics`, the Python package's
    /// `metrics=`): the axis keys of `[exposure]` and `[occupant]`. An unknown table or key,
    /// or `exposure.locations` (set otherwise: `locations_hint` says how), is refused with a
    /// message naming it; the values are checked later with the other settings
    /// ([`PipelineFile::check_settings`]).
    ///
    /// # Errors
    /// A message naming the table or key.
    pub fn apply_metrics_toml(&mut self, text: &str, locations_hint: &str) -> Result<(), String> {
        let table: toml::Table = toml::from_str(text).map_err(|e| e.message().to_string())?;
        for (key, value) in table {
            match key.as_str() {
                "exposure" => {
                    if let Some(k) = value.as_table().and_then(|t| {
                        t.keys()
                            .find(|k| *k == "locations" || *k == "alarm_locations")
                    }) {
                        return Err(format!("exposure.{k}: {locations_hint}"));
                    }
                    let e: ExposureConfig = value
                        .try_into()
                        .map_err(|e: toml::de::Error| format!("[exposure]: {}", e.message()))?;
                    self.exposure.x = e.x;
                    self.exposure.y = e.y;
                    self.exposure.z = e.z;
                    self.exposure.at = e.at;
                    self.exposure.spectra = e.spectra;
                }
                "segments" => {
                    let detect = std::mem::take(&mut self.segments.detect);
                    self.segments = value
                        .try_into()
                        .map_err(|e: toml::de::Error| format!("[segments]: {}", e.message()))?;
                    if self.segments.detect.is_empty() {
                        self.segments.detect = detect;
                    }
                }
                "occupant" => {
                    self.occupant =
                        Some(value.try_into().map_err(|e: toml::de::Error| {
                            format!("[occupant]: {}", e.message())
                        })?);
                }
                other => {
                    return Err(format!(
                        "unknown table [{other}] (a metrics file holds [exposure], [occupant] and [segments])"
                    ));
                }
            }
        }
        Ok(())
    }

    /// Makes relative input paths relative to `base`.
    pub fn resolve_inputs(&mut self, base: &Path) {
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        if let Some(p) = self.source.file.as_mut() {
            fix(p);
        }
        if let Some(p) = self.model.params.as_mut() {
            fix(p);
        }
        if let Some(p) = self.source.events.as_mut() {
            fix(p);
        }
        if let Some(tls) = self.zenoh.tls.as_mut() {
            tls.resolve(base);
        }
    }

    fn validate(&self, origin: &str) -> Result<(), PipelineError> {
        self.problem().map_or(Ok(()), |message| {
            Err(PipelineError::Config {
                path: origin.into(),
                message,
            })
        })
    }

    /// Checks settings made without a file (`simulate`'s flags fill a pipeline file's
    /// sections): the same rules as a file's, the message naming the key.
    pub fn check_settings(&self) -> Result<(), PipelineError> {
        self.problem()
            .map_or(Ok(()), |m| Err(PipelineError::Settings(m)))
    }

    /// What is wrong with the settings, if anything (the one home of these checks).
    fn problem(&self) -> Option<String> {
        self.check().err()
    }

    fn check(&self) -> Result<(), String> {
        let bad = |message: String| message;
        self.exposure.axes()?;
        self.segments.check()?;
        if let Some(o) = &self.occupant {
            o.resolve()?;
        }
        wheelvib_solver::check_window_s(self.solver.window_s)
            .map_err(|e| bad(format!("solver.window_s: {e}")))?;
        if let Some(hz) = self.sinks.parquet_response_hz
            && !(hz.is_finite() && hz > 0.0)
        {
            return Err(bad(format!(
                "sinks.parquet_response_hz must be a positive number, got {hz}"
            )));
        }
        if !(self.sinks.rerun_timeout_s.is_finite()
            && self.sinks.rerun_timeout_s > 0.0
            && self.sinks.rerun_timeout_s <= 86_400.0)
        {
            return Err(bad(format!(
                "sinks.rerun_timeout_s must be a positive number of seconds (at most a day), got {}",
                self.sinks.rerun_timeout_s
            )));
        }
        for (key, v) in [
            ("zenoh_results_cache_s", self.sinks.zenoh_results_cache_s),
            (
                "zenoh_results_cache_mib",
                self.sinks.zenoh_results_cache_mib,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(format!(
                    "sinks.{key} must be a number of at least 0 (0: only the last chunk is kept), got {v}"
                )));
            }
        }
        let linger_s = self.sinks.zenoh_results_linger_s;
        if !(linger_s.is_finite() && (0.0..=86_400.0).contains(&linger_s)) {
            return Err(bad(format!(
                "sinks.zenoh_results_linger_s must be a number of seconds from 0 to a day (0: let a stream's results go at its end), got {linger_s}"
            )));
        }
        if !(self.sinks.rerun_hz.is_finite() && self.sinks.rerun_hz > 0.0) {
            return Err(bad(format!(
                "sinks.rerun_hz must be a positive number, got {}",
                self.sinks.rerun_hz
            )));
        }
        if let Some([a, b]) = self.source.rest_s
            && !(a.is_finite() && b.is_finite() && a < b)
        {
            return Err(bad(format!(
                "source.rest_s must be [from, to] with from < to (s), got [{a}, {b}]"
            )));
        }
        if let Some(hz) = self.source.resample_hz
            && !(hz.is_finite() && hz > 0.0)
        {
            return Err(bad(format!(
                "source.resample_hz must be a positive number, got {hz}"
            )));
        }
        if !(self.source.recovery_window_s.is_finite() && self.source.recovery_window_s >= 0.0) {
            return Err(bad(format!(
                "source.recovery_window_s must be a number of seconds >= 0 (0 = no recovery), got {}",
                self.source.recovery_window_s
            )));
        }
        let q = self.source.recovery_query_timeout_s;
        if !(q.is_finite() && q > 0.0 && q <= 86_400.0) {
            return Err(bad(format!(
                "source.recovery_query_timeout_s must be a number of seconds > 0 and <= 86400, got {q}"
            )));
        }
        match self.source.kind {
            SourceKind::Replay => {
                if self.source.file.is_none() {
                    return Err(bad(
                        "source.file is required when source.kind = \"replay\"".into()
                    ));
                }
                if self.source.chunk_rows == 0 {
                    return Err(bad("source.chunk_rows must be at least 1".into()));
                }
            }
            SourceKind::Live => {
                if self.source.key_exprs.is_empty() {
                    return Err(bad(
                        "source.key_exprs must list at least one key expression".into(),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A router file (`wheelvib router FILE`): only a `[zenoh]` table, as in pipeline files
/// (`listen`, `[zenoh.tls]`, `allow_plaintext`, `[zenoh.access_control]`; the mode is always
/// `router`). Relative certificate paths are relative to the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouterFile {
    /// The router's Zenoh session.
    #[serde(default)]
    pub zenoh: ZenohSettings,
}

impl RouterFile {
    /// Reads and parses a router file, resolving its relative certificate paths.
    pub fn load(path: &Path) -> Result<Self, PipelineError> {
        let bad = |message: String| PipelineError::Config {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let mut file: RouterFile =
            toml::from_str(&text).map_err(|e| bad(e.message().to_string()))?;
        if file.zenoh.mode != ZenohSettings::default().mode
            && file.zenoh.mode != wheelvib_net::ZenohMode::Router
        {
            return Err(bad(format!(
                "zenoh.mode must be \"router\" in a router file, got {:?}",
                file.zenoh.mode
            )));
        }
        file.zenoh.mode = wheelvib_net::ZenohMode::Router;
        if let Some(tls) = file.zenoh.tls.as_mut() {
            tls.resolve(path.parent().unwrap_or_else(|| Path::new(".")));
        }
        Ok(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundled(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../pipelines")
            .join(name)
    }

    /// `[source] drive` is one string: `road` (the default) or a mass; an empty one is
    /// refused naming the key; it is written back as the same string (the archive's
    /// settings hash depends on that).
    #[test]
    fn drive_is_road_or_a_mass_and_reads_as_written() {
        #[derive(Debug, Deserialize, Serialize)]
        struct S {
            #[serde(default)]
            drive: Drive,
        }
        let read = |t: &str| toml::from_str::<S>(t).map(|s| s.drive);
        assert_eq!(read("").unwrap(), Drive::Road);
        assert_eq!(read("drive = \"road\"").unwrap(), Drive::Road);
        assert_eq!(
            read("drive = \"seat\"").unwrap(),
            Drive::Mass("seat".into())
        );
        let err = read("drive = \"\"").unwrap_err().to_string();
        assert!(
            err.contains("source.drive must be `road` or a mass name"),
            "{err}"
        );
        let back = toml::to_string(&S {
            drive: Drive::Mass("suspension".into()),
        })
        .unwrap();
        assert_eq!(back.trim(), "drive = \"suspension\"");
        assert_eq!(Drive::Mass("seat".into()).mass(), Some("seat"));
        assert!(Drive::Road.is_road() && Drive::Road.mass().is_none());
    }

    #[test]
    fn every_bundled_pipeline_file_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipelines");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                PipelineFile::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                n += 1;
            }
        }
        assert!(
            n >= 3,
            "expected replay, live and a multi-host example, found {n}"
        );
    }

    #[test]
    fn default_pipeline_is_a_replay_of_a_bundled_dataset() {
        let p = PipelineFile::load(&bundled("replay.toml")).unwrap();
        assert_eq!(p.source.kind, SourceKind::Replay);
        assert!(p.source.file.as_ref().unwrap().exists());
        assert!(p.sinks.parquet_dir.is_some() && p.sinks.rrd.is_some());
    }

    #[test]
    fn unknown_keys_are_refused_with_their_name() {
        let e = PipelineFile::from_toml_str("[source]\nkind = \"live\"\nbogus = 1\n", "x.toml")
            .unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"live\"\n[sinks]\nparquet = \"x\"\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("parquet"), "{e}");
    }

    #[test]
    fn bad_values_are_refused() {
        let e = PipelineFile::from_toml_str("[source]\nkind = \"replay\"\n", "x.toml").unwrap_err();
        assert!(e.to_string().contains("source.file"), "{e}");
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"replay\"\nfile = \"a.csv\"\nspeed = \"fast\"\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("fast"), "{e}");
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"live\"\n[solver]\nwindow_s = -1\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("window_s"), "{e}");
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"live\"\nrecovery_window_s = -2\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("recovery_window_s"), "{e}");
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"live\"\nrecovery_query_timeout_s = 0\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("recovery_query_timeout_s"), "{e}");
        for bad in ["-1", "1e9", "nan"] {
            let e = PipelineFile::from_toml_str(
                &format!("[source]\nkind = \"live\"\n[sinks]\nzenoh_results_linger_s = {bad}\n"),
                "x.toml",
            )
            .unwrap_err();
            assert!(
                e.to_string().contains("zenoh_results_linger_s"),
                "{bad}: {e}"
            );
        }
        let ok = PipelineFile::from_toml_str(
            "[source]\nkind = \"live\"\n[sinks]\nzenoh_results_linger_s = 0\n",
            "x.toml",
        )
        .unwrap();
        assert_eq!(ok.sinks.zenoh_results_linger_s, 0.0);
    }

    #[test]
    fn tls_paths_are_relative_to_the_file_and_acl_parses() {
        let dir = tempfile::tempdir().unwrap();
        let body = r#"
[source]
kind = "live"
[zenoh]
listen = ["tls/0.0.0.0:7447"]
[zenoh.tls]
root_ca = "certs/ca.pem"
cert = "/abs/node.pem"
key = "certs/node.key"
[zenoh.access_control]
default_permission = "deny"
[[zenoh.access_control.rules]]
id = "chairs-put"
messages = ["put"]
flows = ["ingress"]
key_exprs = ["wheelvib/field/c1/excitation"]
permission = "allow"
[[zenoh.access_control.subjects]]
id = "chair-c1"
cert_common_names = ["chair-c1"]
[[zenoh.access_control.policies]]
rules = ["chairs-put"]
subjects = ["chair-c1"]
"#;
        let path = dir.path().join("p.toml");
        std::fs::write(&path, body).unwrap();
        let p = PipelineFile::load(&path).unwrap();
        let tls = p.zenoh.tls.as_ref().unwrap();
        assert_eq!(
            tls.root_ca.as_deref(),
            Some(dir.path().join("certs/ca.pem").as_path())
        );
        assert_eq!(tls.cert.as_deref(), Some(Path::new("/abs/node.pem")));
        assert!(tls.mtls, "mutual TLS by default");
        assert!(!p.zenoh.allow_plaintext);
        let acl = p.zenoh.access_control.as_ref().unwrap();
        assert_eq!(acl.subjects[0].cert_common_names, ["chair-c1"]);
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"live\"\n[zenoh.tls]\nroot = \"x\"\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("root"), "{e}");
        std::fs::write(
            &path,
            "[zenoh]\nlisten = [\"tls/0.0.0.0:1\"]\n[zenoh.tls]\nroot_ca = \"ca.pem\"\n",
        )
        .unwrap();
        let r = RouterFile::load(&path).unwrap();
        assert_eq!(r.zenoh.mode, wheelvib_net::ZenohMode::Router);
        assert_eq!(
            r.zenoh.tls.unwrap().root_ca.unwrap(),
            dir.path().join("ca.pem")
        );
    }

    #[test]
    fn speeds_are_parsed_once_when_the_file_is_read() {
        let with = |speed: &str, kind: &str| {
            PipelineFile::from_toml_str(
                &format!("[source]\nkind = \"{kind}\"\nfile = \"a.csv\"\n{speed}"),
                "x.toml",
            )
        };
        let speed = |s: &str| with(&format!("speed = \"{s}\"\n"), "replay").map(|p| p.source.speed);
        assert_eq!(with("", "replay").unwrap().source.speed, Speed::Max);
        assert_eq!(speed("max").unwrap(), Speed::Max);
        assert_eq!(speed("MAX").unwrap(), Speed::Max);
        assert_eq!(speed("0").unwrap(), Speed::Max);
        assert_eq!(speed("2.5").unwrap(), Speed::Realtime(2.5));
        assert_eq!(speed("1").unwrap(), Speed::Realtime(1.0));
        for bad in ["-1", "fast", "", "inf", "NaN", "1e999"] {
            let e = speed(bad).unwrap_err();
            assert!(e.is_bad_input(), "{bad}: {e}");
            let msg = e.to_string();
            assert!(
                msg.contains("source.speed") && msg.contains(&format!("{bad:?}")),
                "{bad}: {msg}"
            );
        }
        // Refused in any pipeline file, not only replays (there is one grammar for it).
        assert!(with("speed = \"fast\"\n", "live").is_err());
        // A number, not a string: refused as before, naming what was expected.
        assert!(with("speed = 2\n", "replay").is_err());
    }
}
