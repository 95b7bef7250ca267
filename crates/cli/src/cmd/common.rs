//! Helpers shared by the subcommands: progress bars, error classification, signals.

use std::io::IsTerminal;
use std::path::Path;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

pub use crate::exit::classify;
use wheelvib_model::Params;

/// A progress bar on stderr, hidden when stderr is not a terminal.
pub struct Progress(ProgressBar);

impl Progress {
    /// A bar counting samples up to `total` (a spinner when 0).
    pub fn samples(total: u64, what: &str) -> Self {
        let bar = progress_bar(
            (total > 0).then_some(total),
            "{msg:>10} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} samples ({per_sec}, eta {eta})",
            false,
        );
        bar.set_message(what.to_string());
        Self(bar)
    }
    /// Sets the total.
    pub fn set_length(&self, n: u64) {
        self.0.set_length(n);
    }
    /// Sets the position.
    pub fn set(&self, n: u64) {
        self.0.set_position(n);
    }
    /// Sets the message.
    pub fn message(&self, m: String) {
        self.0.set_message(m);
    }
    /// Removes the bar.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
    /// Prints a line on stderr without garbling the bar.
    pub fn note(&self, line: &str) {
        self.0.suspend(|| eprintln!("{line}"));
    }
}

/// A progress bar on stderr (10 redraws a second), hidden when `quiet` or when stderr is
/// not a terminal: `len` known, or a spinner. The one bar factory of the subcommands.
pub fn progress_bar(len: Option<u64>, template: &str, quiet: bool) -> ProgressBar {
    let bar = match len {
        Some(n) => ProgressBar::new(n),
        None => ProgressBar::new_spinner(),
    };
    let target = if quiet || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr_with_hz(10)
    };
    bar.set_draw_target(target);
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style);
    }
    bar
}

/// The tokio runtime of a subcommand that runs the pipeline, Zenoh or both: multi-threaded,
/// every driver (I/O, time) enabled.
pub fn runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
}

/// Reads an `[alarms]`-style TOML file (or the defaults).
pub fn load_alarm_config(path: Option<&Path>) -> anyhow::Result<wheelvib_exposure::AlarmConfig> {
    let Some(path) = path else {
        return Ok(wheelvib_exposure::AlarmConfig::default());
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| crate::exit::bad_input(format!("cannot read {}: {e}", path.display())))?;
    toml::from_str(&text)
        .map_err(|e| crate::exit::bad_input(format!("{}: {}", path.display(), e.message())))
}

/// Reads a metrics file (`simulate --metrics`) into `p`: the axis keys of `[exposure]` and
/// `[occupant]`. Values are checked with the pipeline's settings (a bad one exits 2 naming
/// its key); an unknown table or key, or `locations` (flags set those), exits 2 here.
pub fn load_metrics(
    path: &Path,
    p: &mut wheelvib_pipeline::config::PipelineFile,
) -> anyhow::Result<()> {
    let bad = |m: String| crate::exit::bad_input(format!("--metrics {}: {m}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read it: {e}")))?;
    p.apply_metrics_toml(
        &text,
        "set the locations with --locations and --alarm-locations",
    )
    .map_err(bad)
}

/// What a streaming command (`run`, `record`) does on the first Ctrl-C or SIGTERM.
pub const STOP_FLUSHING: &str =
    "stopping: intake stopped, flushing every output (Ctrl-C again to exit at once)";

/// Resolves on Ctrl-C or SIGTERM, saying [`STOP_FLUSHING`]. From then on a second Ctrl-C or
/// SIGTERM exits at once (status 130), leaving files being written as hidden `.inprogress`
/// files, as a kill does.
pub async fn shutdown_signal() {
    shutdown_signal_saying(Some(STOP_FLUSHING)).await;
}

/// [`shutdown_signal`] with the command's own message (`wheelvib: <message>` on stderr; none
/// for `None`): each command says what it does when stopped, once.
pub async fn shutdown_signal_saying(message: Option<&'static str>) {
    let (first_tx, first_rx) = tokio::sync::oneshot::channel::<()>();
    // One listener for the whole run, so a second signal cannot slip in between two.
    tokio::spawn(async move {
        let mut signals = Signals::new();
        signals.next().await;
        if let Some(m) = message {
            eprintln!("wheelvib: {m}");
        }
        let _ = first_tx.send(());
        signals.next().await;
        eprintln!(
            "wheelvib: exiting at once: files being written are left as hidden .inprogress files"
        );
        std::process::exit(130);
    });
    let _ = first_rx.await;
}

/// Ctrl-C (SIGINT) and SIGTERM.
struct Signals {
    #[cfg(unix)]
    int: Option<tokio::signal::unix::Signal>,
    #[cfg(unix)]
    term: Option<tokio::signal::unix::Signal>,
}

impl Signals {
    fn new() -> Self {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{SignalKind, signal};
            Self {
                int: signal(SignalKind::interrupt()).ok(),
                term: signal(SignalKind::terminate()).ok(),
            }
        }
        #[cfg(not(unix))]
        Self {}
    }

    /// The next Ctrl-C or SIGTERM.
    async fn next(&mut self) {
        #[cfg(unix)]
        {
            async fn recv(s: &mut Option<tokio::signal::unix::Signal>) {
                match s {
                    Some(s) => {
                        s.recv().await;
                    }
                    None => std::future::pending::<()>().await,
                }
            }
            tokio::select! {
                () = recv(&mut self.int) => {}
                () = recv(&mut self.term) => {}
            }
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

/// Model parameters from a TOML file, or the paper's values ([`wheelvib_pipeline::load_params`]).
pub fn load_params(path: Option<&Path>) -> anyhow::Result<Params> {
    wheelvib_pipeline::load_params(path).map_err(classify)
}

/// Writes `text` to stdout in one go; a closed pipe (`wheelvib ... | head`) is not an error.
pub fn emit(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// The TLS flags shared by `run`, `replay`, `record`, `router` (and `bench`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct TlsArgs {
    /// CA certificate (PEM) that signs every node's certificate; peers are verified against
    /// it. Needed for tls/ endpoints (overrides [zenoh.tls] root_ca).
    #[arg(
        long,
        value_name = "FILE",
        help_heading = "Security (docs/security.md)"
    )]
    pub tls_ca: Option<std::path::PathBuf>,
    /// This node's certificate (PEM), signed by --tls-ca. Its common name (CN) is the node's
    /// identity for access control. Needed to listen on tls/ and to be accepted by a listener
    /// (mutual TLS); overrides [zenoh.tls] cert.
    #[arg(
        long,
        value_name = "FILE",
        help_heading = "Security (docs/security.md)"
    )]
    pub tls_cert: Option<std::path::PathBuf>,
    /// The private key (PEM) of --tls-cert (overrides [zenoh.tls] key).
    #[arg(
        long,
        value_name = "FILE",
        help_heading = "Security (docs/security.md)"
    )]
    pub tls_key: Option<std::path::PathBuf>,
    /// Allow plaintext tcp/ endpoints on addresses other than loopback: data crosses the
    /// network unencrypted and unauthenticated. Without it such an endpoint exits 2.
    #[arg(long, help_heading = "Security (docs/security.md)")]
    pub allow_plaintext: bool,
}

impl TlsArgs {
    /// Applies the flags over a file's `[zenoh]` settings.
    pub fn apply(&self, z: &mut wheelvib_net::ZenohSettings) {
        if self.tls_ca.is_some() || self.tls_cert.is_some() || self.tls_key.is_some() {
            let tls = z.tls.get_or_insert_with(Default::default);
            if let Some(p) = &self.tls_ca {
                tls.root_ca = Some(p.clone());
            }
            if let Some(p) = &self.tls_cert {
                tls.cert = Some(p.clone());
            }
            if let Some(p) = &self.tls_key {
                tls.key = Some(p.clone());
            }
        }
        z.allow_plaintext |= self.allow_plaintext;
    }
}

/// Checks the Zenoh settings (plaintext rule, certificates, access control) before anything
/// is opened or bound: a refusal exits 2.
pub fn check_zenoh(z: &wheelvib_net::ZenohSettings) -> anyhow::Result<()> {
    wheelvib_net::security::check(z).map_err(crate::exit::bad_input)
}

/// Prints what zenoh refused in this process (TLS handshakes, access control), if anything.
pub fn report_refusals() {
    let r = wheelvib_net::security::refusals();
    if let Some(summary) = r.summary() {
        eprintln!("security: {summary}");
        for (what, n) in &r.details {
            eprintln!("security:   {n} x {what}");
        }
    }
}
