//! `wheelvib simulate` (placeholder until implemented).

use clap::Args;

/// Arguments of `wheelvib simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {}

/// Runs `wheelvib simulate`.
pub fn run(_args: SimulateArgs) -> anyhow::Result<()> {
    anyhow::bail!("`wheelvib simulate` is not implemented yet")
}
