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

use std::collections::BTreeMap;

use wheelvib_exposure::alarm::{Alarm, ExposureRow};
use wheelvib_net::CacheOptions;
use wheelvib_net::publisher::Publisher;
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
}

impl Default for ZenohOptions {
    fn default() -> Self {
        Self {
            responses: true,
            alarms: true,
            cache: Some(CacheOptions::default()),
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
            s.response = Some(p);
        }
        for p in [s.response, s.alarm].into_iter().flatten() {
            let key = p.key();
            p.undeclare().map_err(zerr(&key))?;
        }
        Ok(())
    }
}

impl Sink for ZenohSink {
    fn name(&self) -> &str {
        SINK
    }

    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError> {
        GUARD.live(self.finished)?;
        GUARD.begin(&info.id, self.streams.contains_key(&info.id))?;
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
        }
        Ok(SinkReport {
            sink: SINK.into(),
            streams: self.streams_begun,
            response_rows: self.response_rows,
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

        let mut sink = ZenohSink::new(publisher.clone(), ZenohOptions::default());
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
}
