//! Distance segments (`--segment-m M`, `[segments] segment_m`): the record cut each time
//! the chair has travelled another `M` metres along its GPS fixes, so that a route can be
//! mapped piece by piece (which 20 m of sidewalk shake, and how much).
//!
//! Causal, so streaming needs no delay: the distance grows at each new fix (the great-circle
//! distance from the previous fix, on a sphere of 6 371 km), and the segment in progress
//! ends at the first sample whose fix brings the distance to the next multiple of `M`;
//! the next one starts there. Samples before the first fix belong to the first segment. A
//! still chair travels nothing, so a rest stays inside one segment. Each segment is labelled
//! `distance` with the tags `from_m` and `to_m` (its nominal span; the last one ends where
//! the record does). The metrics are those of every other segment: the weighted samples of
//! the filters over the whole record, the integration restarted at each border.

use wheelvib_exposure::segment::{Segment, SegmentMeters, SegmentRow};
use wheelvib_exposure::shock::ShockTrace;

use crate::PipelineError;

/// The tag columns of distance segments.
pub(super) const TAGS: [&str; 2] = ["from_m", "to_m"];

/// A segment's end before it is known (s): far beyond any record.
const OPEN_END_S: f64 = 1e12;

/// Great-circle distance (m) between two fixes in degrees.
fn haversine_m((lat1, lon1): (f64, f64), (lat2, lon2): (f64, f64)) -> f64 {
    const EARTH_M: f64 = 6_371_000.0;
    let (p1, p2) = (lat1.to_radians(), lat2.to_radians());
    let dp = p2 - p1;
    let dl = (lon2 - lon1).to_radians();
    let a = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    2.0 * EARTH_M * a.sqrt().clamp(0.0, 1.0).asin()
}

/// The distance segments of one stream.
pub(super) struct Distance {
    step_m: f64,
    fs_hz: f64,
    locations: Vec<String>,
    strain: bool,
    /// The location of the shock channel (ISO 2631-5 on the seat), if any.
    shock: Option<String>,
    /// The segment in progress, its first sample and its number (it spans
    /// `k·step .. (k+1)·step`).
    current: SegmentMeters,
    current_first: u64,
    index: u64,
    /// Ended segments waiting for their shock trace: meters, first and end sample.
    closing: Vec<(SegmentMeters, u64, u64)>,
    /// Shock-trace samples pushed.
    shock_n: u64,
    travelled_m: f64,
    last_fix: Option<(f64, f64)>,
}

impl Distance {
    pub(super) fn new(
        step_m: f64,
        fs_hz: f64,
        locations: &[&str],
        strain: bool,
        shock: Option<&str>,
    ) -> Result<Self, PipelineError> {
        let locations: Vec<String> = locations.iter().map(|l| l.to_string()).collect();
        let shock = shock.map(str::to_string);
        let current = Self::open(step_m, fs_hz, &locations, strain, shock.as_deref(), 0, 0)?;
        Ok(Self {
            step_m,
            fs_hz,
            locations,
            strain,
            shock,
            current_first: 0,
            closing: Vec::new(),
            shock_n: 0,
            current,
            index: 0,
            travelled_m: 0.0,
            last_fix: None,
        })
    }

    fn open(
        step_m: f64,
        fs_hz: f64,
        locations: &[String],
        strain: bool,
        shock: Option<&str>,
        index: u64,
        start: u64,
    ) -> Result<SegmentMeters, PipelineError> {
        let (from, to) = (index as f64 * step_m, (index + 1) as f64 * step_m);
        let seg = Segment::new("distance", start as f64 / fs_hz, OPEN_END_S)
            .with_tag(TAGS[0], format!("{from}"))
            .with_tag(TAGS[1], format!("{to}"));
        let names: Vec<&str> = locations.iter().map(String::as_str).collect();
        let m = SegmentMeters::new(vec![seg], fs_hz, &names)?;
        let m = if strain { m.with_peak_channel() } else { m };
        let m = match shock {
            Some(loc) => m.with_shock_channel(loc)?,
            None => m,
        };
        Ok(m.starting_at(start))
    }

    /// The rows of the last segment, ended with the record.
    fn close(meters: SegmentMeters) -> Vec<SegmentRow> {
        let mut rows = meters.finish();
        for r in &mut rows {
            // Open-ended by design: the record's end is its end, not a cut.
            r.cut_at_end = false;
        }
        rows
    }

    /// One block from sample `first`: the weighted samples of each location, the strain
    /// (empty when not solved) and the positions held on the grid (NaN: no fix yet).
    pub(super) fn push(
        &mut self,
        first: u64,
        weighted: &[&[f64]],
        strain: &[f64],
        lat_deg: &[f64],
        lon_deg: &[f64],
    ) -> Result<Vec<SegmentRow>, PipelineError> {
        let n = weighted.first().map_or(0, |w| w.len());
        let mut rows = Vec::new();
        let mut from = 0;
        for i in 0..n.min(lat_deg.len()).min(lon_deg.len()) {
            let fix = (lat_deg[i], lon_deg[i]);
            if !(fix.0.is_finite() && fix.1.is_finite()) || fix == (0.0, 0.0) {
                continue;
            }
            let Some(last) = self.last_fix.replace(fix) else {
                continue;
            };
            if last == fix {
                continue;
            }
            self.travelled_m += haversine_m(last, fix);
            let reached = (self.travelled_m / self.step_m).floor() as u64;
            if reached <= self.index {
                continue;
            }
            // The segment in progress ends before sample `i`; the next starts there.
            self.feed(first + from as u64, weighted, strain, from, i)?;
            let border = first + i as u64;
            let next = Self::open(
                self.step_m,
                self.fs_hz,
                &self.locations,
                self.strain,
                self.shock.as_deref(),
                reached,
                border,
            )?;
            let mut ended = std::mem::replace(&mut self.current, next);
            ended.end_at(border);
            self.closing.push((ended, self.current_first, border));
            self.current_first = border;
            self.index = reached;
            from = i;
        }
        self.feed(first + from as u64, weighted, strain, from, n)?;
        rows.extend(self.retire());
        Ok(rows)
    }

    /// Feeds the shock trace (lagging the weighted samples): each segment gets its part.
    pub(super) fn push_shock(
        &mut self,
        trace: &ShockTrace,
    ) -> Result<Vec<SegmentRow>, PipelineError> {
        let (a, b) = (trace.first, trace.first + trace.peak_m_s2.len() as u64);
        let parts = self
            .closing
            .iter_mut()
            .map(|(m, lo, hi)| (m, *lo, *hi))
            .chain(std::iter::once((
                &mut self.current,
                self.current_first,
                u64::MAX,
            )));
        for (m, lo, hi) in parts {
            let (lo, hi) = (lo.max(a), hi.min(b));
            if lo < hi {
                let r = (lo - a) as usize..(hi - a) as usize;
                m.push_shock(&ShockTrace {
                    first: lo,
                    peak_m_s2: trace.peak_m_s2[r.clone()].to_vec(),
                    seat_abs_m_s2: trace.seat_abs_m_s2[r].to_vec(),
                })?;
            }
        }
        self.shock_n = b;
        Ok(self.retire())
    }

    /// The rows of the ended segments whose shock trace is in (all of them without a
    /// shock channel), in order.
    fn retire(&mut self) -> Vec<SegmentRow> {
        let mut rows = Vec::new();
        while let Some((_, _, end)) = self.closing.first() {
            if self.shock.is_some() && self.shock_n < *end {
                break;
            }
            let (m, _, _) = self.closing.remove(0);
            rows.extend(m.finish());
        }
        rows
    }

    fn feed(
        &mut self,
        at: u64,
        weighted: &[&[f64]],
        strain: &[f64],
        a: usize,
        b: usize,
    ) -> Result<(), PipelineError> {
        if b <= a {
            return Ok(());
        }
        let w: Vec<&[f64]> = weighted.iter().map(|x| &x[a..b]).collect();
        self.current.push(at, &w)?;
        if self.strain && strain.len() >= b {
            self.current.push_peak(at, &strain[a..b])?;
        }
        Ok(())
    }

    /// The ended segments and the last one, ending with the record (push the whole shock
    /// trace first).
    pub(super) fn finish(self) -> Vec<SegmentRow> {
        let mut rows: Vec<SegmentRow> = self
            .closing
            .into_iter()
            .flat_map(|(m, _, _)| m.finish())
            .collect();
        rows.extend(Self::close(self.current));
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_degree_of_latitude_is_111_km() {
        let d = haversine_m((47.0, 8.0), (48.0, 8.0));
        assert!((d - 111_194.9).abs() < 1.0, "{d}");
        assert_eq!(haversine_m((47.0, 8.0), (47.0, 8.0)), 0.0);
    }

    #[test]
    fn segments_end_where_the_distance_reaches_each_step_and_tile_the_record() {
        let fs_hz = 100.0;
        let n = 1000; // 10 s
        let mut d = Distance::new(5.0, fs_hz, &["seat"], false, None).unwrap();
        // 1 m/s north, a fix every second (held between), none before 0.5 s.
        let deg_per_m = 1.0 / 111_190.0; // a little over 1 m a second
        let lat: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs_hz;
                if t < 0.5 {
                    f64::NAN
                } else {
                    47.0 + t.floor() * deg_per_m
                }
            })
            .collect();
        let lon = vec![8.0; n];
        let w: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut rows = Vec::new();
        for k in (0..n).step_by(130) {
            let b = (k + 130).min(n);
            rows.extend(
                d.push(k as u64, &[&w[k..b]], &[], &lat[k..b], &lon[k..b])
                    .unwrap(),
            );
        }
        rows.extend(d.finish());
        // 5 m reached at t = 5 s, 10 m would be at 10 s (beyond the last sample at 9.99 s).
        assert_eq!(rows.len(), 2, "{rows:#?}");
        assert_eq!(rows[0].start_s, 0.0);
        assert!((rows[0].end_s - 5.0).abs() < 1e-9, "{}", rows[0].end_s);
        assert_eq!(rows[1].start_s, rows[0].end_s);
        assert!((rows[1].end_s - 10.0).abs() < 1e-9);
        assert!(rows.iter().all(|r| !r.cut_at_end && r.label == "distance"));
        assert_eq!(
            rows[1].tags,
            [("from_m".into(), "5".into()), ("to_m".into(), "10".into())]
        );
        let total: f64 = w.iter().map(|v| v * v).sum::<f64>() / fs_hz;
        let sum: f64 = rows.iter().map(|r| r.energy_m2_s3).sum();
        assert!((sum - total).abs() <= 1e-12 * total);
    }
}
