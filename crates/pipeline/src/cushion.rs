//! Cushion comparison: the same recordings through several cushion parameter sets.
//!
//! A cushion preset (`params/cushions/*.toml`, bundled into the binary, or a user file of the
//! same form) overrides the `pelvis_seat` link (the occupant on the cushion), optionally the
//! `seat_suspension` link (the cushion on the chair frame) and the seat (cushion) mass:
//!
//! ```toml
//! name = "soft_foam"
//! description = "..."
//! source = "where the numbers come from, or ASSUMPTION: ..."
//! seat_mass_kg = 1.5          # optional
//! [pelvis_seat]
//! k_n_m = 15300.0
//! c_n_s_m = 302.4
//! [seat_suspension]           # optional
//! k_n_m = 183200.0
//! c_n_s_m = 1689.0
//! ```
//!
//! # Metrics (per preset and recording)
//! Each recording runs through the pipeline's own stage ([`StreamProcessor`], what
//! `simulate` runs): the exact solver in windows of `window_s` from static equilibrium on
//! the first road sample (the `simulate` default), and the `exposure` table's ISO 2631-1
//! Wk meters (k = 1) on the absolute vertical acceleration of `seat`, `suspension` and
//! `pelvis`, so every metric equals `simulate`'s for the same recording.
//! - `peak_strain`: max |abdomen–pelvis strain| (the `windows` table's
//!   `abdomen_pelvis_peak_strain`, maximised).
//! - `seat_aw_m_s2`, `seat_vdv_m_s1_75`, `seat_a8_m_s2`: the `exposure` row of `seat`.
//! - `seat_ratio` (SEAT, ISO 10326-1 style): a_w(seat) / a_w(suspension), both Wk-weighted;
//!   the suspension (chair frame) is the cushion's base. Below 1: the cushion attenuates.
//!
//! Over several recordings: durations add, VDV combines as (Σ VDV⁴)^¼, a_w as the
//! duration-weighted r.m.s. √(Σ a_w² T / Σ T), peak strain is the maximum, and SEAT is the
//! ratio of the combined a_w values.
//!
//! Per preset, from the model alone: the pelvis/seat acceleration ratio over 0.5–20 Hz, its
//! peak value and frequency (grid of 0.01 Hz, then refined by golden-section search between
//! the grid neighbours of the maximum).
//!
//! - `pelvis_aw_m_s2`, `pelvis_vdv_m_s1_75`: the same Wk metrics at the pelvis, i.e. what
//!   reaches the body through the cushion (the seat mass is the cushion itself).
//!
//! # Ranking
//! By default by **SEAT** (ISO 10326-1, lowest first), ties by peak strain, then by name;
//! other criteria (pelvis VDV, seat VDV, seat a_w, peak strain) with [`RankBy`]. The order
//! depends only on the inputs. Read SEAT with the model in mind: the `seat` mass is the
//! cushion itself, and a very stiff `pelvis_seat` link (no cushion) ties it to the 27.7 kg
//! pelvis, which then calms the seat mass, so "no cushion" comes out with a SEAT of about 0.5
//! although everything above the seat shakes more. The pelvis VDV ([`RankBy::PelvisVdv`]) is
//! what the occupant's body receives whatever the cushion; `wheelvib cushions` says when it
//! would rank another preset first.

use std::path::Path;

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use wheelvib_exposure::{AlarmConfig, ExposureRow, ExposureSource};
use wheelvib_model::{Geometry, Model, Params};
use wheelvib_solver::{RoadDelay, Solver};
use wheelvib_wire::{AccelChannel, ExcitationChunk, Road};

use crate::PipelineError;
use crate::config::InitialStateConfig;
use crate::stage::{
    DriveConfig, MetricsConfig, OffsetConfig, Output, StageConfig, StreamProcessor,
};

/// Stiffness and damping of one link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkOverride {
    /// Stiffness (N/m).
    pub k_n_m: f64,
    /// Damping (N s/m).
    pub c_n_s_m: f64,
}

/// A cushion parameter set (see the module docs for the file format).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CushionPreset {
    /// Short name (`[A-Za-z0-9_-]`).
    pub name: String,
    /// One line for tables.
    pub description: String,
    /// Where the numbers come from, or the stated assumption.
    pub source: String,
    /// Seat (cushion) mass, kg; default: unchanged.
    #[serde(default)]
    pub seat_mass_kg: Option<f64>,
    /// The occupant-on-cushion link.
    pub pelvis_seat: LinkOverride,
    /// The cushion-on-frame link; default: unchanged.
    #[serde(default)]
    pub seat_suspension: Option<LinkOverride>,
}

/// Bundled presets: (file stem, TOML text).
const BUNDLED: [(&str, &str); 6] = [
    (
        "paper_foam",
        include_str!("../../../params/cushions/paper_foam.toml"),
    ),
    (
        "soft_foam",
        include_str!("../../../params/cushions/soft_foam.toml"),
    ),
    (
        "firm_foam",
        include_str!("../../../params/cushions/firm_foam.toml"),
    ),
    (
        "viscoelastic_foam",
        include_str!("../../../params/cushions/viscoelastic_foam.toml"),
    ),
    (
        "air_cell",
        include_str!("../../../params/cushions/air_cell.toml"),
    ),
    (
        "no_cushion",
        include_str!("../../../params/cushions/no_cushion.toml"),
    ),
];

impl CushionPreset {
    /// Parses a preset; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, PipelineError> {
        let p: Self = toml::from_str(text).map_err(|e| PipelineError::CushionPreset {
            origin: origin.into(),
            message: e.message().to_string(),
        })?;
        let bad = |message: String| PipelineError::CushionPreset {
            origin: origin.into(),
            message,
        };
        if p.name.is_empty()
            || !p
                .name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            return Err(bad(format!(
                "name {:?} must be non-empty [A-Za-z0-9_-]",
                p.name
            )));
        }
        let links = std::iter::once(("pelvis_seat", p.pelvis_seat))
            .chain(p.seat_suspension.map(|l| ("seat_suspension", l)));
        for (link, l) in links {
            if !(l.k_n_m.is_finite() && l.k_n_m > 0.0 && l.c_n_s_m.is_finite() && l.c_n_s_m >= 0.0)
            {
                return Err(bad(format!(
                    "{link}: k_n_m must be positive and c_n_s_m non-negative, finite"
                )));
            }
        }
        if let Some(m) = p.seat_mass_kg
            && !(m.is_finite() && m > 0.0)
        {
            return Err(bad(format!(
                "seat_mass_kg = {m} must be positive and finite"
            )));
        }
        Ok(p)
    }

    /// Names of the bundled presets.
    pub fn bundled_names() -> Vec<&'static str> {
        BUNDLED.iter().map(|(n, _)| *n).collect()
    }

    /// Every bundled preset, in [`CushionPreset::bundled_names`] order.
    pub fn bundled() -> Result<Vec<Self>, PipelineError> {
        BUNDLED
            .iter()
            .map(|(n, t)| Self::from_toml_str(t, &format!("bundled {n}")))
            .collect()
    }

    /// A bundled preset by name, or a preset file when `name_or_path` ends in `.toml` or
    /// names an existing file.
    pub fn resolve(name_or_path: &str) -> Result<Self, PipelineError> {
        let path = Path::new(name_or_path);
        if name_or_path.ends_with(".toml") || path.is_file() {
            let text = std::fs::read_to_string(path).map_err(|error| PipelineError::CushionIo {
                path: path.to_path_buf(),
                error,
            })?;
            return Self::from_toml_str(&text, name_or_path);
        }
        match BUNDLED.iter().find(|(n, _)| *n == name_or_path) {
            Some((n, t)) => Self::from_toml_str(t, &format!("bundled {n}")),
            None => Err(PipelineError::UnknownCushionPreset {
                name: name_or_path.to_string(),
                known: Self::bundled_names().join(", "),
            }),
        }
    }

    /// `base` with this cushion's links and seat mass.
    pub fn apply(&self, base: &Params) -> Result<Params, PipelineError> {
        let mut p = base.with_link(
            "pelvis_seat",
            self.pelvis_seat.k_n_m,
            self.pelvis_seat.c_n_s_m,
        )?;
        if let Some(l) = self.seat_suspension {
            p = p.with_link("seat_suspension", l.k_n_m, l.c_n_s_m)?;
        }
        if let Some(m) = self.seat_mass_kg {
            p = p.with_mass("seat", m)?;
        }
        Ok(p)
    }
}

/// One recording's input: the road under both tyres, or (a field-trial record) the
/// measured vertical acceleration of a drive mass.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadInput {
    /// Name for tables (e.g. the file stem).
    pub name: String,
    /// Sample times (s), uniform, strictly increasing.
    pub t_s: Vec<f64>,
    /// Road height under the front tyres (m), or the drive acceleration (m/s², offset
    /// removed) when `drive` is set.
    pub front_m: Vec<f64>,
    /// Road height under the rear tyres (m), or zeros when `drive` is set.
    pub rear_m: Vec<f64>,
    /// The drive mass of an acceleration record (`None`: the road).
    pub drive: Option<String>,
}

impl RoadInput {
    /// From separate front and rear profiles.
    pub fn front_rear(
        name: &str,
        t_s: Vec<f64>,
        front_m: Vec<f64>,
        rear_m: Vec<f64>,
    ) -> Result<Self, PipelineError> {
        if t_s.len() != front_m.len() || t_s.len() != rear_m.len() {
            return Err(PipelineError::BadRecording {
                name: name.into(),
                reason: format!(
                    "column lengths differ: t_s {}, front {}, rear {}",
                    t_s.len(),
                    front_m.len(),
                    rear_m.len()
                ),
            });
        }
        if t_s.len() < 2 {
            return Err(PipelineError::BadRecording {
                name: name.into(),
                reason: "needs at least two samples".into(),
            });
        }
        Ok(Self {
            name: name.into(),
            t_s,
            front_m,
            rear_m,
            drive: None,
        })
    }

    /// From the measured vertical acceleration of `drive` (m/s², its constant already
    /// removed): the model is cut at that mass ([`Model::driven_at`]).
    pub fn drive_acceleration(
        name: &str,
        t_s: Vec<f64>,
        drive: &str,
        acc_m_s2: Vec<f64>,
    ) -> Result<Self, PipelineError> {
        let zeros = vec![0.0; acc_m_s2.len()];
        let mut r = Self::front_rear(name, t_s, acc_m_s2, zeros)?;
        r.drive = Some(drive.to_string());
        Ok(r)
    }

    /// From one profile under the front tyres: the rear sees it `wheelbase_m / speed` later
    /// (the solver's [`RoadDelay`], as the pipeline does), speed per sample or the
    /// parameters' fixed `speed_m_s`.
    pub fn road_speed(
        name: &str,
        t_s: Vec<f64>,
        road_m: &[f64],
        speed_m_s: Option<&[f64]>,
        geometry: &Geometry,
    ) -> Result<Self, PipelineError> {
        let mut delay = RoadDelay::new(geometry.wheelbase_m, geometry.speed_m_s)?;
        let (front, rear) = delay.push(&t_s, road_m, speed_m_s)?;
        Self::front_rear(name, t_s, front, rear)
    }
}

/// How the recordings are run.
#[derive(Debug, Clone, PartialEq)]
pub struct StageSettings {
    /// Solver window (s); does not change any metric, only how the work is split.
    pub window_s: f64,
    /// Initial state (default: static equilibrium on the first road sample).
    pub initial_state: InitialStateConfig,
}

impl Default for StageSettings {
    fn default() -> Self {
        Self {
            window_s: 1.0,
            initial_state: InitialStateConfig::Equilibrium,
        }
    }
}

/// Metrics of one recording under one parameter set (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingMetrics {
    /// Recording name.
    pub recording: String,
    /// Duration (s): samples / sampling rate.
    pub duration_s: f64,
    /// Peak |abdomen–pelvis strain|.
    pub peak_strain: f64,
    /// Wk-weighted r.m.s. seat acceleration (m/s²).
    pub seat_aw_m_s2: f64,
    /// Seat VDV (m/s^1.75).
    pub seat_vdv_m_s1_75: f64,
    /// Seat partial daily exposure a_w √(T / 8 h) (m/s²).
    pub seat_a8_m_s2: f64,
    /// Wk-weighted r.m.s. suspension (frame) acceleration (m/s²).
    pub suspension_aw_m_s2: f64,
    /// SEAT = seat a_w / suspension a_w.
    pub seat_ratio: f64,
    /// Wk-weighted r.m.s. pelvis acceleration (m/s²): what reaches the body through the cushion.
    pub pelvis_aw_m_s2: f64,
    /// Pelvis VDV (m/s^1.75).
    pub pelvis_vdv_m_s1_75: f64,
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { f64::NAN }
}

/// Runs one recording through `model` in the pipeline's own stage ([`StreamProcessor`], as
/// `simulate` does: solver windows, ISO 2631-1 meters) and returns its metrics: the seat,
/// suspension and pelvis rows of the `exposure` table and the largest window peak strain.
pub fn run_recording(
    model: &Model,
    road: &RoadInput,
    settings: &StageSettings,
) -> Result<RecordingMetrics, PipelineError> {
    let bad = |reason: String| PipelineError::BadRecording {
        name: road.name.clone(),
        reason,
    };
    if road.t_s.len() < 2 {
        return Err(bad("needs at least two samples".into()));
    }
    wheelvib_solver::check_window_s(settings.window_s).map_err(|e| bad(e.to_string()))?;
    // The locations this input has (a seat-driven record does not solve the suspension: its
    // metrics and the SEAT ratio are NaN; the seat's are those of the measured signal).
    let driven;
    let solved_model = match &road.drive {
        Some(d) => {
            driven = model.driven_at(d)?;
            &driven
        }
        None => model,
    };
    let schema = Solver::schema_for(solved_model);
    let mut locations = Vec::new();
    for name in ["seat", "suspension", "pelvis"] {
        let i = schema
            .mass_index(name)
            .ok_or_else(|| wheelvib_model::ModelError::UnknownMassName { name: name.into() })?;
        if schema.is_solved(schema.col_acc(i)) {
            locations.push(name.to_string());
        }
    }
    let drive = match &road.drive {
        None => DriveConfig::Road,
        // The loader has removed the channel's constant already.
        Some(mass) => DriveConfig::Mass {
            mass: mass.clone(),
            offset: OffsetConfig::Known {
                method: Box::new(OffsetConfig::RecordMean),
                values: vec![(mass.clone(), 0.0)],
            },
        },
    };
    let cfg = StageConfig {
        window_s: settings.window_s,
        initial_state: settings.initial_state,
        locations,
        alarm_locations: Vec::new(),
        alarms: AlarmConfig::default(),
        drive,
        metrics: MetricsConfig {
            spectra: false,
            ..MetricsConfig::default()
        },
        segments: Default::default(),
    };
    let mut stage = StreamProcessor::new(Arc::new(model.clone()), cfg)?;
    let mut peak_strain: f64 = 0.0;
    let mut rows: Vec<ExposureRow> = Vec::new();
    let mut take = |outs: Vec<Output>| {
        for o in outs {
            match o {
                Output::Window(w) => peak_strain = peak_strain.max(w.abdomen_pelvis_peak_strain),
                Output::Exposure(r) => rows.extend(r),
                _ => {}
            }
        }
    };
    for start in (0..road.t_s.len()).step_by(wheelvib_ingest::READ_CHUNK_ROWS) {
        let end = (start + wheelvib_ingest::READ_CHUNK_ROWS).min(road.t_s.len());
        let t_s = road.t_s[start..end].to_vec();
        let chunk = match &road.drive {
            None => ExcitationChunk {
                t_s,
                road: Road::FrontRear {
                    front_m: road.front_m[start..end].to_vec(),
                    rear_m: road.rear_m[start..end].to_vec(),
                },
                gps: None,
            },
            Some(mass) => ExcitationChunk {
                t_s,
                road: Road::Acceleration {
                    channels: vec![AccelChannel {
                        mass: mass.clone(),
                        acc_m_s2: road.front_m[start..end].to_vec(),
                    }],
                },
                gps: None,
            },
        };
        take(stage.push(&chunk)?);
    }
    take(stage.finish()?);
    // A location's row: the model's, or (the drive mass) the measured signal's.
    let row = |name: &str| {
        let at = |source| {
            rows.iter()
                .find(|r: &&ExposureRow| r.location == name && r.source == source)
        };
        at(ExposureSource::Model).or_else(|| at(ExposureSource::Measured))
    };
    let get = |name: &str, f: fn(&ExposureRow) -> f64| row(name).map_or(f64::NAN, f);
    let seat_aw = get("seat", |r| r.aw_m_s2);
    let susp_aw = get("suspension", |r| r.aw_m_s2);
    let dt_s = road.t_s[1] - road.t_s[0];
    Ok(RecordingMetrics {
        recording: road.name.clone(),
        duration_s: row("seat").map_or(road.t_s.len() as f64 * dt_s, |r| r.duration_s),
        peak_strain,
        seat_aw_m_s2: seat_aw,
        seat_vdv_m_s1_75: get("seat", |r| r.vdv_m_s1_75),
        seat_a8_m_s2: get("seat", |r| r.a8_m_s2),
        suspension_aw_m_s2: susp_aw,
        seat_ratio: ratio(seat_aw, susp_aw),
        pelvis_aw_m_s2: get("pelvis", |r| r.aw_m_s2),
        pelvis_vdv_m_s1_75: get("pelvis", |r| r.vdv_m_s1_75),
    })
}

/// An acceleration-ratio curve with its peak.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RatioCurve {
    /// Numerator mass.
    pub num: String,
    /// Denominator mass.
    pub den: String,
    /// Frequencies (Hz).
    pub freq_hz: Vec<f64>,
    /// |a_num / a_den| at each frequency.
    pub ratio: Vec<f64>,
    /// Frequency of the peak (Hz), refined between grid points.
    pub peak_hz: f64,
    /// Ratio at the peak.
    pub peak_ratio: f64,
}

/// |a_num / a_den| of `model` on `n` evenly spaced frequencies over `[f_lo_hz, f_hi_hz]`, with
/// its peak refined by golden-section search between the grid neighbours of the largest value.
pub fn ratio_curve(
    model: &Model,
    num: &str,
    den: &str,
    f_lo_hz: f64,
    f_hi_hz: f64,
    n: usize,
) -> Result<RatioCurve, PipelineError> {
    let n = n.max(3);
    let step = (f_hi_hz - f_lo_hz) / (n - 1) as f64;
    let freq_hz: Vec<f64> = (0..n).map(|i| f_lo_hz + step * i as f64).collect();
    let ratio = model.acceleration_ratio(&freq_hz, num, den)?;
    let (imax, _) = ratio
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |(bi, bv), (i, &v)| {
            if v > bv { (i, v) } else { (bi, bv) }
        });
    let (mut a, mut b) = (
        freq_hz[imax.saturating_sub(1)],
        freq_hz[(imax + 1).min(n - 1)],
    );
    let f =
        |x: f64| -> Result<f64, PipelineError> { Ok(model.acceleration_ratio(&[x], num, den)?[0]) };
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c)?, f(d)?);
    for _ in 0..60 {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c)?;
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d)?;
        }
    }
    let (mut peak_hz, mut peak_ratio) = if fc > fd { (c, fc) } else { (d, fd) };
    if ratio[imax] > peak_ratio {
        peak_hz = freq_hz[imax];
        peak_ratio = ratio[imax];
    }
    Ok(RatioCurve {
        num: num.into(),
        den: den.into(),
        freq_hz,
        ratio,
        peak_hz,
        peak_ratio,
    })
}

/// Combined metrics of one preset over every recording (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CombinedMetrics {
    /// Total duration (s).
    pub duration_s: f64,
    /// Largest peak |strain|.
    pub peak_strain: f64,
    /// Duration-weighted r.m.s. of the seat a_w (m/s²).
    pub seat_aw_m_s2: f64,
    /// (Σ VDV⁴)^¼ of the seat (m/s^1.75).
    pub seat_vdv_m_s1_75: f64,
    /// √(Σ A_i(8)²) of the seat (m/s²).
    pub seat_a8_m_s2: f64,
    /// Duration-weighted r.m.s. of the suspension a_w (m/s²).
    pub suspension_aw_m_s2: f64,
    /// SEAT of the combined a_w values.
    pub seat_ratio: f64,
    /// Duration-weighted r.m.s. of the pelvis a_w (m/s²).
    pub pelvis_aw_m_s2: f64,
    /// (Σ VDV⁴)^¼ of the pelvis (m/s^1.75).
    pub pelvis_vdv_m_s1_75: f64,
}

fn combine(rows: &[RecordingMetrics]) -> CombinedMetrics {
    let t: f64 = rows.iter().map(|r| r.duration_s).sum();
    let wrms = |f: &dyn Fn(&RecordingMetrics) -> f64| {
        if t > 0.0 {
            (rows.iter().map(|r| f(r) * f(r) * r.duration_s).sum::<f64>() / t).sqrt()
        } else {
            0.0
        }
    };
    let seat_aw = wrms(&|r| r.seat_aw_m_s2);
    let susp_aw = wrms(&|r| r.suspension_aw_m_s2);
    let vdv: Vec<f64> = rows.iter().map(|r| r.seat_vdv_m_s1_75).collect();
    let a8: Vec<f64> = rows.iter().map(|r| r.seat_a8_m_s2).collect();
    let pelvis_vdv: Vec<f64> = rows.iter().map(|r| r.pelvis_vdv_m_s1_75).collect();
    CombinedMetrics {
        duration_s: t,
        peak_strain: rows.iter().map(|r| r.peak_strain).fold(0.0, f64::max),
        seat_aw_m_s2: seat_aw,
        seat_vdv_m_s1_75: wheelvib_exposure::combine_vdv(&vdv),
        seat_a8_m_s2: wheelvib_exposure::combine_a8(&a8),
        suspension_aw_m_s2: susp_aw,
        seat_ratio: ratio(seat_aw, susp_aw),
        pelvis_aw_m_s2: wrms(&|r| r.pelvis_aw_m_s2),
        pelvis_vdv_m_s1_75: wheelvib_exposure::combine_vdv(&pelvis_vdv),
    }
}

/// What the presets are ranked by (lowest first; ties by peak strain, then name).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RankBy {
    /// Combined seat VDV.
    SeatVdv,
    /// Combined seat a_w.
    SeatAw,
    /// SEAT (seat a_w / suspension a_w, ISO 10326-1): the default.
    #[default]
    Seat,
    /// Combined pelvis VDV: the dose that reaches the body through the cushion.
    PelvisVdv,
    /// Peak |abdomen–pelvis strain| (ties by seat VDV).
    PeakStrain,
}

impl RankBy {
    /// Every choice.
    pub const ALL: [RankBy; 5] = [
        RankBy::SeatVdv,
        RankBy::SeatAw,
        RankBy::Seat,
        RankBy::PelvisVdv,
        RankBy::PeakStrain,
    ];

    /// The command-line spelling (`seat_vdv`, `seat_aw`, `seat`, `pelvis_vdv`, `peak_strain`).
    pub fn as_str(self) -> &'static str {
        match self {
            RankBy::SeatVdv => "seat_vdv",
            RankBy::SeatAw => "seat_aw",
            RankBy::Seat => "seat",
            RankBy::PelvisVdv => "pelvis_vdv",
            RankBy::PeakStrain => "peak_strain",
        }
    }

    /// Parses the [`RankBy::as_str`] spellings.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.as_str() == s)
    }

    fn describe(self) -> &'static str {
        match self {
            RankBy::SeatVdv => "combined seat VDV (lowest first), ties by peak strain, then name",
            RankBy::SeatAw => "combined seat a_w (lowest first), ties by peak strain, then name",
            RankBy::Seat => {
                "SEAT = seat a_w / suspension a_w (lowest first), ties by peak strain, then name"
            }
            RankBy::PelvisVdv => {
                "combined pelvis VDV (lowest first), ties by peak strain, then name"
            }
            RankBy::PeakStrain => {
                "peak abdomen-pelvis strain (lowest first), ties by seat VDV, then name"
            }
        }
    }

    fn key(self, m: &CombinedMetrics) -> (f64, f64) {
        match self {
            RankBy::SeatVdv => (m.seat_vdv_m_s1_75, m.peak_strain),
            RankBy::SeatAw => (m.seat_aw_m_s2, m.peak_strain),
            RankBy::Seat => (m.seat_ratio, m.peak_strain),
            RankBy::PelvisVdv => (m.pelvis_vdv_m_s1_75, m.peak_strain),
            RankBy::PeakStrain => (m.peak_strain, m.seat_vdv_m_s1_75),
        }
    }
}

/// One preset's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CushionResult {
    /// 1 = best.
    pub rank: usize,
    /// The preset.
    pub preset: CushionPreset,
    /// Per recording, in input order.
    pub recordings: Vec<RecordingMetrics>,
    /// Over all recordings.
    pub combined: CombinedMetrics,
    /// Pelvis/seat acceleration ratio over 0.5–20 Hz with its peak.
    pub transmissibility: RatioCurve,
}

/// The ranked comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CushionComparison {
    /// The ranking rule in words.
    pub criterion: String,
    /// The ranking rule.
    pub rank_by: RankBy,
    /// Recording names, in input order.
    pub recordings: Vec<String>,
    /// Best first.
    pub results: Vec<CushionResult>,
}

/// Lowest and highest frequency of the transmissibility curves (Hz).
pub const CURVE_RANGE_HZ: (f64, f64) = (0.5, 20.0);
/// Points of the transmissibility curves (0.01 Hz spacing).
pub const CURVE_POINTS: usize = 1951;

/// Runs every recording through every preset applied to `base` and ranks the presets.
pub fn compare_cushions(
    base: &Params,
    presets: &[CushionPreset],
    roads: &[RoadInput],
    settings: &StageSettings,
    rank_by: RankBy,
) -> Result<CushionComparison, PipelineError> {
    let mut results = Vec::with_capacity(presets.len());
    for preset in presets {
        let model = preset.apply(base)?.build()?;
        let recordings = roads
            .iter()
            .map(|r| run_recording(&model, r, settings))
            .collect::<Result<Vec<_>, _>>()?;
        let combined = combine(&recordings);
        let transmissibility = ratio_curve(
            &model,
            "pelvis",
            "seat",
            CURVE_RANGE_HZ.0,
            CURVE_RANGE_HZ.1,
            CURVE_POINTS,
        )?;
        results.push(CushionResult {
            rank: 0,
            preset: preset.clone(),
            recordings,
            combined,
            transmissibility,
        });
    }
    results.sort_by(|a, b| {
        let (ka, kb) = (rank_by.key(&a.combined), rank_by.key(&b.combined));
        ka.0.total_cmp(&kb.0)
            .then(ka.1.total_cmp(&kb.1))
            .then(a.preset.name.cmp(&b.preset.name))
    });
    for (i, r) in results.iter_mut().enumerate() {
        r.rank = i + 1;
    }
    Ok(CushionComparison {
        criterion: rank_by.describe().into(),
        rank_by,
        recordings: roads.iter().map(|r| r.name.clone()).collect(),
        results,
    })
}

mod load;

#[cfg(test)]
mod tests;
