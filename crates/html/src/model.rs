//! The data a review is rendered from: plain structs, filled by the caller (the CLI reads
//! the Parquet tables into them). Every quantity carries its unit in its name, as the
//! tables' columns do.

use serde::{Deserialize, Serialize};

/// The location whose segments the per-label bar chart aggregates (the model's and the
/// measured seat, as in the `exposure` table).
pub const SEAT_LOCATION: &str = "seat";

/// One trial review: everything [`crate::render_html`] shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Review {
    /// The report's title (the first heading and the page title).
    pub title: String,
    /// The version of the software that produced the tables, shown in the header.
    pub software_version: String,
    /// The run's settings as `(key, value)` pairs, shown in this order.
    pub settings: Vec<(String, String)>,
    /// The model's parameter set and how well it fits the ISO 5982 reference.
    pub parameter_set: ParameterSet,
    /// The strain levels marked on the strain histogram and used to flag strain values.
    #[serde(default)]
    pub strain_levels: StrainLevels,
    /// The recordings, each a section of the report, in this order.
    pub recordings: Vec<RecordingReview>,
}

/// The abdomen–pelvis strain levels of the run's `[alarms]` (dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StrainLevels {
    /// The warning level (project default 0.10).
    pub warning: f64,
    /// The critical level (0.42, the breaking index of abdomen–pelvis tissue).
    pub critical: f64,
}

impl Default for StrainLevels {
    fn default() -> Self {
        StrainLevels {
            warning: 0.10,
            critical: 0.42,
        }
    }
}

/// The model's parameter set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterSet {
    /// Its name (a preset's name or the parameter file's).
    pub name: String,
    /// Its fit to the ISO 5982 seat-to-head transmissibility, when it was validated.
    pub iso5982_fit: Option<Iso5982Fit>,
}

/// Agreement of the model's seat-to-head transmissibility with the ISO 5982:2001 Annex C
/// reference over the reference's band (as `wheelvib validate --reference` reports it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Iso5982Fit {
    /// Lowest frequency compared, Hz.
    pub f_min_hz: f64,
    /// Highest frequency compared, Hz.
    pub f_max_hz: f64,
    /// Fit, 100 · (1 − ‖y − ŷ‖ / ‖y − ȳ‖), percent.
    pub fit_pct: f64,
    /// Coefficient of determination, 1 − SS_res / SS_tot.
    pub r_squared: f64,
    /// r.m.s. error of the transmissibility relative to the reference's r.m.s., percent.
    pub rms_error_pct: f64,
    /// Largest absolute error of the transmissibility (dimensionless ratio).
    pub max_abs_error: f64,
    /// Whether the model's curve stays within the reference's tolerance band over the
    /// whole band compared, for a reference that has one (`None`: not known; the row is
    /// left out).
    pub within_band: Option<bool>,
}

/// One recording (one trial and chair) of the review.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingReview {
    /// The trial's name (the `trial=` partition).
    pub trial: String,
    /// The chair's name (the `chair=` partition).
    pub chair: String,
    /// Length of the recording, s.
    pub duration_s: f64,
    /// Whole-recording metrics, one row per exposure location (the `exposure` table).
    pub metrics: Vec<MetricRow>,
    /// Labelled segments, one row per segment and location (the `segments` table).
    pub segments: Vec<SegmentRow>,
    /// Alarms in time order (the `alarms` table).
    pub alarms: Vec<AlarmRow>,
    /// Per solver window (the `windows` table).
    pub windows: Vec<WindowPoint>,
    /// The GPS route with the seat's a_w along it; empty without GPS.
    pub route: Vec<RoutePoint>,
}

/// Whole-recording metrics of one location.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricRow {
    /// The location (a mass name: `seat`, `head`, …).
    pub location: String,
    /// Frequency-weighted r.m.s. acceleration a_w, m/s².
    pub aw_m_s2: f64,
    /// Maximum transient vibration value, m/s².
    pub mtvv_m_s2: f64,
    /// Vibration dose value, m/s^1.75.
    pub vdv_m_s1_75: f64,
    /// Crest factor (peak / a_w).
    pub crest_factor: f64,
    /// Daily exposure A(8), m/s².
    pub a8_m_s2: f64,
    /// Largest abdomen–pelvis strain (dimensionless), where the location has one.
    pub peak_strain: Option<f64>,
}

/// Metrics of one labelled segment at one location.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentRow {
    /// The segment's label from the user's segment file (`ramp`, `gravel`, …).
    pub label: String,
    /// Start, s from the recording's start.
    pub start_s: f64,
    /// End, s from the recording's start (≥ `start_s`).
    pub end_s: f64,
    /// The location the metrics are of.
    pub location: String,
    /// a_w over the segment, m/s².
    pub aw_m_s2: f64,
    /// MTVV over the segment, m/s².
    pub mtvv_m_s2: f64,
    /// VDV over the segment, m/s^1.75.
    pub vdv_m_s1_75: f64,
    /// Crest factor over the segment.
    pub crest_factor: f64,
    /// Largest abdomen–pelvis strain in the segment, where known.
    pub peak_strain: Option<f64>,
    /// ISO 2631-5 acceleration dose `Dz` of the segment (m/s²), where known (the seat of a
    /// record sampled at 200 Hz or more).
    #[serde(default)]
    pub dz_m_s2: Option<f64>,
    /// The user's tags of the segment as `(key, value)`, in their order.
    pub tags: Vec<(String, String)>,
}

impl SegmentRow {
    /// The segment's length, s.
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

/// One alarm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlarmRow {
    /// When it was raised, s from the recording's start.
    pub t_s: f64,
    /// Its kind (`strain`, `vdv`, `a8`, `input_gap`, …).
    pub kind: String,
    /// Its level (`warning`, `critical`, `info`, …).
    pub level: String,
    /// The location it is about (may be empty).
    pub location: String,
    /// The value that crossed the threshold, in the kind's unit (strain, m/s^1.75, m/s²);
    /// NaN for an alarm without one (a gap), shown as a dash.
    pub value: f64,
    /// The alarm's message.
    pub message: String,
}

/// One solver window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowPoint {
    /// End of the window, s from the recording's start.
    pub t_end_s: f64,
    /// Measured seat r.m.s. acceleration over the window, m/s², when a channel is measured.
    pub measured_rms_m_s2: Option<f64>,
    /// The model's seat r.m.s. acceleration over the window, m/s².
    pub predicted_rms_m_s2: f64,
    /// Largest |abdomen–pelvis strain| in the window (dimensionless).
    pub peak_strain: f64,
}

/// One GPS fix with the seat's a_w there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoutePoint {
    /// Time of the fix, s from the recording's start.
    pub t_s: f64,
    /// Latitude, degrees north (WGS 84).
    pub lat_deg: f64,
    /// Longitude, degrees east (WGS 84).
    pub lon_deg: f64,
    /// The seat's a_w (running r.m.s.) at the fix, m/s².
    pub aw_m_s2: f64,
}
