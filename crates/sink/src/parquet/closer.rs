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
/// visible under its final name once complete on disk.
pub(super) struct Closer {
    tx: Option<std::sync::mpsc::Sender<CloseJob>>,
    state: Arc<(Mutex<CloserState>, Condvar)>,
    pub(super) threads: Vec<std::thread::JoinHandle<()>>,
}

/// Threads making parts durable (they mostly wait on the disk).
const CLOSER_THREADS: usize = 4;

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
        let (tx, rx) = std::sync::mpsc::channel::<CloseJob>();
        let rx = Arc::new(Mutex::new(rx));
        let state = Arc::new((Mutex::new(CloserState::default()), Condvar::new()));
        let threads = (0..CLOSER_THREADS)
            .filter_map(|i| {
                let (rx, state) = (rx.clone(), state.clone());
                std::thread::Builder::new()
                    .name(format!("wheelvib-parquet-close-{i}"))
                    .spawn(move || {
                        loop {
                            let job = match rx.lock() {
                                Ok(guard) => guard.recv(),
                                Err(_) => return,
                            };
                            let Ok(job) = job else { return };
                            let dir = job.dir.clone();
                            let result = Self::make_durable(job);
                            closing_done(&dir);
                            let (lock, cvar) = &*state;
                            if let Ok(mut st) = lock.lock() {
                                st.pending = st.pending.saturating_sub(1);
                                st.done.push(result);
                            }
                            cvar.notify_all();
                        }
                    })
                    .ok()
            })
            .collect();
        Self {
            tx: Some(tx),
            state,
            threads,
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
        match (&self.tx, self.threads.is_empty()) {
            (Some(tx), false) => {
                if let Ok(mut st) = lock.lock() {
                    st.pending += 1;
                }
                closing_started(&job.dir);
                tx.send(job).map_err(|e| {
                    if let Ok(mut st) = lock.lock() {
                        st.pending = st.pending.saturating_sub(1);
                    }
                    closing_done(&e.0.dir);
                    SinkError::io(
                        SINK,
                        "hand over for fsync",
                        &e.0.tmp,
                        std::io::Error::other("closer stopped"),
                    )
                })
            }
            _ => {
                let r = Self::make_durable(job);
                if let Ok(mut st) = lock.lock() {
                    st.done.push(r);
                }
                Ok(())
            }
        }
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
    fn drop(&mut self) {
        self.tx = None;
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
