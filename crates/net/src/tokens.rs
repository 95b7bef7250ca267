//! Liveliness tokens seen under some key expressions ([`TokenWatch`]): how a node learns
//! that a peer confirmed the end of a stream (`wheelvib/<trial>/<chair>/recorded`, declared
//! by a recorder once it has a stream's results up to their end).

use std::collections::{HashMap, HashSet};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use zenoh::Wait;

use crate::NetError;

/// The keys of every liveliness token declared under the watched key expressions since
/// each was watched, those declared before it included (history). A key stays seen after
/// its token is undeclared, and after its key expression is no longer watched: a
/// confirmation, once given, holds. One liveliness subscriber per key expression, so that
/// access control can allow exactly the keys a node needs.
#[derive(Default)]
pub struct TokenWatch {
    seen: Arc<(Mutex<HashSet<String>>, Condvar)>,
    subscribers: HashMap<String, zenoh::pubsub::Subscriber<()>>,
}

impl std::fmt::Debug for TokenWatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TokenWatch").finish_non_exhaustive()
    }
}

impl TokenWatch {
    /// Watches nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Also watches the tokens under `key_expr` (from synchronous code; nothing if it is
    /// watched already).
    pub fn watch_wait(&mut self, session: &zenoh::Session, key_expr: &str) -> Result<(), NetError> {
        if self.subscribers.contains_key(key_expr) {
            return Ok(());
        }
        let into = self.seen.clone();
        let subscriber = session
            .liveliness()
            .declare_subscriber(key_expr.to_string())
            .history(true)
            .callback(move |s| {
                if s.kind() == zenoh::sample::SampleKind::Put {
                    let (set, changed) = &*into;
                    set.lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .insert(s.key_expr().as_str().to_string());
                    changed.notify_all();
                }
            })
            .wait()
            .map_err(|source| NetError::Zenoh {
                what: "liveliness subscriber",
                source,
            })?;
        self.subscribers.insert(key_expr.to_string(), subscriber);
        Ok(())
    }

    /// Stops watching `key_expr` (what was seen under it stays seen).
    pub fn unwatch(&mut self, key_expr: &str) {
        self.subscribers.remove(key_expr);
    }

    /// Whether a token on `key` was seen.
    pub fn seen(&self, key: &str) -> bool {
        self.seen
            .0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .contains(key)
    }

    /// Waits until every key `pending` says is still pending (given the keys seen) is
    /// seen, or until `deadline`; `pending` is asked again whenever a token is seen and at
    /// least every `recheck` (for conditions outside the watch). Returns whether nothing is
    /// pending.
    pub fn wait_until(
        &self,
        deadline: Instant,
        recheck: Duration,
        mut pending: impl FnMut(&HashSet<String>) -> bool,
    ) -> bool {
        let (set, changed) = &*self.seen;
        let mut seen = set.lock().unwrap_or_else(PoisonError::into_inner);
        loop {
            if !pending(&seen) {
                return true;
            }
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            seen = changed
                .wait_timeout(seen, (deadline - now).min(recheck))
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A peer session as wheelvib opens them, on loopback.
    fn peer(listen: Option<u16>, connect: Option<u16>) -> zenoh::Session {
        let eps = |p: Option<u16>| {
            p.map(|p| format!("tcp/127.0.0.1:{p}"))
                .into_iter()
                .collect()
        };
        let settings = crate::ZenohSettings {
            listen: eps(listen),
            connect: eps(connect),
            ..crate::ZenohSettings::default()
        };
        zenoh::open(crate::zenoh_config(&settings).unwrap())
            .wait()
            .unwrap()
    }

    /// A token declared before the watch (history) and one after are both seen, and stay
    /// seen once undeclared; a token elsewhere is not.
    #[test]
    fn tokens_before_and_after_the_watch_are_seen_and_stay_seen() {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let node = peer(Some(port), None);
        let recorder = peer(None, Some(port));
        let early = recorder
            .liveliness()
            .declare_token("wheelvib/t/c1/recorded")
            .wait()
            .unwrap();
        let _other = recorder
            .liveliness()
            .declare_token("wheelvib/t/c3/ended")
            .wait()
            .unwrap();
        // The node learns of the recorder's tokens once the two sessions have met; the
        // watch's history then holds the early one.
        let probe = node
            .liveliness()
            .declare_subscriber("wheelvib/t/c1/recorded")
            .history(true)
            .wait()
            .unwrap();
        assert!(
            probe
                .recv_timeout(Duration::from_secs(20))
                .unwrap()
                .is_some()
        );
        let mut watch = TokenWatch::new();
        watch.watch_wait(&node, "wheelvib/*/*/recorded").unwrap();
        let wait_seen = |key: &str| {
            let until = Instant::now() + Duration::from_secs(20);
            let done = watch.wait_until(until, Duration::from_secs(1), |s| !s.contains(key));
            assert!(done, "{key} not seen in 20 s");
        };
        wait_seen("wheelvib/t/c1/recorded");
        let late = recorder
            .liveliness()
            .declare_token("wheelvib/t/c2/recorded")
            .wait()
            .unwrap();
        wait_seen("wheelvib/t/c2/recorded");
        drop((early, late));
        assert!(watch.seen("wheelvib/t/c1/recorded"));
        assert!(watch.seen("wheelvib/t/c2/recorded"));
        assert!(!watch.seen("wheelvib/t/c3/ended"));
    }
}
