//! Lossless live streams across network faults (a router restart, a Wi-Fi drop).
//!
//! **Publisher** (`wheelvib_ingest::replay` with [`CacheOptions`]): zenoh-ext's `AdvancedPublisher`.
//! It numbers every chunk it puts (sample-miss detection), keeps the last chunks in a
//! bounded cache (the smaller of [`CacheOptions::cache_s`] seconds of data and
//! [`CacheOptions::max_bytes`] payload bytes) behind a queryable on
//! `<key>/@adv/pub/<zid>/<eid>/_`, announces its last number with a heartbeat on that key
//! every [`CacheOptions::heartbeat`] (so a lost *tail* is noticed too) and declares a
//! liveliness token (publisher detection). None of this needs timestamps or anything else
//! from the session. The Python `zenoh.ext.AdvancedPublisher` speaks the same protocol.
//!
//! **Subscriber** (`wheelvib_ingest::subscribe_excitation` with [`crate::OrderConfig::recovery_window`]):
//! a plain subscriber on the excitation keys and one on the heartbeats, with the
//! sequencing and recovery of [`Recovery`] (ours, not zenoh-ext's `AdvancedSubscriber`,
//! which asks a publisher's cache once and declares everything that query did not bring
//! back lost: a query that times out because its answer queues behind a busy node's
//! backlog, or that ends at once because the route to the publisher is not back yet, lost
//! whole streams that the cache still held). When a numbered chunk arrives after a hole (or
//! a heartbeat announces chunks not seen), the chunks behind the hole are held and the
//! publisher's cache is queried for the missing ones, again until they arrive or the
//! recovery window runs out; they are released in order, then the held ones. What the cache
//! can no longer give back (it answers from a later number on), or what does not arrive
//! within the window, is reported lost, and the stream's [`crate::StreamOrder`] declares
//! that hole an `input_gap` at once, naming the lost chunks. Chunks from plain publishers
//! (no numbers) pass straight through and get today's reorder-and-gap handling.
//!
//! A chunk is counted *recovered* exactly when it arrived in a reply from the cache.

use std::collections::{BTreeMap, HashMap};
use std::hash::Hash;
use std::time::{Duration, Instant};

/// How a chunk reached the subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// On the live path (or from a publisher that does not number its chunks).
    Live,
    /// From the publisher's cache, after it was missed on the live path.
    Recovered,
}

/// Default seconds of data a publisher keeps for recovery (5 minutes).
pub const DEFAULT_CACHE_S: f64 = 300.0;
/// Default payload bytes a publisher keeps for recovery (32 MiB).
pub const DEFAULT_CACHE_BYTES: u64 = 32 << 20;
/// Default heartbeat period of a publisher.
pub const DEFAULT_HEARTBEAT: Duration = Duration::from_secs(1);
/// Default recovery window of a subscriber: how long a hole may stay open while the
/// subscriber waits, idle, for the publisher's cache ([`RecoverySettings::window`]).
pub const DEFAULT_RECOVERY_WINDOW: Duration = Duration::from_secs(30);
/// Default time one recovery query waits for the publisher's answer
/// ([`RecoverySettings::query_timeout`]). Long, because the answer queues behind whatever
/// the node is still working through (64 chairs recovering 7 s each on a loaded 2-core
/// machine took over 30 s); a query that ends early without its chunks is sent again.
pub const DEFAULT_QUERY_TIMEOUT: Duration = Duration::from_secs(60);
/// After a recovery query that brought nothing back, the next is sent this much later.
pub const RETRY_AFTER: Duration = Duration::from_secs(1);
/// A publisher counts as reachable while it was heard (a chunk, a heartbeat, a reply)
/// this recently ([`RecoverySettings::reachable_for`]): three of its default heartbeats.
pub const DEFAULT_REACHABLE_FOR: Duration = Duration::from_secs(3);

/// A publisher's recovery cache.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CacheOptions {
    /// Seconds of data kept.
    pub cache_s: f64,
    /// At most this many payload bytes kept (the cache holds whole chunks, so
    /// `max_bytes / bytes per chunk` chunks, at least one).
    pub max_bytes: u64,
    /// How often the publisher announces the number of its last chunk.
    pub heartbeat: Duration,
}

impl Default for CacheOptions {
    fn default() -> Self {
        Self {
            cache_s: DEFAULT_CACHE_S,
            max_bytes: DEFAULT_CACHE_BYTES,
            heartbeat: DEFAULT_HEARTBEAT,
        }
    }
}

impl CacheOptions {
    /// Chunks the cache holds for chunks covering `chunk_span_s` seconds in `chunk_bytes`
    /// payload bytes: the smaller of the time and the byte limit, at least one.
    pub fn max_chunks(&self, chunk_span_s: f64, chunk_bytes: u64) -> usize {
        let by_time = if chunk_span_s > 0.0 && chunk_span_s.is_finite() {
            (self.cache_s / chunk_span_s).ceil()
        } else {
            f64::INFINITY
        };
        let by_bytes = (self.max_bytes / chunk_bytes.max(1)) as f64;
        let n = by_time.min(by_bytes);
        if n.is_finite() && n >= 1.0 {
            n.min(usize::MAX as f64) as usize
        } else {
            1
        }
    }
}

/// How the subscriber recovers missed chunks ([`Recovery`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoverySettings {
    /// How long a hole may stay open while its publisher is reachable and answering and
    /// the subscriber waits, idle, for the missing chunks. Only time that meets all of these
    /// counts (the give-up rule, [`Recovery::tick`]):
    /// - the subscriber was idle, waiting for input (not busy with other data, not
    ///   back-pressured);
    /// - no recovery query of the hole is in flight (its answer may still be queued behind
    ///   a busy node's backlog);
    /// - the last query did not fail (time out, or could not be sent);
    /// - the publisher was heard within [`RecoverySettings::reachable_for`].
    ///
    /// Every chunk that closes part of the hole starts it again. When it runs out, what is
    /// still missing is declared lost. A starved or cut-off subscriber therefore keeps
    /// asking for as long as it takes; loss is declared at once only on evidence (the cache
    /// answers from a later number on: it no longer holds the rest).
    pub window: Duration,
    /// How long one recovery query waits for the publisher's answer (zenoh's query
    /// timeout). A query that ends without the missing chunks is sent again.
    pub query_timeout: Duration,
    /// After a query that brought nothing back (no route to the publisher yet, the link
    /// closed, a timeout), or answered without any progress, the next one is sent this
    /// much later.
    pub retry_after: Duration,
    /// A publisher heard (a live chunk, a heartbeat, a reply) within this long is
    /// reachable; only then does a hole's waiting count against the window.
    pub reachable_for: Duration,
}

impl RecoverySettings {
    /// The given window and query timeout, retrying after [`RETRY_AFTER`].
    pub fn new(window: Duration, query_timeout: Duration) -> Self {
        Self {
            window,
            query_timeout,
            retry_after: RETRY_AFTER,
            reachable_for: DEFAULT_REACHABLE_FOR,
        }
    }
}

impl Default for RecoverySettings {
    fn default() -> Self {
        Self::new(DEFAULT_RECOVERY_WINDOW, DEFAULT_QUERY_TIMEOUT)
    }
}

/// What [`Recovery`] asks its caller to do, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Step<K, S> {
    /// Hand this chunk of `src` on: it is the next one, in order.
    Release {
        /// Publisher.
        src: K,
        /// The chunk.
        sample: S,
        /// How it reached the subscriber.
        arrival: Arrival,
    },
    /// `chunks` chunks of `src` before the next one released could not be recovered.
    Lost {
        /// Publisher.
        src: K,
        /// How many.
        chunks: u64,
    },
    /// Ask `src`'s cache for its chunks `from..=to` (`<key>/@adv/pub/<zid>/<eid>/**`,
    /// parameters `_sn=from..to`); hand the replies to [`Recovery::reply`] with `attempt`,
    /// then call [`Recovery::query_done`] once the query has ended and every reply was
    /// handed over. The range runs one past the hole, to the first chunk held behind it
    /// when there is one: a publisher that still holds that chunk always answers with at
    /// least one reply, and a first reply later than `from` proves the rest gone.
    Query {
        /// Publisher.
        src: K,
        /// Names this query.
        attempt: u64,
        /// First chunk number asked for.
        from: u32,
        /// Last chunk number asked for.
        to: u32,
    },
}

/// Sequencing and recovery of numbered chunks, per publisher (pure: no Zenoh, the caller
/// passes the time and carries out the [`Step`]s).
///
/// A publisher is tracked from the first chunk heard live. Chunks are released in number
/// order. A chunk that arrives after a hole (or a heartbeat announcing chunks that never
/// came) opens the hole: the chunks behind it are held, and the publisher's cache is asked
/// for the missing ones, again and again until they arrive or the window runs out
/// ([`RecoverySettings`]). What the cache answers from a later number on than asked for, it
/// no longer held: lost at once. `K` names a publisher, `S` is a chunk.
///
/// Numbers are compared as plain `u32` (a publisher would wrap after 2^32 chunks,
/// 13 years of 0.1 s chunks).
#[derive(Debug)]
pub struct Recovery<K, S> {
    settings: RecoverySettings,
    sources: HashMap<K, Source<S>>,
    attempts: HashMap<u64, Attempt<K>>,
    next_attempt: u64,
}

#[derive(Debug)]
struct Source<S> {
    /// The number of the next chunk to release.
    next: u32,
    /// Chunks that arrived but cannot be released yet (all numbered after `next`).
    held: BTreeMap<u32, (S, Arrival)>,
    /// Every chunk up to this number was sent (heartbeats say so).
    sent: Option<u32>,
    /// The last heartbeat's number.
    last_heartbeat: Option<u32>,
    /// The open hole, if any.
    hole: Option<Hole>,
    /// When the publisher was last heard (a live chunk, a heartbeat, a reply).
    last_heard: Instant,
}

#[derive(Debug)]
struct Hole {
    /// Waiting time counted against the window.
    waited: Duration,
    /// The query in flight.
    attempt: Option<u64>,
    /// No query before this.
    retry_at: Option<Instant>,
    /// The last query failed (timed out, or could not be sent): the publisher is not
    /// answering, and waiting does not count.
    failed: bool,
    /// The publisher went unheard (longer than [`RecoverySettings::reachable_for`]) while
    /// the query was out: the path broke, and the query or its answer may be lost with
    /// it. Asked again as soon as the publisher is heard again, instead of waiting out the
    /// query's timeout while the cache moves on.
    interrupted: bool,
}

#[derive(Debug)]
struct Attempt<K> {
    src: K,
    from: u32,
    /// The lowest number among its replies.
    first_reply: Option<u32>,
}

/// How a recovery query ended ([`Recovery::query_done`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QueryEnd {
    /// It ended without an error (with or without replies).
    Ended,
    /// It timed out, ended with an error reply, or could not be sent: the publisher did
    /// not answer, and the time until the next query does not count against the window.
    Failed,
}

impl<S> Source<S> {
    fn new(next: u32, now: Instant) -> Self {
        Self {
            next,
            held: BTreeMap::new(),
            sent: None,
            last_heartbeat: None,
            hole: None,
            last_heard: now,
        }
    }

    /// The last missing number of the first hole.
    fn hole_end(&self) -> Option<u32> {
        if let Some((&k, _)) = self.held.iter().next() {
            return Some(k.saturating_sub(1));
        }
        self.sent.filter(|&sent| sent >= self.next)
    }
}

impl<K: Hash + Eq + Copy, S> Recovery<K, S> {
    /// No publisher tracked yet.
    pub fn new(settings: RecoverySettings) -> Self {
        Self {
            settings,
            sources: HashMap::new(),
            attempts: HashMap::new(),
            next_attempt: 0,
        }
    }

    /// The settings.
    pub fn settings(&self) -> RecoverySettings {
        self.settings
    }

    /// Chunk `sn` of `src` arrived on the live path.
    pub fn live(&mut self, src: K, sn: u32, sample: S, now: Instant) -> Vec<Step<K, S>> {
        self.sources
            .entry(src)
            .or_insert_with(|| Source::new(sn, now))
            .last_heard = now;
        let mut out = Vec::new();
        self.arrive(src, sn, sample, Arrival::Live, now, &mut out);
        out
    }

    /// Chunk `sn` arrived in reply to query `attempt`. A reply to a query that has ended
    /// (or of a publisher no longer tracked) is dropped.
    pub fn reply(&mut self, attempt: u64, sn: u32, sample: S, now: Instant) -> Vec<Step<K, S>> {
        let mut out = Vec::new();
        let Some(a) = self.attempts.get_mut(&attempt) else {
            return out;
        };
        a.first_reply = Some(a.first_reply.map_or(sn, |f| f.min(sn)));
        let src = a.src;
        if let Some(s) = self.sources.get_mut(&src) {
            s.last_heard = now;
        }
        self.arrive(src, sn, sample, Arrival::Recovered, now, &mut out);
        out
    }

    /// `src` announced `sn` as the number of its last chunk.
    ///
    /// Chunks before `sn` were sent before the heartbeat, on the same path: those that have
    /// not arrived never will. Chunk `sn` itself may still be on its way (the publisher
    /// numbers a chunk before it sends it), unless the same number is announced twice in a
    /// row. A publisher not heard yet is not tracked from its heartbeats: it starts with
    /// its first chunk.
    pub fn heartbeat(&mut self, src: K, sn: u32, now: Instant) -> Vec<Step<K, S>> {
        let mut out = Vec::new();
        let Some(s) = self.sources.get_mut(&src) else {
            return out;
        };
        let repeated = s.last_heartbeat == Some(sn);
        s.last_heartbeat = Some(sn);
        s.last_heard = now;
        let sent = if repeated {
            Some(sn)
        } else {
            sn.checked_sub(1)
        };
        if let Some(sent) = sent {
            s.sent = Some(s.sent.map_or(sent, |k| k.max(sent)));
        }
        self.settle(src, now, &mut out);
        out
    }

    /// Query `attempt` has ended (`end` says how), and every reply it brought was passed
    /// to [`Recovery::reply`].
    pub fn query_done(&mut self, attempt: u64, end: QueryEnd, now: Instant) -> Vec<Step<K, S>> {
        let mut out = Vec::new();
        let Some(a) = self.attempts.remove(&attempt) else {
            return out;
        };
        let Some(s) = self.sources.get_mut(&a.src) else {
            return out;
        };
        // The cache answers in order from the oldest chunk it holds: what it did not send
        // before its first reply, it no longer has.
        if let Some(first) = a.first_reply
            && first > a.from
            && s.next < first
        {
            skip_to(a.src, s, first, &mut out);
        }
        let progress = s.next != a.from;
        if let Some(h) = s.hole.as_mut()
            && h.attempt == Some(attempt)
        {
            h.attempt = None;
            // A query that brought chunks was answered, even if it then timed out.
            h.failed = end == QueryEnd::Failed && !progress;
            // Asked again at once after progress (a partial answer); otherwise after
            // `retry_after`, so that an answer without progress is not asked for in a loop.
            h.retry_at = (!progress).then(|| now + self.settings.retry_after);
        }
        self.settle(a.src, now, &mut out);
        out
    }

    /// The subscriber waited `idle` for input since the last call: counts it against every
    /// open hole whose publisher is reachable and answering ([`RecoverySettings::window`]
    /// says when), declares lost what a hole whose window ran out still misses, and sends
    /// the queries that are due again.
    pub fn tick(&mut self, now: Instant, idle: Duration) -> Vec<Step<K, S>> {
        let mut out = Vec::new();
        let open: Vec<K> = self
            .sources
            .iter()
            .filter(|(_, s)| s.hole.is_some())
            .map(|(k, _)| *k)
            .collect();
        for src in open {
            let Some(s) = self.sources.get_mut(&src) else {
                continue;
            };
            let end = s.hole_end();
            let (Some(h), Some(end)) = (s.hole.as_mut(), end) else {
                continue;
            };
            let reachable =
                now.saturating_duration_since(s.last_heard) <= self.settings.reachable_for;
            if reachable && h.attempt.is_none() && !h.failed {
                h.waited += idle;
            }
            if !reachable && h.attempt.is_some() {
                h.interrupted = true;
            }
            if h.waited >= self.settings.window {
                s.hole = None;
                skip_to(src, s, end.saturating_add(1), &mut out);
            }
            self.settle(src, now, &mut out);
        }
        out
    }

    /// The subscription is closing: every open hole is declared lost as it stands and the
    /// chunks held behind it are released in order, so that what arrived is handed on
    /// (a shutdown keeps what was received). Queries in flight are forgotten.
    pub fn flush(&mut self) -> Vec<Step<K, S>> {
        let mut out = Vec::new();
        self.attempts.clear();
        for (&src, s) in self.sources.iter_mut() {
            s.hole = None;
            let last_held = s.held.keys().next_back().copied();
            let sent = s.sent.filter(|&sent| sent >= s.next);
            if let Some(end) = last_held.max(sent) {
                skip_to(src, s, end.wrapping_add(1), &mut out);
            }
        }
        out
    }

    /// Stops tracking `src` (its stream ended).
    pub fn forget(&mut self, src: &K) {
        self.sources.remove(src);
    }

    /// Publishers tracked.
    pub fn len(&self) -> usize {
        self.sources.len()
    }

    /// True when no publisher is tracked.
    pub fn is_empty(&self) -> bool {
        self.sources.is_empty()
    }

    /// Publishers with an open hole.
    pub fn open_holes(&self) -> usize {
        self.sources.values().filter(|s| s.hole.is_some()).count()
    }

    fn arrive(
        &mut self,
        src: K,
        sn: u32,
        sample: S,
        arrival: Arrival,
        now: Instant,
        out: &mut Vec<Step<K, S>>,
    ) {
        let Some(s) = self.sources.get_mut(&src) else {
            return;
        };
        if sn < s.next || s.held.contains_key(&sn) {
            return; // a duplicate
        }
        s.held.insert(sn, (sample, arrival));
        self.settle(src, now, out);
    }

    /// Releases what is in order, then opens, keeps or closes the hole, sending a query
    /// when one is due.
    fn settle(&mut self, src: K, now: Instant, out: &mut Vec<Step<K, S>>) {
        let reachable_for = self.settings.reachable_for;
        let Some(s) = self.sources.get_mut(&src) else {
            return;
        };
        let before = s.next;
        while let Some((sample, arrival)) = s.held.remove(&s.next) {
            out.push(Step::Release {
                src,
                sample,
                arrival,
            });
            s.next = s.next.wrapping_add(1);
        }
        let Some(end) = s.hole_end() else {
            s.hole = None;
            return;
        };
        let reachable = now.saturating_duration_since(s.last_heard) <= reachable_for;
        let hole = s.hole.get_or_insert(Hole {
            waited: Duration::ZERO,
            attempt: None,
            retry_at: None,
            failed: false,
            interrupted: false,
        });
        if s.next != before {
            hole.waited = Duration::ZERO; // progress
        }
        if hole.interrupted && reachable {
            // Heard again after the path broke with the query out: ask again now (the old
            // query's replies, if any still come, are taken as well).
            hole.interrupted = false;
            if hole.attempt.take().is_some() {
                hole.retry_at = None;
            }
        }
        if hole.attempt.is_none() && hole.retry_at.is_none_or(|t| now >= t) {
            let attempt = self.next_attempt;
            self.next_attempt += 1;
            hole.attempt = Some(attempt);
            hole.retry_at = None;
            self.attempts.insert(
                attempt,
                Attempt {
                    src,
                    from: s.next,
                    first_reply: None,
                },
            );
            // One past the hole when a chunk is held there (see [`Step::Query`]).
            let to = if s.held.contains_key(&end.wrapping_add(1)) {
                end.wrapping_add(1)
            } else {
                end
            };
            out.push(Step::Query {
                src,
                attempt,
                from: s.next,
                to,
            });
        }
    }
}

/// Declares lost the chunks of `s` missing before `upto`, releasing the held ones in
/// between in order.
fn skip_to<K: Copy, S>(src: K, s: &mut Source<S>, upto: u32, out: &mut Vec<Step<K, S>>) {
    while s.next < upto {
        if let Some((sample, arrival)) = s.held.remove(&s.next) {
            out.push(Step::Release {
                src,
                sample,
                arrival,
            });
            s.next = s.next.wrapping_add(1);
            continue;
        }
        let k = s
            .held
            .range(s.next..)
            .next()
            .map_or(upto, |(k, _)| *k)
            .min(upto);
        out.push(Step::Lost {
            src,
            chunks: u64::from(k - s.next),
        });
        s.next = k;
    }
}

/// Parses a heartbeat key `<key>/@adv/pub/<zid>/<eid>/<meta>` into the publisher's key,
/// zid and entity id.
pub fn parse_adv_key(key: &str) -> Option<(&str, &str, u32)> {
    let (base, rest) = key.split_once("/@adv/pub/")?;
    let mut parts = rest.split('/');
    let zid = parts.next()?;
    let eid = parts.next()?.parse().ok()?;
    Some((base, zid, eid))
}

/// The sequence number a heartbeat payload announces.
pub fn decode_heartbeat(payload: &zenoh::bytes::ZBytes) -> Option<u32> {
    zenoh_ext::z_deserialize(payload).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cache_size_is_the_smaller_limit() {
        let c = CacheOptions {
            cache_s: 300.0,
            max_bytes: 32 << 20,
            heartbeat: DEFAULT_HEARTBEAT,
        };
        // 0.1 s chunks of 3 KB: 3000 by time, 11184 by bytes.
        assert_eq!(c.max_chunks(0.1, 3000), 3000);
        // 1 s chunks of 1 MB: 300 by time, 33 by bytes.
        assert_eq!(c.max_chunks(1.0, 1 << 20), 32);
        // Never zero.
        let tiny = CacheOptions {
            cache_s: 0.01,
            max_bytes: 1,
            ..c
        };
        assert_eq!(tiny.max_chunks(0.1, 3000), 1);
        assert_eq!(c.max_chunks(f64::NAN, 3000), (32 << 20) / 3000);
    }

    type R = Recovery<u8, u32>;

    fn rec() -> R {
        Recovery::new(RecoverySettings::new(
            Duration::from_secs(30),
            Duration::from_secs(60),
        ))
    }

    /// What was released (with `R` for recovered), lost (`L<n>`) and queried (`Q<a>:<from>-<to>`).
    fn show(steps: &[Step<u8, u32>]) -> Vec<String> {
        steps
            .iter()
            .map(|s| match s {
                Step::Release {
                    sample, arrival, ..
                } => match arrival {
                    Arrival::Live => format!("{sample}"),
                    Arrival::Recovered => format!("{sample}R"),
                },
                Step::Lost { chunks, .. } => format!("L{chunks}"),
                Step::Query {
                    attempt, from, to, ..
                } => format!("Q{attempt}:{from}-{to}"),
            })
            .collect()
    }

    #[test]
    fn in_order_chunks_pass_straight_through() {
        let mut r = rec();
        let t = Instant::now();
        let mut out = Vec::new();
        for sn in 5..10 {
            out.extend(r.live(1, sn, sn, t));
        }
        assert_eq!(show(&out), ["5", "6", "7", "8", "9"]);
        assert_eq!(r.open_holes(), 0);
        // Duplicates are dropped.
        assert!(r.live(1, 7, 7, t).is_empty());
        // Another publisher is independent.
        assert_eq!(show(&r.live(2, 0, 100, t)), ["100"]);
    }

    #[test]
    fn a_hole_is_held_queried_and_filled_in_order() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        // 1..=3 lost on the live path; 4 and 5 arrive and are held.
        assert_eq!(show(&r.live(1, 4, 4, t)), ["Q0:1-4"], "one past the hole");
        assert!(r.live(1, 5, 5, t).is_empty(), "one query at a time");
        assert_eq!(r.open_holes(), 1);
        assert_eq!(show(&r.reply(0, 1, 1, t)), ["1R"]);
        assert_eq!(show(&r.reply(0, 2, 2, t)), ["2R"]);
        assert_eq!(show(&r.reply(0, 3, 3, t)), ["3R", "4", "5"]);
        assert_eq!(r.open_holes(), 0);
        assert!(r.query_done(0, QueryEnd::Ended, t).is_empty());
        assert_eq!(show(&r.live(1, 6, 6, t)), ["6"]);
    }

    #[test]
    fn a_query_that_brings_nothing_is_sent_again_until_it_does() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        assert_eq!(show(&r.live(1, 3, 3, t)), ["Q0:1-3"]);
        // No route to the publisher yet (or the link closed): nothing back.
        assert!(r.query_done(0, QueryEnd::Ended, t).is_empty());
        // Not at once: after `retry_after`.
        assert!(
            r.tick(t + Duration::from_millis(500), Duration::ZERO)
                .is_empty()
        );
        assert_eq!(
            show(&r.tick(t + Duration::from_secs(1), Duration::ZERO)),
            ["Q1:1-3"]
        );
        // A timeout, then an answer: nothing lost.
        assert!(
            r.query_done(1, QueryEnd::Failed, t + Duration::from_secs(2))
                .is_empty()
        );
        let t3 = t + Duration::from_secs(3);
        assert_eq!(show(&r.tick(t3, Duration::ZERO)), ["Q2:1-3"]);
        assert_eq!(show(&r.reply(2, 1, 1, t3)), ["1R"]);
        assert_eq!(show(&r.reply(2, 2, 2, t3)), ["2R", "3"]);
        // The held chunk comes back too, as a duplicate.
        assert!(r.reply(2, 3, 3, t3).is_empty());
        assert!(r.query_done(2, QueryEnd::Ended, t3).is_empty());
        // A reply to a query that has ended is dropped.
        assert!(r.reply(0, 9, 9, t3).is_empty());
    }

    #[test]
    fn a_partial_answer_is_asked_again_for_the_rest_at_once() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        assert_eq!(show(&r.live(1, 5, 5, t)), ["Q0:1-5"]);
        // The query timed out after two replies: still an answer, asked again at once.
        r.reply(0, 1, 1, t);
        r.reply(0, 2, 2, t);
        assert_eq!(show(&r.query_done(0, QueryEnd::Failed, t)), ["Q1:3-5"]);
        r.reply(1, 3, 3, t);
        assert_eq!(show(&r.reply(1, 4, 4, t)), ["4R", "5"]);
    }

    #[test]
    fn busy_time_does_not_count_against_the_window() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        r.live(1, 2, 2, t);
        // Ten minutes of wall time, but the subscriber was busy (no idle time): kept open.
        let later = t + Duration::from_secs(600);
        assert!(r.tick(later, Duration::ZERO).is_empty());
        assert_eq!(r.open_holes(), 1);
        assert_eq!(show(&r.reply(0, 1, 1, later)), ["1R", "2"]);
    }

    #[test]
    fn a_starved_subscriber_keeps_asking_while_its_answer_is_on_the_way() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        r.live(1, 3, 3, t);
        // The publisher's heartbeats keep coming, but the answer to the query queues
        // behind a backlog for ten minutes, the subscriber idle meanwhile: not counted.
        for k in 1..=600 {
            let now = t + Duration::from_secs(k);
            r.heartbeat(1, 3, now);
            assert!(r.tick(now, Duration::from_secs(1)).is_empty());
        }
        // The query times out: retried, and the time until then does not count either.
        let t1 = t + Duration::from_secs(600);
        assert!(r.query_done(0, QueryEnd::Failed, t1).is_empty());
        assert!(r.tick(t1, Duration::from_secs(100)).is_empty());
        let t2 = t1 + Duration::from_secs(1);
        assert_eq!(show(&r.tick(t2, Duration::ZERO)), ["Q1:1-3"]);
        assert_eq!(show(&r.reply(1, 1, 1, t2)), ["1R"]);
        assert_eq!(show(&r.reply(1, 2, 2, t2)), ["2R", "3"]);
        assert_eq!(r.open_holes(), 0);
    }

    /// The path to the publisher breaks while a query is out (it goes unheard for longer
    /// than `reachable_for`): once it is heard again, the hole is asked for again at once,
    /// instead of after the lost query's 60 s timeout; replies to either count, and the
    /// old query's end changes nothing.
    #[test]
    fn a_query_out_when_the_path_broke_is_sent_again_once_the_publisher_is_heard() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        assert_eq!(show(&r.live(1, 3, 3, t)), ["Q0:1-3"]);
        // Unheard for 4 s (over reachable_for, 3 s) while query 0 is out.
        let t1 = t + Duration::from_secs(4);
        assert!(r.tick(t1, Duration::from_secs(4)).is_empty());
        // Heard again: asked again at once.
        let t2 = t1 + Duration::from_millis(500);
        assert_eq!(show(&r.heartbeat(1, 3, t2)), ["Q1:1-3"]);
        assert_eq!(show(&r.reply(1, 1, 1, t2)), ["1R"]);
        // A late reply to the old query counts too.
        assert_eq!(show(&r.reply(0, 2, 2, t2)), ["2R", "3"]);
        assert_eq!(r.open_holes(), 0);
        assert!(
            r.query_done(0, QueryEnd::Failed, t + Duration::from_secs(60))
                .is_empty()
        );
        assert!(r.query_done(1, QueryEnd::Ended, t2).is_empty());
    }

    #[test]
    fn an_unreachable_publisher_is_waited_for_and_a_reachable_one_gives_up() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        r.live(1, 4, 4, t);
        // Queries end with nothing (no route): waiting counts only while it is heard.
        assert!(r.query_done(0, QueryEnd::Ended, t).is_empty());
        let t1 = t + Duration::from_secs(2);
        // Heard 2 s ago: 20 s count; the retry is due.
        assert_eq!(show(&r.tick(t1, Duration::from_secs(20))), ["Q1:1-4"]);
        assert!(r.query_done(1, QueryEnd::Ended, t1).is_empty());
        // Silent for an hour: nothing counts, nothing is lost.
        let mut attempt = 1;
        for k in 1..=3600 {
            let now = t1 + Duration::from_secs(k);
            for step in r.tick(now, Duration::from_secs(1)) {
                match step {
                    Step::Query { attempt: a, .. } => {
                        attempt = a;
                        assert!(r.query_done(a, QueryEnd::Ended, now).is_empty());
                    }
                    other => panic!("nothing but queries while unreachable: {other:?}"),
                }
            }
        }
        assert_eq!(r.open_holes(), 1);
        assert!(attempt > 1000, "asked again every second: {attempt}");
        // Heard again (a heartbeat), still answering with nothing: 10 more seconds of
        // waiting fill the 30 s window, and 1..=3 are lost.
        let back = t1 + Duration::from_secs(3601);
        for step in r.heartbeat(1, 4, back) {
            if let Step::Query { attempt: a, .. } = step {
                assert!(r.query_done(a, QueryEnd::Ended, back).is_empty());
            }
        }
        let steps = r.tick(back, Duration::from_secs(10));
        assert_eq!(show(&steps), ["L3", "4"]);
        assert_eq!(r.open_holes(), 0);
    }

    #[test]
    fn the_window_runs_out_on_answered_idle_time_and_progress_restarts_it() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        r.live(1, 4, 4, t);
        assert!(r.query_done(0, QueryEnd::Ended, t).is_empty());
        let t1 = t + Duration::from_millis(500);
        assert!(r.tick(t1, Duration::from_secs(20)).is_empty());
        let t2 = t + Duration::from_secs(1);
        assert_eq!(show(&r.tick(t2, Duration::ZERO)), ["Q1:1-4"]);
        // A recovered chunk is progress: the window starts again, asked again at once.
        assert_eq!(show(&r.reply(1, 1, 1, t2)), ["1R"]);
        assert_eq!(show(&r.query_done(1, QueryEnd::Ended, t2)), ["Q2:2-4"]);
        assert!(r.query_done(2, QueryEnd::Ended, t2).is_empty());
        assert!(r.tick(t2, Duration::from_secs(20)).is_empty());
        // 30 s answered idle time without progress: 2 and 3 are lost, 4 goes on.
        assert_eq!(
            show(&r.tick(t2 + Duration::from_millis(100), Duration::from_secs(10))),
            ["L2", "4"]
        );
        assert_eq!(r.open_holes(), 0);
        // Late replies are dropped as duplicates.
        assert!(r.reply(2, 2, 2, t2).is_empty());
    }

    #[test]
    fn flush_hands_on_what_is_held_and_reports_the_holes() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        r.live(1, 3, 3, t);
        r.live(1, 4, 4, t);
        r.live(2, 0, 100, t);
        r.heartbeat(2, 3, t);
        let mut steps = show(&r.flush());
        steps.sort();
        // Publisher 1: 1..=2 lost, 3 and 4 released; publisher 2: 1..=2 lost (announced).
        assert_eq!(steps, ["3", "4", "L2", "L2"]);
        assert_eq!(r.open_holes(), 0);
        assert!(r.flush().is_empty());
    }

    #[test]
    fn what_the_cache_no_longer_holds_is_lost_at_once() {
        let mut r = rec();
        let t = Instant::now();
        r.live(1, 0, 0, t);
        assert_eq!(show(&r.live(1, 10, 10, t)), ["Q0:1-10"]);
        // The cache holds 6.. only.
        for sn in 6..10 {
            assert!(r.reply(0, sn, sn, t).is_empty());
        }
        assert_eq!(
            show(&r.query_done(0, QueryEnd::Ended, t)),
            ["L5", "6R", "7R", "8R", "9R", "10"]
        );
        assert_eq!(r.open_holes(), 0);
    }

    #[test]
    fn heartbeats_reveal_a_lost_tail() {
        let mut r = rec();
        let t = Instant::now();
        for sn in 0..3 {
            r.live(1, sn, sn, t);
        }
        // Heartbeat 6: 3..=5 surely lost, 6 may still be on its way.
        assert_eq!(show(&r.heartbeat(1, 6, t)), ["Q0:3-5"]);
        r.reply(0, 3, 3, t);
        r.reply(0, 4, 4, t);
        assert_eq!(show(&r.reply(0, 5, 5, t)), ["5R"]);
        assert!(r.query_done(0, QueryEnd::Ended, t).is_empty());
        assert_eq!(r.open_holes(), 0);
        assert_eq!(show(&r.live(1, 6, 6, t)), ["6"]);
        // A repeated heartbeat makes its own number certain.
        let mut r = rec();
        r.live(1, 0, 0, t);
        assert!(r.heartbeat(1, 1, t).is_empty());
        assert_eq!(show(&r.heartbeat(1, 1, t)), ["Q0:1-1"]);
        assert_eq!(show(&r.reply(0, 1, 1, t)), ["1R"]);
        // A heartbeat behind the live path changes nothing.
        let mut r = rec();
        for sn in 0..5 {
            r.live(1, sn, sn, t);
        }
        assert!(r.heartbeat(1, 3, t).is_empty());
        assert!(r.heartbeat(1, 4, t).is_empty());
        assert!(r.heartbeat(1, 4, t).is_empty());
        assert_eq!(r.open_holes(), 0);
    }

    #[test]
    fn a_publisher_is_tracked_from_its_first_chunk() {
        let mut r = rec();
        let t = Instant::now();
        // Heartbeats of a publisher not heard yet are not a hole.
        assert!(r.heartbeat(1, 9, t).is_empty());
        assert_eq!(show(&r.live(1, 10, 10, t)), ["10"]);
        r.forget(&1);
        assert!(r.is_empty());
        assert!(r.heartbeat(1, 20, t).is_empty());
    }

    #[test]
    fn heartbeat_keys_parse() {
        assert_eq!(
            parse_adv_key("wheelvib/t/c/excitation/@adv/pub/1a2b/7/_"),
            Some(("wheelvib/t/c/excitation", "1a2b", 7))
        );
        assert_eq!(parse_adv_key("wheelvib/t/c/excitation"), None);
        assert_eq!(parse_adv_key("a/@adv/pub/zz/x/_"), None);
    }
}
