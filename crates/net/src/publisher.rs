//! The publisher every wheelvib stream goes out through ([`Publisher`]): plain, or with a
//! recovery cache (zenoh-ext's `AdvancedPublisher`: numbered samples, a bounded cache,
//! heartbeats, a liveliness token; [`crate::recovery`]), always with blocking congestion
//! control, so that a slow subscriber slows the publisher down instead of losing samples.
//! The excitation replay and the results sink use the same one, so a subscriber recovers
//! either stream the same way ([`crate::subscriber`]).

use std::time::Duration;

use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh_ext::AdvancedPublisherBuilderExt;

use crate::{CacheOptions, NetError};

/// A declared publisher: plain, or with a recovery cache.
pub enum Publisher {
    /// No cache: what a subscriber misses is lost.
    Plain(zenoh::pubsub::Publisher<'static>),
    /// With a cache of at most `.1` samples.
    Cached(Box<zenoh_ext::AdvancedPublisher<'static>>, u64),
}

impl std::fmt::Debug for Publisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Publisher::Plain(p) => write!(f, "Publisher::Plain({})", p.key_expr()),
            Publisher::Cached(p, n) => write!(f, "Publisher::Cached({}, {n})", p.key_expr()),
        }
    }
}

fn zerr(what: &'static str) -> impl Fn(zenoh::Error) -> NetError {
    move |source| NetError::Zenoh { what, source }
}

/// The one declaration of both publishers, resolved by `$resolve` (`.await` or `.wait()`).
macro_rules! declare {
    ($session:expr, $key:expr, $cache:expr, |$b:ident| $resolve:expr) => {
        match $cache {
            None => {
                let $b = $session
                    .declare_publisher($key.to_string())
                    .congestion_control(CongestionControl::Block);
                Ok(Publisher::Plain(
                    $resolve.map_err(zerr("publisher declaration"))?,
                ))
            }
            Some((cache, max_samples)) => {
                let max_samples = max_samples.max(1);
                let $b = $session
                    .declare_publisher($key.to_string())
                    .congestion_control(CongestionControl::Block)
                    .cache(
                        zenoh_ext::CacheConfig::default()
                            .max_samples(max_samples)
                            .replies_config(
                                zenoh_ext::RepliesConfig::default()
                                    .congestion_control(CongestionControl::Block),
                            ),
                    )
                    .sample_miss_detection(
                        zenoh_ext::MissDetectionConfig::default().heartbeat(cache.heartbeat),
                    )
                    .publisher_detection();
                let p = $resolve.map_err(zerr("publisher declaration"))?;
                Ok(Publisher::Cached(Box::new(p), max_samples as u64))
            }
        }
    };
}

impl Publisher {
    /// Declares a publisher on `key`; with `cache`, one that keeps its last `max_samples`
    /// samples (at least 1) for subscribers to recover, and announces its last number every
    /// [`CacheOptions::heartbeat`].
    pub async fn declare(
        session: &zenoh::Session,
        key: &str,
        cache: Option<(CacheOptions, usize)>,
    ) -> Result<Self, NetError> {
        declare!(session, key, cache, |b| b.await)
    }

    /// [`Publisher::declare`] from synchronous code (a sink's thread).
    pub fn declare_wait(
        session: &zenoh::Session,
        key: &str,
        cache: Option<(CacheOptions, usize)>,
    ) -> Result<Self, NetError> {
        declare!(session, key, cache, |b| b.wait())
    }

    /// Puts one payload, blocking while the subscribers' queues are full.
    pub fn put(&self, payload: Vec<u8>) -> Result<(), NetError> {
        match self {
            Publisher::Plain(p) => p.put(payload).wait(),
            Publisher::Cached(p, _) => p.put(payload).wait(),
        }
        .map_err(zerr("put"))
    }

    /// The most samples its cache holds (0 without a cache).
    pub fn cache_samples(&self) -> u64 {
        match self {
            Publisher::Plain(_) => 0,
            Publisher::Cached(_, n) => *n,
        }
    }

    /// The key it publishes on.
    pub fn key(&self) -> String {
        match self {
            Publisher::Plain(p) => p.key_expr().to_string(),
            Publisher::Cached(p, _) => p.key_expr().to_string(),
        }
    }

    /// Whether a subscriber matches now (false if Zenoh cannot tell).
    pub fn matching_now(&self) -> bool {
        match self {
            Publisher::Plain(p) => p.matching_status().wait(),
            Publisher::Cached(p, _) => p.matching_status().wait(),
        }
        .is_ok_and(|s| s.matching())
    }

    /// Waits until a subscriber matches, or `timeout` passes (false then).
    pub async fn wait_for_match(&self, timeout: Duration) -> Result<bool, NetError> {
        let (listener, status) = match self {
            Publisher::Plain(p) => (p.matching_listener().await, p.matching_status().await),
            Publisher::Cached(p, _) => (p.matching_listener().await, p.matching_status().await),
        };
        let listener = listener.map_err(zerr("matching listener"))?;
        if status.map_err(zerr("matching status"))?.matching() {
            return Ok(true);
        }
        let wait = async {
            while let Ok(s) = listener.recv_async().await {
                if s.matching() {
                    return true;
                }
            }
            false
        };
        Ok(tokio::time::timeout(timeout, wait).await.unwrap_or(false))
    }

    /// Undeclares it (a cached publisher's cache and token go with it).
    pub fn undeclare(self) -> Result<(), NetError> {
        match self {
            Publisher::Plain(p) => p.undeclare().wait(),
            Publisher::Cached(p, _) => p.undeclare().wait(),
        }
        .map_err(zerr("publisher undeclaration"))
    }
}
