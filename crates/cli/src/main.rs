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

fn main() -> std::process::ExitCode {
    tune_malloc();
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
