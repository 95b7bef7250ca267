//! The runtime of `wheelvib run`.
//!
//! ```text
//!  Zenoh subscriber(s) ──bounded mpsc──▶ solver thread ──┬─bounded channel─▶ Parquet thread
//!  (+ in-process replay publisher)        one Stream-    ├─bounded channel─▶ Rerun thread
//!                                         Processor per  └─bounded channel─▶ Zenoh results
//!                                         stream            (one thread per configured sink)
//! ```
//! Each sink runs on its own thread and gets every message (shared, not copied: `Arc`), so
//! the sinks work in parallel and a new sink never touches the solver. Every hop is
//! bounded: a slow sink fills its channel, which blocks the solver thread, which fills the
//! ingest channel, which blocks Zenoh's receive path, which (with the publisher's blocking
//! congestion control) slows the publisher. Nothing is dropped silently.
//!
//! Shutdown (Ctrl-C, SIGTERM, `exit_on_eos`, or a failed sink): intake stops first (the
//! subscribers are undeclared), the solver thread finishes every open stream (streams
//! without an end-of-stream marker are reported incomplete), then every sink flushes.

use std::collections::BTreeMap;
use std::future::Future;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use tokio::sync::{Notify, mpsc};
use wheelvib_exposure::{Alarm, AlarmConfig, AlarmLevel};
use wheelvib_ingest::{IngestEvent, ReplayOptions};
use wheelvib_model::Model;
use wheelvib_net::OrderConfig;
use wheelvib_sink::{
    FanOut, OnError, ParquetSink, RerunOptions, RerunSink, Sink, StreamInfo, ZenohOptions,
    ZenohSink,
};
use wheelvib_wire::StreamId;

use crate::config::{OnErrorConfig, PipelineFile, SinksConfig, SourceKind};
use crate::simulate::dispatch;
use crate::stage::{DriveConfig, Output, StageConfig, StreamProcessor};
use crate::{PipelineError, load_model};

mod replay;
mod sinks;

pub use replay::default_trial;
use replay::*;
use sinks::*;
pub use sinks::{SinkList, build_sink_list, build_sinks, sink_notes, sink_outputs, sink_warnings};

/// Live counters of a run, for progress bars and status lines.
#[derive(Debug, Default)]
pub struct RunStats {
    /// Samples received from Zenoh.
    pub samples_in: AtomicU64,
    /// Samples solved and handed to the sinks.
    pub samples_solved: AtomicU64,
    /// Alarms raised.
    pub alarms: AtomicU64,
    /// Streams seen.
    pub streams_seen: AtomicU64,
    /// Streams ended.
    pub streams_ended: AtomicU64,
    /// Malformed payloads received (counted, logged, skipped).
    pub malformed: AtomicU64,
    /// For a replay: the recording's sample count (0 when unknown).
    pub expected_samples: AtomicU64,
}

/// How one stream ended.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamReport {
    /// The stream.
    pub id: StreamId,
    /// Samples solved.
    pub samples: u64,
    /// True when its end-of-stream marker arrived.
    pub complete: bool,
    /// What its input alarms say about network faults.
    pub input: InputFaults,
}

/// A stream's network faults, as its `input_recovered`, `input_gap` and (a recorder's)
/// `results_gap` alarms tell them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InputFaults {
    /// `input_recovered` notices: runs of chunks missed live and recovered from the
    /// publisher's cache.
    pub recoveries: u64,
    /// Seconds of data recovered.
    pub recovered_s: f64,
    /// `input_gap` alarms: data lost for good.
    pub gaps: u64,
    /// Seconds of data lost.
    pub lost_s: f64,
    /// A recorder's: response chunks recovered from a solver node's cache.
    pub results_recovered: u64,
    /// A recorder's `results_gap` alarms: results lost for good.
    pub results_gaps: u64,
}

impl InputFaults {
    /// Counts an alarm (only `input_recovered`, `input_gap` and `results_gap` count).
    pub fn count(&mut self, alarm: &Alarm) {
        match alarm.kind.as_str() {
            "input_recovered" => {
                self.recoveries += 1;
                self.recovered_s += alarm.value;
            }
            "input_gap" => {
                self.gaps += 1;
                self.lost_s += alarm.value;
            }
            "results_gap" => self.results_gaps += 1,
            _ => {}
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Per stream.
    pub streams: Vec<StreamReport>,
    /// Alarms raised.
    pub alarms: u64,
    /// Malformed payloads skipped.
    pub malformed: u64,
    /// Warnings from sinks dropped under `on_error = "drop"`, and other notes.
    pub warnings: Vec<String>,
    /// What the live subscription counted per stream: chunks received, duplicates dropped,
    /// chunks reordered or refused, gaps, end markers.
    pub ingest: Vec<(StreamId, wheelvib_net::StreamCounters)>,
}

/// The stage settings of a pipeline (`run` and `simulate` alike).
pub fn stage_config(p: &PipelineFile) -> StageConfig {
    StageConfig {
        window_s: p.solver.window_s,
        initial_state: p.solver.initial_state,
        locations: p.exposure.locations.clone(),
        alarm_locations: p.exposure.alarm_locations.clone(),
        alarms: p.alarms,
        drive: DriveConfig::of_source(&p.source),
        metrics: metrics_config(p),
        segments: crate::stage::SegmentsConfig {
            events: Vec::new(),
            auto: p.segments.auto(),
            segment_m: p.segments.segment_m,
        },
    }
}

/// The axes and occupant of a pipeline (checked when the file was read; a setting that
/// does not resolve falls back to the default here).
fn metrics_config(p: &PipelineFile) -> crate::stage::MetricsConfig {
    let (axes, axes_at) = p.exposure.axes().unwrap_or_default();
    let (occupant, injury_curve) = match p.occupant.as_ref().map(|o| o.resolve()) {
        Some(Ok((o, c))) => (Some(o), Some(c)),
        _ => (None, None),
    };
    crate::stage::MetricsConfig {
        axes,
        axes_at,
        occupant,
        injury_curve,
        // The bank runs only when a sink takes its rows: the Parquet `spectra` table or a
        // Rerun recording (its bar charts).
        spectra: p.exposure.spectra
            && ((p.sinks.parquet_dir.is_some()
                && p.sinks
                    .parquet_tables
                    .contains(wheelvib_sink::parquet::TableName::Spectra))
                || p.sinks.rrd.is_some()
                || p.sinks.rerun_connect.is_some()),
    }
}

/// Runs a pipeline until `shutdown` resolves, every stream ended (`exit_on_eos`, always
/// on for a replay source), or a stage fails.
pub async fn run(
    p: PipelineFile,
    stats: Arc<RunStats>,
    shutdown: impl Future<Output = ()> + Send,
    on_ready: impl FnOnce(&[String]),
) -> Result<RunSummary, PipelineError> {
    let model = Arc::new(load_model(p.model.params.as_deref())?);
    let mut stage = stage_config(&p);
    // Validate a replayed file before anything is written.
    let mut notes = Vec::new();
    let replay = match p.source.kind {
        SourceKind::Replay => {
            let file = p
                .source
                .file
                .clone()
                .ok_or_else(|| PipelineError::Internal("no file".into()))?;
            let trial = match &p.source.trial {
                Some(t) => t.clone(),
                None => default_trial(&file),
            };
            let chair = p.source.chair.clone().unwrap_or_else(|| "0".into());
            let id = StreamId::new(&trial, &chair)?;
            let (source, rows) = prepare_replay(&file, &model, &mut stage, &p, &mut notes)?;
            stats.expected_samples.store(rows, Ordering::Relaxed);
            Some((source, id))
        }
        SourceKind::Live => {
            // Live: the events apply to every stream, from its first sample; an event past a
            // stream's end is cut when it ends.
            if let Some(path) = &p.source.events {
                let events = wheelvib_ingest::read_events(path)?;
                stage.segments.events = events
                    .resolve(wheelvib_ingest::RecordSpan::default())?
                    .segments;
            }
            None
        }
    };
    // Probe the model and stage settings once, so a bad location fails before any I/O.
    StreamProcessor::new(model.clone(), stage.clone())?;

    // Cached results answer recovery queries on Zenoh's receive threads.
    let session = if p.sinks.zenoh_results {
        wheelvib_net::open_bounded_session(&p.zenoh).await?
    } else {
        wheelvib_net::open_session(&p.zenoh).await?
    };
    let sinks = build_sink_list(&p.sinks, &p.alarms, Some(&session))?;
    let exit_on_eos = p.exit_on_eos || replay.is_some();
    let expect_streams = p.expect_streams;

    let (ev_tx, ev_rx) = mpsc::channel::<IngestEvent>(64);
    let order = OrderConfig {
        reorder_window: p.source.reorder_chunks,
        recovery_window: (p.source.recovery_window_s > 0.0)
            .then(|| std::time::Duration::from_secs_f64(p.source.recovery_window_s)),
        recovery_query_timeout: std::time::Duration::from_secs_f64(
            p.source.recovery_query_timeout_s,
        ),
        ..OrderConfig::default()
    };
    let key_exprs = match &replay {
        Some((_, id)) => vec![id.excitation_key()],
        None => p.source.key_exprs.clone(),
    };
    let mut subs = Vec::new();
    for k in &key_exprs {
        subs.push(wheelvib_ingest::subscribe_excitation(&session, k, ev_tx.clone(), order).await?);
    }
    drop(ev_tx);
    on_ready(&key_exprs);

    let stop = Arc::new(Notify::new());
    let stage_columns_only = !sinks.iter().any(|(s, _)| s.reads_response());
    let (sink_tx, sink_threads) = spawn_sinks(sinks, &stop)?;
    let solver_thread = {
        let (stats, stop, model) = (stats.clone(), stop.clone(), model.clone());
        spawn_stage("wheelvib-solver".into(), move || {
            let exit = LoopSettings {
                all_seen_ended: exit_on_eos,
                streams: expect_streams,
                stage_columns_only,
            };
            solve_loop(ev_rx, sink_tx, model, stage, stats, stop, exit)
        })?
    };

    // Cancels the in-process replay (its blocking thread must be done before the runtime
    // shuts down: a replay sleeping towards its next real-time chunk would find it gone).
    let replay_cancel = Arc::new(Notify::new());
    let replay_task = replay.map(|(prepared, id)| {
        let session = session.clone();
        let cancel = replay_cancel.clone();
        let opts = ReplayOptions {
            speed: p.source.speed,
            chunk_rows: p.source.chunk_rows,
            wait_for_subscriber: Some(std::time::Duration::from_secs(30)),
            wait_for_ack: None,
            // In-process: no network between publisher and subscriber, nothing to recover.
            cache: None,
            // The stage has the file's events already.
            events: Vec::new(),
        };
        // On a blocking thread: Zenoh delivers to this process's own subscriber inside
        // `put`, and that delivery blocks while the subscriber's queue is full
        // (back-pressure), which must not stall a runtime worker.
        let handle = tokio::runtime::Handle::current();
        tokio::task::spawn_blocking(move || {
            handle.block_on(async {
                let replay = prepared.publish(&session, &id, opts, |_| {});
                tokio::select! {
                    r = replay => Some(r),
                    () = cancel.notified() => None,
                }
            })
        })
    });

    // Wait for a signal, the end of every stream, a failed stage, or a failed replay.
    let mut warnings = notes;
    let mut replay_task = replay_task;
    let mut replay_error = None;
    let mut signalled = None;
    tokio::pin!(shutdown);
    loop {
        let replay_done = async {
            match replay_task.as_mut() {
                Some(t) => t.await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            () = &mut shutdown, if signalled.is_none() => {
                // Every sink's waits on the outside world are cut short from here on.
                wheelvib_sink::shutdown::request();
                signalled = Some(std::time::Instant::now() + SHUTDOWN_GRACE);
                break;
            }
            () = stop.notified() => break,
            res = replay_done => {
                replay_task = None;
                match res {
                    Ok(Some(Ok(_)) | None) => continue,
                    Ok(Some(Err(e))) => { replay_error = Some(PipelineError::from(e)); break; }
                    Err(e) => { replay_error = Some(PipelineError::Internal(format!("replay task: {e}"))); break; }
                }
            }
        }
    }
    // Stop intake, then let the solver and sink threads drain and flush.
    let mut ingest: BTreeMap<StreamId, wheelvib_net::StreamCounters> = BTreeMap::new();
    for s in &subs {
        ingest.extend(s.stats().per_stream());
    }
    // The chairs' end-of-stream confirmations stay declared until the sinks are done (the
    // Zenoh sink may wait for its recorders): a chair whose link was down at its end still
    // gets its confirmation meanwhile.
    let confirmations: Vec<_> = subs.iter().map(|s| s.confirmations()).collect();
    drop(subs);
    // Every stream ended: the in-process replay has sent its end marker and is only
    // returning; let it, rather than calling a complete replay cut short.
    let all_ended = stats.streams_seen.load(Ordering::Relaxed) > 0
        && stats.streams_ended.load(Ordering::Relaxed)
            >= stats.streams_seen.load(Ordering::Relaxed);
    if let (true, Some(task)) = (all_ended && replay_error.is_none(), replay_task.as_mut()) {
        match tokio::time::timeout(std::time::Duration::from_secs(5), task).await {
            Ok(Ok(Some(Ok(_)))) => replay_task = None,
            Ok(Ok(Some(Err(e)))) => {
                replay_task = None;
                replay_error = Some(PipelineError::from(e));
            }
            _ => {}
        }
    }
    if let Some(task) = replay_task {
        replay_cancel.notify_one();
        // A replay still inside a Zenoh put after this ends with the process.
        let _ = tokio::time::timeout(std::time::Duration::from_secs(5), task).await;
        warnings.push("replay stopped before the end of the recording".to_string());
    }
    // Let the solver and every sink thread finish (so each sink's files are complete),
    // still listening for Ctrl-C / SIGTERM: a signal now cuts the sinks' waits short and
    // starts the grace period after which what still runs is left.
    let deadline = Arc::new(std::sync::Mutex::new(signalled));
    let mut joins = {
        let deadline = deadline.clone();
        tokio::task::spawn_blocking(move || {
            let solver = join_until(solver_thread, &deadline);
            let sinks: Vec<_> = sink_threads
                .into_iter()
                .map(|h| join_until(h, &deadline))
                .collect();
            (solver, sinks)
        })
    };
    let mut listening = signalled.is_none();
    let (solver, sink_results) = loop {
        tokio::select! {
            r = &mut joins => break r.map_err(|e| PipelineError::Internal(e.to_string()))?,
            () = &mut shutdown, if listening => {
                listening = false;
                wheelvib_sink::shutdown::request();
                if let Ok(mut d) = deadline.lock() {
                    *d = Some(std::time::Instant::now() + SHUTDOWN_GRACE);
                }
            }
        }
    };
    drop(confirmations);
    let outputs = sink_outputs(&p.sinks);
    let mut left = Vec::new();
    if solver.is_none() {
        left.push("the solver".to_string());
    }
    let mut sink_warnings = Vec::new();
    let mut dropped_warnings = Vec::new();
    let mut failed = None;
    let mut also_failed = Vec::new();
    let mut complete = Vec::new();
    for (i, r) in sink_results.into_iter().enumerate() {
        let what = outputs
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("sink {i}"));
        match r {
            None => left.push(what),
            Some(Err(_)) => {
                let e = PipelineError::Internal("sink thread panicked".into());
                if failed.is_none() {
                    failed = Some(e);
                } else {
                    also_failed.push(format!("{what}: {e}"));
                }
            }
            Some(Ok(Ok(done))) => {
                if done.dropped {
                    dropped_warnings.extend(done.warnings);
                } else {
                    sink_warnings.extend(done.warnings);
                    complete.push(what);
                }
            }
            Some(Ok(Err(e))) => {
                if failed.is_none() {
                    failed = Some(e);
                } else {
                    also_failed.push(format!("{what}: {}", one_line(&e)));
                }
            }
        }
    }
    if !left.is_empty() {
        return Err(PipelineError::ShutdownTimeout {
            what: left.join(", "),
            grace_s: SHUTDOWN_GRACE.as_secs(),
        });
    }
    if let Some(e) = failed {
        return Err(match e {
            PipelineError::Sink(e) => PipelineError::SinkStopped {
                error: wheelvib_sink::error_chain(&e),
                outputs: if also_failed.is_empty() {
                    outputs_note(&complete)
                } else {
                    let mut note = format!(
                        "the other outputs failed too and were removed ({})",
                        also_failed.join("; ")
                    );
                    if !complete.is_empty() {
                        note = format!("{note}; {}", outputs_note(&complete));
                    }
                    note
                },
            },
            other => other,
        });
    }
    let streams = match solver {
        Some(Ok(r)) => r?,
        _ => return Err(PipelineError::Internal("solver thread panicked".into())),
    };
    if let Some(e) = replay_error {
        return Err(e);
    }
    // A dropped sink's warning says what became of the others.
    let note = outputs_note(&complete);
    warnings.extend(dropped_warnings.into_iter().map(|w| {
        if w.starts_with("sink ") && w.contains(" was dropped: ") {
            format!("{w}; {note}")
        } else {
            w
        }
    }));
    warnings.extend(sink_warnings);
    let _ = session.close().await;
    Ok(RunSummary {
        streams,
        alarms: stats.alarms.load(Ordering::Relaxed),
        malformed: stats.malformed.load(Ordering::Relaxed),
        warnings,
        ingest: ingest.into_iter().collect(),
    })
}

/// How the solver loop runs: when it asks the run to stop, and what each stream computes.
#[derive(Debug, Clone, Copy)]
struct LoopSettings {
    /// Every stream seen so far has ended.
    all_seen_ended: bool,
    /// This many streams have ended (overrides `all_seen_ended`).
    streams: Option<usize>,
    /// No sink reads the response chunks: each stream's solver computes only what the
    /// stage reads ([`StreamProcessor::stage_columns_only`]).
    stage_columns_only: bool,
}

struct StreamSlot {
    proc: StreamProcessor,
    ended: bool,
    /// The sinks have been told about the stream. Deferred to its first output, so an
    /// acceleration stream held for its offsets begins with them known (metadata).
    begun: bool,
    /// Sample interval from the first chunk.
    dt_s: f64,
    /// What the live ingest recovered and lost.
    input: InputFaults,
}

impl StreamSlot {
    /// Tells the sinks about the stream, once.
    fn begin(
        &mut self,
        id: &StreamId,
        params_toml: &str,
        send: &impl Fn(SinkMsg) -> Result<(), PipelineError>,
    ) -> Result<(), PipelineError> {
        if !self.begun {
            send(SinkMsg::Begin(StreamInfo {
                id: id.clone(),
                schema: self.proc.schema(),
                dt_s: self.dt_s,
                params_toml: params_toml.to_string(),
                source: id.excitation_key(),
                metadata: self.proc.input_metadata(),
            }))?;
            self.begun = true;
        }
        Ok(())
    }

    /// Sends outputs of the stream (beginning it first if there are any).
    fn emit(
        &mut self,
        id: &StreamId,
        outs: Vec<Output>,
        params_toml: &str,
        stats: &RunStats,
        send: &impl Fn(SinkMsg) -> Result<(), PipelineError>,
    ) -> Result<(), PipelineError> {
        if outs.is_empty() {
            return Ok(());
        }
        self.begin(id, params_toml, send)?;
        for o in outs {
            count(stats, &o);
            send(SinkMsg::Out(id.clone(), o))?;
        }
        Ok(())
    }
}

fn solve_loop(
    mut rx: mpsc::Receiver<IngestEvent>,
    tx: SinkTx,
    model: Arc<Model>,
    stage: StageConfig,
    stats: Arc<RunStats>,
    stop: Arc<Notify>,
    exit: LoopSettings,
) -> Result<Vec<StreamReport>, PipelineError> {
    let mut streams: BTreeMap<StreamId, StreamSlot> = BTreeMap::new();
    // Events sent with a stream's first chunk (`replay --events`), until it starts.
    let mut stream_events: BTreeMap<StreamId, Vec<wheelvib_exposure::segment::Segment>> =
        BTreeMap::new();
    let params_toml = model.params().to_toml_string()?;
    let send = |m: SinkMsg| tx.send(m);
    let result = (|| -> Result<(), PipelineError> {
        while let Some(ev) = rx.blocking_recv() {
            match ev {
                IngestEvent::Chunk { id, chunk } => {
                    stats
                        .samples_in
                        .fetch_add(chunk.len() as u64, Ordering::Relaxed);
                    if !streams.contains_key(&id) {
                        // The stream's own events replace the pipeline's.
                        let mut st = stage.clone();
                        if let Some(events) = stream_events.remove(&id) {
                            st.segments.events = events;
                        }
                        let mut proc = StreamProcessor::new(model.clone(), st)?;
                        if exit.stage_columns_only {
                            proc.stage_columns_only();
                        }
                        let dt_s = if chunk.t_s.len() >= 2 {
                            chunk.t_s[1] - chunk.t_s[0]
                        } else {
                            f64::NAN
                        };
                        stats.streams_seen.fetch_add(1, Ordering::Relaxed);
                        let slot = StreamSlot {
                            proc,
                            ended: false,
                            begun: false,
                            dt_s,
                            input: InputFaults::default(),
                        };
                        streams.insert(id.clone(), slot);
                    }
                    let Some(slot) = streams.get_mut(&id) else {
                        continue;
                    };
                    if slot.ended {
                        continue;
                    }
                    let outs = slot.proc.push(&chunk)?;
                    slot.emit(&id, outs, &params_toml, &stats, &send)?;
                }
                IngestEvent::Gap { id, alarm } | IngestEvent::Recovered { id, alarm } => {
                    if let Some(slot) = streams.get_mut(&id) {
                        slot.input.count(&alarm);
                        let outs = slot.proc.alarm_in(alarm);
                        slot.emit(&id, outs, &params_toml, &stats, &send)?;
                    }
                }
                IngestEvent::Events { id, events } => {
                    // Only before the stream starts (a recovered first chunk brings them
                    // again).
                    if !streams.contains_key(&id) {
                        stream_events.insert(id, events);
                    }
                }
                IngestEvent::Malformed { .. } => {
                    stats.malformed.fetch_add(1, Ordering::Relaxed);
                }
                IngestEvent::End { id } => {
                    let Some(slot) = streams.get_mut(&id) else {
                        continue;
                    };
                    if slot.ended {
                        continue;
                    }
                    let outs = slot.proc.finish()?;
                    slot.emit(&id, outs, &params_toml, &stats, &send)?;
                    slot.begin(&id, &params_toml, &send)?;
                    slot.ended = true;
                    send(SinkMsg::End(id, true))?;
                    stats.streams_ended.fetch_add(1, Ordering::Relaxed);
                    let ended = streams.values().filter(|s| s.ended).count();
                    let done = match exit.streams {
                        Some(n) => ended >= n,
                        None => exit.all_seen_ended && ended == streams.len(),
                    };
                    if done {
                        stop.notify_one();
                    }
                }
            }
        }
        Ok(())
    })();
    // Intake stopped (or failed): close every open stream so what arrived is kept.
    let mut reports = Vec::new();
    for (id, slot) in streams.iter_mut() {
        if !slot.ended {
            if let Ok(outs) = slot.proc.finish() {
                let _ = slot.emit(id, outs, &params_toml, &stats, &send);
            }
            let _ = slot.begin(id, &params_toml, &send);
            // Say so in the alarms table (and on Zenoh): the stream was cut short.
            let n = slot.proc.samples();
            let alarm = Alarm {
                t_s: slot.proc.last_t_s(),
                kind: "stream_incomplete".into(),
                level: AlarmLevel::Warning,
                value: n as f64,
                threshold: 0.0,
                message: format!(
                    "stream {id} ended without an end-of-stream marker after {n} samples: what arrived is kept"
                ),
            };
            let o = Output::Alarm(alarm);
            count(&stats, &o);
            let _ = send(SinkMsg::Out(id.clone(), o));
            let _ = send(SinkMsg::End(id.clone(), false));
        }
        reports.push(StreamReport {
            id: id.clone(),
            samples: slot.proc.samples(),
            complete: slot.ended,
            input: slot.input,
        });
    }
    if result.is_err() {
        stop.notify_one();
    }
    result.map(|()| reports)
}

fn count(stats: &RunStats, o: &Output) {
    match o {
        Output::Response(c) => {
            stats
                .samples_solved
                .fetch_add(c.len() as u64, Ordering::Relaxed);
        }
        Output::Alarm(_) => {
            stats.alarms.fetch_add(1, Ordering::Relaxed);
        }
        _ => {}
    }
}
