//! A subscriber that hands on each publisher's samples in order, recovering the ones it
//! missed from the publisher's cache ([`subscribe`]): the one implementation of the live
//! path's recovery, whatever the payload (excitation chunks, results).
//!
//! Zenoh's callbacks put every sample into a bounded queue (blocking while it is full: the
//! back-pressure, as with Zenoh's FIFO handler); a thread of its own drains it, runs the
//! sequencing and recovery of [`crate::recovery::Recovery`] on the samples of numbering
//! publishers (zenoh-ext's `AdvancedPublisher`: a subscriber on their heartbeats,
//! `<key_expr>/@adv/pub/**`, and queries to their caches, retried until the recovery window
//! runs out), and hands every sample, in its publisher's order, to the caller's
//! [`Receiver`]. Samples from plain publishers pass straight through. What cannot be
//! recovered is reported to the receiver as lost ([`Receiver::lost`]).
//!
//! The thread is not a tokio worker: Zenoh's receive threads block while the queue is full,
//! so draining it must not depend on a runtime whose workers may themselves be blocked in
//! blocking-congestion `put`s (an in-process publisher on the same runtime deadlocked that
//! way).

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use zenoh::session::EntityGlobalId;

use crate::NetError;
use crate::recovery::{Arrival, QueryEnd, Recovery, RecoverySettings, Step};

/// What a [`Receiver`] says after a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// The sample ended its publisher's stream: stop tracking that publisher (a later
    /// stream from it starts afresh).
    Ended,
    /// Stop the subscription (the receiver's consumer is gone).
    Stop,
}

/// The caller's side of a [`subscribe`]: runs on the subscriber's thread.
pub trait Receiver: Send + 'static {
    /// The next sample of its publisher, in order: live, or recovered from the cache.
    fn release(&mut self, sample: &zenoh::sample::Sample, arrival: Arrival) -> Flow;
    /// `chunks` samples of the numbering publisher last heard on `key` are lost for good
    /// (its cache no longer held them, or did not answer within the recovery window).
    fn lost(&mut self, key: &str, chunks: u64);
}

/// How [`subscribe`] receives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubscribeOptions {
    /// Samples the queue holds before Zenoh's receive thread blocks (back-pressure).
    pub fifo_capacity: usize,
    /// Recover missed samples of numbering publishers (`None`: a plain subscriber, every
    /// sample handed on as it comes).
    pub recovery: Option<RecoverySettings>,
}

/// A running subscription. Dropping it stops it: at once if its thread is waiting for a
/// sample, else after the step it is in (within [`STOP_POLL`] in any case). The samples
/// held behind an open hole are handed on in order, after the hole is reported lost
/// ([`Receiver::lost`]), so a shutdown keeps what arrived; samples still queued are
/// discarded, nothing else is handed on, and the subscribers are undeclared.
#[derive(Debug)]
pub struct Subscription {
    stop: Arc<AtomicBool>,
    /// Wakes the thread when it stops: the end of a run waits for it (its receiver is the
    /// solver's intake).
    wake: std::sync::mpsc::SyncSender<Item>,
}

impl Drop for Subscription {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // A full queue means the thread is busy and sees the flag after its step.
        let _ = self.wake.try_send(Item::Wake);
    }
}

/// How often the subscriber's thread looks at its stop flag while no sample arrives (it is
/// also woken when its [`Subscription`] is dropped).
pub const STOP_POLL: Duration = Duration::from_millis(50);

/// How often the thread counts its idle time against open holes and sends the recovery
/// queries that are due again.
const TICK: Duration = Duration::from_millis(100);

/// Subscribes to `key_expr` and hands every sample to `receiver` on a thread named
/// `thread`, in each publisher's order, recovering missed ones (see the module docs).
pub async fn subscribe<R: Receiver>(
    session: &zenoh::Session,
    key_expr: &str,
    opts: SubscribeOptions,
    thread: &str,
    receiver: R,
) -> Result<Subscription, NetError> {
    let zerr = |what: &'static str| move |source| NetError::Zenoh { what, source };
    let (item_tx, item_rx) = std::sync::mpsc::sync_channel::<Item>(opts.fifo_capacity.max(1));
    let sample_tx = item_tx.clone();
    let subscriber = session
        .declare_subscriber(key_expr.to_string())
        .callback(move |s| {
            let _ = sample_tx.send(Item::Sample(s));
        })
        .await
        .map_err(zerr("subscriber declaration"))?;
    let heartbeats = match opts.recovery {
        None => None,
        Some(_) => {
            let beat_tx = item_tx.clone();
            Some(
                session
                    .declare_subscriber(format!("{key_expr}/@adv/pub/**"))
                    .callback(move |s| {
                        if let Some((src, sn)) = heartbeat_of(&s) {
                            let _ = beat_tx.send(Item::Heartbeat(src, sn));
                        }
                    })
                    .await
                    .map_err(zerr("heartbeat subscriber declaration"))?,
            )
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    let thread_stop = stop.clone();
    let wake = item_tx.clone();
    let stopped = move || thread_stop.load(Ordering::SeqCst);
    let mut state = State {
        session: session.clone(),
        receiver,
        keys: HashMap::new(),
        recovery: opts.recovery.map(Recovery::new),
        query_timeout: opts.recovery.map_or(Duration::ZERO, |r| r.query_timeout),
        queries: Queries::new(item_tx),
    };
    std::thread::Builder::new()
        .name(thread.into())
        .spawn(move || {
            // Undeclared when this thread ends.
            let _subscribers = (subscriber, heartbeats);
            let mut idle = Duration::ZERO;
            let mut last_tick = Instant::now();
            'run: while !stopped() {
                let waiting = Instant::now();
                let item = item_rx.recv_timeout(STOP_POLL);
                idle += waiting.elapsed();
                let now = Instant::now();
                let mut steps = match item {
                    Ok(Item::Sample(sample)) => state.sample(sample, now),
                    Ok(Item::Heartbeat(src, sn)) => state.heartbeat(src, sn, now),
                    Ok(Item::Reply(attempt, sample)) => state.reply(attempt, sample, now),
                    Ok(Item::Wake) => Vec::new(),
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                        if state.session.is_closed() {
                            break;
                        }
                        Vec::new()
                    }
                    // Every callback dropped: the session closed.
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                };
                steps.extend(state.finished_queries(now));
                if now.duration_since(last_tick) >= TICK {
                    last_tick = now;
                    if let Some(r) = state.recovery.as_mut() {
                        steps.extend(r.tick(now, std::mem::take(&mut idle)));
                    }
                } else if state.recovery.is_none() {
                    idle = Duration::ZERO;
                }
                for step in steps {
                    if !state.apply(step) {
                        return; // the receiver's consumer is gone
                    }
                    if stopped() {
                        break 'run;
                    }
                }
            }
            // Stopped, or the session closed: what is held behind a hole goes on in order.
            if let Some(r) = state.recovery.as_mut() {
                for step in r.flush() {
                    if !state.apply(step) {
                        return;
                    }
                }
            }
        })
        .map_err(|e| NetError::Zenoh {
            what: "subscriber thread",
            source: e.to_string().into(),
        })?;
    Ok(Subscription { stop, wake })
}

/// What Zenoh's callbacks hand the thread, in the order they happened. Moved by value
/// through a bounded channel; a sample (240 bytes) is not worth a box per chunk.
#[allow(clippy::large_enum_variant)]
enum Item {
    /// A sample on the live path.
    Sample(zenoh::sample::Sample),
    /// A numbering publisher announced the number of its last sample.
    Heartbeat(EntityGlobalId, u32),
    /// A sample from a publisher's cache, in reply to recovery query `attempt`.
    Reply(u64, zenoh::sample::Sample),
    /// A recovery query ended (see [`Queries`]), or the subscription was dropped.
    Wake,
}

type RecoveryStep = Step<EntityGlobalId, zenoh::sample::Sample>;

/// The publisher and sequence number a heartbeat announces.
fn heartbeat_of(s: &zenoh::sample::Sample) -> Option<(EntityGlobalId, u32)> {
    let (_, zid, eid) = crate::recovery::parse_adv_key(s.key_expr().as_str())?;
    let zid: zenoh::config::ZenohId = zid.parse().ok()?;
    let sn = crate::recovery::decode_heartbeat(s.payload())?;
    Some((EntityGlobalId::new(zid, eid), sn))
}

/// The recovery queries in flight. A query's replies go through the queue like any sample;
/// when the query ends (its callback is dropped, on whichever thread), it reports how many
/// replies it queued on an unbounded side channel and wakes the thread. The query is
/// finished once the thread has handled that many, whatever order the two arrive in, so
/// that the end never blocks on the (bounded) queue and never overtakes its replies.
struct Queries {
    item_tx: std::sync::mpsc::SyncSender<Item>,
    done_tx: std::sync::mpsc::Sender<(u64, u64, QueryEnd)>,
    done_rx: std::sync::mpsc::Receiver<(u64, u64, QueryEnd)>,
    /// Replies handled, per query.
    handled: HashMap<u64, u64>,
    /// Queries that ended, with the replies they queued and how they ended.
    ended: HashMap<u64, (u64, QueryEnd)>,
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

    /// Sends recovery query `attempt` for samples `from..=to` of the publisher `src` of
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
        let queued = Arc::new(AtomicU64::new(0));
        let failed = Arc::new(AtomicBool::new(false));
        let (item_tx, wake_tx, done_tx) = (
            self.item_tx.clone(),
            self.item_tx.clone(),
            self.done_tx.clone(),
        );
        let (counter, failure) = (queued.clone(), failed.clone());
        self.handled.insert(attempt, 0);
        let handler = zenoh::handlers::CallbackDrop {
            callback: move |reply: zenoh::query::Reply| match reply.into_result() {
                Ok(sample) => {
                    if item_tx.send(Item::Reply(attempt, sample)).is_ok() {
                        counter.fetch_add(1, Ordering::SeqCst);
                    }
                }
                // Zenoh's timeout arrives as an error reply ("Timeout").
                Err(_) => failure.store(true, Ordering::SeqCst),
            },
            drop: move || {
                let end = if failed.load(Ordering::SeqCst) {
                    QueryEnd::Failed
                } else {
                    QueryEnd::Ended
                };
                let _ = done_tx.send((attempt, queued.load(Ordering::SeqCst), end));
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

    /// The queries that have ended and whose replies have all been handled, with how they
    /// ended.
    fn finished(&mut self) -> Vec<(u64, QueryEnd)> {
        while let Ok((attempt, queued, end)) = self.done_rx.try_recv() {
            self.ended.insert(attempt, (queued, end));
        }
        let done: Vec<(u64, QueryEnd)> = self
            .ended
            .iter()
            .filter(|(a, (queued, _))| self.handled.get(a).is_none_or(|h| h >= queued))
            .map(|(a, (_, end))| (*a, *end))
            .collect();
        for (a, _) in &done {
            self.ended.remove(a);
            self.handled.remove(a);
        }
        done
    }
}

/// The subscriber thread's state.
struct State<R> {
    session: zenoh::Session,
    receiver: R,
    /// The key each numbering publisher puts on (where its cache answers).
    keys: HashMap<EntityGlobalId, String>,
    /// Sequencing and recovery of numbered samples (`None`: a plain subscription).
    recovery: Option<Recovery<EntityGlobalId, zenoh::sample::Sample>>,
    query_timeout: Duration,
    queries: Queries,
}

impl<R: Receiver> State<R> {
    fn sample(&mut self, sample: zenoh::sample::Sample, now: Instant) -> Vec<RecoveryStep> {
        let source = sample
            .source_info()
            .map(|si| (*si.source_id(), si.source_sn()));
        match (source, self.recovery.as_mut()) {
            (Some((src, sn)), Some(r)) => {
                self.keys
                    .entry(src)
                    .or_insert_with(|| sample.key_expr().as_str().to_string());
                r.live(src, sn, sample, now)
            }
            _ => vec![Step::Release {
                src: source.map(|(s, _)| s).unwrap_or_default(),
                sample,
                arrival: Arrival::Live,
            }],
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
        for (attempt, end) in self.queries.finished() {
            tracing::debug!(target: "wheelvib_net::recovery", "query {attempt} done: {end:?}");
            if let Some(r) = self.recovery.as_mut() {
                out.extend(r.query_done(attempt, end, now));
            }
        }
        out
    }

    /// Carries out one step; false when the receiver asks to stop.
    fn apply(&mut self, step: RecoveryStep) -> bool {
        match step {
            Step::Release {
                src,
                sample,
                arrival,
            } => match self.receiver.release(&sample, arrival) {
                Flow::Continue => true,
                Flow::Ended => {
                    tracing::debug!(
                        target: "wheelvib_net::recovery",
                        "{}: end of stream released ({arrival:?})",
                        sample.key_expr()
                    );
                    if sample.source_info().is_some() {
                        self.keys.remove(&src);
                        if let Some(r) = self.recovery.as_mut() {
                            r.forget(&src);
                        }
                    }
                    true
                }
                Flow::Stop => false,
            },
            Step::Lost { src, chunks } => {
                tracing::debug!(
                    target: "wheelvib_net::recovery",
                    "{src:?}: {chunks} chunks lost ({:?})",
                    self.keys.get(&src)
                );
                if let Some(key) = self.keys.get(&src) {
                    self.receiver.lost(key, chunks);
                }
                true
            }
            Step::Query {
                src,
                attempt,
                from,
                to,
            } => {
                let sent = match self.keys.get(&src) {
                    Some(key) => self.queries.send(
                        &self.session,
                        key,
                        src,
                        attempt,
                        (from, to),
                        self.query_timeout,
                    ),
                    None => false,
                };
                tracing::debug!(
                    target: "wheelvib_net::recovery",
                    "{src:?}: query {attempt} for {from}..={to} ({:?}): {}",
                    self.keys.get(&src),
                    if sent { "sent" } else { "not sent" }
                );
                if !sent {
                    // A failed query: tried again later, and not an answer.
                    let _ = self.queries.done_tx.send((attempt, 0, QueryEnd::Failed));
                }
                true
            }
        }
    }
}
