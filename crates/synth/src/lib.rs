//! Synthetic road excitations (pure): the recipes behind `wheelvib synth` and the bundled
//! `datasets/`. Nothing here is measured data.
//!
//! - `sine`: the paper's case, `front_m = rear_m = A sin(2π f t)`, A = 5 mm, f = 2 Hz.
//! - `sweep`: `front_m = rear_m = A sin(φ(t))`, a logarithmic (default) or linear chirp
//!   from `f_start_hz` to `f_end_hz` (0.5–11 Hz) over the duration, A = 5 mm.
//! - `curb`: the wheel rolling off a 5 cm edge: `road_m` steps down by `amplitude_m`
//!   (a raised-cosine edge over `edge_m` = 5 cm of travel) at `feature_at_s`; `speed_m_s`
//!   constant, so the rear tyre meets it `wheelbase / speed` later.
//! - `threshold`: a 2 cm door threshold, a raised-cosine bump `feature_width_m` long.
//! - `iso8608`: a random road of class A, B or C: `Gd(n) = Gd(n0) (n/n0)^-2`,
//!   n0 = 0.1 cycles/m, Gd(n0) = 16e-6, 64e-6, 256e-6 m³ (geometric means of the class
//!   ranges), as a sum of `ISO_COMPONENTS` cosines, amplitude `sqrt(2 Gd(n_i) Δn)` and a
//!   uniform random phase each, n_i uniform over 0.011–2.83 cycles/m (ISO 8608's band).
//! - `cracks`: a pavement with cracks every `crack_spacing_m` metres: raised-cosine dips
//!   `amplitude_m` deep and `feature_width_m` wide.
//! - `route`: a short ride out of a building, placed by distance travelled ([`ROUTE`]): a
//!   smooth floor (ISO 8608 class A), a 2 cm door threshold at 2 m, rough pavement from 4 to
//!   12 m (class C roughness faded in and out over 0.5 m, plus a 5 mm crack every 1.5 m),
//!   then a curb drop of `amplitude_m` (default 15 cm) at 14 m onto the street.
//! - `field` ([`field`]): not a road but what accelerometers on the seat pad and the pelvis
//!   would log over an ISO 8608 road, from a full road-driven run of the model, with gravity,
//!   bias, noise and jittered time stamps.

pub mod field;
use std::f64::consts::PI;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use wheelvib_wire::{ExcitationChunk, Road};

mod error;

pub use error::SynthError;

/// ISO 8608 road class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoadClass {
    /// Very good.
    A,
    /// Good.
    B,
    /// Average.
    C,
}

impl RoadClass {
    /// Gd(n0) in m³ (geometric mean of the class range).
    pub fn gd_n0_m3(self) -> f64 {
        match self {
            RoadClass::A => 16e-6,
            RoadClass::B => 64e-6,
            RoadClass::C => 256e-6,
        }
    }
}

/// What to synthesise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SynthKind {
    /// Sine on both tyres.
    Sine,
    /// Chirp on both tyres.
    Sweep {
        /// Linear instead of logarithmic.
        linear: bool,
    },
    /// Curb drop.
    Curb,
    /// Door threshold bump.
    Threshold,
    /// ISO 8608 random road.
    Iso8608(RoadClass),
    /// Regularly spaced cracks.
    Cracks,
    /// Door threshold, rough pavement and a curb drop in one short ride.
    Route,
}

/// Parameters; `None` takes the kind's default (see [`SynthParams::resolved`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SynthParams {
    /// Duration (s).
    pub duration_s: Option<f64>,
    /// Sampling rate (Hz).
    pub fs_hz: Option<f64>,
    /// RNG seed (iso8608).
    pub seed: u64,
    /// Travel speed (m/s), for the `road_m` kinds.
    pub speed_m_s: Option<f64>,
    /// Amplitude, step, bump height or crack depth (m).
    pub amplitude_m: Option<f64>,
    /// Sine frequency (Hz).
    pub freq_hz: Option<f64>,
    /// Sweep start frequency (Hz).
    pub f_start_hz: Option<f64>,
    /// Sweep end frequency (Hz).
    pub f_end_hz: Option<f64>,
    /// Time at which the curb/threshold is met (s).
    pub feature_at_s: Option<f64>,
    /// Length of the threshold bump or crack width (m).
    pub feature_width_m: Option<f64>,
    /// Crack spacing (m).
    pub crack_spacing_m: Option<f64>,
}

/// Number of cosines of the ISO 8608 synthesis.
pub const ISO_COMPONENTS: usize = 1024;
/// ISO 8608 spatial-frequency band (cycles/m).
pub const ISO_BAND_CYCLES_M: (f64, f64) = (0.011, 2.83);
/// Length of the curb edge's smoothing (m).
pub const CURB_EDGE_M: f64 = 0.05;

/// Where the `route` kind's events are, by distance travelled (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Route {
    /// Start of the door threshold bump.
    pub threshold_at_m: f64,
    /// Its height.
    pub threshold_m: f64,
    /// Its length.
    pub threshold_len_m: f64,
    /// Where the rough pavement starts and ends.
    pub pavement_m: (f64, f64),
    /// Length over which its class C roughness fades in and out.
    pub pavement_fade_m: f64,
    /// Crack spacing, depth and width on the pavement.
    pub crack_spacing_m: f64,
    /// Crack depth.
    pub crack_depth_m: f64,
    /// Crack width.
    pub crack_width_m: f64,
    /// Where the curb drop is.
    pub curb_at_m: f64,
    /// Default curb drop (`amplitude_m`).
    pub curb_drop_m: f64,
}

/// The `route` kind's layout.
pub const ROUTE: Route = Route {
    threshold_at_m: 2.0,
    threshold_m: 0.02,
    threshold_len_m: 0.10,
    pavement_m: (4.0, 12.0),
    pavement_fade_m: 0.5,
    crack_spacing_m: 1.5,
    crack_depth_m: 0.005,
    crack_width_m: 0.02,
    curb_at_m: 14.0,
    curb_drop_m: 0.15,
};

/// The cosine components of an ISO 8608 road of `class`, drawn from `rng`.
fn iso_components(class: RoadClass, rng: &mut StdRng) -> Vec<(f64, f64, f64)> {
    let (n_lo, n_hi) = ISO_BAND_CYCLES_M;
    let dn = (n_hi - n_lo) / ISO_COMPONENTS as f64;
    let n0 = 0.1;
    (0..ISO_COMPONENTS)
        .map(|i| {
            let ni = n_lo + (i as f64 + 0.5) * dn;
            let gd = class.gd_n0_m3() * (ni / n0).powi(-2);
            let amp = (2.0 * gd * dn).sqrt();
            let phase = rng.random_range(0.0..2.0 * PI);
            (amp, 2.0 * PI * ni, phase)
        })
        .collect()
}

/// Height of a road of `comps` at distance `x` (m).
fn iso_height(comps: &[(f64, f64, f64)], x: f64) -> f64 {
    comps.iter().map(|(a, k, ph)| a * (k * x + ph).cos()).sum()
}

impl SynthParams {
    /// Fills every `None` with the kind's default.
    pub fn resolved(&self, kind: SynthKind) -> SynthParams {
        let (dur, amp) = match kind {
            SynthKind::Sine => (10.0, 0.005),
            SynthKind::Sweep { .. } => (30.0, 0.005),
            SynthKind::Curb => (5.0, 0.05),
            SynthKind::Threshold => (5.0, 0.02),
            SynthKind::Iso8608(_) => (30.0, f64::NAN),
            SynthKind::Cracks => (15.0, 0.005),
            SynthKind::Route => (20.0, ROUTE.curb_drop_m),
        };
        let width = match kind {
            SynthKind::Cracks => 0.02,
            _ => 0.10,
        };
        SynthParams {
            duration_s: Some(self.duration_s.unwrap_or(dur)),
            fs_hz: Some(self.fs_hz.unwrap_or(1000.0)),
            seed: self.seed,
            speed_m_s: Some(self.speed_m_s.unwrap_or(1.0)),
            amplitude_m: Some(self.amplitude_m.unwrap_or(amp)),
            freq_hz: Some(self.freq_hz.unwrap_or(2.0)),
            f_start_hz: Some(self.f_start_hz.unwrap_or(0.5)),
            f_end_hz: Some(self.f_end_hz.unwrap_or(11.0)),
            feature_at_s: Some(self.feature_at_s.unwrap_or(1.0)),
            feature_width_m: Some(self.feature_width_m.unwrap_or(width)),
            crack_spacing_m: Some(self.crack_spacing_m.unwrap_or(1.5)),
        }
    }
}

fn positive(name: &'static str, v: Option<f64>) -> Result<f64, SynthError> {
    match v {
        Some(x) if x.is_finite() && x > 0.0 => Ok(x),
        other => Err(SynthError::Param {
            name,
            reason: format!("must be a positive number, got {other:?}"),
        }),
    }
}

/// Raised-cosine step 0 → 1 over `u` in [0, 1].
fn smooth_step(u: f64) -> f64 {
    if u <= 0.0 {
        0.0
    } else if u >= 1.0 {
        1.0
    } else {
        0.5 * (1.0 - (PI * u).cos())
    }
}

/// Raised-cosine bump 0 → 1 → 0 over `u` in [0, 1].
fn bump(u: f64) -> f64 {
    if (0.0..=1.0).contains(&u) {
        0.5 * (1.0 - (2.0 * PI * u).cos())
    } else {
        0.0
    }
}

/// Synthesises a recording. Deterministic for a given kind, parameters and seed.
pub fn synthesize(kind: SynthKind, params: &SynthParams) -> Result<ExcitationChunk, SynthError> {
    let p = params.resolved(kind);
    let duration_s = positive("duration_s", p.duration_s)?;
    let fs_hz = positive("fs_hz", p.fs_hz)?;
    let v = positive("speed_m_s", p.speed_m_s)?;
    let n = (duration_s * fs_hz).round() as usize + 1;
    if n > 100_000_000 {
        return Err(SynthError::Param {
            name: "duration_s",
            reason: "more than 1e8 samples".into(),
        });
    }
    let t_s: Vec<f64> = (0..n).map(|i| i as f64 / fs_hz).collect();
    let both = |y: Vec<f64>| Road::FrontRear {
        front_m: y.clone(),
        rear_m: y,
    };
    let with_speed = |road_m: Vec<f64>| Road::RoadSpeed {
        road_m,
        speed_m_s: Some(vec![v; n]),
    };
    let road = match kind {
        SynthKind::Sine => {
            let a = positive("amplitude_m", p.amplitude_m)?;
            let f = positive("freq_hz", p.freq_hz)?;
            both(t_s.iter().map(|t| a * (2.0 * PI * f * t).sin()).collect())
        }
        SynthKind::Sweep { linear } => {
            let a = positive("amplitude_m", p.amplitude_m)?;
            let f0 = positive("f_start_hz", p.f_start_hz)?;
            let f1 = positive("f_end_hz", p.f_end_hz)?;
            let phase = |t: f64| {
                if linear || (f1 - f0).abs() < 1e-12 {
                    2.0 * PI * (f0 * t + 0.5 * (f1 - f0) / duration_s * t * t)
                } else {
                    let k = (f1 / f0).ln() / duration_s;
                    2.0 * PI * f0 * ((k * t).exp() - 1.0) / k
                }
            };
            both(t_s.iter().map(|&t| a * phase(t).sin()).collect())
        }
        SynthKind::Curb => {
            let h = positive("amplitude_m", p.amplitude_m)?;
            let x0 = p.feature_at_s.unwrap_or(1.0) * v;
            with_speed(
                t_s.iter()
                    .map(|t| 0.0 - h * smooth_step((v * t - x0) / CURB_EDGE_M))
                    .collect(),
            )
        }
        SynthKind::Threshold => {
            let h = positive("amplitude_m", p.amplitude_m)?;
            let w = positive("feature_width_m", p.feature_width_m)?;
            let x0 = p.feature_at_s.unwrap_or(1.0) * v;
            with_speed(t_s.iter().map(|t| h * bump((v * t - x0) / w)).collect())
        }
        SynthKind::Cracks => {
            let depth = positive("amplitude_m", p.amplitude_m)?;
            let w = positive("feature_width_m", p.feature_width_m)?;
            let spacing = positive("crack_spacing_m", p.crack_spacing_m)?;
            if w >= spacing {
                return Err(SynthError::Param {
                    name: "feature_width_m",
                    reason: "must be smaller than the crack spacing".into(),
                });
            }
            let x0 = p.feature_at_s.unwrap_or(1.0) * v;
            with_speed(
                t_s.iter()
                    .map(|t| {
                        let x = v * t - x0;
                        if x < 0.0 {
                            return 0.0;
                        }
                        0.0 - depth * bump(x.rem_euclid(spacing) / w)
                    })
                    .collect(),
            )
        }
        SynthKind::Iso8608(class) => {
            let mut rng = StdRng::seed_from_u64(p.seed);
            let comps = iso_components(class, &mut rng);
            with_speed(t_s.iter().map(|t| iso_height(&comps, v * t)).collect())
        }
        SynthKind::Route => {
            let drop = positive("amplitude_m", p.amplitude_m)?;
            let r = ROUTE;
            let mut rng = StdRng::seed_from_u64(p.seed);
            let floor = iso_components(RoadClass::A, &mut rng);
            let rough = iso_components(RoadClass::C, &mut rng);
            let (p0, p1) = r.pavement_m;
            with_speed(
                t_s.iter()
                    .map(|t| {
                        let x = v * t;
                        let mut y = iso_height(&floor, x);
                        y += r.threshold_m * bump((x - r.threshold_at_m) / r.threshold_len_m);
                        if x > p0 && x < p1 {
                            let fade = smooth_step((x - p0) / r.pavement_fade_m)
                                * smooth_step((p1 - x) / r.pavement_fade_m);
                            y += fade * iso_height(&rough, x);
                            y -= r.crack_depth_m
                                * bump((x - p0).rem_euclid(r.crack_spacing_m) / r.crack_width_m);
                        }
                        y - drop * smooth_step((x - r.curb_at_m) / CURB_EDGE_M)
                    })
                    .collect(),
            )
        }
    };
    Ok(ExcitationChunk {
        t_s,
        road,
        gps: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn road(c: &ExcitationChunk) -> &[f64] {
        match &c.road {
            Road::RoadSpeed { road_m, .. } => road_m,
            Road::FrontRear { front_m, .. } => front_m,
            Road::Acceleration { .. } => panic!("synthetic roads are roads"),
        }
    }

    #[test]
    fn sine_is_the_papers_case() {
        let c = synthesize(SynthKind::Sine, &SynthParams::default()).unwrap();
        assert_eq!(c.len(), 10_001);
        let y = road(&c);
        let max = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!((max - 0.005).abs() < 1e-9, "{max}");
        // t = 0.125 s is a crest of a 2 Hz sine.
        assert!((y[125] - 0.005).abs() < 1e-12);
    }

    #[test]
    fn curb_drops_by_five_cm_and_threshold_rises_two() {
        let c = synthesize(SynthKind::Curb, &SynthParams::default()).unwrap();
        let y = road(&c);
        assert_eq!(y[0], 0.0);
        assert!((y[y.len() - 1] + 0.05).abs() < 1e-12);
        let c = synthesize(SynthKind::Threshold, &SynthParams::default()).unwrap();
        let max = road(&c).iter().fold(0.0f64, |m, v| m.max(*v));
        assert!((max - 0.02).abs() < 1e-6, "{max}");
        assert_eq!(*road(&c).last().unwrap(), 0.0);
    }

    #[test]
    fn iso8608_variance_matches_the_psd_and_classes_scale() {
        // Variance of a sum of cosines = Σ a_i²/2 = ∫ Gd(n) dn over the band.
        let (lo, hi) = ISO_BAND_CYCLES_M;
        let expected_var = 16e-6 * 0.01 * (1.0 / lo - 1.0 / hi);
        let p = SynthParams {
            duration_s: Some(600.0),
            fs_hz: Some(100.0),
            seed: 1,
            ..Default::default()
        };
        let c = synthesize(SynthKind::Iso8608(RoadClass::A), &p).unwrap();
        let y = road(&c);
        let mean = y.iter().sum::<f64>() / y.len() as f64;
        let var = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / y.len() as f64;
        // A 600 m record of a 1/n² road: within 50 % of the theoretical variance.
        assert!(
            (var / expected_var - 1.0).abs() < 0.5,
            "var {var} vs {expected_var}"
        );
        let cb = synthesize(SynthKind::Iso8608(RoadClass::B), &p).unwrap();
        let ratio = road(&cb)[123] / y[123];
        assert!(
            (ratio - 2.0).abs() < 1e-9,
            "class B is twice class A in amplitude: {ratio}"
        );
        // Same seed, same road.
        assert_eq!(synthesize(SynthKind::Iso8608(RoadClass::A), &p).unwrap(), c);
    }

    #[test]
    fn cracks_are_regular_dips() {
        let c = synthesize(SynthKind::Cracks, &SynthParams::default()).unwrap();
        let y = road(&c);
        let dips: Vec<usize> = (1..y.len() - 1)
            .filter(|&i| y[i] < -0.004 && y[i] <= y[i - 1] && y[i] < y[i + 1])
            .collect();
        assert!(dips.len() >= 9, "{dips:?}");
        for w in dips.windows(2) {
            assert_eq!(w[1] - w[0], 1500, "1.5 m at 1 m/s and 1 kHz");
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        let p = SynthParams {
            fs_hz: Some(0.0),
            ..Default::default()
        };
        assert!(matches!(
            synthesize(SynthKind::Sine, &p),
            Err(SynthError::Param { name: "fs_hz", .. })
        ));
    }
}

/// One bundled dataset: file name, recipe and the `wheelvib synth` command that makes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BundledDataset {
    /// File name inside `datasets/`.
    pub file: &'static str,
    /// Kind.
    pub kind: SynthKind,
    /// Parameters.
    pub params: SynthParams,
    /// The equivalent command line.
    pub command: &'static str,
}

/// The recipes of the bundled `datasets/` (all synthetic).
pub fn bundled_datasets() -> Vec<BundledDataset> {
    let d = SynthParams::default();
    let seeded = SynthParams { seed: 8608, ..d };
    let b = |file, kind, params, command| BundledDataset {
        file,
        kind,
        params,
        command,
    };
    vec![
        b(
            "sine_2hz_5mm.csv",
            SynthKind::Sine,
            d,
            "wheelvib synth sine --out datasets/sine_2hz_5mm.csv",
        ),
        b(
            "sweep_0p5_11hz.csv",
            SynthKind::Sweep { linear: false },
            d,
            "wheelvib synth sweep --out datasets/sweep_0p5_11hz.csv",
        ),
        b(
            "curb_drop_5cm.csv",
            SynthKind::Curb,
            d,
            "wheelvib synth curb --out datasets/curb_drop_5cm.csv",
        ),
        b(
            "door_threshold_2cm.csv",
            SynthKind::Threshold,
            d,
            "wheelvib synth threshold --out datasets/door_threshold_2cm.csv",
        ),
        b(
            "iso8608_class_a.csv",
            SynthKind::Iso8608(RoadClass::A),
            seeded,
            "wheelvib synth iso8608 --class A --seed 8608 --out datasets/iso8608_class_a.csv",
        ),
        b(
            "iso8608_class_b.csv",
            SynthKind::Iso8608(RoadClass::B),
            seeded,
            "wheelvib synth iso8608 --class B --seed 8608 --out datasets/iso8608_class_b.csv",
        ),
        b(
            "iso8608_class_c.csv",
            SynthKind::Iso8608(RoadClass::C),
            seeded,
            "wheelvib synth iso8608 --class C --seed 8608 --out datasets/iso8608_class_c.csv",
        ),
        b(
            "pavement_cracks.csv",
            SynthKind::Cracks,
            d,
            "wheelvib synth cracks --out datasets/pavement_cracks.csv",
        ),
        b(
            "route_threshold_pavement_curb.csv",
            SynthKind::Route,
            seeded,
            "wheelvib synth route --seed 8608 --out datasets/route_threshold_pavement_curb.csv",
        ),
    ]
}

/// A bundled field-style dataset ([`field`]): file name, the parameter file of its
/// synthetic subject (inside `datasets/`), the recipe and the `wheelvib synth` command.
#[derive(Debug, Clone, PartialEq)]
pub struct BundledField {
    /// File name inside `datasets/`.
    pub file: &'static str,
    /// Model parameter file of the subject, inside `datasets/`.
    pub subject: &'static str,
    /// The recipe; its `params` are replaced by the subject file's.
    pub recipe: field::FieldParams,
    /// The equivalent command line.
    pub command: &'static str,
}

/// The recipes of the bundled field-style datasets (synthetic).
pub fn bundled_field_datasets() -> Vec<BundledField> {
    vec![
        BundledField {
            file: "field_seat_pad_class_c.csv",
            subject: "field_subject.toml",
            recipe: field::FieldParams::default(),
            command: "wheelvib synth field --params datasets/field_subject.toml --out datasets/field_seat_pad_class_c.csv",
        },
        BundledField {
            file: "field_seat_pad_class_c_gps.csv",
            subject: "field_subject.toml",
            recipe: field::FieldParams {
                gps: true,
                ..field::FieldParams::default()
            },
            command: "wheelvib synth field --gps --params datasets/field_subject.toml --out datasets/field_seat_pad_class_c_gps.csv",
        },
    ]
}
