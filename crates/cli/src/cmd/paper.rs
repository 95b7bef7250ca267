//! `wheelvib paper` (placeholder until implemented).

use clap::Args;

/// Arguments of `wheelvib paper`.
#[derive(Args, Debug)]
pub struct PaperArgs {}

/// Runs `wheelvib paper`.
pub fn run(_args: PaperArgs) -> anyhow::Result<()> {
    anyhow::bail!("`wheelvib paper` is not implemented yet")
}
