//! One stream's exposure meters and alarms together.

use crate::alarm::{Alarm, AlarmLevel, ExposureRow};
use crate::engine::{AlarmConfig, AlarmEngine, ExposureKind, Latch, exposure_alarm};
use crate::meter::{EnergyMeter, ExposureMeter, Sums, window_len};
use crate::weighting::{Weighting, WeightingFilter, process_many};
use crate::{A8_REFERENCE_S, ExposureError};

/// VDV and A(8) latches of one location, on transformed values that need no root per
/// sample: `Σ a_w⁴` for VDV, `Σ a_w² / n` (= a_w²) for A(8).
#[derive(Debug, Clone)]
struct LocationLatches {
    vdv: [Latch; 2],
    a8: [Latch; 2],
}

/// Wk meters for several locations of one stream, strain alarms, and per-location VDV and
/// projected-A(8) alarms, all evaluated sample by sample (so the result does not depend on
/// how the samples are split into pushes).
///
/// Exposure alarms are evaluated for every location (the message starts with its name);
/// the EU directive's values refer to the seat. The projected A(8) (a_w so far ×
/// √(daily_exposure_s / 8 h)) is watched only from the sample that completes the first
/// τ = 1 s running window (`round(fs)` samples): the r.m.s. of a shorter stretch says nothing
/// about the ride's rate. The running VDV is a cumulative dose and is watched from the start.
#[derive(Debug, Clone)]
pub struct ExposureTracker {
    cfg: AlarmConfig,
    meters: Vec<ExposureMeter>,
    /// Per meter: its alarm latches, or `None` for a metrics-only location.
    latches: Vec<Option<LocationLatches>>,
    strain: AlarmEngine,
    a8_min_samples: u64,
    /// Energy meters (`Σ a_w²` only) whose filters run beside the meters'.
    energy: Vec<EnergyMeter>,
    /// Per meter, then per energy meter: the weighted samples of the block being pushed.
    weighted: Vec<Vec<f64>>,
}

/// The VDV or A(8) alarm a latch has just raised, with the value from `sums` (its root
/// taken here). Out of line and cold: the per-sample loop only compares sums with the
/// latches' transformed thresholds, and the roots stay out of it (inlined, the compiler
/// computed a root every sample).
#[cold]
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn raised_alarm(
    t_s: f64,
    kind: ExposureKind,
    level: AlarmLevel,
    sums: Sums,
    dt_s: f64,
    threshold: f64,
    location: &str,
    daily_s: f64,
) -> Alarm {
    let value = match kind {
        ExposureKind::Vdv => sums.vdv_m_s1_75(dt_s),
        ExposureKind::A8 => sums.projected_a8_m_s2(daily_s),
    };
    exposure_alarm(t_s, kind, level, value, threshold, location, daily_s)
}

/// Metrics-only meters accumulated side by side in [`ExposureTracker::push_with_energy`].
const METER_LANES: usize = 4;

/// [`ExposureMeter::accumulate_blocks`] of `meters` (exactly `K` of them; otherwise one
/// after the other) with their weighted blocks.
fn side_by_side<const K: usize>(meters: &mut [&mut ExposureMeter], ys: &[&[f64]]) {
    if let Ok(group) = <&mut [&mut ExposureMeter; K]>::try_from(&mut *meters) {
        let ys: [&[f64]; K] = std::array::from_fn(|k| ys[k]);
        ExposureMeter::accumulate_blocks(group, ys);
        return;
    }
    for (m, y) in meters.iter_mut().zip(ys) {
        m.accumulate_block(y);
    }
}

impl ExposureTracker {
    /// Tracker with a Wk meter (vertical axis, k = 1) and exposure alarms for each of
    /// `locations`.
    ///
    /// # Errors
    /// [`ExposureError::InvalidConfig`] for a bad `cfg`; sampling-rate errors as
    /// [`crate::WeightingFilter::new`].
    pub fn new(cfg: &AlarmConfig, fs_hz: f64, locations: &[&str]) -> Result<Self, ExposureError> {
        Self::with_metric_locations(cfg, fs_hz, locations, &[])
    }

    /// Tracker with a Wk meter and exposure alarms for each of `alarm_locations`, then a
    /// Wk meter without alarms for each of `metric_locations`: the meters (and the
    /// accelerations [`ExposureTracker::push`] takes) are in that order. One tracker for
    /// all of a stream's locations lets their filters run side by side.
    ///
    /// # Errors
    /// As [`ExposureTracker::new`].
    pub fn with_metric_locations(
        cfg: &AlarmConfig,
        fs_hz: f64,
        alarm_locations: &[&str],
        metric_locations: &[&str],
    ) -> Result<Self, ExposureError> {
        Self::build(cfg, fs_hz, alarm_locations, metric_locations, false)
    }

    /// [`ExposureTracker::with_metric_locations`] with band-limited meters
    /// ([`ExposureMeter::band_limited`]): the same tracker at and above
    /// [`Weighting::min_fs_hz`]; below it (down to [`Weighting::min_band_limited_fs_hz`])
    /// the weighting's band ends at `fs_hz / 2.5` and every row says so
    /// (`band_limit_hz`).
    ///
    /// # Errors
    /// [`ExposureError::InvalidConfig`] for a bad `cfg`; sampling-rate errors as
    /// [`crate::WeightingFilter::band_limited`].
    pub fn band_limited(
        cfg: &AlarmConfig,
        fs_hz: f64,
        alarm_locations: &[&str],
        metric_locations: &[&str],
    ) -> Result<Self, ExposureError> {
        Self::build(cfg, fs_hz, alarm_locations, metric_locations, true)
    }

    fn build(
        cfg: &AlarmConfig,
        fs_hz: f64,
        alarm_locations: &[&str],
        metric_locations: &[&str],
        band_limited: bool,
    ) -> Result<Self, ExposureError> {
        Self::with_weightings(
            cfg,
            fs_hz,
            alarm_locations,
            metric_locations,
            band_limited,
            &|_| Weighting::Wk,
        )
    }

    /// The general constructor: [`ExposureTracker::with_metric_locations`] (or, with
    /// `band_limited`, [`ExposureTracker::band_limited`]) with the weighting of each
    /// location given by `weighting_of` instead of Wk everywhere. A location's samples may
    /// come pre-multiplied by a factor `k` (the weightings are linear): its alarms then
    /// watch `k a_w` and `k VDV`, as the EU Directive does for the horizontal axes.
    ///
    /// # Errors
    /// As [`ExposureTracker::band_limited`].
    pub fn with_weightings(
        cfg: &AlarmConfig,
        fs_hz: f64,
        alarm_locations: &[&str],
        metric_locations: &[&str],
        band_limited: bool,
        weighting_of: &dyn Fn(&str) -> Weighting,
    ) -> Result<Self, ExposureError> {
        let meter = |loc: &str| {
            if band_limited {
                ExposureMeter::band_limited(loc, weighting_of(loc), fs_hz)
            } else {
                ExposureMeter::new(loc, weighting_of(loc), fs_hz)
            }
        };
        let strain = AlarmEngine::new(*cfg)?;
        let dt_s = 1.0 / fs_hz;
        let h = cfg.hysteresis;
        // vdv > thr  <=>  Σ a_w⁴ > thr⁴ / dt ;  A8_proj > thr  <=>  a_w² > thr² T0 / T_exp.
        let vdv_latch = |thr: f64| Latch::new(thr.powi(4) / dt_s, (h * thr).powi(4) / dt_s);
        let a8_scale = A8_REFERENCE_S / cfg.daily_exposure_s;
        let a8_latch =
            |thr: f64| Latch::new(thr * thr * a8_scale, (h * thr) * (h * thr) * a8_scale);
        let n = alarm_locations.len() + metric_locations.len();
        let mut meters = Vec::with_capacity(n);
        let mut latches = Vec::with_capacity(n);
        for loc in alarm_locations {
            meters.push(meter(loc)?);
            latches.push(Some(LocationLatches {
                vdv: [
                    vdv_latch(cfg.vdv_action_m_s1_75),
                    vdv_latch(cfg.vdv_limit_m_s1_75),
                ],
                a8: [a8_latch(cfg.a8_action_m_s2), a8_latch(cfg.a8_limit_m_s2)],
            }));
        }
        for loc in metric_locations {
            meters.push(meter(loc)?);
            latches.push(None);
        }
        Ok(Self {
            cfg: *cfg,
            meters,
            latches,
            strain,
            a8_min_samples: window_len(fs_hz) as u64,
            energy: Vec::new(),
            weighted: vec![Vec::new(); n],
        })
    }

    /// Feeds one block: sample times, the unweighted vertical acceleration of each location
    /// (in the order given to [`ExposureTracker::new`]) and the abdomen–pelvis strain (or an
    /// empty slice to skip strain alarms). Returns the alarms raised, in time order.
    ///
    /// # Errors
    /// [`ExposureError::LocationCount`] or [`ExposureError::LengthMismatch`]; nothing is
    /// consumed then.
    pub fn push(
        &mut self,
        t_s: &[f64],
        acc_by_location: &[&[f64]],
        strain: &[f64],
    ) -> Result<Vec<Alarm>, ExposureError> {
        self.push_with_energy(t_s, acc_by_location, &[], strain)
    }

    /// [`ExposureTracker::push`] that also feeds the energy meters
    /// ([`ExposureTracker::with_energy_meters`]): `energy_acc[k]` is energy meter `k`'s
    /// unweighted acceleration, of the same length as `t_s`. All filters run side by side.
    ///
    /// # Errors
    /// As [`ExposureTracker::push`], and [`ExposureError::LocationCount`] for a count of
    /// energy inputs other than the energy meters'; nothing is consumed then.
    pub fn push_with_energy(
        &mut self,
        t_s: &[f64],
        acc_by_location: &[&[f64]],
        energy_acc: &[&[f64]],
        strain: &[f64],
    ) -> Result<Vec<Alarm>, ExposureError> {
        if acc_by_location.len() != self.meters.len() {
            return Err(ExposureError::LocationCount {
                expected: self.meters.len(),
                got: acc_by_location.len(),
            });
        }
        if energy_acc.len() != self.energy.len() {
            return Err(ExposureError::LocationCount {
                expected: self.energy.len(),
                got: energy_acc.len(),
            });
        }
        let n = t_s.len();
        for acc in acc_by_location.iter().chain(energy_acc) {
            if acc.len() != n {
                return Err(ExposureError::LengthMismatch {
                    what: "acceleration",
                    expected: n,
                    got: acc.len(),
                });
            }
        }
        if !strain.is_empty() && strain.len() != n {
            return Err(ExposureError::LengthMismatch {
                what: "strain",
                expected: n,
                got: strain.len(),
            });
        }
        // Every location's block is weighted first, the filters side by side.
        let mut filters: Vec<&mut WeightingFilter> = self
            .meters
            .iter_mut()
            .map(ExposureMeter::filter_mut)
            .chain(self.energy.iter_mut().map(EnergyMeter::filter_mut))
            .collect();
        let inputs: Vec<&[f64]> = acc_by_location.iter().chain(energy_acc).copied().collect();
        process_many(&mut filters, &inputs, &mut self.weighted);
        let (weighted, energy_weighted) = self.weighted.split_at(self.meters.len());
        for (m, w) in self.energy.iter_mut().zip(energy_weighted) {
            m.accumulate_block(w);
        }
        let levels = [AlarmLevel::Warning, AlarmLevel::Critical];
        let vdv_thr = [self.cfg.vdv_action_m_s1_75, self.cfg.vdv_limit_m_s1_75];
        let a8_thr = [self.cfg.a8_action_m_s2, self.cfg.a8_limit_m_s2];
        let daily_s = self.cfg.daily_exposure_s;
        let a8_min_samples = self.a8_min_samples;
        // Each alarm with its sample and its source (0 strain, 1 + k meter k), so that the
        // sources can run one after the other and the alarms still come out in time order
        // (within a sample: strain, then the locations in order).
        let mut tagged: Vec<(usize, usize, Alarm)> = Vec::new();
        let mut raised = Vec::new();
        // Most blocks raise no strain alarm, and one pass over them says so.
        if !self.strain.strain_quiet(strain) {
            for (i, (&t, &s)) in t_s.iter().zip(strain).enumerate() {
                self.strain.strain_one(t, s, &mut raised);
                if !raised.is_empty() {
                    tagged.extend(raised.drain(..).map(|a| (i, 0, a)));
                }
            }
        }
        // The meters with alarms one by one, their latches checked after every sample; the
        // metrics-only meters side by side, up to four at a time (their running sums then
        // overlap instead of running one after the other).
        let (mut plain, mut plain_weighted) = (Vec::new(), Vec::new());
        for (k, ((meter, latch), weighted)) in self
            .meters
            .iter_mut()
            .zip(&mut self.latches)
            .zip(weighted)
            .enumerate()
        {
            let Some(latch) = latch else {
                plain.push(meter);
                plain_weighted.push(weighted.as_slice());
                continue;
            };
            let dt_s = meter.dt_s();
            let location = meter.location().to_string();
            meter.accumulate_block_with(weighted, |i, sums| {
                // Projected A(8) is watched only once a full τ = 1 s window has been seen.
                let aw2 = if sums.n >= a8_min_samples {
                    sums.aw2()
                } else {
                    0.0
                };
                for j in 0..2 {
                    if latch.vdv[j].update(sums.sum4) {
                        let a = raised_alarm(
                            t_s[i],
                            ExposureKind::Vdv,
                            levels[j],
                            sums,
                            dt_s,
                            vdv_thr[j],
                            &location,
                            daily_s,
                        );
                        tagged.push((i, 1 + k, a));
                    }
                }
                for j in 0..2 {
                    if latch.a8[j].update(aw2) {
                        let a = raised_alarm(
                            t_s[i],
                            ExposureKind::A8,
                            levels[j],
                            sums,
                            dt_s,
                            a8_thr[j],
                            &location,
                            daily_s,
                        );
                        tagged.push((i, 1 + k, a));
                    }
                }
            });
        }
        for (meters, ys) in plain
            .chunks_mut(METER_LANES)
            .zip(plain_weighted.chunks(METER_LANES))
        {
            match meters.len() {
                1 => side_by_side::<1>(meters, ys),
                2 => side_by_side::<2>(meters, ys),
                3 => side_by_side::<3>(meters, ys),
                _ => side_by_side::<METER_LANES>(meters, ys),
            }
        }
        // Stable: alarms of one sample and source keep the order they were raised in.
        tagged.sort_by_key(|&(i, source, _)| (i, source));
        Ok(tagged.into_iter().map(|(_, _, a)| a).collect())
    }

    /// The weighted samples of the last block pushed, one slice per meter (in the order of
    /// [`ExposureTracker::meters`]): what each meter accumulated, from filters that run
    /// over the whole stream. Per-segment metrics ([`crate::segment::SegmentMeters`]) take
    /// them from here, so a segment's figures come from the same weighted signal.
    pub fn last_weighted(&self) -> Vec<&[f64]> {
        self.weighted
            .iter()
            .take(self.meters.len())
            .map(Vec::as_slice)
            .collect()
    }

    /// The tracker with `meters` as its energy meters, fed by
    /// [`ExposureTracker::push_with_energy`] (their filters run in the same vector lanes as
    /// the locations' meters, which is cheaper than pushing each on its own).
    #[must_use]
    pub fn with_energy_meters(mut self, meters: Vec<EnergyMeter>) -> Self {
        self.weighted
            .resize(self.meters.len() + meters.len(), Vec::new());
        self.energy = meters;
        self
    }

    /// The energy meters, in the order given to [`ExposureTracker::with_energy_meters`].
    pub fn energy_meters(&self) -> &[EnergyMeter] {
        &self.energy
    }

    /// One `exposure` row per location.
    pub fn rows(&self) -> Vec<ExposureRow> {
        self.meters.iter().map(ExposureMeter::row).collect()
    }

    /// The meters, in location order.
    pub fn meters(&self) -> &[ExposureMeter] {
        &self.meters
    }

    /// The thresholds in use.
    pub fn config(&self) -> &AlarmConfig {
        &self.cfg
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::TAU;

    const FS_HZ: f64 = 400.0;
    const LOCS: [&str; 3] = ["seat", "head", "pelvis"];

    struct Record {
        t: Vec<f64>,
        acc: Vec<Vec<f64>>,
        strain: Vec<f64>,
    }

    /// 20 s with a_w of about 10 m/s² (VDV passes 9.1 within seconds and 21 later at the
    /// seat; projected A(8) passes both at once) and a strain that swings through ±0.10
    /// six times and through 0.42 once.
    fn loud_record(seed: u64) -> Record {
        let n = (20.0 * FS_HZ) as usize;
        let mut rng = StdRng::seed_from_u64(seed);
        let t: Vec<f64> = (0..n).map(|i| i as f64 / FS_HZ).collect();
        let base: Vec<f64> = t
            .iter()
            .map(|&t| 15.0 * (TAU * 5.0 * t).sin() + rng.random_range(-5.0..5.0))
            .collect();
        let acc = [1.0, 0.7, 0.9]
            .iter()
            .map(|g| base.iter().map(|a| g * a).collect())
            .collect();
        let strain = t
            .iter()
            .map(|&t| {
                let bump = if (9.0..9.5).contains(&t) { 0.35 } else { 0.0 };
                0.12 * (TAU * 0.15 * t).sin() + bump
            })
            .collect();
        Record { t, acc, strain }
    }

    fn run_chunked(rec: &Record, chunks: &[usize]) -> (Vec<Alarm>, Vec<ExposureRow>) {
        let mut tr = ExposureTracker::new(&AlarmConfig::default(), FS_HZ, &LOCS).unwrap();
        let mut alarms = Vec::new();
        let mut at = 0;
        for &c in chunks {
            let r = at..at + c;
            let acc: Vec<&[f64]> = rec.acc.iter().map(|a| &a[r.clone()]).collect();
            alarms.extend(tr.push(&rec.t[r.clone()], &acc, &rec.strain[r]).unwrap());
            at += c;
        }
        assert_eq!(at, rec.t.len());
        (alarms, tr.rows())
    }

    #[test]
    fn alarms_and_rows_do_not_depend_on_how_samples_are_split() {
        let rec = loud_record(1);
        let n = rec.t.len();
        let (whole_alarms, whole_rows) = run_chunked(&rec, &[n]);
        let kinds = |k: &str, l: AlarmLevel| {
            whole_alarms
                .iter()
                .filter(|a| a.kind == k && a.level == l)
                .count()
        };
        // Strain: |0.12 sin| has six lobes above 0.10 in 20 s (the bump at 9 s comes while the
        // warning is still raised); one crossing of 0.42.
        assert_eq!(kinds("strain", AlarmLevel::Warning), 6, "{whole_alarms:#?}");
        assert_eq!(kinds("strain", AlarmLevel::Critical), 1);
        // VDV and A(8): one per location and level (the record is loud everywhere).
        assert_eq!(kinds("vdv", AlarmLevel::Warning), 3);
        assert_eq!(kinds("a8", AlarmLevel::Warning), 3);
        assert!(kinds("vdv", AlarmLevel::Critical) >= 1);
        assert_eq!(kinds("a8", AlarmLevel::Critical), 3);
        let first_a8 = whole_alarms.iter().find(|a| a.kind == "a8").unwrap();
        assert_eq!(
            first_a8.t_s,
            (FS_HZ - 1.0) / FS_HZ,
            "A(8) waits for a full 1 s window"
        );
        assert!(whole_alarms.windows(2).all(|w| w[0].t_s <= w[1].t_s));
        let mut rng = StdRng::seed_from_u64(2);
        for _ in 0..5 {
            let mut chunks = Vec::new();
            let mut left = n;
            while left > 0 {
                let c = rng.random_range(0..700).min(left);
                chunks.push(c);
                left -= c;
            }
            let (alarms, rows) = run_chunked(&rec, &chunks);
            assert_eq!(alarms, whole_alarms);
            assert_eq!(rows, whole_rows);
        }
        let locs: Vec<_> = whole_rows.iter().map(|r| r.location.as_str()).collect();
        assert_eq!(locs, LOCS);
    }

    #[test]
    fn tracker_exposure_alarms_equal_the_engine_fed_per_sample() {
        let rec = loud_record(3);
        let (alarms, _) = run_chunked(&rec, &[rec.t.len()]);
        let cfg = AlarmConfig::default();
        let mut meter = ExposureMeter::new("seat", Weighting::Wk, FS_HZ).unwrap();
        let mut engine = AlarmEngine::new(cfg).unwrap().with_location("seat");
        let mut expect = Vec::new();
        for (&t, &a) in rec.t.iter().zip(&rec.acc[0]) {
            meter.push_one(a);
            let full_window = meter.sample_count() >= window_len(FS_HZ) as u64;
            let a8 = if full_window {
                meter.projected_a8_m_s2(cfg.daily_exposure_s)
            } else {
                0.0
            };
            expect.extend(engine.exposure(t, meter.running_vdv_m_s1_75(), a8));
        }
        let got: Vec<_> = alarms
            .iter()
            .filter(|a| a.kind != "strain" && a.message.starts_with("seat:"))
            .collect();
        assert_eq!(got.len(), expect.len());
        for (g, e) in got.iter().zip(&expect) {
            assert_eq!(
                (g.t_s, &g.kind, g.level, g.threshold),
                (e.t_s, &e.kind, e.level, e.threshold)
            );
            assert!((g.value - e.value).abs() < 1e-9 * e.value);
            assert!(g.value > g.threshold);
        }
    }

    /// Alarms at the seat only, metrics at head and pelvis, fed in uneven blocks: the seat's
    /// alarms are those of a tracker with alarms everywhere, no alarm names head or pelvis,
    /// and every row equals a lone meter fed the whole record, bit for bit.
    /// Energy meters fed through the tracker (their filters in the same lanes as the
    /// locations', Wf beside Wk) equal each meter pushed on its own, bit for bit, and the
    /// locations' rows and alarms do not change; a wrong count of energy inputs is refused.
    #[test]
    fn energy_meters_in_the_lanes_equal_each_meter_alone() {
        let rec = loud_record(5);
        let (want_alarms, want_rows) = run_chunked(&rec, &[rec.t.len()]);
        let cfg = AlarmConfig::default();
        let energy = || {
            vec![
                EnergyMeter::band_limited(Weighting::Wf, FS_HZ).unwrap(),
                EnergyMeter::band_limited(Weighting::Wk, FS_HZ).unwrap(),
            ]
        };
        let mut tr = ExposureTracker::new(&cfg, FS_HZ, &LOCS)
            .unwrap()
            .with_energy_meters(energy());
        let mut alarms = Vec::new();
        let mut at = 0;
        for c in [1, 2999, 17, rec.t.len() - 3017] {
            let r = at..at + c;
            let acc: Vec<&[f64]> = rec.acc.iter().map(|a| &a[r.clone()]).collect();
            let e = [&rec.acc[0][r.clone()], &rec.acc[1][r.clone()]];
            let strain = &rec.strain[r.clone()];
            alarms.extend(tr.push_with_energy(&rec.t[r], &acc, &e, strain).unwrap());
            at += c;
        }
        assert_eq!(alarms, want_alarms);
        assert_eq!(format!("{:?}", tr.rows()), format!("{want_rows:?}"));
        let mut alone = energy();
        alone[0].push(&rec.acc[0]);
        alone[1].push(&rec.acc[1]);
        for (got, want) in tr.energy_meters().iter().zip(&alone) {
            assert_eq!(got.msdv_m_s1_5().to_bits(), want.msdv_m_s1_5().to_bits());
            assert_eq!(got.aw_m_s2().to_bits(), want.aw_m_s2().to_bits());
        }
        assert!(alone[0].msdv_m_s1_5() > 0.0 && alone[0].aw_m_s2() != alone[1].aw_m_s2());
        let acc: Vec<&[f64]> = rec.acc.iter().map(|a| &a[..10]).collect();
        let one = [&rec.acc[0][..10]];
        let err = tr.push_with_energy(&rec.t[..10], &acc, &one, &rec.strain[..10]);
        assert!(matches!(
            err,
            Err(ExposureError::LocationCount {
                expected: 2,
                got: 1
            })
        ));
    }

    #[test]
    fn metric_locations_have_meters_and_no_alarms() {
        let rec = loud_record(4);
        let (all_alarms, _) = run_chunked(&rec, &[rec.t.len()]);
        let cfg = AlarmConfig::default();
        let mut tr =
            ExposureTracker::with_metric_locations(&cfg, FS_HZ, &LOCS[..1], &LOCS[1..]).unwrap();
        let mut alarms = Vec::new();
        let mut at = 0;
        for c in [1, 4000, 333, rec.t.len() - 4334] {
            let r = at..at + c;
            let acc: Vec<&[f64]> = rec.acc.iter().map(|a| &a[r.clone()]).collect();
            alarms.extend(tr.push(&rec.t[r.clone()], &acc, &rec.strain[r]).unwrap());
            at += c;
        }
        let seat_or_strain = |a: &&Alarm| a.kind == "strain" || a.message.starts_with("seat:");
        let want: Vec<&Alarm> = all_alarms.iter().filter(seat_or_strain).collect();
        assert!(
            want.iter().any(|a| a.kind != "strain"),
            "no exposure alarm to compare"
        );
        assert_eq!(alarms.iter().collect::<Vec<_>>(), want);
        let rows = tr.rows();
        assert_eq!(rows.len(), 3);
        for (k, row) in rows.iter().enumerate() {
            let mut alone = ExposureMeter::new(LOCS[k], Weighting::Wk, FS_HZ).unwrap();
            alone.push(&rec.acc[k]);
            assert_eq!(
                format!("{row:?}"),
                format!("{:?}", alone.row()),
                "{}",
                LOCS[k]
            );
        }
    }

    #[test]
    fn quiet_input_raises_no_alarm() {
        let n = (30.0 * FS_HZ) as usize;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / FS_HZ).collect();
        // a_w ≈ 0.3 m/s²: projected A(8) 0.3 < 0.5, VDV after 30 s ≈ 0.8 < 9.1.
        let acc: Vec<f64> = t.iter().map(|&t| 0.4 * (TAU * 5.0 * t).sin()).collect();
        let strain: Vec<f64> = t.iter().map(|&t| 0.09 * (TAU * 1.0 * t).sin()).collect();
        let mut tr = ExposureTracker::new(&AlarmConfig::default(), FS_HZ, &LOCS).unwrap();
        let alarms = tr.push(&t, &[&acc, &acc, &acc], &strain).unwrap();
        assert!(alarms.is_empty(), "{alarms:#?}");
        // Empty strain slice: strain alarms skipped, exposure still tracked.
        let alarms = tr.push(&t, &[&acc, &acc, &acc], &[]).unwrap();
        assert!(alarms.is_empty());
        assert!((tr.meters()[0].duration_s() - 60.0).abs() < 1e-9);
    }

    #[test]
    fn bad_input_is_refused_without_consuming() {
        let mut tr = ExposureTracker::new(&AlarmConfig::default(), FS_HZ, &LOCS).unwrap();
        let t = [0.0, 0.0025];
        let a = [0.0, 1.0];
        assert!(matches!(
            tr.push(&t, &[&a, &a], &[]),
            Err(ExposureError::LocationCount {
                expected: 3,
                got: 2
            })
        ));
        assert!(matches!(
            tr.push(&t, &[&a, &a, &a[..1]], &[]),
            Err(ExposureError::LengthMismatch { .. })
        ));
        assert!(tr.push(&t, &[&a, &a, &a], &[0.0]).is_err());
        assert_eq!(tr.meters()[0].sample_count(), 0);
        assert!(ExposureTracker::new(&AlarmConfig::default(), 100.0, &LOCS).is_err());
        let bad = AlarmConfig {
            hysteresis: 0.0,
            ..AlarmConfig::default()
        };
        assert!(ExposureTracker::new(&bad, FS_HZ, &LOCS).is_err());
    }
}
