//! Alarm and exposure-row types shared by the pipeline, the sinks and the wire codec.

use serde::{Deserialize, Serialize};

/// Severity of an alarm (`warning` | `critical` in tables and JSON).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AlarmLevel {
    /// Action value / warning threshold crossed.
    Warning,
    /// Limit value / critical threshold crossed.
    Critical,
}

impl AlarmLevel {
    /// The table/JSON spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            AlarmLevel::Warning => "warning",
            AlarmLevel::Critical => "critical",
        }
    }
}

/// One raised alarm: the `alarms` table row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Alarm {
    /// Time of the crossing (s, on the stream's `t_s` axis).
    pub t_s: f64,
    /// What crossed: `strain`, `vdv`, `a8`, `input_gap`, `stream_incomplete`.
    pub kind: String,
    /// Severity.
    pub level: AlarmLevel,
    /// The value that crossed.
    pub value: f64,
    /// The threshold it crossed.
    pub threshold: f64,
    /// Human-readable explanation.
    pub message: String,
}

/// Where an exposure row's acceleration comes from (`model` | `measured` in tables).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExposureSource {
    /// The model's absolute acceleration of the location.
    #[default]
    Model,
    /// A measured acceleration channel (for a run driven at a mass, that mass's row too:
    /// the model's input there is the measured signal).
    Measured,
}

impl ExposureSource {
    /// The table/JSON spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            ExposureSource::Model => "model",
            ExposureSource::Measured => "measured",
        }
    }
}

/// One `exposure` table row: a record's exposure at one location.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExposureRow {
    /// Mass name (`seat`, `head`, `pelvis`, ...).
    pub location: String,
    /// Duration of the record (s).
    pub duration_s: f64,
    /// ISO 2631-1 Wk-weighted r.m.s. acceleration (m/s²).
    pub aw_m_s2: f64,
    /// Maximum transient vibration value, τ = 1 s (m/s²).
    pub mtvv_m_s2: f64,
    /// Vibration dose value (m/s^1.75).
    pub vdv_m_s1_75: f64,
    /// Crest factor (peak |a_w| / a_w).
    pub crest_factor: f64,
    /// Partial daily exposure a_w √(T / 8 h) (m/s²).
    pub a8_m_s2: f64,
    /// Modelled or measured acceleration.
    #[serde(default)]
    pub source: ExposureSource,
    /// The upper band limit (Hz) the weighting was lowered to for a record sampled below
    /// 2.5 × its f2 ([`crate::WeightingFilter::band_limited`]); `None` for the full
    /// ISO 2631-1 band. A row with a band limit is not an ISO 8041-conforming figure.
    /// Absent from JSON at full band (and read as `None` when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band_limit_hz: Option<f64>,
}

/// A location's exposure so far, taken at the end of a solver window: what the dashboard
/// plots as running exposure (one snapshot per location per window). The last snapshot of a
/// stream carries the same `row` as the `exposure` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningExposure {
    /// Time of the last sample seen (s, on the stream's `t_s` axis).
    pub t_s: f64,
    /// Linear running r.m.s. of a_w over the last τ = 1 s (m/s², ISO 2631-1 eq. 1).
    pub running_rms_m_s2: f64,
    /// A(8) if the ride went on like this for the alarm's daily exposure duration:
    /// a_w so far × √(daily_exposure_s / 8 h) (m/s²); the value the `a8` alarm watches.
    pub projected_a8_m_s2: f64,
    /// Every `exposure` table metric so far (running VDV is `row.vdv_m_s1_75`).
    pub row: ExposureRow,
}
