//! `wheelvib router`: a Zenoh router that joins nodes on several hosts.

use clap::Args;

use crate::cmd::common::{pipeline_error, shutdown_signal};

/// Arguments of `wheelvib router`.
#[derive(Args, Debug)]
#[command(
    after_help = "Since zenoh 1.9 peers do not relay for each other: on several hosts, run one \
router and point every node at it with --connect. zenohd 1.10 works as well."
)]
pub struct RouterArgs {
    /// Endpoint to listen on (repeatable), e.g. tcp/0.0.0.0:7447.
    #[arg(long, required = true)]
    pub listen: Vec<String>,
}

/// Runs `wheelvib router` until Ctrl-C / SIGTERM.
pub fn run(a: RouterArgs) -> anyhow::Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let listen = a.listen.join(", ");
    rt.block_on(wheelvib_pipeline::record::router(
        a.listen,
        shutdown_signal(),
        || {
            eprintln!("zenoh router listening on {listen}");
        },
    ))
    .map_err(pipeline_error)
}
