//! `wheelvib record`: a sink-only node. Subscribes to the results other nodes publish
//! (`wheelvib/<trial>/<chair>/response` and `.../alarm`) and writes them to the sinks.
//!
//! Only what travels on Zenoh can be recorded here: the `response` and `alarms` tables and
//! the Rerun dashboard. The `windows` and `exposure` tables stay with the solver node that
//! computed them.

use std::collections::BTreeMap;
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use wheelvib_net::ZenohSettings;
use wheelvib_sink::{Sink, StreamInfo};
use wheelvib_wire::StreamId;
use zenoh::handlers::FifoChannel;

use crate::PipelineError;
use crate::config::SinksConfig;
use crate::runtime::{InputFaults, RunStats, RunSummary, StreamReport, build_sinks};

enum Msg {
    Response(StreamId, Vec<u8>),
    Alarm(Vec<u8>),
}

/// Records results published under `prefix` (e.g. `wheelvib/*/*`) until `shutdown`, or until
/// every stream seen has ended when `exit_on_eos`.
pub async fn record(
    zenoh_cfg: &ZenohSettings,
    prefix: &str,
    sinks: &SinksConfig,
    exit_on_eos: bool,
    stats: Arc<RunStats>,
    shutdown: impl Future<Output = ()> + Send,
    on_ready: impl FnOnce(),
) -> Result<RunSummary, PipelineError> {
    let session = wheelvib_net::open_session(zenoh_cfg).await?;
    // The solver nodes raise the alarms; the dashboard draws the default levels.
    let mut fan = build_sinks(sinks, &wheelvib_exposure::AlarmConfig::default(), None)?;
    let z = |e: zenoh::Error| PipelineError::Zenoh(e.to_string());
    let responses = session
        .declare_subscriber(format!("{prefix}/response"))
        .with(FifoChannel::new(256))
        .await
        .map_err(z)?;
    let alarms = session
        .declare_subscriber(format!("{prefix}/alarm"))
        .with(FifoChannel::new(256))
        .await
        .map_err(z)?;
    on_ready();
    let (tx, rx) = std::sync::mpsc::sync_channel::<Msg>(64);
    let worker_stats = stats.clone();
    let done = Arc::new(tokio::sync::Notify::new());
    let worker_done = done.clone();
    let worker = std::thread::Builder::new()
        .name("wheelvib-record".into())
        .spawn(
            move || -> Result<(Vec<StreamReport>, Vec<String>), PipelineError> {
                let r = (|| -> Result<(Vec<StreamReport>, Vec<String>), PipelineError> {
                    let mut streams: BTreeMap<StreamId, StreamReport> = BTreeMap::new();
                    let mut warnings = Vec::new();
                    for msg in rx.iter() {
                        match msg {
                            Msg::Response(id, bytes) => {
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
                                        if chunk.is_empty() {
                                            rep.complete = true;
                                            fan.end_stream(&id, true)?;
                                            worker_stats
                                                .streams_ended
                                                .fetch_add(1, Ordering::Relaxed);
                                            if exit_on_eos && streams.values().all(|s| s.complete) {
                                                break;
                                            }
                                        } else {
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
                        if !rep.complete {
                            fan.end_stream(id, false)?;
                        }
                    }
                    let report = fan.finish()?;
                    warnings.extend(crate::runtime::sink_warnings(&report));
                    Ok((streams.into_values().collect(), warnings))
                })();
                worker_done.notify_one();
                r
            },
        )
        .map_err(|e| PipelineError::Internal(e.to_string()))?;

    tokio::pin!(shutdown);
    let mut signalled = false;
    loop {
        tokio::select! {
            () = &mut shutdown => {
                wheelvib_sink::shutdown::request();
                signalled = true;
                break;
            }
            () = done.notified() => break,
            s = responses.recv_async() => {
                let Ok(s) = s else { break };
                let key = s.key_expr().as_str().to_string();
                let Some((id, _)) = StreamId::from_key(&key) else { continue };
                if tx.send(Msg::Response(id, s.payload().to_bytes().into_owned())).is_err() { break; }
            }
            s = alarms.recv_async() => {
                let Ok(s) = s else { break };
                if tx.send(Msg::Alarm(s.payload().to_bytes().into_owned())).is_err() { break; }
            }
        }
    }
    drop(responses);
    drop(alarms);
    drop(tx);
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
