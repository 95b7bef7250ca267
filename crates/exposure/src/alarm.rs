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
///
/// `aw_m_s2`, `mtvv_m_s2`, `vdv_m_s1_75` and `crest_factor` are the vertical (z) axis; a
/// location with a measured three-axis sensor also has its x and y values, and the
/// combined values ([`crate::triaxial`]) cover every axis present.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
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
    /// Partial daily exposure on the EU 2002/44/EC basis, `max_j(k_j a_wj) √(T / 8 h)`
    /// (m/s²); for a vertical-only location `k_z a_w √(T / 8 h)`.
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
    /// Fore-aft a_w (Wd by default; m/s²); `None` without a measured x axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aw_x_m_s2: Option<f64>,
    /// Lateral a_w (m/s²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aw_y_m_s2: Option<f64>,
    /// Fore-aft MTVV (m/s²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mtvv_x_m_s2: Option<f64>,
    /// Lateral MTVV (m/s²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mtvv_y_m_s2: Option<f64>,
    /// Fore-aft VDV (m/s^1.75).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vdv_x_m_s1_75: Option<f64>,
    /// Lateral VDV (m/s^1.75).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vdv_y_m_s1_75: Option<f64>,
    /// Fore-aft crest factor (peak |a_w| / a_w).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crest_factor_x: Option<f64>,
    /// Lateral crest factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crest_factor_y: Option<f64>,
    /// Vector sum `√(Σ k_j² a_wj²)` over the axes present (m/s², ISO 2631-1 eq. 10).
    #[serde(default)]
    pub av_m_s2: f64,
    /// Total VDV `(Σ (k_j VDV_j)⁴)^¼` over the axes present (m/s^1.75).
    #[serde(default)]
    pub vdv_total_m_s1_75: f64,
    /// The axis of the highest `k_j a_wj`: the basis of `a8_m_s2`.
    #[serde(default)]
    pub a8_basis_axis: crate::axis::Axis,
    /// ISO 2631-1 §6.3.3: on some axis `MTVV / a_w > 1.5` or `VDV / (a_w T^¼) > 1.75`, so
    /// the basic r.m.s. method underestimates and the VDV must be used.
    #[serde(default)]
    pub vdv_required: bool,
    /// Motion sickness dose value `(∫ a_wf² dt)^½` of the vertical acceleration, Wf
    /// (m/s^1.5, ISO 2631-1 §9.2.2); at the seat only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub msdv_m_s1_5: Option<f64>,
    /// SEAT (ISO 10326-1): the seat's a_w over the frame's (`suspension`), in %; on the
    /// seat's row, where both are known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seat_pct: Option<f64>,
    /// ISO 2631-5:2018 spinal dose of the vertical seat acceleration; at the seat only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spinal: Option<SpinalRow>,
}

/// One `spectra` table row: the r.m.s. of one channel's unweighted acceleration in one
/// one-third-octave band (IEC 61260-1, base ten), over one solver window or the whole
/// record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpectrumRow {
    /// Mass or measured channel (`seat`, `seat_x`, `pelvis`, ...).
    pub location: String,
    /// Modelled or measured acceleration.
    pub source: ExposureSource,
    /// The window's number (from 0), or `None` for the whole record.
    pub window: Option<u64>,
    /// First sample time covered (s).
    pub t_start_s: f64,
    /// Last sample time covered (s).
    pub t_end_s: f64,
    /// Nominal centre frequency of the band, as printed (Hz).
    pub band_hz: f64,
    /// Exact centre frequency `10^(n/10)` (Hz).
    pub centre_hz: f64,
    /// Band r.m.s. acceleration (m/s²); NaN for a band with no sample at its rate yet.
    pub rms_m_s2: f64,
}

/// The ISO 2631-5:2018 columns of the seat's `exposure` row (Clause 5, Annex C).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SpinalRow {
    /// Acceleration dose `Dz` over the record (m/s², Formula 2).
    pub dz_m_s2: f64,
    /// Daily acceleration dose `Dzd` (m/s², Formula 3).
    pub dzd_m_s2: f64,
    /// Daily compressive stress dose `Sd` (MPa, Formula 4); `None` without an occupant
    /// (whose sex sets `mz`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sd_mpa: Option<f64>,
    /// Risk factor `R` (Formula C.3 with the strength line C.4); `None` without an
    /// occupant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_factor: Option<f64>,
    /// Probability of injury from the occupant's Weibull curve; `None` without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_injury: Option<f64>,
    /// Whether the method applies: some conditioned seat acceleration above 9.81 m/s².
    pub applies: bool,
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
