//! `wheelvib replay` (placeholder until implemented).

use clap::Args;

/// Arguments of `wheelvib replay`.
#[derive(Args, Debug)]
pub struct ReplayArgs {}

/// Runs `wheelvib replay`.
pub fn run(_args: ReplayArgs) -> anyhow::Result<()> {
    anyhow::bail!("`wheelvib replay` is not implemented yet")
}
