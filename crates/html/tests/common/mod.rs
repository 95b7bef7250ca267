//! A synthetic review shared by the integration tests: deterministic, shaped like a field
//! trial (a loop route, labelled segments at two locations, alarms, windows).

use wheelvib_html::{
    AlarmRow, Iso5982Fit, MetricRow, ParameterSet, RecordingReview, Review, RoutePoint, SegmentRow,
    StrainLevels, WindowPoint,
};

/// A small deterministic generator (xorshift64*), uniform in [0, 1).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub const LABELS: [&str; 8] = [
    "smooth asphalt",
    "gravel path",
    "kerb ramp",
    "cobbles",
    "grass",
    "door threshold",
    "lift",
    "tactile paving",
];

/// One recording of `duration_s` seconds: a window per second, a GPS fix every 0.5 s, a
/// labelled segment every 36 s at `seat` and at `head`, an alarm every 7.2 s.
pub fn recording(index: usize, duration_s: f64, measured: bool) -> RecordingReview {
    let mut rng = Rng::new(index as u64 + 1);
    let n_windows = duration_s as usize;
    let windows: Vec<WindowPoint> = (0..n_windows)
        .map(|i| {
            let t = i as f64 + 1.0;
            let predicted = 0.35 + 0.25 * (t / 300.0).sin().abs() + 0.15 * rng.next();
            let strain = 0.01
                + 0.06 * rng.next().powi(3)
                + if rng.next() > 0.995 {
                    0.4 * rng.next()
                } else {
                    0.0
                };
            WindowPoint {
                t_end_s: t,
                measured_rms_m_s2: measured.then(|| predicted * (0.85 + 0.3 * rng.next())),
                predicted_rms_m_s2: predicted,
                peak_strain: strain,
            }
        })
        .collect();
    let (lat0, lon0) = (52.5200 + index as f64 * 0.003, 13.4050);
    let route: Vec<RoutePoint> = (0..2 * n_windows)
        .map(|i| {
            let t = i as f64 * 0.5;
            let phase = t / duration_s * std::f64::consts::TAU;
            RoutePoint {
                t_s: t,
                lat_deg: lat0
                    + 0.004 * phase.sin()
                    + 0.0008 * (5.0 * phase).sin()
                    + 4e-6 * rng.next(),
                lon_deg: lon0 + 0.007 * (1.0 - phase.cos()) + 6e-6 * rng.next(),
                aw_m_s2: windows[(i / 2).min(n_windows - 1)].predicted_rms_m_s2,
            }
        })
        .collect();
    let mut segments = Vec::new();
    let slots = (duration_s / 36.0) as usize;
    for k in 0..slots {
        let start_s = k as f64 * 36.0 + 3.0;
        let end_s = start_s + 10.0 + 20.0 * rng.next();
        let label = LABELS[(k * 7 + k / 3) % LABELS.len()];
        for (location, gain) in [("seat", 1.0), ("head", 0.8)] {
            let aw = gain * (0.3 + 0.9 * rng.next());
            segments.push(SegmentRow {
                label: label.to_owned(),
                start_s,
                end_s,
                location: location.to_owned(),
                aw_m_s2: aw,
                mtvv_m_s2: aw * (1.3 + rng.next()),
                vdv_m_s1_75: aw * (end_s - start_s).powf(0.25) * (1.1 + 0.5 * rng.next()),
                crest_factor: 3.0 + 4.0 * rng.next(),
                peak_strain: (location == "seat").then(|| 0.02 + 0.1 * rng.next()),
                dz_m_s2: (location == "seat").then(|| 5.0 + 30.0 * rng.next()),
                tags: vec![
                    ("surface".to_owned(), label.to_owned()),
                    ("weather".to_owned(), "dry".to_owned()),
                ],
            });
        }
    }
    let n_alarms = (duration_s / 7.2) as usize;
    let alarms: Vec<AlarmRow> = (0..n_alarms)
        .map(|i| {
            let (kind, level, value) = match i % 5 {
                0 => ("strain", "critical", 0.45),
                1 | 2 => ("strain", "warning", 0.12),
                3 => ("vdv", "warning", 9.4),
                _ => ("a8", "warning", 0.52),
            };
            AlarmRow {
                t_s: i as f64 * 7.2 + 1.0,
                kind: kind.to_owned(),
                level: level.to_owned(),
                location: "seat".to_owned(),
                value,
                message: format!("{kind} {value} crossed the {level} level"),
            }
        })
        .collect();
    let metrics = ["seat", "pelvis", "head"]
        .iter()
        .enumerate()
        .map(|(j, &location)| MetricRow {
            location: location.to_owned(),
            aw_m_s2: 0.6 - 0.1 * j as f64,
            mtvv_m_s2: 1.4 - 0.2 * j as f64,
            vdv_m_s1_75: 8.0 + index as f64 * 0.7 - j as f64,
            crest_factor: 5.1,
            a8_m_s2: 0.45 + 0.02 * index as f64,
            peak_strain: (location == "pelvis").then_some(0.44),
        })
        .collect();
    RecordingReview {
        trial: format!("trial-{:02}", index / 4 + 1),
        chair: format!("chair-{}", index % 4 + 1),
        duration_s,
        metrics,
        segments,
        alarms,
        windows,
        route,
    }
}

/// `n` recordings of `duration_s` each; every other one has a measured channel.
pub fn review(n: usize, duration_s: f64) -> Review {
    Review {
        title: "Field trial review".to_owned(),
        software_version: "0.1.0".to_owned(),
        settings: vec![
            ("window_s".to_owned(), "1".to_owned()),
            ("weighting".to_owned(), "Wk".to_owned()),
            ("alarms.strain_warning".to_owned(), "0.10".to_owned()),
            ("alarms.strain_critical".to_owned(), "0.42".to_owned()),
        ],
        parameter_set: ParameterSet {
            name: "adult-50th".to_owned(),
            iso5982_fit: Some(Iso5982Fit {
                f_min_hz: 0.5,
                f_max_hz: 20.0,
                fit_pct: 81.2,
                r_squared: 0.964,
                rms_error_pct: 6.3,
                max_abs_error: 0.12,
                within_band: Some(true),
            }),
        },
        strain_levels: StrainLevels::default(),
        recordings: (0..n)
            .map(|i| recording(i, duration_s, i % 2 == 0))
            .collect(),
    }
}
