//! `wheelvib replay`: publish a recorded file over Zenoh as live excitation.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use wheelvib_ingest::{AccelSummary, RecordingKind, ReplayOptions, Speed, detect_with};
use wheelvib_net::{
    CacheOptions, DEFAULT_LISTEN, ZenohSettings, open_bounded_session, open_session,
};
use wheelvib_pipeline::replay::{
    ChunkSize, ReplayInput, ReplaySummary, prepare_replay, replay_accel_options,
};
use wheelvib_wire::StreamId;

use crate::cmd::common::{TlsArgs, check_zenoh, classify, load_params, progress_bar};
use crate::exit::bad_input;

/// Arguments of `wheelvib replay`.
#[derive(Args, Debug)]
#[command(
    after_help = "The whole file is read and checked before anything is published (a bad file \
exits 2 naming file, row and column, with nothing sent). That pass also encodes every chunk into \
an unnamed temporary spool file in $TMPDIR, gone when the process ends; publishing then only \
copies the spool to Zenoh. If no spool can be made, replay says so and reads the file a second \
time instead. At the end it prints both passes' sample rates. Payload format: docs/wire-format.md.\n\n\
An acceleration recording (t_s, then <mass>_acc_m_s2 or <mass>_acc_g columns, see docs/inputs.md) \
is published as its resampled uniform grid (the median sampling period, or --resample-hz), one \
<mass>_acc_m_s2 column per channel with the values as recorded in m/s² (gravity and bias \
included: the solving pipeline removes the offset). Gaps over 3 periods are not interpolated. \
Mass names are checked against the model (--params, default the paper's).\n\n\
Network faults: the publisher numbers its chunks and keeps the last --cache-s seconds of them \
(at most --cache-mib MiB) in memory, so a subscriber that missed chunks while a router restarted \
or the Wi-Fi dropped gets them back, in order (docs/live-streams.md). --cache-s 0 publishes \
without a cache, as older versions did."
)]
pub struct ReplayArgs {
    /// Recorded file (`.csv` or `.parquet`), validated before anything is published.
    pub input: PathBuf,
    /// Trial name ([A-Za-z0-9_-]).
    #[arg(long)]
    pub trial: String,
    /// Chair name ([A-Za-z0-9_-]).
    #[arg(long)]
    pub chair: String,
    /// Pace: a factor of real time (1 = real time), or 0 / `max` = as fast as the
    /// subscriber takes it (blocking congestion control: nothing is dropped).
    #[arg(long, default_value = "1")]
    pub speed: Speed,
    /// Endpoint to connect to (repeatable) [default: tcp/127.0.0.1:7447 when no --listen].
    #[arg(long)]
    pub connect: Vec<String>,
    /// Endpoint to listen on (repeatable) [default: none].
    #[arg(long)]
    pub listen: Vec<String>,
    /// Seconds of data per published chunk [default: 0.1, or 1 at `--speed max`].
    #[arg(long)]
    pub chunk_s: Option<f64>,
    /// Wait up to this many seconds for a subscriber before publishing (0 = don't wait).
    #[arg(long, default_value_t = 30.0)]
    pub wait_s: f64,
    /// Acceleration recordings: grid rate (Hz) [default: the median sampling rate].
    /// Going down in rate applies a zero-phase anti-aliasing low-pass (docs/inputs.md).
    #[arg(long, value_name = "HZ")]
    pub resample_hz: Option<f64>,
    /// A logger's file: read the recording through this recording map (TOML; docs/inputs.md,
    /// `wheelvib inspect FILE --write-map MAP` writes one).
    #[arg(long, value_name = "FILE")]
    pub map: Option<std::path::PathBuf>,
    /// Acceleration recordings: model parameters whose mass names the columns must use
    /// [default: the paper's model].
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    #[command(flatten)]
    pub tls: TlsArgs,
    /// Seconds of recent data kept for subscribers to recover after a network fault
    /// (0 = no cache: a plain publisher).
    #[arg(long, default_value_t = wheelvib_net::recovery::DEFAULT_CACHE_S)]
    pub cache_s: f64,
    /// At most this many MiB of payload kept in that cache (whichever limit comes first).
    #[arg(long, default_value_t = (wheelvib_net::recovery::DEFAULT_CACHE_BYTES >> 20) as f64)]
    pub cache_mib: f64,
    /// An events file (CSV `start_s,end_s,label` or `start_utc,end_utc,label`, other
    /// columns tags; docs/inputs.md): checked against the recording before anything is
    /// published, then sent with the stream's first chunk, so that the node solving it
    /// (`wheelvib run`) writes their rows to its `segments` table. They replace that
    /// node's own `[source] events` for this stream.
    #[arg(long, value_name = "FILE")]
    pub events: Option<PathBuf>,
}

/// Runs `wheelvib replay`.
pub fn run(args: ReplayArgs) -> anyhow::Result<()> {
    let id = StreamId::new(&args.trial, &args.chair).map_err(bad_input)?;
    let connect = if args.connect.is_empty() && args.listen.is_empty() {
        vec![DEFAULT_LISTEN.to_string()]
    } else {
        args.connect.clone()
    };
    let mut settings = ZenohSettings {
        listen: args.listen.clone(),
        connect,
        ..ZenohSettings::default()
    };
    args.tls.apply(&mut settings);
    check_zenoh(&settings)?;
    if !(args.wait_s.is_finite() && args.wait_s >= 0.0) {
        return Err(bad_input(format!(
            "invalid --wait-s {}: use a number of seconds >= 0",
            args.wait_s
        )));
    }
    if !(args.cache_s.is_finite() && args.cache_s >= 0.0) {
        return Err(bad_input(format!(
            "invalid --cache-s {}: use a number of seconds >= 0 (0 = no cache)",
            args.cache_s
        )));
    }
    if !(args.cache_mib.is_finite() && args.cache_mib > 0.0) {
        return Err(bad_input(format!(
            "invalid --cache-mib {}: use a positive number of MiB",
            args.cache_mib
        )));
    }
    let chunk_s = args
        .chunk_s
        .unwrap_or(if args.speed == Speed::Max { 1.0 } else { 0.1 });
    if !(chunk_s.is_finite() && chunk_s > 0.0) {
        return Err(bad_input(format!(
            "invalid --chunk-s {chunk_s}: use a positive number of seconds"
        )));
    }
    let wait = (args.wait_s > 0.0).then(|| Duration::from_secs_f64(args.wait_s));
    // Read (so validate) the whole file before publishing anything, encoding it once into a
    // temporary spool that the publishing pass then only copies to Zenoh.
    let read_start = std::time::Instant::now();
    let map = wheelvib_pipeline::map_for(args.map.as_deref(), &args.input).map_err(classify)?;
    let (input, template) = match detect_with(&args.input, map.as_deref()).map_err(classify)? {
        RecordingKind::Road => {
            if args.resample_hz.is_some() {
                return Err(bad_input(format!(
                    "{}: --resample-hz applies to acceleration recordings; this is a road recording",
                    args.input.display()
                )));
            }
            (
                ReplayInput::Road,
                "{spinner} reading and checking {pos} samples {per_sec}",
            )
        }
        RecordingKind::Acceleration { .. } => {
            let params = load_params(args.params.as_deref())?;
            let masses = params.mass.iter().map(|m| m.name.clone()).collect();
            (
                ReplayInput::Accel(replay_accel_options(masses, args.resample_hz, map)),
                "{spinner} reading, checking and resampling {pos} samples {per_sec}",
            )
        }
    };
    let read_bar = progress_bar(None, template, false);
    let prepared = prepare_replay(&args.input, input, ChunkSize::Seconds(chunk_s), |n| {
        read_bar.set_position(n)
    });
    read_bar.finish_and_clear();
    let prepared = prepared.map_err(classify)?;
    if let Some(e) = &prepared.reread_because {
        // Not the file's fault: it is validated first and read again to publish.
        eprintln!("wheelvib: note: {e}; validating first, then reading the file again");
    }
    if let Some(note) = prepared.summary.ignored_note() {
        eprintln!("wheelvib: note: {}: {note}", args.input.display());
    }
    if let ReplaySummary::Accel(summary) = &prepared.summary {
        accel_notes(&args, summary);
    }
    // Events are resolved against the recording now: a bad one exits 2 before anything is
    // sent.
    let events = match &args.events {
        Some(path) => {
            let resolved = wheelvib_pipeline::replay::resolve_events(&prepared.summary, path)
                .map_err(classify)?;
            for n in &resolved.notes {
                eprintln!("wheelvib: note: {n}");
            }
            resolved.segments
        }
        None => Vec::new(),
    };
    let read_s = read_start.elapsed().as_secs_f64();
    let (rows, span_s) = prepared.summary.rows_and_span();
    let chunk_rows = prepared.chunk_rows;
    let opts = ReplayOptions {
        speed: args.speed,
        chunk_rows,
        wait_for_subscriber: wait,
        wait_for_ack: wait,
        cache: (args.cache_s > 0.0).then(|| CacheOptions {
            cache_s: args.cache_s,
            max_bytes: (args.cache_mib * 1024.0 * 1024.0) as u64,
            ..CacheOptions::default()
        }),
        events,
    };

    let bar = progress_bar(
        Some(rows),
        "{spinner} {bar:40} {pos}/{len} samples {per_sec} eta {eta}",
        false,
    );
    let rt = crate::cmd::common::runtime()?;
    let stats = rt.block_on(async {
        let session = if opts.cache.is_some() {
            open_bounded_session(&settings).await
        } else {
            open_session(&settings).await
        };
        let session = session.map_err(classify)?;
        let stats = prepared
            .source
            .publish(&session, &id, opts, |n| bar.set_position(n))
            .await;
        // Closing drains Zenoh's transmission queue: the end-of-stream marker goes out.
        let _ = session.close().await;
        stats.map_err(anyhow::Error::new)
    })?;
    bar.finish_and_clear();
    let cache = if stats.cache_chunks > 0 {
        let chunk_bytes = stats.bytes as f64 / stats.chunks.max(1) as f64;
        format!(
            "; recovery cache of {} chunks ({:.1} s of data, {:.1} MiB)",
            stats.cache_chunks,
            stats.cache_chunks as f64 * chunk_rows as f64 * span_s / rows.max(1) as f64,
            stats.cache_chunks.min(stats.chunks) as f64 * chunk_bytes / 1048576.0
        )
    } else {
        String::new()
    };
    eprintln!(
        "read and checked {} samples in {:.3} s ({:.2} M samples/s); replayed {} samples ({:.3} s of data, {} chunks) on {} in {:.3} s ({:.2} M samples/s), then end of stream{cache}",
        rows,
        read_s,
        rows as f64 / read_s.max(1e-9) / 1e6,
        stats.samples,
        span_s,
        stats.chunks,
        id.excitation_key(),
        stats.elapsed_s,
        stats.samples as f64 / stats.elapsed_s.max(1e-9) / 1e6
    );
    Ok(())
}

/// What replay says about an acceleration recording before publishing it.
fn accel_notes(args: &ReplayArgs, summary: &AccelSummary) {
    for f in &summary.findings {
        eprintln!(
            "wheelvib: warning: {}: input_quality: {}: {}",
            args.input.display(),
            f.kind.as_str(),
            f.message
        );
    }
    let channels: Vec<&str> = summary
        .channels
        .iter()
        .map(|c| c.info.column.as_str())
        .collect();
    eprintln!(
        "acceleration recording: {} (published in m/s² as recorded, gravity included); source {:.3} Hz median (jitter r.m.s. {:.3} ms), grid {:.3} Hz: {}{}",
        channels.join(", "),
        summary.source.median_rate_hz,
        summary.source.jitter_rms_s * 1e3,
        1.0 / summary.dt_s,
        summary.resampling,
        if summary.gaps.is_empty() {
            String::new()
        } else {
            format!(
                "; {} gap(s) not interpolated (the first after t = {} s)",
                summary.gaps.len(),
                summary.gaps[0].t_before_s
            )
        }
    );
}
