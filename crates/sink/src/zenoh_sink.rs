//! Zenoh result publisher.
//!
//! Per stream: every response chunk as one Arrow IPC sample (the `response` table's columns)
//! on `wheelvib/<trial>/<chair>/response`, every alarm as a JSON object on
//! `wheelvib/<trial>/<chair>/alarm`, and a zero-row response batch when the stream ends.
//! Publishers use `CongestionControl::Block`: a slow subscriber slows the run rather than
//! losing samples. With [`ZenohOptions::cache`] (the default) both are `wheelvib-net`
//! publishers with a recovery cache, as the excitation replay's: numbered samples, the last
//! ones kept (the response cache sized from the first chunk, like the replay's), heartbeats,
//! so that a subscriber that missed some (a recorder whose link dropped) recovers them in
//! order (`wheelvib record`, or zenoh-ext's `AdvancedSubscriber`).
//!
//! **A stream's end is kept for those who missed it.** When a stream ends, its cached
//! publishers stay declared (their caches answering) until a subscriber confirms it has the
//! results up to their end (the liveliness token `wheelvib/<trial>/<chair>/recorded`, which
//! `wheelvib record` declares), or [`ZenohOptions::linger`] has passed since the end. A
//! stream nobody subscribed to is let go at once. [`Sink::finish`] waits for the streams
//! still kept (at most `linger` after each end; at most [`crate::shutdown::SHUTDOWN_WAIT`]
//! once shutdown was requested), so a node that exits at the end of its streams does not
//! take the tail of their results with it while a recorder's link is down.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use wheelvib_exposure::alarm::{Alarm, ExposureRow};
use wheelvib_net::CacheOptions;
use wheelvib_net::publisher::Publisher;
use wheelvib_net::tokens::TokenWatch;
use wheelvib_solver::response::{ResponseChunk, ResponseSchema, WindowSummary};
use wheelvib_wire::stream::StreamId;
use wheelvib_wire::{encode_alarm, encode_response, end_of_stream_response};

use crate::guard::Guard;
use crate::{Sink, SinkError, SinkReport, StreamInfo};

const SINK: &str = "zenoh";
const GUARD: Guard = Guard(SINK);

/// What the Zenoh sink publishes.
#[derive(Debug, Clone, PartialEq)]
pub struct ZenohOptions {
    /// Publish response chunks (and the end-of-stream batch).
    pub responses: bool,
    /// Publish alarms.
    pub alarms: bool,
    /// Keep the recent samples of each publisher for subscribers to recover (`None`: plain
    /// publishers, what a subscriber misses is lost).
    pub cache: Option<CacheOptions>,
    /// How long after a stream's end its cached publishers are kept for a subscriber that
    /// has not confirmed the end yet (see the module docs).
    pub linger: Duration,
}

/// Default [`ZenohOptions::linger`].
pub const DEFAULT_LINGER: Duration = Duration::from_secs(30);

impl Default for ZenohOptions {
    fn default() -> Self {
        Self {
            responses: true,
            alarms: true,
            cache: Some(CacheOptions::default()),
            linger: DEFAULT_LINGER,
        }
    }
}

/// Bytes an alarm's JSON takes at most, for sizing the alarm publisher's cache.
const ALARM_BYTES: u64 = 1024;

struct StreamPubs {
    schema: std::sync::Arc<ResponseSchema>,
    /// Declared with the first chunk (which sizes its cache), or at the end.
    response: Option<Publisher>,
    alarm: Option<Publisher>,
    dt_s: f64,
    response_key: String,
    alarm_key: String,
    /// A subscriber matched the response publisher at some point.
    ever_matched: bool,
}

/// A stream that has ended, its publishers kept for a subscriber that missed the end.
struct Ended {
    id: StreamId,
    at: Instant,
    ever_matched: bool,
    publishers: Vec<Publisher>,
}

/// Why a kept stream is let go.
#[derive(Debug, PartialEq)]
enum LetGo {
    /// Confirmed by a recorder, nobody subscribed, or no cache to keep.
    Done,
    /// Kept for `linger` without a confirmation.
    Unconfirmed,
}

/// Publishes results on an open Zenoh session (which the caller configures and owns).
pub struct ZenohSink {
    session: zenoh::Session,
    opts: ZenohOptions,
    streams: BTreeMap<StreamId, StreamPubs>,
    streams_begun: usize,
    response_rows: u64,
    samples: u64,
    finished: bool,
    /// Ended streams whose publishers are kept.
    ended: Vec<Ended>,
    /// The recorders' confirmations, watched from each stream's beginning until it is let
    /// go.
    recorded: TokenWatch,
    notes: Vec<String>,
}

fn zerr(key: &str) -> impl Fn(wheelvib_net::NetError) -> SinkError + '_ {
    move |e| SinkError::Zenoh {
        key: key.to_string(),
        message: e.to_string(),
    }
}

impl ZenohSink {
    /// A sink publishing on `session`.
    pub fn new(session: zenoh::Session, opts: ZenohOptions) -> Self {
        Self {
            session,
            opts,
            streams: BTreeMap::new(),
            streams_begun: 0,
            response_rows: 0,
            samples: 0,
            finished: false,
            ended: Vec::new(),
            recorded: TokenWatch::new(),
            notes: Vec::new(),
        }
    }

    /// Samples published so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Declares a publisher on `key` whose cache holds `max_samples` samples.
    fn declare(&self, key: &str, max_samples: usize) -> Result<Publisher, SinkError> {
        let cache = self.opts.cache.map(|c| (c, max_samples));
        Publisher::declare_wait(&self.session, key, cache).map_err(zerr(key))
    }

    fn stream(&mut self, id: &StreamId) -> Result<&mut StreamPubs, SinkError> {
        GUARD.live(self.finished)?;
        GUARD.open(id, self.streams.get_mut(id))
    }

    fn close(&mut self, id: &StreamId) -> Result<(), SinkError> {
        let mut s = GUARD.open(id, self.streams.remove(id))?;
        if self.opts.responses {
            let p = match s.response.take() {
                Some(p) => p,
                None => self.declare(&s.response_key, 1)?,
            };
            p.put(end_of_stream_response(&s.schema))
                .map_err(zerr(&s.response_key))?;
            self.samples += 1;
            s.ever_matched = s.ever_matched || p.matching_now();
            s.response = Some(p);
        }
        self.ended.push(Ended {
            id: id.clone(),
            at: Instant::now(),
            ever_matched: s.ever_matched,
            publishers: [s.response, s.alarm].into_iter().flatten().collect(),
        });
        self.let_go(Instant::now(), false)
    }

    /// Whether the kept stream `e` can be let go at `now`.
    fn let_go_of(&self, e: &Ended, now: Instant, seen: impl Fn(&str) -> bool) -> Option<LetGo> {
        if self.opts.cache.is_none() || !e.ever_matched || seen(&e.id.recorded_key()) {
            Some(LetGo::Done)
        } else if now.saturating_duration_since(e.at) >= self.opts.linger {
            Some(LetGo::Unconfirmed)
        } else {
            None
        }
    }

    /// Undeclares the publishers of the kept streams that can be let go (all of them with
    /// `all`), noting those no subscriber confirmed.
    fn let_go(&mut self, now: Instant, all: bool) -> Result<(), SinkError> {
        let mut first_error = None;
        for e in std::mem::take(&mut self.ended) {
            let seen = |key: &str| self.recorded.seen(key);
            let why = match self.let_go_of(&e, now, seen) {
                None if all => LetGo::Unconfirmed,
                None => {
                    self.ended.push(e);
                    continue;
                }
                Some(why) => why,
            };
            if why == LetGo::Unconfirmed {
                self.notes.push(format!(
                    "results of {}: no recorder confirmed having their end ({}) within {:.0} s of it; a subscriber that missed the end lacks it",
                    e.id,
                    e.id.recorded_key(),
                    now.saturating_duration_since(e.at).as_secs_f64()
                ));
            }
            if let Err(err) = self.release(e) {
                first_error.get_or_insert(err);
            }
        }
        first_error.map_or(Ok(()), Err)
    }

    /// Stops watching for `e`'s confirmation and undeclares its publishers (every one, even
    /// after a failure: the first failure is returned).
    fn release(&mut self, e: Ended) -> Result<(), SinkError> {
        self.recorded.unwatch(&e.id.recorded_key());
        let mut first_error = None;
        for p in e.publishers {
            let key = p.key();
            if let Err(err) = p.undeclare() {
                first_error.get_or_insert_with(|| zerr(&key)(err));
            }
        }
        first_error.map_or(Ok(()), Err)
    }

    /// Waits until every kept stream can be let go: at most `linger` after its end, and at
    /// most [`crate::shutdown::SHUTDOWN_WAIT`] once shutdown was requested.
    fn wait_for_confirmations(&self) {
        let watch = &self.recorded;
        let Some(last) = self.ended.iter().map(|e| e.at).max() else {
            return;
        };
        let deadline = last + self.opts.linger;
        let cut_short = Instant::now() + crate::shutdown::SHUTDOWN_WAIT;
        watch.wait_until(deadline, Duration::from_millis(100), |seen| {
            let now = Instant::now();
            if crate::shutdown::requested() && now >= cut_short {
                return false;
            }
            self.ended
                .iter()
                .any(|e| self.let_go_of(e, now, |k| seen.contains(k)).is_none())
        });
    }
}

impl Sink for ZenohSink {
    fn name(&self) -> &str {
        SINK
    }

    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError> {
        GUARD.live(self.finished)?;
        GUARD.begin(&info.id, self.streams.contains_key(&info.id))?;
        // A stream that starts again supersedes its kept end.
        while let Some(i) = self.ended.iter().position(|e| e.id == info.id) {
            let e = self.ended.swap_remove(i);
            self.release(e)?;
        }
        self.let_go(Instant::now(), false)?;
        if self.opts.cache.is_some() {
            let key = info.id.recorded_key();
            self.recorded
                .watch_wait(&self.session, &key)
                .map_err(zerr(&key))?;
        }
        let response_key = info.id.response_key();
        let alarm_key = info.id.alarm_key();
        let alarm = if self.opts.alarms {
            let max = self
                .opts
                .cache
                .map_or(1, |c| (c.max_bytes / ALARM_BYTES).max(1) as usize);
            Some(self.declare(&alarm_key, max)?)
        } else {
            None
        };
        self.streams.insert(
            info.id.clone(),
            StreamPubs {
                schema: info.schema.clone(),
                response: None,
                alarm,
                dt_s: info.dt_s,
                response_key,
                alarm_key,
                ever_matched: false,
            },
        );
        self.streams_begun += 1;
        Ok(())
    }

    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError> {
        let responses = self.opts.responses;
        let cache = self.opts.cache;
        let s = self.stream(id)?;
        // An empty chunk would read as end of stream on the wire: skip it.
        if !responses || chunk.is_empty() {
            return Ok(());
        }
        let bytes = encode_response(chunk).map_err(|e| SinkError::Encode {
            key: s.response_key.clone(),
            message: e.to_string(),
        })?;
        if s.response.is_none() {
            // The cache holds whole chunks: sized from the first one, as the replay's.
            let span_s = chunk.len() as f64 * s.dt_s;
            let max = cache.map_or(1, |c| c.max_chunks(span_s, bytes.len() as u64));
            let key = s.response_key.clone();
            let p = self.declare(&key, max)?;
            let s = self.stream(id)?;
            s.response = Some(p);
        }
        let s = self.stream(id)?;
        let Some(p) = &s.response else {
            return Ok(());
        };
        p.put(bytes).map_err(zerr(&s.response_key))?;
        if !s.ever_matched {
            s.ever_matched = p.matching_now();
        }
        self.samples += 1;
        self.response_rows += chunk.len() as u64;
        Ok(())
    }

    fn window(&mut self, id: &StreamId, _w: &WindowSummary) -> Result<(), SinkError> {
        self.stream(id).map(|_| ())
    }

    fn alarm(&mut self, id: &StreamId, a: &Alarm) -> Result<(), SinkError> {
        let s = self.stream(id)?;
        if let Some(p) = &s.alarm {
            p.put(encode_alarm(id, a)).map_err(zerr(&s.alarm_key))?;
            self.samples += 1;
        }
        Ok(())
    }

    fn exposure(&mut self, id: &StreamId, _rows: &[ExposureRow]) -> Result<(), SinkError> {
        self.stream(id).map(|_| ())
    }

    fn end_stream(&mut self, id: &StreamId, _complete: bool) -> Result<(), SinkError> {
        GUARD.live(self.finished)?;
        self.close(id)
    }

    fn finish(&mut self) -> Result<SinkReport, SinkError> {
        if !self.finished {
            let ids: Vec<StreamId> = self.streams.keys().cloned().collect();
            for id in ids {
                self.close(&id)?;
            }
            self.finished = true;
            self.wait_for_confirmations();
            self.let_go(Instant::now(), true)?;
        }
        Ok(SinkReport {
            sink: SINK.into(),
            streams: self.streams_begun,
            response_rows: self.response_rows,
            notes: self.notes.clone(),
            ..SinkReport::default()
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use std::time::Duration;

    use wheelvib_exposure::alarm::AlarmLevel;
    use wheelvib_wire::{decode_alarm, decode_response};
    use zenoh::Wait;

    use super::*;
    use crate::testutil::{alarm, chunk, stream_info};

    fn config(listen: Option<u16>, connect: Option<u16>) -> zenoh::Config {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", r#""peer""#).unwrap();
        c.insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        let eps =
            |p: Option<u16>| p.map_or("[]".to_string(), |p| format!(r#"["tcp/127.0.0.1:{p}"]"#));
        c.insert_json5("listen/endpoints", &eps(listen)).unwrap();
        c.insert_json5("connect/endpoints", &eps(connect)).unwrap();
        c
    }

    fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    }

    /// Blocks until `session` knows a subscriber for `key` (no sleeps: a matching listener).
    fn wait_for_subscriber(session: &zenoh::Session, key: &str) {
        let probe = session.declare_publisher(key.to_string()).wait().unwrap();
        let listener = probe.matching_listener().wait().unwrap();
        if probe.matching_status().wait().unwrap().matching() {
            return;
        }
        loop {
            let status = listener
                .recv_timeout(Duration::from_secs(20))
                .unwrap()
                .expect("no subscriber in 20 s");
            if status.matching() {
                return;
            }
        }
    }

    #[test]
    fn chunks_and_alarms_arrive_over_loopback_and_decode_to_the_same_values() {
        let port = free_port();
        let publisher = zenoh::open(config(Some(port), None)).wait().unwrap();
        let subscriber = zenoh::open(config(None, Some(port))).wait().unwrap();
        let sub = subscriber.declare_subscriber("wheelvib/**").wait().unwrap();
        let info = stream_info("loop", "c7");
        wait_for_subscriber(&publisher, &info.id.response_key());
        wait_for_subscriber(&publisher, &info.id.alarm_key());

        // The subscriber here does not confirm the end: let the stream go at once.
        let opts = ZenohOptions {
            linger: Duration::ZERO,
            ..ZenohOptions::default()
        };
        let mut sink = ZenohSink::new(publisher.clone(), opts);
        let chunks = [
            chunk(&info.schema, 0, 100, 3),
            chunk(&info.schema, 100, 250, 4),
        ];
        let a = alarm(0.05, AlarmLevel::Critical);
        sink.begin_stream(&info).unwrap();
        sink.response(&info.id, &chunks[0]).unwrap();
        sink.alarm(&info.id, &a).unwrap();
        sink.response(&info.id, &chunks[1]).unwrap();
        sink.end_stream(&info.id, true).unwrap();
        let report = sink.finish().unwrap();
        assert_eq!(report.response_rows, 350);
        assert_eq!(sink.samples(), 4);

        let mut got_chunks = Vec::new();
        let mut got_alarms = Vec::new();
        let mut ended = false;
        while !ended || got_alarms.is_empty() {
            let sample = sub
                .recv_timeout(Duration::from_secs(20))
                .unwrap()
                .expect("sample within 20 s");
            let bytes = sample.payload().to_bytes();
            if sample.key_expr().as_str() == info.id.alarm_key() {
                got_alarms.push(decode_alarm(&bytes).unwrap());
            } else {
                assert_eq!(sample.key_expr().as_str(), info.id.response_key());
                let c = decode_response(&bytes).unwrap();
                if c.is_empty() {
                    ended = true;
                } else {
                    got_chunks.push(c);
                }
            }
        }
        assert_eq!(got_chunks.len(), 2);
        for (g, w) in got_chunks.iter().zip(&chunks) {
            assert_eq!(g.schema.columns, w.schema.columns);
            for (gc, wc) in g.columns.iter().zip(&w.columns) {
                assert!(gc.iter().zip(wc).all(|(x, y)| x.to_bits() == y.to_bits()));
                assert_eq!(gc.len(), wc.len());
            }
        }
        assert_eq!(got_alarms, vec![(info.id.clone(), a)]);
    }

    /// The samples `session`'s query of the response cache of `id` brings back.
    fn cached(session: &zenoh::Session, id: &StreamId) -> usize {
        let replies = session
            .get(format!("{}/@adv/pub/**", id.response_key()))
            .accept_replies(zenoh::query::ReplyKeyExpr::Any)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(5))
            .wait()
            .unwrap();
        let mut n = 0;
        while let Ok(r) = replies.recv() {
            n += usize::from(r.result().is_ok());
        }
        n
    }

    /// After a stream's end its cache still answers, until a recorder confirms the end;
    /// `finish` waits for that confirmation (not for the linger) and then lets it go.
    #[test]
    fn an_ended_stream_is_kept_until_a_recorder_confirms_it() {
        let port = free_port();
        let node = zenoh::open(config(Some(port), None)).wait().unwrap();
        let recorder = zenoh::open(config(None, Some(port))).wait().unwrap();
        let info = stream_info("keep", "c1");
        let _sub = recorder
            .declare_subscriber(info.id.response_key())
            .wait()
            .unwrap();
        wait_for_subscriber(&node, &info.id.response_key());
        let opts = ZenohOptions {
            linger: Duration::from_secs(600),
            ..ZenohOptions::default()
        };
        let mut sink = ZenohSink::new(node.clone(), opts);
        sink.begin_stream(&info).unwrap();
        sink.response(&info.id, &chunk(&info.schema, 0, 100, 3))
            .unwrap();
        // Its cache's declaration has reached the recorder once its token has (declared
        // after it, on the same session).
        let token = recorder
            .liveliness()
            .declare_subscriber(format!("{}/@adv/pub/**", info.id.response_key()))
            .history(true)
            .wait()
            .unwrap();
        token
            .recv_timeout(Duration::from_secs(20))
            .unwrap()
            .unwrap();
        sink.end_stream(&info.id, true).unwrap();
        // The chunk and the end-of-stream batch, from the cache.
        assert_eq!(cached(&recorder, &info.id), 2);
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let finishing = std::thread::spawn(move || {
            let report = sink.finish();
            let _ = done_tx.send(());
            report
        });
        // Still kept while finishing, until the confirmation.
        assert_eq!(cached(&recorder, &info.id), 2);
        assert!(done_rx.try_recv().is_err());
        let _token = recorder
            .liveliness()
            .declare_token(info.id.recorded_key())
            .wait()
            .unwrap();
        done_rx
            .recv_timeout(Duration::from_secs(60))
            .expect("finish returns once the end is confirmed");
        let report = finishing.join().unwrap().unwrap();
        assert!(report.notes.is_empty(), "{:?}", report.notes);
        assert_eq!(cached(&recorder, &info.id), 0);
    }

    /// A stream nobody subscribed to is let go at its end; one whose subscriber never
    /// confirms is let go after the linger, with a note naming it, or when it starts
    /// again.
    #[test]
    fn unwatched_streams_go_at_once_and_unconfirmed_ones_after_the_linger() {
        let port = free_port();
        let node = zenoh::open(config(Some(port), None)).wait().unwrap();
        let other = zenoh::open(config(None, Some(port))).wait().unwrap();
        let opts = ZenohOptions {
            linger: Duration::from_secs(2),
            ..ZenohOptions::default()
        };
        let alone = stream_info("keep", "alone");
        let watched = stream_info("keep", "watched");
        let _sub = other
            .declare_subscriber(watched.id.response_key())
            .wait()
            .unwrap();
        wait_for_subscriber(&node, &watched.id.response_key());
        let mut sink = ZenohSink::new(node.clone(), opts);
        for info in [&alone, &watched] {
            sink.begin_stream(info).unwrap();
            sink.response(&info.id, &chunk(&info.schema, 0, 100, 3))
                .unwrap();
            sink.end_stream(&info.id, true).unwrap();
        }
        assert_eq!(cached(&other, &alone.id), 0);
        // The watched stream starts again: its kept end goes at once (no note for it).
        sink.begin_stream(&watched).unwrap();
        assert_eq!(cached(&other, &watched.id), 0);
        sink.response(&watched.id, &chunk(&watched.schema, 0, 100, 4))
            .unwrap();
        sink.end_stream(&watched.id, true).unwrap();
        let report = sink.finish().unwrap();
        assert_eq!(report.notes.len(), 1, "{:?}", report.notes);
        assert!(
            report.notes[0].contains("keep/watched"),
            "{:?}",
            report.notes
        );
        assert_eq!(cached(&other, &watched.id), 0);
    }
}
