//! One road profile plus speed → front and rear road inputs.

use std::collections::VecDeque;

use crate::SolverError;

/// Default history kept for the rear delay, s.
pub const DEFAULT_MAX_DELAY_S: f64 = 60.0;

/// Streaming conversion of one road profile (`road_m`, the height under the front tyres)
/// into front and rear inputs, the rear seeing the road `wheelbase_m / speed` later.
///
/// - `front[i] = road[i]`; `rear[i]` = the road at time `t_i − wheelbase / speed_i`, by
///   linear interpolation between the two stored samples around that time (a fractional
///   delay).
/// - Before the first sample of the stream the road is taken as the first sample's value.
/// - History is kept for `max_delay_s` (default [`DEFAULT_MAX_DELAY_S`]); a delay reaching
///   further back (a very low speed) is an error, not a silent clamp.
#[derive(Clone, Debug)]
pub struct RoadDelay {
    wheelbase_m: f64,
    fixed_speed_m_s: Option<f64>,
    max_delay_s: f64,
    t_hist: VecDeque<f64>,
    road_hist: VecDeque<f64>,
    first: Option<(f64, f64)>,
    /// Where the last query landed in the history: the next one, a sample later, lands
    /// next to it, so a short walk finds it instead of a binary search over the whole
    /// history (the same index either way).
    cursor: usize,
}

impl RoadDelay {
    /// A delay line for `wheelbase_m`, with an optional fixed speed used when `push` gets
    /// no speed column.
    pub fn new(wheelbase_m: f64, fixed_speed_m_s: Option<f64>) -> Result<Self, SolverError> {
        if !(wheelbase_m.is_finite() && wheelbase_m > 0.0) {
            return Err(SolverError::BadWheelbase { wheelbase_m });
        }
        if let Some(v) = fixed_speed_m_s
            && !(v.is_finite() && v > 0.0)
        {
            return Err(SolverError::BadSpeed {
                index: 0,
                speed_m_s: v,
            });
        }
        Ok(Self {
            wheelbase_m,
            fixed_speed_m_s,
            max_delay_s: DEFAULT_MAX_DELAY_S,
            t_hist: VecDeque::new(),
            road_hist: VecDeque::new(),
            first: None,
            cursor: 0,
        })
    }

    /// Sets the history length (the longest delay allowed), s.
    pub fn with_max_delay_s(mut self, max_delay_s: f64) -> Self {
        self.max_delay_s = max_delay_s;
        self
    }

    /// Converts one window. `speed_m_s`, when given, is per sample; otherwise the fixed
    /// speed is used (error if there is none). Times must increase strictly across calls.
    /// On error nothing is consumed.
    pub fn push(
        &mut self,
        t_s: &[f64],
        road_m: &[f64],
        speed_m_s: Option<&[f64]>,
    ) -> Result<(Vec<f64>, Vec<f64>), SolverError> {
        let speed_len = speed_m_s.map_or(t_s.len(), <[f64]>::len);
        if t_s.len() != road_m.len() || t_s.len() != speed_len {
            return Err(SolverError::LengthMismatch {
                t: t_s.len(),
                front: road_m.len(),
                rear: speed_len,
            });
        }
        if speed_m_s.is_none() && self.fixed_speed_m_s.is_none() {
            return Err(SolverError::NoSpeed);
        }
        for (column, v) in [("t_s", t_s), ("road_m", road_m)] {
            if let Some(index) = v.iter().position(|x| !x.is_finite()) {
                return Err(SolverError::NonFinite {
                    column,
                    index,
                    value: v[index],
                });
            }
        }
        if let Some(sp) = speed_m_s
            && let Some(index) = sp.iter().position(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(SolverError::BadSpeed {
                index,
                speed_m_s: sp[index],
            });
        }
        let fixed_speed_m_s = self.fixed_speed_m_s;
        let speed_at = |i: usize| match speed_m_s {
            Some(sp) => sp[i],
            None => fixed_speed_m_s.unwrap_or(f64::NAN),
        };
        for i in 0..t_s.len() {
            let delay = self.wheelbase_m / speed_at(i);
            if delay > self.max_delay_s {
                return Err(SolverError::DelayTooLong {
                    index: i,
                    delay_s: delay,
                    max_delay_s: self.max_delay_s,
                });
            }
        }
        let mut last = self.t_hist.back().copied().unwrap_or(f64::NEG_INFINITY);
        for (i, &t) in t_s.iter().enumerate() {
            if t <= last {
                return Err(SolverError::TimeNotIncreasing { index: i, t_s: t });
            }
            last = t;
        }
        let mut rear = Vec::with_capacity(t_s.len());
        for (i, (&t, &r)) in t_s.iter().zip(road_m).enumerate() {
            if self.first.is_none() {
                self.first = Some((t, r));
            }
            self.t_hist.push_back(t);
            self.road_hist.push_back(r);
            let delay = self.wheelbase_m / speed_at(i);
            rear.push(self.sample_at(t - delay));
            // Drop history older than needed by any allowed delay.
            while self.t_hist.len() > 2 && self.t_hist[1] < t - self.max_delay_s {
                self.t_hist.pop_front();
                self.road_hist.pop_front();
                self.cursor = self.cursor.saturating_sub(1);
            }
        }
        Ok((road_m.to_vec(), rear))
    }

    fn sample_at(&mut self, tq: f64) -> f64 {
        let (t0, r0) = self.first.unwrap_or((f64::NEG_INFINITY, 0.0));
        if tq <= t0 {
            return r0;
        }
        // Index of the first stored sample with time >= tq.
        let j = self.first_at_or_after(tq);
        self.cursor = j;
        if j == 0 {
            return self.road_hist[0];
        }
        if j >= self.t_hist.len() {
            return self.road_hist[self.road_hist.len() - 1];
        }
        let (ta, tb) = (self.t_hist[j - 1], self.t_hist[j]);
        let (ra, rb) = (self.road_hist[j - 1], self.road_hist[j]);
        let w = (tq - ta) / (tb - ta);
        ra + w * (rb - ra)
    }

    /// The first index of the (increasing) time history whose time is >= `tq`: a walk of
    /// at most [`WALK`] steps from the cursor, else a binary search.
    fn first_at_or_after(&self, tq: f64) -> usize {
        const WALK: usize = 32;
        let t = &self.t_hist;
        let mut j = self.cursor.min(t.len());
        for _ in 0..WALK {
            if j > 0 && t[j - 1] >= tq {
                j -= 1;
            } else if j < t.len() && t[j] < tq {
                j += 1;
            } else {
                return j;
            }
        }
        t.partition_point(|&x| x < tq)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Constant speed: the rear is the front sine shifted by wheelbase / speed, to the
    /// accuracy of linear interpolation (≤ (ω dt)² / 8 of the amplitude).
    #[test]
    fn constant_speed_shifts_a_sine() {
        let dt = 1e-3;
        let (wb, v, f) = (0.45, 1.3, 3.0);
        let delay = wb / v;
        let w = 2.0 * std::f64::consts::PI * f;
        let t: Vec<f64> = (0..3000).map(|i| i as f64 * dt).collect();
        let road: Vec<f64> = t.iter().map(|t| (w * t).sin()).collect();
        let mut d = RoadDelay::new(wb, Some(v)).unwrap();
        let mut rear = Vec::new();
        for (tc, rc) in t.chunks(137).zip(road.chunks(137)) {
            let (fr, re) = d.push(tc, rc, None).unwrap();
            assert_eq!(fr, rc);
            rear.extend(re);
        }
        let tol = (w * dt).powi(2) / 8.0 + 1e-12;
        for (i, &ti) in t.iter().enumerate() {
            let want = if ti < delay {
                0.0
            } else {
                (w * (ti - delay)).sin()
            };
            assert!((rear[i] - want).abs() <= tol, "{ti}: {} vs {want}", rear[i]);
        }
        // Per-sample speed column equal to the fixed speed gives the same result.
        let mut d2 = RoadDelay::new(wb, None).unwrap();
        let (_, rear2) = d2.push(&t, &road, Some(&vec![v; t.len()])).unwrap();
        assert_eq!(rear2, rear);
    }

    /// The cursor walk finds the same history index as a binary search, whatever the
    /// speed does: the rear input is the same, bit for bit.
    #[test]
    fn cursor_walk_equals_binary_search() {
        let n = 20_000;
        let dt = 1e-3;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let road: Vec<f64> = t
            .iter()
            .map(|t| (7.0 * t).sin() + 0.3 * (31.0 * t).cos())
            .collect();
        // Speed jumping between slow and fast, so the delay moves by many samples at once.
        let speed: Vec<f64> = (0..n)
            .map(|i| {
                if (i / 1500) % 2 == 0 {
                    0.05
                } else {
                    2.0 + (i % 7) as f64
                }
            })
            .collect();
        let mut d = RoadDelay::new(0.45, None).unwrap();
        let mut rear = Vec::new();
        for ((tc, rc), sc) in t.chunks(333).zip(road.chunks(333)).zip(speed.chunks(333)) {
            rear.extend(d.push(tc, rc, Some(sc)).unwrap().1);
        }
        // Independent: a binary search over the whole history for every sample.
        for (i, &ti) in t.iter().enumerate() {
            let tq = ti - 0.45 / speed[i];
            let want = if tq <= t[0] {
                road[0]
            } else {
                let j = t[..=i].partition_point(|&x| x < tq);
                let w = (tq - t[j - 1]) / (t[j] - t[j - 1]);
                road[j - 1] + w * (road[j] - road[j - 1])
            };
            assert_eq!(rear[i].to_bits(), want.to_bits(), "sample {i}");
        }
    }

    #[test]
    fn before_first_sample_is_first_value() {
        let mut d = RoadDelay::new(0.5, Some(1.0)).unwrap();
        let (_, rear) = d
            .push(&[10.0, 10.1, 10.2], &[0.02, 0.03, 0.04], None)
            .unwrap();
        assert_eq!(rear, vec![0.02; 3]);
    }

    #[test]
    fn errors() {
        assert!(matches!(
            RoadDelay::new(0.0, None),
            Err(SolverError::BadWheelbase { .. })
        ));
        assert!(matches!(
            RoadDelay::new(0.4, Some(-1.0)),
            Err(SolverError::BadSpeed { .. })
        ));
        let mut d = RoadDelay::new(0.4, None).unwrap();
        assert!(matches!(
            d.push(&[0.0], &[0.0], None),
            Err(SolverError::NoSpeed)
        ));
        assert!(matches!(
            d.push(&[0.0, 0.1], &[0.0, 0.0], Some(&[1.0, 0.0])),
            Err(SolverError::BadSpeed { index: 1, .. })
        ));
        assert!(matches!(
            d.push(&[0.0, 0.1], &[0.0, f64::NAN], Some(&[1.0, 1.0])),
            Err(SolverError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            d.push(&[0.0, 0.1], &[0.0], Some(&[1.0, 1.0])),
            Err(SolverError::LengthMismatch { .. })
        ));
        d.push(&[0.0, 0.1], &[0.0, 0.0], Some(&[1.0, 1.0])).unwrap();
        assert!(matches!(
            d.push(&[0.1], &[0.0], Some(&[1.0])),
            Err(SolverError::TimeNotIncreasing { index: 0, .. })
        ));
        let mut d = RoadDelay::new(0.4, Some(1e-3)).unwrap();
        assert!(matches!(
            d.push(&[0.0], &[0.0], None),
            Err(SolverError::DelayTooLong { .. })
        ));
    }
}
