//! Writes the bundled `datasets/` with the recipes of
//! [`wheelvib_ingest::synth::bundled_datasets`] (the same as the `wheelvib synth` commands
//! listed in `datasets/README.md`). Usage:
//! `cargo run -p wheelvib-ingest --example make_datasets -- datasets`

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use wheelvib_ingest::synth::{bundled_datasets, synthesize};
use wheelvib_ingest::write_recording;

fn main() -> Result<(), wheelvib_ingest::IngestError> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "datasets".into()));
    for d in bundled_datasets() {
        let chunk = synthesize(d.kind, &d.params)?;
        write_recording(&dir.join(d.file), &chunk)?;
        println!("{}: {} rows  ({})", d.file, chunk.len(), d.command);
    }
    Ok(())
}
