//! `wheelvib record`: a sink-only node. Subscribes to the results other nodes publish
//! (`wheelvib/<trial>/<chair>/response` and `.../alarm`) and writes them to the sinks.
//!
//! Only what travels on Zenoh can be recorded here: the `response` and `alarms` tables and
//! the Rerun dashboard. The `windows` and `exposure` tables stay with the solver node that
//! computed them.
//!
//! **Nothing is silently missing.** Both keys are read through `wheelvib-net`'s recovering
//! subscriber: samples a solver node's cached publishers (the default) sent while the
//! recorder's link was down are recovered from their caches, in order, before what follows
//! is written. What the caches could no longer give back becomes a `results_gap` alarm in
//! the recorder's alarms table (how many chunks and about how many samples, between which
//! times), and the stream's report counts it, so that `wheelvib record` ends with exit 1
//! unless gaps are allowed.

use std::collections::BTreeMap;
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use wheelvib_exposure::alarm::{Alarm, AlarmLevel};
use wheelvib_net::ZenohSettings;
use wheelvib_net::recovery::{Arrival, RecoverySettings};
use wheelvib_net::subscriber::{Flow, Receiver, SubscribeOptions, subscribe};
use wheelvib_sink::{Sink, StreamInfo};
use wheelvib_wire::StreamId;

use crate::PipelineError;
use crate::config::SinksConfig;
use crate::runtime::{InputFaults, RunStats, RunSummary, StreamReport, build_sinks};

enum Msg {
    Response(StreamId, Vec<u8>, Arrival),
    Alarm(Vec<u8>),
    /// Chunks of a stream's response (or alarm) publisher lost for good.
    Lost(StreamId, &'static str, u64),
}

/// Hands the samples of one key (`response` or `alarm`) to the writer thread.
struct Forward {
    tx: std::sync::mpsc::SyncSender<Msg>,
    kind: &'static str,
}

impl Receiver for Forward {
    fn release(&mut self, sample: &zenoh::sample::Sample, arrival: Arrival) -> Flow {
        let bytes = sample.payload().to_bytes().into_owned();
        let msg = match self.kind {
            "alarm" => Msg::Alarm(bytes),
            _ => {
                let Some((id, _)) = StreamId::from_key(sample.key_expr().as_str()) else {
                    return Flow::Continue;
                };
                Msg::Response(id, bytes, arrival)
            }
        };
        match self.tx.send(msg) {
            Ok(()) => Flow::Continue,
            Err(_) => Flow::Stop,
        }
    }

    fn lost(&mut self, key: &str, chunks: u64) {
        if let Some((id, _)) = StreamId::from_key(key) {
            let _ = self.tx.send(Msg::Lost(id, self.kind, chunks));
        }
    }
}

/// How often the writer looks for streams whose end-of-stream marker is overdue.
const EOS_POLL: std::time::Duration = std::time::Duration::from_millis(200);

/// What the writer knows of a stream's timing, to say where results were lost.
#[derive(Debug, Clone, Copy, Default)]
struct Timing {
    /// Time of the last sample written (s).
    last_t_s: Option<f64>,
    /// Sample period (s).
    dt_s: f64,
    /// Chunks written (with the stream's samples written, the size of a lost chunk).
    chunks: u64,
    /// Response chunks lost before the next one.
    lost_chunks: u64,
}

impl Timing {
    /// The `results_gap` alarm for the chunks lost before the chunk starting at `next_t_s`
    /// (`None`: before the end of the stream), `samples` having been written so far.
    fn gap(&mut self, next_t_s: Option<f64>, samples: u64) -> Option<Alarm> {
        if self.lost_chunks == 0 {
            return None;
        }
        let chunks = std::mem::take(&mut self.lost_chunks);
        let before = self.last_t_s;
        let (samples, span, t_s, value) = match (before, next_t_s) {
            (Some(a), Some(b)) => {
                let n = ((b - a) / self.dt_s).round() as i64 - 1;
                (
                    n.max(0) as u64,
                    format!("between t = {a} s and {b} s"),
                    b,
                    b - a,
                )
            }
            (None, Some(b)) => (
                samples.checked_div(self.chunks).unwrap_or(0) * chunks,
                format!("before t = {b} s"),
                b,
                f64::NAN,
            ),
            (Some(a), None) => (
                samples.checked_div(self.chunks).unwrap_or(0) * chunks,
                format!("after t = {a} s, before the end of the stream"),
                a,
                f64::NAN,
            ),
            (None, None) => (0, "before the end of the stream".into(), 0.0, f64::NAN),
        };
        Some(Alarm {
            t_s,
            kind: "results_gap".into(),
            level: AlarmLevel::Warning,
            value,
            threshold: f64::NAN,
            message: format!(
                "results lost: {chunks} response chunk(s), about {samples} sample(s), {span}; \
                 the solver node's cache no longer held them (or did not answer within the \
                 recovery window)"
            ),
        })
    }
}

/// How [`record`] records.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// Key prefix of the streams (`wheelvib/*/*`: all).
    pub prefix: String,
    /// End once every stream seen has ended (or been closed as incomplete).
    pub exit_on_eos: bool,
    /// Recover what the recorder missed from the publishers' caches (`None`: a plain
    /// subscription, holes are gaps).
    pub recovery: Option<RecoverySettings>,
    /// A stream whose end-of-stream marker has not come this long after its last sample is
    /// closed as incomplete (a `stream_incomplete` alarm): its marker was lost for good.
    pub eos_timeout: std::time::Duration,
}

/// Records results published under `opts.prefix` (e.g. `wheelvib/*/*`) until `shutdown`, or
/// until every stream seen has ended when `opts.exit_on_eos`.
pub async fn record(
    zenoh_cfg: &ZenohSettings,
    opts: &RecordOptions,
    sinks: &SinksConfig,
    stats: Arc<RunStats>,
    shutdown: impl Future<Output = ()> + Send,
    on_ready: impl FnOnce(),
) -> Result<RunSummary, PipelineError> {
    let session = wheelvib_net::open_session(zenoh_cfg).await?;
    // The solver nodes raise the alarms; the dashboard draws the default levels.
    let mut fan = build_sinks(sinks, &wheelvib_exposure::AlarmConfig::default(), None)?;
    let (tx, rx) = std::sync::mpsc::sync_channel::<Msg>(64);
    let exit_on_eos = opts.exit_on_eos;
    let eos_timeout = opts.eos_timeout;
    let prefix = opts.prefix.as_str();
    let opts = SubscribeOptions {
        fifo_capacity: 256,
        recovery: opts.recovery,
    };
    let mut subscriptions = Vec::new();
    for kind in ["response", "alarm"] {
        let forward = Forward {
            tx: tx.clone(),
            kind,
        };
        let key = format!("{prefix}/{kind}");
        subscriptions.push(subscribe(&session, &key, opts, "wheelvib-record-sub", forward).await?);
    }
    drop(tx);
    on_ready();
    let worker_stats = stats.clone();
    // Confirms each stream's end to the node that published it (which keeps its caches
    // until then, `wheelvib/<trial>/<chair>/recorded`), for as long as the recorder runs.
    let confirm = session.clone();
    let done = Arc::new(tokio::sync::Notify::new());
    let worker_done = done.clone();
    let worker = std::thread::Builder::new()
        .name("wheelvib-record".into())
        .spawn(
            move || -> Result<(Vec<StreamReport>, Vec<String>), PipelineError> {
                let r = (|| -> Result<(Vec<StreamReport>, Vec<String>), PipelineError> {
                    let mut streams: BTreeMap<StreamId, StreamReport> = BTreeMap::new();
                    let mut timing: BTreeMap<StreamId, Timing> = BTreeMap::new();
                    let mut last_heard: BTreeMap<StreamId, std::time::Instant> = BTreeMap::new();
                    let mut timed_out = std::collections::BTreeSet::new();
                    let mut warnings = Vec::new();
                    let mut confirmations = Vec::new();
                    loop {
                        // Streams whose end-of-stream marker never came: closed as incomplete.
                        let now = std::time::Instant::now();
                        for (id, rep) in streams.iter_mut() {
                            let silent = last_heard
                                .get(id)
                                .is_some_and(|t| now.duration_since(*t) >= eos_timeout);
                            if rep.complete || timed_out.contains(id) || !silent {
                                continue;
                            }
                            let t = timing.entry(id.clone()).or_default();
                            if let Some(alarm) = t.gap(None, rep.samples) {
                                rep.input.count(&alarm);
                                fan.alarm(id, &alarm)?;
                            }
                            let alarm = Alarm {
                                t_s: t.last_t_s.unwrap_or(0.0),
                                kind: "stream_incomplete".into(),
                                level: AlarmLevel::Warning,
                                value: rep.samples as f64,
                                threshold: eos_timeout.as_secs_f64(),
                                message: format!(
                                    "stream {id}: no end-of-stream marker within {} s of its last chunk: closed as incomplete after {} samples (what arrived is kept)",
                                    eos_timeout.as_secs_f64(),
                                    rep.samples
                                ),
                            };
                            fan.alarm(id, &alarm)?;
                            fan.end_stream(id, false)?;
                            warnings.push(alarm.message.clone());
                            timed_out.insert(id.clone());
                        }
                        if exit_on_eos
                            && !streams.is_empty()
                            && streams
                                .iter()
                                .all(|(id, s)| s.complete || timed_out.contains(id))
                        {
                            break;
                        }
                        let msg = match rx.recv_timeout(EOS_POLL) {
                            Ok(msg) => msg,
                            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
                            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                        };
                        let heard = match &msg {
                            Msg::Response(id, ..) | Msg::Lost(id, ..) => Some(id.clone()),
                            Msg::Alarm(_) => None,
                        };
                        if let Some(id) = heard {
                            if timed_out.contains(&id) {
                                warnings.push(format!(
                                    "{id}: results arrived after the stream was closed as incomplete; not recorded"
                                ));
                                continue;
                            }
                            // When it arrived, not when the wait for it began (up to
                            // EOS_POLL earlier), so a stream gets its whole timeout.
                            last_heard.insert(id, std::time::Instant::now());
                        }
                        match msg {
                            Msg::Lost(id, kind, chunks) => {
                                let Some(rep) = streams.get_mut(&id).filter(|r| !r.complete)
                                else {
                                    warnings.push(format!(
                                        "{chunks} {kind} chunk(s) of {id} lost before its stream began here"
                                    ));
                                    continue;
                                };
                                let t = timing.entry(id.clone()).or_default();
                                if kind == "response" {
                                    t.lost_chunks += chunks;
                                } else {
                                    let alarm = Alarm {
                                        t_s: t.last_t_s.unwrap_or(0.0),
                                        kind: "results_gap".into(),
                                        level: AlarmLevel::Warning,
                                        value: f64::NAN,
                                        threshold: f64::NAN,
                                        message: format!(
                                            "results lost: {chunks} alarm message(s) of this stream; the solver node's cache no longer held them"
                                        ),
                                    };
                                    rep.input.count(&alarm);
                                    fan.alarm(&id, &alarm)?;
                                }
                            }
                            Msg::Response(id, bytes, arrival) => {
                                match wheelvib_wire::decode_response(&bytes) {
                                    Ok(chunk) => {
                                        if !streams.contains_key(&id) {
                                            if chunk.is_empty() {
                                                continue;
                                            }
                                            let t = chunk.t_s();
                                            let dt_s =
                                                if t.len() >= 2 { t[1] - t[0] } else { f64::NAN };
                                            fan.begin_stream(&StreamInfo {
                                                id: id.clone(),
                                                schema: chunk.schema.clone(),
                                                dt_s,
                                                params_toml: String::new(),
                                                source: id.response_key(),
                                                metadata: vec![(
                                                    "wheelvib.drive".into(),
                                                    chunk
                                                        .schema
                                                        .drive
                                                        .clone()
                                                        .unwrap_or_else(|| "road".into()),
                                                )],
                                            })?;
                                            worker_stats
                                                .streams_seen
                                                .fetch_add(1, Ordering::Relaxed);
                                            streams.insert(
                                                id.clone(),
                                                StreamReport {
                                                    id: id.clone(),
                                                    samples: 0,
                                                    complete: false,
                                                    input: InputFaults::default(),
                                                },
                                            );
                                        }
                                        let Some(rep) = streams.get_mut(&id) else {
                                            continue;
                                        };
                                        if rep.complete {
                                            continue;
                                        }
                                        let t = timing.entry(id.clone()).or_default();
                                        let next_t_s = chunk.t_s().first().copied();
                                        if let Some(alarm) = t.gap(next_t_s, rep.samples) {
                                            rep.input.count(&alarm);
                                            fan.alarm(&id, &alarm)?;
                                        }
                                        if arrival == Arrival::Recovered {
                                            rep.input.results_recovered += 1;
                                        }
                                        if chunk.is_empty() {
                                            rep.complete = true;
                                            fan.end_stream(&id, true)?;
                                            use zenoh::Wait;
                                            match confirm
                                                .liveliness()
                                                .declare_token(id.recorded_key())
                                                .wait()
                                            {
                                                Ok(token) => confirmations.push(token),
                                                Err(e) => warnings.push(format!(
                                                    "could not confirm the end of {id}'s results ({}): {e}",
                                                    id.recorded_key()
                                                )),
                                            }
                                            worker_stats
                                                .streams_ended
                                                .fetch_add(1, Ordering::Relaxed);
                                        } else {
                                            let ts = chunk.t_s();
                                            if ts.len() >= 2 {
                                                t.dt_s = ts[1] - ts[0];
                                            }
                                            t.last_t_s = ts.last().copied();
                                            t.chunks += 1;
                                            rep.samples += chunk.len() as u64;
                                            worker_stats
                                                .samples_solved
                                                .fetch_add(chunk.len() as u64, Ordering::Relaxed);
                                            fan.response(&id, &chunk)?;
                                        }
                                    }
                                    Err(e) => {
                                        worker_stats.malformed.fetch_add(1, Ordering::Relaxed);
                                        warnings.push(format!(
                                            "malformed response payload on {}: {e}",
                                            id.response_key()
                                        ));
                                    }
                                }
                            }
                            Msg::Alarm(bytes) => match wheelvib_wire::decode_alarm(&bytes) {
                                Ok((id, alarm))
                                    if streams.get(&id).is_some_and(|s| !s.complete) =>
                                {
                                    worker_stats.alarms.fetch_add(1, Ordering::Relaxed);
                                    if let Some(rep) = streams.get_mut(&id) {
                                        rep.input.count(&alarm);
                                    }
                                    fan.alarm(&id, &alarm)?;
                                }
                                Ok((id, _)) => warnings.push(format!(
                                    "alarm for {id} outside its stream was not recorded"
                                )),
                                Err(e) => {
                                    worker_stats.malformed.fetch_add(1, Ordering::Relaxed);
                                    warnings.push(format!("malformed alarm payload: {e}"));
                                }
                            },
                        }
                    }
                    for (id, rep) in &streams {
                        if !rep.complete && !timed_out.contains(id) {
                            fan.end_stream(id, false)?;
                        }
                    }
                    let report = fan.finish()?;
                    warnings.extend(crate::runtime::sink_warnings(&report));
                    drop(confirmations);
                    Ok((streams.into_values().collect(), warnings))
                })();
                worker_done.notify_one();
                r
            },
        )
        .map_err(|e| PipelineError::Internal(e.to_string()))?;

    tokio::pin!(shutdown);
    let mut signalled = false;
    tokio::select! {
        () = &mut shutdown => {
            wheelvib_sink::shutdown::request();
            signalled = true;
        }
        () = done.notified() => {}
    }
    // No more samples: the writer drains what was handed to it, then finishes.
    drop(subscriptions);
    // Let the writer finish, still listening for Ctrl-C / SIGTERM (which cuts the sinks'
    // waits on a live viewer short).
    let mut join = tokio::task::spawn_blocking(move || worker.join());
    let joined = loop {
        tokio::select! {
            r = &mut join => break r,
            () = &mut shutdown, if !signalled => {
                signalled = true;
                wheelvib_sink::shutdown::request();
            }
        }
    };
    let (streams, warnings) = joined
        .map_err(|e| PipelineError::Internal(e.to_string()))?
        .map_err(|_| PipelineError::Internal("record thread panicked".into()))??;
    let _ = session.close().await;
    Ok(RunSummary {
        streams,
        alarms: stats.alarms.load(Ordering::Relaxed),
        malformed: stats.malformed.load(Ordering::Relaxed),
        warnings,
        ingest: Vec::new(),
    })
}
