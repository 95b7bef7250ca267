//! A synthetic field-trial record (`wheelvib synth field`): what a seat-pad accelerometer and
//! a sacrum (pelvis) accelerometer would log on a wheelchair rolling over a rough road.
//! Nothing here is measured.
//!
//! Recipe:
//! 1. A random road of ISO 8608 `class` at `speed_m_s`, the standard's spectrum continued
//!    to 20 cycles/m ([`FIELD_BAND_CYCLES_M`], so that the record holds motion up to 20 Hz
//!    at 1 m/s), on a fine grid of [`FINE_FACTOR`] × `fs_hz`; the rear tyre meets it
//!    `wheelbase / speed` later.
//! 2. The full road-driven model (`params`) solved on that grid from static equilibrium:
//!    the absolute vertical accelerations of the seat and the pelvis.
//! 3. A logger's time stamps: the nominal grid `i / fs_hz`, each sample late by a uniform
//!    random `0..jitter_s`, written to 1 µs; the accelerations linearly interpolated (on the
//!    fine grid) at those times.
//! 4. The readings an accelerometer gives, in g, up positive: `(a + g) / g` (gravity, a
//!    sensor at rest reads +1 g) plus a constant `bias_g` per channel plus white Gaussian
//!    noise of `noise_g` r.m.s., written to `resolution_g`.
//!
//! 5. With `gps`: a synthetic GPS track, `lat_deg` and `lon_deg`, of a receiver giving one
//!    fix a second (on the first row of each second; the rows between have no value, an
//!    empty cell, as loggers write it): the chair's path at
//!    `speed_m_s` along an arc of radius [`GPS_ARC_RADIUS_M`] from [`GPS_START_DEG`]
//!    (a park in Berlin), heading east and turning north, on a spherical Earth of radius
//!    6 371 km, written to 1e-7 degrees.
//!
//! Columns: `t_s`, `seat_acc_g`, `pelvis_acc_g` (then `lat_deg`, `lon_deg` with `gps`).

use std::f64::consts::PI;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use wheelvib_model::Params;
use wheelvib_solver::{InitialState, RoadDelay, Solver};
use wheelvib_wire::STANDARD_GRAVITY_M_S2;

use super::RoadClass;
use crate::SynthError;

/// The model is solved at this many times the record's rate.
pub const FINE_FACTOR: usize = 4;

/// Parameters of a field-style record.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldParams {
    /// Duration (s).
    pub duration_s: f64,
    /// Nominal sampling rate of the logger (Hz).
    pub fs_hz: f64,
    /// RNG seed (road, jitter, noise).
    pub seed: u64,
    /// Road class.
    pub class: RoadClass,
    /// Travel speed (m/s).
    pub speed_m_s: f64,
    /// Each time stamp is late by a uniform random `0..jitter_s` (s).
    pub jitter_s: f64,
    /// Sensor noise, r.m.s. (g), on each channel.
    pub noise_g: f64,
    /// Constant sensor bias of the seat pad (g).
    pub seat_bias_g: f64,
    /// Constant sensor bias of the pelvis sensor (g).
    pub pelvis_bias_g: f64,
    /// Readings are written to multiples of this (g; `1 / resolution_g` is rounded to an
    /// integer, e.g. 1e-5 g: five decimals).
    pub resolution_g: f64,
    /// The model that makes the record (the "subject").
    pub params: Params,
    /// Add the synthetic GPS track (`lat_deg`, `lon_deg`; step 5 of the recipe).
    pub gps: bool,
}

/// Where the synthetic GPS track starts, (latitude, longitude) in degrees.
pub const GPS_START_DEG: (f64, f64) = (52.516_3, 13.377_7);
/// Radius of the synthetic track's arc (m).
pub const GPS_ARC_RADIUS_M: f64 = 40.0;

/// `x` rounded to a multiple of `1 / per_unit`.
fn quantise(x: f64, per_unit: f64) -> f64 {
    (x * per_unit).round() / per_unit
}

/// The synthetic track's fix at time `t_s`: the position `speed · floor(t)` metres along
/// the arc (one fix a second), to 1e-7 degrees.
fn gps_fix(t_s: f64, speed_m_s: f64) -> (f64, f64) {
    const EARTH_M: f64 = 6_371_000.0;
    let s = speed_m_s * t_s.floor().max(0.0);
    let a = s / GPS_ARC_RADIUS_M;
    let (east, north) = (
        GPS_ARC_RADIUS_M * a.sin(),
        GPS_ARC_RADIUS_M * (1.0 - a.cos()),
    );
    let (lat0, lon0) = GPS_START_DEG;
    let lat = lat0 + (north / EARTH_M).to_degrees();
    let lon = lon0 + (east / (EARTH_M * lat0.to_radians().cos())).to_degrees();
    (quantise(lat, 1e7), quantise(lon, 1e7))
}

impl Default for FieldParams {
    fn default() -> Self {
        Self {
            duration_s: 60.0,
            fs_hz: 1000.0,
            seed: 0,
            class: RoadClass::C,
            speed_m_s: 1.0,
            jitter_s: 1e-4,
            noise_g: 0.002,
            seat_bias_g: 0.012,
            pelvis_bias_g: -0.008,
            resolution_g: 1e-5,
            params: Params::paper(),
            gps: false,
        }
    }
}

/// A field-style record: time stamps and named columns (in g).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldRecord {
    /// Time stamps (s), strictly increasing, jittered.
    pub t_s: Vec<f64>,
    /// `(column name, readings in g)`: `seat_acc_g`, `pelvis_acc_g`.
    pub columns: Vec<(String, Vec<f64>)>,
}

impl FieldRecord {
    /// Columns in file order, `t_s` first (for `wheelvib_ingest::write_columns`).
    pub fn named(&self) -> Vec<(&str, &[f64])> {
        std::iter::once(("t_s", self.t_s.as_slice()))
            .chain(self.columns.iter().map(|(n, v)| (n.as_str(), v.as_slice())))
            .collect()
    }
}

fn bad(name: &'static str, reason: String) -> SynthError {
    SynthError::Param { name, reason }
}

/// Spatial band of the field recipe's road (cycles/m): ISO 8608's band ends at 2.83
/// cycles/m, which at walking speed leaves nothing above 3 Hz; a wheelchair also meets the
/// pavement's texture, so the same `Gd(n)` law is continued to 20 cycles/m (wavelengths
/// down to 5 cm).
pub const FIELD_BAND_CYCLES_M: (f64, f64) = (0.011, 20.0);
/// Cosines of the field recipe's road, logarithmically spaced over the band.
pub const FIELD_COMPONENTS: usize = 1024;

/// The road under the front tyres at `rows` samples of `1 / fs_hz`: ISO 8608's
/// `Gd(n) = Gd(n0) (n / n0)^-2` (n0 = 0.1 cycles/m) over [`FIELD_BAND_CYCLES_M`], as
/// [`FIELD_COMPONENTS`] cosines at logarithmically spaced `n_i` with amplitude
/// `sqrt(2 Gd(n_i) Δn_i)` and a uniform random phase, each advanced from sample to sample by
/// a complex rotation (additions and multiplications only).
fn field_road(class: RoadClass, speed_m_s: f64, fs_hz: f64, rows: usize, seed: u64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    let (lo, hi) = FIELD_BAND_CYCLES_M;
    let r = (hi / lo).powf(1.0 / FIELD_COMPONENTS as f64);
    let n0 = 0.1;
    // (re, im) of each cosine's phasor, and of its rotation per sample.
    let mut z: Vec<(f64, f64)> = Vec::with_capacity(FIELD_COMPONENTS);
    let mut w: Vec<(f64, f64)> = Vec::with_capacity(FIELD_COMPONENTS);
    for i in 0..FIELD_COMPONENTS {
        let edge = lo * r.powi(i as i32);
        let ni = edge * r.sqrt();
        let dn = edge * (r - 1.0);
        let amp = (2.0 * class.gd_n0_m3() * (ni / n0).powi(-2) * dn).sqrt();
        let phase = rng.random_range(0.0..2.0 * PI);
        z.push((amp * phase.cos(), amp * phase.sin()));
        let step = 2.0 * PI * ni * speed_m_s / fs_hz;
        w.push((step.cos(), step.sin()));
    }
    let mut road = Vec::with_capacity(rows);
    for _ in 0..rows {
        road.push(z.iter().map(|c| c.0).sum());
        for (c, s) in z.iter_mut().zip(&w) {
            *c = (c.0 * s.0 - c.1 * s.1, c.0 * s.1 + c.1 * s.0);
        }
    }
    road
}

/// Makes the record (deterministic for given parameters).
pub fn synthesize_field(p: &FieldParams) -> Result<FieldRecord, SynthError> {
    let positive = |name: &'static str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(name, format!("must be a positive number, got {v}")))
        }
    };
    let fs = positive("fs_hz", p.fs_hz)?;
    let duration = positive("duration_s", p.duration_s)?;
    positive("speed_m_s", p.speed_m_s)?;
    positive("resolution_g", p.resolution_g)?;
    for (name, v) in [
        ("noise_g", p.noise_g),
        ("seat_bias_g", p.seat_bias_g.abs()),
        ("pelvis_bias_g", p.pelvis_bias_g.abs()),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(bad(name, format!("must be a finite number >= 0, got {v}")));
        }
    }
    if !(p.jitter_s.is_finite() && p.jitter_s >= 0.0 && p.jitter_s <= 0.5 / fs) {
        return Err(bad(
            "jitter_s",
            format!("must lie in 0..half a period ({} s)", 0.5 / fs),
        ));
    }
    let rows = (duration * fs).round() as usize + 1;
    if rows * FINE_FACTOR > 100_000_000 {
        return Err(bad("duration_s", "more than 1e8 samples".into()));
    }
    let model = p.params.build().map_err(|e| bad("params", e.to_string()))?;
    let solver_err = |e: wheelvib_solver::SolverError| bad("params", e.to_string());

    // 1. The road on the fine grid, one period longer than the record (for the jitter).
    let fine_hz = fs * FINE_FACTOR as f64;
    let fine_rows = ((duration + 1.0 / fs) * fine_hz).round() as usize + 1;
    let t_fine: Vec<f64> = (0..fine_rows).map(|i| i as f64 / fine_hz).collect();
    let road_m = field_road(p.class, p.speed_m_s, fine_hz, fine_rows, p.seed);
    let mut delay = RoadDelay::new(model.wheelbase_m(), Some(p.speed_m_s)).map_err(solver_err)?;
    let (front, rear) = delay.push(&t_fine, &road_m, None).map_err(solver_err)?;

    // 2. The full model, road-driven.
    let mut solver =
        Solver::new(&model, 1.0 / fine_hz, InitialState::StaticEquilibrium).map_err(solver_err)?;
    let idx = |m: &str| {
        model
            .mass_index(m)
            .ok_or_else(|| bad("params", format!("the model has no mass `{m}`")))
    };
    let (seat_i, pelvis_i) = (idx("seat")?, idx("pelvis")?);
    let mut seat = Vec::with_capacity(fine_rows);
    let mut pelvis = Vec::with_capacity(fine_rows);
    let window = (fine_hz as usize).max(2);
    for start in (0..fine_rows).step_by(window) {
        let end = (start + window).min(fine_rows);
        let (chunk, _) = solver
            .process(&t_fine[start..end], &front[start..end], &rear[start..end])
            .map_err(solver_err)?;
        seat.extend_from_slice(chunk.acc_m_s2(seat_i));
        pelvis.extend_from_slice(chunk.acc_m_s2(pelvis_i));
    }

    // 3. Jittered time stamps, 4. sensor readings.
    let mut rng = StdRng::seed_from_u64(p.seed ^ 0x5EA7_9AD5);
    let mut gauss = move || {
        // Box–Muller from two uniforms in (0, 1].
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    };
    let mut jitter = StdRng::seed_from_u64(p.seed ^ 0x7177_E55E);
    // x rounded to a multiple of 1 / per_unit, as the nearest double to that decimal.
    let per_g = (1.0 / p.resolution_g).round().max(1.0);
    let mut t_s = Vec::with_capacity(rows);
    let mut seat_g = Vec::with_capacity(rows);
    let mut pelvis_g = Vec::with_capacity(rows);
    let last = seat.len() - 1;
    for i in 0..rows {
        let t = quantise(i as f64 / fs + p.jitter_s * jitter.random::<f64>(), 1e6);
        let x = (t * fine_hz).clamp(0.0, last as f64);
        let j = (x.floor() as usize).min(last.saturating_sub(1));
        let w = x - j as f64;
        let at = |v: &[f64]| v[j] + (v[j + 1] - v[j]) * w;
        let reading = |a: f64, bias: f64, noise: f64| {
            quantise(
                (a + STANDARD_GRAVITY_M_S2) / STANDARD_GRAVITY_M_S2 + bias + noise,
                per_g,
            )
        };
        t_s.push(t);
        seat_g.push(reading(at(&seat), p.seat_bias_g, p.noise_g * gauss()));
        pelvis_g.push(reading(at(&pelvis), p.pelvis_bias_g, p.noise_g * gauss()));
    }
    let mut columns = vec![
        ("seat_acc_g".into(), seat_g),
        ("pelvis_acc_g".into(), pelvis_g),
    ];
    if p.gps {
        // A fix on the first row of each second, no value (an empty cell) on the others.
        let (mut lat, mut lon) = (vec![f64::NAN; t_s.len()], vec![f64::NAN; t_s.len()]);
        let mut last_second = None;
        for (k, &t) in t_s.iter().enumerate() {
            let second = t.floor() as i64;
            if last_second != Some(second) {
                last_second = Some(second);
                (lat[k], lon[k]) = gps_fix(t, p.speed_m_s);
            }
        }
        columns.push(("lat_deg".into(), lat));
        columns.push(("lon_deg".into(), lon));
    }
    Ok(FieldRecord { t_s, columns })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_record_is_plausible_and_deterministic() {
        let p = FieldParams {
            duration_s: 5.0,
            ..FieldParams::default()
        };
        let r = synthesize_field(&p).unwrap();
        assert_eq!(r.t_s.len(), 5001);
        // Written as short decimals: µs time stamps, 1e-5 g readings.
        assert!(
            r.t_s.iter().all(|t| format!("{t:?}").len() <= 10),
            "{:?}",
            &r.t_s[..5]
        );
        assert!(r.columns[0].1.iter().all(|v| format!("{v:?}").len() <= 8));
        assert!(r.t_s.windows(2).all(|w| w[1] > w[0]));
        let steps: Vec<f64> = r.t_s.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(steps.iter().any(|s| (s - 1e-3).abs() > 1e-5), "jittered");
        assert!(steps.iter().all(|s| (s - 1e-3).abs() <= 1e-4 + 2e-6));
        let seat = &r.columns[0].1;
        let mean = seat.iter().sum::<f64>() / seat.len() as f64;
        // +1 g of gravity plus the bias; the motion itself averages out.
        assert!((mean - 1.012).abs() < 0.01, "{mean}");
        assert!(seat.iter().any(|v| (v - mean).abs() > 0.05), "it moves");
        assert_eq!(synthesize_field(&p).unwrap(), r);
        assert!(
            synthesize_field(&FieldParams {
                jitter_s: 1.0,
                ..p.clone()
            })
            .is_err()
        );
    }

    #[test]
    fn the_gps_track_moves_at_the_travel_speed_once_a_second() {
        let p = FieldParams {
            duration_s: 10.0,
            gps: true,
            ..FieldParams::default()
        };
        let r = synthesize_field(&p).unwrap();
        let names: Vec<&str> = r.columns.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["seat_acc_g", "pelvis_acc_g", "lat_deg", "lon_deg"]);
        let (lat, lon) = (&r.columns[2].1, &r.columns[3].1);
        assert_eq!((lat[0], lon[0]), GPS_START_DEG);
        // One fix a second, on the first row of the second, 1 m apart along the arc.
        let fixes: Vec<usize> = (0..lat.len()).filter(|&k| !lat[k].is_nan()).collect();
        assert_eq!(fixes.len(), 11, "seconds 0 to 10");
        assert!(fixes.iter().all(|&k| !lon[k].is_nan()));
        for w in fixes.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert_eq!(r.t_s[b].floor(), r.t_s[a].floor() + 1.0);
            assert!(
                r.t_s[b - 1].floor() < r.t_s[b].floor(),
                "the first row of its second"
            );
            let dn = (lat[b] - lat[a]).to_radians() * 6_371_000.0;
            let de =
                (lon[b] - lon[a]).to_radians() * 6_371_000.0 * GPS_START_DEG.0.to_radians().cos();
            let d = (dn * dn + de * de).sqrt();
            assert!((d - 1.0).abs() < 0.01, "{d} m");
        }
        // The first columns are those of the record without GPS.
        let plain = synthesize_field(&FieldParams { gps: false, ..p }).unwrap();
        assert_eq!(plain.columns[..], r.columns[..2]);
    }
}
