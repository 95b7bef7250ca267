//! `wheelvib router`: a Zenoh router that joins nodes on several hosts.

use std::path::PathBuf;

use clap::Args;
use wheelvib_net::ZenohSettings;
use wheelvib_pipeline::config::RouterFile;

use crate::cmd::common::{TlsArgs, check_zenoh, classify, report_refusals, shutdown_signal_saying};

/// Arguments of `wheelvib router`.
#[derive(Args, Debug)]
#[command(
    after_help = "Since zenoh 1.9 peers do not relay for each other: on several hosts, run one \
router and point every node at it with --connect. zenohd 1.10 works as well.\n\n\
Beyond one machine, listen on tls/0.0.0.0:7447 with --tls-ca/--tls-cert/--tls-key: every node \
must then present a certificate signed by the same CA (mutual TLS). A ROUTER.toml file holds a \
[zenoh] table as in pipeline files: listen, [zenoh.tls], allow_plaintext and \
[zenoh.access_control] (which certificate common name may put or subscribe on which keys). \
Refused connections and messages are printed as they happen and counted at exit. \
See docs/security.md."
)]
pub struct RouterArgs {
    /// Router file (TOML with a [zenoh] table: listen, [zenoh.tls], access_control).
    pub config: Option<PathBuf>,
    /// Endpoint to listen on (repeatable; replaces the file's list), e.g. tls/0.0.0.0:7447.
    #[arg(long)]
    pub listen: Vec<String>,
    #[command(flatten)]
    pub tls: TlsArgs,
}

/// Runs `wheelvib router` until Ctrl-C / SIGTERM.
pub fn run(a: RouterArgs) -> anyhow::Result<()> {
    let mut settings = match &a.config {
        Some(path) => RouterFile::load(path).map_err(classify)?.zenoh,
        None => ZenohSettings {
            listen: Vec::new(),
            ..ZenohSettings::default()
        },
    };
    settings.mode = wheelvib_net::ZenohMode::Router;
    if !a.listen.is_empty() {
        settings.listen = a.listen.clone();
    }
    if settings.listen.is_empty() {
        return Err(crate::exit::bad_input(
            "give --listen ENDPOINT (e.g. tls/0.0.0.0:7447) or a router file with [zenoh] listen",
        ));
    }
    a.tls.apply(&mut settings);
    check_zenoh(&settings)?;
    let rt = crate::cmd::common::runtime()?;
    let listen = settings.listen.join(", ");
    let acl = settings
        .access_control
        .as_ref()
        .is_some_and(|acl| acl.enabled);
    let result = rt
        .block_on(wheelvib_net::router::router_with(
            &settings,
            shutdown_signal_saying(Some(
                "stopping the router: its sessions close (Ctrl-C again to exit at once)",
            )),
            || {
                eprintln!(
                    "zenoh router listening on {listen}{}",
                    if acl { " (access control on)" } else { "" }
                );
            },
        ))
        .map_err(classify);
    report_refusals();
    result
}
