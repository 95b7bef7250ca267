//! `wheelvib`: the command-line front end. Thin: parse flags, call the library crates,
//! print results. Exit codes: 0 success, 2 bad usage or bad input, 1 other failures, 130
//! interrupted (`simulate`).

// The flags' doc comments are their `--help` text, where `<mass>`, `<trial>` are meant
// literally: not HTML for the API docs.
#![allow(rustdoc::invalid_html_tags)]

mod cmd;
mod exit;
mod plot;

use clap::{Parser, Subcommand};

/// Wheelchair-occupant vibration: an 11-mass model solved exactly, streamed over Zenoh,
/// logged to Rerun and Parquet, with ISO 2631-1 / EU 2002/44/EC exposure and strain alarms.
#[derive(Parser, Debug)]
#[command(name = "wheelvib", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a pipeline (default: the bundled replay pipeline, no server needed).
    Run(cmd::run::RunArgs),
    /// Solve one recorded file without Zenoh and write Parquet (and optionally .rrd).
    Simulate(cmd::simulate::SimulateArgs),
    /// Publish a recorded file over Zenoh as live excitation.
    Replay(cmd::replay::ReplayArgs),
    /// Sink-only node: record the results other nodes publish on Zenoh.
    Record(cmd::record::RecordArgs),
    /// A Zenoh router joining nodes on several hosts.
    Router(cmd::router::RouterArgs),
    /// Generate synthetic road-excitation recordings (the bundled datasets are made this way).
    Synth(cmd::synth::SynthArgs),
    /// Eigenvalues, natural frequencies, damping ratios and transmissibility of the model.
    Model(cmd::model::ModelArgs),
    /// Reproduce the paper's analyses with this model, next to the paper's own numbers.
    Paper(cmd::paper::PaperArgs),
    /// Long-term exposure analytics over Parquet outputs: daily A(8), VDV, alarms, trends.
    Exposure(cmd::exposure::ExposureArgs),
    /// The trial review as one self-contained HTML page (metrics, segments, alarms, plots).
    Report(cmd::report::ReportArgs),
    /// Compare cushion parameter sets on the same recording(s) and rank them.
    Cushions(cmd::cushions::CushionsArgs),
    /// What a recording is, without solving it: CSV dialect, column roles, sampling, gravity
    /// and tilt, data-quality findings; writes the recording map that reads it.
    Inspect(cmd::inspect::InspectArgs),
    /// Compare the model's acceleration ratio with a measured curve; optionally fit parameters.
    Validate(cmd::validate::ValidateArgs),
    /// Compare two output folders table by table, stream by stream, within tolerances.
    Diff(cmd::diff::DiffArgs),
    /// Replay recordings through a pipeline and compare the outputs with a baseline.
    ReplayTest(cmd::replay_test::ReplayTestArgs),
    /// Throughput of the solver alone, the exposure metrics and the whole pipeline.
    Bench(cmd::bench::BenchArgs),
    /// An ISO 2631-1 weighting at a sampling rate: the digital filter against ISO 8041-1.
    Weighting(cmd::weighting::WeightingArgs),
}

/// glibc malloc tuning for a streaming process: the pipeline allocates and frees
/// window-sized buffers (hundreds of kB) continuously. By default glibc serves each from a
/// fresh `mmap` and trims freed heap back to the kernel, so every window paid page faults and
/// page zeroing again (measured in docs/performance.md). Keeping blocks up to 32 MiB on
/// the heap and trimming only above 128 MiB of free heap lets them be reused.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
fn tune_malloc() {
    // SAFETY: `mallopt` only adjusts allocator parameters; it is called once, first thing
    // in `main`, before any other thread exists. A refused value (returns 0) leaves the
    // default, which is only slower.
    unsafe {
        let _ = libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        let _ = libc::mallopt(libc::M_TRIM_THRESHOLD, 128 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn tune_malloc() {}

/// The process's tracing subscriber, installed once here (libraries never install one or
/// print): the libraries' warnings (target `wheelvib`, one `wheelvib: …` line each on
/// stderr), the Zenoh layer's refusal log (TLS handshakes and access-control denials zenoh
/// reports only through `tracing`, one line per kind, counted for the exit summary), and
/// zenoh's own log on stderr when `RUST_LOG` is set.
fn install_logging() {
    use tracing_subscriber::Layer as _;
    use tracing_subscriber::layer::SubscriberExt as _;
    let refusals = wheelvib_net::security::refusal_layer(|line| eprintln!("wheelvib: {line}"));
    let warnings = WarningLine.with_filter(tracing_subscriber::filter::filter_fn(|m| {
        m.target() == "wheelvib" && *m.level() <= tracing::Level::WARN
    }));
    let env = std::env::var_os("RUST_LOG").is_some().then(|| {
        tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_filter(tracing_subscriber::EnvFilter::from_default_env())
    });
    let subscriber = tracing_subscriber::registry()
        .with(refusals)
        .with(warnings)
        .with(env);
    let _ = tracing::subscriber::set_global_default(subscriber);
}

/// Prints a library's warning event as `wheelvib: <message>` on stderr.
struct WarningLine;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for WarningLine {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        struct Message(String);
        impl tracing::field::Visit for Message {
            fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
                if field.name() == "message" {
                    self.0 = format!("{value:?}");
                }
            }
        }
        let mut m = Message(String::new());
        event.record(&mut m);
        eprintln!("wheelvib: {}", m.0);
    }
}

fn main() -> std::process::ExitCode {
    tune_malloc();
    install_logging();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => cmd::run::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Replay(a) => cmd::replay::run(a),
        Command::Record(a) => cmd::record::run(a),
        Command::Router(a) => cmd::router::run(a),
        Command::Synth(a) => cmd::synth::run(a),
        Command::Model(a) => cmd::model::run(a),
        Command::Paper(a) => cmd::paper::run(a),
        Command::Exposure(a) => cmd::exposure::run(a),
        Command::Report(a) => cmd::report::run(a),
        Command::Cushions(a) => cmd::cushions::run(a),
        Command::Inspect(a) => cmd::inspect::run(a),
        Command::Validate(a) => cmd::validate::run(a),
        Command::Diff(a) => cmd::diff::run(a),
        Command::ReplayTest(a) => cmd::replay_test::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Weighting(a) => cmd::weighting::run(a),
    };
    exit::report(result)
}
