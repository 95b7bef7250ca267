//! `wheelvib bench` (placeholder until implemented).

use clap::Args;

/// Arguments of `wheelvib bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {}

/// Runs `wheelvib bench`.
pub fn run(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("`wheelvib bench` is not implemented yet")
}
