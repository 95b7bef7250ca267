//! `wheelvib bench`: throughput of the solver alone, the exposure metrics, and the whole
//! pipeline (Zenoh loopback in, solver, exposure, Parquet and Rerun out).

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use serde_json::json;
use wheelvib_pipeline::config::{PipelineFile, SourceConfig, SourceKind};
use wheelvib_pipeline::runtime::RunStats;
use wheelvib_solver::SolverMode;
use wheelvib_wire::StreamId;

use crate::cmd::common::classify;

/// Arguments of `wheelvib bench`.
#[derive(Args, Debug)]
#[command(
    after_help = "Figures depend on the build: use `cargo run --release -- bench`. \
`--json` prints `solver_samples_per_s` (one core, every response column computed, over the \
whole run; `solver_window_median_samples_per_s` and `solver_window_best_samples_per_s` time \
each 1 s window on its own, which a busy neighbour on a shared machine disturbs less) and \
`pipeline_samples_per_s` (Zenoh loopback in, Parquet and Rerun out), plus the details. The pipeline measurement runs a live pipeline (default sinks: Parquet and a .rrd file in a temporary folder) and --streams in-process chairs, each with its own Zenoh session on loopback, publishing a 1 kHz recording read into memory beforehand (the chairs' file parsing is not the pipeline's work) as fast as the pipeline takes it."
)]
pub struct BenchArgs {
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Seconds of 1 kHz signal per solver measurement.
    #[arg(long, default_value_t = 200.0)]
    pub solver_s: f64,
    /// Concurrent streams in the pipeline measurement.
    #[arg(long, default_value_t = 16)]
    pub streams: usize,
    /// Seconds of 1 kHz recording per stream in the pipeline measurement.
    #[arg(long, default_value_t = 60.0)]
    pub stream_s: f64,
    /// Rounds of the pipeline measurement, each a fresh pipeline and fresh chairs: the
    /// figure is the median round, with the range (a busy spell of a shared machine moves
    /// one round, not the median).
    #[arg(long, default_value_t = 3)]
    pub pipeline_rounds: usize,
    /// Skip the end-to-end pipeline measurement.
    #[arg(long)]
    pub no_pipeline: bool,
    /// Skip the archive measurement (`simulate` over many Parquet recordings).
    #[arg(long)]
    pub no_batch: bool,
    /// Recordings in the archive measurement.
    #[arg(long, default_value_t = 8)]
    pub batch_files: usize,
    /// Seconds of 1 kHz recording per file in the archive measurement.
    #[arg(long, default_value_t = 300.0)]
    pub batch_s: f64,
    /// Rounds of the archive measurement's `--jobs 1` and `--jobs 2` runs (alternating, so
    /// that a busy spell of the machine hits both): the figures are the medians, with the
    /// range.
    #[arg(long, default_value_t = 3)]
    pub batch_rounds: usize,
    /// The pipeline measurement also publishes its results over Zenoh (`[sinks]
    /// zenoh_results = true`: every stream's response chunks and alarms through a publisher
    /// with a recovery cache, at the default cache settings), to measure what the
    /// lossless results path costs.
    #[arg(long)]
    pub zenoh_results: bool,
    /// With --tls-ca/--tls-cert/--tls-key, the pipeline measurement runs over mutual TLS
    /// (`tls/127.0.0.1`, the pipeline and every chair presenting that certificate) instead
    /// of plain TCP on loopback, to compare the two (docs/security.md).
    #[command(flatten)]
    pub tls: crate::cmd::common::TlsArgs,
    /// Run the solver kernel of this instruction-set level instead of the best this CPU
    /// has: `avx512`, `avx2` or `portable` (only levels the CPU runs), to compare kernels
    /// on one host. Every figure of the run uses it.
    #[arg(long, value_name = "LEVEL")]
    pub kernel: Option<String>,
    /// Rounds of 1 M samples of the dense C-style reference (timed each on its own; the
    /// figures are the median and the fastest round); as many pairs of a 50 s solver run
    /// and a 250 000-sample reference round follow, for the paired solver / reference
    /// ratio (its median and range).
    #[arg(long, default_value_t = 10)]
    pub reference_rounds: usize,
}

/// The host the figures come from: the CPU's model name (Linux `/proc/cpuinfo`) and the
/// instruction-set features the solver chooses between.
fn host() -> (String, Vec<(&'static str, bool)>) {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    #[cfg(target_arch = "x86_64")]
    let features = vec![
        ("avx512f", std::is_x86_feature_detected!("avx512f")),
        ("avx2", std::is_x86_feature_detected!("avx2")),
        ("fma", std::is_x86_feature_detected!("fma")),
    ];
    #[cfg(not(target_arch = "x86_64"))]
    let features = Vec::new();
    (model, features)
}

/// The dense C-style reference (`wheelvib_solver::reference::DenseReference`, the update of
/// `crates/solver/benches/c_baseline/dense.c`), `rounds` rounds of 1 M samples, each timed:
/// (median, fastest) in samples/s.
fn reference_rates(rounds: usize) -> (f64, f64, &'static str) {
    const PER: u64 = 1_000_000;
    let mut r = wheelvib_solver::reference::DenseReference::new();
    // One round to warm up (caches, frequency).
    std::hint::black_box(r.run(PER));
    let mut rates: Vec<f64> = (0..rounds)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(r.run(PER));
            PER as f64 / t.elapsed().as_secs_f64()
        })
        .collect();
    rates.sort_by(f64::total_cmp);
    let median = rates[rates.len() / 2];
    let best = rates[rates.len() - 1];
    (median, best, r.simd_level())
}

/// 1 s windows of the solver run in a pair ([`paired_ratios`]).
const PAIR_WINDOWS: f64 = 50.0;
/// Samples of the reference round in a pair.
const PAIR_REFERENCE_SAMPLES: u64 = 250_000;

/// The solver against the reference in `rounds` pairs, each a solver run (its per-window
/// median over [`PAIR_WINDOWS`] 1 s windows) right before a reference round of
/// [`PAIR_REFERENCE_SAMPLES`]: both halves of a pair see the same spell of a shared
/// machine, so the pair's ratio holds where a busy neighbour moves both rates. The ratios,
/// sorted.
fn paired_ratios(
    model: &wheelvib_model::Model,
    rounds: usize,
) -> Result<Vec<f64>, wheelvib_solver::SolverError> {
    let mut r = wheelvib_solver::reference::DenseReference::new();
    std::hint::black_box(r.run(PAIR_REFERENCE_SAMPLES));
    let mut ratios = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let solver = wheelvib_solver::throughput(model, PAIR_WINDOWS, SolverMode::Modal)?;
        let t = Instant::now();
        std::hint::black_box(r.run(PAIR_REFERENCE_SAMPLES));
        let reference = PAIR_REFERENCE_SAMPLES as f64 / t.elapsed().as_secs_f64().max(1e-12);
        ratios.push(solver.median_samples_per_s / reference);
    }
    ratios.sort_by(f64::total_cmp);
    Ok(ratios)
}

/// Runs `wheelvib bench`.
pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    if a.streams == 0
        || a.batch_files == 0
        || a.batch_rounds == 0
        || a.batch_s.is_nan()
        || a.batch_s <= 0.0
        || a.stream_s.is_nan()
        || a.stream_s <= 0.0
        || a.solver_s.is_nan()
        || a.solver_s <= 0.0
        || a.reference_rounds == 0
        || a.pipeline_rounds == 0
    {
        return Err(crate::exit::bad_input(
            "--streams, --stream-s, --pipeline-rounds, --solver-s, --batch-files, --batch-s, --batch-rounds and --reference-rounds must be positive",
        ));
    }
    if let Some(k) = &a.kernel {
        wheelvib_solver::force_simd_level(k)
            .map_err(|e| crate::exit::bad_input(format!("--kernel {k}: {e}")))?;
    }
    let (cpu, features) = host();
    let kernel = wheelvib_solver::simd_level();
    let model = wheelvib_pipeline::load_model(None).map_err(classify)?;
    let modal_t = wheelvib_solver::throughput(&model, a.solver_s, SolverMode::Modal)?;
    let modal = modal_t.overall_samples_per_s;
    // The reference right after the solver, so that both see the same spell of the machine.
    let (ref_median, ref_best, ref_build) = reference_rates(a.reference_rounds);
    let paired = paired_ratios(&model, a.reference_rounds)?;
    let paired_median = paired[paired.len() / 2];
    let dense =
        wheelvib_solver::throughput_samples_per_s(&model, a.solver_s.min(5.0), SolverMode::Dense)?;
    // The seat-driven sub-model (a seat-pad accelerometer record drives the occupant).
    let seat_model = model.driven_at("seat")?;
    let seat_t = wheelvib_solver::throughput(&seat_model, a.solver_s, SolverMode::Modal)?;
    let exposure_ns =
        wheelvib_exposure::bench_ns_per_sample((a.solver_s * 1000.0) as usize, 1000.0)?;
    if !a.json {
        let flags: Vec<String> = features
            .iter()
            .map(|(f, on)| format!("{f} {}", if *on { "yes" } else { "no" }))
            .collect();
        println!(
            "host: {cpu} ({}); solver kernel: {kernel}{}",
            flags.join(", "),
            if a.kernel.is_some() {
                " (forced by --kernel)"
            } else {
                ""
            }
        );
        println!(
            "solver (modal, one core, all response columns + window summaries): {:>12.0} samples/s ({:.1} ns/sample)",
            modal,
            1e9 / modal
        );
        println!(
            "  per 1 s window: median {:.0} samples/s ({:.1} ns/sample), best {:.0} ({:.1} ns/sample)",
            modal_t.median_samples_per_s,
            1e9 / modal_t.median_samples_per_s,
            modal_t.best_samples_per_s,
            1e9 / modal_t.best_samples_per_s
        );
        println!(
            "solver driven at the seat (measured seat acceleration in, 7 masses): {:>12.0} samples/s ({:.1} ns/sample; per 1 s window median {:.0}, best {:.0})",
            seat_t.overall_samples_per_s,
            1e9 / seat_t.overall_samples_per_s,
            seat_t.median_samples_per_s,
            seat_t.best_samples_per_s
        );
        println!(
            "solver in dense mode (22x22 state update + every column):           {:>12.0} samples/s ({:.1} ns/sample)",
            dense,
            1e9 / dense
        );
        println!(
            "dense C-style reference (22x22 state update only, as c_baseline/dense.c; {ref_build} loop): median of {} rounds {ref_median:.0} samples/s, fastest {ref_best:.0}",
            a.reference_rounds
        );
        println!(
            "  solver / reference: {:.2}x (per-window median / median round), {:.2}x (fastest / fastest)",
            modal_t.median_samples_per_s / ref_median,
            modal_t.best_samples_per_s / ref_best
        );
        println!(
            "  solver / reference in {} pairs (a solver run, then a reference round): median {paired_median:.2}x, range {:.2}-{:.2}x",
            paired.len(),
            paired[0],
            paired[paired.len() - 1]
        );
        println!(
            "exposure (Wk weighting + every metric, one location):                {:>12.0} samples/s ({exposure_ns:.1} ns/sample)",
            1e9 / exposure_ns
        );
        let _ = std::io::stdout().flush();
    }
    let pipeline = if a.no_pipeline {
        None
    } else {
        let mut rounds = Vec::with_capacity(a.pipeline_rounds);
        for _ in 0..a.pipeline_rounds {
            rounds.push(pipeline_bench(
                a.streams,
                a.stream_s,
                a.zenoh_results,
                &a.tls,
            )?);
        }
        Some(PipelineRounds::new(rounds))
    };
    let latency = if a.no_pipeline {
        None
    } else {
        Some(alarm_latency(20)?)
    };
    let batch = if a.no_batch {
        None
    } else {
        Some(batch_bench(a.batch_files, a.batch_s, a.batch_rounds)?)
    };
    if a.json {
        let out = json!({
            "host": json!({
                "cpu": cpu,
                "features": features.iter().map(|(f, on)| (f.to_string(), json!(on))).collect::<serde_json::Map<_, _>>(),
            }),
            "solver_kernel": kernel,
            "solver_kernel_forced": a.kernel.is_some(),
            "reference_samples_per_s": ref_median,
            "reference_best_samples_per_s": ref_best,
            "reference_build": ref_build,
            "solver_to_reference_median": modal_t.median_samples_per_s / ref_median,
            "solver_to_reference_best": modal_t.best_samples_per_s / ref_best,
            "solver_to_reference_paired_median": paired_median,
            "solver_to_reference_paired": paired,
            "solver_samples_per_s": modal,
            "solver_window_median_samples_per_s": modal_t.median_samples_per_s,
            "solver_window_best_samples_per_s": modal_t.best_samples_per_s,
            "solver_dense_samples_per_s": dense,
            "solver_seat_driven_samples_per_s": seat_t.overall_samples_per_s,
            "solver_seat_driven_window_median_samples_per_s": seat_t.median_samples_per_s,
            "solver_seat_driven_window_best_samples_per_s": seat_t.best_samples_per_s,
            "exposure_ns_per_sample": exposure_ns,
            "pipeline_samples_per_s": pipeline.as_ref().map(|p| p.median().samples_per_s),
            "pipeline": pipeline.as_ref().map(|r| {
                let p = r.median();
                json!({
                    "streams": p.streams, "samples": p.samples, "seconds": p.seconds,
                    "sinks": p.sinks, "transport": p.transport,
                    "cpu_s": p.cpu_s,
                    "samples_per_cpu_s": p.cpu_s.map(|c| p.samples as f64 / c),
                    "rounds": r.rounds.len(),
                    "rounds_samples_per_s": r.rounds.iter().map(|p| p.samples_per_s).collect::<Vec<_>>(),
                })
            }),
            "batch_samples_per_s": batch.as_ref().map(|b| b.jobs[b.jobs.len() - 1].median()),
            "batch": batch.as_ref().map(|b| json!({
                "files": b.files, "samples": b.samples, "input": "parquet (t_s, front_m, rear_m), 1 kHz",
                "one_file_at_a_time_samples_per_s": b.one_at_a_time,
                "one_file_at_a_time_tables": "response,windows,alarms,exposure",
                "tables": "windows,exposure,alarms",
                "rounds": b.rounds,
                "jobs": b.jobs.iter().map(|r| json!({
                    "jobs": r.jobs, "samples_per_s": r.median(), "rounds_samples_per_s": r.rates,
                })).collect::<Vec<_>>(),
            })),
            "alarm_latency_ms": latency.as_ref().map(|l| json!({
                "median": l.median_ms, "max": l.max_ms, "window_s": l.window_s, "trials": l.trials,
            })),
            "build": if cfg!(debug_assertions) { "debug" } else { "release" },
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else if let Some(r) = &pipeline {
        let p = r.median();
        let (lo, hi) = r.range();
        println!(
            "pipeline ({} in, solver, exposure, {} out; {} streams x {} samples): {:>10.0} samples/s (median of {} rounds, {lo:.0}-{hi:.0}; {:.2} s{})",
            p.transport,
            p.sinks.join(" + "),
            p.streams,
            p.samples / p.streams as u64,
            p.samples_per_s,
            r.rounds.len(),
            p.seconds,
            p.cpu_s.map_or(String::new(), |c| format!(
                ", {c:.2} CPU-s: {:.0} samples per CPU-second",
                p.samples as f64 / c
            ))
        );
    }
    if let (false, Some(l)) = (a.json, &latency) {
        println!(
            "alarm latency (window of {} s arrives -> alarm received on Zenoh, {} trials): median {:.2} ms, max {:.2} ms",
            l.window_s, l.trials, l.median_ms, l.max_ms
        );
    }
    if let (false, Some(b)) = (a.json, &batch) {
        println!(
            "archive ({} Parquet files x {} samples, 1 kHz): one file at a time, every table: {:>10.0} samples/s",
            b.files,
            b.samples / b.files as u64,
            b.one_at_a_time
        );
        for r in &b.jobs {
            let (median, lo, hi) = (r.median(), r.min(), r.max());
            println!(
                "  --tables windows,exposure,alarms --jobs {}: {median:>10.0} samples/s (median of {} rounds, {lo:.0}-{hi:.0}; {:.2}x one at a time{})",
                r.jobs,
                r.rates.len(),
                median / b.one_at_a_time,
                if r.jobs > 1 {
                    format!(", {:.2}x --jobs 1", median / b.jobs[0].median())
                } else {
                    String::new()
                }
            );
        }
    }
    if cfg!(debug_assertions) {
        eprintln!(
            "note: this is a debug build; use `cargo run --release -- bench` for representative figures"
        );
    }
    Ok(())
}

/// The pipeline measurement's rounds.
struct PipelineRounds {
    /// Sorted by throughput.
    rounds: Vec<PipelineFigures>,
}

impl PipelineRounds {
    /// `rounds` must not be empty (`--pipeline-rounds` is at least 1).
    fn new(mut rounds: Vec<PipelineFigures>) -> Self {
        rounds.sort_by(|a, b| a.samples_per_s.total_cmp(&b.samples_per_s));
        Self { rounds }
    }

    /// The median round (of an even count, the slower of the middle two).
    fn median(&self) -> &PipelineFigures {
        &self.rounds[self.rounds.len().saturating_sub(1) / 2]
    }

    /// The slowest and fastest rounds' samples/s.
    fn range(&self) -> (f64, f64) {
        let rate = |p: Option<&PipelineFigures>| p.map_or(0.0, |p| p.samples_per_s);
        (rate(self.rounds.first()), rate(self.rounds.last()))
    }
}

/// The process's CPU time so far (user + system, every thread), where the platform says it.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
fn process_cpu_s() -> Option<f64> {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage fills the struct it is given (zeroed, so initialised either way)
    // for RUSAGE_SELF, a valid target; its return value says whether it did.
    let (rc, usage) = unsafe {
        let rc = libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr());
        (rc, usage.assume_init())
    };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    (rc == 0).then(|| secs(usage.ru_utime) + secs(usage.ru_stime))
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn process_cpu_s() -> Option<f64> {
    None
}

struct PipelineFigures {
    /// The whole process's CPU seconds over the same span as `seconds` (the pipeline and
    /// the chairs' publishing), where the platform says it.
    cpu_s: Option<f64>,
    streams: usize,
    samples: u64,
    seconds: f64,
    samples_per_s: f64,
    transport: &'static str,
    /// The sinks, as the figures name them.
    sinks: Vec<&'static str>,
}

fn pipeline_bench(
    streams: usize,
    stream_s: f64,
    zenoh_results: bool,
    tls: &crate::cmd::common::TlsArgs,
) -> anyhow::Result<PipelineFigures> {
    let dir = tempfile::tempdir()?;
    // A synthetic 1 kHz recording: two sines under both tyres.
    let input = dir.path().join("bench.csv");
    {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&input)?);
        writeln!(f, "t_s,front_m,rear_m")?;
        let n = (stream_s * 1000.0) as usize;
        for i in 0..n {
            let t = i as f64 * 1e-3;
            let y = 0.005 * (2.0 * std::f64::consts::PI * 2.0 * t).sin()
                + 0.002 * (2.0 * std::f64::consts::PI * 7.3 * t).sin();
            writeln!(f, "{t},{y},{y}")?;
        }
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let over_tls = tls.tls_ca.is_some();
    let transport = if over_tls {
        "zenoh mutual tls loopback"
    } else {
        "zenoh tcp loopback"
    };
    let endpoint = format!("{}/127.0.0.1:{port}", if over_tls { "tls" } else { "tcp" });
    let mut p =
        PipelineFile::from_toml_str("[source]\nkind = \"live\"\n", "bench").map_err(classify)?;
    p.source = SourceConfig {
        kind: SourceKind::Live,
        ..p.source
    };
    p.zenoh.listen = vec![endpoint.clone()];
    tls.apply(&mut p.zenoh);
    crate::cmd::common::check_zenoh(&p.zenoh)?;
    p.expect_streams = Some(streams);
    p.sinks.parquet_dir = Some(dir.path().join("parquet"));
    p.sinks.rrd = Some(dir.path().join("bench.rrd"));
    p.sinks.zenoh_results = zenoh_results;
    let stats = Arc::new(RunStats::default());
    let rt = crate::cmd::common::runtime()?;
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel::<()>();
    let run = rt.spawn(wheelvib_pipeline::runtime::run(
        p,
        stats.clone(),
        std::future::pending(),
        move |_| {
            let _ = ready_tx.send(());
        },
    ));
    let started = rt.block_on(async {
        ready_rx.await.context("pipeline did not start")?;
        let mut settings = wheelvib_net::ZenohSettings {
            mode: wheelvib_net::ZenohMode::Peer,
            listen: vec![],
            connect: vec![endpoint.clone()],
            multicast_scouting: false,
            ..wheelvib_net::ZenohSettings::default()
        };
        tls.apply(&mut settings);
        // One session per chair, as separate chairs would be.
        let mut sessions = Vec::new();
        for _ in 0..streams {
            sessions.push(wheelvib_net::open_session(&settings).await?);
        }
        // The recording is read and parsed before the clock starts: the chairs are other
        // machines, so their file parsing is not this pipeline's work. Publishing (Arrow IPC
        // encoding and Zenoh puts) still runs here, on the same two cores.
        let mut reader = wheelvib_ingest::open(&input)?;
        reader.set_chunk_rows(1000);
        let chunks: Arc<Vec<wheelvib_wire::ExcitationChunk>> =
            Arc::new(reader.collect::<Result<_, _>>()?);
        let started = (Instant::now(), process_cpu_s());
        let mut tasks = Vec::new();
        for (s, session) in sessions.iter().enumerate() {
            let session = session.clone();
            let chunks = chunks.clone();
            tasks.push(tokio::spawn(async move {
                let id = StreamId::new("bench", &format!("c{s}"))?;
                let opts = wheelvib_ingest::ReplayOptions {
                    speed: wheelvib_ingest::Speed::Max,
                    chunk_rows: 1000,
                    wait_for_subscriber: Some(Duration::from_secs(30)),
                    wait_for_ack: None,
                    cache: None,
                    events: Vec::new(),
                };
                let items = chunks.iter().cloned().map(Ok);
                wheelvib_ingest::replay_chunks(&session, &id, items, opts, |_| {}).await?;
                anyhow::Ok(())
            }));
        }
        for t in tasks {
            t.await??;
        }
        anyhow::Ok((started, sessions))
    })?;
    let summary = rt.block_on(run)?.map_err(classify)?;
    let seconds = started.0.0.elapsed().as_secs_f64();
    let cpu_s = process_cpu_s()
        .zip(started.0.1)
        .map(|(now, then)| now - then);
    let samples = stats.samples_solved.load(Ordering::Relaxed);
    anyhow::ensure!(
        summary.streams.iter().all(|s| s.complete),
        "a bench stream did not complete"
    );
    drop(started.1);
    Ok(PipelineFigures {
        cpu_s,
        streams,
        samples,
        seconds,
        samples_per_s: samples as f64 / seconds,
        transport,
        sinks: if zenoh_results {
            vec!["parquet", "rerun (.rrd)", "zenoh results (cached)"]
        } else {
            vec!["parquet", "rerun (.rrd)"]
        },
    })
}

struct BatchFigures {
    files: usize,
    samples: u64,
    /// Each file on its own with the default outputs (every table, full-rate response).
    one_at_a_time: f64,
    /// Rounds of the runs below.
    rounds: usize,
    /// `--jobs 1` and `--jobs 2` with `--tables windows,exposure,alarms`.
    jobs: Vec<JobsRates>,
}

/// One `--jobs` setting's samples/s, a figure per round.
struct JobsRates {
    jobs: usize,
    rates: Vec<f64>,
}

impl JobsRates {
    fn sorted(&self) -> Vec<f64> {
        let mut r = self.rates.clone();
        r.sort_by(f64::total_cmp);
        r
    }

    /// The median (of an even count, the mean of the middle two).
    fn median(&self) -> f64 {
        let r = self.sorted();
        match r.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => r[n / 2],
            n => 0.5 * (r[n / 2 - 1] + r[n / 2]),
        }
    }

    fn min(&self) -> f64 {
        self.sorted().first().copied().unwrap_or(f64::NAN)
    }

    fn max(&self) -> f64 {
        self.sorted().last().copied().unwrap_or(f64::NAN)
    }
}

/// `simulate` over an archive of Parquet recordings, in this process through the same
/// library calls as the command: each file alone with every table (what `simulate FILE`
/// writes), then all of them with `--tables windows,exposure,alarms` at `--jobs 1` and
/// `--jobs 2`, `rounds` times in turn. Every run is forced (nothing skipped); each writes
/// to a fresh folder that is removed afterwards.
fn batch_bench(files: usize, secs: f64, rounds: usize) -> anyhow::Result<BatchFigures> {
    use std::sync::atomic::AtomicBool;
    use wheelvib_pipeline::batch::{BatchProgress, BatchSettings, Outcome, Recording, run_batch};
    let dir = tempfile::tempdir()?;
    let n = (secs * 1000.0) as usize;
    let mut recs = Vec::new();
    for k in 0..files {
        let path = dir.path().join(format!("bench_c{k}.parquet"));
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let phase = k as f64 * 0.37;
        let front: Vec<f64> = t
            .iter()
            .map(|t| {
                0.005 * (2.0 * std::f64::consts::PI * 2.0 * t + phase).sin()
                    + 0.002 * (2.0 * std::f64::consts::PI * 7.3 * t).sin()
            })
            .collect();
        let rear: Vec<f64> = front.iter().map(|y| 0.9 * y).collect();
        wheelvib_ingest::write_columns(
            &path,
            &[("t_s", &t), ("front_m", &front), ("rear_m", &rear)],
        )?;
        recs.push(Recording {
            path,
            id: StreamId::new("bench", &format!("c{k}"))?,
            start_utc: None,
            map: None,
            events: None,
        });
    }
    let mut p =
        PipelineFile::from_toml_str("[source]\nkind = \"replay\"\nfile = \"bench\"\n", "bench")
            .map_err(classify)?;
    let cancel = AtomicBool::new(false);
    let case = |recs: &[Recording], p: &PipelineFile, jobs: usize, single: bool| {
        let out = dir.path().join("out");
        let mut p = p.clone();
        p.sinks.parquet_dir = Some(out.clone());
        let settings = BatchSettings {
            pipeline: p,
            jobs,
            force: true,
            fail_fast: true,
            validate_first: single,
        };
        let started = Instant::now();
        let reports = run_batch(
            recs,
            &settings,
            &cancel,
            &BatchProgress::default(),
            &|_, _| {},
        )
        .map_err(classify)?;
        let seconds = started.elapsed().as_secs_f64();
        let mut samples = 0;
        for r in reports {
            match r.outcome {
                Outcome::Done(d) => samples += d.samples,
                other => anyhow::bail!("bench recording did not complete: {other:?}"),
            }
        }
        let _ = std::fs::remove_dir_all(&out);
        anyhow::Ok((samples, seconds))
    };
    let (mut samples, mut seconds) = (0, 0.0);
    for r in &recs {
        let (n, s) = case(std::slice::from_ref(r), &p, 1, true)?;
        samples += n;
        seconds += s;
    }
    let one_at_a_time = samples as f64 / seconds;
    p.sinks.parquet_tables = "windows,exposure,alarms"
        .parse()
        .map_err(anyhow::Error::msg)?;
    let mut jobs: Vec<JobsRates> = [1, 2]
        .into_iter()
        .map(|jobs| JobsRates {
            jobs,
            rates: Vec::new(),
        })
        .collect();
    for _ in 0..rounds {
        for r in &mut jobs {
            let (n, s) = case(&recs, &p, r.jobs, false)?;
            r.rates.push(n as f64 / s);
        }
    }
    Ok(BatchFigures {
        files,
        samples,
        one_at_a_time,
        rounds,
        jobs,
    })
}

struct Latency {
    window_s: f64,
    trials: usize,
    median_ms: f64,
    max_ms: f64,
}

/// Time from publishing a window whose last sample crosses the strain warning to receiving
/// the alarm on Zenoh (`wheelvib/<trial>/<chair>/alarm`), through a live pipeline.
fn alarm_latency(trials: usize) -> anyhow::Result<Latency> {
    use zenoh::Wait;
    let dir = tempfile::tempdir()?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let window_s = 0.1;
    let rows = 100;
    let mut p = PipelineFile::from_toml_str(
        "[source]\nkind = \"live\"\n[solver]\nwindow_s = 0.1\n[alarms]\nstrain_warning = 1e-4\nstrain_critical = 0.42\n",
        "latency",
    )
    .map_err(classify)?;
    p.zenoh.listen = vec![endpoint.clone()];
    p.sinks.parquet_dir = Some(dir.path().join("parquet"));
    p.sinks.zenoh_results = true;
    let rt = crate::cmd::common::runtime()?;
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel::<()>();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let stats = Arc::new(RunStats::default());
    let run = rt.spawn(wheelvib_pipeline::runtime::run(
        p,
        stats,
        async move {
            let _ = stop_rx.await;
        },
        move |_| {
            let _ = ready_tx.send(());
        },
    ));
    rt.block_on(ready_rx).context("pipeline did not start")?;
    let settings = wheelvib_net::ZenohSettings {
        mode: wheelvib_net::ZenohMode::Peer,
        listen: vec![],
        connect: vec![endpoint],
        multicast_scouting: false,
        ..wheelvib_net::ZenohSettings::default()
    };
    let session = rt.block_on(wheelvib_net::open_session(&settings))?;
    let z = |e: zenoh::Error| anyhow::anyhow!("zenoh: {e}");
    let alarms = session
        .declare_subscriber("wheelvib/latency/0/alarm")
        .wait()
        .map_err(z)?;
    let publisher = session
        .declare_publisher("wheelvib/latency/0/excitation")
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .map_err(z)?;
    let listener = publisher.matching_listener().wait().map_err(z)?;
    while !publisher.matching_status().wait().map_err(z)?.matching() {
        if listener.recv().is_err() {
            anyhow::bail!("the pipeline's subscriber never matched");
        }
    }
    let mut samples_ms = Vec::new();
    let mut i0 = 0usize;
    let mut level = 0.0;
    for trial in 0..trials + 1 {
        // Three quiet seconds at the current level (the strain decays under the warning's
        // hysteresis and the alarm clears), then a window that starts with a 5 cm step.
        for w in 0..31 {
            let step = w == 30;
            if step {
                level = if level == 0.0 { 0.05 } else { 0.0 };
            }
            let t: Vec<f64> = (0..rows).map(|k| (i0 + k) as f64 * 1e-3).collect();
            i0 += rows;
            let y = vec![level; rows];
            let bytes = wheelvib_wire::encode_excitation(&wheelvib_wire::ExcitationChunk {
                gps: None,
                t_s: t,
                road: wheelvib_wire::Road::FrontRear {
                    front_m: y.clone(),
                    rear_m: y,
                },
            })?;
            if step {
                // Nothing may be pending from the quiet part.
                while let Ok(Some(_)) = alarms.try_recv() {}
            }
            let sent = Instant::now();
            publisher.put(bytes).wait().map_err(z)?;
            if step {
                let s = alarms
                    .recv_timeout(Duration::from_secs(10))
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                anyhow::ensure!(s.is_some(), "no alarm arrived for a 5 cm step");
                if trial > 0 {
                    samples_ms.push(sent.elapsed().as_secs_f64() * 1e3);
                }
            }
        }
    }
    let _ = stop_tx.send(());
    rt.block_on(run)?.map_err(classify)?;
    samples_ms.sort_by(f64::total_cmp);
    let median_ms = samples_ms[samples_ms.len() / 2];
    let max_ms = samples_ms.last().copied().unwrap_or(f64::NAN);
    Ok(Latency {
        window_s,
        trials,
        median_ms,
        max_ms,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// One ratio per pair, sorted, each a finite positive rate ratio.
    #[test]
    fn paired_ratios_are_one_per_pair_and_sorted() {
        let model = wheelvib_pipeline::load_model(None).unwrap();
        let r = paired_ratios(&model, 3).unwrap();
        assert_eq!(r.len(), 3);
        assert!(r.iter().all(|x| x.is_finite() && *x > 0.0), "{r:?}");
        assert!(r.windows(2).all(|w| w[0] <= w[1]), "{r:?}");
    }

    fn round(samples_per_s: f64) -> PipelineFigures {
        PipelineFigures {
            cpu_s: None,
            streams: 1,
            samples: 1,
            seconds: 1.0,
            samples_per_s,
            transport: "zenoh tcp loopback",
            sinks: Vec::new(),
        }
    }

    /// The pipeline figure is the middle round (the slower middle one of an even count).
    #[test]
    fn the_pipeline_figure_is_the_median_round_with_the_range() {
        let r = PipelineRounds::new(vec![round(3.0), round(1.0), round(2.0)]);
        assert_eq!(r.median().samples_per_s, 2.0);
        assert_eq!(r.range(), (1.0, 3.0));
        let r = PipelineRounds::new(vec![round(4.0), round(1.0)]);
        assert_eq!(r.median().samples_per_s, 1.0);
        let r = PipelineRounds::new(vec![round(5.0)]);
        assert_eq!(r.median().samples_per_s, 5.0);
        assert_eq!(r.range(), (5.0, 5.0));
    }

    /// The process's CPU time is read, and grows while this thread computes.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn process_cpu_time_grows_with_work() {
        let start = process_cpu_s().unwrap();
        let mut now = start;
        let mut x = 1_u64;
        for i in 0..u64::MAX {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(i);
            if i % 1_000_000 == 0 {
                now = process_cpu_s().unwrap();
                if now - start > 0.02 {
                    break;
                }
            }
        }
        std::hint::black_box(x);
        assert!(now - start > 0.02, "{start} -> {now}");
    }
}
