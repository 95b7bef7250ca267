//! A bounded link to a live viewer.
//!
//! Rerun's gRPC client queues messages for a viewer and, when none answers or it stops
//! reading, blocks the caller (and a flush, and the stream's close) without a time limit.
//! [`ViewerLink`] is the recording's sink instead: it hands messages to a forwarding
//! thread through a bounded queue and gives every wait a timeout. When a wait runs out,
//! or the connection is refused or severed, the link fails: it keeps the first cause,
//! drops whatever comes after (counted), and every later flush reports that cause at once.
//! The forwarding thread may stay blocked in Rerun's client; nothing waits for it, and it
//! ends with the process.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossbeam_channel::{RecvTimeoutError, SendTimeoutError, Sender, bounded};
use rerun::external::re_log_types::LogMsg;
use rerun::log::ChunkBatcherConfig;
use rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};

use crate::shutdown;

/// Messages queued between the recording and the forwarding thread.
const QUEUE: usize = 256;

/// Waits are cut into slices this long, so a shutdown request is noticed within one.
const SLICE: Duration = Duration::from_millis(100);

/// Viewers some wait is blocked on right now (URL → since when, and what for).
static WAITING: std::sync::LazyLock<Mutex<BTreeMap<String, (Instant, &'static str)>>> =
    std::sync::LazyLock::new(|| Mutex::new(BTreeMap::new()));

/// A wait on a viewer in progress (for status lines): its URL, what it waits for
/// (`connect`, `send`, `flush`) and for how long so far.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewerWait {
    /// The viewer's URL.
    pub url: String,
    /// What is being waited for.
    pub what: &'static str,
    /// How long so far.
    pub waited: Duration,
}

/// The waits on live viewers in progress in this process.
pub fn viewer_waits() -> Vec<ViewerWait> {
    WAITING.lock().map_or_else(
        |_| Vec::new(),
        |m| {
            m.iter()
                .map(|(url, (since, what))| ViewerWait {
                    url: url.clone(),
                    what,
                    waited: since.elapsed(),
                })
                .collect()
        },
    )
}

/// Registers a wait on `url` for as long as the guard lives.
struct Waiting<'a>(&'a str);

impl<'a> Waiting<'a> {
    fn start(url: &'a str, what: &'static str) -> Self {
        if let Ok(mut m) = WAITING.lock() {
            m.insert(url.to_string(), (Instant::now(), what));
        }
        Self(url)
    }
}

impl Drop for Waiting<'_> {
    fn drop(&mut self) {
        if let Ok(mut m) = WAITING.lock() {
            m.remove(self.0);
        }
    }
}

/// Why [`ViewerLink::send_job`] gave up.
enum Refused {
    /// The queue stayed full for the whole wait.
    Timeout,
    /// The forwarding thread is gone.
    Stopped,
}

enum Job {
    Msg(LogMsg),
    Flush {
        timeout: Duration,
        done: Sender<Result<(), String>>,
    },
}

/// What the link and the sink share: the first failure and what was dropped after it.
#[derive(Default)]
pub(crate) struct LinkState {
    failure: Mutex<Option<String>>,
    dropped: AtomicU64,
}

impl LinkState {
    /// The first failure, if any.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().ok().and_then(|f| f.clone())
    }
    /// Messages dropped after the failure.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
    fn fail(&self, why: String) -> String {
        match self.failure.lock() {
            Ok(mut f) => f.get_or_insert(why).clone(),
            Err(_) => why,
        }
    }
}

/// The recording's sink for a live viewer: Rerun's gRPC client behind a bounded queue.
/// Clones share the queue, the client and the state.
#[derive(Clone)]
pub(crate) struct ViewerLink {
    url: String,
    tx: Sender<Job>,
    grpc: Arc<GrpcSink>,
    state: Arc<LinkState>,
    timeout: Duration,
}

impl ViewerLink {
    /// Starts connecting to `url` in the background (nothing blocks here).
    pub fn start(
        url: &str,
        timeout: Duration,
    ) -> Result<(Self, Arc<LinkState>), rerun::RecordingStreamError> {
        let rerun::external::re_uri::RedapUri::Proxy(uri) = url.parse()? else {
            return Err(rerun::RecordingStreamError::NotAProxyEndpoint);
        };
        let grpc = Arc::new(GrpcSink::new(uri));
        let (tx, rx) = bounded::<Job>(QUEUE);
        let forward = grpc.clone();
        // Detached: if Rerun's client blocks for good, this thread blocks with it, and the
        // link's timeouts report it; the process does not wait for it.
        std::thread::Builder::new()
            .name("wheelvib-rerun-viewer".into())
            .spawn(move || {
                for job in rx {
                    match job {
                        Job::Msg(m) => forward.send(m),
                        Job::Flush { timeout, done } => {
                            let r = forward.flush_blocking(timeout).map_err(|e| e.to_string());
                            let _ = done.send(r);
                        }
                    }
                }
            })
            .map_err(|e| rerun::RecordingStreamError::SpawnThread {
                name: "wheelvib-rerun-viewer".into(),
                err: e,
            })?;
        let state = Arc::new(LinkState::default());
        Ok((
            Self {
                url: url.to_string(),
                tx,
                grpc,
                state: state.clone(),
                timeout,
            },
            state,
        ))
    }

    /// How long a wait may take now: the timeout, or less once shutdown is requested.
    fn wait(&self) -> Duration {
        shutdown::bounded(self.timeout)
    }

    /// Queues `job`, waiting at most [`Self::wait`] (looked at again every 100 ms, so a
    /// shutdown requested meanwhile shortens a wait already under way). A refused job is
    /// dropped.
    fn send_job(&self, mut job: Job) -> Result<(), Refused> {
        let start = Instant::now();
        loop {
            match self.tx.send_timeout(job, SLICE) {
                Ok(()) => return Ok(()),
                Err(SendTimeoutError::Timeout(j)) if start.elapsed() < self.wait() => job = j,
                Err(SendTimeoutError::Timeout(_)) => return Err(Refused::Timeout),
                Err(SendTimeoutError::Disconnected(_)) => return Err(Refused::Stopped),
            }
        }
    }

    /// The connection's own failure (refused endpoint, severed connection), if any.
    fn connection_failure(&self) -> Option<String> {
        match self.grpc.status() {
            GrpcSinkConnectionState::Disconnected(Err(e)) => {
                Some(format!("the connection to the viewer failed ({e})"))
            }
            GrpcSinkConnectionState::Disconnected(Ok(())) => {
                Some("the viewer closed the connection".into())
            }
            _ => None,
        }
    }

    /// Waits until the viewer answers, at most the timeout (less once shutdown is
    /// requested); the failure otherwise.
    pub fn wait_connected(&self) -> Result<(), String> {
        let _w = Waiting::start(&self.url, "connect");
        let start = Instant::now();
        loop {
            if let Some(f) = self.state.failure() {
                return Err(f);
            }
            match self.grpc.status() {
                GrpcSinkConnectionState::Connected => return Ok(()),
                GrpcSinkConnectionState::Disconnected(_) => {
                    let why = self
                        .connection_failure()
                        .unwrap_or_else(|| "the viewer closed the connection".into());
                    return Err(self.state.fail(why));
                }
                GrpcSinkConnectionState::Connecting { .. } => {}
            }
            let limit = self.wait();
            if start.elapsed() >= limit {
                return Err(self.state.fail(format!(
                    "no viewer answered within {:.0} s (start one with `rerun`, version 0.36)",
                    limit.as_secs_f64()
                )));
            }
            // Rerun's client retries every 100 ms; looking at its state as often costs
            // nothing and keeps the wait within a few tens of ms of its limit.
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl LogSink for ViewerLink {
    fn send(&self, msg: LogMsg) {
        if self.state.failure().is_some() {
            self.state.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        if let Some(f) = self.connection_failure() {
            self.state.fail(f);
            self.state.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let msg = match self.tx.try_send(Job::Msg(msg)) {
            Ok(()) => return,
            Err(crossbeam_channel::TrySendError::Full(Job::Msg(m))) => m,
            Err(_) => {
                self.state.fail("the viewer link stopped".into());
                return;
            }
        };
        let _w = Waiting::start(&self.url, "send");
        let start = Instant::now();
        match self.send_job(Job::Msg(msg)) {
            Ok(()) => {}
            Err(Refused::Timeout) => {
                self.state.fail(format!(
                    "the viewer took no data for {:.0} s",
                    start.elapsed().as_secs_f64()
                ));
                self.state.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Err(Refused::Stopped) => {
                self.state.fail("the viewer link stopped".into());
            }
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        if let Some(f) = self.state.failure() {
            return Err(SinkFlushError::failed(f));
        }
        let _w = Waiting::start(&self.url, "flush");
        let start = Instant::now();
        let (done, result) = bounded(1);
        let failed = |why: String| Err(SinkFlushError::failed(self.state.fail(why)));
        let took = || start.elapsed().as_secs_f64();
        let limit = self.wait().min(timeout);
        match self.send_job(Job::Flush {
            timeout: limit,
            done,
        }) {
            Ok(()) => {}
            Err(Refused::Timeout) => {
                return failed(format!("the viewer took no data for {:.0} s", took()));
            }
            Err(Refused::Stopped) => {
                return failed("the viewer link stopped".into());
            }
        }
        loop {
            match result.recv_timeout(SLICE) {
                Ok(Ok(())) => return Ok(()),
                Ok(Err(e)) => {
                    return failed(
                        self.connection_failure()
                            .unwrap_or_else(|| format!("flush: {e}")),
                    );
                }
                // Rerun's own flush gives up at the limit it was given; allow it a moment
                // to say so, and no more than the (possibly shortened) limit now.
                Err(RecvTimeoutError::Timeout)
                    if start.elapsed() < self.wait().min(timeout) + Duration::from_millis(500) => {}
                Err(RecvTimeoutError::Timeout) => {
                    return failed(format!(
                        "the viewer did not take the queued data within {:.0} s",
                        took()
                    ));
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return failed("the viewer link stopped".into());
                }
            }
        }
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        // As Rerun's own gRPC sink: a live view wants data soon.
        ChunkBatcherConfig::LOW_LATENCY
    }
}
