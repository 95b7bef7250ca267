//! The sinks of a run: building them from the pipeline file, one thread and bounded queue
//! each, and what became of them when the run ends.

use super::*;

pub(super) enum SinkMsg {
    Begin(StreamInfo),
    Out(StreamId, Output),
    End(StreamId, bool),
}

/// Builds the configured sinks into one fan-out (all on the caller's thread).
/// `session` is needed for Zenoh results; `alarms` are the levels the dashboard draws.
pub fn build_sinks(
    cfg: &SinksConfig,
    alarms: &AlarmConfig,
    session: Option<&zenoh::Session>,
) -> Result<FanOut, PipelineError> {
    let mut fan = FanOut::new();
    for (sink, policy) in build_sink_list(cfg, alarms, session)? {
        fan.add(sink, policy);
    }
    Ok(fan)
}

/// Sinks with their failure policies.
pub type SinkList = Vec<(Box<dyn Sink>, OnError)>;

/// The configured sinks, each with its failure policy, in a fixed order (Parquet, `.rrd`
/// file, live viewer, Zenoh results). `alarms` are the run's alarm settings: the Rerun
/// dashboard draws their levels.
pub fn build_sink_list(
    cfg: &SinksConfig,
    alarms: &AlarmConfig,
    session: Option<&zenoh::Session>,
) -> Result<SinkList, PipelineError> {
    let policy = match cfg.on_error {
        OnErrorConfig::Stop => OnError::Stop,
        OnErrorConfig::Drop => OnError::Drop,
    };
    let mut fan: SinkList = Vec::new();
    if let Some(dir) = &cfg.parquet_dir {
        fan.push((
            Box::new(ParquetSink::new(dir, cfg.parquet_options())),
            policy,
        ));
    }
    let rerun_opts = RerunOptions {
        decimate_to_hz: cfg.rerun_hz,
        alarms: *alarms,
        viewer_timeout: std::time::Duration::from_secs_f64(cfg.rerun_timeout_s),
        ..RerunOptions::default()
    };
    if let Some(rrd) = &cfg.rrd {
        fan.push((
            Box::new(RerunSink::to_file(rrd, rerun_opts.clone())?),
            policy,
        ));
    }
    if let Some(url) = &cfg.rerun_connect {
        fan.push((Box::new(RerunSink::connect(url, rerun_opts)?), policy));
    }
    if cfg.zenoh_results {
        let session = session
            .ok_or_else(|| PipelineError::Internal("zenoh results need a session".into()))?;
        fan.push((
            Box::new(ZenohSink::new(
                session.clone(),
                ZenohOptions {
                    cache: Some(cfg.results_cache()),
                    linger: std::time::Duration::from_secs_f64(cfg.zenoh_results_linger_s),
                    ..ZenohOptions::default()
                },
            )),
            policy,
        ));
    }
    Ok(fan)
}

/// What each sink of [`build_sink_list`] writes, in the same order (for messages).
pub fn sink_outputs(cfg: &SinksConfig) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(dir) = &cfg.parquet_dir {
        out.push(format!("Parquet in {}", dir.display()));
    }
    if let Some(rrd) = &cfg.rrd {
        out.push(format!("Rerun recording {}", rrd.display()));
    }
    if let Some(url) = &cfg.rerun_connect {
        out.push(format!("Rerun viewer {url}"));
    }
    if cfg.zenoh_results {
        out.push("Zenoh results".to_string());
    }
    out
}

/// After Ctrl-C or SIGTERM, how long the solver and the sinks get to finish (each wait on
/// a live viewer is then at most 1 s); what is still running after that is left.
pub(super) const SHUTDOWN_GRACE: std::time::Duration = std::time::Duration::from_secs(8);

/// A stage's thread (the solver, a sink) whose end [`join_until`] sees at once.
pub(super) struct StageThread<T> {
    handle: std::thread::JoinHandle<T>,
    /// Disconnected once the thread's work has returned or panicked.
    ended: std::sync::mpsc::Receiver<()>,
}

/// Starts `work` on a thread named `name`.
pub(super) fn spawn_stage<T: Send + 'static>(
    name: String,
    work: impl FnOnce() -> T + Send + 'static,
) -> Result<StageThread<T>, PipelineError> {
    let (ended_tx, ended) = std::sync::mpsc::channel::<()>();
    let handle = std::thread::Builder::new()
        .name(name)
        .spawn(move || {
            // Dropped after `work`, also when it panics.
            let _ended = ended_tx;
            work()
        })
        .map_err(|e| PipelineError::Internal(e.to_string()))?;
    Ok(StageThread { handle, ended })
}

/// Joins `t` as soon as it ends; once the shared `deadline` is set and passes, gives up
/// (`None`: the thread is left running and ends with the process).
pub(super) fn join_until<T>(
    t: StageThread<T>,
    deadline: &std::sync::Mutex<Option<std::time::Instant>>,
) -> Option<std::thread::Result<T>> {
    // A signal may set the deadline while this waits: look every 20 ms.
    while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
        t.ended.recv_timeout(std::time::Duration::from_millis(20))
    {
        let d = deadline.lock().ok().and_then(|d| *d);
        if d.is_some_and(|d| std::time::Instant::now() >= d) {
            return None;
        }
    }
    Some(t.handle.join())
}

/// Messages queued per sink thread (each holds at most one window of responses).
pub(super) const SINK_QUEUE: usize = 64;

/// The solver thread's end of the sink threads: every message goes to every sink.
pub(super) struct SinkTx(Vec<std::sync::mpsc::SyncSender<Arc<SinkMsg>>>);

impl SinkTx {
    /// Blocks while a sink's queue is full (back-pressure); fails when a sink thread has
    /// stopped on an error.
    pub(super) fn send(&self, m: SinkMsg) -> Result<(), PipelineError> {
        let m = Arc::new(m);
        // The other sinks still get the message when one has stopped, so they keep
        // everything up to the end.
        let mut stopped = false;
        for tx in &self.0 {
            stopped |= tx.send(m.clone()).is_err();
        }
        if stopped {
            return Err(PipelineError::Internal("sink stage stopped".into()));
        }
        Ok(())
    }
}

/// Starts one thread per sink. Returns the sender side and the threads' handles.
#[allow(clippy::type_complexity)]
pub(super) fn spawn_sinks(
    sinks: SinkList,
    stop: &Arc<Notify>,
) -> Result<(SinkTx, Vec<StageThread<Result<SinkDone, PipelineError>>>), PipelineError> {
    let mut txs = Vec::new();
    let mut handles = Vec::new();
    for (sink, policy) in sinks {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Arc<SinkMsg>>(SINK_QUEUE);
        let name = format!("wheelvib-sink-{}", sink.name());
        let mut fan = FanOut::new();
        fan.add(sink, policy);
        let stop = stop.clone();
        let h = spawn_stage(name, move || sink_loop(rx, fan, stop))?;
        txs.push(tx);
        handles.push(h);
    }
    Ok((SinkTx(txs), handles))
}

/// An error with its causes, each once.
pub(super) fn one_line(e: &PipelineError) -> String {
    wheelvib_sink::error_chain(e)
}

/// "The other outputs are complete (…)", for messages about a failed or dropped sink.
pub(super) fn outputs_note(complete: &[String]) -> String {
    if complete.is_empty() {
        "no other output was configured".to_string()
    } else {
        format!(
            "the other outputs are complete ({}; a stream cut short is marked incomplete)",
            complete.join(", ")
        )
    }
}

/// Human-readable notes about sinks dropped under `on_error = "drop"`, and the sinks' own
/// notes.
pub fn sink_warnings(report: &wheelvib_sink::SinkReport) -> Vec<String> {
    let mut out: Vec<String> = report
        .dropped
        .iter()
        .map(|d| {
            format!(
                "sink {} failed during {} and was dropped: {}",
                d.sink, d.during, d.error
            )
        })
        .collect();
    out.extend(report.notes.iter().cloned());
    for c in &report.children {
        out.extend(c.notes.iter().cloned());
    }
    out
}

/// The notes of a sink report and of the sinks behind it (a fan-out), each once.
pub fn sink_notes(report: &wheelvib_sink::SinkReport) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for n in report
        .notes
        .iter()
        .chain(report.children.iter().flat_map(|c| c.notes.iter()))
    {
        if !out.contains(n) {
            out.push(n.clone());
        }
    }
    out
}

/// One sink's thread: applies every message to its fan-out of one sink. A sink dropped
/// under `on_error = "drop"` leaves the fan-out empty; the loop keeps draining its queue
/// so the solver never blocks on it.
/// How a sink thread ended without stopping the run.
pub(super) struct SinkDone {
    /// Its sink was dropped under `on_error = "drop"`.
    pub(super) dropped: bool,
    /// Dropped-sink warnings and the sink's own notes.
    pub(super) warnings: Vec<String>,
}

pub(super) fn sink_loop(
    rx: std::sync::mpsc::Receiver<Arc<SinkMsg>>,
    mut fan: FanOut,
    stop: Arc<Notify>,
) -> Result<SinkDone, PipelineError> {
    let r = (|| -> Result<(), PipelineError> {
        for msg in rx.iter() {
            match &*msg {
                SinkMsg::Begin(info) => fan.begin_stream(info)?,
                SinkMsg::Out(id, o) => dispatch(&mut fan, id, o)?,
                SinkMsg::End(id, complete) => fan.end_stream(id, *complete)?,
            }
        }
        Ok(())
    })();
    if r.is_err() {
        // Wake the main task; the solver thread sees the closed channel and stops.
        stop.notify_one();
        // Keep what the other sinks have.
        let _ = fan.finish();
        return Err(r
            .err()
            .unwrap_or_else(|| PipelineError::Internal("sink stopped".into())));
    }
    let report = fan.finish()?;
    Ok(SinkDone {
        dropped: !report.dropped.is_empty(),
        warnings: sink_warnings(&report),
    })
}
