//! The live excitation subscriber ([`subscribe_excitation`]): `wheelvib-net`'s recovering
//! subscriber hands it each publisher's samples in order; it decodes and orders them per
//! stream and hands the pipeline [`IngestEvent`]s (see the parent module on back-pressure).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, PoisonError};

use wheelvib_exposure::alarm::Alarm;
use wheelvib_net::recovery::RecoverySettings;
use wheelvib_net::subscriber::{Flow, Receiver, SubscribeOptions, Subscription, subscribe};
use wheelvib_net::{Arrival, OrderConfig, Ordered, StreamCounters, StreamOrder};
use wheelvib_wire::{
    EVENTS_METADATA_KEY, ExcitationChunk, StreamId, decode_excitation_with_metadata,
};

use crate::IngestError;

pub use wheelvib_net::subscriber::STOP_POLL;

/// What the live subscriber hands the pipeline.
#[derive(Debug, Clone, PartialEq)]
pub enum IngestEvent {
    /// The next chunk of a stream, in order.
    Chunk {
        /// Stream.
        id: StreamId,
        /// Samples.
        chunk: ExcitationChunk,
    },
    /// A stream ended (zero-row chunk).
    End {
        /// Stream.
        id: StreamId,
    },
    /// Samples are missing before the next chunk of a stream.
    Gap {
        /// Stream.
        id: StreamId,
        /// The `input_gap` alarm (level warning).
        alarm: Alarm,
    },
    /// The chunks of a stream sent before this were missed on the live path and recovered
    /// from the publisher's cache (nothing lost).
    Recovered {
        /// Stream.
        id: StreamId,
        /// The `input_recovered` notice (level warning: the link failed for a while).
        alarm: Alarm,
    },
    /// A stream's events, sent with its first chunk by `wheelvib replay --events` (segments
    /// of the recording, seconds from its first sample, each checked); they come before that
    /// chunk.
    Events {
        /// Stream.
        id: StreamId,
        /// The events.
        events: Vec<wheelvib_exposure::segment::Segment>,
    },
    /// A payload (or key) could not be decoded; counted and skipped.
    Malformed {
        /// Key expression of the sample.
        key: String,
        /// Why.
        error: String,
    },
}

/// Counters shared between the subscriber task and its handle.
#[derive(Debug, Default)]
pub struct IngestStats {
    streams: Mutex<BTreeMap<StreamId, StreamCounters>>,
    malformed_keys: Mutex<u64>,
}

impl IngestStats {
    /// Counters of every stream seen.
    pub fn per_stream(&self) -> BTreeMap<StreamId, StreamCounters> {
        self.streams
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
    /// Counters of one stream.
    pub fn stream(&self, id: &StreamId) -> Option<StreamCounters> {
        self.streams
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .get(id)
            .copied()
    }
    /// Samples on keys that are not `wheelvib/<trial>/<chair>/excitation`.
    pub fn malformed_keys(&self) -> u64 {
        *self
            .malformed_keys
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }
    /// Malformed payloads over all streams (plus bad keys).
    pub fn malformed_total(&self) -> u64 {
        self.per_stream().values().map(|c| c.malformed).sum::<u64>() + self.malformed_keys()
    }
    fn update(&self, id: &StreamId, counters: StreamCounters) {
        self.streams
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .insert(id.clone(), counters);
    }
}

/// A running subscription. Dropping it stops the subscription.
#[derive(Debug)]
pub struct SubscriptionHandle {
    pub(super) stats: Arc<IngestStats>,
    confirmations: Confirmations,
    _subscription: Subscription,
}

/// The end-of-stream confirmations (liveliness tokens `wheelvib/<trial>/<chair>/ended`) a
/// subscription has declared: they stay declared while any clone of this is held, after
/// the subscription itself has stopped.
#[derive(Clone, Default)]
pub struct Confirmations(Arc<Mutex<Vec<zenoh::liveliness::LivelinessToken>>>);

impl std::fmt::Debug for Confirmations {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map_or(0, |v| v.len());
        write!(f, "Confirmations({n})")
    }
}

impl SubscriptionHandle {
    /// Shared counters.
    pub fn stats(&self) -> Arc<IngestStats> {
        self.stats.clone()
    }
    /// The streams' end-of-stream confirmations: hold them to keep them declared after
    /// the subscription stops (a node confirms until it exits, not only until it stops
    /// listening).
    pub fn confirmations(&self) -> Confirmations {
        self.confirmations.clone()
    }
    /// Stops the subscription: no event is sent after this returns (samples still queued
    /// are discarded); the subscriber is undeclared within [`STOP_POLL`].
    pub fn stop(self) {}
}

/// Subscribes to excitation streams on `key_expr` (e.g. `wheelvib/*/*/excitation`) and
/// sends ordered [`IngestEvent`]s to `tx`, each stream with its own [`StreamOrder`].
///
/// The samples come through `wheelvib-net`'s recovering subscriber (on a thread of its
/// own, `wheelvib-ingest`; [`wheelvib_net::subscriber`]): with
/// [`OrderConfig::recovery_window`] set (the default), chunks that a numbering publisher
/// (zenoh-ext's `AdvancedPublisher`, as [`replay`](crate::live::replay) with
/// [`ReplayOptions::cache`](crate::live::ReplayOptions::cache)) sent while the route was down
/// are recovered from its cache, in order, before the chunks behind them are released;
/// chunks it could no longer give back become the stream's `input_gap`. Chunks from plain
/// publishers pass straight through. With `None`, a plain subscriber.
///
/// A malformed payload is counted against its stream, logged (a `tracing` warning) once
/// per 1000 and sent as [`IngestEvent::Malformed`]; it does not touch any other stream's
/// state. Each stream's end is confirmed with the liveliness token
/// `wheelvib/<trial>/<chair>/ended`, held while subscribed (and while the handle's
/// [`SubscriptionHandle::confirmations`] are held).
pub async fn subscribe_excitation(
    session: &zenoh::Session,
    key_expr: &str,
    tx: tokio::sync::mpsc::Sender<IngestEvent>,
    cfg: OrderConfig,
) -> Result<SubscriptionHandle, IngestError> {
    let stats = Arc::new(IngestStats::default());
    let confirmations = Confirmations::default();
    let receiver = Excitation {
        session: session.clone(),
        cfg,
        stats: stats.clone(),
        tx,
        orders: BTreeMap::new(),
        ended: confirmations.clone(),
    };
    let opts = SubscribeOptions {
        fifo_capacity: cfg.fifo_capacity,
        recovery: cfg
            .recovery_window
            .map(|window| RecoverySettings::new(window, cfg.recovery_query_timeout)),
    };
    let subscription = subscribe(session, key_expr, opts, "wheelvib-ingest", receiver).await?;
    Ok(SubscriptionHandle {
        stats,
        confirmations,
        _subscription: subscription,
    })
}

/// The excitation side of the subscriber: decodes and orders the samples it is handed and
/// sends the events on.
struct Excitation {
    session: zenoh::Session,
    cfg: OrderConfig,
    stats: Arc<IngestStats>,
    tx: tokio::sync::mpsc::Sender<IngestEvent>,
    orders: BTreeMap<StreamId, StreamOrder>,
    /// End-of-stream confirmations (liveliness tokens), held while subscribed and while
    /// the handle's [`Confirmations`] are.
    ended: Confirmations,
}

impl Receiver for Excitation {
    fn release(&mut self, sample: &zenoh::sample::Sample, arrival: Arrival) -> Flow {
        use zenoh::Wait;
        let key = sample.key_expr().as_str().to_string();
        let events = handle_sample(
            &key,
            &sample.payload().to_bytes(),
            arrival,
            &mut self.orders,
            &self.cfg,
            &self.stats,
        );
        let mut flow = Flow::Continue;
        for e in events {
            let end = match &e {
                IngestEvent::End { id } => Some(id.ended_key()),
                _ => None,
            };
            if self.tx.blocking_send(e).is_err() {
                return Flow::Stop; // receiver gone: stop
            }
            if let Some(key) = end {
                flow = Flow::Ended;
                match self.session.liveliness().declare_token(key.clone()).wait() {
                    Ok(token) => {
                        tracing::debug!(target: "wheelvib_ingest", "end of stream confirmed on {key}");
                        self.ended
                            .0
                            .lock()
                            .unwrap_or_else(PoisonError::into_inner)
                            .push(token);
                    }
                    Err(e) => {
                        tracing::warn!(target: "wheelvib", "cannot confirm an end of stream: {e}");
                    }
                }
            }
        }
        flow
    }

    fn lost(&mut self, key: &str, chunks: u64) {
        if let Some((id, _)) = StreamId::from_key(key)
            && let Some(order) = self.orders.get_mut(&id)
        {
            order.note_lost(chunks);
            self.stats.update(&id, order.counters());
        }
    }
}

/// Decodes and orders one sample (pure apart from the shared counters).
pub(super) fn handle_sample(
    key: &str,
    payload: &[u8],
    arrival: Arrival,
    orders: &mut BTreeMap<StreamId, StreamOrder>,
    cfg: &OrderConfig,
    stats: &IngestStats,
) -> Vec<IngestEvent> {
    let malformed = |error: String| {
        vec![IngestEvent::Malformed {
            key: key.to_string(),
            error,
        }]
    };
    let Some((id, "excitation")) = StreamId::from_key(key) else {
        let mut n = stats
            .malformed_keys
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        *n += 1;
        return malformed("key is not wheelvib/<trial>/<chair>/excitation".into());
    };
    let order = orders
        .entry(id.clone())
        .or_insert_with(|| StreamOrder::new(*cfg));
    // A stream's events, on its first chunk: bad ones make the chunk malformed (it is
    // recovered, or the stream has a gap, as for any bad payload).
    let decoded = decode_excitation_with_metadata(payload).and_then(|(chunk, meta)| {
        let events = match meta.iter().find(|(k, _)| k == EVENTS_METADATA_KEY) {
            None => None,
            Some((_, json)) => Some(stream_events(json).map_err(|e| {
                wheelvib_wire::WireError::Framing(format!("{EVENTS_METADATA_KEY}: {e}"))
            })?),
        };
        Ok((chunk, events))
    });
    let mut lead = Vec::new();
    let decoded = decoded.map(|(chunk, events)| {
        if let Some(events) = events {
            lead.push(IngestEvent::Events {
                id: id.clone(),
                events,
            });
        }
        chunk
    });
    let events = match decoded {
        Err(e) => {
            order.count_malformed();
            let n = order.counters().malformed;
            if n == 1 || n.is_multiple_of(1000) {
                tracing::warn!(target: "wheelvib", "malformed excitation payload #{n} on {key}: {e}");
            }
            malformed(e.to_string())
        }
        Ok(chunk) => order
            .push_arrival(chunk, arrival)
            .into_iter()
            .map(|o| match o {
                Ordered::Chunk(chunk) => IngestEvent::Chunk {
                    id: id.clone(),
                    chunk,
                },
                Ordered::Gap(alarm) => IngestEvent::Gap {
                    id: id.clone(),
                    alarm,
                },
                Ordered::Recovered(alarm) => IngestEvent::Recovered {
                    id: id.clone(),
                    alarm,
                },
                Ordered::End => IngestEvent::End { id: id.clone() },
            })
            .collect(),
    };
    stats.update(&id, order.counters());
    lead.extend(events);
    lead
}

/// The events of a stream's metadata: a JSON list of segments, each checked.
fn stream_events(json: &str) -> Result<Vec<wheelvib_exposure::segment::Segment>, String> {
    let events: Vec<wheelvib_exposure::segment::Segment> =
        serde_json::from_str(json).map_err(|e| e.to_string())?;
    for e in &events {
        if e.label.trim().is_empty() {
            return Err(format!(
                "an event from {} s to {} s has no label",
                e.start_s, e.end_s
            ));
        }
        e.check().map_err(|e| e.to_string())?;
    }
    Ok(events)
}
