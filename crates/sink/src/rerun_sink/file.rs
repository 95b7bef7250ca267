//! The recording's sink for a `.rrd` file.
//!
//! Rerun's own file sink stops its writer thread at the first write error (a full disk, a
//! file-size limit) while a flush already queued behind it keeps waiting for an answer that
//! never comes: the run hangs. [`FileLink`] writes with Rerun's encoder on a thread of its
//! own that keeps the first error, goes on draining its queue and answers every flush with
//! that error, so the sink fails with the file's path and cause and removes the file.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crossbeam_channel::{Sender, bounded};
use rerun::external::re_log_encoding::{Encoder, EncodingOptions};
use rerun::external::re_log_types::LogMsg;
use rerun::log::ChunkBatcherConfig;
use rerun::sink::{LogSink, SinkFlushError};

/// Messages queued in front of the writer (Rerun's file sink queues as many).
const QUEUE: usize = 1024;

enum Job {
    Msg(LogMsg),
    Flush(Sender<Result<(), String>>),
}

/// The first write error of a [`FileLink`], shared with the sink.
#[derive(Default)]
pub(crate) struct FileState {
    failure: Mutex<Option<String>>,
}

impl FileState {
    /// The first failure, if any.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().ok().and_then(|f| f.clone())
    }
    fn fail(&self, why: String) {
        if let Ok(mut f) = self.failure.lock() {
            f.get_or_insert(why);
        }
    }
}

/// Writes a recording to a file; see the module.
pub(crate) struct FileLink {
    tx: Option<Sender<Job>>,
    writer: Option<std::thread::JoinHandle<()>>,
}

impl FileLink {
    /// Creates `path` and starts its writer.
    pub fn create(path: &Path) -> std::io::Result<(Self, Arc<FileState>)> {
        let file = File::create(path)?;
        let state = Arc::new(FileState::default());
        let (tx, rx) = bounded::<Job>(QUEUE);
        let shared = state.clone();
        let writer = std::thread::Builder::new()
            .name("wheelvib-rrd-writer".into())
            .spawn(move || {
                // The sink's error names the file; the encoder's says what failed.
                let fail = |e: &dyn std::fmt::Display| shared.fail(e.to_string());
                let mut encoder = match Encoder::new_eager(
                    rerun::external::re_build_info::CrateVersion::LOCAL,
                    EncodingOptions::PROTOBUF_COMPRESSED,
                    BufWriter::with_capacity(1 << 20, file),
                ) {
                    Ok(e) => Some(e),
                    Err(e) => {
                        fail(&e);
                        None
                    }
                };
                for job in rx {
                    match job {
                        Job::Msg(m) => {
                            if let Some(enc) = encoder.as_mut()
                                && let Err(e) = enc.append(&m)
                            {
                                fail(&e);
                                encoder = None;
                            }
                        }
                        Job::Flush(done) => {
                            if let Some(enc) = encoder.as_mut()
                                && let Err(e) = enc.flush_blocking()
                            {
                                fail(&e);
                                encoder = None;
                            }
                            let _ = done.send(shared.failure().map_or(Ok(()), Err));
                        }
                    }
                }
                // Every sender is gone: the recording is closed. The footer, then the data
                // out of the buffer.
                if let Some(mut enc) = encoder {
                    if let Err(e) = enc.finish() {
                        fail(&e);
                    } else if let Err(e) = enc.flush_blocking() {
                        fail(&e);
                    }
                }
            })?;
        Ok((
            Self {
                tx: Some(tx),
                writer: Some(writer),
            },
            state,
        ))
    }
}

impl Drop for FileLink {
    /// Ends the file (footer) and waits for the writer: as long as the disk takes.
    fn drop(&mut self) {
        self.tx = None;
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

impl LogSink for FileLink {
    fn send(&self, msg: LogMsg) {
        if let Some(tx) = &self.tx {
            // Blocks while the writer is behind (back-pressure); the writer never stops
            // taking jobs, even after an error.
            let _ = tx.send(Job::Msg(msg));
        }
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        let Some(tx) = &self.tx else {
            return Ok(());
        };
        let (done, result) = bounded(1);
        if tx.send(Job::Flush(done)).is_err() {
            return Err(SinkFlushError::failed("the .rrd writer stopped"));
        }
        match result.recv() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(SinkFlushError::failed(e)),
            Err(_) => Err(SinkFlushError::failed("the .rrd writer stopped")),
        }
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        ChunkBatcherConfig::DEFAULT
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        true
    }
}
