//! Zenoh adapters: session settings, the live excitation subscriber and replay.
//!
//! # Backpressure (nothing is dropped)
//! The subscriber's callbacks hand samples to a bounded queue of
//! [`OrderConfig::fifo_capacity`](wheelvib_net::OrderConfig::fifo_capacity) samples (blocking while it is full, as Zenoh's FIFO
//! handler does); a thread drains it, decodes, orders and sends [`IngestEvent`]s into the
//! caller's bounded `mpsc` channel with `blocking_send`. When the pipeline is slow, that
//! send waits, the thread stops draining, the queue fills, Zenoh's receive thread blocks on
//! it, TCP's window closes, and a publisher declared with `CongestionControl::Block` (as
//! [`replay`] does) blocks in `put`. So a slow pipeline slows the publisher down instead of
//! losing samples.
//!
//! # Network faults
//! A replay with [`ReplayOptions::cache`] keeps its recent chunks; the subscriber recovers
//! what it missed while the route was down ([`wheelvib_net::recovery`]).

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use wheelvib_wire::{ExcitationChunk, Road, StreamId, encode_excitation};

use crate::IngestError;
use crate::reader::RecordingReader;
use wheelvib_net::CacheOptions;
use wheelvib_net::publisher::Publisher;

// The live subscriber.
mod subscribe;

pub use subscribe::{
    Confirmations, IngestEvent, IngestStats, STOP_POLL, SubscriptionHandle, subscribe_excitation,
};

/// Replay pace: `max` or `0` ([`Speed::Max`]), or a positive factor of real time. The one
/// grammar of it, for `--speed` ([`FromStr`](std::str::FromStr)) and for pipeline files
/// (serde, as a string: `"max"`, `"2.5"`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// × this factor of real time (1 = real time), against a monotonic clock.
    Realtime(f64),
    /// As fast as the subscriber takes it (blocking congestion control: nothing dropped).
    Max,
}

impl std::str::FromStr for Speed {
    type Err = String;
    /// `max` or `0` → [`Speed::Max`]; a positive number → [`Speed::Realtime`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.eq_ignore_ascii_case("max") {
            return Ok(Speed::Max);
        }
        match s.parse::<f64>() {
            Ok(0.0) => Ok(Speed::Max),
            Ok(x) if x.is_finite() && x > 0.0 => Ok(Speed::Realtime(x)),
            _ => Err(format!(
                "invalid speed {s:?}: use a positive factor (1 = real time), 0 or `max`"
            )),
        }
    }
}

impl std::fmt::Display for Speed {
    /// `max`, or the factor: what [`FromStr`](std::str::FromStr) reads back.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Speed::Max => f.write_str("max"),
            Speed::Realtime(x) => write!(f, "{x}"),
        }
    }
}

impl Serialize for Speed {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Speed {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// Replay settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// Pace.
    pub speed: Speed,
    /// Rows per published chunk.
    pub chunk_rows: usize,
    /// Wait up to this long for a matching subscriber before publishing (`None`: don't).
    pub wait_for_subscriber: Option<Duration>,
    /// After the end-of-stream marker, wait (at most this long) until a subscriber confirms
    /// it with the liveliness token `wheelvib/<trial>/<chair>/ended`, so that a process that
    /// exits right after the replay does not cut off data still in flight. `None`: don't wait
    /// (for a replay inside the subscribing process).
    pub wait_for_ack: Option<Duration>,
    /// Keep recent chunks for subscribers to recover after a network fault (an
    /// `AdvancedPublisher`: numbered chunks, a bounded cache, heartbeats, a liveliness
    /// token; [`wheelvib_net::recovery`]). `None`: a plain publisher, as before.
    pub cache: Option<CacheOptions>,
    /// The stream's events (segments of the recording, seconds from its first sample),
    /// sent on its first chunk ([`wheelvib_wire::EVENTS_METADATA_KEY`]) for the node that
    /// solves it. Empty: none.
    pub events: Vec<wheelvib_exposure::segment::Segment>,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            speed: Speed::Realtime(1.0),
            chunk_rows: 100,
            wait_for_subscriber: None,
            wait_for_ack: None,
            cache: None,
            events: Vec::new(),
        }
    }
}

/// What a replay sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayStats {
    /// Samples published.
    pub samples: u64,
    /// Chunks published (excluding the end-of-stream marker).
    pub chunks: u64,
    /// Payload bytes published.
    pub bytes: u64,
    /// Wall time (s).
    pub elapsed_s: f64,
    /// Chunks the publisher's recovery cache held at most (0 without a cache).
    pub cache_chunks: u64,
}

/// An empty chunk of the same layout (the end-of-stream marker).
fn end_marker(like: Option<&Road>) -> ExcitationChunk {
    let road = like.map_or(
        Road::FrontRear {
            front_m: vec![],
            rear_m: vec![],
        },
        Road::empty_like,
    );
    ExcitationChunk {
        t_s: vec![],
        road,
        gps: None,
    }
}

/// Publishes a recording on `id.excitation_key()`, paced by `opts.speed`, then the
/// end-of-stream marker. The publisher is reliable with `CongestionControl::Block`, so at
/// [`Speed::Max`] it goes exactly as fast as the subscribers take it and drops nothing.
/// `progress` is called with the number of samples sent so far after each chunk.
///
/// Validate the file first ([`crate::validate`]): an error in the middle of the file ends
/// the replay with that error and no end-of-stream marker.
pub async fn replay(
    session: &zenoh::Session,
    id: &StreamId,
    mut reader: RecordingReader,
    opts: ReplayOptions,
    progress: impl FnMut(u64),
) -> Result<ReplayStats, IngestError> {
    reader.set_chunk_rows(opts.chunk_rows);
    replay_chunks(session, id, reader, opts, progress).await
}

/// Like [`replay`], from chunks already in memory or from any other source (each item one
/// Zenoh sample; `opts.chunk_rows` is not applied). An error item ends the replay with that
/// error and no end-of-stream marker.
pub async fn replay_chunks(
    session: &zenoh::Session,
    id: &StreamId,
    chunks: impl IntoIterator<Item = Result<ExcitationChunk, IngestError>>,
    opts: ReplayOptions,
    progress: impl FnMut(u64),
) -> Result<ReplayStats, IngestError> {
    // The end-of-stream marker in the first chunk's layout (a lock only because the future
    // must be `Send`; never contended).
    let marker: std::sync::Mutex<Option<ExcitationChunk>> = std::sync::Mutex::new(None);
    let encoded = chunks.into_iter().map(|chunk| {
        let chunk = chunk?;
        if let Ok(mut first) = marker.lock()
            && first.is_none()
        {
            *first = Some(end_marker(Some(&chunk.road)));
        }
        let span_s = match chunk.t_s[..] {
            [a, b, ..] => Some((b - a) * chunk.len() as f64),
            _ => None,
        };
        Ok(Encoded {
            t0_s: chunk.t_s.first().copied(),
            rows: chunk.len() as u64,
            span_s,
            payload: encode_excitation(&chunk)?,
        })
    });
    publish(session, id, encoded, opts, progress, || {
        let eos = marker.lock().ok().and_then(|m| m.clone());
        Ok(encode_excitation(&eos.unwrap_or_else(|| end_marker(None)))?)
    })
    .await
}

/// Publishes a [`Spool`](crate::Spool) (a recording already read, validated and encoded)
/// as [`replay`] would: paced by `opts.speed`, then the end-of-stream marker. Publishing
/// only copies payloads, so at [`Speed::Max`] the subscribers set the pace.
pub async fn replay_spool<S: crate::spool::SpoolSummary>(
    session: &zenoh::Session,
    id: &StreamId,
    spool: crate::Spool<S>,
    opts: ReplayOptions,
    progress: impl FnMut(u64),
) -> Result<ReplayStats, IngestError> {
    let eos = spool.end_marker().to_vec();
    let dt_s = spool.summary().dt_s();
    let encoded = spool.into_chunks().map(move |c| {
        c.map(|c| Encoded {
            t0_s: Some(c.t0_s),
            rows: c.rows,
            span_s: Some(dt_s * c.rows as f64),
            payload: c.payload,
        })
    });
    publish(session, id, encoded, opts, progress, move || Ok(eos)).await
}

/// Publishes a [`Prepared`](crate::Prepared) recording: from its spool
/// ([`replay_spool`]), or by reading the file again ([`replay`]).
pub async fn replay_prepared(
    session: &zenoh::Session,
    id: &StreamId,
    prepared: crate::Prepared,
    opts: ReplayOptions,
    progress: impl FnMut(u64),
) -> Result<ReplayStats, IngestError> {
    match prepared {
        crate::Prepared::Spool(spool) => replay_spool(session, id, spool, opts, progress).await,
        crate::Prepared::Reread { reader, .. } => {
            replay(session, id, *reader, opts, progress).await
        }
    }
}

/// One chunk's payload, ready to put.
struct Encoded {
    t0_s: Option<f64>,
    rows: u64,
    /// Seconds of data in the chunk (rows × dt), when known.
    span_s: Option<f64>,
    payload: Vec<u8>,
}

/// The publishing loop shared by the replays: declare the publisher, wait for a subscriber
/// if asked, put every payload (paced), then the end-of-stream marker, then wait for the
/// subscriber's confirmation if asked.
async fn publish(
    session: &zenoh::Session,
    id: &StreamId,
    chunks: impl Iterator<Item = Result<Encoded, IngestError>>,
    opts: ReplayOptions,
    mut progress: impl FnMut(u64),
    end_of_stream: impl FnOnce() -> Result<Vec<u8>, IngestError>,
) -> Result<ReplayStats, IngestError> {
    let key = id.excitation_key();
    let mut chunks = chunks.peekable();
    // The cache holds whole chunks: sized from the first one (all but the last have the
    // same rows and layout).
    let cache = opts.cache.map(|cache| {
        let max_chunks = match chunks.peek() {
            Some(Ok(c)) => cache.max_chunks(c.span_s.unwrap_or(f64::NAN), c.payload.len() as u64),
            _ => 1,
        };
        (cache, max_chunks)
    });
    let publisher = Publisher::declare(session, &key, cache).await?;
    if let Some(timeout) = opts.wait_for_subscriber
        && !publisher.wait_for_match(timeout).await?
    {
        return Err(IngestError::NoSubscriber {
            key,
            waited_s: timeout.as_secs_f64(),
        });
    }
    let start = Instant::now();
    let mut stats = ReplayStats {
        samples: 0,
        chunks: 0,
        bytes: 0,
        elapsed_s: 0.0,
        cache_chunks: publisher.cache_samples(),
    };
    let mut t_first: Option<f64> = None;
    // The events ride on the first chunk.
    let mut events = if opts.events.is_empty() {
        None
    } else {
        // (Segments always serialise: text, numbers and pairs of text.)
        serde_json::to_string(&opts.events).ok()
    };
    for chunk in chunks {
        let mut chunk = chunk?;
        if let Some(json) = events.take() {
            chunk.payload = wheelvib_wire::with_metadata(
                &chunk.payload,
                &[(wheelvib_wire::EVENTS_METADATA_KEY, json.as_str())],
            )?;
        }
        if let (Speed::Realtime(factor), Some(t0)) = (opts.speed, chunk.t0_s) {
            let first = *t_first.get_or_insert(t0);
            let due = Duration::from_secs_f64(((t0 - first) / factor).max(0.0));
            tokio::time::sleep_until(tokio::time::Instant::from_std(start + due)).await;
        }
        stats.bytes += chunk.payload.len() as u64;
        publisher.put(chunk.payload)?;
        stats.samples += chunk.rows;
        stats.chunks += 1;
        progress(stats.samples);
    }
    // Subscribe to the confirmation before sending the marker, so it cannot be missed.
    let ack = match opts.wait_for_ack {
        Some(timeout) => Some((
            session
                .liveliness()
                .declare_subscriber(id.ended_key())
                .history(true)
                .await
                .map_err(|source| IngestError::Zenoh {
                    what: "liveliness subscriber",
                    source,
                })?,
            timeout,
        )),
        None => None,
    };
    publisher.put(end_of_stream()?)?;
    if let Some((sub, timeout)) = ack {
        let wait = async {
            while let Ok(s) = sub.recv_async().await {
                if s.kind() == zenoh::sample::SampleKind::Put {
                    return true;
                }
            }
            false
        };
        if !matches!(tokio::time::timeout(timeout, wait).await, Ok(true)) {
            return Err(IngestError::NoAck {
                key: id.ended_key(),
                waited_s: timeout.as_secs_f64(),
            });
        }
    }
    stats.elapsed_s = start.elapsed().as_secs_f64();
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::subscribe::handle_sample;
    use super::*;
    use wheelvib_net::{Arrival, OrderConfig};

    #[test]
    fn speed_parses() {
        assert_eq!("max".parse::<Speed>(), Ok(Speed::Max));
        assert_eq!("0".parse::<Speed>(), Ok(Speed::Max));
        assert_eq!("2.5".parse::<Speed>(), Ok(Speed::Realtime(2.5)));
        assert!("-1".parse::<Speed>().is_err());
        assert!("fast".parse::<Speed>().is_err());
        // What it prints, it reads back; serde goes through the same grammar.
        for s in [
            Speed::Max,
            Speed::Realtime(2.5),
            Speed::Realtime(1.0),
            Speed::Realtime(1e-3),
        ] {
            assert_eq!(s.to_string().parse::<Speed>(), Ok(s));
            let json = serde_json::to_string(&s).unwrap();
            assert_eq!(serde_json::from_str::<Speed>(&json).unwrap(), s, "{json}");
        }
        assert_eq!(serde_json::to_string(&Speed::Max).unwrap(), "\"max\"");
        let e = serde_json::from_str::<Speed>("\"fast\"").unwrap_err();
        assert!(e.to_string().contains("invalid speed \"fast\""), "{e}");
    }

    /// Events on a chunk's schema (as the wire format documents them, from Python or from
    /// `replay --events`) come out just before it; a list that does not parse, or a bad
    /// segment, makes the payload malformed.
    #[test]
    fn events_on_a_chunk_come_before_it() {
        let cfg = OrderConfig::default();
        let stats = IngestStats::default();
        let mut orders = BTreeMap::new();
        let chunk = ExcitationChunk {
            gps: None,
            t_s: vec![0.0, 0.001],
            road: Road::RoadSpeed {
                road_m: vec![0.0; 2],
                speed_m_s: None,
            },
        };
        let plain = encode_excitation(&chunk).unwrap();
        let with = |json: &str| {
            wheelvib_wire::with_metadata(&plain, &[(wheelvib_wire::EVENTS_METADATA_KEY, json)])
                .unwrap()
        };
        let doc = r#"[{"label": "curb", "start_s": 12.0, "end_s": 20.001, "tags": [["surface", "asphalt"]]}, {"label": "rest", "start_s": 0, "end_s": 1}]"#;
        let mut handle = |key: &str, bytes: &[u8]| {
            handle_sample(key, bytes, Arrival::Live, &mut orders, &cfg, &stats)
        };
        let ev = handle("wheelvib/t/a/excitation", &with(doc));
        let [
            IngestEvent::Events { id, events },
            IngestEvent::Chunk { .. },
        ] = &ev[..]
        else {
            panic!("{ev:?}");
        };
        assert_eq!(id.to_string(), "t/a");
        assert_eq!(
            events,
            &vec![
                wheelvib_exposure::segment::Segment::new("curb", 12.0, 20.001)
                    .with_tag("surface", "asphalt"),
                wheelvib_exposure::segment::Segment::new("rest", 0.0, 1.0),
            ]
        );
        for bad in [
            "not json",
            r#"[{"label": "x", "start_s": 2, "end_s": 1}]"#,
            r#"[{"label": "", "start_s": 0, "end_s": 1}]"#,
            r#"[{"label": "x", "start_s": 0, "end_s": 1, "colour": "red"}]"#,
        ] {
            let ev = handle("wheelvib/t/b/excitation", &with(bad));
            assert!(
                matches!(&ev[..], [IngestEvent::Malformed { error, .. }] if error.contains("wheelvib.events")),
                "{bad}: {ev:?}"
            );
        }
    }

    #[test]
    fn malformed_payload_counts_only_against_its_stream() {
        let cfg = OrderConfig::default();
        let stats = IngestStats::default();
        let mut orders = BTreeMap::new();
        let good = ExcitationChunk {
            gps: None,
            t_s: vec![0.0, 0.001],
            road: Road::RoadSpeed {
                road_m: vec![0.0; 2],
                speed_m_s: None,
            },
        };
        let bytes = encode_excitation(&good).unwrap();
        let ev = handle_sample(
            "wheelvib/t/a/excitation",
            &bytes,
            Arrival::Live,
            &mut orders,
            &cfg,
            &stats,
        );
        assert!(matches!(&ev[..], [IngestEvent::Chunk { .. }]));
        let ev = handle_sample(
            "wheelvib/t/b/excitation",
            b"garbage",
            Arrival::Live,
            &mut orders,
            &cfg,
            &stats,
        );
        assert!(matches!(&ev[..], [IngestEvent::Malformed { .. }]));
        let ev = handle_sample(
            "not/a/key",
            &bytes,
            Arrival::Live,
            &mut orders,
            &cfg,
            &stats,
        );
        assert!(matches!(&ev[..], [IngestEvent::Malformed { .. }]));
        let a = StreamId::new("t", "a").unwrap();
        let b = StreamId::new("t", "b").unwrap();
        assert_eq!(stats.stream(&a).unwrap().malformed, 0);
        assert_eq!(stats.stream(&b).unwrap().malformed, 1);
        assert_eq!(stats.malformed_total(), 2);
    }
}
