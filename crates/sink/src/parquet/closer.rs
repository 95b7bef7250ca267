//! Making finished parts durable off the writing thread ([`Closer`]): fsync, rename into
//! place and fsync of the folder, through [`wheelvib_fsio::commit`].

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};

use super::SINK;
use crate::SinkError;

/// A finished part waiting for fsync and rename.
pub(super) struct CloseJob {
    pub(super) file: File,
    pub(super) tmp: PathBuf,
    pub(super) final_path: PathBuf,
    pub(super) dir: PathBuf,
}

#[derive(Default)]
struct CloserState {
    pending: usize,
    done: Vec<Result<PathBuf, SinkError>>,
}

/// Makes finished parts durable off the writing thread: fsync, rename into place, fsync
/// the folder. A stream's end does not stall every other stream's writing for its four
/// fsyncs, and the fsyncs of streams ending together overlap. A part is still only ever
/// visible under its final name once complete on disk. The threads are the process's
/// ([`POOL`]), shared by every sink: a sink only counts its own parts.
pub(super) struct Closer {
    state: Arc<(Mutex<CloserState>, Condvar)>,
}

/// Threads making parts durable (they mostly wait on the disk).
const CLOSER_THREADS: usize = 4;

/// A part handed to the pool, with the state of the closer that counts it.
type Work = (CloseJob, Arc<(Mutex<CloserState>, Condvar)>);

/// The process's closer threads, started with the first sink: an archive run's sinks (one
/// per recording) would otherwise each start and join four threads. `None` when no thread
/// could be started; parts are then made durable on the writing thread.
static POOL: std::sync::LazyLock<Option<std::sync::mpsc::Sender<Work>>> =
    std::sync::LazyLock::new(|| {
        let (tx, rx) = std::sync::mpsc::channel::<Work>();
        let rx = Arc::new(Mutex::new(rx));
        let started = (0..CLOSER_THREADS)
            .filter(|i| {
                let rx = rx.clone();
                std::thread::Builder::new()
                    .name(format!("wheelvib-parquet-close-{i}"))
                    .spawn(move || {
                        loop {
                            let work = match rx.lock() {
                                Ok(guard) => guard.recv(),
                                Err(_) => return,
                            };
                            let Ok((job, state)) = work else { return };
                            let dir = job.dir.clone();
                            let result = Closer::make_durable(job);
                            closing_done(&dir);
                            let (lock, cvar) = &*state;
                            if let Ok(mut st) = lock.lock() {
                                st.pending = st.pending.saturating_sub(1);
                                st.done.push(result);
                            }
                            cvar.notify_all();
                        }
                    })
                    .is_ok()
            })
            .count();
        (started > 0).then_some(tx)
    });

/// Folders in which parts are still being made durable by this process (any sink), with
/// how many: a table must not clean up its folder (removing `.inprogress` files of "a run
/// that died") while one of them is only waiting for its fsync and rename.
static CLOSING: std::sync::LazyLock<(Mutex<BTreeMap<PathBuf, usize>>, Condvar)> =
    std::sync::LazyLock::new(|| (Mutex::new(BTreeMap::new()), Condvar::new()));

/// Counts a part of `dir` handed to a closer thread.
fn closing_started(dir: &Path) {
    if let Ok(mut m) = CLOSING.0.lock() {
        *m.entry(dir.to_path_buf()).or_default() += 1;
    }
}

/// Counts a part of `dir` made durable (or failed).
fn closing_done(dir: &Path) {
    if let Ok(mut m) = CLOSING.0.lock()
        && let Some(n) = m.get_mut(dir)
    {
        *n -= 1;
        if *n == 0 {
            m.remove(dir);
        }
    }
    CLOSING.1.notify_all();
}

/// Waits until no part of `dir` is being made durable by this process.
pub(super) fn wait_until_closed(dir: &Path) {
    let Ok(mut m) = CLOSING.0.lock() else {
        return;
    };
    while m.contains_key(dir) {
        m = match CLOSING.1.wait(m) {
            Ok(g) => g,
            Err(_) => return,
        };
    }
}

impl Closer {
    pub(super) fn new() -> Self {
        Self {
            state: Arc::new((Mutex::new(CloserState::default()), Condvar::new())),
        }
    }

    fn make_durable(job: CloseJob) -> Result<PathBuf, SinkError> {
        // A part that cannot be made durable is removed: complete or absent.
        wheelvib_fsio::commit(job.file, &job.tmp, &job.final_path)
            .map_err(|e| SinkError::io(SINK, e.op, e.path, e.source))?;
        Ok(job.final_path)
    }

    /// Queues a part; without worker threads (spawn failed) it is made durable here.
    pub(super) fn submit(&self, job: CloseJob) -> Result<(), SinkError> {
        let (lock, _) = &*self.state;
        let Some(tx) = POOL.as_ref() else {
            let r = Self::make_durable(job);
            if let Ok(mut st) = lock.lock() {
                st.done.push(r);
            }
            return Ok(());
        };
        if let Ok(mut st) = lock.lock() {
            st.pending += 1;
        }
        closing_started(&job.dir);
        tx.send((job, self.state.clone())).map_err(|e| {
            if let Ok(mut st) = lock.lock() {
                st.pending = st.pending.saturating_sub(1);
            }
            let job = &(e.0).0;
            closing_done(&job.dir);
            SinkError::io(
                SINK,
                "hand over for fsync",
                &job.tmp,
                std::io::Error::other("closer stopped"),
            )
        })
    }

    /// Results so far; with `wait`, after every queued part is done.
    pub(super) fn take(&self, wait: bool) -> Vec<Result<PathBuf, SinkError>> {
        let (lock, cvar) = &*self.state;
        let Ok(mut st) = lock.lock() else {
            return Vec::new();
        };
        while wait && st.pending > 0 {
            st = match cvar.wait(st) {
                Ok(g) => g,
                Err(_) => return Vec::new(),
            };
        }
        std::mem::take(&mut st.done)
    }
}

impl Drop for Closer {
    /// Waits for this closer's parts (as the sink's own threads were once joined): each is
    /// in place, or removed, before the sink is gone.
    fn drop(&mut self) {
        let _ = self.take(true);
    }
}
