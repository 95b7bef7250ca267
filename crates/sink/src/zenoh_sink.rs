//! Zenoh result publisher.
//!
//! Per stream: every response chunk as one Arrow IPC sample (the `response` table's columns)
//! on `wheelvib/<trial>/<chair>/response`, every alarm as a JSON object on
//! `wheelvib/<trial>/<chair>/alarm`, and a zero-row response batch when the stream ends.
//! Publishers use `CongestionControl::Block`: a slow subscriber slows the run rather than
//! losing samples.

use std::collections::BTreeMap;

use wheelvib_exposure::alarm::{Alarm, ExposureRow};
use wheelvib_solver::response::{ResponseChunk, ResponseSchema, WindowSummary};
use wheelvib_wire::stream::StreamId;
use wheelvib_wire::{encode_alarm, encode_response, end_of_stream_response};
use zenoh::Wait;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;

use crate::guard::Guard;
use crate::{Sink, SinkError, SinkReport, StreamInfo};

const SINK: &str = "zenoh";
const GUARD: Guard = Guard(SINK);

/// What the Zenoh sink publishes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohOptions {
    /// Publish response chunks (and the end-of-stream batch).
    pub responses: bool,
    /// Publish alarms.
    pub alarms: bool,
}

impl Default for ZenohOptions {
    fn default() -> Self {
        Self {
            responses: true,
            alarms: true,
        }
    }
}

struct StreamPubs {
    schema: std::sync::Arc<ResponseSchema>,
    response: Option<Publisher<'static>>,
    alarm: Option<Publisher<'static>>,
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

fn zerr(key: &str) -> impl Fn(zenoh::Error) -> SinkError + '_ {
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

    fn declare(&self, key: &str) -> Result<Publisher<'static>, SinkError> {
        self.session
            .declare_publisher(key.to_string())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zerr(key))
    }

    fn stream(&mut self, id: &StreamId) -> Result<&mut StreamPubs, SinkError> {
        GUARD.live(self.finished)?;
        GUARD.open(id, self.streams.get_mut(id))
    }

    fn close(&mut self, id: &StreamId) -> Result<(), SinkError> {
        let s = GUARD.open(id, self.streams.remove(id))?;
        if let Some(p) = &s.response {
            p.put(end_of_stream_response(&s.schema))
                .wait()
                .map_err(zerr(&s.response_key))?;
            self.samples += 1;
        }
        for p in [s.response, s.alarm].into_iter().flatten() {
            let key = p.key_expr().to_string();
            p.undeclare().wait().map_err(zerr(&key))?;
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
        let response = if self.opts.responses {
            Some(self.declare(&response_key)?)
        } else {
            None
        };
        let alarm = if self.opts.alarms {
            Some(self.declare(&alarm_key)?)
        } else {
            None
        };
        self.streams.insert(
            info.id.clone(),
            StreamPubs {
                schema: info.schema.clone(),
                response,
                alarm,
                response_key,
                alarm_key,
            },
        );
        self.streams_begun += 1;
        Ok(())
    }

    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError> {
        let s = self.stream(id)?;
        // An empty chunk would read as end of stream on the wire: skip it.
        let (Some(p), false) = (&s.response, chunk.is_empty()) else {
            return Ok(());
        };
        let bytes = encode_response(chunk).map_err(|e| SinkError::Encode {
            key: s.response_key.clone(),
            message: e.to_string(),
        })?;
        p.put(bytes).wait().map_err(zerr(&s.response_key))?;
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
            p.put(encode_alarm(id, a))
                .wait()
                .map_err(zerr(&s.alarm_key))?;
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
