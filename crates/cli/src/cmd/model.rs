//! `wheelvib model` (placeholder until implemented).

use clap::Args;

/// Arguments of `wheelvib model`.
#[derive(Args, Debug)]
pub struct ModelArgs {}

/// Runs `wheelvib model`.
pub fn run(_args: ModelArgs) -> anyhow::Result<()> {
    anyhow::bail!("`wheelvib model` is not implemented yet")
}
