//! The process is shutting down (Ctrl-C, SIGTERM): sinks cut their waits short.
//!
//! The runtime calls [`request`] when a signal arrives; from then on a sink waiting on
//! something outside the process (a live viewer that takes no data) waits at most
//! [`SHUTDOWN_WAIT`] instead of its usual timeout, so the run ends within seconds with what
//! the other sinks received complete.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// The longest a sink waits on the outside world once shutdown was requested.
pub const SHUTDOWN_WAIT: Duration = Duration::from_secs(1);

/// Marks the process as shutting down (idempotent).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// True once [`request`] was called.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// `timeout`, or at most [`SHUTDOWN_WAIT`] once shutdown was requested.
pub fn bounded(timeout: Duration) -> Duration {
    if requested() {
        timeout.min(SHUTDOWN_WAIT)
    } else {
        timeout
    }
}
