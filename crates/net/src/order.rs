//! Per-stream ordering and continuity of live excitation chunks (pure, no Zenoh).
//!
//! [`StreamOrder`] takes chunks in arrival order and releases them in `t_s` order:
//! - a chunk whose samples were all released already is a **duplicate**: dropped, counted;
//!   a chunk overlapping what was released loses its overlapping head (counted too);
//! - a chunk that starts later than the next expected sample is **held** in a bounded
//!   reorder buffer (up to [`OrderConfig::reorder_window`] chunks), in case the chunks
//!   before it are merely late; held chunks are released as soon as they are contiguous;
//! - when the buffer overflows (or the stream ends), the earliest held chunk is released
//!   across the hole, which becomes a **gap**: an `input_gap` alarm (level warning) goes
//!   out before the chunk. A chunk that arrives after its span was declared a gap is
//!   **refused** (too late) and counted;
//! - a jump inside one chunk (a step over `gap_factor × dt`) is a gap as well;
//! - a publisher that numbers its chunks (zenoh-ext's `AdvancedPublisher`) lets the
//!   subscriber recover missed chunks from the publisher's cache ([`crate::recovery`]):
//!   chunks that arrive that way are pushed as [`Arrival::Recovered`] and summed up in an
//!   `input_recovered` notice once the live stream resumes; chunks the publisher could no
//!   longer give back are announced with [`StreamOrder::note_lost`], and the hole they leave
//!   is declared a gap at once (no waiting for the reorder buffer), its alarm saying how many
//!   chunks were lost.
//!
//! Across a gap nothing is filled in: the solver runs at the fixed sampling interval, so it
//! continues from its last state and takes the first sample after the gap as the next
//! sample. The output keeps the true `t_s`, but the dynamics see a record shortened by the
//! missing span (a step of the road from the last value before the gap to the first after
//! it, spread over one sample). The alarm makes this visible.

use std::collections::VecDeque;

use wheelvib_exposure::alarm::{Alarm, AlarmLevel};
use wheelvib_wire::ExcitationChunk;

pub use crate::recovery::Arrival;

/// Ordering settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrderConfig {
    /// Chunks held at most while waiting for a late predecessor.
    pub reorder_window: usize,
    /// A step over `gap_factor × dt` between consecutive samples is a gap.
    pub gap_factor: f64,
    /// Sampling interval to assume until a chunk with two samples shows it (s).
    pub nominal_dt_s: Option<f64>,
    /// Samples the subscriber's FIFO holds before Zenoh's receive thread blocks
    /// (backpressure; see the live subscriber of `wheelvib-ingest`).
    pub fifo_capacity: usize,
    /// Recover chunks missed on the live path from the publisher's cache, keeping a hole
    /// open for at most this long while the subscriber waits idle for them (the chunks
    /// behind it are held meanwhile; [`crate::recovery::RecoverySettings::window`]);
    /// `None`: a plain subscription, holes are gaps ([`crate::recovery`]).
    pub recovery_window: Option<std::time::Duration>,
    /// How long one recovery query waits for the publisher's answer before it is sent
    /// again ([`crate::recovery::RecoverySettings::query_timeout`]).
    pub recovery_query_timeout: std::time::Duration,
}

impl Default for OrderConfig {
    fn default() -> Self {
        Self {
            reorder_window: 8,
            gap_factor: 1.5,
            nominal_dt_s: None,
            fifo_capacity: 256,
            recovery_window: Some(crate::recovery::DEFAULT_RECOVERY_WINDOW),
            recovery_query_timeout: crate::recovery::DEFAULT_QUERY_TIMEOUT,
        }
    }
}

/// Counters of one stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StreamCounters {
    /// Chunks received (including duplicates and refused ones, excluding malformed ones).
    pub received: u64,
    /// Samples released downstream.
    pub samples: u64,
    /// Duplicate chunks dropped (or trimmed).
    pub duplicates: u64,
    /// Chunks that arrived out of order and were put back in order.
    pub reordered: u64,
    /// Chunks refused because their span had already been declared a gap.
    pub refused: u64,
    /// Gaps raised.
    pub gaps: u64,
    /// Malformed payloads on this stream's key.
    pub malformed: u64,
    /// End-of-stream markers received.
    pub ends: u64,
    /// Chunks missed on the live path and recovered from the publisher's cache (solved in
    /// order, nothing lost).
    pub recovered: u64,
    /// Chunks the publisher numbered but could no longer give back (its cache no longer held
    /// them, or it did not answer within the recovery window): lost for good.
    pub lost: u64,
    /// Samples missing across all gaps (estimated from the gaps' spans and the sampling
    /// interval).
    pub missing_samples: u64,
}

/// A run of consecutive recovered chunks, reported once the live stream resumes.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RecoveredRun {
    chunks: u64,
    samples: u64,
    first_t_s: f64,
    last_t_s: f64,
}

/// What [`StreamOrder`] releases.
#[derive(Debug, Clone, PartialEq)]
pub enum Ordered {
    /// The next chunk, in order.
    Chunk(ExcitationChunk),
    /// A gap before the next chunk (`input_gap` alarm).
    Gap(Alarm),
    /// Chunks released before this were recovered from the publisher's cache
    /// (`input_recovered` notice, level warning: the link failed, nothing was lost).
    Recovered(Alarm),
    /// End of stream.
    End,
}

/// Ordering state of one stream.
#[derive(Debug, Clone)]
pub struct StreamOrder {
    cfg: OrderConfig,
    last_t_s: Option<f64>,
    dt_s: Option<f64>,
    /// Held chunks sorted by first time.
    held: Vec<ExcitationChunk>,
    /// Recent spans declared gaps (for telling "too late" from "duplicate").
    gap_spans: VecDeque<(f64, f64)>,
    counters: StreamCounters,
    /// Chunks announced lost before the next one ([`StreamOrder::note_lost`]).
    lost_before_next: u64,
    /// Recovered chunks released since the last live one.
    recovered_run: Option<RecoveredRun>,
    /// Set while the chunk after lost chunks is released: its gap alarm names them.
    lost_note: Option<u64>,
}

impl StreamOrder {
    /// A new stream.
    pub fn new(cfg: OrderConfig) -> Self {
        Self {
            cfg,
            last_t_s: None,
            dt_s: cfg.nominal_dt_s,
            held: Vec::new(),
            gap_spans: VecDeque::new(),
            counters: StreamCounters::default(),
            lost_before_next: 0,
            recovered_run: None,
            lost_note: None,
        }
    }

    /// The publisher could not give back `chunks` chunks before the next one it sends (its
    /// cache no longer held them, or it did not answer within the recovery window). The
    /// next chunk is released across the hole at once, after an `input_gap` alarm that
    /// names the lost chunks.
    pub fn note_lost(&mut self, chunks: u64) {
        self.counters.lost += chunks;
        self.lost_before_next += chunks;
    }

    /// Like [`StreamOrder::push`], saying how the chunk arrived.
    pub fn push_arrival(&mut self, chunk: ExcitationChunk, arrival: Arrival) -> Vec<Ordered> {
        let mut out = Vec::new();
        match arrival {
            Arrival::Recovered if !chunk.is_empty() => {
                self.counters.recovered += 1;
                let (first, last) = (chunk.t_s[0], chunk.t_s[chunk.t_s.len() - 1]);
                let run = self.recovered_run.get_or_insert(RecoveredRun {
                    chunks: 0,
                    samples: 0,
                    first_t_s: first,
                    last_t_s: last,
                });
                run.chunks += 1;
                run.samples += chunk.len() as u64;
                run.last_t_s = last;
            }
            Arrival::Recovered => {
                // The end-of-stream marker itself came from the cache.
                self.counters.recovered += 1;
                let at = self.last_t_s.unwrap_or(f64::NAN);
                self.recovered_run
                    .get_or_insert(RecoveredRun {
                        chunks: 0,
                        samples: 0,
                        first_t_s: at,
                        last_t_s: at,
                    })
                    .chunks += 1;
            }
            Arrival::Live => self.close_recovered_run(&mut out),
        }
        if self.lost_before_next > 0 && !chunk.is_empty() {
            self.release_lost(chunk, &mut out);
            return out;
        }
        out.extend(self.push(chunk));
        out
    }

    /// The chunk after chunks announced lost: released now, across the hole (if the hole
    /// is real; a chunk that turns out contiguous is released as usual).
    fn release_lost(&mut self, chunk: ExcitationChunk, out: &mut Vec<Ordered>) {
        let lost = std::mem::take(&mut self.lost_before_next);
        self.counters.received += 1;
        if chunk.t_s.len() >= 2 && self.dt_s.is_none() {
            self.dt_s = Some(chunk.t_s[1] - chunk.t_s[0]);
        }
        let first = chunk.t_s[0];
        if self.last_t_s.is_some_and(|prev| first <= prev) || self.is_next(first) {
            // Nothing actually missing before it (or it overlaps): the usual rules apply.
            self.counters.received -= 1;
            out.extend(self.push(chunk));
            return;
        }
        // Chunks held for reordering that precede it go first.
        while self.held.first().is_some_and(|h| h.t_s[0] < first) {
            let c = self.held.remove(0);
            self.release(c, out);
        }
        self.lost_note = Some(lost);
        self.release(chunk, out);
        self.lost_note = None;
        self.drain_contiguous(out);
    }

    fn close_recovered_run(&mut self, out: &mut Vec<Ordered>) {
        let Some(run) = self.recovered_run.take() else {
            return;
        };
        let dt = self.dt_s.unwrap_or(0.0);
        let span_s = run.last_t_s - run.first_t_s + dt;
        out.push(Ordered::Recovered(Alarm {
            t_s: run.first_t_s,
            kind: "input_recovered".into(),
            level: AlarmLevel::Warning,
            value: span_s,
            threshold: 0.0,
            message: format!(
                "{} chunk(s) ({} samples, {span_s:.6} s between t = {} s and {} s) were missed on the live \
                 path and recovered from the publisher's cache: solved in order, nothing lost",
                run.chunks, run.samples, run.first_t_s, run.last_t_s
            ),
        }));
    }

    /// Counters so far.
    pub fn counters(&self) -> StreamCounters {
        self.counters
    }

    /// Counts a malformed payload on this stream.
    pub fn count_malformed(&mut self) {
        self.counters.malformed += 1;
    }

    /// Time of the last released sample.
    pub fn last_t_s(&self) -> Option<f64> {
        self.last_t_s
    }

    fn threshold_s(&self) -> Option<f64> {
        self.dt_s.map(|dt| self.cfg.gap_factor * dt)
    }

    /// Is `first` the sample right after the last released one?
    fn is_next(&self, first: f64) -> bool {
        match (self.last_t_s, self.threshold_s()) {
            (None, _) => true,
            (Some(last), Some(th)) => first - last <= th,
            // Interval unknown yet (only 1-sample chunks so far): accept in order.
            (Some(_), None) => true,
        }
    }

    /// Feeds one chunk (a zero-row chunk is the end of stream); returns what is released.
    pub fn push(&mut self, chunk: ExcitationChunk) -> Vec<Ordered> {
        let mut out = Vec::new();
        self.counters.received += 1;
        if chunk.is_empty() {
            self.counters.ends += 1;
            while !self.held.is_empty() {
                let c = self.held.remove(0);
                self.release(c, &mut out);
            }
            self.close_recovered_run(&mut out);
            out.push(Ordered::End);
            // A later chunk starts a new stream (e.g. a second replay).
            let counters = self.counters;
            *self = Self::new(self.cfg);
            self.counters = counters;
            return out;
        }
        if chunk.t_s.len() >= 2 && self.dt_s.is_none() {
            self.dt_s = Some(chunk.t_s[1] - chunk.t_s[0]);
        }
        let first = chunk.t_s[0];
        let last = chunk.t_s[chunk.t_s.len() - 1];
        if let Some(prev) = self.last_t_s {
            if last <= prev {
                if self.gap_spans.iter().any(|(a, b)| first > *a && last < *b) {
                    self.counters.refused += 1;
                } else {
                    self.counters.duplicates += 1;
                }
                return out;
            }
            if first <= prev {
                // Overlap: keep only the new tail.
                self.counters.duplicates += 1;
                let keep = chunk.t_s.partition_point(|t| *t <= prev);
                let chunk = tail(chunk, keep);
                self.release(chunk, &mut out);
                self.drain_contiguous(&mut out);
                return out;
            }
        }
        if self.held.iter().any(|h| h.t_s[0] == first) {
            self.counters.duplicates += 1;
            return out;
        }
        if self.is_next(first) {
            self.release(chunk, &mut out);
            self.drain_contiguous(&mut out);
        } else {
            let at = self.held.partition_point(|h| h.t_s[0] < first);
            self.held.insert(at, chunk);
            if self.held.len() > self.cfg.reorder_window {
                let c = self.held.remove(0);
                self.release(c, &mut out);
                self.drain_contiguous(&mut out);
            }
        }
        out
    }

    fn drain_contiguous(&mut self, out: &mut Vec<Ordered>) {
        while let Some(h) = self.held.first() {
            if self.last_t_s.is_some_and(|l| h.t_s[h.t_s.len() - 1] <= l) {
                self.held.remove(0);
                self.counters.duplicates += 1;
                continue;
            }
            if !self.is_next(h.t_s[0]) {
                break;
            }
            let c = self.held.remove(0);
            self.counters.reordered += 1;
            self.release(c, out);
        }
    }

    fn gap_alarm(&mut self, before: f64, after: f64, out: &mut Vec<Ordered>) {
        let dt = self.dt_s.unwrap_or(after - before);
        let missing = ((after - before) / dt).round() as i64 - 1;
        self.counters.gaps += 1;
        self.counters.missing_samples += missing.max(1) as u64;
        self.gap_spans.push_back((before, after));
        if self.gap_spans.len() > 64 {
            self.gap_spans.pop_front();
        }
        let lost = match self.lost_note.take() {
            Some(n) => format!(
                "; {n} chunk(s) could not be recovered (the publisher's cache no longer held them, \
                 or it did not answer within the recovery window)"
            ),
            None => String::new(),
        };
        out.push(Ordered::Gap(Alarm {
            t_s: after,
            kind: "input_gap".into(),
            level: AlarmLevel::Warning,
            value: after - before,
            threshold: self.cfg.gap_factor * dt,
            message: format!(
                "input gap of {:.6} s (about {} sample(s) missing) between t = {before} s and {after} s{lost}; \
                 nothing is filled in: the solver continues from its last state with the next sample",
                after - before,
                missing.max(1)
            ),
        }));
    }

    /// Releases a chunk that follows the last released sample (possibly across a gap).
    fn release(&mut self, chunk: ExcitationChunk, out: &mut Vec<Ordered>) {
        if let (Some(prev), Some(th)) = (self.last_t_s, self.threshold_s())
            && chunk.t_s[0] - prev > th
        {
            self.gap_alarm(prev, chunk.t_s[0], out);
        }
        if let Some(th) = self.threshold_s() {
            let jumps: Vec<(f64, f64)> = chunk
                .t_s
                .windows(2)
                .filter(|w| w[1] - w[0] > th)
                .map(|w| (w[0], w[1]))
                .collect();
            for (a, b) in jumps {
                self.gap_alarm(a, b, out);
            }
        }
        self.last_t_s = chunk.t_s.last().copied();
        self.counters.samples += chunk.len() as u64;
        out.push(Ordered::Chunk(chunk));
    }
}

/// The chunk without its first `skip` rows.
fn tail(chunk: ExcitationChunk, skip: usize) -> ExcitationChunk {
    let n = chunk.t_s.len();
    ExcitationChunk {
        t_s: chunk.t_s[skip.min(n)..].to_vec(),
        road: chunk.road.slice(skip.min(n)..n),
        gps: chunk.gps.as_ref().map(|g| g.slice(skip.min(n)..n)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wheelvib_wire::Road;

    const DT: f64 = 0.001;

    fn chunk(start: usize, n: usize) -> ExcitationChunk {
        let t_s: Vec<f64> = (start..start + n).map(|i| i as f64 * DT).collect();
        let road_m = t_s.iter().map(|t| t * 2.0).collect();
        ExcitationChunk {
            gps: None,
            t_s,
            road: Road::RoadSpeed {
                road_m,
                speed_m_s: None,
            },
        }
    }

    fn eos() -> ExcitationChunk {
        ExcitationChunk {
            gps: None,
            t_s: vec![],
            road: Road::RoadSpeed {
                road_m: vec![],
                speed_m_s: None,
            },
        }
    }

    fn times(out: &[Ordered]) -> Vec<f64> {
        out.iter()
            .filter_map(|o| {
                if let Ordered::Chunk(c) = o {
                    Some(c.t_s.clone())
                } else {
                    None
                }
            })
            .flatten()
            .collect()
    }

    fn gaps(out: &[Ordered]) -> usize {
        out.iter().filter(|o| matches!(o, Ordered::Gap(_))).count()
    }

    #[test]
    fn in_order_passes_through() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let mut out = Vec::new();
        for k in 0..5 {
            out.extend(s.push(chunk(k * 10, 10)));
        }
        out.extend(s.push(eos()));
        assert_eq!(times(&out), chunk(0, 50).t_s);
        assert_eq!(gaps(&out), 0);
        assert_eq!(out.last(), Some(&Ordered::End));
        assert_eq!(s.counters().samples, 50);
    }

    #[test]
    fn duplicates_dropped_and_counted() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let mut out = s.push(chunk(0, 10));
        out.extend(s.push(chunk(0, 10)));
        out.extend(s.push(chunk(10, 10)));
        out.extend(s.push(chunk(5, 10))); // fully seen
        out.extend(s.push(chunk(15, 10))); // overlaps 15..20, keeps 20..25
        assert_eq!(times(&out), chunk(0, 25).t_s);
        assert_eq!(s.counters().duplicates, 3);
        assert_eq!(gaps(&out), 0);
    }

    #[test]
    fn out_of_order_within_window_is_reordered() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let mut out = s.push(chunk(0, 10));
        out.extend(s.push(chunk(20, 10)));
        out.extend(s.push(chunk(30, 10)));
        assert_eq!(times(&out).len(), 10, "held until the hole is filled");
        out.extend(s.push(chunk(10, 10)));
        assert_eq!(times(&out), chunk(0, 40).t_s);
        assert_eq!(s.counters().reordered, 2);
        assert_eq!(gaps(&out), 0);
    }

    #[test]
    fn overflow_declares_a_gap_and_late_chunk_is_refused() {
        let cfg = OrderConfig {
            reorder_window: 2,
            ..OrderConfig::default()
        };
        let mut s = StreamOrder::new(cfg);
        let mut out = s.push(chunk(0, 10));
        for k in 2..5 {
            out.extend(s.push(chunk(k * 10, 10)));
        }
        // Third held chunk overflowed the window of 2: chunk 2 released across the hole.
        assert_eq!(gaps(&out), 1);
        let alarm = out
            .iter()
            .find_map(|o| {
                if let Ordered::Gap(a) = o {
                    Some(a.clone())
                } else {
                    None
                }
            })
            .unwrap();
        assert_eq!(alarm.kind, "input_gap");
        assert_eq!(alarm.level, AlarmLevel::Warning);
        assert!((alarm.t_s - 0.020).abs() < 1e-12);
        assert!((alarm.value - 0.011).abs() < 1e-12, "{}", alarm.value);
        assert!(
            alarm.message.contains("10 sample(s) missing"),
            "{}",
            alarm.message
        );
        out.extend(s.push(chunk(10, 10))); // too late
        assert_eq!(s.counters().refused, 1);
        out.extend(s.push(eos()));
        let mut expected = chunk(0, 10).t_s;
        expected.extend(chunk(20, 30).t_s);
        assert_eq!(times(&out), expected);
    }

    #[test]
    fn real_gap_is_reported_at_end_of_stream() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let mut out = s.push(chunk(0, 10));
        out.extend(s.push(chunk(100, 10)));
        assert_eq!(gaps(&out), 0);
        out.extend(s.push(eos()));
        assert_eq!(gaps(&out), 1);
        assert_eq!(times(&out).len(), 20);
        assert_eq!(s.counters().gaps, 1);
    }

    #[test]
    fn jump_inside_a_chunk_is_a_gap() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let mut c = chunk(0, 10);
        for t in &mut c.t_s[5..] {
            *t += 0.5;
        }
        let out = s.push(c);
        assert_eq!(gaps(&out), 1);
    }

    fn alarms(out: &[Ordered]) -> Vec<&Alarm> {
        out.iter()
            .filter_map(|o| match o {
                Ordered::Gap(a) | Ordered::Recovered(a) => Some(a),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn recovered_chunks_are_solved_in_order_and_reported_once() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let mut out = s.push_arrival(chunk(0, 10), Arrival::Live);
        for k in 1..4 {
            out.extend(s.push_arrival(chunk(k * 10, 10), Arrival::Recovered));
        }
        assert!(
            alarms(&out).is_empty(),
            "reported when the live stream resumes"
        );
        out.extend(s.push_arrival(chunk(40, 10), Arrival::Live));
        out.extend(s.push_arrival(eos(), Arrival::Live));
        assert_eq!(times(&out), chunk(0, 50).t_s);
        let a = alarms(&out);
        assert_eq!(a.len(), 1);
        assert_eq!(a[0].kind, "input_recovered");
        assert_eq!(a[0].t_s, 0.010);
        assert!((a[0].value - 0.030).abs() < 1e-12, "{}", a[0].value);
        assert!(
            a[0].message.starts_with("3 chunk(s) (30 samples"),
            "{}",
            a[0].message
        );
        // The recovered notice comes right before the live chunk that follows.
        let i = out
            .iter()
            .position(|o| matches!(o, Ordered::Recovered(_)))
            .unwrap();
        assert!(matches!(&out[i + 1], Ordered::Chunk(c) if c.t_s[0] == 0.040));
        let c = s.counters();
        assert_eq!((c.recovered, c.lost, c.gaps, c.reordered), (3, 0, 0, 0));
    }

    #[test]
    fn a_recovered_tail_is_reported_before_the_end() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let mut out = s.push_arrival(chunk(0, 10), Arrival::Live);
        out.extend(s.push_arrival(chunk(10, 10), Arrival::Recovered));
        out.extend(s.push_arrival(eos(), Arrival::Recovered));
        assert!(
            matches!(&out[out.len() - 2], Ordered::Recovered(a) if a.message.starts_with("2 chunk(s) (10 samples"))
        );
        assert_eq!(out.last(), Some(&Ordered::End));
        assert_eq!(s.counters().recovered, 2);
    }

    #[test]
    fn lost_chunks_make_one_gap_at_once_naming_them() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let mut out = s.push_arrival(chunk(0, 10), Arrival::Live);
        // Chunks 1..=4 are gone for good; 5 and 6 came back from the cache; 7 is live.
        s.note_lost(4);
        out.extend(s.push_arrival(chunk(50, 10), Arrival::Recovered));
        // Released at once, not held in the reorder buffer.
        assert_eq!(times(&out).len(), 20);
        out.extend(s.push_arrival(chunk(60, 10), Arrival::Recovered));
        out.extend(s.push_arrival(chunk(70, 10), Arrival::Live));
        out.extend(s.push_arrival(eos(), Arrival::Live));
        let mut expect = chunk(0, 10).t_s;
        expect.extend(chunk(50, 30).t_s);
        assert_eq!(times(&out), expect);
        let a = alarms(&out);
        assert_eq!(a.len(), 2, "{a:#?}");
        assert_eq!(a[0].kind, "input_gap");
        assert_eq!(a[0].t_s, 0.050);
        assert!((a[0].value - 0.041).abs() < 1e-12);
        assert!(
            a[0].message.contains("40 sample(s) missing")
                && a[0].message.contains("4 chunk(s) could not be recovered"),
            "{}",
            a[0].message
        );
        assert_eq!(a[1].kind, "input_recovered");
        let c = s.counters();
        assert_eq!(
            (c.recovered, c.lost, c.gaps, c.missing_samples),
            (2, 4, 1, 40)
        );
    }

    #[test]
    fn stream_restarts_after_end() {
        let mut s = StreamOrder::new(OrderConfig::default());
        let _ = s.push(chunk(0, 10));
        let _ = s.push(eos());
        let out = s.push(chunk(0, 10));
        assert_eq!(times(&out).len(), 10);
        assert_eq!(s.counters().duplicates, 0);
    }
}
