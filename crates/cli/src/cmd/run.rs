//! `wheelvib run` (placeholder until implemented).

use clap::Args;

/// Arguments of `wheelvib run`.
#[derive(Args, Debug)]
pub struct RunArgs {}

/// Runs `wheelvib run`.
pub fn run(_args: RunArgs) -> anyhow::Result<()> {
    anyhow::bail!("`wheelvib run` is not implemented yet")
}
