//! Zenoh adapters: session settings, the live excitation subscriber and replay.
//!
//! # Backpressure (nothing is dropped)
//! The subscriber's callbacks hand samples to a bounded queue of
//! [`OrderConfig::fifo_capacity`] samples (blocking while it is full, as Zenoh's FIFO
//! handler does); a thread drains it, decodes, orders and sends [`IngestEvent`]s into the
//! caller's bounded `mpsc` channel with `blocking_send`. When the pipeline is slow, that
//! send waits, the thread stops draining, the queue fills, Zenoh's receive thread blocks on
//! it, TCP's window closes, and a publisher declared with `CongestionControl::Block` (as
//! [`replay`] does) blocks in `put`. So a slow pipeline slows the publisher down instead of
//! losing samples.
//!
//! # Network faults
//! A replay with [`ReplayOptions::cache`] keeps its recent chunks; the subscriber recovers
//! what it missed while the route was down ([`crate::recovery`]).

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use wheelvib_exposure::alarm::Alarm;
use wheelvib_wire::{ExcitationChunk, Road, StreamId, decode_excitation, encode_excitation};
use zenoh::qos::CongestionControl;
use zenoh::session::EntityGlobalId;
use zenoh_ext::AdvancedPublisherBuilderExt;

use crate::IngestError;
use crate::order::{Arrival, OrderConfig, Ordered, StreamCounters, StreamOrder};
use crate::reader::RecordingReader;
use crate::recovery::{CacheOptions, Recovery};

/// Zenoh session settings (the `[zenoh]` table of a pipeline file).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohSettings {
    /// `peer`, `client` or `router`.
    pub mode: String,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (off by default; explicit endpoints are used instead).
    pub multicast_scouting: bool,
    /// Certificates for `tls/` endpoints (`[zenoh.tls]`, see [`crate::security`]).
    pub tls: Option<crate::security::TlsSettings>,
    /// Allow plaintext `tcp/` endpoints on addresses other than loopback (default false:
    /// such an endpoint is refused).
    pub allow_plaintext: bool,
    /// Zenoh access control (`[zenoh.access_control]`, see [`crate::security`]).
    pub access_control: Option<crate::security::AccessControl>,
}

/// The default listen endpoint.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

impl Default for ZenohSettings {
    fn default() -> Self {
        Self {
            mode: "peer".into(),
            listen: vec![DEFAULT_LISTEN.into()],
            connect: Vec::new(),
            multicast_scouting: false,
            tls: None,
            allow_plaintext: false,
            access_control: None,
        }
    }
}

/// Builds a Zenoh configuration from the settings.
///
/// Sets `mode`, `listen/endpoints`, `connect/endpoints` and
/// `scouting/multicast/enabled`, and the TLS and access-control settings after
/// [`crate::security::check`] (plaintext beyond loopback is refused here). Gossip scouting is left at Zenoh's default (on), which
/// only travels over sessions that already exist, so peers with explicit endpoints on
/// loopback find each other without multicast.
pub fn zenoh_config(settings: &ZenohSettings) -> Result<zenoh::Config, IngestError> {
    if !matches!(settings.mode.as_str(), "peer" | "client" | "router") {
        return Err(IngestError::Config {
            key: "mode".into(),
            source: format!("{:?} is not one of peer, client, router", settings.mode).into(),
        });
    }
    crate::security::check(settings)?;
    let mut config = zenoh::Config::default();
    let json = |v: &dyn erased::Json| v.to_json();
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|source| IngestError::Config {
                key: key.into(),
                source,
            })
    };
    set(&mut config, "mode", json(&settings.mode))?;
    set(&mut config, "listen/endpoints", json(&settings.listen))?;
    set(&mut config, "connect/endpoints", json(&settings.connect))?;
    set(
        &mut config,
        "scouting/multicast/enabled",
        json(&settings.multicast_scouting),
    )?;
    // Blocking congestion control is our back-pressure: a publisher waits for as long as
    // the pipeline needs. Zenoh's default closes the whole session after a put has waited
    // 5 s, which under a sustained slow sink silently loses the rest of every stream on
    // that link (docs/performance.md). 24 h instead (zenoh 1.10 panics
    // on its own "forever", -1, adding it to an Instant); a peer that dies is still
    // detected by the link lease.
    set(
        &mut config,
        "transport/link/tx/queue/congestion_control/block/wait_before_close",
        BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
    )?;
    crate::security::apply(settings, &mut config)?;
    Ok(config)
}

mod erased {
    /// Serialises a value to JSON (used for json5 config values).
    pub(super) trait Json {
        fn to_json(&self) -> String;
    }
    impl<T: serde::Serialize> Json for T {
        fn to_json(&self) -> String {
            serde_json::to_string(self).unwrap_or_default()
        }
    }
}

/// How long a blocked put may wait for the subscriber before Zenoh closes the session (µs).
pub const BLOCK_WAIT_BEFORE_CLOSE_US: u64 = 86_400_000_000;

/// The same for a session that publishes with a recovery cache (µs): 30 s.
///
/// Such a publisher answers recovery queries on Zenoh's receive thread. If its link dies
/// while a reply waits for room in the link's queue, that thread is stuck in the reply and
/// never sees the link close, so the session neither fails nor reconnects until the wait
/// ends (found with 64 chairs through a killed router: 24 h). After 30 s the link is closed
/// and re-opened instead; what was queued on it is recovered from the cache.
pub const CACHED_BLOCK_WAIT_BEFORE_CLOSE_US: u64 = 30_000_000;

/// Opens a Zenoh session for a publisher with a recovery cache: [`open_session`] with
/// [`CACHED_BLOCK_WAIT_BEFORE_CLOSE_US`].
pub async fn open_cached_publisher_session(
    settings: &ZenohSettings,
) -> Result<zenoh::Session, IngestError> {
    let mut config = zenoh_config(settings)?;
    config
        .insert_json5(
            "transport/link/tx/queue/congestion_control/block/wait_before_close",
            &CACHED_BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
        )
        .map_err(|source| IngestError::Config {
            key: "transport/link/tx/queue/congestion_control/block/wait_before_close".into(),
            source,
        })?;
    crate::security::install_refusal_log();
    zenoh::open(config)
        .await
        .map_err(|source| IngestError::Zenoh {
            what: "session open",
            source,
        })
}

/// Opens a Zenoh session with the settings.
pub async fn open_session(settings: &ZenohSettings) -> Result<zenoh::Session, IngestError> {
    let config = zenoh_config(settings)?;
    crate::security::install_refusal_log();
    zenoh::open(config)
        .await
        .map_err(|source| IngestError::Zenoh {
            what: "session open",
            source,
        })
}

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
    stats: Arc<IngestStats>,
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
/// publisher (zenoh-ext's `AdvancedPublisher`, as [`replay`] with [`ReplayOptions::cache`])
/// sent while the route was down are recovered from its cache, in order, before the chunks
/// behind them are released: a subscriber on the publishers' heartbeats
/// (`<key_expr>/@adv/pub/**`) and queries to their caches, retried until the window runs
/// out ([`crate::recovery::Recovery`]). Chunks from plain publishers pass straight through.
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
                crate::recovery::RecoverySettings::new(window, cfg.recovery_query_timeout);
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
enum Item {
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
type RecoveryStep = crate::recovery::Step<EntityGlobalId, zenoh::sample::Sample>;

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
    ended: HashMap<u64, u64>,
}

impl Queries {
    fn new(item_tx: std::sync::mpsc::SyncSender<Item>) -> Self {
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
    fn send(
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
    session: zenoh::Session,
    cfg: OrderConfig,
    stats: Arc<IngestStats>,
    tx: tokio::sync::mpsc::Sender<IngestEvent>,
    orders: BTreeMap<StreamId, StreamOrder>,
    /// The key and stream of each numbering publisher.
    streams: HashMap<EntityGlobalId, (String, StreamId)>,
    /// Sequencing and recovery of numbered chunks (`None`: a plain subscription).
    recovery: Option<Recovery<EntityGlobalId, zenoh::sample::Sample>>,
    queries: Queries,
    /// End-of-stream confirmations (liveliness tokens), held while subscribed.
    ended: Vec<zenoh::liveliness::LivelinessToken>,
}

impl Ingest {
    fn sample(&mut self, sample: zenoh::sample::Sample, now: Instant) -> Vec<RecoveryStep> {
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
                vec![crate::recovery::Step::Release {
                    src: src.unwrap_or_default(),
                    sample,
                    arrival: Arrival::Live,
                }]
            }
        }
    }

    fn heartbeat(&mut self, src: EntityGlobalId, sn: u32, now: Instant) -> Vec<RecoveryStep> {
        match self.recovery.as_mut() {
            Some(r) => r.heartbeat(src, sn, now),
            None => Vec::new(),
        }
    }

    fn reply(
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
    fn apply(&mut self, step: RecoveryStep) -> bool {
        use crate::recovery::Step;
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
                    Err(e) => eprintln!("wheelvib: cannot confirm an end of stream: {e}"),
                }
            }
        }
        true
    }
}

/// The publisher and sequence number a heartbeat announces.
fn heartbeat_of(s: &zenoh::sample::Sample) -> Option<(EntityGlobalId, u32)> {
    let (_, zid, eid) = crate::recovery::parse_adv_key(s.key_expr().as_str())?;
    let zid: zenoh::config::ZenohId = zid.parse().ok()?;
    let sn = crate::recovery::decode_heartbeat(s.payload())?;
    Some((EntityGlobalId::new(zid, eid), sn))
}

/// Decodes and orders one sample (pure apart from the shared counters).
fn handle_sample(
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
                eprintln!("wheelvib: malformed excitation payload #{n} on {key}: {e}");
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
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// token; [`crate::recovery`]). `None`: a plain publisher, as before.
    pub cache: Option<CacheOptions>,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            speed: Speed::Realtime(1.0),
            chunk_rows: 100,
            wait_for_subscriber: None,
            wait_for_ack: None,
            cache: None,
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
    ExcitationChunk { t_s: vec![], road }
}

/// Waits until a subscriber matches the publisher, or the timeout passes.
async fn wait_for_match(
    publisher: &Publisher,
    key: &str,
    timeout: Duration,
) -> Result<(), IngestError> {
    let (listener, status) = match publisher {
        Publisher::Plain(p) => (p.matching_listener().await, p.matching_status().await),
        Publisher::Advanced(p, _) => (p.matching_listener().await, p.matching_status().await),
    };
    let listener = listener.map_err(|source| IngestError::Zenoh {
        what: "matching listener",
        source,
    })?;
    let status = status.map_err(|source| IngestError::Zenoh {
        what: "matching status",
        source,
    })?;
    if status.matching() {
        return Ok(());
    }
    let wait = async {
        while let Ok(s) = listener.recv_async().await {
            if s.matching() {
                return true;
            }
        }
        false
    };
    match tokio::time::timeout(timeout, wait).await {
        Ok(true) => Ok(()),
        _ => Err(IngestError::NoSubscriber {
            key: key.into(),
            waited_s: timeout.as_secs_f64(),
        }),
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
    let publisher = match opts.cache {
        None => Publisher::Plain(
            session
                .declare_publisher(key.clone())
                .congestion_control(CongestionControl::Block)
                .await
                .map_err(|source| IngestError::Zenoh {
                    what: "publisher declaration",
                    source,
                })?,
        ),
        Some(cache) => {
            // The cache holds whole chunks: sized from the first one (all but the last
            // have the same rows and layout).
            let max_chunks = match chunks.peek() {
                Some(Ok(c)) => {
                    cache.max_chunks(c.span_s.unwrap_or(f64::NAN), c.payload.len() as u64)
                }
                _ => 1,
            };
            let publisher = session
                .declare_publisher(key.clone())
                .congestion_control(CongestionControl::Block)
                .cache(
                    zenoh_ext::CacheConfig::default()
                        .max_samples(max_chunks)
                        .replies_config(
                            zenoh_ext::RepliesConfig::default()
                                .congestion_control(CongestionControl::Block),
                        ),
                )
                .sample_miss_detection(
                    zenoh_ext::MissDetectionConfig::default().heartbeat(cache.heartbeat),
                )
                .publisher_detection()
                .await
                .map_err(|source| IngestError::Zenoh {
                    what: "publisher declaration",
                    source,
                })?;
            Publisher::Advanced(Box::new(publisher), max_chunks as u64)
        }
    };
    if let Some(timeout) = opts.wait_for_subscriber {
        wait_for_match(&publisher, &key, timeout).await?;
    }
    let start = Instant::now();
    let mut stats = ReplayStats {
        samples: 0,
        chunks: 0,
        bytes: 0,
        elapsed_s: 0.0,
        cache_chunks: match &publisher {
            Publisher::Advanced(_, n) => *n,
            Publisher::Plain(_) => 0,
        },
    };
    let mut t_first: Option<f64> = None;
    for chunk in chunks {
        let chunk = chunk?;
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

/// The replay's publisher: plain, or with a recovery cache.
enum Publisher {
    Plain(zenoh::pubsub::Publisher<'static>),
    /// With the most chunks its cache holds.
    Advanced(Box<zenoh_ext::AdvancedPublisher<'static>>, u64),
}

impl Publisher {
    /// Puts one payload, blocking while the subscribers' queues are full (congestion
    /// control `Block`).
    fn put(&self, payload: Vec<u8>) -> Result<(), IngestError> {
        use zenoh::Wait;
        let r = match self {
            Publisher::Plain(p) => p.put(payload).wait(),
            Publisher::Advanced(p, _) => p.put(payload).wait(),
        };
        r.map_err(|source| IngestError::Zenoh {
            what: "put",
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_settings_build_a_config() {
        let s = ZenohSettings::default();
        assert_eq!(s.mode, "peer");
        assert!(!s.multicast_scouting);
        let c = zenoh_config(&s).unwrap();
        // Back-pressure never closes the session.
        let wait = c
            .get_json("transport/link/tx/queue/congestion_control/block/wait_before_close")
            .unwrap();
        assert_eq!(wait, BLOCK_WAIT_BEFORE_CLOSE_US.to_string());
        let bad = ZenohSettings {
            mode: "tower".into(),
            ..s.clone()
        };
        assert!(matches!(
            zenoh_config(&bad),
            Err(IngestError::Config { .. })
        ));
        let bad = ZenohSettings {
            listen: vec!["nonsense".into()],
            ..s
        };
        assert!(zenoh_config(&bad).is_err());
        let toml_err = serde_json::from_str::<ZenohSettings>(r#"{"mode":"peer","typo":1}"#);
        assert!(toml_err.is_err(), "unknown keys are refused");
    }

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

    #[test]
    fn malformed_payload_counts_only_against_its_stream() {
        let cfg = OrderConfig::default();
        let stats = IngestStats::default();
        let mut orders = BTreeMap::new();
        let good = ExcitationChunk {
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
