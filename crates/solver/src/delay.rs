//! One road profile plus speed → front and rear road inputs.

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
    /// The stored history, oldest first, from index `head` on (the samples before `head`
    /// are dropped and compacted away now and then): plain vectors, so that a query is a
    /// slice lookup.
    t_hist: Vec<f64>,
    road_hist: Vec<f64>,
    head: usize,
    first: Option<(f64, f64)>,
    /// Where the last query landed in the history (an index relative to `head`): the next
    /// one, a sample later, lands next to it, so a short walk finds it instead of a binary
    /// search over the whole history (the same index either way).
    cursor: usize,
    /// Per-sample delays of the block being converted (kept to reuse its allocation).
    delay_s: Vec<f64>,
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
            t_hist: Vec::new(),
            road_hist: Vec::new(),
            head: 0,
            first: None,
            cursor: 0,
            delay_s: Vec::new(),
        })
    }

    /// Sets the history length (the longest delay allowed), s.
    pub fn with_max_delay_s(mut self, max_delay_s: f64) -> Self {
        self.max_delay_s = max_delay_s;
        self
    }

    /// Converts one window: `(front, rear)`, the front a copy of `road_m`
    /// ([`RoadDelay::push_rear`] gives the rear alone). `speed_m_s`, when given, is per
    /// sample; otherwise the fixed speed is used (error if there is none). Times must
    /// increase strictly across calls. On error nothing is consumed.
    pub fn push(
        &mut self,
        t_s: &[f64],
        road_m: &[f64],
        speed_m_s: Option<&[f64]>,
    ) -> Result<(Vec<f64>, Vec<f64>), SolverError> {
        let rear = self.push_rear(t_s, road_m, speed_m_s)?;
        Ok((road_m.to_vec(), rear))
    }

    /// [`RoadDelay::push`] without the copy of the front input (which is `road_m`): the
    /// rear input of every sample of the window.
    pub fn push_rear(
        &mut self,
        t_s: &[f64],
        road_m: &[f64],
        speed_m_s: Option<&[f64]>,
    ) -> Result<Vec<f64>, SolverError> {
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
        // Each check is one pass the compiler vectorizes (no early exit); only a failed
        // one looks for the offending sample.
        for (column, v) in [("t_s", t_s), ("road_m", road_m)] {
            if let Some(index) = first_where(v, |x| !x.is_finite()) {
                return Err(SolverError::NonFinite {
                    column,
                    index,
                    value: v[index],
                });
            }
        }
        self.delay_s.clear();
        match (speed_m_s, self.fixed_speed_m_s) {
            (Some(sp), _) => {
                if let Some(index) = first_where(sp, |v| !(v.is_finite() && v > 0.0)) {
                    return Err(SolverError::BadSpeed {
                        index,
                        speed_m_s: sp[index],
                    });
                }
                let wheelbase_m = self.wheelbase_m;
                self.delay_s.extend(sp.iter().map(|v| wheelbase_m / v));
            }
            (None, Some(v)) => self.delay_s.resize(t_s.len(), self.wheelbase_m / v),
            (None, None) => return Err(SolverError::NoSpeed),
        }
        let max_delay_s = self.max_delay_s;
        if let Some(index) = first_where(&self.delay_s, |d| d > max_delay_s) {
            return Err(SolverError::DelayTooLong {
                index,
                delay_s: self.delay_s[index],
                max_delay_s,
            });
        }
        let mut last = self.t_hist.last().copied().unwrap_or(f64::NEG_INFINITY);
        let increasing = t_s.first().is_none_or(|&t| t > last)
            && t_s.windows(2).fold(true, |ok, w| ok & (w[1] > w[0]));
        if !increasing {
            for (i, &t) in t_s.iter().enumerate() {
                if t <= last {
                    return Err(SolverError::TimeNotIncreasing { index: i, t_s: t });
                }
                last = t;
            }
        }
        let (Some(&t_first), Some(&road_first), Some(&t_last)) =
            (t_s.first(), road_m.first(), t_s.last())
        else {
            return Ok(Vec::new());
        };
        last = t_last;
        let (t0, r0) = *self.first.get_or_insert((t_first, road_first));
        self.t_hist.extend_from_slice(t_s);
        self.road_hist.extend_from_slice(road_m);
        // Sample i of this block looks into the stored history up to itself: its query
        // time is not later than its own (the delay is positive), so the first stored
        // sample at or after it is at the latest itself, and the search may run over the
        // whole history (the later samples are never reached).
        let t_live = &self.t_hist[self.head..];
        let road_live = &self.road_hist[self.head..];
        let mut cursor = self.cursor;
        // A query before the stream's first sample, or past either end of the history,
        // takes that stored value as it is; the others `ra + ((tq − ta) / (tb − ta)) ·
        // (rb − ra)`, the linear interpolation between the two stored samples around it.
        let rear: Vec<f64> = t_s
            .iter()
            .zip(&self.delay_s)
            .map(|(&t_i, &delay_s)| {
                let tq = t_i - delay_s;
                if tq <= t0 {
                    return r0;
                }
                // Index of the first stored sample with time >= tq (at least 1: the oldest
                // stored sample is older than any allowed query, or is the first sample).
                let j = first_at_or_after(t_live, cursor, tq);
                cursor = j;
                match (j.checked_sub(1), t_live.get(j), road_live.get(j)) {
                    (Some(a), Some(&tb), Some(&rb)) => {
                        let (ta, ra) = (t_live[a], road_live[a]);
                        ra + ((tq - ta) / (tb - ta)) * (rb - ra)
                    }
                    (None, ..) => road_live[0],
                    _ => road_live[t_live.len() - 1],
                }
            })
            .collect();
        self.cursor = cursor;
        self.prune(last);
        Ok(rear)
    }

    /// Drops the history no allowed delay from `t_now` on can reach (all but the last
    /// sample older than `t_now − max_delay_s`), compacting the vectors once the dropped
    /// part outgrows the live one.
    fn prune(&mut self, t_now: f64) {
        let cutoff = t_now - self.max_delay_s;
        let live = &self.t_hist[self.head..];
        // Keep sample k if the one after it is not older than the cutoff.
        let drop = live
            .get(1..)
            .map_or(0, |after| after.partition_point(|&t| t < cutoff));
        self.head += drop;
        self.cursor = self.cursor.saturating_sub(drop);
        if self.head > 4096 && self.head >= self.t_hist.len() - self.head {
            self.t_hist.drain(..self.head);
            self.road_hist.drain(..self.head);
            self.head = 0;
        }
    }
}

/// The first index whose value is `bad`: first whether any is, in one pass without an
/// early exit (vectorized), and only then where.
fn first_where(v: &[f64], bad: impl Fn(f64) -> bool) -> Option<usize> {
    if v.iter().fold(false, |any, &x| any | bad(x)) {
        v.iter().position(|&x| bad(x))
    } else {
        None
    }
}

/// The first index of the (increasing) times `t` whose time is >= `tq`: a walk of at most
/// [`WALK`] steps from `cursor`, else a binary search.
#[inline(always)]
fn first_at_or_after(t: &[f64], cursor: usize, tq: f64) -> usize {
    const WALK: usize = 32;
    let mut j = cursor.min(t.len());
    // The usual case, a sample later than the last query: the answer is the cursor or the
    // sample after it.
    if let (Some(&a), Some(&b)) = (j.checked_sub(1).and_then(|i| t.get(i)), t.get(j)) {
        if a < tq && b >= tq {
            return j;
        }
        if b < tq && t.get(j + 1).is_some_and(|&c| c >= tq) {
            return j + 1;
        }
    }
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

    /// Independent: every rear sample against a binary search over the whole history up
    /// to its own sample, bit for bit.
    fn assert_search_result(t: &[f64], road: &[f64], speed: &[f64], wb: f64, rear: &[f64]) {
        for (i, &ti) in t.iter().enumerate() {
            let tq = ti - wb / speed[i];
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
        assert_search_result(&t, &road, &speed, 0.45, &rear);
    }

    /// A fixed delay of whole samples puts queries on stored times (or a rounding error
    /// away from them), and signed zeros in the road are kept as they are: before the
    /// first sample and where a query lands on a stored sample, the rear input is that
    /// sample's value bit for bit (a −0 stays −0), by both the speed column and the fixed
    /// speed, in uneven blocks.
    #[test]
    fn queries_on_stored_times_keep_the_stored_bits() {
        let n = 5_000;
        let dt = 1e-3;
        let (wb, v) = (0.45, 1.2); // 0.375 s: 375 samples
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let road: Vec<f64> = (0..n)
            .map(|i| match i % 5 {
                0 => -0.0,
                1 => 0.0,
                _ => (i as f64 * 0.01).sin(),
            })
            .collect();
        let speed = vec![v; n];
        for with_column in [true, false] {
            let mut d = RoadDelay::new(wb, (!with_column).then_some(v)).unwrap();
            let mut rear = Vec::new();
            let mut at = 0;
            for block in [1, 2, 374, 375, 376, 999, 1, 3000].iter().cycle() {
                let end = (at + block).min(n);
                let sp = with_column.then(|| &speed[at..end]);
                rear.extend(d.push(&t[at..end], &road[at..end], sp).unwrap().1);
                at = end;
                if at == n {
                    break;
                }
            }
            assert_eq!(rear[0].to_bits(), (-0.0f64).to_bits());
            assert_search_result(&t, &road, &speed, wb, &rear);
        }
    }

    /// With a short history the old samples are dropped and the vectors compacted, block
    /// after block: the rear input stays equal, bit for bit, to a search over the whole
    /// history, and the memory kept stays bounded by about twice the history.
    #[test]
    fn dropping_old_history_changes_nothing() {
        let n = 60_000;
        let dt = 1e-3;
        let (wb, max_delay_s) = (0.45, 0.5);
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let road: Vec<f64> = t
            .iter()
            .map(|t| (5.0 * t).sin() * (0.7 * t).cos())
            .collect();
        let speed: Vec<f64> = (0..n).map(|i| 0.95 + (i % 4000) as f64 * 2e-3).collect();
        let mut d = RoadDelay::new(wb, None)
            .unwrap()
            .with_max_delay_s(max_delay_s);
        let mut rear = Vec::new();
        let mut most_kept = 0;
        for ((tc, rc), sc) in t.chunks(777).zip(road.chunks(777)).zip(speed.chunks(777)) {
            rear.extend(d.push(tc, rc, Some(sc)).unwrap().1);
            assert!(d.t_hist.len() - d.head <= (max_delay_s / dt) as usize + 2);
            most_kept = most_kept.max(d.t_hist.len());
        }
        assert!(d.head > 0, "history was never dropped");
        assert!(
            most_kept < 2 * 4096 + 2 * 777 + 1000,
            "kept {most_kept} samples"
        );
        assert_search_result(&t, &road, &speed, wb, &rear);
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
