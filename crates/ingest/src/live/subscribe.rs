//! The live excitation subscriber ([`subscribe_excitation`]): Zenoh samples through a
//! bounded queue to a thread that decodes, orders and recovers them and hands the
//! pipeline [`IngestEvent`]s (see the parent module on back-pressure).

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use wheelvib_exposure::alarm::Alarm;
use wheelvib_wire::{ExcitationChunk, StreamId, decode_excitation};
use zenoh::session::EntityGlobalId;

use crate::IngestError;
use wheelvib_net::recovery::Recovery;
use wheelvib_net::{Arrival, OrderConfig, Ordered, StreamCounters, StreamOrder};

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
    stop: Arc<std::sync::atomic::AtomicBool>,
}

impl SubscriptionHandle {
    /// Shared counters.
    pub fn stats(&self) -> Arc<IngestStats> {
        self.stats.clone()
    }
    /// Stops the subscription: no event is sent after this returns (samples still queued
    /// are discarded); the subscriber is undeclared within [`STOP_POLL`].
    pub fn stop(self) {}
}

impl Drop for SubscriptionHandle {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
    }
}

/// How often the ingest thread looks at its stop flag while no sample arrives.
pub const STOP_POLL: Duration = Duration::from_millis(50);

/// Subscribes to excitation streams on `key_expr` (e.g. `wheelvib/*/*/excitation`) and
/// sends ordered [`IngestEvent`]s to `tx`, each stream with its own [`StreamOrder`].
///
/// With [`OrderConfig::recovery_window`] set (the default), chunks that a numbering
/// publisher (zenoh-ext's `AdvancedPublisher`, as [`replay`](crate::live::replay) with [`ReplayOptions::cache`](crate::live::ReplayOptions::cache))
/// sent while the route was down are recovered from its cache, in order, before the chunks
/// behind them are released: a subscriber on the publishers' heartbeats
/// (`<key_expr>/@adv/pub/**`) and queries to their caches, retried until the window runs
/// out ([`wheelvib_net::recovery::Recovery`]). Chunks from plain publishers pass straight through.
/// With `None`, a plain subscriber.
///
/// The samples are decoded and forwarded on a thread of their own (`wheelvib-ingest`), not
/// on a tokio worker: Zenoh's receive threads block while its queue is full (that is the
/// back-pressure), so forwarding must not depend on a runtime whose workers may themselves
/// be blocked in blocking-congestion `put`s (an in-process publisher on the same runtime
/// deadlocked that way).
///
/// A malformed payload is counted against its stream, logged to stderr once per 1000 and
/// sent as [`IngestEvent::Malformed`]; it does not touch any other stream's state.
pub async fn subscribe_excitation(
    session: &zenoh::Session,
    key_expr: &str,
    tx: tokio::sync::mpsc::Sender<IngestEvent>,
    cfg: OrderConfig,
) -> Result<SubscriptionHandle, IngestError> {
    let zerr = |what: &'static str| move |source| IngestError::Zenoh { what, source };
    // Zenoh's callbacks block on this queue while it is full: back-pressure, as with its
    // FIFO handler.
    let (item_tx, item_rx) = std::sync::mpsc::sync_channel::<Item>(cfg.fifo_capacity.max(1));
    let sample_tx = item_tx.clone();
    let subscriber = session
        .declare_subscriber(key_expr.to_string())
        .callback(move |s| {
            let _ = sample_tx.send(Item::Sample(s));
        })
        .await
        .map_err(zerr("subscriber declaration"))?;
    let recovery = match cfg.recovery_window {
        None => None,
        Some(window) => {
            let beat_tx = item_tx.clone();
            let heartbeats = session
                .declare_subscriber(format!("{key_expr}/@adv/pub/**"))
                .callback(move |s| {
                    if let Some((src, sn)) = heartbeat_of(&s) {
                        let _ = beat_tx.send(Item::Heartbeat(src, sn));
                    }
                })
                .await
                .map_err(zerr("heartbeat subscriber declaration"))?;
            let settings =
                wheelvib_net::recovery::RecoverySettings::new(window, cfg.recovery_query_timeout);
            Some((heartbeats, settings))
        }
    };
    let stats = Arc::new(IngestStats::default());
    let task_stats = stats.clone();
    let session = session.clone();
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let thread_stop = stop.clone();
    let stopped = move || thread_stop.load(std::sync::atomic::Ordering::SeqCst);
    std::thread::Builder::new()
        .name("wheelvib-ingest".into())
        .spawn(move || {
            // Undeclared when this thread ends.
            let _subscriber = subscriber;
            let (_heartbeats, settings) = match recovery {
                Some((h, s)) => (Some(h), Some(s)),
                None => (None, None),
            };
            let mut ingest = Ingest {
                session,
                cfg,
                stats: task_stats,
                tx,
                orders: BTreeMap::new(),
                streams: HashMap::new(),
                recovery: settings.map(Recovery::new),
                queries: Queries::new(item_tx),
                ended: Vec::new(),
            };
            let mut idle = Duration::ZERO;
            let mut last_tick = Instant::now();
            while !stopped() {
                let waiting = Instant::now();
                let item = item_rx.recv_timeout(STOP_POLL);
                idle += waiting.elapsed();
                let now = Instant::now();
                let steps = match item {
                    Ok(Item::Sample(sample)) => ingest.sample(sample, now),
                    Ok(Item::Heartbeat(src, sn)) => ingest.heartbeat(src, sn, now),
                    Ok(Item::Reply(attempt, sample)) => ingest.reply(attempt, sample, now),
                    Ok(Item::Wake) => Vec::new(),
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                        if ingest.session.is_closed() {
                            break;
                        }
                        Vec::new()
                    }
                    // Every callback dropped: the session closed.
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                };
                let mut steps = steps;
                steps.extend(ingest.finished_queries(now));
                if now.duration_since(last_tick) >= TICK {
                    last_tick = now;
                    if let Some(r) = ingest.recovery.as_mut() {
                        steps.extend(r.tick(now, std::mem::take(&mut idle)));
                    }
                } else if ingest.recovery.is_none() {
                    idle = Duration::ZERO;
                }
                for step in steps {
                    if stopped() || !ingest.apply(step) {
                        return;
                    }
                }
            }
        })
        .map_err(|e| IngestError::Zenoh {
            what: "ingest thread",
            source: e.to_string().into(),
        })?;
    Ok(SubscriptionHandle { stats, stop })
}

/// How often the ingest thread counts its idle time against open holes and sends the
/// recovery queries that are due again.
const TICK: Duration = Duration::from_millis(100);

/// What Zenoh's callbacks hand the ingest thread, in the order they happened. Moved by
/// value through a bounded channel; a sample (240 bytes) is not worth a box per chunk.
#[allow(clippy::large_enum_variant)]
pub(super) enum Item {
    /// A chunk on the live path.
    Sample(zenoh::sample::Sample),
    /// A numbering publisher announced the number of its last chunk.
    Heartbeat(EntityGlobalId, u32),
    /// A chunk from a publisher's cache, in reply to recovery query `attempt`.
    Reply(u64, zenoh::sample::Sample),
    /// A recovery query ended (see [`Queries`]).
    Wake,
}

/// What the ingest thread carries out: a chunk to order, or a recovery step.
type RecoveryStep = wheelvib_net::recovery::Step<EntityGlobalId, zenoh::sample::Sample>;

/// The recovery queries in flight. A query's replies go through the ingest queue like any
/// sample; when the query ends (its callback is dropped, on whichever thread), it reports
/// how many replies it queued on an unbounded side channel and wakes the thread. The query
/// is finished once the thread has handled that many, whatever order the two arrive in, so
/// that the end never blocks on the (bounded) queue and never overtakes its replies.
struct Queries {
    item_tx: std::sync::mpsc::SyncSender<Item>,
    done_tx: std::sync::mpsc::Sender<(u64, u64)>,
    done_rx: std::sync::mpsc::Receiver<(u64, u64)>,
    /// Replies handled, per query.
    handled: HashMap<u64, u64>,
    /// Queries that ended, with the replies they queued.
    pub(super) ended: HashMap<u64, u64>,
}

impl Queries {
    pub(super) fn new(item_tx: std::sync::mpsc::SyncSender<Item>) -> Self {
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        Self {
            item_tx,
            done_tx,
            done_rx,
            handled: HashMap::new(),
            ended: HashMap::new(),
        }
    }

    /// Sends recovery query `attempt` for chunks `from..=to` of the publisher `src` of
    /// `key`. Returns false if Zenoh refused to send it (it then counts as ended, with no
    /// reply).
    pub(super) fn send(
        &mut self,
        session: &zenoh::Session,
        key: &str,
        src: EntityGlobalId,
        attempt: u64,
        (from, to): (u32, u32),
        timeout: Duration,
    ) -> bool {
        use zenoh::Wait;
        let selector = format!(
            "{key}/@adv/pub/{}/{}/**?_sn={from}..{to}",
            src.zid(),
            src.eid()
        );
        let queued = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let (item_tx, wake_tx, done_tx) = (
            self.item_tx.clone(),
            self.item_tx.clone(),
            self.done_tx.clone(),
        );
        let counter = queued.clone();
        self.handled.insert(attempt, 0);
        let handler = zenoh::handlers::CallbackDrop {
            callback: move |reply: zenoh::query::Reply| {
                if let Ok(sample) = reply.into_result()
                    && item_tx.send(Item::Reply(attempt, sample)).is_ok()
                {
                    counter.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                }
            },
            drop: move || {
                let _ = done_tx.send((attempt, queued.load(std::sync::atomic::Ordering::SeqCst)));
                let _ = wake_tx.try_send(Item::Wake);
            },
        };
        session
            .get(selector)
            .with(handler)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .accept_replies(zenoh::query::ReplyKeyExpr::Any)
            .target(zenoh::query::QueryTarget::All)
            .timeout(timeout)
            .wait()
            .is_ok()
    }

    /// Counts a reply handled.
    fn handled(&mut self, attempt: u64) {
        if let Some(n) = self.handled.get_mut(&attempt) {
            *n += 1;
        }
    }

    /// The queries that have ended and whose replies have all been handled.
    fn finished(&mut self) -> Vec<u64> {
        while let Ok((attempt, queued)) = self.done_rx.try_recv() {
            self.ended.insert(attempt, queued);
        }
        let done: Vec<u64> = self
            .ended
            .iter()
            .filter(|(a, queued)| self.handled.get(a).is_none_or(|h| h >= queued))
            .map(|(a, _)| *a)
            .collect();
        for a in &done {
            self.ended.remove(a);
            self.handled.remove(a);
        }
        done
    }
}

/// The state of the ingest thread.
struct Ingest {
    pub(super) session: zenoh::Session,
    pub(super) cfg: OrderConfig,
    pub(super) stats: Arc<IngestStats>,
    pub(super) tx: tokio::sync::mpsc::Sender<IngestEvent>,
    pub(super) orders: BTreeMap<StreamId, StreamOrder>,
    /// The key and stream of each numbering publisher.
    streams: HashMap<EntityGlobalId, (String, StreamId)>,
    /// Sequencing and recovery of numbered chunks (`None`: a plain subscription).
    pub(super) recovery: Option<Recovery<EntityGlobalId, zenoh::sample::Sample>>,
    pub(super) queries: Queries,
    /// End-of-stream confirmations (liveliness tokens), held while subscribed.
    pub(super) ended: Vec<zenoh::liveliness::LivelinessToken>,
}

impl Ingest {
    pub(super) fn sample(
        &mut self,
        sample: zenoh::sample::Sample,
        now: Instant,
    ) -> Vec<RecoveryStep> {
        let source = sample
            .source_info()
            .map(|si| (*si.source_id(), si.source_sn()));
        match (source, self.recovery.as_mut()) {
            (Some((src, sn)), Some(r)) => {
                if let Some((id, _)) = StreamId::from_key(sample.key_expr().as_str()) {
                    self.streams
                        .entry(src)
                        .or_insert_with(|| (sample.key_expr().as_str().to_string(), id));
                }
                r.live(src, sn, sample, now)
            }
            _ => {
                let src = source.map(|(s, _)| s);
                vec![wheelvib_net::recovery::Step::Release {
                    src: src.unwrap_or_default(),
                    sample,
                    arrival: Arrival::Live,
                }]
            }
        }
    }

    pub(super) fn heartbeat(
        &mut self,
        src: EntityGlobalId,
        sn: u32,
        now: Instant,
    ) -> Vec<RecoveryStep> {
        match self.recovery.as_mut() {
            Some(r) => r.heartbeat(src, sn, now),
            None => Vec::new(),
        }
    }

    pub(super) fn reply(
        &mut self,
        attempt: u64,
        sample: zenoh::sample::Sample,
        now: Instant,
    ) -> Vec<RecoveryStep> {
        self.queries.handled(attempt);
        let (Some(r), Some(sn)) = (
            self.recovery.as_mut(),
            sample.source_info().map(|si| si.source_sn()),
        ) else {
            return Vec::new();
        };
        r.reply(attempt, sn, sample, now)
    }

    fn finished_queries(&mut self, now: Instant) -> Vec<RecoveryStep> {
        let mut out = Vec::new();
        for attempt in self.queries.finished() {
            if let Some(r) = self.recovery.as_mut() {
                out.extend(r.query_done(attempt, now));
            }
        }
        out
    }

    /// Carries out one step; false when the receiver is gone (stop).
    pub(super) fn apply(&mut self, step: RecoveryStep) -> bool {
        use wheelvib_net::recovery::Step;
        match step {
            Step::Release {
                src,
                sample,
                arrival,
            } => self.release(src, sample, arrival),
            Step::Lost { src, chunks } => {
                if let Some((_, id)) = self.streams.get(&src)
                    && let Some(order) = self.orders.get_mut(id)
                {
                    order.note_lost(chunks);
                    self.stats.update(id, order.counters());
                }
                true
            }
            Step::Query {
                src,
                attempt,
                from,
                to,
            } => {
                let timeout = self.cfg.recovery_query_timeout;
                let sent = match self.streams.get(&src) {
                    Some((key, _)) => {
                        self.queries
                            .send(&self.session, key, src, attempt, (from, to), timeout)
                    }
                    None => false,
                };
                if !sent {
                    // Counts as a query that brought nothing back: tried again later.
                    let _ = self.queries.done_tx.send((attempt, 0));
                }
                true
            }
        }
    }

    fn release(
        &mut self,
        src: EntityGlobalId,
        sample: zenoh::sample::Sample,
        arrival: Arrival,
    ) -> bool {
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
        for e in events {
            let end = match &e {
                IngestEvent::End { id } => Some(id.ended_key()),
                _ => None,
            };
            if self.tx.blocking_send(e).is_err() {
                return false; // receiver gone: stop
            }
            if let Some(key) = end {
                if sample.source_info().is_some() {
                    self.streams.remove(&src);
                    if let Some(r) = self.recovery.as_mut() {
                        r.forget(&src);
                    }
                }
                match self.session.liveliness().declare_token(key).wait() {
                    Ok(token) => self.ended.push(token),
                    Err(e) => {
                        tracing::warn!(target: "wheelvib", "cannot confirm an end of stream: {e}");
                    }
                }
            }
        }
        true
    }
}

/// The publisher and sequence number a heartbeat announces.
fn heartbeat_of(s: &zenoh::sample::Sample) -> Option<(EntityGlobalId, u32)> {
    let (_, zid, eid) = wheelvib_net::recovery::parse_adv_key(s.key_expr().as_str())?;
    let zid: zenoh::config::ZenohId = zid.parse().ok()?;
    let sn = wheelvib_net::recovery::decode_heartbeat(s.payload())?;
    Some((EntityGlobalId::new(zid, eid), sn))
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
    let events = match decode_excitation(payload) {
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
    events
}
