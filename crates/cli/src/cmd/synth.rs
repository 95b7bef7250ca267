//! `wheelvib synth` (placeholder until implemented).

use clap::Args;

/// Arguments of `wheelvib synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {}

/// Runs `wheelvib synth`.
pub fn run(_args: SynthArgs) -> anyhow::Result<()> {
    anyhow::bail!("`wheelvib synth` is not implemented yet")
}
